"""The held-out family on the fair deployment study (``fohflc study score --heldout --study
docs/results/deployment/fair --activity-budget NAME``): each tuning seed's design under the
budget, run through its cell's pipeline, beside the fair study's judged episodes."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
FAIR = ROOT / "docs" / "results" / "deployment" / "fair"
PAPER = ROOT / "docs" / "results" / "deployment" / "paper-industrial"
KINDS = ("fohflc", "iohflc", "pid", "ctc", "pd-gravity")

pytestmark = pytest.mark.filterwarnings("ignore:.*no weights_sha256")


@pytest.fixture(scope="module")
def fair_st() -> dict:
    return json.loads((FAIR / "study.json").read_text())


def _held(*extra: str, study: Path = FAIR) -> list[str]:
    return ["study", "score", "--study", str(study), "--heldout", "--quiet", *extra]


def test_units_at_10ms_are_the_chosen_budgets_designs(fair_st, monkeypatch):
    """Each tuned kind's unit is one tuning seed's design under the budget (its x, its cell's
    pipeline, its judged episodes scenario by scenario); the learned entries one unit per
    model zip; NMPC left out."""
    from fohflc.studies.score import fair_heldout_units

    monkeypatch.chdir(ROOT)  # the study records its model zips relative to the repository
    units, source = fair_heldout_units(FAIR, fair_st, 0.01, "moderate")
    quiet, _ = fair_heldout_units(FAIR, fair_st, 0.01, "quiet")
    assert source["activity_budget"] == "moderate" and source["activity"] == 200.0
    assert "nmpc" not in units
    assert set(units) == {*KINDS, *fair_st["learned"]}
    moved = 0
    for kind in KINDS:
        recs = fair_st["cells"][f"{kind}-0.01"]
        assert [u["unit"] for u in units[kind]] == [r["config"]["seed"] for r in recs]
        for u, r, q in zip(units[kind], recs, quiet[kind], strict=True):
            d = r["designs"]["moderate"]
            assert u["x"] == d["x"]
            assert u["pipeline"] == r["config"]["pipeline"] == \
                fair_st["pipelines_chosen"][f"{kind}-0.01"]
            assert len(u["in_rows"]) == 16 * 5
            assert u["in_rows"][:5] == d["rows"][0] and u["in_rows"][5] == d["rows"][1][0]
            assert u["source"] == f"cells/{kind}-0.01-{u['pipeline']}-b5025-seed{u['unit']}.json"
            moved += q["x"] != u["x"]
    assert moved > 0  # the budget picks the design
    assert [len(units[n]) for n in ("ppo", "ppo-validated", "ppo-final")] == [1, 5, 5]
    assert len(units["ppo"][0]["in_rows"]) == 16 * 5
    assert units["ppo-final"][2]["model"] == fair_st["learned"]["ppo-final"][2]["config"]["model"]


@pytest.mark.parametrize("extra,study,match", [
    (["--activity-budget", "moderate"], PAPER,
     "--activity-budget moderate: only for a fair study's folder"),
    ([], FAIR, "--activity-budget: required for a fair study's folder"),
    (["--activity-budget", "loud"], FAIR,
     "--activity-budget 'loud': the fair study in"),
    (["--activity-budget", "moderate", "--heldout-period", "0.002"], FAIR,
     "--heldout-period 0.002: the fair study in"),
    (["--activity-budget", "moderate", "--add", "x=a.json"], FAIR,
     "--add: not with a fair study's folder"),
])
def test_refusals(extra, study, match, tmp_path, capsys, monkeypatch):
    from fohflc.cli import main

    monkeypatch.chdir(ROOT)
    out = tmp_path / "out"
    assert main([*_held(*extra, study=study), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert match in err and len(err.strip().splitlines()) == 1
    if "required" in match:
        assert "['quiet', 'moderate', 'brisk']" in err  # the allowed values named
    assert not out.exists()


def test_the_scorecard_refuses_a_fair_study(tmp_path, capsys):
    from fohflc.cli import main

    out = tmp_path / "out"
    assert main(["study", "score", "--study", str(FAIR), "--add", "x=a.json", "--out",
                 str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "is a fair study's folder: the scorecard reuses deployment studies" in err
    assert "--heldout --activity-budget" in err and not out.exists()


def test_a_small_run_on_the_committed_fair_study(fair_st, tmp_path, monkeypatch):
    """Two kinds, two models of a learned entry, the first two held-out cases: the designs
    are verified, their in-distribution figure is their judged episodes, and each held-out
    episode runs through the cell's pipeline (fohflc's ``predictor``)."""
    from fohflc.cli import main
    from fohflc.studies import score
    from fohflc_gym import scenarios
    from fohflc_gym.control.options import DEFAULT_OPTIONS
    from fohflc_gym.deployment import Deployment
    from fohflc_gym.evaluate import evaluate_batch
    from fohflc_gym.validation import DEFAULT_TORQUE_LIMIT

    monkeypatch.chdir(ROOT)
    keep = {"fohflc": None, "pd-gravity": None, "ppo-validated": 2}
    real_units, real_family = score.fair_heldout_units, scenarios.heldout_family

    def units(*a, **k):
        entries, source = real_units(*a, **k)
        source = {**source, "cells": {n: es for n, es in source["cells"].items() if n in keep}}
        return {n: us[:keep[n]] for n, us in entries.items() if n in keep}, source

    monkeypatch.setattr(score, "fair_heldout_units", units)
    monkeypatch.setattr(scenarios, "heldout_family", lambda n=4: real_family(n)[:2])
    before = hashlib.sha256((FAIR / "study.json").read_bytes()).hexdigest()
    out = tmp_path / "held"
    assert main([*_held("--activity-budget", "moderate", "--heldout-noise-seeds", "1"),
                 "--out", str(out)]) == 0
    assert hashlib.sha256((FAIR / "study.json").read_bytes()).hexdigest() == before
    rec = json.loads((out / "heldout.json").read_text())
    assert rec["config"]["activity_budget"] == "moderate"
    assert rec["reused"]["activity_budget"] == "moderate" and rec["reused"]["activity"] == 200.0
    assert rec["reused"]["verified"] == {"designs": 10, "cells_csv": True,
                                         "activity_budget": "moderate"}
    assert set(rec["entries"]) == set(keep) and len(rec["entries"]["ppo-validated"]) == 2
    recs = fair_st["cells"]["fohflc-0.01"]
    s = rec["summary"]["fohflc"]
    ind = [np.mean([r["cof"] for per in c["designs"]["moderate"]["rows"] for r in per])
           for c in recs]
    assert s["in_distribution"]["unit_mean_cof"] == pytest.approx(ind, rel=1e-15)
    assert s["in_distribution"]["episodes_per_unit"] == [80] * 5
    u = rec["entries"]["fohflc"][0]
    assert u["x"] == recs[0]["designs"]["moderate"]["x"] and u["pipeline"] == "predictor"
    # the held-out episode, computed here from the profile and the pipeline's field
    c = real_family(1)[0]
    plain = Deployment.from_profile("industrial", 0.01, c.noise_seed)
    results = [evaluate_batch("fohflc", np.array([u["x"]]), c.scenario, "sampled", 0.01,
                              DEFAULT_OPTIONS, torque_limit=DEFAULT_TORQUE_LIMIT,
                              deployment=dep, x0=c.x0)[0].row(c.scenario.name)
               for dep in (dataclasses.replace(plain, predictor="model"), plain)]
    got = {k: v for k, v in u["rows"][0].items() if k not in ("noise_seed", "x0")}
    want = {**results[0], "activity": results[0]["torque_variation"] / c.scenario.duration}
    assert got == want and got["cof"] != results[1]["cof"]
    from fohflc_gym.stats import iqm

    held = s["heldout"]["activity_iqm"]  # what the budget bounds, held out too
    assert held[0] == pytest.approx(iqm(
        [np.mean([r["activity"] for r in v["rows"]]) for v in rec["entries"]["fohflc"]]))
    md = (out / "heldout.md").read_text()
    assert "activity budget `moderate`" in md and "the fair study's judged episodes" in md
    assert "fohflc `predictor`" in md and "activity, 16 [N m/s] | held out [N m/s] |" in md
    csv = (out / "heldout.csv").read_text().splitlines()
    assert len(csv) == 1 + (5 + 5 + 2) * 2 and csv[0].endswith(",diverged,activity")
    assert (out / "profiles.png").is_file()


@pytest.fixture
def fair_copy(tmp_path) -> Path:
    """The committed fair study's record, cells.csv and 10 ms cells, in a folder to edit."""
    dst = tmp_path / "fair"
    (dst / "cells").mkdir(parents=True)
    for f in ("study.json", "cells.csv"):
        shutil.copy(FAIR / f, dst / f)
    for p in (FAIR / "cells").glob("*-0.01-*-b5025-seed*.json"):
        shutil.copy(p, dst / "cells" / p.name)
    return dst


