import argparse
import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from fohflc.tune import add_subcommands
from fohflc_gym.control import KINDS
from fohflc_gym.control.hybrid import HybridParams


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
    assert gains["kind"] == "fohflc" and list(gains["params"]) == list(KINDS["fohflc"].layout.names)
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
    prov = tune["provenance"]
    assert gains["provenance"]["conditions"] == prov["conditions"]
    c = prov["conditions"]
    assert c["torque_limit"] == 20.0 and gains["torque_limit"] == 20.0
    assert c["gravity"] == "joint1" and c["pi_form"] == "literal" and c["sim_dt"] == 1e-4
    assert c["timing"] == "continuous" and c["control_dt"] is None and c["duration"] == 0.1
    assert c["seed"] == 2 and c["budget"] == 60 and c["tuner"] == "cuckoo"
    assert c["tuner_settings"]["n_nests"] == 10
    assert {"command", "versions", "git", "cpu", "reproducibility", "date"} <= set(prov)
    with pytest.raises(ValueError, match=f"--out {out} already holds checkpoint, convergence.png"
                                         r".*pass --overwrite \(or --resume"):
        call(*argv)
    assert call(*argv, "--resume") == 0
    assert json.loads((out / "gains.json").read_text())["params"] == gains["params"]


def test_tune_bad_input_is_a_value_error(tmp_path, capsys):
    # --tuner's choices are the registry's names: argparse refuses others, listing them.
    with pytest.raises(SystemExit):
        call("tune", "--tuner", "bogus", "--budget", 10, "--out", tmp_path, "--quiet")
    err = capsys.readouterr().err
    assert "invalid choice: 'bogus' (choose from " in err and "'cuckoo'" in err
    with pytest.raises(ValueError, match="unknown tuner 'bogus'; available: .*cuckoo"):
        call("compare-tuners", "--tuners", "bogus,cuckoo", "--budget", 10, "--out",
             tmp_path / "b", "--quiet")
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
    assert ("| tuner | runs | evaluations per run | median | 95 % CI of the median | "
            "IQR (q25 - q75) | best |") in md
    assert "Mann-Whitney U" in md and "| rl |" in md
    # Effect sizes, Holm's correction, Friedman's ranking, and the warning that 3 seeds
    # cannot reach p < 0.05 (the smallest two-sided Mann-Whitney p with 3 against 3 is 0.1).
    assert len(report["pairwise"]) == 6
    for pr in report["pairwise"]:
        assert 0.0 <= pr["a12"] <= 1.0 and pr["p"] <= pr["p_holm"] <= 1.0
    assert set(report["friedman"]["mean_ranks"]) == {"cuckoo", "random", "de", "rl"}
    assert any("smallest two-sided Mann-Whitney p is 0.1" in w for w in report["warnings"])
    assert "**Warning:**" in md and "Holm" in md and "critical difference" in md
    for t in ("cuckoo", "random", "de", "rl"):
        lo, hi = report["summary"][t]["median_ci95"]
        assert lo <= report["summary"][t]["median"] <= hi
    assert len((out / "compare.csv").read_text().splitlines()) == 1 + 4 * 3
    assert (out / "convergence.png").stat().st_size > 10_000
    assert (out / "ecdf.png").stat().st_size > 10_000 and "Fixed targets" in md
    board = json.loads((out / "leaderboard.json").read_text())
    assert board["budget"] == 48 and board["objective"]["kind"] == "pid"
    assert board["tuners"]["cuckoo"]["best"] == [r["fun"] for r in report["runs"]["cuckoo"]]
    assert board["tuners"]["de"]["seeds"] == [0, 1, 2] and len(board["tuners"]["rl"]["wall_s"]) == 3
    assert set(report["ecdf"]["fraction_reached"]) == {"cuckoo", "random", "de", "rl"}
    assert all(0.0 <= v <= 1.0 for fr in report["ecdf"]["fraction_reached"].values()
               for v in fr.values())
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
    assert r.returncode == 2 and "invalid choice: 'bogus' (choose from " in r.stderr
    assert "'cuckoo'" in r.stderr


