"""The newcomer's paths (issue 21): every documented route walked from the outside, as an RL
researcher, an optimisation researcher and a control engineer would, following only the README,
docs/ and ``--help``."""

from __future__ import annotations

import importlib.util
import json
import math
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import tuners
import tuners.registry as registry
from fohflc.cli import build_parser, main

ROOT = Path(__file__).resolve().parent.parent
PROJECT = ("fohflc_gym", "agents", "tuners", "fohflc")


@pytest.fixture
def clean_registry(monkeypatch):
    """The tuner registry as it was before the test (tests register tuners of their own)."""
    monkeypatch.setattr(registry, "_registered", dict(registry._registered))
    monkeypatch.setattr(registry, "_loaded_from", dict(registry._loaded_from))
    monkeypatch.setattr(registry, "load_specs", dict(registry.load_specs))


def _code_blocks(path: Path, lang: str = "python") -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", path.read_text(), flags=re.S)


# -- the RL researcher ----------------------------------------------------------------------------

@pytest.fixture
def sb3():
    return pytest.importorskip("stable_baselines3")


def test_sb3_trains_on_the_documented_vector_env(sb3):
    from stable_baselines3 import PPO, SAC

    from agents.rl import asinh_policy_kwargs, make_vec_env
    from agents.rl.features import AsinhObs
    from agents.rl.vec_env import OBS_ASINH_SCALE, asinh_scales

    venv = make_vec_env(2, control_dt=0.01, seed=0)
    model = PPO("MlpPolicy", venv, policy_kwargs=asinh_policy_kwargs(net_arch=[8]), n_steps=64,
                batch_size=64, n_epochs=1, device="cpu", seed=0)
    model.learn(128)
    assert model.num_timesteps == 128
    # the observation map is the policy's: it sees raw observations, mapped inside
    fe = model.policy.features_extractor
    assert isinstance(fe, AsinhObs)
    assert fe.scale_list == asinh_scales(OBS_ASINH_SCALE).tolist()
    obs = venv.reset()
    import torch

    with torch.no_grad():
        mapped = fe(torch.as_tensor(obs, dtype=torch.float32)).numpy()
    np.testing.assert_allclose(mapped, np.arcsinh(obs / fe.scale_list), rtol=1e-5, atol=1e-6)
    SAC("MlpPolicy", make_vec_env(1, control_dt=0.01, seed=0),
        policy_kwargs=asinh_policy_kwargs(net_arch=[8]), learning_starts=20, batch_size=16,
        buffer_size=500, device="cpu", seed=0).learn(40)


def test_reward_scale_takes_effect_and_the_monitor_reports_minus_cof(sb3):
    from agents.rl import make_vec_env

    scaled, plain = (make_vec_env(2, control_dt=0.01, seed=0, reward_scale=s) for s in (None, 1))
    scaled.reset()
    plain.reset()
    a = np.zeros((2, 2), dtype=np.float32)
    returns, cofs = [], []
    for _ in range(400):  # one whole 4 s episode at 10 ms
        r_s, d_s, i_s = scaled.step(a)[1:]
        r_p, d_p, i_p = plain.step(a)[1:]
        np.testing.assert_allclose(r_s, 100.0 * r_p, rtol=1e-6)
    assert d_s.all() and d_p.all()
    for info in i_s:  # VecMonitor sits below the scale: SB3's ep_rew_mean is -COF
        returns.append(info["episode"]["r"])
        cofs.append(info["cof"])
    np.testing.assert_allclose(returns, -np.asarray(cofs), rtol=1e-5)


def test_make_vec_env_refuses_bad_input_naming_the_parameter(sb3):
    from agents.rl import asinh_policy_kwargs, make_vec_env

    with pytest.raises(TypeError, match="control_dt"):  # required: no hidden default
        make_vec_env(2)
    for kw, name in (({"n_envs": 0}, "n_envs"), ({"control_dt": -1.0}, "control_dt"),
                     ({"reward_scale": 0.0}, "reward_scale"), ({"seed": -1}, "seed"),
                     ({"bogus": 1}, r"does not take \['bogus'\]")):
        args = {"n_envs": 2, "control_dt": 0.01, **kw}
        with pytest.raises(ValueError, match=name):
            make_vec_env(args.pop("n_envs"), **args)
    with pytest.raises(ValueError, match="obs_asinh_scale needs exactly the groups"):
        asinh_policy_kwargs({"e": 0.01})


