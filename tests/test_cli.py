"""The `fohflc` console script, run as a user runs it."""

import json
import shutil
import subprocess
import sys

import pytest

FOHFLC = shutil.which("fohflc") or f"{sys.executable} -m fohflc_gym.cli"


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
