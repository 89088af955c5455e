"""RL baselines (agents.rl): hyperparameters, the SB3 VecEnv adapter, residual control, training
from the CLI, loading, evaluation tables and the shipped models."""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("yaml")

import fohflc_gym  # noqa: E402, F401
from agents.evaluation import evaluate_policies, parse_scenarios  # noqa: E402
from agents.rl.config import ALGOS, ENV_ID, load_hyperparams, parse_section  # noqa: E402
from agents.rl.policies import (  # noqa: E402
    MODELS_DIR,
    SHIPPED,
    classical_policy,
    inspect_model,
    load_learned,
)
from agents.rl.vec_env import ArmVecEnv, ResidualVecEnv  # noqa: E402
from fohflc import rl as rl_cli  # noqa: E402  (the RL subcommands moved to the front end)
from fohflc_gym.scenarios import SCENARIOS  # noqa: E402

ASINH = {"e": 0.01, "de": 0.1, "q": 1.0, "dq": 1.0, "q_ref": 1.0, "dq_ref": 1.0, "ddq_ref": 1.0,
         "t": 1.0}
# Each algorithm's tiny run covers another observation pipeline: asinh map only (SAC),
# running VecNormalize only (TD3), asinh map with reward normalisation (PPO).
TINY = {
    "sac": {"normalize": False, "obs_asinh_scale": ASINH, "learning_starts": 500,
            "batch_size": 64, "buffer_size": 5000, "train_freq": 4,
            "policy_kwargs": {"net_arch": [32, 32]}},
    "td3": {"learning_starts": 500, "batch_size": 64, "buffer_size": 5000, "train_freq": 4,
            "noise_type": "normal", "noise_std": 0.1,
            "policy_kwargs": {"net_arch": [32, 32]}},
    "ppo": {"normalize": {"norm_obs": False, "norm_reward": True}, "obs_asinh_scale": ASINH,
            "n_envs": 4, "n_steps": 256, "batch_size": 256, "n_epochs": 2,
            "policy_kwargs": {"net_arch": [32, 32]}},
}


def tiny_yaml(tmp_path: Path, algo: str) -> Path:
    import yaml

    section = {"n_timesteps": 1000, "policy": "MlpPolicy", "n_envs": 1,
               "normalize": {"norm_obs": True, "norm_reward": False},
               "env_kwargs": {"control_dt": 0.01}, "reward_scale": 100.0, **TINY[algo]}
    path = tmp_path / f"{algo}_tiny.yml"
    path.write_text(yaml.safe_dump({ENV_ID: section, ENV_ID + "/residual":
                                    {"residual_scale": 2.0}}))
    return path


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="fohflc")
    sub = p.add_subparsers(dest="command", required=True)
    rl_cli.add_subcommands(sub)
    return p


def run_cli(*argv: str) -> int:
    args = parser().parse_args(list(argv))
    return args.func(args)


def has_shipped() -> bool:
    return all((MODELS_DIR / f).is_file() for f in SHIPPED.values())


# -- hyperparameters ----------------------------------------------------------------------------

@pytest.mark.parametrize("algo", ALGOS)
def test_shipped_hyperparams_are_zoo_style(algo):
    hp = load_hyperparams(algo)
    assert hp.n_timesteps > 0 and hp.n_envs >= 1 and hp.policy == "MlpPolicy"
    assert hp.env_kwargs["control_dt"] == 0.01
    assert "net_arch" in hp.policy_kwargs
    assert hp.obs_asinh_scale is not None and hp.obs_asinh_scale["e"] == 0.01
    res = load_hyperparams(algo, residual=True)
    assert res.residual_scale > 0


@pytest.mark.parametrize("residual", [False, True])
def test_td3_exploration_torque_noise_is_a_tenth_of_the_bound(residual):
    """SB3 adds the action noise in normalised units, so the shipped ``noise_std`` must be a
    fraction of the bound: measured on the torques TD3 explores with, it is 2 N m of the 20 N m
    clip (0.5 N m of the 5 N m residual) and almost never saturates. The 2.0 that td3.yml
    held until 2026-12-24 gave 17 N m after the clip, 60 % of the torques at the bound."""
    from stable_baselines3 import TD3

    from agents.rl.train import _action_noise

    hp = load_hyperparams("td3", residual=residual)
    assert hp.noise_type == "normal"
    bound = hp.action_bound
    env = gym.make(ENV_ID, control_dt=0.01, torque_limit=bound)
    model = TD3("MlpPolicy", env, action_noise=_action_noise(hp, env.action_space),
                learning_starts=0, seed=0)
    obs, _ = env.reset(seed=0)
    model._last_obs = obs[None]
    det, _ = model.predict(obs, deterministic=True)
    acts = np.array([model._sample_action(0, model.action_noise, 1)[0][0]
                     for _ in range(2000)])
    std = (acts - det).std(axis=0)  # [N m]
    np.testing.assert_allclose(std, 0.1 * bound, rtol=0.1)
    assert np.mean(np.abs(acts) >= bound * (1 - 1e-6)) < 0.01


