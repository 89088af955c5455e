"""The measurement-path options: the delay-compensating predictor, the encoder velocity and the
hybrid controllers' derivative source (`fohflc_gym.deployment`, `OperatorOptions`).

The predictor is exact where it claims to be (the plant is the designer's model, nothing is
noisy or quantised: zero prediction error, and a delayed run then equals an undelayed one bit
for bit); the velocity filter has its known response; the derivative sources pack the
operators they say; the defaults change nothing (tests/test_engine_golden.py).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from _helpers import lockstep

from agents import FOHFLC, IOHFLC, PID, POLICIES
from fohflc_gym.control.kernels import H_DSRC, H_NSOS
from fohflc_gym.control.model_based import MID_PAYLOAD
from fohflc_gym.control.options import OperatorOptions
from fohflc_gym.deployment import (
    DEP_CONTROL_DT,
    DEP_MODEL,
    DEP_PRED_NSUB,
    DEP_PREDICT,
    DEP_SIZE,
    DEP_VEL_POLE,
    DEP_VELOCITY,
    IDEAL,
    Deployment,
)
from fohflc_gym.engine import OBS_DIM, measure_arm, measure_state_size
from fohflc_gym.envs import TwoLinkArmEnv, TwoLinkArmVectorEnv
from fohflc_gym.envs.two_link_arm_vector import sub_env_generators
from fohflc_gym.evaluate import evaluate
from fohflc_gym.fractional import FractionalOperator
from fohflc_gym.payload import PayloadSchedule
from fohflc_gym.scenarios import Scenario, get_scenario

DT = 1e-3


def model_plant(duration: float = 0.3) -> Scenario:
    """A scenario whose plant is the designer's model: Table 1 with g22 = 0 (the scenarios'
    plant), the designer's constant payload, no disturbance."""
    return Scenario("designer-model", payload=PayloadSchedule.constant(MID_PAYLOAD),
                    duration=duration)


# ---------------------------------------------------------------------------------------------
# Predictor


@pytest.mark.parametrize("d", [1, 3])
def test_predictor_is_exact_when_the_plant_is_the_model(d):
    """Zero prediction error, bit for bit, from the first sample on (while j < d too), with
    torques that hit the clip and the slew limit (the actuator's output is what it uses)."""
    env = TwoLinkArmEnv(model_plant(0.2), control_dt=DT, delay=d * DT, predictor="model",
                        torque_rate_limit=3e3)
    plain = TwoLinkArmEnv(model_plant(0.2), control_dt=DT, delay=d * DT, torque_rate_limit=3e3)
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=0)
    obs_p, _ = plain.reset(seed=0)
    err_plain = 0.0
    for _ in range(150):
        a = rng.uniform(-30.0, 30.0, 2)  # beyond the 20 N m limit, and slewed
        obs, _r, term, trunc, info = env.step(a)
        obs_p, *_ = plain.step(a)
        assert not term
        assert np.array_equal(obs[4:8], env.state)  # the present state, every bit
        assert np.array_equal(obs[0:4], obs[8:12] - obs[4:8])  # errors of the prediction
        err_plain = max(err_plain, float(np.abs(obs_p[4:8] - plain.state).max()))
    assert err_plain > 1e-2  # without it the measurement is d periods old (that mattered)


@pytest.mark.parametrize("make", [PID, FOHFLC, POLICIES["ctc"], POLICIES["pd-gravity"]],
                         ids=["pid", "fohflc", "ctc", "pd-gravity"])
def test_delayed_run_with_the_predictor_is_the_undelayed_run(make):
    """The sampled engine (the evaluator): on the designer's plant a delay of 3 periods with
    the predictor gives the controller the present, so the run is the undelayed one exactly."""
    sc = model_plant()
    ctrl = make(control_dt=DT)
    ideal = evaluate(ctrl, sc, timing="sampled", control_dt=DT)
    pred = evaluate(ctrl, sc, timing="sampled", control_dt=DT,
                    deployment={"delay": 3 * DT, "predictor": "model"})
    late = evaluate(ctrl, sc, timing="sampled", control_dt=DT, deployment={"delay": 3 * DT})
    assert np.array_equal(pred.iae, ideal.iae)
    assert pred.torque_variation == ideal.torque_variation
    assert not np.array_equal(late.iae, ideal.iae)
    assert pred.config["deployment"]["predictor"] == "model"