def test_sb3_refuses_the_gymnasium_vector_env_as_the_docs_say(sb3):
    import gymnasium as gym
    from stable_baselines3 import PPO

    import fohflc_gym  # noqa: F401

    vec = gym.make_vec("fohflc_gym/TwoLinkArm-v0", num_envs=2,
                       vectorization_mode="vector_entry_point")
    with pytest.raises(ValueError, match="not a Gymnasium environment"):
        PPO("MlpPolicy", vec, device="cpu")


@pytest.mark.filterwarnings("ignore:Path .* does not exist")  # SB3 creates runs/
def test_the_readme_sb3_snippet_runs(tmp_path, monkeypatch, sb3):
    block = next(b for b in _code_blocks(ROOT / "README.md") if "make_vec_env" in b)
    assert "control_dt=0.01" in block and "reward_scale" in block
    assert "asinh_policy_kwargs" in block
    code = re.sub(r"\.learn\([^)]*\)", ".learn(4_096)", block)  # one rollout, not 200k steps
    monkeypatch.chdir(tmp_path)
    ns: dict = {}
    exec(compile(code, "README.md", "exec"), ns)  # noqa: S102  (the README's own lines)
    assert ns["model"].num_timesteps == 4_096


def _foreign_zip(tmp_path: Path) -> Path:
    from stable_baselines3 import PPO

    from agents.rl import asinh_policy_kwargs, make_vec_env

    path = tmp_path / "foreign_ppo.zip"
    PPO("MlpPolicy", make_vec_env(1, control_dt=0.01), policy_kwargs=asinh_policy_kwargs(
        net_arch=[8]), n_steps=32, batch_size=32, device="cpu", seed=0).save(path)
    return path


def test_foreign_zip_needs_its_control_period(tmp_path, capsys, sb3):
    z = _foreign_zip(tmp_path)
    argv = ["evaluate", "--policy", str(z), "--trust-pickle", "--scenarios", "nominal",
            "--plots", "none", "--no-progress-bar", "--out", str(tmp_path / "ev")]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "records no control period" in err and "--control-dt" in err
    assert not (tmp_path / "ev" / "evaluation.json").exists()
    assert main(argv + ["--control-dt", "0.01"]) == 0
    rec = json.loads((tmp_path / "ev" / "evaluation.json").read_text())
    assert rec["control_dt"] == 0.01
    assert rec["policies"][0]["meta"]["env_kwargs"]["control_dt"] == 0.01
    # the help says so too
    text = " ".join(_help("evaluate").split())
    assert "required for a zip without a record" in text


def _retrained(src: Path, dst: Path, **changes) -> Path:
    """A copy of a model whose record says it was trained otherwise (hyperparameters, budget)."""
    import zipfile

    from agents.rl.policies import META_NAME, write_meta

    dst.parent.mkdir(parents=True, exist_ok=True)
    shutil.copy(src, dst)
    with zipfile.ZipFile(dst) as z:
        meta = json.loads(z.read(META_NAME))
    meta.pop("format")
    for key, value in changes.items():
        section, _, name = key.partition(".")
        meta[section] = {**meta[section], name: value}
    write_meta(dst, meta)
    return dst


