"""The scorecard: your controller judged against a committed deployment study, not re-tuned.

``fohflc study score --study DIR --add ENTRY... --out OUT`` reads the deployment study in
``DIR`` (its ``study.json``), checks its tuned cells (every cell's first row is evaluated again
from its gains and must match bit for bit, and ``cof.csv`` rebuilt from the records must equal
the folder's byte for byte), evaluates only the newcomers under the study's exact conditions
(its profile at each period a newcomer acts at, the evaluation noise seed
``EVAL_NOISE_OFFSET + seed``, its scenarios and duration) and writes into ``OUT`` the study's
report with the newcomers in every table and in the plot. ``DIR`` is never written.

    fohflc study score --study docs/results/deployment/paper-industrial \\
        --add my-pid=runs/my-pid/gains.json --out runs/score-my-pid

An ``ENTRY`` is ``NAME=WHAT`` (a ``NAME`` the study already uses is labelled ``NAME (new)``):

- ``NAME=gains.json[,gains.json...]``: a registered kind's gains files (``fohflc tune``'s; the
  kind is the file's, ``--kind-module`` registers yours), evaluated from its gains without a
  tune at every period of the study (the continuous reference included), the i-th file as
  seed i (evaluation noise ``EVAL_NOISE_OFFSET + i``);
- ``NAME=GLOB.zip``: SB3 model zips with a fohflc-gym record, loaded without unpickling, one
  per training seed, as ``--learned-models`` adds them; at the period they act at;
- ``NAME=MODULE:ATTR`` or ``NAME=FILE.py:ATTR``: a policy with SB3's ``predict`` and a
  ``control_dt`` (or a class or factory that makes one with no arguments) from your module:
  the module is imported and runs, so name only your own code;
- ``NAME=EXPORT_DIR``: an exported C folder (``fohflc export``), run by
  `agents.exported.CPolicy` (verified, then compiled) at its period.

A policy (zip glob of one file excepted) that is one object is evaluated under every seed's
evaluation noise, as the study does with the shipped learned policies. Newcomers compete for
the winner of each period beside the tuned kinds and NMPC; their conditioning is not measured.
"""

from __future__ import annotations

import argparse
import glob
import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

#: What the scorecard writes into ``--out``.
WRITES = ("into --out: study.json (the reused study's records, the newcomers' and their "
          "provenance), report.md, cof.csv, cof_vs_period.png; refuses to replace them without "
          "--overwrite, and never writes into --study")
OUT_FILES = ("study.json", "report.md", "cof.csv", "cof_vs_period.png")
FORMS = ("gains", "zip", "module", "export")


@dataclass
class Newcomer:
    """One ``--add`` entry, checked and loaded (`parse_entry`).

    Parameters
    ----------
    name : str
        Its label in the tables.
    form : str
        One of `FORMS`.
    sources : list of str
        What it was loaded from, as records hold it (gains files, zips, the module spec or
        the export folder).
    periods : list of float or None
        The study's periods it is evaluated at (None: continuous time).
    seeds : list of int
        Its seeds: evaluation noise ``EVAL_NOISE_OFFSET + seed``.
    kind : str or None
        A gains entry's controller kind.
    objects : list
        One gains vector (``gains``) or policy per seed, or one policy for all seeds.
    sha256 : list of str or None
        The SHA-256 of each source file (None for a module).
    params : list of dict
        A gains entry's parameters, per file.
    options : list
        A gains entry's operator options, per file.
    """

    name: str
    form: str
    sources: list[str]
    periods: list[float | None]
    seeds: list[int]
    kind: str | None = None
    objects: list = field(default_factory=list)
    sha256: list[str | None] = field(default_factory=list)
    params: list[dict] = field(default_factory=list)
    options: list = field(default_factory=list)


def study_entries(st: dict) -> set[str]:
    """Every entry name the study ``st`` (its ``study.json``) reports."""
    names = {n for e in st.get("summary", {}).values() for n in e.get("controllers", {})}
    return names | set(st.get("learned", {})) | {key.rsplit("-", 1)[0] for key in st["cells"]}