def test_predictor_on_a_plant_unlike_the_model_is_not_exact_but_closer():
    """nominal: the payload staircase is not the designer's constant, so the prediction is off,
    but far less than the delayed measurement is."""
    sc = get_scenario("nominal").replace(duration=0.5)
    errs = {}
    for pred in ("none", "model"):
        env = TwoLinkArmEnv(sc, control_dt=DT, delay=2 * DT, predictor=pred)
        pol = POLICIES["pd-gravity"](control_dt=DT)
        obs, _ = env.reset(seed=0)
        pol.reset()
        e = []
        for _ in range(400):
            obs, *_ = env.step(pol.predict(obs)[0])
            e.append(np.abs(obs[4:8] - env.state))
        errs[pred] = np.max(e, axis=0)
    assert np.all(errs["model"] > 0.0)
    assert np.all(errs["model"] < 0.2 * errs["none"]), errs


def test_dep_array_layout_and_defaults():
    d = IDEAL.as_array(DT)
    assert d.shape == (DEP_SIZE,)
    assert d[DEP_CONTROL_DT] == DT and not d[DEP_CONTROL_DT + 1:].any()
    assert d[DEP_PREDICT] == 0.0 and d[DEP_VELOCITY] == 0.0
    p = Deployment(predictor="model", delay=DT).as_array(DT, 1e-4)
    assert p[DEP_PREDICT] == 1.0 and p[DEP_PRED_NSUB] == 10
    assert p[DEP_MODEL + 13 + 3] == MID_PAYLOAD  # the constant payload (mode, 1, t0, value)
    v = Deployment(velocity="encoder-filter", velocity_cutoff=200.0).as_array(DT)
    assert v[DEP_VEL_POLE] == math.exp(-200.0 * DT)
    assert not Deployment(predictor="model").ideal
    assert not Deployment(velocity="encoder-filter").ideal


def test_records_compare_as_before():
    """to_dict leaves the options out at their defaults: a recorded config made before them
    still equals one made now."""
    dep = Deployment.from_profile("industrial", control_dt=DT)
    assert set(dep.to_dict()) == {"torque_rate_limit", "encoder_resolution", "sensor_noise",
                                  "delay", "noise_seed"}
    assert "predictor" not in dep.env_kwargs()
    with_pred = Deployment.resolve({"profile": "industrial", "predictor": "model"}, DT)
    assert with_pred.to_dict()["predictor"] == "model"
    assert Deployment(**with_pred.to_dict()) == with_pred
    assert OperatorOptions().to_dict() == OperatorOptions(derivative_source="mixed").to_dict()
    assert "derivative_source" not in OperatorOptions().to_dict()
    assert OperatorOptions.from_dict(OperatorOptions(derivative_source="rate").to_dict()) \
        == OperatorOptions(derivative_source="rate")


@pytest.mark.parametrize(("kw", "match"), [
    ({"predictor": "kalman"}, "predictor must be one of"),
    ({"velocity": "tacho"}, "velocity must be one of"),
    ({"velocity": "encoder-filter", "velocity_cutoff": 0.0}, "velocity_cutoff"),
    ({"velocity_cutoff": "fast"}, "velocity_cutoff"),
])
def test_bad_options_are_refused(kw, match):
    with pytest.raises(ValueError, match=match):
        Deployment(**kw)


def test_options_need_sampled_timing_and_the_predictor_needs_sim_dt():
    with pytest.raises(ValueError, match="timing='sampled'"):
        evaluate(PID(), model_plant(0.05), deployment={"predictor": "model"})
    with pytest.raises(ValueError, match="sim_dt"):
        Deployment(predictor="model").as_array(DT)
    with pytest.raises(ValueError, match="derivative_source"):
        OperatorOptions(derivative_source="tacho")


# ---------------------------------------------------------------------------------------------
# Velocity from the encoder


