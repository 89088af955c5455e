"""NMPC baseline: model, tracking, torque bounds, failed solves, timing report, bad input."""

import gymnasium as gym
import numpy as np
import pytest
from conftest import short_scenario

import fohflc_gym  # noqa: F401  (registers the env)
from agents.nmpc import NMPC, check_timing, dynamics, evaluate_nmpc
from fohflc_gym.control.model_based import DesignerModel
from fohflc_gym.episode import rollout
from fohflc_gym.plant import PlantParams, forward_dynamics
from fohflc_gym.trajectory import Trajectory

CDT = 0.01
LIMIT = 5.0
SHORT = short_scenario(0.5)
EXACT = DesignerModel.exact("nominal")
N_STEPS = int(round(SHORT.duration / CDT))


class Recorder:
    """A policy wrapper that keeps what the policy itself returned (before the env's clip)."""

    def __init__(self, policy):
        self.policy = policy
        self.actions = []

    def reset(self):
        self.policy.reset()

    def predict(self, obs, **kw):
        act, state = self.policy.predict(obs, **kw)
        self.actions.append(np.array(act))
        return act, state


def run(state=None, **kw):
    pol = Recorder(NMPC(CDT, horizon=5, torque_limit=LIMIT, model=EXACT, **kw))
    env = gym.make("fohflc_gym/TwoLinkArm-v0", scenario=SHORT, control_dt=CDT,
                   torque_limit=LIMIT)
    options = None if state is None else {"state": state}
    ep = rollout(pol, env, seed=0, options=options)
    return pol.policy, ep, np.asarray(pol.actions)


@pytest.fixture(scope="module")
def on_reference():
    return run()


def test_dynamics_matches_the_plant_kernels():
    rng = np.random.default_rng(0)
    x = rng.uniform(-3, 3, (20, 4))
    tau = rng.uniform(-5, 5, (20, 2))
    mo = rng.uniform(0.1, 0.6, 20)
    for gravity in ("vertical", "horizontal", "joint1"):
        plant = PlantParams(gravity=gravity).scaled(m1=1.05, b21=0.95)
        f = dynamics(DesignerModel(plant, 0.3))
        got = np.array([np.asarray(f(x[i], tau[i], mo[i])).ravel() for i in range(20)])
        want = forward_dynamics(x[:, :2], x[:, 2:], tau, plant, mo)
        np.testing.assert_allclose(got[:, :2], x[:, 2:], rtol=0, atol=0)
        np.testing.assert_allclose(got[:, 2:], want, rtol=1e-12, atol=1e-12)


def test_tracks_the_reference_with_the_exact_model(on_reference):
    _, ep, _ = on_reference
    assert not ep.diverged
    # Measured 2.8e-5 rad (link 1) and 7.2e-5 rad (link 2) at control_dt 0.01 s, horizon 5.
    assert np.abs(ep.e).max() < 5e-4


def test_torque_bound_is_hard_and_active():
    # Starting 0.1 rad off the reference makes the 5 N m bound active on link 1 (7 samples).
    pol, ep, acts = run(state=[0.1, -0.1, 0.0, 0.0])
    assert np.abs(acts).max() == pytest.approx(LIMIT, abs=1e-9)
    assert np.all(np.abs(acts) <= LIMIT)
    assert np.all(np.abs(ep.tau) <= LIMIT)
    # ... and it recovers: measured 6.0e-5 rad from t = 0.2 s on.
    assert np.abs(ep.e[ep.t >= 0.2]).max() < 5e-4
    assert pol.stats["failures"] == 0


def test_solve_time_summary(on_reference):
    pol, _, _ = on_reference
    s = pol.solve_time_summary()
    assert set(s) == {"median", "p99", "max", "n", "failures", "failure_rate",
                      "real_time_feasible"}
    assert s["n"] == N_STEPS == pol.stats["solves"] == len(pol.stats["solve_times"])
    assert 0 < s["median"] <= s["p99"] <= s["max"]
    assert s["failures"] == 0 and s["failure_rate"] == 0.0
    assert s["real_time_feasible"] == (s["p99"] < CDT)