def load_study(folder: str | Path) -> dict:
    """The deployment study of ``folder`` (its ``study.json``).

    Parameters
    ----------
    folder : str or Path
        A deployment study's output folder.

    Returns
    -------
    dict
        The study's record.

    Raises
    ------
    ValueError
        No such folder, no ``study.json``, not a deployment study's, or one made with a kind of
        the user's this process has not registered (``--kind-module``) or has changed.
    """
    f = Path(folder)
    path = f / "study.json"
    if not path.is_file():
        raise ValueError(f"--study {folder}: no study.json there; a deployment study's folder "
                         "(fohflc study deployment --out DIR) is needed")
    try:
        st = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"--study {path}: not JSON ({exc})") from None
    if not isinstance(st, dict) or st.get("study") != "deployment" or "cells" not in st:
        what = st.get("study") if isinstance(st, dict) else None
        raise ValueError(f"--study {folder}: study.json is {what!r}'s, not a deployment "
                         "study's (the scorecard reuses `fohflc study deployment` folders)")
    from fohflc_gym.provenance import check_extensions

    # a study of a kind of the user's: its module again (unchanged), or a refusal naming it
    check_extensions(st.get("provenance"), f"--study {path}", resume=False)
    return st


def study_cells(st: dict) -> dict:
    """``study.json``'s cells keyed as `fohflc.studies.deployment` holds them: (entry, period)."""
    cells = {}
    for key, recs in st["cells"].items():
        kind, lab = key.rsplit("-", 1)
        cells[(kind, None if lab == "continuous" else recs[0]["config"]["period"])] = recs
    return cells


def _same(a: Any, b: Any) -> bool:
    """Bit for bit: both records as the same JSON text (floats by their shortest repr)."""
    from fohflc_gym.provenance import json_safe

    return json.dumps(json_safe(a), sort_keys=True) == json.dumps(json_safe(b), sort_keys=True)


def verify_study(folder: Path, st: dict, progress=None) -> dict:
    """Check the reused study before its numbers are trusted.

    Every tuned cell's first row is evaluated again from the cell's gains under its noise
    (as `fohflc.studies.deployment.run_cell` checks a saved cell) and must equal the record
    bit for bit; ``cof.csv``, rebuilt from the records, must equal the folder's byte for byte.

    Parameters
    ----------
    folder : Path
        The study's folder.
    st : dict
        Its ``study.json``.
    progress : callable, optional
        Called once per re-evaluated cell.

    Returns
    -------
    dict
        ``cells`` (re-evaluated records) and ``cof_csv`` (whether the folder has one, checked).

    Raises
    ------
    ValueError
        A cell does not match its re-evaluation, or ``cof.csv`` differs from the records.
    """
    from fohflc.studies.deployment import EVAL_NOISE_OFFSET, cof_csv, evaluate_gains

    cfg = st["config"]
    n = 0
    for key, recs in st["cells"].items():
        for rec in recs:
            if "tune" not in rec:  # NMPC: solve times of another machine, not re-run
                continue
            c = rec["config"]
            row = rec["rows"][0]
            again = evaluate_gains(c["controller"], np.array(rec["tune"]["x"]), c["period"],
                                   EVAL_NOISE_OFFSET + c["seed"], cfg, [row["scenario"]])[0]
            if not _same(again, row):
                raise ValueError(f"--study {folder}: cell {key} seed {c['seed']} does not match "
                                 f"a re-evaluation of its gains (COF {again['cof']!r} against "
                                 f"{row['cof']!r}): it was edited, or the engine changed")
            n += 1
            if progress is not None:
                progress()
    csv = folder / "cof.csv"
    if csv.is_file() and csv.read_text() != cof_csv(study_cells(st)):
        raise ValueError(f"--study {folder}: cof.csv does not match the rows of study.json: "
                         "one of them was edited")
    return {"cells": n, "cof_csv": csv.is_file()}


