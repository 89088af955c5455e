"""The `fohflc` console script, run as a user runs it."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

FOHFLC = shutil.which("fohflc") or f"{sys.executable} -m fohflc"


def run(*args, cwd=None):
    cmd = FOHFLC.split() + list(args)
    return subprocess.run(cmd, capture_output=True, text=True, cwd=cwd, timeout=600)


def test_simulate_paper_fohflc_writes_json_and_figure(tmp_path):
    out = tmp_path / "nominal"
    p = run("simulate", "--controller", "fohflc", "--gains", "paper", "--scenario", "nominal",
            "--out", str(out))
    assert p.returncode == 0, p.stderr
    res = json.loads((out / "simulate.json").read_text())
    assert res["config"]["scenario"]["name"] == "nominal"
    assert res["config"]["params"]["Ku1"] == 300.0
    iae = res["metrics"]["iae"]
    assert len(iae) == 2 and all(v > 0 for v in iae)
    assert res["metrics"]["cof"] == pytest.approx(sum(iae))
    assert f"{iae[0]:.4g}" in p.stdout
    assert (out / "simulate.png").stat().st_size > 10_000


def test_simulate_gains_file_sampled_and_errors(tmp_path):
    gains = tmp_path / "pid.json"
    gains.write_text(json.dumps({"kind": "pid", "params": {
        "Kp1": 300, "Ki1": 300, "Kd1": 6, "Kp2": 150, "Ki2": 150, "Kd2": 3}}))
    p = run("simulate", "--controller", "pid", "--gains", str(gains), "--scenario", "dist-both",
            "--timing", "sampled", "--control-dt", "2e-4", "--out", str(tmp_path / "o"))
    assert p.returncode == 0, p.stderr
    res = json.loads((tmp_path / "o" / "simulate.json").read_text())
    assert res["config"]["timing"] == "sampled" and res["config"]["control_dt"] == 2e-4
    p = run("simulate", "--controller", "fohflc", "--gains", str(gains), "--out",
            str(tmp_path / "x"))
    assert p.returncode == 2 and "pid gains, not fohflc" in p.stderr
    p = run("simulate", "--controller", "pid", "--gains", "paper", "--out", str(tmp_path / "x"))
    assert p.returncode == 2 and "no PID gains" in p.stderr
    p = run("simulate", "--scenario", "moon")
    assert p.returncode != 0 and "moon" in p.stderr


def test_simulate_states_its_torque_limit_writes_csv_and_never_overwrites(tmp_path):
    out = tmp_path / "s"
    # The paper-budget tune's FOHFLC, sampled at 1e-4 s: gains on the 300 bound demand hundreds
    # of N m unlimited.
    gains = str(Path(__file__).resolve().parents[1] / "docs/results/reproduce/gains_fohflc.json")
    gains = ["--gains", gains, "--timing", "sampled", "--control-dt", "1e-4"]
    p = run("simulate", *gains, "--out", str(out))
    assert p.returncode == 0, p.stderr
    res = json.loads((out / "simulate.json").read_text())
    # The env's default limit applies unless the user asks for the paper's unlimited world.
    assert res["provenance"]["conditions"]["torque_limit"] == 20.0
    assert res["config"]["torque_limit"] == 20.0 and "torque limit 20 N m" in p.stdout
    assert max(res["metrics"]["peak_torque"]) <= 20.0
    assert res["provenance"]["versions"]["numpy"] and res["provenance"]["cpu"]["model"]
    assert res["provenance"]["command"].startswith("fohflc simulate")
    lines = (out / "simulate.csv").read_text().splitlines()
    assert lines[0] == "t,theta1,theta2,theta_ref1,theta_ref2,e1,e2,tau1,tau2"
    row = [float(v) for v in lines[100].split(",")]
    assert row[5] == pytest.approx(row[3] - row[1], abs=1e-15)  # e1 = theta_ref1 - theta1
    before = (out / "simulate.json").read_text()
    p = run("simulate", *gains, "--out", str(out))
    assert p.returncode == 2 and "--overwrite" in p.stderr
    assert (out / "simulate.json").read_text() == before
    p = run("simulate", *gains, "--out", str(out), "--overwrite", "--torque-limit", "inf")
    assert p.returncode == 0, p.stderr
    res = json.loads((out / "simulate.json").read_text())
    assert res["provenance"]["conditions"]["torque_limit"] == "inf"
    assert max(res["metrics"]["peak_torque"]) > 20.0


@pytest.mark.parametrize("bad", ["-1", "0", "nan", "abc"])
def test_simulate_refuses_bad_torque_limit(bad, tmp_path):
    p = run("simulate", "--torque-limit", bad, "--out", str(tmp_path / "x"))
    assert p.returncode == 2 and "--torque-limit" in p.stderr
    assert not (tmp_path / "x").exists()


def test_simulate_refuses_file_valued_out(tmp_path):
    f = tmp_path / "afile"
    f.write_text("keep")
    p = run("simulate", "--out", str(f))
    assert p.returncode == 2 and "is a file" in p.stderr and str(f) in p.stderr
    assert f.read_text() == "keep"


def test_version_and_one_registry_of_subcommands(capsys):
    import fohflc
    from fohflc.cli import build_parser, main

    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0 and capsys.readouterr().out.strip() == f"fohflc {fohflc.__version__}"
    sub = next(a for a in build_parser()._actions if a.dest == "command")
    assert list(sub.choices) == ["simulate", "reproduce", "tune", "compare-tuners", "train-rl",
                                 "search-rl", "evaluate", "study", "export"]
    assert list(sub.choices["study"]._actions[-1].choices) == [
        "assumptions", "step-growth", "deployment", "design-compare", "fair", "fidelity", "pareto",
        "robustness", "score", "tuner-suite", "reproduce"]


def test_choices_come_from_the_registries():
    import tuners
    from agents import POLICIES
    from fohflc.cli import build_parser
    from fohflc_gym.scenarios import SCENARIOS

    sub = next(a for a in build_parser()._actions if a.dest == "command")

    def choices(cmd, dest):
        return next(a.choices for a in sub.choices[cmd]._actions if a.dest == dest)

    for cmd in ("simulate", "tune", "compare-tuners"):
        assert choices(cmd, "controller") == list(POLICIES)
        assert choices(cmd, "scenario") == list(SCENARIOS)
    assert choices("tune", "tuner") == tuners.available()


def test_rl_commands_without_the_rl_extra_fail_in_one_line(monkeypatch, capsys, tmp_path):
    import importlib.util

    from fohflc.cli import main

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "torch" else real(name, *a))
    for argv in (["train-rl", "--algo", "sac", "--out", str(tmp_path / "t")],
                 ["evaluate", "--policy", "pid", "sac", "--out", str(tmp_path / "e")]):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and 'pip install -e ".[rl]"' in err, err
    assert not any(tmp_path.iterdir())


def test_one_progress_flag_and_its_deprecated_alias(capsys):
    """--quiet and --no-progress-bar meant the same; the second is a hidden alias that warns."""
    from fohflc.cli import build_parser

    p = build_parser()
    with pytest.warns(FutureWarning, match="--no-progress-bar is deprecated; use --quiet"):
        args = p.parse_args(["evaluate", "--policy", "pid", "--no-progress-bar"])
    assert args.quiet is True
    assert p.parse_args(["evaluate", "--policy", "pid", "--quiet"]).quiet is True
    assert p.parse_args(["study", "tuner-suite"]).quiet is False
    with pytest.raises(SystemExit):
        p.parse_args(["evaluate", "--help"])
    assert "--no-progress-bar" not in capsys.readouterr().out


def test_one_meaning_of_quick():
    from fohflc.reproduce import BUDGETS, budget_name
    from fohflc.studies.toolkit import parse_budget

    assert parse_budget("quick") == parse_budget("quick", 1) == 500
    assert parse_budget("paper") == BUDGETS["paper"].evaluations == 5025
    with pytest.warns(FutureWarning, match="--budget quick is now --budget smoke"):
        assert budget_name("quick") == "smoke"
    with pytest.raises(ValueError, match="budget must be one of"):
        budget_name("fast")


def test_evaluate_of_classical_controllers_needs_no_rl_library(tmp_path):
    """`fohflc evaluate --policy pid` in a process where torch, SB3 and the Zoo cannot be
    imported (the rl extra absent): classical evaluation lives in `agents.evaluation`."""
    import subprocess
    import sys

    code = (
        "import importlib.abc, importlib.util, sys\n"
        "RL = ('torch', 'stable_baselines3', 'rl_zoo3', 'tensorboard')\n"
        "class Block(importlib.abc.MetaPathFinder):\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name.split('.')[0] in RL:\n"
        "            raise ImportError('blocked ' + name)\n"
        "sys.meta_path.insert(0, Block())\n"
        "real = importlib.util.find_spec\n"
        "importlib.util.find_spec = lambda n, *a: None if n.split('.')[0] in RL else real(n, *a)\n"
        "from fohflc.cli import main\n"
        f"sys.exit(main(['evaluate', '--policy', 'pid', '--scenarios', 'nominal', '--plots', "
        f"'none', '--no-reference', '--no-progress-bar', '--out', {str(tmp_path / 'e')!r}]))\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    assert (tmp_path / "e" / "comparison.md").exists()


def test_reproduce_is_also_a_study(monkeypatch, tmp_path):
    """``fohflc study reproduce`` is ``fohflc reproduce``: the same options, the same handler."""
    from fohflc import reproduce
    from fohflc.cli import build_parser, main

    p = build_parser()
    argv = ["--out", str(tmp_path / "r"), "--budget", "smoke", "--seed", "3"]
    a, b = vars(p.parse_args(["reproduce", *argv])), vars(p.parse_args(["study", "reproduce",
                                                                        *argv]))
    assert b.pop("study") == "reproduce"
    for d in (a, b):
        del d["command"], d["func"]
    assert a == b
    seen = []
    monkeypatch.setattr(reproduce, "run", lambda args: seen.append(args) or 0)
    assert main(["study", "reproduce", *argv]) == 0
    assert [(s.budget, s.seed, s.out) for s in seen] == [("smoke", 3, str(tmp_path / "r"))]
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize("empty", [True, False])
def test_a_first_run_says_it_compiles_in_one_line(empty, monkeypatch, capsys):
    """An empty numba cache for the engine: one line on stderr, with the wait, before the run
    (the run itself fails fast here, on a bad option checked after parsing)."""
    from fohflc import cli
    from fohflc_gym import _jit

    monkeypatch.setattr(_jit, "engine_cache_empty", lambda: empty)
    rc = cli.main(["tune", "--budget", "1", "--out", "unused"])
    err = capsys.readouterr().err
    assert rc == 2
    notice = [ln for ln in err.splitlines() if "compiling the simulation engine" in ln]
    assert notice == ([f"fohflc tune: {_jit.COMPILE_NOTICE}"] if empty else [])
    assert "1-2 minutes" in _jit.COMPILE_NOTICE


def test_compare_tuners_help_prints_one_percent_sign(capsys):
    from fohflc import cli

    with pytest.raises(SystemExit):
        cli.main(["compare-tuners", "--help"])
    out = capsys.readouterr().out
    assert "95 % interval" in " ".join(out.split()) and "%%" not in out


def test_the_rl_zoo_log_folder_is_ignored():
    from pathlib import Path

    lines = (Path(__file__).resolve().parents[1] / ".gitignore").read_text().splitlines()
    assert "logs/" in lines
