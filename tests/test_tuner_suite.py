"""``fohflc study tuner-suite``: ERT and ECDF on hand-made histories, a tiny study end to end,
resume without re-running, refusals and bad input."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from fohflc.cli import main
from fohflc.studies import tuner_suite as ts
from tuners.base import History

ARGS = ["study", "tuner-suite", "--budget", "30", "--seeds", "2", "--duration", "0.05",
        "--tuners", "es", "random", "--problems", "fohflc-nominal", "pid-nominal", "--quiet"]


def _h(fun, batch, is_bound=None) -> History:
    fun = np.asarray(fun, dtype=float)
    return History(x=np.zeros((len(fun), 1)), fun=fun, batch=np.asarray(batch),
                   time=np.zeros(max(batch) + 1), is_bound=is_bound)


# Run a: best so far 5, 3, 2, 1; run b: 4, (0.1 only a bound), 6, 4 -> best so far 4 4 4 4;
# run c: 2, 0.5 (a run of 2 evaluations).
A = _h([5, 3, 2, 1], [0, 0, 1, 1])
B = _h([4, 0.1, 6, 4], [0, 0, 1, 1], [False, True, False, False])
C = _h([2, 0.5], [0, 1])


def test_ert_by_hand():
    runs = [A, B, C]
    # target 4: a at 2, b at 1, c at 1 -> 4 evaluations / 3 hits
    assert ts.ert(runs, 4.0) == 4 / 3
    # target 2: a at 3, b never (its 4), c at 1 -> 8 / 2
    assert ts.ert(runs, 2.0) == 4.0
    # target 1: a at 4, b 4, c at 2 -> 10 / 2
    assert ts.ert(runs, 1.0) == 5.0
    # target 0.1: only b's bound value is that low, and a bound never counts
    assert ts.ert(runs, 0.1) == math.inf
    n, hit = ts.hitting_times(runs, 2.0)
    assert n.tolist() == [3, 4, 1] and hit.tolist() == [True, False, True]


def test_simulated_restarts_by_hand_and_their_mean_is_the_ert():
    runs = [A, B, C]
    # target 4: every run hits (at 2, 1, 1): a runtime is one draw's hitting time
    r = ts.simulated_runtimes(runs, 4.0, n=500)
    assert set(r.tolist()) == {1.0, 2.0}
    # target 2: b never hits (4 evaluations): a runtime is 4 k + 3 or 4 k + 1, k >= 0 draws of b
    r = ts.simulated_runtimes(runs, 2.0, n=20_000)
    assert set(np.unique(r % 4).tolist()) <= {1.0, 3.0} and r.max() >= 9
    assert r.mean() == pytest.approx(ts.ert(runs, 2.0), rel=0.03)  # 4.0
    assert np.all(np.isinf(ts.simulated_runtimes(runs, 0.1, n=10)))
    # seeded: the same runtimes everywhere
    assert np.array_equal(ts.simulated_runtimes(runs, 2.0, n=50),
                          ts.simulated_runtimes(runs, 2.0, n=50))


def test_targets_by_hand():
    # first-batch true values: 5, 3 (a), 4 (b: the bound is dropped), 2 (c): median 3.5;
    # the best any run found: 0.5
    lad = ts.targets([A, B, C], 3)
    assert np.allclose(lad, [3.5, math.sqrt(3.5 * 0.5), 0.5])


def test_ert_table_ranking_and_ecdf_by_hand():
    runs = {"x": [A, C], "y": [B]}
    lad = np.array([4.0, 2.0, 0.5])
    tab = ts.ert_table(runs, lad)
    # x: target 4 -> a at 2, c at 1: 3/2; 2 -> a 3, c 1: 2; 0.5 -> a never (4), c 2: 6
    assert [r["ert"] for r in tab["x"]] == [1.5, 2.0, 6.0]
    assert [r["ert"] for r in tab["y"]] == [1.0, math.inf, math.inf]
    assert [r["hits"] for r in tab["x"]] == [2, 2, 1]
    # dispersion: every x run hits 4 and 2 -> percentiles among the hitting times
    assert 1 <= tab["x"][0]["ert_p10"] <= tab["x"][0]["ert_p90"] <= 2
    assert tab["x"][2]["ert_p10"] == 2 and tab["x"][2]["ert_p90"] >= 6  # a fails (4), c at 2
    assert math.isinf(tab["y"][1]["ert_p10"])
    rank = ts.ert_ranking({"p": tab})
    # ranks: target 4 y 1, x 2; target 2 x 1, y 2; target 0.5 x 1, y 2
    assert rank[0] == {"tuner": "x", "mean_rank": 4 / 3, "targets_reached": 3, "targets": 3}
    assert rank[1]["tuner"] == "y" and rank[1]["mean_rank"] == 5 / 3
    cur = ts.anytime_ecdf({"p": runs}, {"p": lad}, 4)
    # x: 6 (run, target) pairs; hits at 1 (c: 4, 2), 2 (a: 4; c: 0.5), 3 (a: 2)
    assert np.allclose(cur["x"], [2 / 6, 4 / 6, 5 / 6, 5 / 6])
    assert np.allclose(cur["y"], [1 / 3] * 4)


def test_tiny_study_end_to_end_resume_and_refusal(tmp_path, capsys, monkeypatch):
    out = tmp_path / "suite"
    assert main([*ARGS, "--out", str(out)]) == 0
    for name in ("study.json", "report.md", "ert.csv", "ecdf.png",
                 "convergence-fohflc-nominal.png", "convergence-pid-nominal.png"):
        assert (out / name).is_file(), name
    rec = json.loads((out / "study.json").read_text())
    assert rec["study"] == "tuner-suite" and rec["config"]["tuners"] == ["es", "random"]
    assert rec["config"]["budget"] == 30 and rec["config"]["seeds"] == [0, 1]
    assert "git" in rec["provenance"] and "versions" in rec["provenance"]
    assert set(rec["ert"]) == {"fohflc-nominal", "pid-nominal"}
    for p, tab in rec["ert"].items():
        assert len(rec["targets"][p]) == ts.N_TARGETS
        assert all(len(rows) == ts.N_TARGETS and rows[0]["runs"] == 2 for rows in tab.values())
        # the hardest target is the best value a run found: some run hit it
        assert any(rows[-1]["hits"] >= 1 for rows in tab.values())
    assert {r["tuner"] for r in rec["ert_ranking"]} == {"es", "random"}
    # the ECDF's marks are labelled by the fractions asked for, not the rounded ones (1/30)
    assert rec["ecdf"]["labels"] == ["0.01", "0.1", "0.5", "1"]
    assert rec["ecdf"]["evaluations"] == [1, 3, 15, 30]
    assert rec["comparisons"]["pid-nominal"]["pairwise"][0]["a"] == "es"
    md = (out / "report.md").read_text()
    # the header's time is the runs' own (summed over their records), not this invocation's
    runs_wall = sum(json.loads(f.read_text())["result"]["wall_time_s"]
                    for f in (out / "runs").rglob("*.json"))
    assert rec["runs_wall_time_s"] == pytest.approx(runs_wall, abs=0.1)
    assert f"The runs took {runs_wall:.0f} s" in md
    for part in ("## Aggregated ERT ranking", "## Anytime ECDF", "## fohflc-nominal",
                 "## pid-nominal", "A12", "Holm", "ecdf.png"):
        assert part in md, part
    # a finished run keeps its record and trace (no points), not its tuner's checkpoint
    assert not any((out / "tuning").rglob("*.json"))
    with np.load(out / "runs" / "pid-nominal" / "es-seed1.npz") as z:
        assert z["x"].shape == (30, 0) and z["fun"].shape == (30,)
    # refused without --resume
    capsys.readouterr()
    assert main([*ARGS, "--out", str(out)]) == 2
    assert "pass --resume" in capsys.readouterr().err
    # resumed: every run is loaded, none is run again

    def fail(self, problem):
        raise AssertionError("a finished run was run again")

    import tuners

    for name in ("es", "random"):
        monkeypatch.setattr(tuners.get(name), "search", fail)
    assert main([*ARGS, "--out", str(out), "--resume"]) == 0
    again = json.loads((out / "study.json").read_text())
    assert again["ert"] == rec["ert"] and again["targets"] == rec["targets"]
    # a run of another configuration is refused
    capsys.readouterr()
    assert main([*ARGS[:-1], "--duration", "0.06", "--quiet", "--out", str(out),
                 "--resume"]) == 2
    err = capsys.readouterr().err
    # one line naming the field that differs, not the whole recorded configuration
    assert "another configuration" in err and "duration 0.06 (recorded: 0.05)" in err
    assert len(err.splitlines()) == 1 and len(err) < 400 and "budget" not in err


def test_an_interrupted_study_continues_from_the_tuners_checkpoints(tmp_path, monkeypatch):
    out = tmp_path / "suite"
    args = ["study", "tuner-suite", "--budget", "25", "--seeds", "1", "--duration", "0.05",
            "--tuners", "es", "--problems", "pid-nominal", "--quiet", "--out", str(out)]
    from tuners.es import EvolutionStrategy

    orig = EvolutionStrategy.step
    calls = []

    def crash(self, *a):
        calls.append(1)
        if len(calls) == 1:
            raise KeyboardInterrupt
        return orig(self, *a)

    monkeypatch.setattr(EvolutionStrategy, "step", crash)
    with pytest.raises(KeyboardInterrupt):
        main(args)
    assert (out / "tuning" / "pid-nominal" / "es-seed0").is_dir()
    assert not (out / "runs" / "pid-nominal" / "es-seed0.json").exists()
    assert main([*args, "--resume"]) == 0
    rec = json.loads((out / "runs" / "pid-nominal" / "es-seed0.json").read_text())
    monkeypatch.setattr(EvolutionStrategy, "step", orig)
    fresh = tmp_path / "fresh"
    assert main([*args[:-1], str(fresh)]) == 0
    rec2 = json.loads((fresh / "runs" / "pid-nominal" / "es-seed0.json").read_text())
    assert rec["result"]["x"] == rec2["result"]["x"] and rec["result"]["fun"] == rec2[
        "result"]["fun"]
    assert "1 tuner (es) on 1 problem, budget 25" in (fresh / "report.md").read_text()


def test_runs_go_seed_major_so_a_stopped_study_holds_every_tuner_at_the_same_seeds(
        tmp_path, monkeypatch):
    order = []

    def record(problem, tuner, seed, *a, **k):
        order.append((problem, tuner, seed))
        if len(order) == 3:
            raise KeyboardInterrupt
        return None

    monkeypatch.setattr(ts, "run_single", record)
    with pytest.raises(KeyboardInterrupt):
        main(["study", "tuner-suite", "--budget", "30", "--seeds", "2", "--duration", "0.05",
              "--tuners", "es", "random", "--problems", "pid-nominal", "--quiet", "--out",
              str(tmp_path / "suite")])
    assert order == [("pid-nominal", "es", 0), ("pid-nominal", "random", 0),
                     ("pid-nominal", "es", 1)]


def test_a_run_under_way_in_another_process_is_refused_and_a_stale_lock_taken_over(
        tmp_path, capsys):
    import os
    import socket
    import subprocess
    import sys

    out = tmp_path / "suite"
    args = ["study", "tuner-suite", "--budget", "25", "--seeds", "1", "--duration", "0.05",
            "--tuners", "es", "--problems", "pid-nominal", "--quiet", "--out", str(out)]
    lock = out / "tuning" / "pid-nominal" / "es-seed0.lock"
    lock.parent.mkdir(parents=True)
    host = socket.gethostname()
    # a live process on this host (this one), then one on another host: refused, nothing run
    for pid, on in ((os.getpid(), host), (1, host + "-elsewhere")):
        lock.write_text(json.dumps({"pid": pid, "host": on}))
        capsys.readouterr()
        assert main([*args, "--resume"]) == 2
        err = capsys.readouterr().err
        assert f"run pid-nominal/es-seed0 is being run by process {pid} on host {on}" in err
        assert "disjoint --problems or --tuners" in err
        assert lock.is_file() and not (out / "runs").exists()
    # a process that has exited: its lock is taken over, the run made, the lock removed
    gone = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)
    lock.write_text(json.dumps({"pid": int(gone.stdout), "host": host}))
    assert main([*args, "--resume"]) == 0
    assert (out / "runs" / "pid-nominal" / "es-seed0.json").is_file() and not lock.exists()
    # an unreadable lock (not one RunLock wrote) is taken over too
    (out / "runs" / "pid-nominal" / "es-seed0.json").unlink()
    lock.write_text("{")
    assert main([*args, "--resume"]) == 0 and not lock.exists()
    assert not list(lock.parent.glob("*.tmp"))  # the lock's draft is gone with it


@pytest.mark.parametrize("extra, match", [
    (["--budget", "4", "--tuners", "es"], "--budget 4 is smaller than the first batch"),
    (["--budget", "many"], "--budget must be quick (500), paper (5025) or an integer >= 1"),
    (["--seeds", "0"], "--seeds must be >= 1"),
    (["--tuners", "nope"], "--tuners: unknown or unavailable tuner 'nope'"),
    (["--problems", "nope"], "--problems: unknown problem 'nope'"),
    (["--duration", "-1"], "--duration must be > 0"),
])
def test_bad_input_names_the_flag_before_any_work(tmp_path, capsys, extra, match):
    out = tmp_path / "suite"
    assert main(["study", "tuner-suite", "--quiet", "--out", str(out), *extra]) == 2
    assert match in capsys.readouterr().err
    assert not out.exists()


def test_default_tuners_are_every_available_one_rl_and_es_included():
    import tuners

    names = ts.default_tuners()
    assert names == list(tuners.available())
    assert {"es", "cuckoo", "rl"} <= set(names)


def test_de_runs_with_a_population_that_fits_the_budget_and_the_others_with_defaults():
    import tuners

    cfg = {"budget": 1000, "duration": 0.05}
    assert ts._run_config("pid-nominal", "de", 0, cfg)["settings"]["popsize"] == 5
    assert ts._run_config("pid-nominal", "cuckoo", 0, cfg)["settings"] == \
        tuners.get("cuckoo")().settings()


def test_shipped_paper_budget_runs_begin_with_the_suites_runs_of_the_same_seed():
    """Every committed paper-budget run (suite-paper/) is its 1,000-evaluation run in the suite
    (suite/) continued: the same batches, the same values wherever both evaluated in full, a
    bound (early stopping) never above the full value, and so the same best-so-far curve, though
    the two were made in different sessions with different budgets."""
    from pathlib import Path

    root = Path(__file__).resolve().parents[1] / "docs" / "results" / "tuners"
    pairs = [(root / "suite" / "runs" / p.parent.name / p.name, p)
             for p in sorted((root / "suite-paper" / "runs").glob("*/*.npz"))]
    pairs = [(a, b) for a, b in pairs if a.is_file()]
    assert len(pairs) >= 7, "the paper-budget arm's runs are committed"
    for a, b in pairs:
        ha, hb = History.load(a), History.load(b)
        n = len(ha)
        assert len(hb) > n and np.array_equal(ha.batch, hb.batch[:n]), b.name
        fa, fb = ha.fun, hb.fun[:n]
        ba = np.zeros(n, bool) if ha.is_bound is None else ha.is_bound
        bb = np.zeros(n, bool) if hb.is_bound is None else hb.is_bound[:n]
        full = ~ba & ~bb
        assert np.array_equal(fa[full], fb[full], equal_nan=True), b.name
        assert np.all(fa[~ba & bb] >= fb[~ba & bb]) and np.all(fb[ba & ~bb] >= fa[ba & ~bb])
        best = [np.fmin.accumulate(np.where(m, np.inf, np.nan_to_num(f, nan=np.inf)))
                for f, m in ((fa, ba), (fb, bb))]
        assert np.array_equal(*best), b.name


FOREIGN_ARGS = {
    "tuner-suite": ARGS,
    "robustness": ["study", "robustness", "--budget", "25", "--seeds", "1", "--duration", "0.05",
                   "--kinds", "pid", "--reps", "200", "--quiet"],
    "deployment": ["study", "deployment", "--budget", "25", "--seeds", "1", "--periods", "1e-3",
                   "--scenarios", "nominal", "--duration", "0.05", "--reps", "100", "--quiet",
                   "--no-rl", "--no-nmpc"],
    "pareto": ["study", "pareto", "--controller", "pid", "--weights", "0", "--budget", "25",
               "--duration", "0.05"],
    "reproduce": ["reproduce", "--budget", "smoke"],
}


@pytest.mark.parametrize("study,other", [("tuner-suite", "robustness"),
                                         ("robustness", "tuner-suite"),
                                         ("deployment", "robustness"),
                                         ("pareto", "deployment"),
                                         ("reproduce", "tuner-suite")])
@pytest.mark.parametrize("flag", ["--resume", "--overwrite"])
def test_a_folder_of_another_study_is_refused_and_left_as_it_was(tmp_path, capsys, study,
                                                                  other, flag):
    """--resume (or --overwrite) pointed at another study's folder replaced its study.json and
    report.md; it is refused before any work, naming both studies."""
    out = tmp_path / "theirs"
    out.mkdir()
    (out / "study.json").write_text(json.dumps({"study": other, "config": {"budget": 1}}))
    (out / "report.md").write_text("their report\n")
    before = sorted(p.name for p in out.rglob("*"))
    assert main([*FOREIGN_ARGS[study], "--out", str(out), flag]) == 2
    err = capsys.readouterr().err
    assert f"holds results of the {other} study" in err and len(err.splitlines()) == 1
    assert json.loads((out / "study.json").read_text())["study"] == other
    assert (out / "report.md").read_text() == "their report\n"
    assert sorted(p.name for p in out.rglob("*")) == before
    assert not (tmp_path / "theirs.lock").exists()


@pytest.mark.slow
def test_runs_on_a_local_dask_cluster_give_the_in_process_suite(tmp_path):
    """`--executor dask-local:2`: whole runs on two worker processes; the runs' records and
    the report are those of the in-process suite (wall times apart)."""
    pytest.importorskip("distributed")
    base = ["study", "tuner-suite", "--budget", "30", "--seeds", "2", "--duration", "0.05",
            "--problems", "pid-nominal", "--tuners", "cuckoo", "random", "--quiet"]
    assert main([*base, "--out", str(tmp_path / "inline")]) == 0
    assert main([*base, "--executor", "dask-local:2", "--out", str(tmp_path / "dask")]) == 0

    def untimed(rec):
        if isinstance(rec, dict):
            return {k: untimed(v) for k, v in rec.items()
                    if k not in ("wall_time_s", "eval_time_s", "provenance")}
        return rec

    def runs(folder):
        return {f.name: untimed(json.loads(f.read_text()))
                for f in sorted((folder / "runs").rglob("*.json"))}

    assert runs(tmp_path / "inline") and runs(tmp_path / "inline") == runs(tmp_path / "dask")
    a = json.loads((tmp_path / "inline" / "study.json").read_text())
    b = json.loads((tmp_path / "dask" / "study.json").read_text())
    assert a["ert"] == b["ert"] and a["ert_ranking"] == b["ert_ranking"]


def test_a_tuner_of_ones_own_enters_the_suite_with_tuner_module(tmp_path, capsys,
                                                                monkeypatch):
    """`--tuner-module FILE.py` registers a user's tuner for the suite, as for `fohflc tune`;
    without it the suite's error names the route."""
    import tuners
    from tuners import registry

    # the registration lasts for the process: undone after the test, so the entry-point
    # test of the same plugin finds its own
    monkeypatch.setattr(registry, "_registered", dict(registry._registered))

    plugin = Path(__file__).parent / "plugins" / "fohflc_example_tuner" / \
        "fohflc_example_tuner.py"
    args = ["study", "tuner-suite", "--budget", "30", "--seeds", "1", "--duration", "0.05",
            "--tuners", "example-es", "random", "--problems", "pid-nominal", "--quiet"]
    if "example-es" not in tuners.available():  # not installed as an entry point here
        assert main([*args, "--out", str(tmp_path / "no")]) == 2
        assert "--tuner-module FILE.py" in capsys.readouterr().err
    assert main([*args, "--tuner-module", str(plugin), "--out", str(tmp_path / "yes")]) == 0
    study = json.loads((tmp_path / "yes" / "study.json").read_text())
    assert study["config"]["tuners"] == ["example-es", "random"]
    assert study["config"]["tuner_modules"] and "example-es" in study["config"]["tuner_origins"]


def test_benchmark_report_beside_the_legacy_one(tmp_path):
    """By default (random among the tuners) the study writes benchmark.md beside report.md;
    --report legacy writes report.md alone; --report benchmark without random
    is refused before any run."""
    args = ["study", "tuner-suite", "--budget", "30", "--seeds", "2", "--duration", "0.05",
            "--tuners", "es", "random", "--problems", "pid-nominal", "--quiet"]
    assert main([*args, "--out", str(tmp_path / "b")]) == 0
    md = (tmp_path / "b" / "benchmark.md").read_text()
    assert "## Reference values and targets" in md and (tmp_path / "b" / "benchmark.json").is_file()
    assert main([*args, "--report", "legacy", "--out", str(tmp_path / "l")]) == 0
    assert not (tmp_path / "l" / "benchmark.md").exists()
    assert (tmp_path / "l" / "report.md").is_file()
    assert main(["study", "tuner-suite", "--budget", "30", "--seeds", "1", "--duration", "0.05",
                 "--tuners", "es", "--problems", "pid-nominal", "--quiet", "--report",
                 "benchmark", "--out", str(tmp_path / "x")]) == 2
