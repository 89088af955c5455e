"""The native vector env under deployment conditions and scenario distributions (issue 18):
every copy is a ``TwoLinkArm-v0`` with the same conditions, its own noise stream and delay
buffer, its own episode scenario; seeds from one ``SeedSequence``."""

from __future__ import annotations

import numpy as np
import pytest
from _helpers import lockstep

from fohflc_gym.deployment import Deployment
from fohflc_gym.envs import TwoLinkArmEnv, TwoLinkArmVectorEnv
from fohflc_gym.envs.two_link_arm_vector import (
    RANDOMIZE_KEYS,
    randomized_scenario,
    sub_env_generators,
)
from fohflc_gym.plant import M1, M2
from fohflc_gym.scenarios import PAPER_PLANT, get_scenario

CDT = 0.01
#: short episodes (30 steps), so a 70-step run crosses two autoresets per copy
NAMES = ("nominal", "m1+5%", "b21-5%", "dist-both")
SHORT = [get_scenario(n).replace(duration=0.3) for n in NAMES]

CONDITIONS = {
    "industrial": dict(deployment="industrial"),
    "hobby": dict(deployment={"profile": "hobby", "delay": 3 * CDT}),
    "individual": dict(torque_rate_limit=500.0, encoder_resolution=1e-3,
                       sensor_noise=(2e-3, 5e-2), delay=2 * CDT),
}


def _base_of(name: str):
    return next(sc for sc in SHORT if sc.name == name.split("~")[0])


def _episode_scenario(info, i):
    sc = _base_of(info["scenario"][i])
    factors = {k: float(v[i]) for k, v in info.get("factors", {}).items()}
    return randomized_scenario(sc, factors) if factors else sc


@pytest.mark.parametrize("cond", list(CONDITIONS))
@pytest.mark.parametrize("randomize", [None, {"payload": (0.5, 1.5), "m1": (0.9, 1.1),
                                              "b11": (0.5, 2.0), "disturbance": (0.0, 2.0)}])
def test_each_copy_is_a_single_env_with_its_own_stream(cond, randomize):
    """Copy i equals a TwoLinkArm-v0 with the same conditions and episode scenarios, fed the same
    actions and drawing from the i-th child of SeedSequence(seed): observations, applied
    torques, rewards, IAE (to 1e-12; in fact bit for bit), across autoresets."""
    n, seed = 3, 7
    kw = dict(control_dt=CDT, reset_noise_scale=0.01, torque_limit=15.0)
    vec = TwoLinkArmVectorEnv(n, scenarios=SHORT, randomize=randomize, **kw, **CONDITIONS[cond])
    dep = vec.deployment
    assert not dep.ideal and dep.delay > 0
    if cond == "industrial":
        assert dep == Deployment.from_profile("industrial", CDT)
    vobs, vinfo = vec.reset(seed=seed)
    singles = []
    for i, (noise_rng, _) in enumerate(sub_env_generators(seed, n)):
        e = TwoLinkArmEnv(scenario=_episode_scenario(vinfo, i), **kw, **dep.env_kwargs())
        e.np_random = noise_rng
        singles.append(e)
        o, _ = e.reset()
        np.testing.assert_allclose(vobs[i], o, rtol=0, atol=1e-12)
    actions = np.random.default_rng(0).uniform(-20, 20, (70, n, 2))
    resets = 0
    for i, (vo, vr, vte, vtr, vinfo), (o, r, te, tr, info), reset in lockstep(
            vec, singles, actions, lambda infos, i: {"scenario": _episode_scenario(infos, i)}):
        resets += reset
        np.testing.assert_allclose(vo, o, rtol=0, atol=1e-12)
        np.testing.assert_allclose(vinfo["torque"][i], info["torque"], rtol=0, atol=1e-12)
        np.testing.assert_allclose(vinfo["iae"][i], info["iae"], rtol=0, atol=1e-12)
        assert vr == pytest.approx(r, rel=1e-12, abs=1e-15)
        assert (vte, vtr) == (te, tr)
    assert resets >= 2 * n


def test_the_slew_limit_and_delay_act_on_each_copy():
    vec = TwoLinkArmVectorEnv(2, control_dt=CDT, torque_rate_limit=100.0, delay=2 * CDT)
    vec.reset(seed=0)
    _, _, _, _, info = vec.step(np.array([[20.0, -20.0], [5.0, 0.0]]))
    np.testing.assert_array_equal(info["torque"], [[1.0, -1.0], [1.0, 0.0]])  # 100 N m/s x 10 ms
    # the observation two steps late: still the initial state after the first step
    obs, *_ = vec.step(np.zeros((2, 2)))
    np.testing.assert_array_equal(obs[:, 4:8], 0.0)
    obs, *_ = vec.step(np.zeros((2, 2)))
    assert np.all(obs[:, 6] != 0.0)