def test_unrelated_models_are_reported_side_by_side(tmp_path, sb3):
    from agents.rl.policies import MODELS_DIR

    ppo = MODELS_DIR / "ppo.zip"
    if not ppo.is_file():
        pytest.skip("no shipped ppo.zip")
    a = _retrained(ppo, tmp_path / "a" / "ppo.zip")
    b = _retrained(ppo, tmp_path / "b" / "ppo.zip", **{"hyperparams.learning_rate": 1e-3})
    c = _retrained(ppo, tmp_path / "c" / "ppo.zip", **{"train.timesteps_requested": 400_000})
    out = tmp_path / "ev"
    assert main(["evaluate", "--policy", str(a), str(b), str(c), "--label", "ppo-a", "--label",
                 "ppo-b", "--label", "ppo-c", "--scenarios", "nominal", "--plots", "none",
                 "--no-reference", "--no-progress-bar", "--out", str(out)]) == 0
    assert not (out / "intervals.md").exists()  # three models, no seeds of anything
    rec = json.loads((out / "evaluation.json").read_text())
    assert rec["intervals"] is None and rec["pooling"]["groups"] == {}
    why = {u["label"]: u["reason"] for u in rec["pooling"]["unpooled"]}
    assert set(why) == {"ppo-a", "ppo-b", "ppo-c"}
    assert "learning_rate" in why["ppo-b"] and "budget (400000 vs 4000000 steps)" in why["ppo-c"]
    md = (out / "comparison.md").read_text()
    assert "pooled as seeds (intervals.md) only when they share algorithm, hyperparameters" in md
    # two seeds of one configuration (another seed, another best step) are pooled
    d = _retrained(ppo, tmp_path / "d" / "ppo.zip", **{"train.seed": 9,
                                                       "train.num_timesteps": 3_500_000})
    assert main(["evaluate", "--policy", str(a), str(d), "--label", "s1", "--label", "s9",
                 "--scenarios", "nominal", "--plots", "none", "--no-reference",
                 "--no-progress-bar", "--out", str(tmp_path / "ev2")]) == 0
    iv = (tmp_path / "ev2" / "intervals.md").read_text()
    assert "#### ppo: 2 seeds (s1, s9)" in iv
    assert "With 2 seeds the per-scenario intervals cannot tell much" in iv


# -- the control engineer --------------------------------------------------------------------------

def test_profiles_live_in_the_core():
    from fohflc.studies import deployment as study
    from fohflc_gym import PROFILES, Deployment, encoder_resolution

    assert study.PROFILES is PROFILES  # one owner; the study re-exports it
    assert encoder_resolution(16) == 2 * math.pi / 65536
    dep = Deployment.from_profile("industrial", control_dt=1e-3, noise_seed=4)
    assert dep == study.deployment_for("industrial", 1e-3, 4)
    assert (dep.encoder_resolution, dep.sensor_noise, dep.delay, dep.torque_rate_limit,
            dep.noise_seed) == (encoder_resolution(16), (5e-5, 5e-3), 1e-3, 1e4, 4)
    assert Deployment.from_profile("ideal").ideal
    with pytest.raises(ValueError, match=r"control_dt \[s\] is needed for the 'hobby' profile"):
        Deployment.from_profile("hobby")
    with pytest.raises(ValueError, match="profile must be one of"):
        Deployment.from_profile("lab", 1e-3)
    with pytest.raises(ValueError, match="bits"):
        encoder_resolution(0)
    over = Deployment.resolve({"profile": "industrial", "delay": 0.0}, 1e-3)
    assert over.delay == 0.0 and over.encoder_resolution == dep.encoder_resolution
    with pytest.raises(ValueError, match="deployment keys must be among"):
        Deployment.resolve({"profile": "industrial", "bits": 3}, 1e-3)
    env_kw = dep.env_kwargs()
    assert "noise_seed" not in env_kw and env_kw["delay"] == 1e-3