def _period_of(pol, what: str, periods: list[float]) -> float:
    """The study's period equal to the policy's ``control_dt``, else ValueError."""
    own = getattr(pol, "control_dt", None)
    if not isinstance(own, (int, float)) or not own > 0:
        raise ValueError(f"--add {what}: the policy records no control_dt (its period [s])")
    for p in periods:
        if abs(p - own) <= 1e-9 * p:
            return p
    raise ValueError(f"--add {what}: it acts at {own:g} s; the study's periods are "
                     f"{[f'{p:g}' for p in periods]} s")


def parse_entry(spec: str, st: dict, taken: set[str]) -> Newcomer:
    """One ``--add NAME=WHAT``, checked and loaded before any work.

    Parameters
    ----------
    spec : str
        The entry (the forms of the module docstring).
    st : dict
        The reused study's ``study.json``.
    taken : set of str
        Names in use (the study's entries, the newcomers before this one).

    Returns
    -------
    Newcomer
        The entry.

    Raises
    ------
    ValueError
        A malformed entry, a missing or bad file, a wrong kind, or a period not the study's.
    """
    from agents.gains import read_gains, read_options
    from agents.rl.record import file_digest
    from fohflc.studies.deployment import study_periods
    from fohflc_gym.control import get_kind
    from fohflc_gym.provenance import display_path

    cfg = st["config"]
    name, sep, what = str(spec).partition("=")
    name, what = name.strip(), what.strip()
    if not sep or not name or not what:
        raise ValueError(f"--add takes NAME=WHAT (gains.json, GLOB.zip, MODULE:ATTR or an "
                         f"export folder), got {spec!r}")
    label = f"{name} (new)" if name in taken else name
    if label in taken:
        raise ValueError(f"--add {spec}: the name {name!r} is taken twice; names in use: "
                         f"{sorted(taken)}")
    seeds = list(cfg["seeds"])
    sampled = list(cfg["periods"])
    parts = [s.strip() for s in what.split(",")]
    if all(p.endswith(".json") for p in parts):
        nc = Newcomer(label, "gains", [display_path(p) for p in parts],
                      study_periods(cfg), list(range(len(parts))))
        for p in parts:
            kind, params = read_gains(p)
            if nc.kind is None:
                nc.kind = kind
            if kind != nc.kind or (name in get_kinds() and name != kind):
                raise ValueError(f"--add {spec}: {p} holds {kind} gains, not "
                                 f"{nc.kind if kind != nc.kind else name}")
            names = get_kind(kind).layout.names
            missing = set(names) - set(params)
            if missing:
                raise ValueError(f"--add {spec}: {p} lacks {sorted(missing)}")
            x = np.array([params[n] for n in names], dtype=np.float64)
            nc.objects.append(x)
            nc.params.append({n: params[n] for n in names})
            nc.options.append(read_options(p))
            nc.sha256.append(file_digest(p))
        return nc
    if what.endswith(".zip"):
        from agents.rl.policies import load_learned

        paths = sorted(p for p in glob.glob(what) if p.endswith(".zip"))
        if not paths:
            raise ValueError(f"--add {spec}: no .zip file matches {what!r}")
        pols = [load_learned(p) for p in paths]  # a record's zip: nothing unpickled
        period = _period_of(pols[0], spec, sampled)
        for p, pol in zip(paths, pols, strict=True):
            if _period_of(pol, f"{spec} ({p})", sampled) != period:
                raise ValueError(f"--add {spec}: the zips act at different periods")
        return Newcomer(label, "zip", [display_path(p) for p in paths], [period],
                        list(range(len(paths))), objects=pols,
                        sha256=[file_digest(p) for p in paths])
    if Path(what).is_dir():
        from agents.exported import CPolicy

        cpol = CPolicy(what)  # verified against its SHA-256s, then built
        period = _period_of(cpol, spec, sampled)
        return Newcomer(label, "export", [display_path(what)], [period], seeds, objects=[cpol],
                        sha256=[file_digest(Path(what) / "export.json")])
    if ":" in what.split("/")[-1]:
        mpol = load_policy(what)
        period = _period_of(mpol, spec, sampled)
        from tuners.registry import display_spec

        return Newcomer(label, "module", [display_spec(what)], [period], seeds, objects=[mpol],
                        sha256=[None])
    raise ValueError(f"--add {spec}: {what!r} is none of gains.json[,gains.json...], GLOB.zip, "
                     "MODULE:ATTR / FILE.py:ATTR, or an existing export folder")