def test_seeds_share_no_stream_and_copies_are_independent():
    def noise(seed, n=3):
        vec = TwoLinkArmVectorEnv(n, control_dt=CDT, sensor_noise=(1e-3, 1e-2))
        obs, _ = vec.reset(seed=seed)
        return obs[:, 4:8]  # at rest on the reference: the measured values are the noise alone

    a, b = noise(0), noise(1)
    assert not np.array_equal(a, noise(2))
    assert np.array_equal(a, noise(0))
    # s + i seeding would make run 0's copy 1 run 1's copy 0
    for i in range(3):
        for j in range(3):
            assert not np.any(a[i] == b[j])
    assert len({tuple(r) for r in a}) == 3
    # a copy's stream does not depend on how many copies there are
    np.testing.assert_array_equal(noise(0, 1)[0], a[0])
    # the draw is a Generator on the i-th child of SeedSequence(seed), scaled by the std
    child = np.random.SeedSequence(0).spawn(3)[2]
    z = np.random.Generator(np.random.PCG64(child)).standard_normal(4)
    np.testing.assert_allclose(a[2], z * [1e-3, 1e-3, 1e-2, 1e-2], rtol=1e-15)


def test_list_seeds_are_single_env_seeds():
    from gymnasium.utils import seeding

    vec = TwoLinkArmVectorEnv(2, control_dt=CDT, sensor_noise=(1e-3, 1e-2))
    obs, _ = vec.reset(seed=[5, 9])
    z = seeding.np_random(9)[0].standard_normal(4)
    np.testing.assert_allclose(obs[1, 4:8], z * [1e-3, 1e-3, 1e-2, 1e-2], rtol=1e-15)


def test_the_scenario_draw_covers_the_list_and_is_recorded():
    vec = TwoLinkArmVectorEnv(8, control_dt=0.1, scenarios=SHORT, autoreset_mode="same_step")
    _, info = vec.reset(seed=3)
    seen = set(info["scenario"])
    finals = 0
    for _ in range(30):  # 3 steps per episode: 10 episodes per copy
        _, _, te, tr, info = vec.step(np.zeros((8, 2)))
        seen |= set(info["scenario"])
        if "final_info" in info:
            finals += int(info["_final_info"].sum())
            assert set(info["final_info"]["scenario"][info["_final_info"]]) <= set(NAMES)
    assert seen == set(NAMES)
    assert finals == 80
    # every copy its own plant: the tables of one step differ between scenarios
    assert vec.scenarios[NAMES.index("m1+5%")].plant_params().m1 == pytest.approx(
        1.05 * PAPER_PLANT.m1)
    # "all": the paper's 16
    assert len(TwoLinkArmVectorEnv(1, scenarios="all").scenarios) == 16


def test_randomisation_within_the_ranges_changes_the_plant():
    ranges = {"payload": (0.5, 1.5), "m1": (0.9, 1.1), "m2": (1.2, 1.3), "disturbance": (2, 3)}
    vec = TwoLinkArmVectorEnv(6, control_dt=0.1, scenario=SHORT[3], randomize=ranges)
    _, info = vec.reset(seed=0)
    f = info["factors"]
    assert list(f) == [k for k in RANDOMIZE_KEYS if k in ranges]  # a fixed draw order
    for k, (lo, hi) in ranges.items():
        assert np.all((lo <= f[k]) & (f[k] <= hi)) and len(set(f[k])) == 6
    plant, pay, dist, _ = vec._T
    np.testing.assert_allclose(plant[:, M1], PAPER_PLANT.m1 * f["m1"], rtol=1e-15)
    np.testing.assert_allclose(plant[:, M2], PAPER_PLANT.m2 * f["m2"], rtol=1e-15)
    np.testing.assert_allclose(dist[:, 0], 1.0 * f["disturbance"], rtol=1e-15)
    staircase = np.asarray(get_scenario("nominal").payload.values)
    np.testing.assert_allclose(pay[:, 2 + len(staircase):2 + 2 * len(staircase)],
                               f["payload"][:, None] * staircase, rtol=1e-15)
    assert all(name == "dist-both~randomized" for name in info["scenario"])
    # a new episode, new factors
    _, info2 = vec.reset()
    assert not np.any(info2["factors"]["m1"] == f["m1"])