def test_hyperparams_errors(tmp_path):
    with pytest.raises(ValueError, match="unknown algorithm 'dqn'"):
        load_hyperparams("dqn")
    with pytest.raises(ValueError, match="YAML mapping"):
        parse_section("sac", {"n_timesteps": 10, "policy_kwargs": [64]})
    with pytest.raises(ValueError, match="not allowed"):  # the Zoo's strings are read as data
        parse_section("sac", {"n_timesteps": 10, "policy_kwargs": "__import__('os')"})
    with pytest.raises(ValueError, match="n_timesteps"):
        parse_section("sac", {"policy": "MlpPolicy"})
    with pytest.raises(ValueError, match="missing"):
        parse_section("sac", {"n_timesteps": 10, "obs_asinh_scale": {"e": 0.01}})
    with pytest.raises(ValueError, match="does not exist"):
        load_hyperparams("sac", tmp_path / "nope.yml")


# -- the VecEnv adapter -------------------------------------------------------------------------

def _play(venv, actions):
    venv.seed(3)
    rows = [venv.reset()]
    out = []
    for a in actions:
        obs, rew, done, infos = venv.step(a)
        rows.append(obs)
        out.append((rew, done, [i.get("TimeLimit.truncated") for i in infos],
                    [i.get("terminal_observation") for i in infos]))
    return rows, out


def test_asinh_observation_map():
    from agents.rl.vec_env import AsinhObservation, asinh_scales

    scale = asinh_scales(ASINH)
    assert scale.shape == (15,) and scale[0] == 0.01 and scale[2] == 0.1 and scale[14] == 1.0
    raw = ArmVecEnv(1, control_dt=0.01)
    raw.seed(0)
    venv = AsinhObservation(ArmVecEnv(1, control_dt=0.01), scale)
    venv.seed(0)
    np.testing.assert_allclose(venv.reset(), np.arcsinh(raw.reset() / scale))
    a = np.array([[3.0, -1.0]])
    np.testing.assert_allclose(venv.step(a)[0], np.arcsinh(raw.step(a)[0] / scale))


@pytest.mark.parametrize("kwargs", [{"control_dt": 0.01},
                                    {"control_dt": 0.01, "max_rate": 3.0}])
def test_adapter_matches_dummy_vec_env(kwargs):
    """Same seeds and actions: the native adapter gives DummyVecEnv's observations, rewards,
    dones, truncation flags and terminal observations, across autoresets (time limit at step 400,
    or divergence with a low max_rate)."""
    from stable_baselines3.common.vec_env import DummyVecEnv

    rng = np.random.default_rng(0)
    actions = rng.uniform(-20, 20, (430, 2, 2)).astype(np.float32)
    native = ArmVecEnv(2, **kwargs)
    dummy = DummyVecEnv([lambda: gym.make(ENV_ID, **kwargs) for _ in range(2)])
    obs_n, out_n = _play(native, actions)
    obs_d, out_d = _play(dummy, actions)
    np.testing.assert_array_equal(np.array(obs_n), np.array(obs_d))
    n_done = 0
    for (rn, dn, tn, fn), (rd, dd, td, fd) in zip(out_n, out_d, strict=True):
        np.testing.assert_array_equal(rn, rd)
        np.testing.assert_array_equal(dn, dd)
        assert tn == td
        for a, b in zip(fn, fd, strict=True):
            assert (a is None) == (b is None)
            if a is not None:
                np.testing.assert_array_equal(a, b)
                n_done += 1
    assert n_done >= 2
    truncs = [t for _, d, tt, _ in out_n for t, dd in zip(tt, d, strict=True) if dd]
    if "max_rate" in kwargs:
        assert truncs and not any(truncs)   # divergence: terminated, not truncated
    else:
        assert truncs and all(truncs)       # the 4 s limit: truncated -> bootstrap


# -- residual control ---------------------------------------------------------------------------

class _Recorder:
    """Wraps a VecEnv and records the actions that reach it."""

    def __init__(self, venv):
        from stable_baselines3.common.vec_env import VecEnvWrapper

        class Rec(VecEnvWrapper):
            def reset(self_):
                return self_.venv.reset()

            def step_async(self_, actions):
                self.actions.append(np.array(actions, dtype=np.float64))
                self_.venv.step_async(actions)

            def step_wait(self_):
                return self_.venv.step_wait()

        self.actions: list[np.ndarray] = []
        self.venv = Rec(venv)


