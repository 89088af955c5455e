"""Closed-loop controllers: env vs batched evaluator, timings, presets, bad input."""

import dataclasses

import gymnasium as gym
import numpy as np
import pytest
from conftest import short_scenario

import fohflc_gym  # noqa: F401
from agents import FOHFLC, IOHFLC, PID, POLICIES
from fohflc_gym.control import KINDS
from fohflc_gym.control.hybrid import FOHFLC_KIND, FOHFLC_TABLE4, HybridParams
from fohflc_gym.control.options import OperatorOptions
from fohflc_gym.control.pid import PIDParams
from fohflc_gym.episode import rollout
from fohflc_gym.evaluate import evaluate, evaluate_batch
from fohflc_gym.scenarios import SCENARIOS

SHORT = short_scenario(0.5)


@pytest.mark.parametrize("make", [FOHFLC.paper, IOHFLC.paper, PID])
def test_policy_in_env_equals_batched_sampled_evaluator(make):
    cdt = 2e-4
    pol = make(control_dt=cdt, torque_limit=np.inf)
    env = gym.make("fohflc_gym/TwoLinkArm-v0", scenario=SHORT, control_dt=cdt,
                   torque_limit=np.inf)
    ep = rollout(pol, env, seed=0)
    res = evaluate(pol, SHORT, timing="sampled", control_dt=cdt)
    np.testing.assert_allclose(ep.info["iae"], res.iae, rtol=1e-9, atol=0)
    assert res.cof == pytest.approx(-ep.ret, rel=1e-9)
    assert not res.diverged


def test_vector_env_runs_policy_rows_independently():
    cdt = 1e-3
    pol = PID(control_dt=cdt, torque_limit=np.inf)
    vec = gym.make_vec("fohflc_gym/TwoLinkArm-v0", num_envs=3, scenario=SHORT,
                       vectorization_mode="vector_entry_point", control_dt=cdt,
                       torque_limit=np.inf, reset_noise_scale=0.01)
    obs, _ = vec.reset(seed=[0, 1, 2])  # a list: row i seeded as a single env with seed[i]
    total = np.zeros(3)
    for _ in range(int(0.5 / cdt)):
        a, _ = pol.predict(obs)
        obs, r, te, tr, _ = vec.step(a)
        total += r
    assert np.all(tr)
    # Row 0 alone, through the single env with the same seed, gives the same return.
    env = gym.make("fohflc_gym/TwoLinkArm-v0", scenario=SHORT, control_dt=cdt,
                   torque_limit=np.inf, reset_noise_scale=0.01)
    ep = rollout(PID(control_dt=cdt, torque_limit=np.inf), env, seed=0)
    assert total[0] == pytest.approx(ep.ret, rel=1e-12)


def test_continuous_timing_converges_as_step_shrinks():
    x = KINDS["fohflc"].layout.to_vector(FOHFLC_TABLE4)
    iae = [evaluate_batch("fohflc", x, SHORT, sim_dt=dt, torque_limit=np.inf).iae[0]
           for dt in (2e-4, 1e-4, 5e-5)]
    d1 = np.abs(iae[0] - iae[1])
    d2 = np.abs(iae[1] - iae[2])
    assert np.all(d2 < d1) and np.all(d2 < 1e-2 * iae[2])


def test_batch_equals_single_runs_and_kinds():
    rng = np.random.default_rng(0)
    lay = KINDS["fohflc"].layout
    lo, hi = np.log10(lay.bounds[:14, 0]), np.log10(lay.bounds[:14, 1])
    X = np.empty((4, 18))
    X[:, :14] = 10 ** rng.uniform(lo, hi, (4, 14))
    X[:, 14:] = rng.uniform(0.1, 0.9, (4, 4))
    X[0] = lay.to_vector(FOHFLC_TABLE4)
    batch = evaluate_batch("fohflc", X, SHORT)
    for i in range(4):
        one = evaluate(FOHFLC.from_vector(X[i]), SHORT)
        assert one.cof == batch.cof[i] and one.diverged == batch.diverged[i]
    assert np.all(np.isfinite(batch.cof))
    assert evaluate_batch("iohflc", X[:2, :14], SHORT).cof.shape == (2,)
    assert evaluate_batch("pid", [[300, 300, 6, 150, 150, 3]], SHORT).cof.shape == (1,)


def test_diverging_candidate_is_a_finite_result():
    # Huge gains on a coarse sample period: the sampled loop blows up.
    x = np.full(6, 300.0)
    res = evaluate_batch("pid", x, "nominal", timing="sampled", control_dt=1e-2,
                         torque_limit=np.inf)
    assert res.diverged[0] and np.isfinite(res.cof[0]) and 1e4 <= res.cof[0] <= 2e4
    assert res.t_end[0] < 4.0