CELL = "pd-gravity-0.01-predictor-b5025-seed1.json"


def _edit_json(path: Path, change) -> None:
    rec = json.loads(path.read_text())
    change(rec)
    path.write_text(json.dumps(rec))


def test_a_tampered_design_is_refused(fair_copy, tmp_path, capsys, monkeypatch):
    """A design whose gains were moved (in its cell and in study.json alike) fails its
    re-evaluation; a study.json record that is not its cell's, or an edited cells.csv, is
    refused; nothing is judged or written."""
    from fohflc.cli import main

    monkeypatch.chdir(ROOT)
    run = [*_held("--activity-budget", "moderate", study=fair_copy)]

    def moved(d):
        d["x"] = [v * 1.01 for v in d["x"]]

    _edit_json(fair_copy / "cells" / CELL, lambda r: moved(r["designs"]["moderate"]))
    assert main([*run, "--out", str(tmp_path / "a")]) == 2
    assert "is not the moderate design study.json records for pd-gravity seed 1" in \
        capsys.readouterr().err
    assert not (tmp_path / "a").exists()
    _edit_json(fair_copy / "study.json",
               lambda st: moved(st["cells"]["pd-gravity-0.01"][1]["designs"]["moderate"]))
    assert main([*run, "--out", str(tmp_path / "b")]) == 2
    assert f"{CELL} does not match a re-evaluation of its moderate design" in \
        capsys.readouterr().err
    assert not (tmp_path / "b" / "heldout.json").exists()
    shutil.copy(FAIR / "cells" / CELL, fair_copy / "cells" / CELL)
    shutil.copy(FAIR / "study.json", fair_copy / "study.json")
    csv = fair_copy / "cells.csv"
    csv.write_text(csv.read_text() + "0.01,pid,predictor,0,moderate,nominal,0,0,0,0,0,0\n")
    assert main([*run, "--out", str(tmp_path / "c")]) == 2
    assert "cells.csv does not match the rows of study.json" in capsys.readouterr().err
    assert not (tmp_path / "c" / "heldout.json").exists()