@pytest.mark.parametrize("kind", ["fohflc", "pid"])
def test_residual_adds_exactly_the_base_torque(kind):
    base = classical_policy(kind, 0.01, "tuned")
    ref = classical_policy(kind, 0.01, "tuned")
    rec = _Recorder(ArmVecEnv(2, control_dt=0.01))
    venv = ResidualVecEnv(rec.venv, base, residual_scale=2.0)
    assert venv.action_space.high.tolist() == [2.0, 2.0]
    obs = venv.reset()
    rng = np.random.default_rng(1)
    for k in range(410):  # crosses the autoreset at step 400
        a = rng.uniform(-3, 3, (2, 2))
        a[0] = 0.0 if k % 2 else a[0]
        expected = ref.predict(obs)[0] + np.clip(a, -2.0, 2.0)
        obs, _, _, _ = venv.step(a)
        np.testing.assert_array_equal(rec.actions[-1], expected)


def test_classical_sampled_evaluation_equals_env_rollout():
    """The comparison runs classical controllers in the compiled evaluator: the same numbers as
    stepping TwoLinkArm-v0 with the policy at the same control_dt and torque clip."""
    from fohflc_gym.episode import rollout
    from fohflc_gym.evaluate import evaluate

    ctrl = classical_policy("fohflc", 0.01, "tuned")
    for sc in ("nominal", "dist-both"):
        res = evaluate(ctrl, sc, timing="sampled", control_dt=0.01, torque_limit=20.0)
        ep = rollout(ctrl, gym.make(ENV_ID, scenario=sc, control_dt=0.01), seed=0)
        np.testing.assert_allclose(ep.info["iae"], res.iae, rtol=1e-9)
        np.testing.assert_allclose(np.abs(ep.tau).max(axis=0), res.peak_torque, rtol=1e-9)


# -- bad input ----------------------------------------------------------------------------------

def test_bad_input_errors(tmp_path):
    from stable_baselines3 import SAC

    with pytest.raises(ValueError, match="does not exist"):
        load_learned(tmp_path / "missing.zip")
    with pytest.raises(ValueError, match="unknown policy 'sca'"):
        load_learned("sca")
    (tmp_path / "junk.zip").write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="not a stable-baselines3 model zip"):
        load_learned(tmp_path / "junk.zip")
    SAC("MlpPolicy", "Pendulum-v1", policy_kwargs={"net_arch": [8]}).save(tmp_path / "pend.zip")
    with pytest.raises(ValueError, match=r"observations of shape \(3,\)"):
        load_learned(tmp_path / "pend.zip")
    with pytest.raises(ValueError, match="unknown algorithm 'dqn'"):
        run_cli("train-rl", "--algo", "dqn", "--timesteps", "10", "--out", str(tmp_path / "x"))
    for n in ("0", "-5"):
        with pytest.raises(ValueError, match="--timesteps must be a positive"):
            run_cli("train-rl", "--algo", "sac", "--timesteps", n, "--out", str(tmp_path / "x"))
    with pytest.raises(ValueError, match="does not exist"):
        run_cli("evaluate", "--policy", str(tmp_path / "missing.zip"), "--out",
                str(tmp_path / "e"))
    with pytest.raises(ValueError, match="moon"):
        parse_scenarios("moon")


def test_inspect_reads_spaces_without_unpickling(tmp_path):
    """The shape check reads only JSON: a zip whose pickles are garbage is still rejected by
    shape, with nothing unpickled."""
    import zipfile

    from stable_baselines3 import SAC

    SAC("MlpPolicy", "Pendulum-v1", policy_kwargs={"net_arch": [8]}).save(tmp_path / "p.zip")
    with zipfile.ZipFile(tmp_path / "p.zip") as z:
        data = json.loads(z.read("data"))
    for entry in data.values():
        if isinstance(entry, dict) and ":serialized:" in entry:
            entry[":serialized:"] = "Z2FyYmFnZQ=="  # not a pickle
    with zipfile.ZipFile(tmp_path / "evil.zip", "w") as z:
        z.writestr("data", json.dumps(data))
    info = inspect_model(tmp_path / "evil.zip")
    assert info.obs_shape == (3,) and info.algo == "sac"
    with pytest.raises(ValueError, match="observations of shape"):
        load_learned(tmp_path / "evil.zip")


