"""Deployment conditions: slew limit, encoder, sensor noise and delay, one implementation.

The env and the batched evaluator apply them through the same engine functions; these tests
check that they agree, that each condition does exactly what docs say, that noise is seeded, and
that the ideal conditions change nothing.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from conftest import short_scenario

import fohflc_gym  # noqa: F401
from agents import FOHFLC, PID, POLICIES
from fohflc_gym.control import get_kind
from fohflc_gym.deployment import IDEAL, Deployment
from fohflc_gym.episode import rollout
from fohflc_gym.evaluate import evaluate, evaluate_batch

ENV = "fohflc_gym/TwoLinkArm-v0"
DT = 1e-3
RES = 2 * math.pi / 4096  # a 12-bit encoder
ALL = {"torque_rate_limit": 2000.0, "encoder_resolution": RES, "sensor_noise": (2e-4, 5e-3),
       "delay": 2e-3}


def env(sc, **kw):
    return gym.make(ENV, scenario=sc, control_dt=DT, **kw)


@pytest.mark.parametrize("make", [PID, FOHFLC, POLICIES["ctc"], POLICIES["pd-gravity"]],
                         ids=["pid", "fohflc", "ctc", "pd-gravity"])
@pytest.mark.parametrize("cond", [{}, {"torque_rate_limit": 300.0}, {"encoder_resolution": RES},
                                  {"sensor_noise": (2e-4, 5e-3)}, {"delay": 3e-3}, ALL,
                                  {**ALL, "predictor": "model"},
                                  {**ALL, "velocity": "encoder-filter"},
                                  {**ALL, "predictor": "model", "velocity": "encoder-filter",
                                   "velocity_cutoff": 300.0}],
                         ids=["ideal", "slew", "encoder", "noise", "delay", "all", "predictor",
                              "encoder-velocity", "pipeline"])
def test_env_equals_evaluator(make, cond):
    sc = short_scenario(0.3, "dist-both")
    ctrl = make(control_dt=DT)
    ep = rollout(ctrl, env(sc, **cond), seed=7)
    res = evaluate(ctrl, sc, timing="sampled", control_dt=DT,
                   deployment={**cond, "noise_seed": 7})
    np.testing.assert_allclose(ep.info["iae"], res.iae, rtol=1e-12)
    np.testing.assert_allclose(np.abs(ep.tau).max(axis=0), res.peak_torque, rtol=1e-12)
    # effort and total variation of the applied (held) torque, from the env's torques
    tau = ep.tau[:-1]  # the last row repeats the last torque
    assert res.effort == pytest.approx(np.sum(tau ** 2) * DT, rel=1e-10)
    tv = np.abs(np.diff(np.vstack([np.zeros(2), tau]), axis=0)).sum()
    assert res.torque_variation == pytest.approx(tv, rel=1e-10)
    if cond:
        assert res.config["deployment"]["noise_seed"] == 7
        ideal = evaluate(ctrl, sc, timing="sampled", control_dt=DT)
        assert not np.array_equal(ideal.iae, res.iae)  # the condition did something


def test_ideal_conditions_change_nothing():
    sc = short_scenario(0.2)
    X = get_kind("pid").layout.to_vector(PID().params)[None, :]
    a = evaluate_batch("pid", X, sc, "sampled", DT)
    b = evaluate_batch("pid", X, sc, "sampled", DT, deployment=IDEAL)
    c = evaluate_batch("pid", X, sc, "sampled", DT, deployment={"noise_seed": 3})
    assert np.array_equal(a.iae, b.iae) and np.array_equal(a.iae, c.iae)
    assert "deployment" not in a.config


def test_slew_limit_is_exact():
    R = 400.0
    e = env("nominal", torque_rate_limit=R)
    e.reset(seed=0)
    prev, applied = np.zeros(2), []
    for a in ([20, -20], [20, -20], [-5, 3], [-5, 3], [-5, 3], [0.1, 0.2]):
        *_, info = e.step(np.array(a, dtype=float))
        want = prev + np.clip(np.array(a) - prev, -R * DT, R * DT)
        np.testing.assert_array_equal(info["torque"], want)
        prev = want
        applied.append(want)
    # 0.4 N m per 1 ms step: link 1 0.4, 0.8, 0.4, 0, -0.4, 0 (on its way to 0.1); link 2
    # -0.4, -0.8, -0.4, 0, 0.4 and then the command 0.2, within one step of it
    np.testing.assert_allclose(np.array(applied), [[0.4, -0.4], [0.8, -0.8], [0.4, -0.4],
                                                   [0.0, 0.0], [-0.4, 0.4], [0.0, 0.2]],
                               atol=1e-15)


def test_encoder_quantises_angles_exactly():
    e = env("nominal", encoder_resolution=RES)
    obs, _ = e.reset(seed=0, options={"state": [0.123456, -0.654321, 0.5, -0.25]})
    q = obs[4:6]
    np.testing.assert_array_equal(q, RES * np.floor(np.array([0.123456, -0.654321]) / RES + 0.5))
    assert np.all(np.abs(q - [0.123456, -0.654321]) <= RES / 2)
    np.testing.assert_array_equal(obs[6:8], [0.5, -0.25])  # rates are not quantised
    np.testing.assert_array_equal(obs[0:2], obs[8:10] - q)  # errors from the measured angles


def test_delay_returns_the_measurement_of_d_steps_before():
    d = 3
    actions = np.random.default_rng(1).uniform(-5, 5, (12, 2))
    plain, late = env("nominal"), env("nominal", delay=d * DT)
    o_plain = [plain.reset(seed=0)[0]] + [plain.step(a)[0] for a in actions]
    o_late = [late.reset(seed=0)[0]] + [late.step(a)[0] for a in actions]
    for j in range(len(o_late)):
        src = o_plain[max(j - d, 0)]
        np.testing.assert_array_equal(o_late[j][4:8], src[4:8])
        np.testing.assert_array_equal(o_late[j][8:], o_plain[j][8:])  # reference: current
        np.testing.assert_array_equal(o_late[j][0:2], o_plain[j][8:10] - src[4:6])


def test_noise_is_seeded_and_has_the_given_std():
    sd = (1e-3, 2e-2)
    runs = {}
    for seed in (0, 0, 1):
        e = env("nominal", sensor_noise=sd)
        truth = env("nominal")
        o, _ = e.reset(seed=seed)
        t, _ = truth.reset(seed=seed)
        diffs = [o[4:8] - t[4:8]]
        for _ in range(400):
            o = e.step(np.zeros(2))[0]
            t = truth.step(np.zeros(2))[0]
            diffs.append(o[4:8] - t[4:8])
        runs.setdefault(seed, []).append(np.array(diffs))
    a, b = runs[0]
    assert np.array_equal(a, b) and not np.array_equal(a, runs[1][0])
    std = a.std(axis=0)
    assert std[:2] == pytest.approx([sd[0]] * 2, rel=0.15)
    assert std[2:] == pytest.approx([sd[1]] * 2, rel=0.15)
    # the evaluator's table is the env's stream: four standard normals per sample, in order
    table = Deployment(sensor_noise=sd, noise_seed=0).noise_table(401)
    np.testing.assert_allclose(a, table * np.array([sd[0], sd[0], sd[1], sd[1]]), atol=1e-15)


def test_batch_candidates_share_the_noise():
    sc = short_scenario(0.2)
    x = get_kind("pid").layout.to_vector(PID().params)
    res = evaluate_batch("pid", np.stack([x, x]), sc, "sampled", DT,
                         deployment={"sensor_noise": (1e-3, 1e-2), "noise_seed": 4})
    assert res.iae[0].tolist() == res.iae[1].tolist()


@pytest.mark.parametrize("kw,match", [
    ({"torque_rate_limit": 0.0}, "torque_rate_limit must be"),
    ({"torque_rate_limit": -1.0}, "torque_rate_limit must be"),
    ({"encoder_resolution": -1e-3}, "encoder_resolution must be"),
    ({"encoder_resolution": math.inf}, "encoder_resolution must be"),
    ({"sensor_noise": 0.1}, r"sensor_noise must be \(std of angle"),
    ({"sensor_noise": (0.1, -1.0)}, r"sensor_noise\[1\] must be"),
    ({"delay": -1e-3}, "delay must be"),
    ({"noise_seed": -1}, "noise_seed must be"),
    ({"noise_seed": 1.5}, "noise_seed must be"),
])
def test_bad_conditions_are_refused(kw, match):
    with pytest.raises(ValueError, match=match):
        Deployment(**kw)


def test_bad_uses_are_refused_before_any_work():
    with pytest.raises(ValueError, match="delay must be a whole multiple"):
        env("nominal", delay=1.5e-3)
    with pytest.raises(ValueError, match="need timing='sampled'"):
        evaluate(PID(), "nominal", deployment={"delay": 1e-3})
    with pytest.raises(ValueError, match="deployment keys must be among"):
        evaluate(PID(control_dt=DT), "nominal", timing="sampled", control_dt=DT,
                 deployment={"lag": 1})
    with pytest.raises(ValueError, match="delay must be a whole multiple"):
        evaluate(PID(control_dt=DT), "nominal", timing="sampled", control_dt=DT,
                 deployment={"delay": 1e-4})


def test_tuning_objective_runs_the_conditions():
    import pickle

    from fohflc_gym.objective import ControllerObjective

    sc = short_scenario(0.2)
    f = ControllerObjective("pid", sc, "sampled", DT, deployment=ALL)
    x = get_kind("pid").layout.to_vector(PID().params)
    want = evaluate(PID(control_dt=DT), sc, timing="sampled", control_dt=DT, deployment=ALL)
    assert f(x[None, :])[0] == want.cof
    assert pickle.loads(pickle.dumps(f))(x[None, :])[0] == want.cof  # for process pools
    assert f.describe()["deployment"]["delay"] == 2e-3
    assert "deployment" not in ControllerObjective("pid", sc, "sampled", DT).describe()
    with pytest.raises(ValueError, match="need timing='sampled' and a control_dt"):
        ControllerObjective("pid", sc, deployment=ALL)


def test_continuous_effort_is_the_rk4_step_sum():
    sc = short_scenario(0.05)
    res = evaluate(PID(), sc, return_series=True)  # series every sim_dt: the stage-1 torques
    tau = res.tau[:-1]
    assert res.effort == pytest.approx(np.sum(tau ** 2) * sc.sim_dt, rel=1e-10)
    tv = np.abs(np.diff(np.vstack([np.zeros(2), tau]), axis=0)).sum()
    assert res.torque_variation == pytest.approx(tv, rel=1e-10)


def test_effort_term_and_robust_objective():
    from fohflc_gym.objective import ControllerObjective, ScenarioSetObjective

    scs = [short_scenario(0.2), short_scenario(0.2, "dist-link2")]
    x = get_kind("pid").layout.to_vector(PID().params)[None, :]
    plain = ControllerObjective("pid", scs[0], "sampled", DT)
    sq = ControllerObjective("pid", scs[0], "sampled", DT, effort_weight=1e-3)
    tv = ControllerObjective("pid", scs[0], "sampled", DT, effort_weight=1e-3,
                             effort_measure="variation")
    r = plain.run(x)
    assert sq(x)[0] == r.cof[0] + 1e-3 * r.effort[0]
    assert tv(x)[0] == r.cof[0] + 1e-3 * r.torque_variation[0]
    assert plain.supports_bound and not sq.supports_bound
    assert sq.describe()["effort"] == {"weight": 1e-3, "measure": "squared"}
    with pytest.raises(ValueError, match="effort_measure must be one of"):
        ControllerObjective("pid", scs[0], effort_measure="peak")
    with pytest.raises(ValueError, match="effort_weight must be"):
        ControllerObjective("pid", scs[0], effort_weight=-1.0)
    # mean and worst case over scenarios x noise seeds
    dep = {"sensor_noise": (1e-4, 1e-3)}
    each = [ControllerObjective("pid", sc, "sampled", DT, deployment={**dep, "noise_seed": s})(x)[0]
            for sc in scs for s in (0, 1)]
    mean = ScenarioSetObjective("pid", scs, "mean", (0, 1), timing="sampled", control_dt=DT,
                                deployment=dep)
    worst = ScenarioSetObjective("pid", scs, "max", (0, 1), timing="sampled", control_dt=DT,
                                 deployment=dep)
    assert mean(x)[0] == pytest.approx(np.mean(each), rel=1e-15) and worst(x)[0] == max(each)
    assert len(set(each)) == 4  # seeds and scenarios all differ
    assert mean.bounds.shape == (6, 2) and len(mean.describe()["parts"]) == 2
    with pytest.raises(ValueError, match="aggregate must be one of"):
        ScenarioSetObjective("pid", scs, "median")
