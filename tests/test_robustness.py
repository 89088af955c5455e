"""`fohflc study robustness`: the perturbed scenarios, the break points, a tiny end-to-end run
(outputs, the oracle, resume without tuning, refusals) and the checks of its options."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from fohflc.cli import main
from fohflc.studies import robustness as R
from fohflc_gym.scenarios import PAPER_PLANT, SCENARIOS

TINY = ["study", "robustness", "--budget", "25", "--seeds", "1", "--duration", "0.3",
        "--kinds", "pid", "ctc", "--reps", "200", "--quiet"]


# -- the perturbed scenarios ------------------------------------------------------------------

def _plant_fields(p):
    return {f.name: getattr(p, f.name) for f in dataclasses.fields(p)}


def test_payload_scales_every_staircase_level_and_nothing_else():
    base = SCENARIOS["nominal"]
    sc = R.perturbed("payload", 2.0, base)
    assert len(base.payload.values) == 4 and min(base.payload.values) > 0
    assert sc.payload.values == tuple(2.0 * v for v in base.payload.values)
    assert sc.payload.times == base.payload.times and sc.payload.mode == base.payload.mode
    assert sc.plant == base.plant and sc.disturbance == base.disturbance
    assert sc.trajectory == base.trajectory and sc.scale == ()
    assert R.perturbed("payload", 0.0, base).payload.values == (0.0,) * 4


def test_links_scale_masses_and_inertias_only():
    base = SCENARIOS["nominal"]
    assert base.plant == PAPER_PLANT
    sc = R.perturbed("links", 1.3, base)
    got, ref = _plant_fields(sc.plant_params()), _plant_fields(PAPER_PLANT)
    for k, v in ref.items():
        want = v * 1.3 if k in ("m1", "m2", "I11", "I22") else v
        assert got[k] == want, k
    assert sc.payload == base.payload and sc.disturbance == base.disturbance
    assert sc.trajectory == base.trajectory and sc.duration == base.duration


def test_friction_and_disturbance_sweeps():
    base = SCENARIOS["nominal"]
    fr = R.perturbed("friction", 0.5, base)
    got, ref = _plant_fields(fr.plant_params()), _plant_fields(PAPER_PLANT)
    assert {k for k in ref if got[k] != ref[k]} == {"b11", "b21"}
    assert got["b11"] == 0.5 * ref["b11"] and got["b21"] == 0.5 * ref["b21"]
    d = R.perturbed("disturbance", 3.0, base).disturbance
    table6 = SCENARIOS["dist-both"].disturbance
    assert (d.amplitude, d.omega, d.links, d.phase) == (3.0 * table6.amplitude, table6.omega,
                                                         (1, 2), 0.0)
    assert R.perturbed("disturbance", 1.0, base).disturbance == table6
    with pytest.raises(ValueError, match="unknown sweep"):
        R.perturbed("gravity", 1.0, base)


def test_sweeps_respect_duration_and_have_their_nominal():
    for name, spec in R.SWEEPS.items():
        scs = R.sweep_scenarios(name, 0.3)
        assert [sc.duration for sc in scs] == [0.3] * len(spec["factors"])
        assert spec["nominal"] in spec["factors"]
        nom = scs[spec["factors"].index(spec["nominal"])]
        # the nominal point is the nominal scenario (a zero disturbance is no disturbance)
        assert nom.plant == PAPER_PLANT and nom.payload == SCENARIOS["nominal"].payload
        assert nom.disturbance.amplitude == 0.0


# -- break points and summaries on synthetic numbers --------------------------------------------

F = (0.7, 0.8, 0.9, 1.0, 1.1, 1.2, 1.3)


def test_break_points_nearest_break_in_each_direction():
    deg = [30.0, 2.0, 1.5, 1.0, 1.2, 12.0, 50.0]
    b = R.break_points(F, 1.0, deg, [False] * 7)
    assert b["below"] == {"factor": 0.7, "reason": "cof > 10x nominal"}
    assert b["above"] == {"factor": 1.2, "reason": "cof > 10x nominal"}


def test_break_points_non_monotone_divergence_and_threshold():
    # 0.8 breaks although 0.7 does not: the break is the error nearest to nominal
    deg = [3.0, 11.0, 1.5, 1.0, 10.0, 9.0, 2.0]  # exactly 10x is not above 10x
    div = [False, False, False, False, False, False, True]
    b = R.break_points(F, 1.0, deg, div)
    assert b["below"]["factor"] == 0.8
    assert b["above"] == {"factor": 1.3, "reason": "diverged"}
    none = R.break_points(F, 1.0, [1.0] * 7, [False] * 7)
    assert none["below"] == none["above"] == {"factor": None, "reason": "none in range"}
    assert R.break_points(F, 1.0, [np.nan] + [1.0] * 6, [False] * 7)["below"]["factor"] == 0.7


def test_break_points_one_sided_sweep_and_unsorted_factors():
    b = R.break_points((0.0, 0.5, 1.0, 2.0), 0.0, [1.0, 4.0, 20.0, 30.0], [False] * 4)
    assert b["below"] is None and b["above"]["factor"] == 1.0
    b = R.break_points((1.3, 0.7, 1.0, 1.1), 1.0, [1.0, 11.0, 1.0, 11.0], [False] * 4)
    assert b["below"]["factor"] == 0.7 and b["above"]["factor"] == 1.1
    with pytest.raises(ValueError, match="one length"):
        R.break_points(F, 1.0, [1.0], [False])


def _rec(nominal, cofs, div=None):
    rows = [{"cof": c, "diverged": bool(d)} for c, d in zip(cofs, div or [0] * len(cofs),
                                                            strict=True)]
    return {"nominal": {"cof": nominal}, "sweeps": {"disturbance": {"rows": rows}}}


def test_summary_degradation_is_median_of_per_seed_ratios():
    # three seeds with nominal COFs 1, 2, 4; at x4 one diverges (a minority: no break by it)
    recs = [_rec(1.0, [1.0, 2.0, 5.0, 20.0, 30.0, 1e4], [0, 0, 0, 0, 0, 1]),
            _rec(2.0, [2.0, 2.0, 4.0, 4.0, 30.0, 8.0]),
            _rec(4.0, [4.0, 4.0, 4.0, 80.0, 4.0, 8.0])]
    s = R.summarise_entry(recs, ["disturbance"], reps=500)["disturbance"]
    # at x2 the median of the ratios is 20, the ratio of the medians (20 / 2) only 10
    assert s["degradation"] == [1.0, 1.0, 2.0, 20.0, 15.0, 4.0]
    assert s["diverged_runs"] == [0, 0, 0, 0, 0, 1]
    assert s["break"] == {"below": None,
                          "above": {"factor": 2.0, "reason": "cof > 10x nominal"}}
    assert s["worst_degradation"] == {"factor": 2.0, "degradation": 20.0}
    assert s["paper_degradation"] == 2.0 and s["interval"] == "bootstrap"
    p, lo, hi = s["cof"][5]
    assert p == 8.0 and lo <= p <= hi
    two = R.summarise_entry(recs[:2], ["disturbance"], reps=500)["disturbance"]
    assert two["interval"] == "min-max" and two["cof"][4] == [30.0, 30.0, 30.0]
    assert two["degradation"][3] == 11.0
    assert two["break"]["above"] == {"factor": 2.0, "reason": "cof > 10x nominal"}
    one = R.summarise_entry(recs[:1], ["disturbance"], reps=500)["disturbance"]
    assert one["interval"] == "single run"
    assert one["break"]["above"] == {"factor": 2.0, "reason": "cof > 10x nominal"}
    late = [_rec(1.0, [1.0, 1.0, 1.0, 1.0, 1.0, 1e4], [0, 0, 0, 0, 0, 1])]
    assert R.summarise_entry(late, ["disturbance"], reps=500)["disturbance"]["break"][
        "above"] == {"factor": 4.0, "reason": "diverged"}


def test_answer_is_generated_from_the_numbers():
    summ = {"pid": R.summarise_entry([_rec(1.0, [1.0, 2.0, 3.0, 20.0, 30.0, 40.0])],
                                     ["disturbance"], reps=500),
            "fohflc": R.summarise_entry([_rec(2.0, [2.0, 2.0, 2.0, 4.0, 4.0, 4.0])],
                                        ["disturbance"], reps=500),
            "ctc-oracle": R.summarise_entry([_rec(1e-9, [1e-9, 1.0, 1.0, 1.0, 1.0, 1.0])],
                                            ["disturbance"], reps=500)}
    text = R.answer(summ, {"sweeps": ["disturbance"], "seeds": [0]})
    assert "FOHFLC degrades least (at worst 2x its nominal COF, at x2)" in text
    assert "PID most (40x, at x4)" in text
    assert "PID breaks above nominal at x2, cof > 10x nominal" in text
    # the oracle is not ranked; its relative break is flagged where its COF is still the best
    assert "CTC (oracle: exact model) breaks above nominal at x0.5" in text
    assert "; no break in range for FOHFLC" in text
    assert "largest degradation of any buildable controller is 3x (PID, disturbance)" in text
    assert "FOHFLC 2x, PID 40x; FOHFLC degrades least" in text
    tie = dict(summ, pid=summ["fohflc"])
    assert "FOHFLC and PID degrade least (equal to 3 significant figures)" in R.answer(
        {k: tie[k] for k in ("fohflc", "pid")}, {"sweeps": ["disturbance"], "seeds": [0]})


# -- end to end ---------------------------------------------------------------------------------

def test_study_end_to_end_resume_and_refusals(tmp_path, capsys, monkeypatch):
    from fohflc_gym.control import get_kind
    from fohflc_gym.control.model_based import EXACT
    from fohflc_gym.evaluate import evaluate_batch

    out = tmp_path / "r"
    args = [*TINY, "--out", str(out)]
    assert main([*args, "--sweeps", "payload", "links"]) == 0
    for f in R.OUT_FILES:
        assert (out / f).stat().st_size > 0
    study = json.loads((out / "study.json").read_text())
    assert set(study["summary"]) == {"pid", "ctc", "ctc-oracle"}
    assert study["labels"]["ctc-oracle"] == "CTC (oracle: exact model)"
    assert "| CTC (oracle: exact model) |" in (out / "report.md").read_text()
    assert study["config"]["interval"] == "min-max band"
    tunes = [json.loads(f.read_text())["tune"]["wall_s"] for f in (out / "cells").glob("*.json")]
    assert len(tunes) == 2 and study["wall_time_s"] >= 0
    assert study["tuning_wall_s"] == round(sum(tunes), 3)  # a tiny tune may take < 1 ms
    assert study["provenance"]["conditions"]["budget"] == 25
    nominal = R._scenario("nominal", 0.3)
    for entry, recs in study["rows"].items():
        (rec,) = recs
        for sw, rows in rec["sweeps"].items():
            j = R.SWEEPS[sw]["factors"].index(R.SWEEPS[sw]["nominal"])
            assert rows[j]["cof"] == rec["nominal"]["cof"], (entry, sw)
            assert len(rows) == len(R.SWEEPS[sw]["factors"])
        kind = "ctc" if entry == "ctc-oracle" else entry
        x = np.array(study["cells"][kind][0]["tune"]["x"])
        tpl = (dataclasses.replace(get_kind("ctc").default_params, model=EXACT)
               if entry == "ctc-oracle" else None)
        again = evaluate_batch(kind, x[None], nominal, "continuous", None, torque_limit=20.0,
                               template=tpl)[0]
        assert again.cof == rec["nominal"]["cof"], entry
        if entry != "ctc-oracle":
            assert study["cells"][kind][0]["nominal"]["cof"] == rec["nominal"]["cof"]
    # the oracle knows the model: far better than CTC on its designer's model
    assert (study["rows"]["ctc-oracle"][0]["nominal"]["cof"]
            < 0.1 * study["rows"]["ctc"][0]["nominal"]["cof"])
    csv = (out / "cof.csv").read_text().splitlines()
    assert len(csv) == 1 + 3 * (9 + 9) and "CTC (oracle: exact model)" in csv[-1]

    # a second run without --resume is refused
    capsys.readouterr()
    assert main(args) == 2
    assert "pass --resume" in capsys.readouterr().err
    # --resume reuses every tuned cell (a tuner that fails proves it) and adds the other sweeps
    from tuners.cuckoo import CuckooSearch

    def no_tuning(*a, **k):
        raise AssertionError("the resumed study tuned again")

    monkeypatch.setattr(CuckooSearch, "minimize", no_tuning)
    assert main([*args, "--resume"]) == 0
    again = json.loads((out / "study.json").read_text())
    assert set(again["summary"]["pid"]) == set(R.SWEEPS)
    assert again["summary"]["ctc"]["links"] == study["summary"]["ctc"]["links"]
    assert again["cells"] == study["cells"]
    # an edited cell is caught by the re-evaluation of its nominal run
    path = out / "sweeps" / "ctc-oracle-continuous-seed0.json"
    rec = json.loads(path.read_text())
    rec["nominal"]["cof"] *= 0.5
    path.write_text(json.dumps(rec))
    capsys.readouterr()
    assert main([*args, "--resume"]) == 2
    assert "does not match a re-evaluation" in capsys.readouterr().err
    # another configuration is refused, not mixed in; --overwrite starts afresh (and tunes)
    assert main([*args, "--resume", "--budget", "50"]) == 2
    assert "another configuration" in capsys.readouterr().err
    with pytest.raises(AssertionError, match="tuned again"):
        main([*args, "--overwrite"])


@pytest.mark.slow
def test_sampled_study_with_learned_policies_and_nmpc(tmp_path):
    pytest.importorskip("stable_baselines3")
    pytest.importorskip("casadi")
    out = tmp_path / "s"
    assert main(["study", "robustness", "--budget", "25", "--seeds", "1", "--duration", "0.05",
                 "--kinds", "pid", "--sweeps", "disturbance", "--timing", "sampled",
                 "--control-dt", "0.01", "--reps", "200", "--quiet", "--out", str(out)]) == 0
    study = json.loads((out / "study.json").read_text())
    assert set(study["summary"]) == {"pid", "sac", "ppo", "residual-sac", "nmpc"}
    nmpc = study["rows"]["nmpc"][0]
    assert nmpc["nominal"]["nmpc_failures"] == 0
    assert nmpc["sweeps"]["disturbance"][0]["cof"] == nmpc["nominal"]["cof"]
    assert study["summary"]["sac"]["disturbance"]["interval"] == "single run"
    # at another period the learned policies (trained at 10 ms) stay out; --no-nmpc drops NMPC
    out2 = tmp_path / "s2"
    assert main(["study", "robustness", "--budget", "25", "--seeds", "1", "--duration", "0.05",
                 "--kinds", "pid", "--sweeps", "disturbance", "--timing", "sampled",
                 "--control-dt", "0.005", "--no-nmpc", "--quiet", "--out", str(out2)]) == 0
    assert set(json.loads((out2 / "study.json").read_text())["summary"]) == {"pid"}


@pytest.mark.parametrize("extra,match", [
    (["--budget", "10"], "--budget must be quick (500), paper (5025) or an integer >= 25"),
    (["--budget", "fast"], "--budget must be quick (500), paper (5025) or an integer >= 25"),
    (["--seeds", "0"], "--seeds must be an integer >= 1"),
    (["--timing", "discrete"], "--timing must be one of"),
    (["--timing", "sampled"], "--timing sampled needs --control-dt"),
    (["--control-dt", "0.01"], "--control-dt is for --timing sampled"),
    (["--timing", "sampled", "--control-dt", "1.5e-4"], "--control-dt must be a whole multiple"),
    (["--kinds", "pid", "lqr"], "--kinds must name some of"),
    (["--sweeps", "gravity"], "--sweeps must name some of"),
    (["--duration", "-1"], "--duration"),
    (["--reps", "5"], "--reps must be >= 100"),
])
def test_bad_options_fail_before_any_work(tmp_path, capsys, extra, match):
    out = tmp_path / "bad"
    assert main(["study", "robustness", "--quiet", "--out", str(out), *extra]) == 2
    assert match in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize("argv", [["study", "--help"], ["study", "robustness", "--help"]])
def test_help_lists_the_study(capsys, argv):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 0
    assert "robustness" in capsys.readouterr().out


def test_the_fair_design_space_is_recorded_and_searched(tmp_path):
    """`--design-space fair` tunes in each kind's registered design space (named faces); the
    cells and the study record it, and the paper's default leaves both as before."""
    from fohflc_gym.control import get_kind

    args = ["study", "robustness", "--budget", "25", "--seeds", "1", "--duration", "0.05",
            "--kinds", "pid", "--sweeps", "disturbance", "--reps", "100", "--quiet"]
    assert main([*args, "--design-space", "fair", "--out", str(tmp_path / "fair")]) == 0
    assert main([*args, "--out", str(tmp_path / "paper")]) == 0
    cell = json.loads(next((tmp_path / "fair" / "cells").glob("pid-*.json")).read_text())
    assert cell["config"]["design_space"] == "fair"
    space = get_kind("pid").search_space().bounds
    x = np.array(cell["tune"]["x"])
    assert np.all(x >= space[:, 0]) and np.all(x <= space[:, 1])
    assert json.loads((tmp_path / "fair" / "study.json").read_text())["config"][
        "design_space"] == "fair"
    paper = json.loads(next((tmp_path / "paper" / "cells").glob("pid-*.json")).read_text())
    assert "design_space" not in paper["config"]
    assert "design_space" not in json.loads(
        (tmp_path / "paper" / "study.json").read_text())["config"]
    # a paper folder does not resume as a fair one
    assert main([*args, "--design-space", "fair", "--resume",
                 "--out", str(tmp_path / "paper")]) == 2