# -- end to end from the CLI ---------------------------------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("algo", ALGOS)
def test_train_smoke_from_cli_then_load_predict_evaluate(tmp_path, algo):
    out = tmp_path / algo
    yml = tiny_yaml(tmp_path, algo)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # tensorboard may be missing
        rc = run_cli("train-rl", "--algo", algo, "--timesteps", "2048", "--seed", "1",
                     "--out", str(out), "--hyperparams", str(yml), "--eval-freq", "1024",
                     "--checkpoint-freq", "1024", "--no-progress-bar")
    assert rc == 0
    for f in (f"{algo}.zip", "best_model.zip", "config.yml", "train.json"):
        assert (out / f).is_file(), f
    assert list((out / "checkpoints").glob(f"{algo}_*_steps.zip"))
    assert (out / "eval" / "evaluations.npz").is_file()
    rec = json.loads((out / "train.json").read_text())
    assert rec["timesteps"] == 2048 and rec["seed"] == 1 and rec["wall_time_s"] > 0
    assert rec["timesteps_requested"] == 2048
    assert rec["env_kwargs"]["control_dt"] == 0.01
    assert rec["provenance"]["conditions"]["torque_limit"] == 20.0
    assert str(tmp_path) not in rec["command"] or not str(tmp_path).startswith(str(Path.cwd()))
    pol = load_learned(out / "best_model.zip")
    assert pol.algo == algo and pol.control_dt == 0.01
    obs, _ = gym.make(ENV_ID, control_dt=0.01).reset(seed=0)
    act, state = pol.predict(obs)
    assert act.shape == (2,) and state is None and np.all(np.abs(act) <= 20.0)
    # through SB3's own float32 predict, the best model evaluates to the COF the eval callback
    # saw (same process, same arithmetic); its column is named after the run folder
    rc = run_cli("evaluate", "--policy", str(out / "best_model.zip"), "--scenarios", "nominal",
                 "dist-both", "--out", str(tmp_path / "ev"), "--plots", "none",
                 "--no-reference", "--no-progress-bar", "--precision", "torch")
    assert rc == 0
    table = (tmp_path / "ev" / f"{algo}.csv").read_text().splitlines()
    assert len(table) == 3
    nominal_cof = float(table[1].split(",")[3])
    assert nominal_cof == pytest.approx(rec["best_eval_cof"], rel=1e-5)
    ev = json.loads((tmp_path / "ev" / "evaluation.json").read_text())
    assert ev["provenance"]["conditions"]["precision"] == "torch"
    # the record carries the architecture: loading unpickles nothing
    meta = inspect_model(out / "best_model.zip").meta
    assert meta["format"] == 2 and meta["policy"]["policy_kwargs"]["net_arch"] == [32, 32]
    f64 = load_learned(out / "best_model.zip")
    assert f64.precision == "float64" and np.all(np.isfinite(f64.predict(obs)[0]))


@pytest.mark.slow
def test_residual_smoke_from_cli(tmp_path):
    import importlib.util

    out = tmp_path / "res"
    argv = ("train-rl", "--algo", "sac", "--residual", "pid", "--timesteps", "1200", "--out",
            str(out), "--hyperparams", str(tiny_yaml(tmp_path, "sac")), "--eval-freq", "600",
            "--no-progress-bar")
    if importlib.util.find_spec("tensorboard") is None:
        # training still works without tensorboard: the TB log is dropped with a warning
        with pytest.warns(UserWarning, match="tensorboard is not installed"):
            rc = run_cli(*argv)
        assert not (out / "tb").exists()
    else:
        rc = run_cli(*argv)
        assert any((out / "tb").iterdir())
    assert rc == 0
    pol = load_learned(out / "sac.zip")
    assert pol.base is not None and pol.base.kind == "pid" and pol.residual_scale == 2.0
    # the learned policy's torque is the base torque plus the clipped model correction
    ref = classical_policy("pid", 0.01, "tuned")
    env = gym.make(ENV_ID, control_dt=0.01)
    obs, _ = env.reset(seed=0)
    for _ in range(5):
        act, _ = pol.predict(obs)
        corr = pol.f64(pol.normalize_obs(obs))
        np.testing.assert_array_equal(act, ref.predict(obs)[0] + np.clip(corr, -2, 2))
        obs, *_ = env.step(act)


# -- evaluation tables and the shipped models ----------------------------------------------------

@pytest.mark.slow
@pytest.mark.skipif(not has_shipped(), reason="shipped models not built yet")
def test_evaluation_tables_list_all_16_scenarios(tmp_path):
    rep = evaluate_policies(["sac", "fohflc"], "all", tmp_path, plots="nominal",
                            progress=False)
    assert rep.control_dt == 0.01
    labels = [e.label for e in rep.entries]
    assert labels == ["sac", "fohflc", "fohflc (continuous)"]
    header = "scenario,iae1,iae2,cof,peak_torque1,peak_torque2,diverged"
    for stem in ("sac", "fohflc", "fohflc_continuous"):
        lines = (tmp_path / f"{stem}.csv").read_text().splitlines()
        assert lines[0] == header
        assert [ln.split(",")[0] for ln in lines[1:]] == list(SCENARIOS)
        md = (tmp_path / f"{stem}.md").read_text()
        assert all(f"| {s} |" in md for s in SCENARIOS)
    cmp_md = (tmp_path / "comparison.md").read_text()
    assert "| **wins** |" in cmp_md
    assert sum(rep.comparison["wins"].values()) == 16
    assert set(rep.comparison["wins"]) == {"sac", "fohflc"}
    assert (tmp_path / "plots" / "nominal.png").stat().st_size > 10_000
    data = json.loads((tmp_path / "evaluation.json").read_text())
    assert data["control_dt"] == 0.01 and len(data["policies"]) == 3