def test_pid_tracks_the_reference():
    res = evaluate(PID(), "nominal", return_series=True)
    assert not res.diverged
    assert np.max(np.abs(res.e)) < 0.05  # rad, over the whole 4 s run
    assert res.cof < 0.05


def test_paper_presets_and_vectors():
    f = FOHFLC.paper()
    assert f.params.Ku1 == 300.0 and f.params.gamma2 == 0.9999 and f.to_vector().shape == (18,)
    i = IOHFLC.paper()
    assert i.params.Kp4 == 274.8904 and i.to_vector().shape == (14,)
    assert IOHFLC.from_vector(i.to_vector()).params == i.params
    assert FOHFLC.bounds().shape == (18, 2) and PID.bounds().shape == (6, 2)
    with pytest.raises(ValueError, match="no PID gains"):
        PID.paper()
    from fohflc_gym.control import KINDS

    assert set(POLICIES) == set(KINDS)  # a policy class for every registered kind


def test_options_change_the_result():
    base = evaluate(FOHFLC.paper(), SHORT)
    same = evaluate(FOHFLC.paper(options=OperatorOptions(coupling="same")), SHORT)
    integral = OperatorOptions(pi_form="integral")
    spec = evaluate(FOHFLC.paper(options=integral), SHORT)
    plain = evaluate(FOHFLC.paper(options=OperatorOptions(pi_form="integral", integral="plain")),
                     SHORT)
    assert len({base.cof, same.cof, spec.cof, plain.cof}) == 4