# -- the fair study's own designs (--designs-from) -----------------------------------------------

@pytest.fixture(scope="module")
def fair_folder(tmp_path_factory):
    """A tiny fair study (PID and CTC, 2 seeds, 0.3 s scenarios, 2 noise draws, at 10 ms and
    in continuous time): the designs the sweeps below start from."""
    import argparse

    from fohflc.studies import fair

    out = tmp_path_factory.mktemp("fair") / "fair"
    args = argparse.Namespace(
        budget=20, screen_budget=20, screen_seeds=1, seeds=2, pop_size=10,
        profile="industrial", periods=[1e-2], scenarios=["nominal", "dist-both"],
        kinds=["pid", "ctc"], noise_draws=2, activity_budgets=None, pipelines=None,
        learned_models=None, duration=0.3, reps=100, no_rl=True, out=str(out), resume=False,
        overwrite=False, quiet=True, no_nmpc=True, nmpc_budget=5, executor=None)
    assert fair.run(args) == 0
    return out


def _from(folder, out, *extra):
    return ["study", "robustness", "--designs-from", str(folder), "--activity-budget", "brisk",
            "--sweeps", "disturbance", "--reps", "100", "--quiet", "--out", str(out), *extra]


@pytest.mark.parametrize("timing", [["--timing", "sampled", "--control-dt", "0.01"], []])
def test_sweeps_of_the_fair_designs_start_from_their_judged_rows(fair_folder, tmp_path, timing,
                                                                 capsys, monkeypatch):
    """Each seed's fair design under the budget is swept under the cell's own conditions and
    evaluation noise draws: every draw's nominal row is the fair cell's judged nominal row bit
    for bit; the source cells' SHA-256 are recorded; --resume re-checks them without
    re-running a sweep."""
    import hashlib

    out = tmp_path / "r"
    assert main([*_from(fair_folder, out), *timing]) == 0
    study = json.loads((out / "study.json").read_text())
    cfg = study["config"]
    period = 0.01 if timing else None
    lab = "0.01" if timing else "continuous"
    from fohflc_gym.provenance import display_path

    shown = display_path(fair_folder)  # no path of this machine in the record
    assert cfg["designs_from"] == shown and cfg["activity_budget"] == "brisk"
    assert cfg["seeds"] == [0, 1] and cfg["budget"] == 20 and cfg["duration"] == 0.3
    assert cfg["noise_draws"] == (2 if timing else 1) and cfg["control_dt"] == period
    assert set(study["summary"]) == {"pid", "ctc", "ctc-oracle"}
    assert cfg["designs_from_study_sha256"] == hashlib.sha256(
        (fair_folder / "study.json").read_bytes()).hexdigest()
    for kind in ("pid", "ctc"):
        for seed, src in enumerate(cfg["sources"][kind]):
            path = fair_folder / src["cell"]
            assert src["cell"] == f"cells/{kind}-{lab}-plain-b20-seed{seed}.json"
            assert src["sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()
            judged = json.loads(path.read_text())["designs"]["brisk"]["rows"][0]
            swept = study["rows"][kind][seed]["nominal"]
            assert swept["draws"] == judged  # every number, bit for bit
            assert swept["cof"] == float(np.mean([r["cof"] for r in judged]))
            assert study["rows"][kind][seed]["sweeps"]["disturbance"][0]["cof"] == swept["cof"]
            assert study["cells"][kind][seed]["tune"]["x"] == json.loads(path.read_text())[
                "designs"]["brisk"]["x"]
    report = (out / "report.md").read_text()
    assert f"the fair study in `{shown}`" in report and "`brisk` activity budget" in report
    from fohflc.studies.resummarise import check

    assert not any(check(out).values())  # the tables are a function of the records
    # --resume: the sweeps are reused (a sweep that ran again would fail), the cells re-checked
    from fohflc.studies import fair

    calls = []
    real = fair.judge
    monkeypatch.setattr(fair, "judge", lambda *a, **k: calls.append(a[6]) or real(*a, **k))
    assert main([*_from(fair_folder, out), *timing, "--resume"]) == 0
    assert calls and all(sc == ["nominal"] or sc[0].name == "nominal" for sc in calls)


def _copy(fair_folder, tmp_path):
    import shutil

    dst = tmp_path / "fair-copy"
    shutil.copytree(fair_folder, dst)
    return dst


def _edit(folder, name, change):
    path = folder / "cells" / name
    rec = json.loads(path.read_text())
    change(rec)
    path.write_text(json.dumps(rec))


def test_an_edited_fair_cell_is_refused_before_the_sweeps(fair_folder, tmp_path, capsys):
    """A cell whose design was edited is caught by the re-evaluation of its judged nominal
    row, one whose configuration was edited by its configuration; nothing is swept."""
    folder = _copy(fair_folder, tmp_path)
    x = json.loads((folder / "cells" / "pid-0.01-plain-b20-seed1.json").read_text())[
        "designs"]["brisk"]["x"]

    def moved(rec):
        rec["designs"]["brisk"]["x"] = [v * 1.01 for v in x]

    _edit(folder, "pid-0.01-plain-b20-seed1.json", moved)
    sampled = ["--timing", "sampled", "--control-dt", "0.01"]
    assert main([*_from(folder, tmp_path / "r", *sampled)]) == 2
    assert "does not match a re-evaluation of its brisk design" in capsys.readouterr().err
    assert not list((tmp_path / "r").glob("sweeps/*.json"))

    def other(rec):
        rec["config"]["noise_draws"] = 3

    _edit(folder, "ctc-0.01-plain-b20-seed0.json", other)
    assert main([*_from(folder, tmp_path / "r2", *sampled)]) == 2
    assert "is not the cell the fair study's configuration makes" in capsys.readouterr().err
    assert not (tmp_path / "r2").exists()


@pytest.mark.parametrize("extra,match", [
    (["--budget", "paper"], "--budget cannot be given with --designs-from"),
    (["--seeds", "2"], "--seeds cannot be given with --designs-from"),
    (["--design-space", "fair"], "--design-space cannot be given with --designs-from"),
    (["--executor", "processes:2"], "--executor cannot be given with --designs-from"),
    (["--timing", "sampled", "--control-dt", "0.001"],
     "--control-dt 0.001: the fair study in"),
    (["--activity-budget", "loud"], "--activity-budget 'loud': the fair study in"),
    (["--kinds", "fohflc"], "--kinds fohflc: the fair study in"),
    (["--duration", "0.2"], "--duration 0.2: the fair study's designs were judged on "
                            "scenarios of 0.3 s"),
])
def test_designs_from_refusals(fair_folder, tmp_path, capsys, extra, match):
    out = tmp_path / "bad"
    assert main([*_from(fair_folder, out), *extra]) == 2
    assert match in capsys.readouterr().err
    assert not out.exists()


def test_designs_from_refuses_other_folders_and_missing_designs(fair_folder, tmp_path, capsys):
    out = tmp_path / "bad"
    sampled = ["--timing", "sampled", "--control-dt", "0.01"]
    # not a fair study's folder: nothing, or another study's
    assert main(_from(tmp_path, out)) == 2
    assert "not a fair study folder" in capsys.readouterr().err
    folder = _copy(fair_folder, tmp_path)
    rec = json.loads((folder / "study.json").read_text())
    (folder / "study.json").write_text(json.dumps({**rec, "study": "deployment"}))
    assert main(_from(folder, out)) == 2
    assert "not a fair study folder" in capsys.readouterr().err
    (folder / "study.json").write_text(json.dumps(rec))
    # a kind with no design under the budget: the seeds short of it named
    first = json.loads((folder / "cells" / "pid-0.01-plain-b20-seed0.json").read_text())

    def short(rec):
        rec["designs"]["quiet"] = None

    def met(rec):
        rec["designs"]["quiet"] = first["designs"]["brisk"]

    _edit(folder, "pid-0.01-plain-b20-seed0.json", met)
    _edit(folder, "pid-0.01-plain-b20-seed1.json", short)
    assert main([*_from(folder, out, *sampled), "--activity-budget", "quiet"]) == 2
    assert ("--activity-budget quiet: pid at 0.01 has no design within 20 N m/s for seeds [1]"
            in capsys.readouterr().err)
    # a seed's cell missing
    (folder / "cells" / "ctc-0.01-plain-b20-seed1.json").unlink()
    assert main(_from(folder, out, *sampled)) == 2
    assert "no cell of ctc at 0.01 (plain) for seeds [1]" in capsys.readouterr().err
    # --activity-budget without --designs-from
    assert main(["study", "robustness", "--activity-budget", "brisk", "--quiet", "--out",
                 str(out)]) == 2
    assert "--activity-budget is for --designs-from" in capsys.readouterr().err
    assert not out.exists()


def test_the_chosen_pipeline_without_its_record(fair_folder, tmp_path):
    """A study.json without ``pipelines_chosen`` gives the pipeline whose cells are at the
    study's budget; the designs are those of the seeds' cells."""
    folder = _copy(fair_folder, tmp_path)
    rec = json.loads((folder / "study.json").read_text())
    with_record = R.fair_designs(folder, 0.01, "brisk", None)
    (folder / "study.json").write_text(json.dumps({**rec, "pipelines_chosen": {}}))
    without = R.fair_designs(folder, 0.01, "brisk", ["pid"])
    assert without["kinds"] == ["pid"] and with_record["kinds"] == ["pid", "ctc"]
    assert [e["pipeline"] for e in without["cells"]["pid"]] == ["plain", "plain"]
    for a, b in zip(without["cells"]["pid"], with_record["cells"]["pid"], strict=True):
        assert a["design"] == b["design"] and a["sha256"] == b["sha256"]
        assert a["design"] == json.loads(a["path"].read_text())["designs"]["brisk"]
