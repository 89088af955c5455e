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