def shipped_record(name: str) -> dict:
    return json.loads((MODELS_DIR / "shipped.json").read_text())[name]


def torch_bounds(record: dict) -> tuple[float, float]:
    """The range a torch float32 COF must fall in: the spread of torch figures recorded in
    shipped.json (torch_float32.nominal_min/max: benchmarks/policy_spread.py's variants
    MKL_CBWR, ATEN_CPU_CAPABILITY, threads, 1e-12 observation noise on this machine, the
    figure at training time and those reported from an AVX2 machine), widened by its own width
    (at least 1 % of the COF) on each side. Measured widths: SAC 0.391-0.448 (14 % of its
    float64 COF), PPO 0.02284-0.02301 (0.8 %), residual SAC 0.01536-0.01615 (5 %): the
    closed loop amplifies float32 rounding, so no tighter torch figure holds on another CPU."""
    t = record["torch_float32"]
    lo, hi = t["nominal_min"], t["nominal_max"]
    w = max(hi - lo, 1e-2 * hi)
    return lo - w, hi + w


@pytest.mark.skipif(not has_shipped(), reason="shipped models not built yet")
@pytest.mark.parametrize("name", list(SHIPPED))
def test_shipped_models_load_and_evaluate(name, tmp_path):
    """The documented COF is the float64 one: bit-reproducible, so it is compared at 1e-9
    (a last-bit difference anywhere on the path would move it by percent, see
    docs/rl.md "Reproducibility")."""
    record = shipped_record(name)
    pol = load_learned(name)
    assert pol.control_dt == 0.01 and pol.precision == "float64"
    assert (pol.base is not None) == name.startswith("residual")
    rep = evaluate_policies([name], ["nominal"], tmp_path, plots="none",
                            continuous_reference=False, progress=False)
    row = rep.table(name)[0]
    assert not row["diverged"]
    assert row["cof"] == pytest.approx(record["cof_nominal"], rel=1e-9)
    size = (MODELS_DIR / SHIPPED[name]).stat().st_size
    assert size < 1_000_000
    from test_records import ABSOLUTE

    assert not ABSOLUTE.search(json.dumps(record))


@pytest.mark.skipif(not has_shipped(), reason="shipped models not built yet")
@pytest.mark.parametrize("name", list(SHIPPED))
def test_shipped_models_torch_path_within_measured_spread(name):
    from fohflc_gym.episode import rollout

    pol = load_learned(name, precision="torch")
    ep = rollout(pol, gym.make(ENV_ID, control_dt=0.01), seed=0)
    lo, hi = torch_bounds(shipped_record(name))
    assert lo <= ep.info["cof"] <= hi


@pytest.mark.skipif(not has_shipped(), reason="shipped models not built yet")
@pytest.mark.parametrize("name", ["sac", "ppo"])
def test_shipped_models_are_sb3_native(name):
    """Plain SB3: load the zip and evaluate_policy on the registered env; the asinh map is the
    policy's features extractor, and the undiscounted return is -COF."""
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.evaluation import evaluate_policy

    model = {"sac": SAC, "ppo": PPO}[name].load(MODELS_DIR / SHIPPED[name], device="cpu")
    env = gym.make(ENV_ID, control_dt=0.01)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # "not wrapped with a Monitor"
        ret, _ = evaluate_policy(model, env, n_eval_episodes=1, deterministic=True)
    lo, hi = torch_bounds(shipped_record(name))
    assert lo <= -ret <= hi


def test_float64_forward_matches_torch_predict():
    """The float64 kernel computes SB3's deterministic action: equal to torch's float32 predict
    to float32 precision on random observations (SAC, PPO shipped; TD3 freshly built)."""
    from stable_baselines3 import TD3

    from agents.rl.config import load_hyperparams
    from agents.rl.mlp import from_sb3_policy

    rng = np.random.default_rng(0)
    obs = rng.normal(0, 1, (256, 15)) * np.r_[0.05, 0.05, 0.5, 0.5, np.ones(11)]
    td3 = TD3("MlpPolicy", ArmVecEnv(1, control_dt=0.01), device="cpu", seed=0,
              policy_kwargs=load_hyperparams("td3").sb3_policy_kwargs())
    policies = [td3.policy]
    if has_shipped():
        policies += [load_learned(n, precision="torch").model for n in ("sac", "ppo")]
    for policy in policies:
        a32, _ = policy.predict(obs.astype(np.float32), deterministic=True)
        a64 = from_sb3_policy(policy)(obs)
        bound = float(np.max(policy.action_space.high))
        assert np.max(np.abs(a64 - a32)) / bound < 1e-5, type(policy).__name__
        assert a64.dtype == np.float64 and np.all(np.abs(a64) <= bound)


