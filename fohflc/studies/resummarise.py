"""Re-summarise a committed study folder from its records, without tuning or simulating.

Every study writes its tables (``report.md``, the CSVs, ...) as pure functions of the records it
keeps beside them (``study.json`` with its cells, a suite's ``runs/``, reproduce's
``results.json``, ...). `resummarise` rebuilds those tables from the records alone, through the
studies' own summary and report functions, so that a change to the code can be checked to
move no committed number: ``--check`` compares the rebuilt text with the committed files byte
for byte.

    python -m fohflc.studies.resummarise docs/results/robustness --check

Besides the files, some checks are of a record's own summary: a name ``FILE#KEY`` is the
``KEY`` of the JSON file ``FILE`` (dots go deeper: ``results.json#beyond_paper.summary``),
recomputed from the records under it and written as sorted, indented JSON.
"""

from __future__ import annotations

import argparse
import difflib
import importlib.util
import json
import os
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from types import SimpleNamespace
from typing import Any

#: The studies `detect` tells apart, and the files that mark each (beside ``study.json``'s
#: ``"study"`` field, which names the first three and the fair study).
STUDIES = ("deployment", "robustness", "tuner-suite", "reproduce", "rl-evaluate",
           "tuner-compare", "export", "fair")


def _load(path: Path) -> Any:
    return json.loads(path.read_text())


def _json_text(obj: Any) -> str:
    """Recomputed record data in one canonical form (the committed side is written the same)."""
    from fohflc_gym.provenance import json_safe

    return json.dumps(json_safe(obj), indent=1, sort_keys=True, allow_nan=False) + "\n"


def detect(folder: str | Path) -> str:
    """The study that wrote ``folder``: one of `STUDIES`.

    Parameters
    ----------
    folder
        a study's output folder

    Returns
    -------
    str
        ``study.json``'s ``"study"`` field where there is one, else the study whose records
        are there (``results.json``: reproduce; ``evaluation.json``: ``fohflc evaluate``;
        ``compare.json``: ``fohflc compare-tuners``; ``timing.json``: the export benchmark)

    Raises
    ------
    ValueError
        ``folder`` holds no records of a known study
    """
    f = Path(folder)
    if not f.is_dir():
        raise ValueError(f"folder {f}: not a directory")
    if (f / "study.json").is_file():
        study = _load(f / "study.json").get("study")
        if study in ("deployment", "robustness", "tuner-suite", "fair"):
            return str(study)
        raise ValueError(f"{f / 'study.json'}: unknown study {study!r}; one of deployment, "
                         "robustness, tuner-suite, fair")
    marks = {"results.json": "reproduce", "evaluation.json": "rl-evaluate",
             "compare.json": "tuner-compare", "timing.json": "export"}
    for name, study in marks.items():
        if (f / name).is_file():
            return study
    raise ValueError(f"folder {f}: no study.json, results.json, evaluation.json, compare.json "
                     "or timing.json: not a study folder")


# -- deployment (and its design-compare) --------------------------------------------------------

def _deployment_cells(st: dict) -> dict:
    """``study.json``'s cells keyed as `deployment.run` holds them: (entry, period)."""
    cells = {}
    for key, recs in st["cells"].items():
        kind, lab = key.rsplit("-", 1)
        cells[(kind, None if lab == "continuous" else recs[0]["config"]["period"])] = recs
    return cells


def _deployment(f: Path, design: bool = True) -> dict[str, str]:
    from fohflc.studies import deployment as dep

    st = _load(f / "study.json")
    cfg, learned = st["config"], st["learned"]
    cells = _deployment_cells(st)
    summary = dep.summarise(cells, learned, cfg)
    out = {"report.md": dep.report_markdown(cells, learned, summary, cfg),
           "cof.csv": dep.cof_csv(cells), "study.json#summary": _json_text(summary)}
    if design and (f / "design.json").is_file():
        out.update(_design_compare(f))
    return out