def test_the_noise_does_not_depend_on_the_scenario_distribution():
    kw = dict(control_dt=CDT, sensor_noise=(1e-3, 1e-2))
    a, _ = TwoLinkArmVectorEnv(3, **kw).reset(seed=4)
    b, _ = TwoLinkArmVectorEnv(3, scenarios=SHORT, randomize={"m2": (0.5, 2)}, **kw).reset(
        seed=4)
    np.testing.assert_array_equal(a[:, 4:8], b[:, 4:8])


@pytest.mark.parametrize("kwargs, match", [
    (dict(randomize={"mass": (0.9, 1.1)}), r"randomize keys must be among"),
    (dict(randomize={"m1": (1.1, 0.9)}), r"randomize\['m1'\] must have low <= high"),
    (dict(randomize={"m1": (0.0, 1.1)}), r"randomize\['m1'\]\[0\] must be"),
    (dict(randomize={"m1": 1.1}), r"randomize\['m1'\] must be \(low, high\)"),
    (dict(randomize={}), r"randomize must be a non-empty dict"),
    (dict(scenarios=[]), r"scenarios must be 'all' or a non-empty list"),
    (dict(scenarios="nominal"), r"scenarios must be 'all' or a list"),
    (dict(scenarios=["nominal", "bogus"]), r"scenarios\[1\] must be a Scenario or one of"),
    (dict(scenarios=[SHORT[0], "nominal"]), r"scenarios must share one duration"),
    (dict(deployment="industrial", delay=0.01), r"deployment= and the individual conditions"),
    (dict(deployment="lab"), r"profile must be one of"),
    (dict(delay=0.015), r"delay"),
    (dict(sensor_noise=(-1.0, 0.0)), r"sensor_noise\[0\]"),
])
def test_bad_conditions_are_refused_naming_the_argument(kwargs, match):
    with pytest.raises(ValueError, match=match):
        TwoLinkArmVectorEnv(2, control_dt=CDT, **kwargs)


def test_a_refused_reset_changes_nothing():
    vec = TwoLinkArmVectorEnv(2, control_dt=CDT, scenarios=SHORT, sensor_noise=(1e-3, 1e-2))
    obs, _ = vec.reset(seed=1)
    for bad in ({"seed": 2, "options": {"scenario": "nominal"}}, {"seed": -1},
                {"seed": [1, 2, 3]}):
        with pytest.raises(ValueError, match="options\\['scenario'\\]|seed must be"):
            vec.reset(**bad)
    ref = TwoLinkArmVectorEnv(2, control_dt=CDT, scenarios=SHORT, sensor_noise=(1e-3, 1e-2))
    ref.reset(seed=1)
    a = np.ones((2, 2))
    np.testing.assert_array_equal(vec.step(a)[0], ref.step(a)[0])


def test_make_vec_env_passes_the_conditions_through():
    pytest.importorskip("stable_baselines3")
    from agents.rl import make_vec_env

    venv = make_vec_env(3, control_dt=CDT, seed=5, deployment="industrial", scenarios=SHORT,
                        randomize={"payload": (0.5, 1.5)}, reward_scale=1.0, monitor=False)
    ref = TwoLinkArmVectorEnv(3, control_dt=CDT, deployment="industrial", scenarios=SHORT,
                              randomize={"payload": (0.5, 1.5)}, autoreset_mode="same_step")
    np.testing.assert_array_equal(venv.reset(), ref.reset(seed=5)[0])
    a = np.full((3, 2), 2.0, dtype=np.float32)
    obs, rew, _, infos = venv.step(a)
    robs, rrew, *_, rinfo = ref.step(a)
    np.testing.assert_array_equal(obs, robs)
    assert venv.venv.deployment == Deployment.from_profile("industrial", CDT)
    assert [d["scenario"] for d in infos] == list(rinfo["scenario"])
    assert infos[0]["factors"]["payload"] == rinfo["factors"]["payload"][0]
    np.testing.assert_array_equal(infos[1]["torque"], rinfo["torque"][1])
    with pytest.raises(ValueError, match=r"randomize keys must be among"):
        make_vec_env(2, control_dt=CDT, randomize={"gravity": (0.9, 1.1)})


# -- fohflc train-rl under the conditions -------------------------------------------------------