def main_rc(capsys, *argv) -> tuple[int, str]:
    """Run the fohflc entry point; its exit code and stderr."""
    from fohflc.cli import main

    capsys.readouterr()
    rc = main([str(a) for a in argv])
    return rc, capsys.readouterr().err


QUICK = ["--controller", "pid", "--tuner", "random", "--budget", 20, "--duration", 0.05,
         "--quiet"]


def test_tune_does_not_overwrite_without_overwrite(tmp_path, capsys):
    out = tmp_path / "t"
    assert call("tune", *QUICK, "--seed", 1, "--out", out) == 0
    first = json.loads((out / "tune.json").read_text())
    rc, err = main_rc(capsys, "tune", *QUICK, "--seed", 1, "--out", out)
    assert rc == 2 and err.count("\n") == 1
    assert f"--out {out} already holds checkpoint, convergence.png, gains.json" in err
    assert json.loads((out / "tune.json").read_text()) == first  # untouched
    assert call("tune", *QUICK, "--seed", 2, "--out", out, "--overwrite") == 0
    second = json.loads((out / "tune.json").read_text())
    assert second["config"]["seed"] == 2 and second["result"]["x"] != first["result"]["x"]
    with pytest.raises(SystemExit):  # --overwrite and --resume exclude each other
        parse("tune", *QUICK, "--out", out, "--overwrite", "--resume")


def test_compare_does_not_overwrite_without_overwrite(tmp_path, capsys):
    out = tmp_path / "c"
    argv = ["compare-tuners", "--controller", "pid", "--tuners", "random,cuckoo", "--budget", 16,
            "--seeds", 2, "--duration", 0.05, "--set", "cuckoo.n_nests=8", "--quiet",
            "--out", out]
    assert call(*argv) == 0
    report = json.loads((out / "compare.json").read_text())
    c = report["config"]["provenance"]["conditions"]
    assert c["torque_limit"] == 20.0 and c["gravity"] == "joint1" and c["seeds"] == [0, 1]
    assert c["tuner_settings"]["cuckoo"]["n_nests"] == 8 and c["budget"] == 16
    rc, err = main_rc(capsys, *argv)
    assert rc == 2 and err.count("\n") == 1 and f"--out {out} already holds compare.csv" in err
    assert "runs/random-seed0" in err
    assert call(*argv, "--overwrite") == 0
    assert call(*argv, "--resume") == 0
    again = json.loads((out / "compare.json").read_text())
    assert again["summary"]["random"]["best_values"] == report["summary"]["random"]["best_values"]


def test_bad_out_folders_are_refused_before_any_work(tmp_path, capsys, monkeypatch):
    import tuners.base

    def no_work(*a, **k):
        raise AssertionError("work started")

    monkeypatch.setattr(tuners.base.Tuner, "minimize", no_work)
    a_file = tmp_path / "file"
    a_file.write_text("x")
    for cmd in (["tune", *QUICK], ["compare-tuners", "--tuners", "random", "--budget", 20,
                                   "--quiet"]):
        rc, err = main_rc(capsys, *cmd, "--out", a_file)
        assert rc == 2 and err.count("\n") == 1 and f"--out {a_file} is a file" in err
        rc, err = main_rc(capsys, *cmd, "--out", a_file / "sub")
        assert rc == 2 and f"{a_file} is not a writable folder" in err
    if os.geteuid() != 0:  # root may write anywhere
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o500)
        try:
            rc, err = main_rc(capsys, "tune", *QUICK, "--out", ro / "x")
            assert rc == 2 and f"{ro} is not a writable folder" in err
        finally:
            ro.chmod(0o700)


