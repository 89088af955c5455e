"""RL Baselines3 Zoo runs the shipped hyperparameter files unchanged (issue 20).

Every file of ``agents/hyperparams/`` trains in the Zoo, both sections (direct agents on
``fohflc_gym/TwoLinkArm-v0``, residual ones on ``fohflc_agents/ResidualTwoLinkArm-v0``); the
Zoo and ``fohflc train-rl`` train the same model from the same file and seed, bit for bit;
``fohflc evaluate`` and ``rl_zoo3.enjoy`` score a Zoo-trained model; the project's loader reads
the Zoo's Python strings as data and refuses anything else.

The Zoo runs in-process (``rl_zoo3.train.train()`` with ``sys.argv`` set, what ``python -m
rl_zoo3.train`` runs), which saves its 5-10 s of imports per run; the literal commands of
docs/rl.md run as subprocesses in the ``slow`` test at the end.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("rl_zoo3")
pytest.importorskip("stable_baselines3")
yaml = pytest.importorskip("yaml")

import fohflc_gym  # noqa: E402, F401
from agents.rl import zoo as agents_zoo  # noqa: E402  (registers the residual env id)
from agents.rl.config import (  # noqa: E402
    ALGOS,
    ENV_ID,
    HYPERPARAMS_DIR,
    RESIDUAL_ENV_ID,
    algo_class,
    load_hyperparams,
    parse_section,
    zoo_expression,
)
from agents.rl.features import AsinhObs  # noqa: E402
from agents.rl.vec_env import OBS_ASINH_SCALE, ArmVecEnv, RewardScale, asinh_scales  # noqa: E402
from fohflc import rl as rl_cli  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
ENV_IDS = (ENV_ID, RESIDUAL_ENV_ID)
#: Steps of the runs on the shipped files: off-policy ones stay within learning_starts (2000,
#: random actions, no update); PPO trains its one 8 x 512-step rollout.
SHORT = 300


def folder(env_id: str) -> str:
    """The Zoo's name of an env id in paths (``EnvironmentName``: '/' -> '-')."""
    return env_id.replace("/", "-")


def gym_package(env_id: str) -> str:
    return "fohflc_gym" if env_id == ENV_ID else "agents.rl.zoo"


