"""Every committed study folder under docs/results, re-summarised from its records alone
(`fohflc.studies.resummarise`: no tuning, no simulation), gives its committed tables byte for
byte: a change to the studies' code that moves a committed number fails here.

A file the code of today does not rebuild as committed is listed in `DIFFERENT` with the
reason, as a strict xfail (it fails the day it is rebuilt the same, so the list stays true).
Not covered (no summary of records to rebuild): the plots (PNG), the records themselves
(``study.json``'s cells, wall times and provenance, ``compare.json``'s runs, reproduce's
``results.json`` rows and ``gains_*.json``), ``deployment/gains/`` (gains files of ``fohflc
tune``), ``rl/industrial/`` (training runs), the READMEs and the top-level JSON files of
docs/results (``assumptions.json``, ``fidelity.json``: simulations).
"""

from __future__ import annotations

import functools
import json
from pathlib import Path

import pytest

from fohflc.studies.resummarise import committed, detect, resummarise

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results"

_DEPLOYMENT = ("report.md", "cof.csv", "study.json#summary")
_ROBUSTNESS = ("report.md", "cof.csv", "study.json#summary", "study.json#answer")
_SUITE = ("report.md", "ert.csv", "study.json#targets", "study.json#ert",
          "study.json#ert_ranking", "study.json#ecdf", "study.json#comparisons",
          "study.json#runs_wall_time_s", "benchmark.md", "benchmark.json")
_DESIGN = ("design.md", "design.json#judged_scenarios", "design.json#design_scenarios",
           "design.json#objective", "design.json#reps", "design.json#periods")

#: folder (relative to docs/results) -> (study, the files rebuilt from its records)
FOLDERS: dict[str, tuple[str, tuple[str, ...]]] = {
    **{f: ("deployment", _DEPLOYMENT) for f in (
        "deployment", "deployment/hobby", "deployment/ideal", "deployment/paper-industrial",
        "deployment/paper-industrial-robust-1e-3", "deployment/quick5-hobby",
        "deployment/quick5-ideal", "deployment/quick5-industrial")},
    "deployment/fair": ("fair", ("report.md", "cells.csv", "study.json#summary",
                                 "study.json#faces", "study.json#fronts")),
    "robustness": ("robustness", _ROBUSTNESS),
    "robustness/sampled-0.01": ("robustness", _ROBUSTNESS),
    **{f"robustness/fair/{p}": ("robustness", _ROBUSTNESS)
       for p in ("continuous", "1e-4", "1e-3", "1e-2")},
    "tuners/suite": ("tuner-suite", _SUITE),
    "tuners/suite-paper": ("tuner-suite", _SUITE),
    "reproduce": ("reproduce", (
        *(f"table{i}.{e}" for i in (4, 5, 6) for e in ("md", "csv")), "beyond_paper.md",
        "beyond_paper.csv", "gains.md", "report.md", "results.json#summary",
        "results.json#tables", "results.json#beyond_paper.summary",
        "results.json#beyond_paper.rows")),
    "rl": ("rl-evaluate", ("comparison.md", "comparison.csv", "intervals.md",
                           "evaluation.json#comparison", "evaluation.json#intervals")),
    "tuners": ("tuner-compare", ("leaderboard.json", "leaderboard.md", "compare.csv",
                                 "compare.json#pairwise", "compare.json#friedman",
                                 "compare.json#warnings")),
    "export": ("export", ("tables.md",)),
}
#: The robust deployment folder's design-compare (a minute of bootstrap: marked slow).
DESIGN_FOLDER = "deployment/paper-industrial-robust-1e-3"

_CONDITIONING_NOTE = (
    "the note under 'COF per period' was reworded after this run was committed (it now says "
    "which conditioning the run measured: 'the learned policies' is not measured; NMPC's is "
    "not measured'); every number is the same")
_PD_LABEL = ("the label of pd-gravity became 'PD+gravity' (fohflc/_labels.py) after this "
             "folder was committed as 'PD + gravity'; with the old label the file is the same "
             "(test_robustness_same_but_the_label)")
_RL_POOLING = (
    "the seed pooling of agents.rl.intervals came after this folder: it no longer pools ppo s0 "
    "with ppo s1/s2, because ppo s0's record names its budget 'timesteps' (4,000,000), not "
    "'timesteps_requested', and seed_signature falls back to the YAML's n_timesteps (400,000)")
_RL_INTERVALS = (_RL_POOLING + "; and intervals.md now warns under each 3-seed group that its "
                 "per-scenario intervals cannot tell much (the record gains the keys "
                 "per_scenario_interval_supported and unpooled). With ppo s0's 'timesteps' read "
                 "as its budget, comparison.md is the same and these differ by those additions "
                 "only: every number is the committed one")
_SUITE_TARGETS = (
    "the targets are np.geomspace of the runs' values, and np.log10 differs in the last bit "
    "between numpy's kernels: committed on an x86-64-v3 CPU (the values libm's log10 gives), "
    "rebuilt on one with AVX-512, numpy 2.4.6 on both; three pid-nominal targets and two "
    "ECDF targets move by 1 ulp (report.md, the ERT values, ranking and ECDF are the same)")

#: (folder, file) -> why today's code does not rebuild it as committed
DIFFERENT: dict[tuple[str, str], str] = {
    ("deployment", "report.md"): _CONDITIONING_NOTE,
    ("deployment/hobby", "report.md"): _CONDITIONING_NOTE,
    ("deployment/ideal", "report.md"): _CONDITIONING_NOTE,
    **{(f, n): _PD_LABEL for f in ("robustness", "robustness/sampled-0.01")
       for n in ("report.md", "cof.csv", "study.json#answer")},
    ("rl", "comparison.md"): _RL_POOLING + " (so comparison.md gains a note saying so)",
    ("rl", "intervals.md"): _RL_INTERVALS,
    ("rl", "evaluation.json#intervals"): _RL_INTERVALS,
}
#: (folder, file) -> why it differs on some machines only: xfail where the condition holds
MACHINE_DEPENDENT = {("tuners/suite", n): _SUITE_TARGETS
                     for n in ("ert.csv", "study.json#targets", "study.json#ert",
                               "study.json#comparisons")}