def _design_compare(f: Path) -> dict[str, str]:
    """``design.md`` of a robust deployment folder, against the nominal folder its
    ``design.json`` names (found relative to this folder, as it was to the robust one)."""
    from fohflc.studies import design_compare as dc

    rec = _load(f / "design.json")
    rd, nd = rec["config"]["robust"], rec["config"]["nominal"]
    robust = dc.load_study(f, "--robust")
    nominal = dc.load_study(f / os.path.relpath(nd, rd), "--nominal")
    dc.check_pair(robust, nominal)
    res = dc.compare(robust, nominal, rec["config"]["reps"])
    return {"design.md": dc.report_markdown(res, rd, nd),
            **{f"design.json#{k}": _json_text(v) for k, v in res.items()}}


# -- robustness ---------------------------------------------------------------------------------

def _robustness(f: Path) -> dict[str, str]:
    from fohflc.studies import robustness as rb

    st = _load(f / "study.json")
    cfg = st["config"]
    # the records as `robustness.run` holds them: a tuned cell's nominal row first, an
    # entry's runs with their seed (untuned ones have none) and rows per sweep
    cells = {k: [{"config": {"seed": c["seed"]}, "tune": c["tune"], "rows": [c["nominal"]]}
                 for c in recs] for k, recs in st["cells"].items()}
    runs = {e: [{"config": {} if r["seed"] is None else {"seed": r["seed"]},
                 "nominal": r["nominal"],
                 "sweeps": {s: {"rows": rows} for s, rows in r["sweeps"].items()}}
                for r in recs] for e, recs in st["rows"].items()}
    summary = {e: rb.summarise_entry(recs, cfg["sweeps"], cfg["reps"])
               for e, recs in runs.items()}
    text = rb.answer(summary, cfg)
    return {"report.md": rb.report_markdown(summary, cells, cfg, text),
            "cof.csv": rb.cof_csv(runs, cfg), "study.json#summary": _json_text(summary),
            "study.json#answer": _json_text(text)}


# -- fair deployment study ----------------------------------------------------------------------

def _fair_key(key: str) -> tuple[str, float | None]:
    """``"<kind>-<period label>"`` (kinds may hold dashes) -> (kind, period)."""
    kind, per = key.rsplit("-", 1)
    return kind, None if per == "continuous" else float(per)


def _fair(f: Path) -> dict[str, str]:
    import numpy as np

    from fohflc.studies import fair

    st = _load(f / "study.json")
    cfg = st["config"]
    # the records as `fair._run` holds them, keyed by (kind, period), in the run's order
    cells = {_fair_key(k): recs for k, recs in st["cells"].items()}
    chosen = {_fair_key(k): v for k, v in st["pipelines_chosen"].items()}
    screening = {tuple(k.rsplit("-", 1)): v for k, v in st["screening"].items()}
    summary = fair.summarise(cells, st["learned"], cfg, chosen)
    faces = fair.face_counts(cells)
    grid = np.geomspace(1.0, 1e5, 61)
    curves = {fair.period_label(p): {k: fair.front_curves(cells[(k, p)], grid, cfg["reps"])
                                     for k in cfg["kinds"]} for p in fair.study_periods(cfg)}
    ff = st["conditions"]["feedforward_activity"]
    return {"report.md": fair.report_markdown(summary, faces, screening, cfg, ff),
            "cells.csv": fair.cells_csv(cells), "study.json#summary": _json_text(summary),
            "study.json#faces": _json_text(faces), "study.json#fronts": _json_text(curves)}


# -- tuner suite --------------------------------------------------------------------------------

