import json

import numpy as np
import pytest

from fohflc_gym.disturbance import Disturbance
from fohflc_gym.payload import PayloadSchedule
from fohflc_gym.scenarios import SCENARIOS, Scenario, get_scenario
from fohflc_gym.trajectory import Trajectory


def test_trajectory_meets_via_points_with_zero_end_velocities():
    tr = Trajectory()
    q, qd, qdd = tr([0.0, 2.0, 4.0])
    np.testing.assert_allclose(q, [[0, 0], [1, 2], [0.5, 4]], atol=1e-15)
    np.testing.assert_allclose(qd, 0.0, atol=1e-15)
    # Continuous position and velocity across the via-point; acceleration of eq. 17 by finite
    # differences of the velocity.
    t = np.linspace(0.01, 3.99, 1000)  # avoids t = 2 s, where the acceleration jumps
    q, qd, qdd = tr(t)
    h = 1e-6
    np.testing.assert_allclose((tr(t + h)[0] - tr(t - h)[0]) / (2 * h), qd, atol=1e-6)
    np.testing.assert_allclose((tr(t + h)[1] - tr(t - h)[1]) / (2 * h), qdd, atol=1e-5)
    qa, _, _ = tr([2.0 - 1e-9, 2.0 + 1e-9])
    np.testing.assert_allclose(qa[0], qa[1], atol=1e-8)
    # The cubic peaks at mid-segment: theta2 rate 1.5 rad/s at t = 1 s (2 rad in 2 s).
    assert tr(1.0)[1][1] == pytest.approx(1.5)
    with pytest.raises(ValueError, match="strictly increasing"):
        Trajectory(times=(0.0, 2.0, 2.0), positions=((0, 0), (1, 1), (2, 2)))


def test_payload_schedules():
    st = PayloadSchedule.staircase()
    np.testing.assert_allclose(st([0.0, 0.99, 1.0, 2.5, 3.0, 4.0]),
                               [0.56699, 0.56699, 0.42524, 0.28349, 0.14174, 0.14174])
    ramp = PayloadSchedule.ramp()
    assert ramp(2.0) == pytest.approx(0.5 * (0.56699 + 0.14174))
    assert PayloadSchedule.constant(0.3)(3.7) == 0.3
    with pytest.raises(ValueError, match="payload"):
        PayloadSchedule.from_name("sawtooth")
    with pytest.raises(ValueError, match=">= 0 kg"):
        PayloadSchedule((0.0,), (-0.1,))


def test_sixteen_scenarios_differ_as_specified():
    assert len(SCENARIOS) == 16
    nom = SCENARIOS["nominal"]
    base = nom.plant_params()
    for name, sc in SCENARIOS.items():
        assert sc.name == name and sc.duration == 4.0 and sc.sim_dt == 1e-4
        assert sc.n_steps == 40000
        p = sc.plant_params()
        changed = {k for k in ("m1", "m2", "b11", "b21") if getattr(p, k) != getattr(base, k)}
        if name.startswith("dist-"):
            assert not changed
            assert sc.disturbance.amplitude == 1.0 and sc.disturbance.omega == 25.0
            want = {"dist-link1": (1,), "dist-link2": (2,), "dist-both": (1, 2)}[name]
            assert sc.disturbance.links == want
        elif name != "nominal":
            keys = {"m1": {"m1"}, "m2": {"m2"}, "m1m2": {"m1", "m2"}, "b11": {"b11"},
                    "b21": {"b21"}, "b11b21": {"b11", "b21"}}[name[:-3]]
            assert changed == keys
            factor = 0.95 if name[-3] == "-" else 1.05
            for k in keys:
                assert getattr(p, k) == pytest.approx(getattr(base, k) * factor)
            assert sc.disturbance.amplitude == 0.0
        assert sc.payload == nom.payload and sc.trajectory == nom.trajectory
    assert Disturbance(1.0, 25.0, (1, 2))(np.pi / 50)[1] == pytest.approx(1.0)


def test_scenario_json_round_trip_and_lookup():
    for sc in SCENARIOS.values():
        back = Scenario.from_json(sc.to_json())
        assert back == sc
        json.loads(sc.to_json())
    assert get_scenario("m1+5%") is SCENARIOS["m1+5%"]
    with pytest.raises(ValueError, match="nominal"):
        get_scenario("nominall")
    with pytest.raises(ValueError, match="sim_dt"):
        Scenario("x", sim_dt=-1e-4)
    with pytest.raises(ValueError, match="whole multiple"):
        Scenario("x", sim_dt=3e-4 * 1.0001)


# --- the held-out family and the noise-seed blocks ----------------------------------------------

def _training_episode_sets():
    """What tuning and training see: trajectories, start states, noise seeds (seeds < 1000)."""
    from fohflc_gym import scenarios as S

    trajectories = {sc.trajectory for sc in SCENARIOS.values()}
    starts = {(0.0, 0.0, 0.0, 0.0)}  # every env reset and tune starts at rest at the reference
    seeds = set(range(S.SEED_BLOCK))  # tuning noise = tuning seed; training arms' run seeds
    seeds |= {S.TRAINING_EVAL_NOISE_OFFSET + s for s in range(S.SEED_BLOCK)}
    return trajectories, starts, seeds