def obs0():
    env = gym.make("fohflc_gym/TwoLinkArm-v0", control_dt=CDT)
    obs, _ = env.reset(seed=0)
    return env, obs


@pytest.mark.parametrize("solver", ["ipopt", "sqpmethod"])
def test_failed_solve_at_start_applies_zero(solver):
    _, obs = obs0()
    pol = NMPC(CDT, horizon=5, max_iter=1, solver=solver)
    act, state = pol.predict(obs)
    assert state is None
    np.testing.assert_array_equal(act, [0.0, 0.0])
    assert pol.stats["failures"] == 1 and pol.stats["solves"] == 1
    assert pol.stats["statuses"] == {"Maximum_Iterations_Exceeded": 1}
    assert pol.solve_time_summary()["failure_rate"] == 1.0


class Raises:
    def __call__(self, **kw):
        raise RuntimeError("forced failure")


class ReturnsNaN:
    def __init__(self, solver):
        self.solver = solver

    def __call__(self, **kw):
        sol = self.solver(**kw)
        return {"x": sol["x"] * np.nan}

    def stats(self):
        return {"success": True, "return_status": "Solve_Succeeded"}


def test_failed_solve_holds_the_previous_torque():
    env, obs = obs0()
    pol = NMPC(CDT, horizon=5)
    first, _ = pol.predict(obs)
    assert np.abs(first).max() > 0.5  # gravity on link 1 needs torque: a real solution
    obs, *_ = env.step(first)
    good = pol._solver
    pol._solver = Raises()
    held, _ = pol.predict(obs)
    np.testing.assert_array_equal(held, first)
    pol._solver = ReturnsNaN(good)
    held, _ = pol.predict(obs)
    np.testing.assert_array_equal(held, first)
    assert pol.stats["failures"] == 2 and pol.stats["solves"] == 3
    assert pol.stats["statuses"]["RuntimeError: forced failure"] == 1
    # reset forgets the torque (a new episode starts from zero) but keeps the stats
    pol.reset()
    pol._solver = Raises()
    again, _ = pol.predict(obs)
    np.testing.assert_array_equal(again, [0.0, 0.0])
    assert pol.stats["failures"] == 3
    pol.reset_stats()
    assert pol.stats["solves"] == 0 and pol.solve_time_summary()["n"] == 0


def test_ipopt_and_sqpmethod_solve_the_same_problem():
    _, obs = obs0()
    a, _ = NMPC(CDT, horizon=5, solver="ipopt").predict(obs)
    b, _ = NMPC(CDT, horizon=5, solver="sqpmethod").predict(obs)
    np.testing.assert_allclose(a, b, atol=1e-6)


def test_batch_rows_are_independent():
    env, obs = obs0()
    pol = NMPC(CDT, horizon=5)
    single, _ = NMPC(CDT, horizon=5).predict(obs)
    out, _ = pol.predict(np.stack([obs, obs]))
    assert out.shape == (2, 2) and out.dtype == np.float64
    np.testing.assert_allclose(out, [single, single], atol=1e-9)
    later, *_ = env.step(single)
    # row 0 goes on, row 1 starts a new episode (t == 0, as after an autoreset)
    out, _ = pol.predict(np.stack([later, obs]))
    np.testing.assert_allclose(out[1], single, atol=1e-9)
    assert np.abs(out[0] - single).max() > 1e-3


def test_reference_other_than_the_envs_is_refused():
    env, obs = obs0()
    obs, *_ = env.step(np.zeros(2))
    other = Trajectory(positions=((0.0, 0.0), (2.0, 1.0), (0.5, 4.0)))
    with pytest.raises(ValueError, match="trajectory"):
        NMPC(CDT, horizon=2, trajectory=other).predict(obs)