def _tuner_suite(f: Path) -> dict[str, str]:
    from fohflc.studies import tuner_suite as ts

    st = _load(f / "study.json")
    cfg = st["config"]
    results: dict[str, dict[str, list]] = {}
    for p in cfg["problems"]:
        results[p] = {}
        for t in cfg["tuners"]:
            results[p][t] = []
            for s in cfg["seeds"]:
                base = f / "runs" / p / f"{t}-seed{s}"
                results[p][t].append(ts._load_result(_load(base.with_suffix(".json")),
                                                     base.with_suffix(".npz")))
    sm = ts.summarise(results, cfg)
    runs_wall = sum(c.wall_time for c in sm["comparisons"].values())
    # this invocation's wall time is not a function of the runs: the recorded one
    report = ts.report_markdown(cfg, sm["tables"], sm["ladders"], sm["ranking"],
                                sm["comparisons"], sm["ecdf_marks"], st["wall_time_s"],
                                runs_wall)
    comparisons = {p: {k: v for k, v in c.to_dict().items() if k != "runs"}
                   for p, c in sm["comparisons"].items()}
    out = {"report.md": report, "ert.csv": ts.ert_csv(sm["tables"]),
            "study.json#targets": _json_text({p: v.tolist() for p, v in sm["ladders"].items()}),
            "study.json#ert": _json_text(sm["tables"]),
            "study.json#ert_ranking": _json_text(sm["ranking"]),
            "study.json#ecdf": _json_text(sm["ecdf_marks"]),
            "study.json#comparisons": _json_text(comparisons),
            "study.json#runs_wall_time_s": _json_text(round(runs_wall, 1))}
    if (f / "benchmark.json").is_file():
        from fohflc.studies import tuner_benchmark

        refs = _load(f / "benchmark.json")["config"]["references"]
        texts, _ = tuner_benchmark.texts_of(results, cfg, f, refs, ts.objective,
                                            sm["ranking"])
        out.update(texts)
    return out


# -- reproduce ----------------------------------------------------------------------------------