def _other_kernels(folder: str) -> bool:
    """True if this machine's numpy SIMD level is not the one ``folder`` was made with."""
    from tuners._portable import numpy_simd_level

    rec = json.loads((RESULTS / folder / "study.json").read_text())
    return numpy_simd_level() != rec["provenance"]["cpu"].get("numpy_simd")


@functools.cache
def rebuilt(folder: str) -> dict[str, str]:
    return resummarise(RESULTS / folder, design=False)


def _cases() -> list:
    cases = []
    for folder, (_, names) in FOLDERS.items():
        for name in names:
            marks = []
            if (folder, name) in DIFFERENT:
                marks.append(pytest.mark.xfail(strict=True, reason=DIFFERENT[folder, name]))
            elif (folder, name) in MACHINE_DEPENDENT:
                marks.append(pytest.mark.xfail(_other_kernels(folder), strict=True,
                                               reason=MACHINE_DEPENDENT[folder, name]))
            cases.append(pytest.param(folder, name, marks=marks, id=f"{folder}:{name}"))
    return cases


def test_every_study_folder_is_listed():
    """Each folder under docs/results with a study's records is in `FOLDERS` (a new committed
    study cannot slip past the check), as the study `detect` names."""
    found = set()
    for marker in ("study.json", "results.json", "evaluation.json", "compare.json",
                   "timing.json"):
        found |= {str(p.parent.relative_to(RESULTS)) for p in RESULTS.rglob(marker)}
    assert found == set(FOLDERS)
    for folder, (study, _) in FOLDERS.items():
        assert detect(RESULTS / folder) == study, folder


@pytest.mark.parametrize("folder", list(FOLDERS))
def test_rebuilt_files_are_the_listed_ones(folder):
    assert tuple(rebuilt(folder)) == FOLDERS[folder][1]


@pytest.mark.parametrize(("folder", "name"), _cases())
def test_committed_file_is_rebuilt_byte_for_byte(folder, name):
    old = committed(RESULTS / folder, name)
    assert old is not None, f"{folder}/{name} is not committed"
    assert rebuilt(folder)[name] == old


@pytest.mark.parametrize("folder", ["robustness", "robustness/sampled-0.01"])
def test_robustness_same_but_the_label(folder):
    """The robustness folders' only difference is pd-gravity's label: its numbers are the
    committed ones."""
    for name in _ROBUSTNESS:
        text = rebuilt(folder)[name]
        assert text.replace("PD+gravity", "PD + gravity") == committed(RESULTS / folder, name)


@pytest.mark.slow
def test_design_compare_rebuilt_byte_for_byte():
    """The robust deployment folder's design.md and design.json's numbers (10,000 bootstrap
    replicates against the nominal folder: about a minute)."""
    out = resummarise(RESULTS / DESIGN_FOLDER, design=True)
    assert tuple(n for n in out if n.startswith("design")) == _DESIGN
    for name in _DESIGN:
        assert out[name] == committed(RESULTS / DESIGN_FOLDER, name), name


def test_a_changed_number_is_caught(tmp_path):
    """The check can fail: a committed table whose number was edited differs from its
    rebuild, and the CLI says so with exit status 1."""
    import shutil

    from fohflc.studies.resummarise import check, main

    shutil.copytree(RESULTS / "reproduce", tmp_path / "reproduce",
                    ignore=shutil.ignore_patterns("*.png", "tuning"))
    f = tmp_path / "reproduce"
    table = (f / "table4.md").read_text()
    row = next(line for line in table.splitlines() if "| FOHFLC |" in line)
    iae1 = row.split("|")[3]  # FOHFLC's nominal IAE1, ours
    (f / "table4.md").write_text(table.replace(row, row.replace(iae1, " 9.999e-06 ", 1)))
    diffs = check(f)
    assert diffs["table4.md"] and not diffs["table5.md"]
    assert main([str(f), "--check"]) == 1
    (f / "table4.md").write_text(table)
    assert main([str(f), "--check"]) == 0


def test_not_a_study_folder(tmp_path):
    with pytest.raises(ValueError, match="not a study folder"):
        detect(tmp_path)
    (tmp_path / "study.json").write_text(json.dumps({"study": "pareto"}))
    with pytest.raises(ValueError, match="unknown study 'pareto'"):
        resummarise(tmp_path)


def test_a_changed_benchmark_number_is_caught(tmp_path):
    """The benchmark report is checked too: an edited gap in suite-paper/benchmark.md differs
    from its rebuild (the reference folders beside it are read through their relative paths)."""
    import shutil

    from fohflc.studies.resummarise import check

    for name in ("suite", "suite-paper", "reference"):
        shutil.copytree(RESULTS / "tuners" / name, tmp_path / name,
                        ignore=shutil.ignore_patterns("*.png", "tuning"))
    f = tmp_path / "suite-paper"
    md = (f / "benchmark.md").read_text()
    row = next(line for line in md.splitlines() if line.startswith("| random | ")
               and "(" in line and "%" in line)
    (f / "benchmark.md").write_text(md.replace(row, row.replace("| random |", "| random  |")))
    diffs = check(f)
    assert diffs["benchmark.md"] and not diffs["benchmark.json"] and not diffs["report.md"]