def get_kinds() -> dict:
    """The registered controller kinds (`fohflc_gym.control.KINDS`)."""
    from fohflc_gym.control import KINDS

    return KINDS


def load_policy(spec: str):
    """The ``predict`` policy ``ATTR`` of ``MODULE:ATTR`` or ``FILE.py:ATTR`` (a class or a
    factory is called with no arguments). The module is imported: its code runs.

    Parameters
    ----------
    spec : str
        ``MODULE:ATTR`` or ``FILE.py:ATTR``.

    Returns
    -------
    object
        The policy (it has ``predict``).

    Raises
    ------
    ValueError
        The module does not import, has no ``ATTR``, or ``ATTR`` makes no ``predict`` policy.
    """
    import importlib
    import importlib.util
    import sys

    target, _, attr = spec.rpartition(":")
    if not target or not attr:
        raise ValueError(f"--add: a policy from a module is MODULE:ATTR or FILE.py:ATTR, got "
                         f"{spec!r}")
    try:
        if target.endswith(".py") or "/" in target:
            path = Path(target)
            if not path.is_file():
                raise ValueError(f"--add: policy module file {target!r} does not exist")
            mname = f"_score_policy_{path.stem}"
            s = importlib.util.spec_from_file_location(mname, path)
            if s is None or s.loader is None:
                raise ValueError(f"--add: policy module file {target!r} cannot be imported")
            module = importlib.util.module_from_spec(s)
            sys.modules[mname] = module
            s.loader.exec_module(module)
        else:
            module = importlib.import_module(target)
    except ValueError:
        raise
    except Exception as exc:
        raise ValueError(f"--add: policy module {target!r} failed to import: "
                         f"{type(exc).__name__}: {exc}") from exc
    obj = getattr(module, attr, None)
    if obj is None:
        raise ValueError(f"--add: policy module {target!r} has no attribute {attr!r}")
    if not hasattr(obj, "predict") and callable(obj):
        obj = obj()
    if not callable(getattr(obj, "predict", None)) or isinstance(obj, type):
        raise ValueError(f"--add {spec}: {attr!r} is no policy with SB3's predict "
                         f"(a {type(obj).__name__})")
    return obj