def test_evaluate_nmpc_runs_one_episode():
    pol = NMPC(CDT, horizon=3, solver="sqpmethod")
    out = evaluate_nmpc(pol, short_scenario(0.1), deployment={"delay": CDT}, seed=0)
    assert set(out) == {"iae", "cof", "diverged", "peak_torque", "effort", "torque_variation",
                        "solve_time", "failures"}
    assert out["effort"] > 0 and out["torque_variation"] > 0
    assert out["solve_time"]["n"] == 10 and out["failures"] == 0 and not out["diverged"]
    assert len(out["iae"]) == 2 and out["cof"] == pytest.approx(sum(out["iae"]))


@pytest.mark.parametrize("kwargs, match", [
    ({"horizon": 0}, "NMPC horizon must be an integer >= 1"),
    ({"horizon": 1.5}, "NMPC horizon must be an integer >= 1"),
    ({"horizon": True}, "NMPC horizon must be an integer >= 1"),
    ({"solver": "snopt"}, r"solver must be one of \('ipopt', 'sqpmethod'\)"),
    ({"Q": (1.0, -1.0)}, "Q must be two finite numbers >= 0"),
    ({"R": (1.0, 1.0, 1.0)}, "R must be two finite numbers >= 0"),
    ({"Qd": (np.nan, 1.0)}, "Qd must be two finite numbers >= 0"),
    ({"terminal_weight": -1.0}, "terminal_weight must be"),
    ({"model": "exact"}, r"model='exact'.*DesignerModel\.exact\(scenario\)"),
    ({"model": 0.3}, "model must be a DesignerModel"),
    ({"prediction_dt": 0.0}, "prediction_dt must be a finite number > 0"),
    ({"max_iter": 0}, "NMPC max_iter must be an integer >= 1"),
    ({"integrator_steps": 2.0}, "NMPC integrator_steps must be an integer >= 1"),
    ({"torque_limit": -1.0}, "torque_limit must be"),
    ({"control_dt": np.inf}, "control_dt must be a finite number > 0"),
    # a cost that cannot depend on the tracking error: every weight zero, or the error ones
    ({"Q": (0.0, 0.0), "Qd": (0.0, 0.0), "R": (0.0, 0.0), "terminal_weight": 0.0},
     r"NMPC Q and Qd must not all be zero .*Q=\(0\.0, 0\.0\), Qd=\(0\.0, 0\.0\)"),
    ({"Q": (0.0, 0.0), "Qd": (0, 0)}, "NMPC Q and Qd must not all be zero"),
    ({"horizon": 1, "terminal_weight": 0.0},
     "NMPC terminal_weight must be > 0 with horizon 1"),
])
def test_bad_input(kwargs, match):
    kw = {"control_dt": CDT, **kwargs}
    with pytest.raises(ValueError, match=match):
        NMPC(**kw)


def test_partial_weights_are_accepted():
    """One error weight, or no terminal weight over a longer horizon, still tracks."""
    assert NMPC(CDT, horizon=2, Q=(1e4, 0.0), Qd=(0.0, 0.0), R=(0.0, 0.0),
                terminal_weight=0.0).horizon == 2
    assert NMPC(CDT, horizon=1, Q=(0.0, 0.0), Qd=(0.0, 1.0)).horizon == 1


def test_continuous_timing_is_refused():
    with pytest.raises(ValueError, match="NMPC runs sampled only.*continuous timing has no"):
        check_timing("continuous")
    with pytest.raises(ValueError, match="NMPC runs sampled only"):
        evaluate_nmpc(NMPC(CDT, horizon=1), short_scenario(0.05), timing="continuous")
    with pytest.raises(ValueError, match="timing must be one of"):
        evaluate_nmpc(NMPC(CDT, horizon=1), short_scenario(0.05), timing="later")
    assert NMPC.timing == "sampled" and check_timing("sampled") == "sampled"


