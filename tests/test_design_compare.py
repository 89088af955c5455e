"""`fohflc study design-compare`: a robust deployment run against the nominal-tuned one."""

from __future__ import annotations

import json

import numpy as np
import pytest

from fohflc.cli import main

BASE = ["study", "deployment", "--budget", "25", "--periods", "1e-2", "--scenarios",
        "nominal", "dist-both", "m1+5%", "--duration", "0.05", "--reps", "200", "--quiet",
        "--no-rl", "--no-nmpc"]


@pytest.fixture(scope="module")
def studies(tmp_path_factory):
    root = tmp_path_factory.mktemp("design")
    robust, nominal = root / "robust", root / "nominal"
    assert main([*BASE, "--seeds", "2", "--objective", "scenarios-mean",
                 "--out", str(robust)]) == 0
    assert main([*BASE, "--seeds", "2", "--out", str(nominal)]) == 0
    return root, robust, nominal


def test_both_designs_judged_on_the_scenarios_outside_the_design_set(studies, capsys):
    from fohflc_gym import stats

    _, robust, nominal = studies
    assert main(["study", "design-compare", "--robust", str(robust), "--nominal",
                 str(nominal)]) == 0
    res = json.loads((robust / "design.json").read_text())
    assert res["judged_scenarios"] == ["nominal", "m1+5%"]  # dist-both is designed on
    e = res["periods"]["0.01"]
    from fohflc.studies.toolkit import CONTROLLERS

    assert set(e["kinds"]) == set(CONTROLLERS)  # both studies ran the default --kinds
    # the nominal-tuned values are the nominal study's rows on the judged scenarios, in order
    cell = json.loads((nominal / "cells" / "pid-0.01-seed1.json").read_text())
    by = {r["scenario"]: r["cof"] for r in cell["rows"]}
    assert e["values"]["pid (nominal)"][1] == [by["nominal"], by["m1+5%"]]
    rcell = json.loads((robust / "cells" / "pid-0.01-seed0.json").read_text())
    assert e["values"]["pid (robust)"][0] == [r["cof"] for r in rcell["rows"]]
    # the probability is rliable's, on seeds x judged scenarios
    want = stats.poi_ci(np.array(e["values"]["pid (robust)"]),
                        np.array(e["values"]["pid (nominal)"]), reps=200)
    assert e["kinds"]["pid"]["poi_robust_better"] == pytest.approx(list(want), abs=0)
    assert e["kinds"]["pid"]["robust_sure_better"] == (want[1] > 0.5)
    assert e["winner"] in e["values"] and len(e["winner_poi_low"]) == 9
    assert e["fohflc_vs_best_baseline"]["baseline"].split(" ")[0] in ("ctc", "pd-gravity")
    # the design-set contrast: both designs' gains run on the design scenarios, eval noise
    from fohflc.studies.deployment import evaluate_gains

    ds = e["design_set"]
    cfg = {"duration": 0.05, "profile": "industrial"}
    again = evaluate_gains("pid", np.array(rcell["tune"]["x"]), 1e-2, 1000, cfg,
                           res["design_scenarios"])
    assert ds["values"]["pid (robust)"][0] == [r["cof"] for r in again]
    assert set(ds["kinds"]) == set(e["kinds"]) and "nmpc" not in ds["values"]
    md = (robust / "design.md").read_text()
    assert "on the design set itself" in md
    assert "## 0.01 s" in md and "Winner over every entry" in md
    assert (robust / "design.png").stat().st_size > 5_000
    # not replaced without --overwrite, and left as it was
    before = (robust / "design.json").read_bytes()
    capsys.readouterr()
    assert main(["study", "design-compare", "--robust", str(robust), "--nominal",
                 str(nominal)]) == 2
    assert "--overwrite" in capsys.readouterr().err
    assert (robust / "design.json").read_bytes() == before


def test_mismatched_or_swapped_studies_are_refused_before_any_output(studies, tmp_path, capsys):
    root, robust, nominal = studies
    out = tmp_path / "x"
    assert main(["study", "design-compare", "--robust", str(nominal), "--nominal",
                 str(robust), "--out", str(out)]) == 2
    assert "--robust must be a robust run" in capsys.readouterr().err
    other = root / "one-seed"
    assert main([*BASE, "--seeds", "1", "--out", str(other)]) == 0
    capsys.readouterr()
    assert main(["study", "design-compare", "--robust", str(robust), "--nominal", str(other),
                 "--out", str(out)]) == 2
    assert "the studies differ in seeds" in capsys.readouterr().err
    assert main(["study", "design-compare", "--robust", str(tmp_path), "--nominal",
                 str(nominal), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "--robust" in err and "no study.json" in err
    assert not out.exists()