def _heldout_overlaps(cases):
    """Each way a held-out case meets training, validation or the judged episodes."""
    from fohflc_gym import scenarios as S

    trajectories, starts, seeds = _training_episode_sets()
    val = [p for kind in S.VALIDATION_SETS for p in S.validation_pairs(kind, 1000)]
    val_seeds = {s for _, s in val}
    judged_seeds = {s for _, s in S.judged_pairs()}
    out = []
    for c in cases:
        if c.scenario.trajectory in trajectories:
            out.append((c.scenario.name, "trajectory"))
        if tuple(c.x0) in starts:  # validation starts where training does
            out.append((c.scenario.name, "start state"))
        if c.noise_seed in seeds | val_seeds | judged_seeds:
            out.append((c.scenario.name, f"noise seed {c.noise_seed}"))
        if c.scenario.payload in {sc.payload for sc in SCENARIOS.values()}:
            out.append((c.scenario.name, "payload"))
        dists = {sc.disturbance for sc in SCENARIOS.values()}
        if c.scenario.disturbance in dists - {Disturbance()}:
            out.append((c.scenario.name, "disturbance"))
    return out


def test_heldout_family_shares_nothing_with_training_validation_or_judged():
    from fohflc_gym.scenarios import heldout_family

    cases = heldout_family(n_noise_seeds=20)
    assert len(cases) == 160 and len({c.noise_seed for c in cases}) == 160
    assert _heldout_overlaps(cases) == []
    # each start state is 0.05 rad off the reference's start (0, 0) on at least one joint
    for c in cases:
        ref0 = np.asarray(c.scenario.trajectory.positions[0])
        assert np.max(np.abs(np.asarray(c.x0[:2]) - ref0)) == pytest.approx(0.05)


def test_heldout_overlap_check_catches_a_leak():
    """The check above fails when a case reuses the training's trajectory, start or a seed."""
    import dataclasses

    from fohflc_gym.scenarios import JUDGED_NOISE_OFFSET, heldout_family

    c = heldout_family()[0]
    leaks = [dataclasses.replace(c, scenario=c.scenario.replace(trajectory=Trajectory())),
             dataclasses.replace(c, x0=(0.0, 0.0, 0.0, 0.0)),
             dataclasses.replace(c, noise_seed=JUDGED_NOISE_OFFSET + 3),
             dataclasses.replace(c, noise_seed=20_005)]
    found = [_heldout_overlaps([leak]) for leak in leaks]
    assert [f[0][1] for f in found] == ["trajectory", "start state", "noise seed 1003",
                                       "noise seed 20005"]


def test_judged_offset_is_the_deployment_studys():
    from fohflc.studies.toolkit import EVAL_NOISE_OFFSET
    from fohflc_gym.scenarios import JUDGED_NOISE_OFFSET, judged_pairs

    assert JUDGED_NOISE_OFFSET == EVAL_NOISE_OFFSET
    assert ("nominal", EVAL_NOISE_OFFSET + 4) in judged_pairs(range(5))
    assert len(judged_pairs(range(5))) == 16 * 5


@pytest.mark.parametrize("kind", ["heldout-noise", "family-noise"])
def test_validation_pairs_are_never_judged(kind):
    from fohflc_gym.scenarios import judged_pairs, validation_pairs

    pairs = validation_pairs(kind, 1000)
    assert len(set(pairs)) == 1000
    assert not set(pairs) & judged_pairs()
    assert all(name in SCENARIOS for name, _ in pairs)
    assert len(validation_pairs(kind)) >= 10
    if kind == "heldout-noise":
        assert {n for n, _ in pairs} == {"nominal"}
    else:
        assert {n for n, _ in validation_pairs(kind, 16)} == set(SCENARIOS)


@pytest.mark.parametrize("call", [
    lambda S: S.validation_pairs("nominal"), lambda S: S.validation_pairs(n_episodes=9),
    lambda S: S.validation_pairs(n_episodes=True), lambda S: S.heldout_family(0),
    lambda S: S.heldout_family(126), lambda S: S.judged_pairs([1000]),
    lambda S: S.judged_pairs([1.0])])
def test_seed_helpers_refuse_bad_input(call):
    from fohflc_gym import scenarios as S

    with pytest.raises(ValueError, match="validation|n_episodes|n_noise_seeds|seeds"):
        call(S)


def test_heldout_cases_reset_the_env_where_they_say():
    import gymnasium as gym

    import fohflc_gym  # noqa: F401
    from fohflc_gym.scenarios import heldout_family

    env = gym.make("fohflc_gym/TwoLinkArm-v0", control_dt=0.01)
    for c in heldout_family()[:3]:
        env.reset(**c.reset_kwargs())
        np.testing.assert_array_equal(env.unwrapped.state, c.x0)
        for _ in range(3):
            env.step(np.zeros(2))
    env.close()


def test_scenario_json_keeps_the_trajectory_kind():
    sc = Scenario("q", trajectory=Trajectory(kind="quintic"))
    assert Scenario.from_json(sc.to_json()).trajectory.kind == "quintic"