def test_unlimited_torque_has_no_bounds():
    pol = NMPC(CDT, horizon=2, torque_limit=np.inf)
    assert np.all(np.isinf(pol._lbw)) and np.all(np.isinf(pol._ubw))
    _, obs = obs0()
    act, _ = pol.predict(obs)
    assert np.all(np.isfinite(act))


def test_core_evaluate_runs_nmpc_sampled_and_refuses_continuous():
    from fohflc_gym.evaluate import evaluate

    sc = short_scenario(0.1)
    a = evaluate_nmpc(NMPC(CDT, horizon=3, solver="sqpmethod"), sc, seed=0)
    b = evaluate(NMPC(CDT, horizon=3, solver="sqpmethod"), sc, timing="sampled")
    assert b.cof == a["cof"] and b.config["policy"] == "NMPC"
    with pytest.raises(ValueError, match="timing='sampled'"):
        evaluate(NMPC(CDT, horizon=3), sc, timing="continuous")


# -- NMPC as a real opponent: slew constraint, delay compensation, horizon in seconds, tuning --

RATE = 200.0  # N m/s: 2 N m per 10 ms interval, so the constraint binds off the reference


def slewed_run(torque_rate_limit, n_steps=8, **kw):
    """NMPC started 0.1 rad off the reference; per step the held torque before the solve and
    the planned torques after it."""
    from fohflc_gym.deployment import Deployment

    dep = Deployment(torque_rate_limit=RATE)
    pol = NMPC(CDT, horizon=5, torque_limit=LIMIT, model=EXACT,
               torque_rate_limit=torque_rate_limit, **kw)
    env = gym.make("fohflc_gym/TwoLinkArm-v0", scenario=SHORT, control_dt=CDT,
                   torque_limit=LIMIT, **dep.env_kwargs())
    obs, _ = env.reset(seed=0, options={"state": [0.1, -0.1, 0.0, 0.0]})
    held, planned = [], []
    for _ in range(n_steps):
        held.append(pol.applied_torque() if pol._applied.shape[0] else np.zeros(2))
        act, _ = pol.predict(obs)
        planned.append(pol.planned_torques())
        obs, *_ = env.step(act)
    return pol, np.array(held), np.array(planned)


@pytest.mark.parametrize("solver", ["ipopt", "sqpmethod"])
def test_planned_torques_respect_the_slew_limit(solver):
    pol, held, planned = slewed_run(RATE, solver=solver)
    step = RATE * pol.prediction_dt
    moves = np.diff(np.concatenate([held[:, None, :], planned], axis=1), axis=1)
    assert np.abs(moves).max() <= step + 1e-6
    assert np.abs(moves).max() == pytest.approx(step, abs=1e-6)  # active: it binds
    assert np.all(np.abs(planned) <= LIMIT + 1e-6)  # IPOPT relaxes bounds by ~1e-8
    assert pol.stats["failures"] == 0
    # the held torque is the actuator's (clip, then slew by RATE * control_dt) of the commands
    np.testing.assert_allclose(held[1], np.clip(planned[0, 0], -step, step), atol=1e-12)


def test_without_the_slew_constraint_the_plan_jumps():
    """What the constraint removes: the unconstrained plan moves faster than the slew allows."""
    pol, held, planned = slewed_run(np.inf, n_steps=2)
    moves = np.diff(np.concatenate([held[:, None, :], planned], axis=1), axis=1)
    assert np.abs(moves).max() > 2 * RATE * pol.prediction_dt
    # the default NLP has the shooting gaps alone as constraints
    assert pol._lbg.size == 4 * (pol.horizon + 1)