_F64_SCRIPT = """
import json, gymnasium as gym, fohflc_gym
from agents.rl.policies import load_learned
from fohflc_gym.episode import rollout
out = {}
for n in ("sac",):
    ep = rollout(load_learned(n), gym.make("fohflc_gym/TwoLinkArm-v0", control_dt=0.01), seed=0)
    out[n] = repr(ep.info["cof"])
print(json.dumps(out))
"""


def _numpy_has_x86_v4() -> bool:
    try:
        from numpy._core._multiarray_umath import __cpu_features__ as feats
    except ImportError:  # numpy < 2
        from numpy.core._multiarray_umath import __cpu_features__ as feats
    return bool(feats.get("X86_V4"))


def _float64_cofs() -> dict[str, str]:
    from fohflc_gym.episode import rollout

    here = {}
    for n in ("sac",):  # the most rounding-sensitive policy (docs/rl.md, Reproducibility)
        cofs = {repr(rollout(load_learned(n), gym.make(ENV_ID, control_dt=0.01),
                             seed=0).info["cof"]) for _ in range(2)}
        assert len(cofs) == 1
        here[n] = cofs.pop()
    return here


@pytest.mark.skipif(not has_shipped(), reason="shipped models not built yet")
def test_float64_cof_identical_across_runs():
    """Two runs give the same float64 COF, bit for bit, and it is the recorded one."""
    here = _float64_cofs()
    assert float(here["sac"]) == shipped_record("sac")["cof_nominal"]


@pytest.mark.slow
@pytest.mark.skipif(not has_shipped(), reason="shipped models not built yet")
def test_float64_cof_identical_under_avx2_numpy_dispatch():
    """A subprocess whose numpy dispatches as on an AVX2 machine (NPY_DISABLE_CPU_FEATURES=X86_V4,
    set only where numpy reports X86_V4) gives the same float64 COF, bit for bit (about 17 s,
    mostly the subprocess importing torch)."""
    import os

    here = _float64_cofs()
    env = dict(os.environ)
    if _numpy_has_x86_v4():
        env["NPY_DISABLE_CPU_FEATURES"] = "X86_V4"
    p = subprocess.run([sys.executable, "-c", _F64_SCRIPT], capture_output=True, text=True,
                       env=env, timeout=300, cwd=Path(__file__).resolve().parent.parent)
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout.strip().splitlines()[-1]) == here


def _evil_zip(tmp_path: Path, marker: Path, with_record: bool) -> Path:
    """A zip for TwoLinkArm-v0 whose data entry carries a cloudpickle payload that creates
    ``marker`` when unpickled."""
    import base64
    import zipfile

    import cloudpickle
    from stable_baselines3 import SAC

    class Payload:
        def __reduce__(self):
            return (open, (str(marker), "w"))

    good = tmp_path / "good.zip"
    model = SAC("MlpPolicy", ArmVecEnv(1, control_dt=0.01), device="cpu",
                policy_kwargs={"net_arch": [8]}, buffer_size=10)
    model.save(good)
    with zipfile.ZipFile(good) as z:
        entries = {n: z.read(n) for n in z.namelist()}
    data = json.loads(entries["data"])
    data["policy_class"][":serialized:"] = base64.b64encode(
        cloudpickle.dumps(Payload())).decode()
    entries["data"] = json.dumps(data).encode()
    if with_record:
        from agents.rl.policies import META_FORMAT, META_NAME, policy_record

        rec = {"format": META_FORMAT, "algo": "sac",
               "env_kwargs": {"scenario": "nominal", "control_dt": 0.01, "torque_limit": 20.0},
               "residual": None, "normalize": None, "policy": policy_record(model, "sac")}
        entries[META_NAME] = json.dumps(rec).encode()
    evil = tmp_path / ("evil_rec.zip" if with_record else "evil.zip")
    with zipfile.ZipFile(evil, "w") as z:
        for n, b in entries.items():
            z.writestr(n, b)
    return evil


def test_loading_never_unpickles_without_consent(tmp_path):
    marker = tmp_path / "pwned"
    evil = _evil_zip(tmp_path, marker, with_record=False)
    with pytest.raises(ValueError, match="trust_pickle"):
        load_learned(evil)
    with pytest.raises(ValueError, match="--trust-pickle"):
        run_cli("evaluate", "--policy", str(evil), "--scenarios", "nominal", "--out",
                str(tmp_path / "ev"), "--no-progress-bar")
    assert not marker.exists()
    # a zip with a fohflc-gym record loads from JSON + weights_only tensors: the payload in its
    # data entry is never touched
    evil_rec = _evil_zip(tmp_path, marker, with_record=True)
    pol = load_learned(evil_rec)
    obs, _ = gym.make(ENV_ID, control_dt=0.01).reset(seed=0)
    assert pol.predict(obs)[0].shape == (2,)
    assert not marker.exists()
    # the payload is real: SB3's own load (what trust_pickle allows) runs it
    from stable_baselines3 import SAC

    try:
        SAC.load(evil, device="cpu")
    except Exception:  # noqa: BLE001  (the payload returns a file, not a class)
        pass
    assert marker.exists()