def _reproduce(f: Path) -> dict[str, str]:
    from fohflc import reproduce as rp

    res = _load(f / "results.json")
    idx = rp._index(res["evaluations"])
    out: dict[str, str] = {}
    all_rows, tables = [], {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, (title, scen) in rp.TABLES.items():
            rows = rp.table_rows(idx, scen)
            all_rows += rows
            tables[name] = rows
            out[f"{name}.md"] = rp.markdown_table(title, rows)
            rp.write_csv(Path(tmp) / f"{name}.csv", rows)
            out[f"{name}.csv"] = (Path(tmp) / f"{name}.csv").read_text()
        bp = res["beyond_paper"]
        ext_rows = rp.beyond_rows({**idx, **rp._index(bp["evaluations"])})
        ext_summary = rp.beyond_summary(ext_rows)
        out["beyond_paper.md"] = rp.beyond_markdown(ext_rows, ext_summary)
        rp.write_csv(Path(tmp) / "beyond_paper.csv", ext_rows)
        out["beyond_paper.csv"] = (Path(tmp) / "beyond_paper.csv").read_text()
    out["gains.md"] = rp.gains_table(res["tuned"]) + rp.gains_table_extended(bp["tuned"])
    summ = rp.summary(all_rows)
    again = {**res, "summary": summ, "tables": tables,
             "beyond_paper": {**bp, "summary": ext_summary, "rows": ext_rows}}
    out["report.md"] = rp.report(again)
    out.update({"results.json#summary": _json_text(summ),
                "results.json#tables": _json_text(tables),
                "results.json#beyond_paper.summary": _json_text(ext_summary),
                "results.json#beyond_paper.rows": _json_text(ext_rows)})
    return out


# -- fohflc evaluate ----------------------------------------------------------------------------

def _recorded_policy(p: dict) -> Any:
    """What `agents.rl.intervals` reads of a learned policy (kind, record, residual base),
    from its row in ``evaluation.json``; ``None`` for a classical controller."""
    meta = p.get("meta")
    if not isinstance(meta, dict) or "algo" not in meta:
        return None
    res = meta.get("residual") or None
    # as `agents.rl.policies.LearnedPolicy` names them: residual-<algo> on its base kind
    base = None if res is None else SimpleNamespace(kind=res["base"])
    kind = meta["algo"] if base is None else f"residual-{meta['algo']}"
    return SimpleNamespace(kind=kind, meta=meta, base=base)


def _rl_evaluate(f: Path) -> dict[str, str]:
    from agents.evaluation import Entry, comparison, write_comparison
    from agents.rl.intervals import intervals_markdown, seed_intervals

    rec = _load(f / "evaluation.json")
    names = rec["scenarios"]
    entries = [Entry(label=p["label"], policy=_recorded_policy(p), timing=p["timing"],
                     reference=p["reference"], description=p["description"], rows=p["rows"])
               for p in rec["policies"]]
    # a record of before the deployment conditions were recorded: ideal sensing
    if rec.get("deployment") is not None:
        raise ValueError(f"{f / 'evaluation.json'}: re-summarising a run with deployment "
                         "conditions is not supported yet")
    cmp = comparison(entries, names)
    iv = seed_intervals(entries, names)
    notes = [f"- `{u['label']}` ({u['kind']}) is not pooled with the other models of its kind "
             f"as a training seed: {u['reason']}; its column stands on its own."
             for u in iv["unpooled"]]
    with tempfile.TemporaryDirectory() as tmp:
        write_comparison(cmp, entries, Path(tmp), rec["control_dt"],
                         (["Models of one kind are pooled as seeds (intervals.md) only when "
                           "they share algorithm, hyperparameters and budget:", *notes]
                          if notes else []))
        out = {n: (Path(tmp) / n).read_text() for n in ("comparison.md", "comparison.csv")}
    if iv["groups"]:
        out["intervals.md"] = intervals_markdown(iv)
    out["evaluation.json#comparison"] = _json_text(cmp)
    out["evaluation.json#intervals"] = _json_text(iv if iv["groups"] else None)
    return out


# -- fohflc compare-tuners ----------------------------------------------------------------------

def _tuner_compare(f: Path) -> dict[str, str]:
    from tuners.compare import Comparison, report_texts

    rec = _load(f / "compare.json")

    class Recorded(Comparison):
        # compare.json keeps every run's result but not its history: the fixed-target view
        # (which needs the histories) is the recorded one
        def ecdf(self, n_targets: int = 31) -> dict:
            return rec["ecdf"]

    def run(r: dict) -> SimpleNamespace:
        return SimpleNamespace(fun=float(r["fun"]), nfev=int(r["nfev"]),
                               wall_time=float(r["wall_time_s"]),
                               eval_time=float(r["eval_time_s"]), n_nan=int(r["n_nan"]))

    results = {t: [run(r) for r in rs] for t, rs in rec["runs"].items()}
    cmp = Recorded(results=results, seeds=rec["seeds"], budget=rec["budget"],  # type: ignore[arg-type]
                   summary=rec["summary"],
                   p_values={(m["a"], m["b"]): m["p"] for m in rec["mann_whitney_u"]},
                   wall_time=rec["wall_time_s"])
    cfg = rec["config"]
    texts = report_texts(cmp, cfg, value_name="best COF",
                         title=f"{cfg['controller']} on {cfg['scenario']['name']}: "
                               f"{', '.join(results)}")
    # this folder's compare.md was committed as leaderboard.md (docs/results/tuners/README.md)
    md = "leaderboard.md" if (f / "leaderboard.md").is_file() else "compare.md"
    return {"leaderboard.json": texts["leaderboard"], md: texts["md"],
            "compare.csv": texts["csv"],
            "compare.json#pairwise": _json_text([{"a": a, "b": b, **v}
                                                 for (a, b), v in cmp.pairwise.items()]),
            "compare.json#friedman": _json_text(cmp.friedman),
            "compare.json#warnings": _json_text(cmp.warnings)}


# -- the export benchmark -----------------------------------------------------------------------

def _export(f: Path) -> dict[str, str]:
    # benchmarks/ is a folder of scripts beside the packages, not a package: loaded from the
    # source tree (a checkout), as `python benchmarks/export_timing.py` runs it
    path = Path(__file__).resolve().parents[2] / "benchmarks" / "export_timing.py"
    if not path.is_file():
        raise ValueError(f"folder {f}: its tables are written by benchmarks/export_timing.py, "
                         "which is not beside this installation (a source checkout has it)")
    spec = importlib.util.spec_from_file_location("_export_timing", path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    timing, floats = _load(f / "timing.json"), _load(f / "float_vs_double.json")
    return {"tables.md": mod.tables(timing["timing"], floats["runs"], timing["meta"])}


_BUILDERS: dict[str, Callable[[Path], dict[str, str]]] = {
    "deployment": _deployment, "robustness": _robustness, "tuner-suite": _tuner_suite,
    "reproduce": _reproduce, "rl-evaluate": _rl_evaluate, "tuner-compare": _tuner_compare,
    "export": _export, "fair": _fair}


def resummarise(folder: str | Path, design: bool = True) -> dict[str, str]:
    """The text outputs of the study in ``folder``, rebuilt from its records alone.

    Parameters
    ----------
    folder
        a study's output folder (`detect` says which study)
    design
        with a robust deployment folder's ``design.json``, rebuild its ``design.md`` too
        (`fohflc.studies.design_compare`; its bootstrap takes about a minute)

    Returns
    -------
    dict[str, str]
        file name (relative to ``folder``) -> its text as the study would write it now; a
        name ``FILE#KEY`` is the recomputed ``KEY`` of the JSON record ``FILE``, as
        `committed` writes the committed one

    Raises
    ------
    ValueError
        ``folder`` is no study folder, its records are incomplete, or they were made with a
        kind or tuner of the user's this process has not registered (``--kind-module``)
    """
    f = Path(folder)
    study = detect(f)
    if (f / "study.json").is_file():  # a kind of the user's: its module, or a refusal naming it
        from fohflc_gym.provenance import check_extensions

        check_extensions(_load(f / "study.json").get("provenance"), str(f / "study.json"),
                         resume=False)
    if study == "deployment":
        return _deployment(f, design)
    return _BUILDERS[study](f)


def committed(folder: str | Path, name: str) -> str | None:
    """The committed text of ``name`` (a file or a ``FILE#KEY``) in ``folder``; None if absent."""
    file, _, key = name.partition("#")
    path = Path(folder) / file
    if not path.is_file():
        return None
    if not key:
        return path.read_text()
    obj = _load(path)
    for part in key.split("."):
        if not isinstance(obj, dict) or part not in obj:
            return None
        obj = obj[part]
    return _json_text(obj)


def check(folder: str | Path, design: bool = True) -> dict[str, list[str]]:
    """Rebuilt (`resummarise`) against `committed`: file name -> its unified diff (an empty
    list: the same)."""
    out: dict[str, list[str]] = {}
    for name, text in resummarise(folder, design).items():
        old = committed(folder, name)
        if old == text:
            out[name] = []
        else:
            out[name] = list(difflib.unified_diff(
                (old or "").splitlines(keepends=True), text.splitlines(keepends=True),
                fromfile=f"{name} (committed)" if old is not None else "/dev/null",
                tofile=f"{name} (rebuilt)", n=1))
    return out


def main(argv: list[str] | None = None) -> int:
    """``python -m fohflc.studies.resummarise DIR [DIR ...] [--check] [--no-design]``: print
    the rebuilt files, or with ``--check`` per file "same" or a diff (exit status 1 if any
    differs, 2 if a folder cannot be re-summarised)."""
    p = argparse.ArgumentParser(prog="python -m fohflc.studies.resummarise",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("folders", nargs="+", metavar="DIR", help="study output folders")
    p.add_argument("--check", action="store_true",
                   help="compare with the committed files; exit 1 if any differs")
    p.add_argument("--no-design", action="store_true",
                   help="leave out a robust deployment folder's design.md (a minute of bootstrap)")
    p.add_argument("--lines", type=int, default=40,
                   help="diff lines shown per differing file (with --check)")
    from fohflc._options import add_kind_module, preload_kind_modules

    add_kind_module(p)
    try:  # a study of a kind of the user's: its kinds before the folders are read
        preload_kind_modules(list(sys.argv[1:] if argv is None else argv))
    except ValueError as exc:
        p.error(f"--kind-module: {exc}")
    args = p.parse_args(argv)
    status = 0
    for folder in args.folders:
        try:
            study = detect(folder)
            if not args.check:
                for name, text in resummarise(folder, not args.no_design).items():
                    print(f"==> {folder}/{name} ({study}) <==\n{text}")
                continue
            for name, diff in check(folder, not args.no_design).items():
                if not diff:
                    print(f"{folder}/{name}: same")
                    continue
                status = 1
                changed = sum(1 for d in diff if d[:1] in "+-" and d[:3] not in ("+++", "---"))
                print(f"{folder}/{name}: DIFFERENT ({changed} lines)")
                print("".join(diff[:args.lines]), end="")
                if len(diff) > args.lines:
                    print(f"... ({len(diff) - args.lines} more diff lines)")
        except ValueError as exc:
            print(f"{folder}: {exc}")
            status = 2
    return status


if __name__ == "__main__":
    raise SystemExit(main())