def fohflc_main(argv: list[str]) -> int:
    """``fohflc train-rl|evaluate ARGV`` in this process (the commands' own parser and
    handlers, as ``fohflc`` registers them); a ValueError is the CLI's exit code 2."""
    import argparse

    parser = argparse.ArgumentParser(prog="fohflc")
    rl_cli.add_subcommands(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return args.func(args)


def run_zoo(entry: str, argv: list[str]) -> None:
    """``python -m rl_zoo3.<entry> ARGV`` in this process."""
    import importlib

    fn = getattr(importlib.import_module(f"rl_zoo3.{entry}"), entry)
    with pytest.MonkeyPatch.context() as mp, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        mp.setattr(sys, "argv", [f"rl_zoo3.{entry}", *argv])
        fn()


def zoo_train(log: Path, algo: str, env_id: str, conf: Path, n: int, seed: int = 0,
              evaluation: tuple[str, ...] = ("--eval-freq", "-1")) -> Path:
    """Train with the Zoo (no evaluation by default); the run folder ``<log>/<algo>/<env>_1``."""
    run_zoo("train", ["--algo", algo, "--env", env_id, "--gym-packages", gym_package(env_id),
                      "--conf-file", str(conf), "-n", str(n), *evaluation, "-f", str(log),
                      "--seed", str(seed), "--num-threads", "1", "--device", "cpu",
                      "--verbose", "0"])
    return log / algo / f"{folder(env_id)}_1"


@pytest.fixture(scope="module")
def zoo_runs(tmp_path_factory):
    """Each shipped file, each section, trained by the Zoo unchanged for ``SHORT`` steps."""
    log = tmp_path_factory.mktemp("zoo_logs")
    return {(algo, env_id): zoo_train(log, algo, env_id, HYPERPARAMS_DIR / f"{algo}.yml", SHORT)
            for algo in ALGOS for env_id in ENV_IDS}


# -- the shipped files in the Zoo -------------------------------------------------------------

@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize("algo", ALGOS)
def test_every_shipped_file_trains_in_the_zoo(zoo_runs, algo, env_id):
    run = zoo_runs[algo, env_id]
    model = algo_class(algo).load(run / f"{folder(env_id)}.zip", device="cpu")
    assert model.num_timesteps >= SHORT
    fe = model.policy.features_extractor if algo == "ppo" else model.policy.actor.features_extractor
    assert isinstance(fe, AsinhObs)
    assert fe.scale_list == asinh_scales(OBS_ASINH_SCALE).tolist()
    bound = 5.0 if env_id == RESIDUAL_ENV_ID else 20.0
    assert np.all(model.action_space.high == bound)
    # the Zoo's record of the run reads back, with the project's loader, as the file's section
    saved = agents_zoo.read_zoo_config(run / folder(env_id) / "config.yml")
    if isinstance(saved["normalize"], dict):  # the Zoo records the gamma it gave VecNormalize
        assert saved["normalize"].pop("gamma") == saved["gamma"]
    hp = parse_section(algo, saved, "config.yml")
    shipped = load_hyperparams(algo, residual=env_id == RESIDUAL_ENV_ID)
    assert hp.to_dict() == shipped.to_dict()
    assert hp.residual_base == ("fohflc" if env_id == RESIDUAL_ENV_ID else None)


@pytest.mark.parametrize("env_id", ENV_IDS)
@pytest.mark.parametrize("algo", ALGOS)
def test_the_zoo_builds_what_the_project_builds(algo, env_id):
    """The Zoo's ``eval`` of the file's strings and its wrapper give the objects the project
    builds from the same file without evaluating anything."""
    from rl_zoo3 import exp_manager
    from rl_zoo3.utils import get_wrapper_class

    section = yaml.safe_load((HYPERPARAMS_DIR / f"{algo}.yml").read_text())[env_id]
    hp = load_hyperparams(algo, residual=env_id == RESIDUAL_ENV_ID)
    zoo_kwargs = eval(section["policy_kwargs"], vars(exp_manager))  # what the Zoo does
    assert zoo_kwargs == hp.sb3_policy_kwargs()
    wrapped = get_wrapper_class(section, "vec_env_wrapper")(ArmVecEnv(1, control_dt=0.01))
    assert isinstance(wrapped, RewardScale) and wrapped.scale == hp.reward_scale == 100.0


# -- the same model from both tools -----------------------------------------------------------

#: Settings that make a few hundred steps train (updates start at step 100; a short rollout).
QUICK = {"sac": {"learning_starts": 100, "batch_size": 32, "buffer_size": 1000},
         "td3": {"learning_starts": 100, "batch_size": 32, "buffer_size": 1000},
         "ppo": {"n_envs": 2, "n_steps": 128, "batch_size": 64, "n_epochs": 2}}


@pytest.mark.parametrize(("algo", "env_id"), [("sac", ENV_ID), ("td3", ENV_ID), ("ppo", ENV_ID),
                                              ("sac", RESIDUAL_ENV_ID)])
def test_zoo_and_train_rl_train_the_same_model(tmp_path, algo, env_id):
    """One file, one seed: ``rl_zoo3.train`` and ``fohflc train-rl`` give bit-identical
    weights after 200 steps: SAC and TD3 (100 updates; TD3 with action noise), PPO (reward
    normalisation) and residual SAC on FOHFLC."""
    data = yaml.safe_load((HYPERPARAMS_DIR / f"{algo}.yml").read_text())
    section = {**data[env_id], **QUICK[algo]}
    conf = tmp_path / f"{algo}.yml"
    conf.write_text(yaml.safe_dump({ENV_ID: {**data[ENV_ID], **QUICK[algo]}, env_id: section}))
    steps, seed = 200, 3
    run = zoo_train(tmp_path / "zoo", algo, env_id, conf, steps, seed)
    argv = ["train-rl", "--algo", algo, "--hyperparams", str(conf), "--seed", str(seed),
            "--timesteps", str(steps), "--out", str(tmp_path / "fohflc"), "--eval-freq",
            "1000000", "--checkpoint-freq", "1000000", "--no-tensorboard", "--no-progress-bar"]
    if env_id == RESIDUAL_ENV_ID:
        argv += ["--residual", "fohflc"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # PPO rounds 200 steps up to whole rollouts
        assert fohflc_main(argv) == 0
    cls = algo_class(algo)
    zoo_model = cls.load(run / f"{folder(env_id)}.zip", device="cpu")
    own = cls.load(tmp_path / "fohflc" / f"{algo}.zip", device="cpu")
    assert zoo_model.num_timesteps == own.num_timesteps >= steps
    assert zoo_model._n_updates == own._n_updates > 0  # the weights were trained
    a, b = zoo_model.policy.state_dict(), own.policy.state_dict()
    assert a.keys() == b.keys()
    for k in a:
        assert np.array_equal(a[k].numpy(), b[k].numpy()), k


# -- scoring a Zoo model ----------------------------------------------------------------------

def sb3_cof(model, env: gym.Env) -> float:
    """One deterministic episode of SB3's own ``predict`` on ``env``: the env's COF [rad s]."""
    obs, _ = env.reset(seed=0)
    done = False
    while not done:
        action, _ = model.predict(obs, deterministic=True)
        obs, _, terminated, truncated, info = env.step(action)
        done = terminated or truncated
    return float(info["cof"])


def evaluate(tmp_path: Path, name: str, *extra: str) -> float:
    """``fohflc evaluate`` of one learned policy on the nominal scenario; its COF."""
    out = tmp_path / name
    code = fohflc_main(["evaluate", *extra, "--scenarios", "nominal", "--plots", "none",
                        "--no-reference", "--no-progress-bar", "--label", name, "--out",
                        str(out)])
    assert code == 0
    rows = json.loads((out / "evaluation.json").read_text())["policies"][0]["rows"]
    return float(rows[0]["cof"])


def test_fohflc_evaluate_scores_a_zoo_model(zoo_runs, tmp_path):
    zip_path = zoo_runs["sac", ENV_ID] / f"{folder(ENV_ID)}.zip"
    # a Zoo zip has no record: refused without consent, and its control_dt must be given
    with pytest.raises(ValueError, match="--trust-pickle"):
        fohflc_main(["evaluate", "--policy", str(zip_path), "--scenarios", "nominal", "--out",
                     str(tmp_path / "refused")])
    with pytest.raises(ValueError, match="--control-dt"):
        fohflc_main(["evaluate", "--policy", str(zip_path), "--trust-pickle", "--scenarios",
                     "nominal", "--out", str(tmp_path / "refused")])
    torch_cof = evaluate(tmp_path, "torch", "--policy", str(zip_path), "--trust-pickle",
                         "--control-dt", "0.01", "--precision", "torch")
    model = algo_class("sac").load(zip_path, device="cpu")
    expected = sb3_cof(model, gym.make(ENV_ID, control_dt=0.01))
    assert torch_cof == pytest.approx(expected, rel=1e-9)
    f64 = evaluate(tmp_path, "f64", "--policy", str(zip_path), "--trust-pickle", "--control-dt",
                   "0.01")
    # with a record (python -m agents.rl.zoo): no pickle, no --control-dt, the same COF
    recorded = tmp_path / "recorded.zip"
    assert agents_zoo.main([str(zoo_runs["sac", ENV_ID]), "--out", str(recorded)]) == 2
    assert agents_zoo.main([str(zoo_runs["sac", ENV_ID]), "--out", str(recorded),
                            "--trust-pickle"]) == 0
    assert evaluate(tmp_path, "recorded", "--policy", str(recorded)) == f64
    assert np.isfinite(f64) and f64 > 0


def test_fohflc_evaluate_scores_a_zoo_residual_model(zoo_runs, tmp_path):
    """A residual Zoo model needs its base: the record written by ``python -m agents.rl.zoo``
    names it, and the evaluation adds its torque as the Zoo's residual env did."""
    run = zoo_runs["sac", RESIDUAL_ENV_ID]
    recorded = agents_zoo.record_zoo_model(run, tmp_path / "res.zip", trust_pickle=True)
    cof = evaluate(tmp_path, "res", "--policy", str(recorded), "--precision", "torch")
    model = algo_class("sac").load(run / f"{folder(RESIDUAL_ENV_ID)}.zip", device="cpu")
    expected = sb3_cof(model, gym.make(RESIDUAL_ENV_ID, control_dt=0.01, base="fohflc",
                                       residual_scale=5.0))
    assert cof == pytest.approx(expected, rel=1e-9)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_rl_zoo3_enjoy_replays_a_zoo_model(zoo_runs, env_id, capsys):
    """``rl_zoo3.enjoy`` reports the training reward: -100 x COF (the file's RewardScale)."""
    run = zoo_runs["sac", env_id]
    capsys.readouterr()
    run_zoo("enjoy", ["--algo", "sac", "--env", env_id, "--gym-packages", gym_package(env_id),
                      "-f", str(run.parent.parent), "--exp-id", "1", "-n", "400", "--no-render",
                      "--deterministic", "--device", "cpu"])
    reward = float(re.search(r"Episode Reward: (-?[\d.]+)", capsys.readouterr().out).group(1))
    model = algo_class("sac").load(run / f"{folder(env_id)}.zip", device="cpu")
    kwargs = {"base": "fohflc", "residual_scale": 5.0} if env_id == RESIDUAL_ENV_ID else {}
    cof = sb3_cof(model, gym.make(env_id, control_dt=0.01, **kwargs))
    assert reward == pytest.approx(-100.0 * cof, abs=0.006)  # printed to 2 decimals


def test_zoo_evaluation_needs_eval_env_kwargs(tmp_path):
    """rl_zoo3 2.9.2 builds its ``EvalCallback`` env from ``--eval-env-kwargs`` (default: the
    command line's ``--env-kwargs``), not from the file's ``env_kwargs``: without the flag the
    direct agent is evaluated at ``TwoLinkArm-v0``'s default 1 ms (4000-step episodes). With
    ``--eval-env-kwargs control_dt:0.01`` (docs/rl.md) the callback's score is the COF."""
    conf = HYPERPARAMS_DIR / "sac.yml"
    every = ("--eval-freq", "100", "--eval-episodes", "1")
    for name, flag, length in (("default", (), 4000),
                               ("flag", ("--eval-env-kwargs", "control_dt:0.01"), 400)):
        run = zoo_train(tmp_path / name, "sac", ENV_ID, conf, 100, evaluation=(*every, *flag))
        log = np.load(run / "evaluations.npz")
        assert log["ep_lengths"].ravel().tolist() == [length]
    best = algo_class("sac").load(run / "best_model.zip", device="cpu")
    cof = sb3_cof(best, gym.make(ENV_ID, control_dt=0.01))
    assert -float(log["results"].max()) == pytest.approx(cof, abs=1e-5)  # Monitor: 6 decimals
    # the residual env defaults to 10 ms, the period its base's gains were tuned at
    assert gym.make(RESIDUAL_ENV_ID).unwrapped.config.control_dt == 0.01


def _documented_conditions_command() -> list[str]:
    """docs/rl.md's Zoo command under the industrial profile, as argv after the module."""
    import shlex

    text = (ROOT / "docs" / "rl.md").read_text().replace("\\\n", " ")
    line = next(ln for ln in text.splitlines()
                if ln.startswith("python -m rl_zoo3.train") and "--env-kwargs" in ln)
    words = shlex.split(line)
    return words[words.index("rl_zoo3.train") + 1:]


def test_the_documented_conditions_command_runs_at_its_period(tmp_path):
    """The documented ``--env-kwargs`` route gives the Zoo the full set: the env it builds
    (``gym.make(env, **env_kwargs)``, the values read by the Zoo's own ``StoreDict``) runs at
    10 ms with a one-period delay, the industrial profile, and the command trains there (one
    400-step episode in 400 steps); a partial set is refused, in the Zoo's own process, naming
    what it would drop."""
    import argparse

    from rl_zoo3.utils import StoreDict

    from fohflc_gym.deployment import Deployment

    argv = _documented_conditions_command()
    agents_zoo.check_zoo_command(argv)  # the full set: accepted
    p = argparse.ArgumentParser(allow_abbrev=False)  # --env is not --env-kwargs
    p.add_argument("--env-kwargs", nargs="+", action=StoreDict)
    zoo_kw = p.parse_known_args(argv)[0].env_kwargs
    words = argv[argv.index("--env-kwargs") + 1:argv.index("--seed")]
    assert agents_zoo.parse_env_kwargs(words) == zoo_kw  # read as the Zoo reads them
    conf = argv[argv.index("--conf-file") + 1]
    env_id = argv[argv.index("--env") + 1]
    assert agents_zoo.merged_env_kwargs(ROOT / conf, env_id, zoo_kw) == zoo_kw  # none dropped
    cfg = gym.make(env_id, **zoo_kw).unwrapped.config
    assert cfg.control_dt == 0.01 and cfg.deployment.delay_samples(cfg.control_dt) == 1
    assert cfg.deployment == Deployment.from_profile("industrial", 0.01)
    assert cfg.scenario.name == "nominal" and cfg.torque_limit == 20.0
    # the conditions alone: refused, naming the dropped keys and the full set to give
    part = [*argv[:argv.index("--env-kwargs") + 1], "delay:0.01", "--seed", "0"]
    with pytest.raises(ValueError, match=r"so scenario, control_dt, torque_limit would be "
                                         r"dropped .*\"control_dt:0\.01\" .*\"delay:0\.01\""):
        agents_zoo.check_zoo_command(part)
    r = subprocess.run([sys.executable, "-m", "rl_zoo3.train", *part, "-n", "10",
                        "-f", str(tmp_path / "logs")], cwd=ROOT, capture_output=True,
                       text=True, timeout=300)
    assert r.returncode != 0 and "agents.rl.zoo: error: --env-kwargs replaces" in r.stderr
    assert not (tmp_path / "logs").exists()  # refused before the Zoo made anything
    # the documented command itself trains at 10 ms: 400 steps (no update before SAC's
    # learning_starts) are one whole 4 s episode at 10 ms (4000 steps at the default 1 ms)
    logs = tmp_path / "full"
    r = subprocess.run([sys.executable, "-m", "rl_zoo3.train", *argv, "-n", "400",
                        "--eval-freq", "-1", "-f", str(logs)], cwd=ROOT, capture_output=True,
                       text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    (run,) = (logs / "sac").iterdir()
    rows = (run / "0.monitor.csv").read_text().splitlines()[2:]  # a JSON line, the header
    assert [int(row.split(",")[1]) for row in rows] == [400], rows


# -- the loader reads the Zoo's strings as data -------------------------------------------------

def test_zoo_expression_reads_data_only():
    assert zoo_expression("dict(net_arch=[64, 64], log_std_init=-1.0, ortho_init=False)") == \
        {"net_arch": [64, 64], "log_std_init": -1.0, "ortho_init": False}
    kw = parse_section("sac", {"n_timesteps": 10, "policy_kwargs":
                               "dict(net_arch=dict(pi=[32], qf=[32]), activation_fn=nn.Tanh)"})
    assert kw.policy_kwargs == {"net_arch": {"pi": [32], "qf": [32]}, "activation_fn": "tanh"}


@pytest.mark.parametrize("text", [
    "__import__('os').system('touch pwned')",
    "dict(net_arch=[64], activation_fn=os.system)",
    "dict(features_extractor_class=get_class_by_name('os.system'))",
    "dict(net_arch=[64], **extra)",
    "dict(net_arch=[2 ** 6])",
    "lambda: 0",
])
def test_policy_kwargs_strings_that_are_code_are_refused(tmp_path, monkeypatch, text):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ValueError, match="not allowed|must be"):
        parse_section("sac", {"n_timesteps": 10, "policy_kwargs": text}, "f.yml")
    assert not (tmp_path / "pwned").exists()


@pytest.mark.parametrize(("change", "match"), [
    ({"vec_env_wrapper": ["rl_zoo3.wrappers.TimeFeatureWrapper"]}, "vec_env_wrapper must be"),
    ({"vec_env_wrapper": [{"agents.rl.vec_env.RewardScale": {"scale": 0.0}}]}, "> 0"),
    ({"reward_scale": 10.0}, "give reward_scale once"),
    ({"obs_asinh_scale": OBS_ASINH_SCALE}, "give the asinh map once"),
    ({"env_wrapper": "gymnasium.wrappers.ClipAction"}, "env_wrapper is a Zoo key"),
    ({"callback": "rl_zoo3.callbacks.ParallelTrainCallback"}, "callback is a Zoo key"),
    ({"policy": "my_module.MyPolicy"}, "imports no policy class"),
    ({"normalize": True}, "cannot be combined"),
    ({"noise_type": "normal"}, "needs noise_std"),
    ({"env_kwargs": {"control_dt": 0.01, "base": "lqr"}}, "env_kwargs.base must be"),
    ({"env_kwargs": {"control_dt": 0.01, "residual_scale": -1}}, "residual_scale must be"),
    ({"policy_kwargs": "dict(features_extractor_class=get_class_by_name("
                       "'agents.rl.features.AsinhObs'), features_extractor_kwargs="
                       "dict(scale=[0.01, 0.02] + [1.0] * 13))"}, "not allowed"),
    ({"policy_kwargs": "dict(features_extractor_class=get_class_by_name("
                       "'agents.rl.features.AsinhObs'), features_extractor_kwargs="
                       "dict(scale=[0.01, 0.02, 0.1, 0.1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1]))"},
     "same for the entries"),
])
def test_bad_sections_are_refused_naming_the_key(change, match):
    section = {**yaml.safe_load((HYPERPARAMS_DIR / "sac.yml").read_text())[ENV_ID], **change}
    with pytest.raises(ValueError, match=match):
        parse_section("sac", section, "sac.yml")


# -- the documented commands, as typed ----------------------------------------------------------

@pytest.mark.slow
def test_documented_zoo_commands_run(tmp_path):
    """docs/rl.md's train and enjoy commands, as subprocesses from the repository root."""
    log = tmp_path / "logs"
    py = [sys.executable, "-m"]
    subprocess.run([*py, "rl_zoo3.train", "--algo", "sac", "--env", ENV_ID, "--gym-packages",
                    "fohflc_gym", "--conf-file", "agents/hyperparams/sac.yml", "-n", "200",
                    "--eval-freq", "-1", "-f", str(log), "--seed", "0"], cwd=ROOT, check=True,
                   capture_output=True, timeout=300)
    out = subprocess.run([*py, "rl_zoo3.enjoy", "--algo", "sac", "--env", ENV_ID,
                          "--gym-packages", "fohflc_gym", "-f", str(log), "--exp-id", "1", "-n",
                          "400", "--no-render", "--deterministic"], cwd=ROOT, check=True,
                         capture_output=True, text=True, timeout=300).stdout
    assert "Episode Length 400" in out
