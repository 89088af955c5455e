"""The assumption study (fohflc.studies.assumptions) on a short scenario: structure, not numbers."""

import dataclasses
import json

import numpy as np
import pytest
from conftest import short_scenario

from fohflc.studies import assumptions as A
from fohflc_gym.control import KINDS
from fohflc_gym.control.hybrid import HYBRID_KINDS, IOHFLC_TABLE4
from fohflc_gym.evaluate import evaluate_batch, run_packed

SHORT = short_scenario(0.2)
D = A.DEFAULT_READING
READINGS = [D, D.replace(coupling="same"), D.replace(integral="plain"),
            D.replace(pi_form="literal"), D.replace(gravity="joint1"),
            D.replace(timing="sampled", control_dt=1e-3)]


@pytest.fixture(scope="module")
def rows():
    return A.run_readings(READINGS, base=SHORT, dt_check=True)


def test_rows_structure(rows):
    assert len(rows) == len(READINGS) * len(HYBRID_KINDS)
    keys = {"reading", "label", "kind", "iae", "paper_iae", "ratio", "peak_torque",
            "peak_error", "diverged", "t_end", "stable", "holds", "pmax_dt", "iae_half_dt",
            "dt_change", "dt_ok"}
    for row in rows:
        assert keys <= set(row)
        assert len(row["iae"]) == len(row["peak_torque"]) == len(row["dt_change"]) == 2
        np.testing.assert_allclose(row["ratio"], np.array(row["iae"]) / A.PAPER_IAE[row["kind"]])
        assert row["t_end"] == pytest.approx(SHORT.duration)
        assert (row["pmax_dt"] is None) == (row["reading"]["timing"] == "sampled")
    json.dumps(rows)  # JSON-ready
    assert rows[0]["label"] == "SPEC defaults"


def test_rows_differ_where_options_differ(rows):
    t = A.by_reading(rows)
    base_f, base_i = t[D]["fohflc"]["iae"], t[D]["iohflc"]["iae"]
    for r in READINGS[1:]:
        assert t[r]["fohflc"]["iae"] != base_f, r.label()
    # IOHFLC has no fractional operators: the integral realisation cannot matter ...
    assert t[D.replace(integral="plain")]["iohflc"]["iae"] == base_i
    # ... but everything acting on the plant or the control law does.
    for r in (D.replace(pi_form="literal"), D.replace(gravity="joint1"),
              D.replace(coupling="same"), D.replace(timing="sampled", control_dt=1e-3)):
        assert t[r]["iohflc"]["iae"] != base_i, r.label()


def test_integral_form_is_the_evaluator_and_batches_do_not_interact():
    sc = D.scenario(SHORT)
    for kind in HYBRID_KINDS:
        # The paper's world: no torque limit, on both sides.
        ref = evaluate_batch(kind, KINDS[kind].layout.to_vector(A.paper_gains(kind)), sc,
                             options=D.options(), torque_limit=np.inf)
        alone = run_packed([A.pack_reading(kind, D)], sc, torque_limit=np.inf)
        mixed = run_packed([A.pack_reading(kind, D.replace(pi_form="literal")),
                            A.pack_reading(kind, D),
                            A.pack_reading(kind, D.replace(coupling="same"))], sc,
                           torque_limit=np.inf)
        np.testing.assert_array_equal(alone.iae[0], ref.iae[0])
        np.testing.assert_array_equal(mixed.iae[1], ref.iae[0])


def test_literal_form_of_iohflc_folds_kd_into_ku():
    sc = D.scenario(SHORT)
    P = IOHFLC_TABLE4
    folded = dataclasses.replace(P, Ku1=P.Ku1 + P.Kd1, Kd1=0.0, Ku4=P.Ku4 + P.Kd2, Kd2=0.0)
    ref = evaluate_batch("iohflc", KINDS["iohflc"].layout.to_vector(folded), sc,
                         torque_limit=np.inf)
    lit = run_packed([A.pack_reading("iohflc", D.replace(pi_form="literal"))], sc,
                     torque_limit=np.inf)
    np.testing.assert_allclose(lit.iae[0], ref.iae[0], rtol=1e-9)


def test_reading_labels_and_validation():
    assert D.label() == "SPEC defaults"
    r = D.replace(gravity="joint1", pi_form="literal", n=7)
    assert r.label() == "gravity joint1, N = 7, pi_form literal"
    assert D.replace(timing="sampled").control_dt == D.sim_dt
    with pytest.raises(ValueError, match="pi_form"):
        A.Reading(pi_form="half")
    with pytest.raises(ValueError, match="payload"):
        A.Reading(payload="sine")