def test_damaged_checkpoint_is_refused_before_any_work(tmp_path, capsys, monkeypatch):
    out = tmp_path / "t"
    assert call("tune", *QUICK, "--out", out) == 0
    ckpt = out / "checkpoint"
    meta_path = ckpt / "checkpoint.json"
    good = meta_path.read_text()
    npz = ckpt / json.loads(good)["state_file"]
    good_npz = npz.read_bytes()
    import tuners.base

    monkeypatch.setattr(tuners.base.Tuner, "minimize", lambda *a, **k: 1 / 0)
    npz.write_bytes(good_npz[:100])  # truncated
    rc, err = main_rc(capsys, "tune", *QUICK, "--out", out, "--resume")
    assert rc == 2 and err.count("\n") == 1 and str(npz) in err and "SHA-256" in err
    npz.write_bytes(good_npz)
    meta = json.loads(good)
    del meta["counters"]
    meta_path.write_text(json.dumps(meta))  # a key dropped
    rc, err = main_rc(capsys, "tune", *QUICK, "--out", out, "--resume")
    assert rc == 2 and err.count("\n") == 1 and str(meta_path) in err
    # the same for compare-tuners' run checkpoints
    meta_path.write_text(good)
    cmp = tmp_path / "c"
    (cmp / "runs").mkdir(parents=True)
    shutil.copytree(ckpt, cmp / "runs" / "random-seed0")
    (cmp / "runs" / "random-seed0" / npz.name).write_bytes(good_npz[:-10])
    rc, err = main_rc(capsys, "compare-tuners", "--tuners", "random", "--budget", 20, "--seeds",
                      1, "--quiet", "--out", cmp, "--resume")
    assert rc == 2 and err.count("\n") == 1
    assert str(cmp / "runs" / "random-seed0" / npz.name) in err


