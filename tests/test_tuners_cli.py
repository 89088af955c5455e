import argparse
import json
import shutil
import subprocess
import sys

import numpy as np
import pytest

from fohflc_gym.params import LAYOUTS, HybridParams
from tuners.cli import add_subcommands


def parse(*argv):
    p = argparse.ArgumentParser(prog="fohflc")
    sub = p.add_subparsers(dest="command", required=True)
    add_subcommands(sub)
    return p.parse_args([str(a) for a in argv])


def call(*argv) -> int:
    args = parse(*argv)
    return args.func(args)


def test_tune_writes_gains_history_plot_and_resumes(tmp_path, capsys):
    out = tmp_path / "tune"
    argv = ["tune", "--controller", "fohflc", "--tuner", "cuckoo", "--budget", 60, "--seed", 2,
            "--scenario", "nominal", "--duration", 0.1, "--set", "n_nests=10", "--out", out,
            "--quiet"]
    assert call(*argv) == 0
    gains = json.loads((out / "gains.json").read_text())
    assert gains["kind"] == "fohflc" and list(gains["params"]) == list(LAYOUTS["fohflc"].names)
    HybridParams(**gains["params"])  # loadable as a parameter set
    tune = json.loads((out / "tune.json").read_text())
    assert tune["result"]["nfev"] == 60 and tune["result"]["settings"]["n_nests"] == 10
    assert tune["config"]["scenario"]["duration"] == 0.1
    rows = (out / "history.csv").read_text().splitlines()
    assert len(rows) == 61 and rows[0].startswith("evaluation,batch,cof,best_cof,Kp1")
    best = min(float(r.split(",")[2]) for r in rows[1:])
    assert gains["cof"] == pytest.approx(best, rel=1e-9)
    assert gains["cof"] == pytest.approx(sum(gains["iae"]), rel=1e-9)
    assert (out / "convergence.png").stat().st_size > 10_000
    assert "best COF" in capsys.readouterr().out
    with pytest.raises(ValueError, match="already holds a run"):
        call(*argv)
    assert call(*argv, "--resume") == 0
    assert json.loads((out / "gains.json").read_text())["params"] == gains["params"]


def test_tune_bad_input_is_a_value_error(tmp_path):
    with pytest.raises(ValueError, match="unknown tuner 'bogus'; available: cuckoo"):
        call("tune", "--tuner", "bogus", "--budget", 10, "--out", tmp_path, "--quiet")
    with pytest.raises(ValueError, match=r"tuner 'cuckoo': .*'npop'.*its settings are"):
        call("tune", "--set", "npop=3", "--budget", 30, "--out", tmp_path, "--quiet")
    with pytest.raises(ValueError, match="--set takes KEY=VALUE"):
        call("tune", "--set", "n_nests", "--budget", 30, "--out", tmp_path, "--quiet")
    with pytest.raises(ValueError, match="budget is required|smaller than one batch"):
        call("tune", "--budget", 5, "--out", tmp_path, "--quiet")
    with pytest.raises(ValueError, match=r"tuner 'de': .*'pop'"):
        call("compare-tuners", "--tuners", "cuckoo,de", "--budget", 500, "--set", "de.pop=3",
             "--out", tmp_path / "c", "--quiet")
    with pytest.raises(ValueError, match=r"budget \(30\) is smaller than one batch of tuner 'de'"):
        call("compare-tuners", "--tuners", "cuckoo,de", "--budget", 30, "--out", tmp_path / "c",
             "--quiet")
    with pytest.raises(ValueError, match="executor must be"):
        call("tune", "--executor", "gpu", "--budget", 30, "--out", tmp_path, "--quiet")


@pytest.mark.slow
def test_compare_tuners_end_to_end(tmp_path, capsys):
    out = tmp_path / "cmp"
    assert call("compare-tuners", "--controller", "pid", "--tuners", "cuckoo,random,de,rl",
                "--budget", 48, "--seeds", 3, "--duration", 0.1, "--set", "cuckoo.n_nests=8",
                "--set", "de.popsize=1", "--set", "rl.n_envs=8", "--out", out, "--quiet") == 0
    report = json.loads((out / "compare.json").read_text())
    assert report["budget"] == 48 and report["seeds"] == [0, 1, 2]
    for t in ("cuckoo", "random", "de", "rl"):
        runs = report["runs"][t]
        assert [r["nfev"] for r in runs] == [48] * 3
        s = report["summary"][t]
        vals = [r["fun"] for r in runs]
        assert s["median"] == pytest.approx(np.median(vals)) and s["best"] == min(vals)
        assert s["q25"] <= s["median"] <= s["q75"]
    pairs = {(p["a"], p["b"]) for p in report["mann_whitney_u"]}
    assert len(pairs) == 6 and all(0 < p["p"] <= 1 for p in report["mann_whitney_u"])
    md = (out / "compare.md").read_text()
    assert "The best COF reached by each run, over 3 seeds" in md
    assert "| tuner | runs | evaluations per run | median | IQR (q25 - q75) | best |" in md
    assert "Mann-Whitney U" in md and "| rl |" in md
    assert len((out / "compare.csv").read_text().splitlines()) == 1 + 4 * 3
    assert (out / "convergence.png").stat().st_size > 10_000
    assert "Mann-Whitney U p-values of the best COF" in capsys.readouterr().out
    # every run is checkpointed: resuming replays them to the same table
    assert call("compare-tuners", "--controller", "pid", "--tuners", "cuckoo,random,de,rl",
                "--budget", 48, "--seeds", 3, "--duration", 0.1, "--set", "cuckoo.n_nests=8",
                "--set", "de.popsize=1", "--set", "rl.n_envs=8", "--out", out, "--quiet",
                "--resume") == 0
    again = json.loads((out / "compare.json").read_text())
    assert again["summary"]["cuckoo"]["best_values"] == report["summary"]["cuckoo"]["best_values"]
    with pytest.raises(ValueError, match="--set names tuners not in --tuners"):
        call("compare-tuners", "--tuners", "cuckoo", "--budget", 48, "--set", "de.popsize=1",
             "--out", tmp_path / "x", "--quiet")


def _console_script_has_tune() -> bool:
    exe = shutil.which("fohflc") or str(
        __import__("pathlib").Path(sys.executable).with_name("fohflc"))
    try:
        r = subprocess.run([exe, "tune", "--help"], capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return r.returncode == 0


@pytest.mark.slow
@pytest.mark.skipif(not _console_script_has_tune(),
                    reason="the fohflc console script has no tune subcommand yet")
def test_console_script_tune(tmp_path):
    exe = shutil.which("fohflc") or str(
        __import__("pathlib").Path(sys.executable).with_name("fohflc"))
    r = subprocess.run([exe, "tune", "--controller", "pid", "--tuner", "random", "--budget",
                        "20", "--duration", "0.1", "--out", str(tmp_path), "--quiet"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert json.loads((tmp_path / "gains.json").read_text())["kind"] == "pid"
    r = subprocess.run([exe, "tune", "--tuner", "bogus", "--budget", "20", "--out",
                        str(tmp_path / "b"), "--quiet"], capture_output=True, text=True)
    assert r.returncode == 2 and "available: cuckoo" in r.stderr
