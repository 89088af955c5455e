"""``fohflc study score``: newcomers judged against a deployment study's records, not re-tuned.

A tiny study is made once (tiny budget, two seeds, one sampled period, two short scenarios);
the scorecard then adds a committed kind's own gains (its rows must equal the cells' bit for
bit), the same gains exported to C and run by `agents.exported.CPolicy`, and a ``predict``
policy from a module file, and it refuses what it must before any work.
"""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from fohflc.cli import main

STUDY = ["study", "deployment", "--budget", "25", "--seeds", "2", "--periods", "1e-2",
         "--scenarios", "nominal", "dist-link2", "--duration", "0.05", "--reps", "200",
         "--kinds", "fohflc", "pid", "ctc", "--no-nmpc", "--no-rl", "--quiet"]


@pytest.fixture(scope="module")
def study(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("score") / "dep"
    assert main([*STUDY, "--out", str(out)]) == 0
    return out


def _digests(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def _gains_files(study: Path, kind: str, tmp: Path) -> list[Path]:
    """The gains of each seed's cell of ``kind`` at 10 ms, as ``fohflc tune`` writes them."""
    st = json.loads((study / "study.json").read_text())
    paths = []
    for rec in st["cells"][f"{kind}-0.01"]:
        p = tmp / f"{kind}-seed{rec['config']['seed']}.json"
        p.write_text(json.dumps({"kind": kind, "params": rec["tune"]["params"]}))
        paths.append(p)
    return paths


def test_a_committed_kind_from_its_gains_reproduces_its_rows_and_a_c_export_its_engine(
        study, tmp_path, capsys):
    from agents.exported import export_controller
    from fohflc.studies.deployment import evaluate_gains
    from fohflc_gym.export import find_compiler

    before = _digests(study)
    st = json.loads((study / "study.json").read_text())
    g0, g1 = _gains_files(study, "pid", tmp_path)
    cells = st["cells"]["pid-0.01"]
    adds = [f"pid={g0},{g1}"]
    mod = tmp_path / "my_policy.py"
    mod.write_text("from agents.gains import policy_from_gains\n\n"
                   f"policy = policy_from_gains('pid', {cells[0]['tune']['params']!r}, "
                   "control_dt=0.01)\n")
    adds.append(f"mine={mod}:policy")
    cc = find_compiler() is not None
    if cc:
        export_controller("pid", g0, control_dt=1e-2, out=tmp_path / "c", build=True)
        adds.append(f"c-pid={tmp_path / 'c'}")
    out = tmp_path / "score"
    assert main(["study", "score", "--study", str(study), "--add", *adds, "--out", str(out),
                 "--quiet"]) == 0
    rec = json.loads((out / "study.json").read_text())
    assert rec["study"] == "scorecard" and rec["reused"]["verified"]["cells"] == 12
    new = rec["newcomers"]["pid (new)"]  # the study's name, so labelled as new
    assert set(new) == {"continuous", "0.01"}
    for seed in (0, 1):  # bit for bit: the i-th gains file is seed i, noise 1000 + i
        assert new["0.01"][seed]["rows"] == cells[seed]["rows"]
    # one policy (a module's, the C export of seed 0's gains) under every seed's noise
    x0 = np.array(cells[0]["tune"]["x"])
    for name in ["mine", *(["c-pid"] if cc else [])]:
        got = rec["newcomers"][name]
        assert set(got) == {"0.01"}
        assert got["0.01"][0]["rows"] == cells[0]["rows"]
        assert got["0.01"][1]["rows"] == evaluate_gains("pid", x0, 1e-2, 1001, st["config"],
                                                         st["config"]["scenarios"])
    s = rec["summary"]
    assert {"pid (new)", "mine"} <= set(s["0.01"]["controllers"])
    assert "pid (new)" in s["continuous"]["controllers"] and "mine" not in s["continuous"][
        "controllers"]
    # the reused entries' numbers are the study's
    assert s["0.01"]["controllers"]["pid"] == st["summary"]["0.01"]["controllers"]["pid"]
    md = (out / "report.md").read_text()
    assert md.startswith("# Scorecard against") and "# Deployment study" in md
    assert "| 0.01 | pid (new) |" in md and "### pid (new) (newcomer" in md
    assert "pid (new) IAE1" in md and "| mine |" in md
    csv = (out / "cof.csv").read_text().splitlines()
    # header, 12 cells x 2 scenarios, then pid (new) at 2 periods and the others at 10 ms
    assert len(csv) == 1 + 12 * 2 + 2 * 2 * 2 + 2 * 2 + (2 * 2 if cc else 0)
    assert (out / "cof_vs_period.png").stat().st_size > 10_000
    assert _digests(study) == before  # the reused folder is only read
    # a second run refuses to replace the scorecard
    capsys.readouterr()
    assert main(["study", "score", "--study", str(study), "--add", f"pid={g0}", "--out",
                 str(out), "--quiet"]) == 2
    assert "--overwrite" in capsys.readouterr().err


def test_refusals_before_any_work(study, tmp_path, capsys):
    g0, _ = _gains_files(study, "pid", tmp_path)

    def refused(*argv, match):
        capsys.readouterr()
        assert main(["study", "score", *argv, "--quiet"]) == 2
        err = capsys.readouterr().err
        assert match in err, err

    out = str(tmp_path / "out")
    refused("--study", str(study), "--add", f"pid={g0}", "--out", str(study), match="never "
            "writes into the study")
    refused("--study", str(study), "--add", f"pid={g0}", "--out", str(study / "x"),
            match="inside it")
    other = tmp_path / "other"
    other.mkdir()
    refused("--study", str(other), "--add", f"pid={g0}", "--out", out, match="no study.json")
    (other / "study.json").write_text(json.dumps({"study": "robustness", "cells": {}}))
    refused("--study", str(other), "--add", f"pid={g0}", "--out", out,
            match="not a deployment study")
    refused("--study", str(study), "--add", "pid", "--out", out, match="NAME=WHAT")
    refused("--study", str(study), "--add", f"ctc={g0}", "--out", out, match="not ctc")
    assert not (tmp_path / "out").exists()
    # an edited reused cell: its first row by the re-evaluation, another row by cof.csv
    edited = tmp_path / "edited"
    shutil.copytree(study, edited)
    st = json.loads((study / "study.json").read_text())
    st["cells"]["pid-0.01"][1]["rows"][0]["cof"] *= 0.5
    (edited / "study.json").write_text(json.dumps(st))
    refused("--study", str(edited), "--add", f"pid={g0}", "--out", out,
            match="cell pid-0.01 seed 1 does not match a re-evaluation")
    st = json.loads((study / "study.json").read_text())
    st["cells"]["fohflc-0.01"][0]["rows"][1]["cof"] *= 0.5
    (edited / "study.json").write_text(json.dumps(st))
    refused("--study", str(edited), "--add", f"pid={g0}", "--out", out,
            match="cof.csv does not match")
    assert not (tmp_path / "out" / "report.md").exists()


@pytest.mark.slow
def test_the_committed_paper_industrial_folder_scores_its_own_pid_gains_bit_for_bit(tmp_path):
    """End to end on the committed study (about 25 s here): its 100 tuned cells re-checked,
    seed 0's PID gains at 10 ms as a newcomer give that cell's 16 rows exactly."""
    folder = Path(__file__).resolve().parents[1] / "docs/results/deployment/paper-industrial"
    st = json.loads((folder / "study.json").read_text())
    rec = st["cells"]["pid-0.01"][0]
    g = tmp_path / "pid0.json"
    g.write_text(json.dumps({"kind": "pid", "params": rec["tune"]["params"]}))
    out = tmp_path / "score"
    assert main(["study", "score", "--study", str(folder), "--add", f"pid={g}", "--out",
                 str(out), "--quiet"]) == 0
    sc = json.loads((out / "study.json").read_text())
    assert sc["reused"]["verified"] == {"cells": 100, "cof_csv": True}
    assert sc["newcomers"]["pid (new)"]["0.01"][0]["rows"] == rec["rows"]
    assert sc["summary"]["0.01"]["controllers"]["fohflc"] == \
        st["summary"]["0.01"]["controllers"]["fohflc"]