@pytest.mark.slow
def test_train_rl_trains_under_the_conditions_and_records_them(tmp_path, monkeypatch):
    """A few hundred steps of SAC through ``fohflc.cli.main``: the training arms had the
    profile, the scenario list and the randomisation, and the records (train.json, the zips,
    fohflc evaluate's) say so."""
    import json
    import warnings

    pytest.importorskip("stable_baselines3")
    import yaml

    from agents.rl import policies, train
    from fohflc.cli import main

    seen = {}
    real = train.make_arm_vec_env

    def spy(n_envs, env_kwargs, backend="native", conditions=None, *rest):
        venv = real(n_envs, env_kwargs, backend, conditions, *rest)
        seen.setdefault(backend, venv)
        return venv

    monkeypatch.setattr(train, "make_arm_vec_env", spy)
    yml = tmp_path / "sac.yml"
    yml.write_text(yaml.safe_dump({"fohflc_gym/TwoLinkArm-v0": {
        "n_timesteps": 300, "policy": "MlpPolicy", "n_envs": 2, "reward_scale": 100.0,
        "env_kwargs": {"control_dt": 0.01}, "learning_starts": 100, "batch_size": 32,
        "buffer_size": 1000, "policy_kwargs": {"net_arch": [16, 16]}}}))
    out = tmp_path / "run"
    argv = ["train-rl", "--algo", "sac", "--timesteps", "300", "--hyperparams", str(yml),
            "--out", str(out), "--no-tensorboard", "--no-progress-bar", "--eval-freq", "200",
            "--profile", "industrial", "--delay", "0.02", "--scenarios", "nominal", "dist-both",
            "m1+5%", "--randomize", "payload=0.5:1.5", "m1=0.9:1.1"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        assert main(argv) == 0
    native = seen["native"].venv  # the ArmVecEnv's TwoLinkArmVectorEnv
    dep = Deployment.resolve({"profile": "industrial", "delay": 0.02}, 0.01)
    assert native.deployment == dep
    assert [sc.name for sc in native.scenarios] == ["nominal", "dist-both", "m1+5%"]
    assert native.randomize == (("m1", 0.9, 1.1), ("payload", 0.5, 1.5))
    # the eval env: nominal under the same deployment
    assert seen["dummy"].envs[0].unwrapped.config.deployment == dep
    rec = json.loads((out / "train.json").read_text())
    under = rec["trained_under"]
    assert under["profile"] == "industrial" and under["deployment"]["delay"] == 0.02
    assert under["deployment"]["encoder_resolution"] == dep.encoder_resolution
    assert under["scenarios"] == ["nominal", "dist-both", "m1+5%"]
    assert under["randomize"] == {"m1": [0.9, 1.1], "payload": [0.5, 1.5]}
    assert rec["provenance"]["conditions"]["trained_under"] == under
    for z in ("sac.zip", "best_model.zip"):
        assert policies.inspect_model(out / z).meta["trained_under"] == under
    ev = tmp_path / "ev"
    assert main(["evaluate", "--policy", str(out / "sac.zip"), "--scenarios", "nominal",
                 "--out", str(ev), "--plots", "none", "--no-reference",
                 "--no-progress-bar"]) == 0
    assert "trained under profile industrial" in (ev / "sac.md").read_text()
    meta = json.loads((ev / "evaluation.json").read_text())["policies"][0]["meta"]
    assert meta["trained_under"] == under


@pytest.mark.parametrize("extra, match", [
    (["--scenarios", "nominal", "bogus"], r"--scenarios takes 'all' or names"),
    (["--randomize", "payload=1.5"], r"--randomize takes KEY=LO:HI"),
    (["--randomize", "mass=0.5:1.5"], r"--randomize takes KEY=LO:HI"),
    (["--randomize", "m1=1.1:0.9"], r"randomize\['m1'\] must have low <= high"),
    (["--noise-seed", "3"], r"--noise-seed does not apply to train-rl"),
    (["--scenarios", "all", "--vec-env", "dummy"], r"need the native vector env"),
    (["--delay", "0.015"], r"delay"),
])
def test_train_rl_refuses_bad_conditions_before_any_work(tmp_path, extra, match):
    pytest.importorskip("stable_baselines3")
    from fohflc.cli import build_parser, main

    out = tmp_path / "run"
    args = build_parser().parse_args(["train-rl", "--algo", "sac", "--timesteps", "10",
                                      "--out", str(out), *extra])
    with pytest.raises(ValueError, match=match):
        args.func(args)
    assert not out.exists()
    assert main(["train-rl", "--algo", "sac", "--timesteps", "10", "--out", str(out),
                 *extra]) == 2
    assert not out.exists()