@pytest.mark.parametrize("horizon_time", [None, 0.1])
def test_delay_compensation_is_exact_with_a_perfect_model(horizon_time):
    """Plant == designer's model, no noise or encoder, no disturbance: the advanced measurement
    is the true current state, bit for bit (the engine's own RK4), from the first sample on
    (while j < d the measurement is the first one, advanced j periods)."""
    from fohflc_gym.deployment import Deployment

    dep = Deployment(delay=3 * CDT, torque_rate_limit=RATE)
    kw = {"horizon": 5} if horizon_time is None else {"horizon": 5, "horizon_time": horizon_time}
    pol = NMPC.for_deployment(CDT, dep, torque_limit=LIMIT, model=EXACT, **kw)
    assert pol.delay_periods == 3 and pol.torque_rate_limit == RATE
    env = gym.make("fohflc_gym/TwoLinkArm-v0", scenario=SHORT, control_dt=CDT,
                   torque_limit=LIMIT, **dep.env_kwargs())
    obs, _ = env.reset(seed=0, options={"state": [0.1, -0.1, 0.0, 0.0]})
    stale = []
    for _ in range(12):
        true = env.unwrapped.state
        act, _ = pol.predict(obs)
        np.testing.assert_array_equal(pol.initial_state(), true)
        stale.append(np.abs(obs[4:8] - true).max())
        obs, *_ = env.step(act)
    assert max(stale) > 1e-2  # the delayed measurement itself is far from it


def test_delay_compensation_off_solves_from_the_measurement():
    from fohflc_gym.deployment import Deployment

    pol = NMPC.for_deployment(CDT, Deployment(delay=CDT), delay_compensation=False, horizon=3)
    assert pol.delay_periods == 0 and not pol.delay_compensation
    _, obs = obs0()
    pol.predict(obs)
    np.testing.assert_array_equal(pol.initial_state(), obs[4:8])


def test_horizon_in_seconds_is_the_same_nlp_at_both_periods():
    a = NMPC(1e-3, horizon=4, horizon_time=0.08)
    b = NMPC(1e-2, horizon=4, horizon_time=0.08)
    for pol in (a, b):
        assert pol.horizon == 4 and pol.prediction_dt == pytest.approx(0.02)
        assert pol._offsets[-1] == pytest.approx(0.08)
        assert pol._lbw.size == 4 * 5 + 2 * 4
    env = gym.make("fohflc_gym/TwoLinkArm-v0", control_dt=1e-3)
    obs, _ = env.reset(seed=0)
    a.predict(obs)
    _, obs = obs0()
    b.predict(obs)
    assert a.planned_torques().shape == b.planned_torques().shape == (4, 2)
    # the first interval one control period long, the rest sharing the horizon
    for dt in (1e-3, 1e-2):
        pol = NMPC(dt, horizon=4, horizon_time=0.08, first_interval="period")
        assert pol._offsets[1] == dt and pol._offsets[-1] == pytest.approx(0.08)
        np.testing.assert_allclose(np.diff(pol._offsets[1:]), (0.08 - dt) / 3)


def test_coarse_grid_tracks_across_samples():
    """Shooting intervals of two control periods: the warm start is the last plan one period
    later (interpolated), and the loop tracks with the exact model."""
    pol = Recorder(NMPC(CDT, horizon=5, horizon_time=0.1, torque_limit=LIMIT, model=EXACT,
                        integrator_steps=4))
    env = gym.make("fohflc_gym/TwoLinkArm-v0", scenario=SHORT, control_dt=CDT,
                   torque_limit=LIMIT)
    ep = rollout(pol, env, seed=0)
    assert not ep.diverged and pol.policy.stats["failures"] == 0
    assert np.abs(ep.e).max() < 5e-3


def test_planned_torques_before_a_solve_is_an_error():
    pol = NMPC(CDT, horizon=2)
    with pytest.raises(ValueError, match="row must be an integer in"):
        pol.planned_torques()
    _, obs = obs0()
    pol.predict(obs)
    assert pol.planned_torques(0).shape == (2, 2)
    with pytest.raises(ValueError, match=r"row must be an integer in \[0, 1\)"):
        pol.planned_torques(1)