def test_a_tune_whose_checkpoint_another_process_continues_is_refused(tmp_path, capsys):
    out = tmp_path / "t"
    assert call("tune", *QUICK, "--out", out) == 0
    before = {p.name: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    lock = out / "checkpoint.lock"  # beside the folder, as tuners.checkpoint.RunLock keeps it
    lock.write_text(json.dumps({"pid": os.getpid(), "host": __import__("socket").gethostname()}))
    rc, err = main_rc(capsys, "tune", *QUICK, "--out", out, "--resume")
    assert rc == 2 and err.count("\n") == 1
    assert f"is being run by process {os.getpid()}" in err and str(lock) in err
    lock.unlink()
    assert {p.name: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before


@pytest.mark.parametrize("option, value", [
    ("--budget", "abc"), ("--budget", "0"), ("--budget", "2.5"), ("--seed", "-1"),
    ("--duration", "nan"), ("--duration", "-0.1"), ("--duration", "inf"), ("--duration", "x"),
    ("--control-dt", "0"), ("--torque-limit", "nan"), ("--torque-limit", "-5"),
    ("--torque-limit", "-inf"), ("--torque-limit", "lots"),
])
def test_bad_numbers_are_refused_naming_the_option(option, value, capsys):
    with pytest.raises(SystemExit) as exc:
        parse("tune", f"{option}={value}")  # "=" form: argparse reads "-inf" as an option
    assert exc.value.code == 2
    assert f"argument {option}: must be" in capsys.readouterr().err


@pytest.mark.parametrize("option, value", [("--seeds", "0"), ("--seed0", "-2"),
                                           ("--budget", "nan"), ("--torque-limit", "0")])
def test_bad_numbers_are_refused_by_compare_tuners(option, value, capsys):
    argv = ["compare-tuners", "--budget", "10", option, value]
    with pytest.raises(SystemExit):
        parse(*argv)
    assert f"argument {option}: must be" in capsys.readouterr().err


def test_torque_limit_is_passed_explicitly_and_shown_in_help(monkeypatch, capsys):
    import fohflc_gym.objective as obj

    seen = []

    def spy(*a, **kw):
        seen.append(kw.get("torque_limit", "missing"))
        return real(*a, **kw)

    real = obj.evaluate_batch
    monkeypatch.setattr(obj, "evaluate_batch", spy)
    f = parse("tune", "--controller", "pid", "--duration", 0.05)
    from fohflc.tune import _objective

    g = _objective(f)
    g(g.bounds[:, :1].T)
    g.evaluate(g.bounds[:, 0])
    assert seen == [20.0, 20.0] and g.describe()["torque_limit"] == 20.0
    g = _objective(parse("tune", "--controller", "pid", "--duration", 0.05,
                         "--torque-limit", "inf"))
    g(g.bounds[:, :1].T)
    assert seen[-1] == np.inf
    assert obj.ControllerObjective("pid").torque_limit == 20.0
    with pytest.raises(ValueError, match="torque_limit must be > 0 N m"):
        obj.ControllerObjective("pid", torque_limit=-1.0)
    for cmd in ("tune", "compare-tuners"):
        with pytest.raises(SystemExit):
            parse(cmd, "--help")
        text = " ".join(capsys.readouterr().out.split())
        assert "(default: 20.0, the env's)" in text and "(default: nominal)" in text


def test_tune_early_stop_switch_gives_the_same_result(tmp_path):
    base = ["tune", "--controller", "fohflc", "--tuner", "cuckoo", "--budget", 20, "--seed", 0,
            "--duration", 0.1, "--set", "n_nests=4", "--quiet"]
    assert call(*base, "--out", tmp_path / "es") == 0
    assert call(*base, "--no-early-stop", "--out", tmp_path / "full") == 0
    es = json.loads((tmp_path / "es" / "tune.json").read_text())
    full = json.loads((tmp_path / "full" / "tune.json").read_text())
    assert es["config"]["early_stop"] is True and full["config"]["early_stop"] is False
    assert es["result"]["early_stop"] is True and full["result"]["bound_fraction"] == 0.0
    assert 0.0 <= es["result"]["bound_fraction"] <= 1.0
    assert es["result"]["x"] == full["result"]["x"] and es["result"]["fun"] == full["result"]["fun"]
    # The RK4 steps of the run: early stopping only ever removes steps, never adds any.
    s_es, s_full = es["rk4_steps"], full["rk4_steps"]
    assert s_full["cut_by_early_stop"] == 0 and s_es["full"] == s_full["full"] > 0
    assert s_es["simulated"] + s_es["cut_by_early_stop"] >= s_full["simulated"] >= s_es["simulated"]
    assert parse("compare-tuners", "--budget", 10, "--no-early-stop").no_early_stop is True


def test_compare_tuners_resume_extends_to_a_larger_budget(tmp_path):
    base = ["compare-tuners", "--controller", "pid", "--tuners", "cuckoo,random", "--seeds", 2,
            "--duration", 0.05, "--set", "cuckoo.n_nests=6", "--set", "random.batch_size=6",
            "--quiet"]
    ext, fresh = tmp_path / "ext", tmp_path / "fresh"
    assert call(*base, "--budget", 16, "--out", ext) == 0
    assert call(*base, "--budget", 30, "--out", ext, "--resume") == 0
    assert call(*base, "--budget", 30, "--out", fresh) == 0
    a = json.loads((ext / "leaderboard.json").read_text())
    b = json.loads((fresh / "leaderboard.json").read_text())
    assert a["budget"] == b["budget"] == 30
    for t in ("cuckoo", "random"):
        assert a["tuners"][t]["best"] == b["tuners"][t]["best"]
    with pytest.raises(ValueError, match="only extend it to a larger budget"):
        call(*base, "--budget", 20, "--out", ext, "--resume")


def test_tune_under_deployment_conditions(tmp_path):
    out = tmp_path / "dep"
    assert call("tune", "--controller", "pid", "--tuner", "random", "--budget", 8,
                "--duration", 0.05, "--timing", "sampled", "--control-dt", 1e-3,
                "--torque-rate-limit", 2000, "--encoder-resolution", 1e-3,
                "--sensor-noise", 1e-4, 1e-3, "--delay", 2e-3, "--noise-seed", 3,
                "--effort-weight", 1e-4, "--out", out, "--quiet") == 0
    tune = json.loads((out / "tune.json").read_text())
    cond = tune["provenance"]["conditions"]
    assert cond["deployment"]["delay"] == 2e-3 and cond["deployment"]["noise_seed"] == 3
    assert cond["effort"] == {"weight": 1e-4, "measure": "squared"}
    from fohflc_gym.objective import ControllerObjective
    from fohflc_gym.scenarios import get_scenario

    f = ControllerObjective("pid", get_scenario("nominal").replace(duration=0.05), "sampled",
                            1e-3, deployment={**cond["deployment"]}, effort_weight=1e-4)
    x = np.array([tune["best"]["params"][n] for n in f.names])
    assert f(x[None, :])[0] == tune["result"]["fun"]
    with pytest.raises(ValueError, match="need timing='sampled'"):
        call("tune", "--controller", "pid", "--budget", 8, "--delay", 1e-3, "--out",
             tmp_path / "bad", "--quiet")