def test_fohflc_evaluate_profile_industrial(tmp_path, sb3, capsys):
    from agents.rl.policies import MODELS_DIR, classical_policy, load_learned
    from fohflc_gym import Deployment
    from fohflc_gym.evaluate import evaluate

    learned = ["ppo"] if (MODELS_DIR / "ppo.zip").is_file() else []
    out = tmp_path / "ev"
    # no PID gains tuned under industrial exist (--gains tuned refuses): the ideal-tuned ones,
    # named, are judged under industrial with a warning saying so
    shipped = str(MODELS_DIR / "pid_tuned_dt0.01.json")
    assert main(["evaluate", "--policy", "pid", *learned, "--scenarios", "nominal",
                 "--profile", "industrial", "--plots", "none", "--no-progress-bar",
                 "--gains-file", shipped, "--out", str(out)]) == 0
    assert "tuned under ideal sensing" in capsys.readouterr().err
    rec = json.loads((out / "evaluation.json").read_text())
    dep = Deployment.from_profile("industrial", 0.01)
    assert rec["deployment"] == dep.to_dict() and rec["profile"] == "industrial"
    assert rec["provenance"]["conditions"]["deployment"] == dep.to_dict()
    cof = {p["label"]: p["rows"][0]["cof"] for p in rec["policies"]}
    pid = evaluate(classical_policy("pid", 0.01), "nominal", "sampled", 0.01, deployment=dep)
    assert cof["pid"] == pid.cof
    assert cof["pid"] != evaluate(classical_policy("pid", 0.01), "nominal", "sampled", 0.01).cof
    if learned:
        assert cof["ppo"] == evaluate(load_learned("ppo"), "nominal", "sampled",
                                      deployment=dep).cof
    assert "(ideal sensing: conditions need samples)" in (out / "comparison.md").read_text()
    # the individual flags replace the profile's values
    out2 = tmp_path / "ev2"
    assert main(["evaluate", "--policy", "pid", "--scenarios", "nominal", "--profile",
                 "industrial", "--delay", "0", "--encoder-bits", "12", "--plots", "none",
                 "--no-reference", "--no-progress-bar", "--gains-file", shipped,
                 "--out", str(out2)]) == 0
    d2 = json.loads((out2 / "evaluation.json").read_text())["deployment"]
    assert d2["delay"] == 0.0 and d2["encoder_resolution"] == 2 * math.pi / 4096
    assert d2["sensor_noise"] == [5e-5, 5e-3]


def test_evaluate_policies_takes_the_conditions(tmp_path, sb3):
    from agents.gains import MODELS_DIR, GainsConditionsWarning
    from agents.rl import evaluate_policies

    with pytest.warns(GainsConditionsWarning, match="judged under the hobby profile"):
        rep = evaluate_policies(["pid"], ["nominal"], tmp_path / "ev", plots="none",
                                progress=False, continuous_reference=False,
                                gains_files=[MODELS_DIR / "pid_tuned_dt0.01.json"],
                                deployment={"profile": "hobby", "noise_seed": 2})
    rec = json.loads((tmp_path / "ev" / "evaluation.json").read_text())
    assert rec["deployment"]["noise_seed"] == 2 and rec["deployment"]["delay"] == 0.01
    assert rep.entries[0].rows[0]["cof"] > 0
    with pytest.raises(ValueError, match="profile must be one of"):
        evaluate_policies(["pid"], ["nominal"], tmp_path / "bad", deployment="lab")
    assert not (tmp_path / "bad").exists()  # refused before any work


def test_fohflc_simulate_takes_the_conditions(tmp_path, capsys):
    from agents.gains import policy_from_gains
    from fohflc_gym import Deployment
    from fohflc_gym.evaluate import evaluate

    out = tmp_path / "sim"
    assert main(["simulate", "--controller", "pid", "--gains", "default", "--timing",
                 "sampled", "--control-dt", "1e-3", "--profile", "industrial", "--out",
                 str(out)]) == 0
    rec = json.loads((out / "simulate.json").read_text())
    dep = Deployment.from_profile("industrial", 1e-3)
    assert rec["provenance"]["conditions"]["deployment"] == dep.to_dict()
    ctrl = policy_from_gains("pid", "default", control_dt=1e-3)
    assert rec["metrics"]["cof"] == evaluate(ctrl, "nominal", "sampled", 1e-3,
                                             deployment=dep).cof
    assert "industrial sensing" in capsys.readouterr().out
    assert main(["simulate", "--controller", "pid", "--profile", "industrial", "--out",
                 str(tmp_path / "c")]) == 2
    assert "need timing='sampled'" in capsys.readouterr().err


