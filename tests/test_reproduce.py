"""`fohflc reproduce --budget smoke` end to end, as a user runs it."""

import json
import shutil
import subprocess
import sys

import pytest

from fohflc_gym.paper_data import lookup
from fohflc_gym.scenarios import SCENARIOS

FOHFLC = shutil.which("fohflc") or f"{sys.executable} -m fohflc"


def run(*args):
    return subprocess.run(FOHFLC.split() + list(args), capture_output=True, text=True,
                          timeout=900)


@pytest.mark.slow
def test_reproduce_quick_end_to_end(tmp_path):
    out = tmp_path / "rep"
    p = run("reproduce", "--budget", "smoke", "--out", str(out))
    assert p.returncode == 0, p.stderr[-2000:]
    for name in ("report.md", "results.json", "gains.md", "fig2_payload.png",
                 "fig5_membership.png", "fig6_surfaces.png", "fig8_nominal.png",
                 "fig9_dist-both.png", "convergence.png", "gains_fohflc.json"):
        assert (out / name).stat().st_size > 0, name
    res = json.loads((out / "results.json").read_text())
    rows = [r for t in ("table4", "table5", "table6") for r in res["tables"][t]]
    assert {r["scenario"] for r in rows} == set(SCENARIOS)
    for t in ("table4", "table5", "table6"):
        md = (out / f"{t}.md").read_text()
        assert (out / f"{t}.csv").read_text().count("\n") == len(res["tables"][t]) + 1
        for r in res["tables"][t]:
            assert f"| {r['scenario']} | {r['controller']} | {r['iae1']:.3e} |" in md
            assert r["paper_iae1"] == lookup(r["scenario"], r["controller"].lower()).iae1
    # The report's summary is the one in results.json, recomputed from the rows.
    cells = {(r["scenario"], j): r[f"ranking{j}"] for r in rows for j in (1, 2)}
    assert res["summary"]["ranking_cells"] == sum(cells.values())
    report = (out / "report.md").read_text()
    assert f"holds in {res['summary']['ranking_cells']} of the 32" in report
    assert res["provenance"]["versions"]["numpy"] and res["config"]["budget"] == "smoke"
    # The paper's world is unlimited and says so; peak torques stand beside every IAE.
    cond = res["provenance"]["conditions"]
    assert cond["torque_limit"] == "inf" and cond["timing"] == "continuous"
    assert cond["gravity"] == "joint1" and cond["pi_form"] == "literal"
    assert res["provenance"]["cpu"]["model"] and "command" in res["provenance"]
    for r in rows:
        assert r["over_limit"] == (max(r["peak_torque1"], r["peak_torque2"]) > 20.0)
    assert "peak torque [N m]" in (out / "table4.md").read_text()
    # Beyond the paper: the baselines and the oracle in a table of their own, not in Tables 4-6.
    ext = res["beyond_paper"]
    assert {r["controller"] for r in ext["rows"]} == {
        "FOHFLC", "IOHFLC", "PID", "CTC", "PD+gravity", "CTC (oracle: exact model)"}
    assert len(ext["rows"]) == 6 * 16 and {r["controller"] for r in rows} == {
        "FOHFLC", "IOHFLC", "PID"}
    oracle = [r for r in ext["evaluations"] if r["controller"] == "ctc-oracle"]
    assert {r["model"] for r in oracle} == {"exact model (oracle)"}
    assert set(ext["tuned"]) == {"ctc", "pd-gravity"}
    bp = (out / "beyond_paper.md").read_text()
    assert "oracle: exact model" in bp and "Not part of the paper's Tables 4-6" in bp
    assert "beyond_paper.md" in report and (out / "gains_ctc.json").exists()
    assert "No torque limit" in (out / "report.md").read_text()
    # The tuned gains load back into `fohflc simulate`.
    p = run("simulate", "--controller", "pid", "--gains", str(out / "gains_pid.json"),
            "--out", str(tmp_path / "sim"))
    assert p.returncode == 0, p.stderr
    # A folder that holds a run is refused, resumed without redoing finished phases, or replaced.
    p = run("reproduce", "--budget", "smoke", "--out", str(out))
    assert p.returncode == 2 and "--overwrite" in p.stderr
    p = run("reproduce", "--budget", "smoke", "--out", str(out), "--resume")
    assert p.returncode == 0, p.stderr[-2000:]
    again = json.loads((out / "results.json").read_text())
    assert again["tuned"] == res["tuned"]
    p = run("reproduce", "--budget", "smoke", "--seed", "1", "--out", str(out), "--resume")
    assert p.returncode == 2 and "seed" in p.stderr