def _units(cofs, form):
    return [{"form": form, "in_rows": [{"cof": c, "torque_variation": 1.0, "diverged": False,
                                        "scenario": "s"}],
             "rows": [{"cof": c, "torque_variation": 1.0, "diverged": False,
                       "scenario": "heldout-s"}]} for c in cofs]


@pytest.mark.parametrize("learned, worse, better", [
    ([3.0, 3.1, 3.2, 2.9, 3.05], True, False),   # far above both kinds
    ([1.5, 2.5, 0.5, 3.0, 0.2], False, False),   # straddles the worse kind
    ([0.01, 0.02, 0.015, 0.012, 0.018], False, True),
    ([3.0], False, False),                       # a shipped model: far above, one unit
])
def test_worse_than_every_tuned_kind_is_every_pairwise_interval(learned, worse, better):
    """The verdict is the intersection-union test over the pairwise intervals: one tuned kind
    whose difference interval reaches 0 is enough to withhold it."""
    from fohflc.studies.score import heldout_summary

    entries = {"pd": _units([0.10, 0.11, 0.09, 0.10, 0.12], "gains"),
               "ctc": _units([0.5, 1.9, 0.7, 1.2, 0.6], "gains"),
               "rl": _units(learned, "model")}
    s = heldout_summary(entries, reps=2000)
    assert set(s["rl"]["vs_tuned"]) == {"pd", "ctc"}
    assert "vs_tuned" not in s["pd"] and "vs_tuned" not in s["ctc"]
    assert s["rl"]["worse_than_every_tuned"] is worse
    assert s["rl"]["better_than_every_tuned"] is better
    assert s["rl"]["single_unit"] is (len(learned) == 1)
    d = s["rl"]["vs_tuned"]["ctc"]
    assert d["low"] <= d["point"] <= d["high"]