@pytest.mark.parametrize("kwargs, match", [
    ({"horizon_time": 0.1, "prediction_dt": 0.01}, "horizon_time or prediction_dt, not both"),
    ({"horizon_time": 0.0}, "horizon_time must be a finite number > 0"),
    ({"torque_rate_limit": 0.0}, "torque_rate_limit must be"),
    ({"delay_periods": 1}, r"delay_periods \(1\) is read only by the delay compensation"),
    ({"delay_periods": -1, "delay_compensation": True}, "delay_periods must be an integer >= 0"),
    ({"delay_compensation": "yes"}, "delay_compensation must be True or False"),
    ({"delay_compensation": True, "delay_periods": 1, "predictor_dt": 0.003},
     "control_dt .*multiple"),
    ({"first_interval": "period"}, "first_interval needs horizon_time"),
    ({"first_interval": 0.1, "horizon_time": 0.1}, "must be shorter than horizon_time"),
    ({"first_interval": "period", "horizon_time": 0.1, "horizon": 1}, "needs horizon >= 2"),
])
def test_bad_input_of_the_new_settings(kwargs, match):
    with pytest.raises(ValueError, match=match):
        NMPC(CDT, **kwargs)


SMALL = {"horizon": 4, "horizon_time": 0.08, "integrator_steps": 2, "solver": "sqpmethod"}


def test_tuning_objective_is_finite_and_deterministic():
    from agents.nmpc import WEIGHT_NAMES, NMPCObjective
    from fohflc_gym.deployment import Deployment
    from tuners.base import describe_objective

    dep = Deployment.from_profile("industrial", control_dt=CDT, noise_seed=3)
    f = NMPCObjective(CDT, dep, scenario=short_scenario(0.1), settings=SMALL)
    X = np.array([[0.0, -4.0, 1.0], [2.0, -1.0, 0.0]])
    v = f(X)
    assert v.shape == (2,) and np.all(np.isfinite(v)) and np.all(v > 0)
    np.testing.assert_array_equal(f(X), v)
    assert v[0] != v[1]
    assert f.bounds.shape == (3, 2) and f.names == WEIGHT_NAMES and f.scale == ["linear"] * 3
    pol = f.policy(X[1])
    assert pol.Qd[0] == 100.0 and pol.R[1] == 0.1 and pol.terminal_weight == 1.0
    assert pol.delay_compensation and pol.delay_periods == 1 and pol.torque_rate_limit == 1e4
    assert describe_objective(f)["settings"] == SMALL


def test_tuning_objective_runs_under_a_project_tuner():
    import tuners
    from agents.nmpc import NMPCObjective

    f = NMPCObjective(CDT, None, scenario=short_scenario(0.05), settings=SMALL)
    res = tuners.get("random")().minimize(f, f.bounds, budget=4, seed=0)
    assert np.isfinite(res.fun) and res.fun == f(np.asarray(res.x)[None])[0]


@pytest.mark.parametrize("kwargs, match", [
    ({"settings": {**SMALL, "Q": (1.0, 1.0)}}, r"settings must not hold \['Q'\]"),
    ({"bounds": ((0, 1), (0, 1))}, r"bounds must be \(3, 2\)"),
    ({"bounds": ((0, 1), (0, 1), (2, 1))}, r"bounds must be \(3, 2\)"),
    ({"Q": 0.0}, "Q must be a finite number > 0"),
    ({"settings": {**SMALL, "horizon": 0}}, "NMPC horizon must be an integer >= 1"),
    ({"deployment": {"delay": 0.015}}, "delay"),
])
def test_tuning_objective_bad_input(kwargs, match):
    from agents.nmpc import NMPCObjective

    with pytest.raises(ValueError, match=match):
        NMPCObjective(CDT, **{"settings": SMALL, **kwargs})
    f = NMPCObjective(CDT, settings=SMALL, scenario=short_scenario(0.05))
    with pytest.raises(ValueError, match=r"X must have shape \(n, 3\)"):
        f(np.zeros((2, 4)))