def _measure_series(q: np.ndarray, dep: Deployment, dt: float = DT) -> np.ndarray:
    """The rates `engine.measure` makes of the angle samples ``q`` (n, 2), no delay."""
    d = dep.as_array(dt)
    hist = np.zeros((1, 4))
    ms = np.zeros(measure_state_size(0))
    u_prev = np.zeros(2)
    out = np.empty_like(q)
    for j in range(q.shape[0]):
        obs = np.zeros(OBS_DIM)
        obs[4:6] = q[j]
        obs[6:8] = 1e3  # the rate sensor: not read
        measure_arm(obs, j, d, np.zeros(4), hist, u_prev, ms)
        out[j] = obs[6:8]
    return out


def test_encoder_velocity_of_a_ramp_is_its_slope_after_the_transient():
    """v_j = c (1 - a^j) for a ramp of slope c from v_0 = 0: the first-order low-pass of the
    backward difference, whose difference of a ramp is the slope exactly."""
    n, wc = 200, 300.0
    t = np.arange(n) * DT
    c = np.array([0.7, -1.3])
    v = _measure_series(t[:, None] * c, Deployment(velocity="encoder-filter", velocity_cutoff=wc))
    a = math.exp(-wc * DT)
    expect = c * (1.0 - a ** np.arange(n))[:, None]
    np.testing.assert_allclose(v, expect, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(v[-1], c, rtol=1e-12)


def test_encoder_velocity_has_its_transfer_function():
    """On a sinusoid, after the transient, the gain and phase of H(z) = (1 - a)(1 - z^-1) /
    (T (1 - a z^-1)); an infinite cutoff is the plain backward difference."""
    w, wc, n = 40.0, 500.0, 4000
    t = np.arange(n) * DT
    q = np.column_stack([np.sin(w * t), np.cos(w * t)])
    v = _measure_series(q, Deployment(velocity="encoder-filter", velocity_cutoff=wc))
    a = math.exp(-wc * DT)
    z = np.exp(1j * w * DT)
    h = (1 - a) * (1 - 1 / z) / (DT * (1 - a / z))
    expect = np.column_stack([np.imag(h * np.exp(1j * w * t)), np.real(h * np.exp(1j * w * t))])
    np.testing.assert_allclose(v[-500:], expect[-500:], atol=1e-9)
    diff = _measure_series(q, Deployment(velocity="encoder-filter", velocity_cutoff=math.inf))
    np.testing.assert_array_equal(diff[1:], (q[1:] - q[:-1]) / DT)


def test_encoder_velocity_ignores_the_rate_sensor_in_a_run():
    """The rate sensor's noise no longer reaches the controller; the env still draws it."""
    sc = model_plant(0.2)
    res = {}
    for sd in (0.0, 5.0):
        res[sd] = evaluate(PID(control_dt=DT), sc, timing="sampled", control_dt=DT,
                           deployment={"velocity": "encoder-filter", "sensor_noise": (0.0, sd)})
    assert np.array_equal(res[0.0].iae, res[5.0].iae)


# ---------------------------------------------------------------------------------------------
# The hybrid controllers' derivative source


def test_derivative_sources_pack_what_they_say():
    fo = FOHFLC(control_dt=DT)
    io = IOHFLC(control_dt=DT)
    p = FOHFLC(control_dt=DT, options=OperatorOptions(derivative_source="rate"))._packed.ctrl[0]
    assert p[H_DSRC] == 1.0
    assert fo._packed.ctrl[0][H_DSRC] == 0.0
    # IOHFLC from the angle: one backward-difference section per derivative slot
    ang = IOHFLC(control_dt=DT, options=OperatorOptions(derivative_source="angle"))._packed
    assert io._packed.ctrl[0][H_NSOS] == 0 and ang.ctrl[0][H_NSOS] == 1
    np.testing.assert_array_equal(ang.ctrl[2][0], [1 / DT, -1 / DT, 0, 1, 0, 0])
    # FOHFLC's gamma2 = 0.9999 from the rate: I^(1 - gamma) of de, the exact-dc integral
    gamma = fo.params.gamma2
    op = FractionalOperator("integral", 1.0 - gamma)
    rate = FOHFLC(control_dt=DT, options=OperatorOptions(derivative_source="rate"))._packed
    m1 = int(rate.ctrl[0][H_NSOS])
    m2 = int(rate.ctrl[0][H_NSOS + 1])
    np.testing.assert_array_equal(rate.ctrl[2][m1:m1 + m2], op.sos(DT))


def test_rate_source_is_the_same_operator_in_continuous_time():
    """D^gamma e and (1/s) Oustaloup(s^gamma) s e are one transfer function: in continuous
    timing (no sensors) the two sources agree to the realisations' rounding."""
    sc = get_scenario("nominal").replace(duration=0.5)
    a = evaluate(FOHFLC(), sc)
    b = evaluate(FOHFLC(options=OperatorOptions(derivative_source="rate")), sc)
    np.testing.assert_allclose(b.iae, a.iae, rtol=1e-6)


@pytest.mark.parametrize(("make", "source"), [(FOHFLC, "rate"), (IOHFLC, "angle")])
def test_other_sources_change_the_sampled_run(make, source):
    sc = get_scenario("nominal").replace(duration=0.3)
    dep = {"encoder_resolution": 2 * math.pi / 2 ** 16, "sensor_noise": (5e-5, 5e-3)}
    a = evaluate(make(control_dt=DT), sc, timing="sampled", control_dt=DT, deployment=dep)
    b = evaluate(make(control_dt=DT, options=OperatorOptions(derivative_source=source)), sc,
                 timing="sampled", control_dt=DT, deployment=dep)
    assert np.all(np.isfinite(b.iae)) and not b.diverged
    assert not np.array_equal(a.iae, b.iae)


# ---------------------------------------------------------------------------------------------
# Every path: the vector env's copies are single envs, the env is the evaluator

PIPELINE = {"profile": "industrial", "predictor": "model", "velocity": "encoder-filter",
            "velocity_cutoff": 800.0}


def test_vector_env_copies_are_single_envs_with_the_options():
    n, seed, cdt = 2, 3, 0.01
    shorts = [get_scenario(s).replace(duration=0.3) for s in ("nominal", "dist-both")]
    vec = TwoLinkArmVectorEnv(n, scenarios=shorts, control_dt=cdt,
                              deployment={**PIPELINE, "delay": 2 * cdt})
    dep = vec.deployment
    assert dep.predictor == "model" and dep.velocity == "encoder-filter"
    vobs, vinfo = vec.reset(seed=seed)
    singles = []
    for i, (noise_rng, _) in enumerate(sub_env_generators(seed, n)):
        sc = next(s for s in shorts if s.name == vinfo["scenario"][i])
        e = TwoLinkArmEnv(scenario=sc, control_dt=cdt, **dep.env_kwargs())
        e.np_random = noise_rng
        singles.append(e)
        o, _ = e.reset()
        assert np.array_equal(vobs[i], o)
    actions = np.random.default_rng(0).uniform(-20, 20, (25, n, 2))
    for i, (vo, vr, _vte, _vtr, vinfo), (o, r, _te, _tr, info), _reset in lockstep(
            vec, singles, actions,
            lambda infos, i: {"scenario": next(s for s in shorts
                                               if s.name == infos["scenario"][i])}):
        np.testing.assert_allclose(vo, o, rtol=0, atol=1e-12)
        np.testing.assert_allclose(vinfo["iae"][i], info["iae"], rtol=0, atol=1e-12)
        assert vr == pytest.approx(r, rel=1e-12, abs=1e-15)


def test_the_commands_take_the_measurement_options():
    """`--predictor`, `--velocity` and `--velocity-cutoff` beside the other deployment flags."""
    from fohflc._options import resolve_deployment
    from fohflc.cli import build_parser

    args = build_parser().parse_args(
        ["simulate", "--controller", "pid", "--timing", "sampled", "--control-dt", "1e-3",
         "--profile", "industrial", "--predictor", "model", "--velocity", "encoder-filter",
         "--velocity-cutoff", "200"])
    dep = resolve_deployment(args, "sampled", 1e-3)
    assert (dep.predictor, dep.velocity, dep.velocity_cutoff) == ("model", "encoder-filter",
                                                                  200.0)
    assert dep.delay == 1e-3 and dep.profile == "industrial"
    with pytest.raises(ValueError, match="--predictor need timing='sampled'"):
        resolve_deployment(build_parser().parse_args(
            ["simulate", "--controller", "pid", "--predictor", "model"]), "continuous", None)
