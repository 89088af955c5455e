"""The step-growth study (fohflc.studies.step_growth) on a reduced grid: results, files, rules."""

import json

import numpy as np
import pytest
from conftest import short_scenario

from fohflc.studies import step_growth as SG


def test_the_study_writes_its_results_with_provenance_and_never_silently(tmp_path, monkeypatch,
                                                                         capsys):
    from fohflc.cli import main

    monkeypatch.setattr(SG, "STEP_GRID", (1e-4, 2e-4, 8e-4, 1e-3))  # the full grid: minutes
    out = tmp_path / "sg.json"
    argv = ["study", "step-growth", "--quick", "--jac-every", "2000", "--out", str(out)]
    assert main(argv) == 0
    res = json.loads(out.read_text())
    assert res["study"] == "step-growth" and res["config"] == {"with_beyond": False,
                                                              "jac_every": 2000}
    assert res["provenance"]["conditions"]["sim_dt_grid"] == [1e-4, 2e-4, 8e-4, 1e-3]
    assert res["provenance"]["conditions"]["torque_limit"] == 20.0
    assert list(res["step_growth"]) == ["fohflc", "iohflc", "pid"]
    f = res["step_growth"]["fohflc"]
    assert [r["sim_dt"] for r in f["runs"]] == [1e-4, 2e-4, 8e-4, 1e-3]
    assert f["runs"][0]["rel_change"] == [0.0, 0.0] and f["largest_dt_within_1pct"] == 1e-3
    assert f["fastest_operator_pole"]["fastest"] > 0
    assert res["step_growth"]["pid"]["fastest_operator_pole"] is None
    assert set(f["jacobian"]["whole_run"]) == {"dt_limit", "at_t", "mode_re", "mode_im",
                                               "mode_abs"}
    assert "| sim_dt [s] | IAE1 |" in capsys.readouterr().out
    before = out.read_bytes()
    assert main(argv) == 2  # refused before any work
    assert out.read_bytes() == before
    assert main([*argv, "--overwrite"]) == 0


def test_the_study_runs_its_parameters_as_the_evaluator_runs_their_vector():
    from agents import POLICIES
    from fohflc_gym.evaluate import evaluate, evaluate_batch

    sc = short_scenario(0.2)
    for kind, params in SG.subjects():
        ref = evaluate_batch(kind, kind.layout.to_vector(params)[None], sc, sim_dt=1e-3)
        got = evaluate(POLICIES[kind.name](params), sc, sim_dt=1e-3)
        np.testing.assert_array_equal(got.iae, ref.iae[0])


def test_bad_jacobian_spacing_is_refused():
    with pytest.raises(ValueError, match="--jac-every"):
        SG.StepGrowthConfig(jac_every=0)