def test_plant_params_against_the_scenarios():
    """``PlantParams()`` is eq. 1 as printed; every scenario's plant is ``PAPER_PLANT``
    (g22 = 0): the two differ in the gravity reading only, and the docs say which is which."""
    import dataclasses

    from fohflc_gym import PAPER_PLANT, SCENARIOS, PlantParams
    from fohflc_gym.control.model_based import DesignerModel
    from fohflc_gym.plant import gravity

    assert PlantParams().gravity == "vertical" and PAPER_PLANT.gravity == "joint1"
    assert dataclasses.replace(PlantParams(), gravity="joint1") == PAPER_PLANT
    assert {sc.plant for sc in SCENARIOS.values()} == {PAPER_PLANT}
    assert DesignerModel().plant == PAPER_PLANT  # the model-based controllers' default
    q = np.array([0.3, 0.5])
    assert gravity(q, PlantParams())[1] != 0.0 and gravity(q, PAPER_PLANT)[1] == 0.0
    design = (ROOT / "docs" / "design.md").read_text()
    row = next(line for line in design.splitlines() if line.startswith("| gravity |"))
    assert "PAPER_PLANT" in row and "PlantParams()" in row
    assert "PAPER_PLANT" in (ROOT / "fohflc_gym" / "__init__.py").read_text()


def test_public_names_import_from_where_the_docs_say():
    from fohflc_gym import OperatorOptions
    from fohflc_gym.control.options import OperatorOptions as owner

    assert OperatorOptions is owner
    docs = [ROOT / "README.md", ROOT / "CONTRIBUTING.md", *sorted((ROOT / "docs").glob("*.md"))]
    seen = 0
    for path in docs:
        for block in _code_blocks(path):
            for line in block.splitlines():
                m = re.match(r"\s*from ([\w.]+) import ([\w, ]+?)\s*(#.*)?$", line)
                if not m or m.group(1) == "__future__":
                    continue
                module, names = m.group(1), [n.strip() for n in m.group(2).split(",")]
                top = module.split(".")[0]
                if top not in PROJECT and importlib.util.find_spec(top) is None:
                    continue  # the user's own module of an example (my_es)
                if module == "agents.nmpc":
                    pytest.importorskip("casadi")
                mod = __import__(module, fromlist=names)
                for n in names:
                    assert hasattr(mod, n), f"{path.name}: from {module} import {n}"
                    seen += 1
    assert seen > 30


# -- every command says what it writes -------------------------------------------------------------

def _help(*command: str) -> str:
    parser = build_parser()
    sub = parser
    for c in command:
        sub = next(a for a in sub._actions if a.__class__.__name__ == "_SubParsersAction") \
            .choices[c]
    return sub.format_help()


def test_every_help_lists_every_file_it_writes(monkeypatch):
    monkeypatch.setenv("COLUMNS", "100000")  # no wrapping (textwrap breaks at hyphens)
    from agents.rl.train import run_files
    from fohflc import simulate, tune
    from fohflc.studies import deployment, robustness

    expected = {
        ("simulate",): simulate.SIMULATE_FILES,
        ("tune",): (*tune.TUNE_FILES, "checkpoint/"),
        ("compare-tuners",): (*tune.COMPARE_FILES, "runs/<tuner>-seed<s>/"),
        ("train-rl",): (*run_files("<algo>"), "checkpoints/", "eval/evaluations.npz", "tb/"),
        ("evaluate",): ("<label>.csv", "<label>.md", "comparison.csv", "comparison.md",
                        "intervals.md", "evaluation.json", "plots/<scenario>.png"),
        ("reproduce",): ("table4/5/6.md", "beyond_paper.md", "gains.md", "gains_<kind>.json",
                         "fig2_payload.png", "fig5_membership.png", "fig6_surfaces.png",
                         "fig8_nominal.png", "fig9_dist-both.png", "convergence.png",
                         "report.md", "results.json", "state.json", "tuning/"),
        ("study", "deployment"): (*deployment.OUT_FILES, "cells/", "tuning/"),
        ("study", "robustness"): (*robustness.OUT_FILES, "cells/", "tuning/", "sweeps/"),
        ("study", "pareto"): ("front.json", "front.png", "tuning/"),
        ("study", "assumptions"): ("assumptions.json", "assumptions_link2.png", "--markdown"),
        ("study", "fidelity"): ("--out FILE",), ("study", "step-growth"): ("--out FILE",),
    }
    for command, files in expected.items():
        text = " ".join(_help(*command).split())
        missing = [f for f in files if f not in text]
        assert not missing, f"fohflc {' '.join(command)} --help does not name {missing}"