def test_plain_sb3_ppo_zip_with_trust_and_folder_label(tmp_path):
    from stable_baselines3 import A2C, PPO

    run = tmp_path / "my_ppo_run"
    run.mkdir()
    PPO("MlpPolicy", ArmVecEnv(1, control_dt=0.01), device="cpu", n_steps=64,
        policy_kwargs={"net_arch": [8]}).save(run / "best_model.zip")
    assert inspect_model(run / "best_model.zip").algo == "ppo"
    with pytest.raises(ValueError, match="trust_pickle"):
        load_learned(run / "best_model.zip")
    # nothing in a plain SB3 zip records its control period: it is asked for, never assumed
    with pytest.raises(ValueError, match="records no control period.*--control-dt"):
        load_learned(run / "best_model.zip", trust_pickle=True)
    rep = evaluate_policies([str(run / "best_model.zip")], ["nominal"], tmp_path / "ev",
                            control_dt=0.01, plots="none", progress=False, trust_pickle=True)
    assert [e.label for e in rep.entries] == ["my_ppo_run"]
    rep = evaluate_policies([str(run / "best_model.zip")], ["nominal"], tmp_path / "ev2",
                            control_dt=0.01, plots="none", progress=False, trust_pickle=True,
                            labels=["mine"])
    assert [e.label for e in rep.entries] == ["mine"]
    A2C("MlpPolicy", ArmVecEnv(1, control_dt=0.01), device="cpu",
        policy_kwargs={"net_arch": [8]}).save(tmp_path / "a2c.zip")
    with pytest.raises(ValueError, match="unknown algorithm"):
        inspect_model(tmp_path / "a2c.zip")


def test_outputs_refuse_overwrite_and_bad_out(tmp_path, capsys):
    from fohflc.cli import main

    ev = tmp_path / "ev"
    args = ["evaluate", "--policy", "pid", "--scenarios", "nominal", "--out", str(ev),
            "--plots", "none", "--no-reference", "--no-progress-bar"]
    assert run_cli(*args) == 0
    with pytest.raises(ValueError, match="--overwrite"):
        run_cli(*args)
    assert run_cli(*args, "--overwrite") == 0
    f = tmp_path / "afile"
    f.write_text("x")
    capsys.readouterr()
    assert main(["evaluate", "--policy", "pid", "--out", str(f), "--no-progress-bar"]) == 2
    err = capsys.readouterr().err
    assert str(f) in err and len(err.strip().splitlines()) == 1
    run = tmp_path / "run"
    run.mkdir()
    (run / "sac.zip").write_bytes(b"")
    assert main(["train-rl", "--algo", "sac", "--timesteps", "10", "--out", str(run)]) == 2
    assert "--overwrite" in capsys.readouterr().err
    assert main(["train-rl", "--algo", "sac", "--timesteps", "10", "--out", str(f)]) == 2
    assert str(f) in capsys.readouterr().err


@pytest.mark.parametrize("argv, flag", [
    (["train-rl", "--algo", "sac", "--timesteps", "abc"], "--timesteps"),
    (["train-rl", "--algo", "sac", "--timesteps", "nan"], "--timesteps"),
    (["train-rl", "--algo", "sac", "--seed", "1.5"], "--seed"),
    (["evaluate", "--policy", "pid", "--control-dt", "nan"], "--control-dt"),
    (["evaluate", "--policy", "pid", "--torque-limit", "-1"], "--torque-limit"),
])
def test_bad_numbers_name_the_parameter(argv, flag, capsys):
    with pytest.raises(SystemExit) as exc:
        run_cli(*argv)
    assert exc.value.code == 2 and flag in capsys.readouterr().err


def test_train_reports_whole_rollouts(tmp_path):
    from agents.rl.train import trained_steps

    hp = load_hyperparams("ppo")
    assert trained_steps("ppo", hp, 64, 5000) == 32_768
    assert trained_steps("sac", load_hyperparams("sac"), 4, 5001) == 5004
    assert trained_steps("ppo", hp, 8, 4_096) == 4_096
    with pytest.raises(ValueError, match="seed must be"):
        run_cli("train-rl", "--algo", "sac", "--seed", "-1", "--out", str(tmp_path / "x"))


def test_console_script_train_rl_if_wired(tmp_path):
    exe = shutil.which("fohflc")
    cmd = [exe] if exe else [sys.executable, "-m", "fohflc"]
    probe = subprocess.run(cmd + ["train-rl", "--help"], capture_output=True, text=True,
                           timeout=120)
    if probe.returncode != 0:
        pytest.skip("`fohflc train-rl` is not wired into fohflc/cli.py yet")
    assert "--residual" in probe.stdout
    p = subprocess.run(cmd + ["train-rl", "--algo", "sac", "--timesteps", "0", "--out",
                              str(tmp_path / "x")], capture_output=True, text=True,
                       timeout=300)
    assert p.returncode == 2 and "--timesteps must be a positive" in p.stderr
    p = subprocess.run(cmd + ["evaluate", "--policy", str(tmp_path / "nope.zip"), "--out",
                              str(tmp_path / "e")], capture_output=True, text=True, timeout=300)
    assert p.returncode == 2 and "does not exist" in p.stderr