def test_stiffness_check_flags_a_band_beyond_the_rk4_limit():
    assert A.max_pole_dt("fohflc", D) == pytest.approx(0.1, rel=1e-3)
    assert A.max_pole_dt("fohflc", D.replace(wb=1e-5, wh=1e5)) > A.RK4_REAL_LIMIT
    assert A.max_pole_dt("iohflc", D) == 0.0  # integer operators only


def test_tables_and_study_driver(rows):
    md = A.format_table(rows, READINGS)
    lines = md.splitlines()
    assert len(lines) == 2 + len(READINGS)
    assert all(line.count("|") == lines[0].count("|") for line in lines)
    study = A.run_study(base=SHORT, stage1=READINGS[:2], dt_check=False)
    assert set(study) == {"rows", "best", "groups"}
    assert A.Reading(**study["best"]) in READINGS[:2]
    assert len(study["rows"]) == (2 + len(A.around(A.Reading(**study["best"])))) * 2


def test_link2_budget_numbers():
    cap = {c["kind"]: c for c in A.link2_analysis()["capacity"]}
    assert cap["iohflc"]["foflc_proportional_max"] == pytest.approx(0.005235 * 8 / 9)
    assert cap["fohflc"]["foflc_proportional_max"] == pytest.approx(0.4875 * 8 / 9)
    # integer integral of a held ymax: Kd2 ymax t
    assert cap["iohflc"]["integral_path_after_hold"][1] == pytest.approx(0.8856 * 8 / 9,
                                                                         rel=1e-3)
    dem = A.demand_summary("joint1")
    assert dem["peak_gravity"] == 0.0
    assert A.demand_summary("vertical")["peak_gravity"] > 0.9


def test_the_study_runs_the_papers_unlimited_actuator(rows):
    # run_packed clips at 20 N m by default; the study asks for no limit, and the sampled
    # reading's FOHFLC needs far more than 20 N m at the start.
    t = A.by_reading(rows)
    peak = t[D.replace(timing="sampled", control_dt=1e-3)]["fohflc"]["peak_torque"]
    assert max(peak) > 20.0


def test_the_study_refuses_to_overwrite_and_records_its_provenance(tmp_path, monkeypatch):
    from fohflc.cli import main

    # A reduced study (the full one takes minutes): two readings on the short scenario.
    small = A.run_study
    monkeypatch.setattr(A, "run_study", lambda dt_check, progress: small(
        base=SHORT, stage1=READINGS[:2], dt_check=False, progress=progress))
    monkeypatch.setattr(A, "table5_check", lambda readings, progress=None: [])
    out, md = tmp_path / "res", tmp_path / "report.md"
    argv = ["study", "assumptions", "--out", str(out), "--no-plot", "--no-dt-check",
            "--markdown", str(md)]
    assert main(argv) == 0
    res = json.loads((out / "assumptions.json").read_text())
    prov = res["provenance"]
    assert prov["command"].startswith("fohflc study assumptions --out")
    assert prov["conditions"]["torque_limit"] == "inf"
    assert prov["conditions"]["default_reading"] == D.to_dict()
    assert {"rows", "best", "groups", "table5", "link2", "loops", "meta"} <= set(res)
    assert md.read_text() == A.format_report(res)  # the tables rebuild from the JSON alone
    before = (out / "assumptions.json").read_bytes()
    assert main(argv) == 2  # refused before any work: nothing replaced
    assert (out / "assumptions.json").read_bytes() == before
    md.unlink()
    assert main(argv) == 2  # the JSON alone is enough to refuse
    assert not md.exists()
    assert main([*argv, "--overwrite"]) == 0


def test_report_tables_share_the_studies_formatter():
    from fohflc.studies._report import markdown_table, number

    assert [number(v) for v in (None, float("inf"), float("nan"), -float("inf"), 0.012345)] \
        == ["-", "inf", "nan", "-inf", "0.0123"]
    assert number("inf") == "inf"  # a non-finite value as strict JSON writes it
    assert markdown_table(["a", "b"], [["1", "2"]]) == "| a | b |\n|---|---|\n| 1 | 2 |"
    assert markdown_table(["a", "b"], [], right_from=1) == "| a | b |\n|---|---:|"
    with pytest.raises(ValueError, match="2 cells"):
        markdown_table(["a", "b"], [["1"]])