# -- the optimisation researcher ------------------------------------------------------------------

PLAIN_TUNER = '''
"""A tuner in a plain file, loaded with --tuner-module (no packaging)."""
import numpy as np

from tuners import Tuner

__version__ = "0.3"


class HillClimb(Tuner):
    """Gaussian steps from the best point so far."""

    name = "plain-hill"

    def __init__(self, batch: int = 4, sigma: float = 0.1) -> None:
        self.batch = batch
        self.sigma = sigma

    def search(self, problem):
        rng = problem.rng
        best = rng.random((1, problem.dim))
        f_best = problem.evaluate(best)[0]
        while problem.remaining > 0:
            k = min(self.batch, problem.remaining)
            x = np.clip(best + self.sigma * rng.standard_normal((k, problem.dim)), 0, 1)
            f = problem.evaluate(x)
            if f.min() < f_best:
                best, f_best = x[f.argmin()][None, :], f.min()
'''


def _plain_tuner(tmp_path: Path) -> Path:
    path = tmp_path / "my_tuner.py"
    path.write_text(PLAIN_TUNER)
    return path


def test_tuner_module_from_a_plain_file(tmp_path, clean_registry, capsys):
    path = _plain_tuner(tmp_path)
    out = tmp_path / "cmp"
    assert main(["compare-tuners", "--tuner-module", str(path), "--tuners", "random,plain-hill",
                 "--controller", "pid", "--budget", "12", "--seeds", "3", "--duration", "0.05",
                 "--set", "random.batch_size=4", "--quiet", "--out", str(out)]) == 0
    rec = json.loads((out / "compare.json").read_text())
    cond = rec["config"]["provenance"]["conditions"]
    o = cond["tuner_origins"]["plain-hill"]
    assert o["source"] == "module" and o["version"] == "0.3"
    assert o["sha256"] == __import__("hashlib").sha256(path.read_bytes()).hexdigest()
    # no absolute paths of this machine in a record: relative to the cwd, else the name
    assert o["file"] == "my_tuner.py" and cond["tuner_modules"] == ["my_tuner.py"]
    assert cond["tuner_origins"]["random"]["source"] == "builtin"
    assert cond["tuner_origins"]["random"]["version"]
    # three seeds: the tables say the interval of the median cannot be had
    md = (out / "compare.md").read_text()
    assert "(too few runs: see the warning)" in md
    assert "covers the median with probability 0.75" in md and "at least 6 seeds" in md
    assert rec["summary"]["plain-hill"]["median_ci95_supported"] is False
    # tune takes it too, and --help lists it among the tuners
    assert main(["tune", "--tuner-module", f"{path}:HillClimb", "--tuner", "plain-hill",
                 "--controller", "pid", "--budget", "8", "--duration", "0.05", "--quiet",
                 "--out", str(tmp_path / "tune")]) == 0
    gains = json.loads((tmp_path / "tune" / "gains.json").read_text())
    assert gains["provenance"]["conditions"]["tuner_origins"]["plain-hill"]["version"] == "0.3"
    capsys.readouterr()
    with pytest.raises(SystemExit):
        main(["tune", "--tuner-module", str(path), "--help"])
    assert "plain-hill" in capsys.readouterr().out