def test_repackaged_commands_lose_the_training_machines_paths():
    from agents.rl.repackage import relative_command

    abs_root = "/" + "/".join(("srv", "jobs"))  # any machine's root, not this one's
    cmd = (f"fohflc train-rl --algo sac --out {abs_root}/runs_rl/sac --seed 0 "
           f"--config {abs_root}/cfg/sac.yml")
    assert relative_command(cmd) == ("fohflc train-rl --algo sac --out runs/sac --seed 0 "
                                     "--config sac.yml")
    assert relative_command("fohflc train-rl --out runs/ppo") == "fohflc train-rl --out runs/ppo"


def test_the_hyperparameters_source_in_records_is_never_an_absolute_path(tmp_path, monkeypatch):
    """train.json records ``hyperparams_source``; it named the YAML by its absolute path."""
    from agents.rl.config import load_hyperparams

    monkeypatch.chdir(tmp_path)  # outside the repository as well
    for algo, residual in (("ppo", False), ("sac", True), ("td3", False)):
        src = load_hyperparams(algo, residual=residual).source
        assert src.startswith(f"agents/hyperparams/{algo}.yml[") and "/work" not in src


def test_train_rl_in_process_records_its_own_command(monkeypatch, tmp_path):
    """`fohflc.cli.main([...])` in a process started for something else (a notebook, a
    test runner) records the command it was given, not the process's sys.argv."""
    import agents.rl.train as train_mod
    from fohflc.cli import main

    seen = {}

    class Stop(Exception):
        pass

    def fake_train(*args, **kwargs):
        seen["command"] = kwargs["command"]
        raise Stop

    monkeypatch.setattr(train_mod, "train", fake_train)
    monkeypatch.setattr(sys, "argv", ["jupyter-notebook", "--port", "8888"])
    with pytest.raises(Stop):
        main(["train-rl", "--algo", "sac", "--timesteps", "100", "--out", str(tmp_path / "r")])
    assert seen["command"].startswith("fohflc train-rl --algo sac --timesteps 100"), seen


# -- checkpoints chosen on a validation set, never on a judged episode ---------------------------

@pytest.mark.parametrize("validation", ["heldout-noise", "family-noise"])
def test_checkpoint_selector_never_sees_a_judged_episode(tmp_path, monkeypatch, validation):
    """Every reset of the eval env during a tiny training is a validation pair, none judged."""
    from agents.rl import train as train_mod
    from fohflc_gym.scenarios import judged_pairs, validation_pairs

    seen: list = []
    made = train_mod.ValidationEpisodes.__init__

    def recording_init(self, env, episodes):
        made(self, env, episodes)
        self.seen = seen  # one log for every eval env made

    monkeypatch.setattr(train_mod.ValidationEpisodes, "__init__", recording_init)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        res = train_mod.train("ppo", timesteps=2048, seed=3, out=tmp_path / "run",
                              hyperparams=tiny_yaml(tmp_path, "ppo"), eval_freq=1024,
                              checkpoint_freq=4096, tensorboard=False, progress_bar=False,
                              deployment="industrial", validation=validation,
                              n_eval_episodes=10)
    pairs = validation_pairs(validation, 10)
    # two evaluations of 10 episodes each (plus the automatic reset after each last episode)
    assert len(seen) >= 20 and set(seen) <= set(pairs)
    assert seen[:10] == pairs and seen[11:21] == pairs  # every checkpoint: the same episodes
    assert not set(seen) & judged_pairs()
    ev = np.load(tmp_path / "run" / "eval" / "evaluations.npz")
    assert ev["results"].shape == (2, 10)
    assert res.best_cof == pytest.approx(-ev["results"].mean(axis=1).max())
    assert res.record["validation"]["episodes"] == [list(p) for p in pairs]
    assert (tmp_path / "run" / "ppo.zip").is_file() and res.best_model_path.is_file()


def test_default_eval_is_unchanged_and_validation_refuses_bad_input(tmp_path):
    from agents.rl import train as train_mod

    with pytest.raises(ValueError, match="validation must be one of"):
        train_mod.train("ppo", timesteps=10, out=tmp_path / "a", validation="test")
    with pytest.raises(ValueError, match="n_episodes"):
        train_mod.train("ppo", timesteps=10, out=tmp_path / "b", validation="heldout-noise",
                        n_eval_episodes=3)
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()
    import inspect

    sig = inspect.signature(train_mod.train)
    assert sig.parameters["validation"].default is None
