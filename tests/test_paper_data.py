"""The paper's figures as data, spot-checked against the paper's own text."""

from pathlib import Path

import pytest

from fohflc_gym.paper_data import lookup, paper_iae
from fohflc_gym.scenarios import SCENARIOS

PAPER = Path(__file__).resolve().parents[2] / "shared" / "paper" / "fohflc-paper.txt"


def test_every_scenario_and_controller_has_one_figure():
    rows = paper_iae()
    assert len(rows) == 48
    assert {(r.scenario, r.controller) for r in rows} == {
        (s, c) for s in SCENARIOS for c in ("fohflc", "iohflc", "pid")}


def test_spot_checks_against_the_printed_tables():
    assert lookup("nominal", "fohflc").iae1 == 7.022e-5
    assert lookup("nominal", "iohflc").iae2 == 4.467e-3
    assert lookup("m1-5%", "pid").iae2 == 3.214e-2        # Table 5's odd PID link-2 cell
    assert lookup("b21+5%", "iohflc").iae2 == 4.657e-3
    assert lookup("dist-link2", "iohflc").iae2 == 9.924e-3
    assert lookup("dist-both", "pid").iae1 == 9.165e-3
    with pytest.raises(ValueError, match="lqr"):
        lookup("nominal", "lqr")


@pytest.mark.skipif(not PAPER.exists(), reason="paper text not beside the checkout")
def test_rows_appear_in_the_paper_text():
    text = PAPER.read_text()
    scale = {"fohflc": (1e-5, 1e-3), "iohflc": (1e-4, 1e-3), "pid": (1e-3, 1e-2)}
    by_row = {}
    for r in paper_iae():
        if r.table in ("Table 5", "Table 6"):
            s1, s2 = scale[r.controller]
            by_row.setdefault((r.table, r.row), []).extend(
                [f"{r.iae1 / s1:.3f}", f"{r.iae2 / s2:.3f}"])
    for (_table, row), cells in by_row.items():
        label = row.split(" / ")[-1]
        line = next(ln for ln in text.splitlines()
                    if ln.startswith(label.replace("m1", "m_1").replace("m2", "m_2")
                                     .replace("b11", "b_{11}").replace("b21", "b_{21}"))
                    and all(c in ln for c in cells))
        assert line
    assert "7.022×10^{-5}" in text and "8.599×10^{-3}" in text