def score_newcomer(nc: Newcomer, cfg: dict, progress=None) -> dict:
    """Evaluate one newcomer under the study's conditions: period -> one record per seed.

    Parameters
    ----------
    nc : Newcomer
        The entry (`parse_entry`).
    cfg : dict
        The reused study's configuration.
    progress : callable, optional
        Called once per record.

    Returns
    -------
    dict
        Period (None: continuous) -> records ``{"config", "rows"}`` (a gains entry's with
        ``"gains"``), in seed order.
    """
    from fohflc.studies.deployment import (
        EVAL_NOISE_OFFSET,
        deployment_for,
        evaluate_gains,
        period_label,
    )
    from fohflc.studies.toolkit import study_scenario
    from fohflc_gym.control.options import DEFAULT_OPTIONS
    from fohflc_gym.evaluate import evaluate
    from fohflc_gym.validation import DEFAULT_TORQUE_LIMIT

    out: dict = {}
    for p in nc.periods:
        recs = []
        for i, s in enumerate(nc.seeds):
            noise = EVAL_NOISE_OFFSET + s
            dep = None if p is None else deployment_for(cfg["profile"], p, noise)
            config = {"entry": nc.name, "form": nc.form, "period": p, "seed": s,
                      "noise_seed": None if p is None else noise,
                      "profile": None if p is None else cfg["profile"],
                      "deployment": None if dep is None else dep.to_dict(),
                      "duration": cfg["duration"], "scenarios": cfg["scenarios"],
                      "source": nc.sources[min(i, len(nc.sources) - 1)]}
            if nc.form == "gains":
                opts = nc.options[i]
                rows = evaluate_gains(str(nc.kind), nc.objects[i], p, noise, cfg, cfg["scenarios"],
                                      options=None if opts == DEFAULT_OPTIONS else opts)
                rec = {"config": {**config, "controller": nc.kind}, "rows": rows,
                       "gains": {"params": nc.params[i], "x": nc.objects[i].tolist(),
                                 "options": opts.to_dict()}}
            else:
                pol = nc.objects[i] if len(nc.objects) > 1 else nc.objects[0]
                rows = [evaluate(pol, study_scenario(n, cfg["duration"]), timing="sampled",
                                 control_dt=p, torque_limit=DEFAULT_TORQUE_LIMIT,
                                 deployment=dep).row(n) for n in cfg["scenarios"]]
                rec = {"config": config, "rows": rows}
            recs.append(rec)
            if progress is not None:
                progress(f"{nc.name} {period_label(p)} seed {s}")
        out[p] = recs
    return out


def check_out(out: Path, study: Path) -> None:
    """Refuse an ``--out`` that is the reused folder or inside it (never written)."""
    o, s = out.resolve(), study.resolve()
    if o == s or s in o.parents:
        raise ValueError(f"--out {out} is --study {study} or inside it: the scorecard never "
                         "writes into the study it reuses; pass another folder")


def run(args: argparse.Namespace) -> int:
    """``fohflc study score``: check the study and the entries, then score the newcomers."""
    from tqdm.auto import tqdm

    from fohflc.studies import deployment as dep
    from fohflc.studies.toolkit import StudyFolder, period_label
    from fohflc_gym.provenance import display_path, provenance, write_json

    t0 = time.perf_counter()
    study, out = Path(args.study_dir), Path(args.out)
    check_out(out, study)
    st = load_study(study)
    if not args.add:
        raise ValueError("--add: name at least one newcomer (NAME=WHAT)")
    taken = study_entries(st)
    newcomers: list[Newcomer] = []
    for spec in args.add:
        nc = parse_entry(spec, st, taken)
        taken.add(nc.name)
        newcomers.append(nc)
    cfg = st["config"]
    with StudyFolder(out, "scorecard", OUT_FILES, resumable=False, overwrite=args.overwrite):
        n_tuned = sum("tune" in rec for recs in st["cells"].values() for rec in recs)
        with tqdm(total=n_tuned, desc="verifying the study's cells", disable=args.quiet) as bar:
            verified = verify_study(study, st, progress=lambda: bar.update())
        new: dict[str, dict] = {}
        for nc in newcomers:
            total = len(nc.periods) * len(nc.seeds)
            with tqdm(total=total, desc=nc.name, disable=args.quiet) as bar:
                new[nc.name] = score_newcomer(nc, cfg, progress=lambda _m: bar.update())
        cells = study_cells(st)
        learned = st["learned"]
        summary = dep.summarise(cells, learned, cfg, new)
        head = scorecard_markdown(study, st, newcomers, verified, summary)
        (out / "report.md").write_text(head + dep.report_markdown(cells, learned, summary, cfg,
                                                                 new))
        dep.plot_cof_vs_period(summary, cfg, out / "cof_vs_period.png", list(new))
        (out / "cof.csv").write_text(dep.cof_csv(cells, new))
        from agents.rl.record import file_digest

        conditions = {"study": display_path(study),
                      "study_json_sha256": file_digest(study / "study.json"),
                      "newcomers": {nc.name: {"form": nc.form, "sources": nc.sources,
                                              "sha256": nc.sha256, "kind": nc.kind,
                                              "periods": nc.periods, "seeds": nc.seeds}
                                    for nc in newcomers}}
        write_json(out / "study.json", {
            "study": "scorecard", "reused": {**conditions, "verified": verified},
            "config": cfg, "summary": summary,
            "newcomers": {n: {period_label(p): recs for p, recs in by.items()}
                          for n, by in new.items()},
            "cells": st["cells"], "learned": learned,
            "wall_time_s": round(time.perf_counter() - t0, 1),
            "provenance": provenance(conditions)})
    print(f"wrote {display_path(out / 'report.md')}, study.json, cof.csv, cof_vs_period.png "
          f"in {time.perf_counter() - t0:.0f} s")
    return 0