def test_tuner_module_errors_are_one_line(tmp_path, clean_registry, capsys):
    assert main(["tune", "--tuner-module", str(tmp_path / "nope.py"), "--out",
                 str(tmp_path / "x")]) == 2
    assert "does not exist" in capsys.readouterr().err
    empty = tmp_path / "empty.py"
    empty.write_text("X = 1\n")
    assert main(["tune", "--tuner-module", str(empty), "--out", str(tmp_path / "x")]) == 2
    assert "defines no subclass of tuners.Tuner" in capsys.readouterr().err
    with pytest.raises(ValueError, match="has no attribute 'Nope'"):
        tuners.load_module(f"{_plain_tuner(tmp_path)}:Nope")


def test_in_process_registration_reaches_the_command_line(tmp_path, clean_registry):
    """The route docs/tuners.md shows: ``tuners.register`` then ``fohflc.cli.main``."""
    import tuners.compare

    ns: dict = {"__name__": "my_session"}
    exec(PLAIN_TUNER, ns)  # noqa: S102
    tuners.register("mine", ns["HillClimb"])
    out = tmp_path / "cmp"
    assert main(["compare-tuners", "--tuners", "mine,random", "--controller", "pid",
                 "--budget", "8", "--seeds", "2", "--duration", "0.05", "--quiet",
                 "--out", str(out)]) == 0
    cond = json.loads((out / "compare.json").read_text())["config"]["provenance"]["conditions"]
    assert cond["tuner_origins"]["mine"]["source"] == "registered"
    res = tuners.compare.compare(lambda x: (x ** 2).sum(axis=1), np.tile([-1.0, 1.0], (3, 1)),
                                 {"mine": {}, "random": {"batch_size": 4}}, 20, [0, 1])
    assert set(res.results) == {"mine", "random"}


def test_a_file_tuner_runs_in_a_fresh_worker_process(tmp_path, clean_registry):
    """``--distribute runs``: a worker has none of the caller's registrations and loads the
    tuner's file again from its spec."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    from tuners.compare import compare
    from tuners.testfunctions import sphere

    tuners.load_module(str(_plain_tuner(tmp_path)))
    box = np.tile([-1.0, 1.0], (3, 1))
    local = compare(sphere, box, ["plain-hill"], 12, [0, 1])
    with ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn")) as pool:
        spread = compare(sphere, box, ["plain-hill"], 12, [0, 1], executor=pool,
                         distribute="runs")
    assert [r.fun for r in spread.results["plain-hill"]] == \
        [r.fun for r in local.results["plain-hill"]]


def test_library_tuner_versions_are_in_the_provenance(tmp_path):
    pytest.importorskip("cma")
    out = tmp_path / "cmp"
    assert main(["compare-tuners", "--tuners", "cma-es", "--controller", "pid", "--budget", "12",
                 "--seeds", "1", "--duration", "0.05", "--quiet", "--out", str(out)]) == 0
    prov = json.loads((out / "compare.json").read_text())["config"]["provenance"]
    import cma

    assert prov["versions"]["cma"] == cma.__version__
    assert prov["conditions"]["tuner_origins"]["cma-es"]["library_version"] == cma.__version__


def test_median_interval_needs_six_runs():
    from tuners.compare import median_ci, median_ci_min_runs, range_coverage

    assert median_ci_min_runs() == 6 and range_coverage(3) == 0.75
    assert range_coverage(5) < 0.95 <= range_coverage(6)
    v = [3.0, 1.0, 2.0]
    lo, hi = median_ci(v)
    assert min(v) <= lo <= hi <= max(v)  # the bootstrap never leaves the range


def test_tuner_module_from_the_shell(tmp_path):
    path = _plain_tuner(tmp_path)
    exe = shutil.which("fohflc")
    cmd = [exe] if exe else [sys.executable, "-m", "fohflc"]
    p = subprocess.run(cmd + ["tune", "--tuner-module", str(path), "--tuner", "plain-hill",
                              "--controller", "pid", "--budget", "8", "--duration", "0.05",
                              "--quiet", "--out", str(tmp_path / "t")],
                       capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    assert (tmp_path / "t" / "gains.json").is_file()