def test_policy_refuses_a_mismatched_control_dt():
    env = gym.make("fohflc_gym/TwoLinkArm-v0", scenario=SHORT, control_dt=1e-3)
    with pytest.raises(ValueError, match="control_dt"):
        rollout(FOHFLC.paper(control_dt=1e-4), env, seed=0)


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: HybridParams(**{**FOHFLC_TABLE4.to_dict(), "gamma1": 1.2}), "gamma1"),
        (lambda: HybridParams(**{**FOHFLC_TABLE4.to_dict(), "delta2": 0.0}), "delta2"),
        (lambda: HybridParams(**{**FOHFLC_TABLE4.to_dict(), "Kp1": -1.0}), "Kp1"),
        (lambda: PIDParams(1, 1, 1, 1, -1, 1), "Ki2"),
        (lambda: FOHFLC.from_vector(np.ones(17)), r"\(18,\)"),
        (lambda: evaluate_batch("fohflc", np.ones((2, 14)), SHORT), "18"),
        (lambda: evaluate_batch("lqr", np.ones((2, 14)), SHORT), "kind"),
        (lambda: evaluate_batch("pid", np.ones(6), SHORT, timing="fast"), "timing"),
        (lambda: evaluate_batch("pid", np.ones(6), SHORT, timing="sampled", control_dt=1.5e-4),
         "control_dt"),
        (lambda: evaluate_batch("pid", np.ones(6), "nowhere"), "scenario"),
        (lambda: IOHFLC(FOHFLC_TABLE4), "orders"),
        (lambda: OperatorOptions(wb=10.0, wh=1.0), "wb"),
        (lambda: OperatorOptions(n=0), "n"),
        (lambda: OperatorOptions(coupling="diagonal"), "coupling"),
        (lambda: OperatorOptions(pi_form="pid"), "pi_form"),
    ],
)
def test_bad_input(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_literal_pi_form_with_integer_orders_is_a_fuzzy_pd():
    # Eqs. 4-5 as printed, delta = 1: tau = (Ku + Kd) y. Folding Kd into Ku with Kd = 0 must
    # give the same run to rounding.
    p = IOHFLC.paper().params
    folded = HybridParams(**{**p.to_dict(), "Ku1": p.Ku1 + p.Kd1, "Kd1": 0.0,
                             "Ku4": p.Ku4 + p.Kd2, "Kd2": 0.0})
    a = evaluate(IOHFLC(p), SHORT)
    b = evaluate(IOHFLC(folded), SHORT)
    np.testing.assert_allclose(a.iae, b.iae, rtol=1e-9)


def test_env_gravity_override():
    env = gym.make("fohflc_gym/TwoLinkArm-v0", gravity="vertical")
    assert env.unwrapped.scenario.plant.gravity == "vertical"
    env.reset(options={"scenario": "m1+5%"})
    assert env.unwrapped.scenario.plant.gravity == "vertical"
    assert gym.make("fohflc_gym/TwoLinkArm-v0").unwrapped.scenario.plant.gravity == "joint1"
    with pytest.raises(ValueError, match="gravity"):
        gym.make("fohflc_gym/TwoLinkArm-v0", gravity="lunar")


@pytest.mark.parametrize("make", [FOHFLC.paper, IOHFLC.paper, PID])
def test_policy_in_env_equals_evaluate_with_the_default_torque_limit(make):
    # Neither side is told a limit: the policy, the env and evaluate share the 20 N m default
    # (the policies used to default to none, and scored differently in the env and evaluate).
    sc = SCENARIOS["nominal"].replace(duration=0.05)
    cdt = 1e-3
    pol = make(control_dt=cdt)
    ep = rollout(pol, gym.make("fohflc_gym/TwoLinkArm-v0", scenario=sc, control_dt=cdt),
                 seed=0)
    res = evaluate(pol, sc, timing="sampled", control_dt=cdt)
    np.testing.assert_allclose(ep.info["iae"], res.iae, rtol=1e-9, atol=0)
    assert res.limit_reached and res.config["torque_limit"] == 20.0
    assert np.max(np.abs(ep.tau)) <= 20.0


NOT_REAL = ["1e-3", 1j, None, True, np.nan, [1e-3]]


@pytest.mark.parametrize("cls", [FOHFLC.paper, IOHFLC.paper, PID])
@pytest.mark.parametrize("name, bad", [("torque_limit", v) for v in NOT_REAL + [-1.0, 0.0]]
                         + [("control_dt", v) for v in NOT_REAL + [0.0, np.inf]]
                         + [("options", v) for v in ("same", {"coupling": "same"}, None)])
def test_policy_constructor_arguments(cls, name, bad):
    # torque_limit = -1 used to give a constant -1 N m output, control_dt = "1e-3" a TypeError.
    with pytest.raises(ValueError, match=f"^{name} must be"):
        cls(**{name: bad})


def test_policy_params_of_the_wrong_class():
    from agents import PID_DEFAULT

    for call in (lambda: FOHFLC(PID_DEFAULT), lambda: IOHFLC(PID_DEFAULT),
                 lambda: PID(FOHFLC_TABLE4), lambda: FOHFLC(FOHFLC_TABLE4.to_dict()),
                 lambda: FOHFLC(KINDS["fohflc"].layout.to_vector(FOHFLC_TABLE4))):
        with pytest.raises(ValueError, match="^params must be"):
            call()


@pytest.mark.parametrize("bad", ["1", True, None, 1j])
def test_from_vector_refuses_non_real_entries(bad):
    x = PID().to_vector().tolist()
    x[0] = bad
    with pytest.raises(ValueError, match="^x must be"):
        PID.from_vector(x)
    x = FOHFLC.paper().to_vector().astype(object)
    x[-1] = bad
    with pytest.raises(ValueError, match="^x must be"):
        FOHFLC.from_vector(x)


@pytest.mark.parametrize("bad", ["1", None, True, 1j, b"1"])
def test_parameter_sets_refuse_non_numbers_naming_the_field(bad):
    with pytest.raises(ValueError, match="Kd1 must be a real number"):
        PIDParams(Kp1=1.0, Ki1=1.0, Kd1=bad, Kp2=1.0, Ki2=1.0, Kd2=1.0)
    with pytest.raises(ValueError, match="gamma2 must be a real number"):
        dataclasses.replace(FOHFLC_TABLE4, gamma2=bad)


def test_packing_shares_operator_designs_without_sharing_arrays():
    pack = FOHFLC_KIND.pack
    a = pack(FOHFLC_TABLE4, control_dt=1e-3, sampled=True)
    b = pack(FOHFLC_TABLE4, control_dt=1e-3, sampled=True)
    for u, v in zip(a.ctrl[:3], b.ctrl[:3], strict=True):
        np.testing.assert_array_equal(u, v)
        assert u is not v
    a.ctrl[1][:] = np.nan  # a caller scribbling on its packed arrays must not reach the cache
    a.ctrl[2][:] = np.nan
    c = pack(FOHFLC_TABLE4, control_dt=1e-3, sampled=True)
    np.testing.assert_array_equal(c.ctrl[1], b.ctrl[1])
    np.testing.assert_array_equal(c.ctrl[2], b.ctrl[2])
    # A new sample period is a new design on the shared operator, not the old one.
    d = pack(FOHFLC_TABLE4, control_dt=1e-2, sampled=True)
    assert not np.array_equal(d.ctrl[2], b.ctrl[2])