def scorecard_markdown(study: Path, st: dict, newcomers: list[Newcomer], verified: dict,
                       summary: dict) -> str:
    """The scorecard's head: what was reused and checked, the newcomers, where they stand."""
    from fohflc.studies.deployment import EVAL_NOISE_OFFSET
    from fohflc_gym.provenance import display_path

    lines = [f"# Scorecard against `{display_path(study)}`", "",
             f"The study's records are reused, not tuned or run again: its {verified['cells']} "
             "tuned cells were each checked by evaluating their first row again from their "
             "gains (equal bit for bit)"
             + (" and its cof.csv rebuilt from the records (equal byte for byte)"
                if verified["cof_csv"] else "")
             + ". Only the newcomers were evaluated, under the study's conditions (profile "
             f"`{st['config']['profile']}` at each period they act at, evaluation noise seed "
             f"{EVAL_NOISE_OFFSET} + seed, the same {len(st['config']['scenarios'])} scenarios "
             "and duration). They compete for each period's winner; their conditioning is "
             "not measured.", "",
             "| newcomer | form | source | periods [s] | seeds |", "|---|---|---|---|---|"]
    for nc in newcomers:
        per = ", ".join("continuous" if p is None else f"{p:g}" for p in nc.periods)
        src = ", ".join(f"`{s}`" for s in nc.sources)
        lines.append(f"| {nc.name} | {nc.form}{'' if nc.kind is None else f' ({nc.kind})'} | "
                     f"{src} | {per} | {', '.join(map(str, nc.seeds))} |")
    lines += ["", "| period [s] | newcomer | nominal COF | mean COF over scenarios | winner |",
              "|---|---|---|---|---|"]
    from fohflc.studies._report import with_interval

    for lab, e in summary.items():
        for nc in newcomers:
            c = e["controllers"].get(nc.name)
            if c is not None:
                lines.append(f"| {lab} | {nc.name} | {with_interval(c['nominal_iqm'])} | "
                             f"{with_interval(c['mean16_iqm'])} | {e['winner']} |")
    return "\n".join(lines) + "\n\n"


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The scorecard's options."""
    from fohflc._options import add_kind_module, add_output_arguments, add_progress

    # dest: ``study`` is the name ``fohflc study`` dispatches on
    p.add_argument("--study", dest="study_dir", required=True, metavar="DIR",
                   help="a deployment study's folder (e.g. "
                        "docs/results/deployment/paper-industrial); only read")
    p.add_argument("--add", nargs="+", required=True, metavar="NAME=WHAT",
                   help="newcomers: NAME=gains.json[,...] (a registered kind's gains), "
                        "NAME=GLOB.zip (SB3 zips with a fohflc-gym record), NAME=MODULE:ATTR "
                        "(a predict policy from your module: its code runs) or NAME=EXPORT_DIR "
                        "(fohflc export's C folder)")
    add_kind_module(p)
    add_output_arguments(p, None, overwrite="replace a previous scorecard in --out",
                         required=True)
    add_progress(p)


def main(argv: list[str] | None = None) -> int:
    """``python -m fohflc.studies.score``."""
    from fohflc.studies._cli import standalone

    return standalone("score", __doc__, add_arguments, run, argv)


if __name__ == "__main__":
    raise SystemExit(main())
