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

``--heldout`` judges instead every entry of the study acting at ``--heldout-period`` (default
10 ms, the learned policies'): its tuned cells' gains, its learned models and any newcomers, on
`fohflc_gym.scenarios.heldout_family` (``--heldout-noise-seeds`` per scenario), beside the
study's own records on the 16, units (tuning or training seeds) resampled whole, with
performance profiles; it writes `HELDOUT_FILES` into ``--out``::

    fohflc study score --study docs/results/deployment/paper-industrial --heldout \\
        --out docs/results/rl/heldout-industrial

On a fair study's folder (`fohflc.studies.fair`) ``--activity-budget`` is required: a tuned
kind's unit is one tuning seed's design under that budget, run held out through its cell's
pipeline, beside the fair study's judged episodes (`fair_heldout_units`, checked by
`verify_fair`); learned entries are one unit per model zip, NMPC is left out, and ``--add`` is
refused (new learned entries join the fair study through its ``--learned-models``)::

    fohflc study score --study docs/results/deployment/fair --heldout \\
        --activity-budget moderate --out docs/results/rl/heldout-fair
"""

from __future__ import annotations

import argparse
import dataclasses
import glob
import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

#: What the scorecard writes into ``--out``.
WRITES = ("into --out: study.json (the reused study's records, the newcomers' and their "
          "provenance), report.md, cof.csv, cof_vs_period.png (with --heldout: heldout.json, "
          "heldout.md, heldout.csv, profiles.png); refuses to replace them without "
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
        A deployment study's output folder (or a fair study's, `fohflc.studies.fair`, which
        only ``--heldout`` reads).

    Returns
    -------
    dict
        The study's record.

    Raises
    ------
    ValueError
        No such folder, no ``study.json``, not a deployment (or fair) study's, or one made with
        a kind of the user's this process has not registered (``--kind-module``) or has
        changed.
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
    if not isinstance(st, dict) or st.get("study") not in ("deployment", "fair") \
            or "cells" not in st:
        what = st.get("study") if isinstance(st, dict) else None
        raise ValueError(f"--study {folder}: study.json is {what!r}'s, not a deployment "
                         "study's (the scorecard reuses `fohflc study deployment` folders; "
                         "--heldout also `fohflc study fair` ones)")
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


def verify_study(folder: Path, st: dict, progress=None, only: set[str] | None = None) -> dict:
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
    only : set of str, optional
        Check only these cells (``study.json``'s keys, e.g. ``pid-0.01``): those whose records
        are used; default all.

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
        if only is not None and key not in only:
            continue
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


def check_activity_budget(args: argparse.Namespace, study: Path, st: dict) -> None:
    """Refuse what a fair study's folder cannot do, or a deployment study's: the scorecard and
    ``--add`` on a fair study, ``--heldout`` on one without ``--activity-budget`` (naming its
    budgets), and ``--activity-budget`` on a deployment study.

    Parameters
    ----------
    args : argparse.Namespace
        The command line (``heldout``, ``add``, ``activity_budget``).
    study : Path
        The reused study's folder.
    st : dict
        Its ``study.json``.

    Raises
    ------
    ValueError
        One line naming the option and what is allowed.
    """
    budget = getattr(args, "activity_budget", None)
    if st.get("study") != "fair":
        if budget is not None:
            raise ValueError(f"--activity-budget {budget}: only for a fair study's folder "
                             f"(`fohflc study fair`); --study {study} is a deployment study's, "
                             "one design per cell: leave it out")
        return
    allowed = list(st["config"]["activity_budgets"])
    if not getattr(args, "heldout", False):
        raise ValueError(f"--study {study} is a fair study's folder: the scorecard reuses "
                         "deployment studies; for a fair study pass --heldout "
                         f"--activity-budget with one of {allowed}")
    if args.add:
        raise ValueError(f"--add: not with a fair study's folder (--study {study}), whose "
                         "in-distribution episodes are its own judged ones; join new learned "
                         "entries to it with `fohflc study fair --resume --learned-models`")
    if budget is None:
        raise ValueError(f"--activity-budget: required for a fair study's folder (--study "
                         f"{study}), which holds one design per budget; one of {allowed}")
    if budget not in allowed:
        raise ValueError(f"--activity-budget {budget!r}: the fair study in {study} has the "
                         f"budgets {allowed}")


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
    heldout = getattr(args, "heldout", False)
    check_activity_budget(args, study, st)
    if not args.add and not heldout:
        raise ValueError("--add: name at least one newcomer (NAME=WHAT)")
    taken = study_entries(st)
    newcomers: list[Newcomer] = []
    for spec in args.add or []:
        nc = parse_entry(spec, st, taken)
        taken.add(nc.name)
        newcomers.append(nc)
    if heldout:
        return run_heldout(args, study, out, st, newcomers)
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


# -- the held-out family: every entry of the RL comparison on what none of them saw -------------

#: What ``--heldout`` writes into ``--out``.
HELDOUT_FILES = ("heldout.json", "heldout.md", "heldout.csv", "profiles.png")
#: Noise seeds per held-out scenario: 4, so that each scenario is run from each start state of
#: `fohflc_gym.scenarios.HELDOUT_OFFSETS` once (32 episodes per unit).
HELDOUT_NOISE_SEEDS = 4


def heldout_units(st: dict, period: float, newcomers: list[Newcomer] | None = None,
                  ) -> dict[str, list[dict]]:
    """Every entry of the study at ``period``, one unit per tuning or training seed.

    A tuned kind's unit is one tuning seed's cell (its gains; its judged rows are its
    in-distribution result). A learned entry with one model per training seed has one unit per
    model; a shipped policy (one model judged under every seed's noise) is one unit whose
    in-distribution rows are all its records, since its seeds are noise draws, not runs.
    Newcomers (``--add``) that act at ``period`` join likewise, evaluated on the 16 too.

    Parameters
    ----------
    st : dict
        The reused study's ``study.json``.
    period : float
        The control period [s] of the comparison (the learned policies': 0.01 s).
    newcomers : list of Newcomer, optional
        ``--add`` entries.

    Returns
    -------
    dict of str to list of dict
        Entry -> units ``{"unit", "form", "source", "in_rows"}`` with ``kind`` and ``x`` (a
        tuned unit: its gains) or ``model`` (a learned one: the zip or shipped name), or
        ``object`` (a newcomer's policy or gains vector, not written).

    Raises
    ------
    ValueError
        No entry of the study acts at ``period``.
    """
    from fohflc.studies.toolkit import LEARNED_DT, period_label

    out: dict[str, list[dict]] = {}
    for (kind, p), recs in study_cells(st).items():
        if p is None or abs(p - period) > 1e-12 * period or "tune" not in recs[0]:
            continue  # NMPC previews the 16's trajectory: not run on other references
        out[kind] = [{"unit": r["config"]["seed"], "form": "gains", "kind": kind,
                      "x": r["tune"]["x"], "in_rows": list(r["rows"]),
                      "source": f"cells/{kind}-{period_label(p)}-seed{r['config']['seed']}"}
                     for r in recs]
    if abs(period - LEARNED_DT) <= 1e-12 * period:
        for name, recs in st.get("learned", {}).items():
            models = [r["config"].get("model") for r in recs]
            if all(m is not None for m in models):
                out[name] = [{"unit": i, "form": "zip", "model": m, "source": m,
                              "in_rows": list(r["rows"])}
                             for i, (m, r) in enumerate(zip(models, recs, strict=True))]
            else:
                out[name] = [{"unit": 0, "form": "shipped", "model": recs[0]["config"]["policy"],
                              "source": f"agents/models ({recs[0]['config']['policy']})",
                              "in_rows": [row for r in recs for row in r["rows"]]}]
    for nc in newcomers or []:
        if not any(q is not None and abs(q - period) <= 1e-12 * period for q in nc.periods):
            continue
        scored = score_newcomer(dataclasses.replace(nc, periods=[period]), st["config"])[period]
        single = len(nc.objects) == 1 and nc.form != "gains"
        units = [{"unit": s, "form": nc.form, "source": nc.sources[min(i, len(nc.sources) - 1)],
                  "object": nc.objects[0 if single else i], "kind": nc.kind,
                  **({"options": nc.options[i], "x": nc.objects[i].tolist()}
                     if nc.form == "gains" else {}),
                  "in_rows": list(scored[i]["rows"])} for i, s in enumerate(nc.seeds)]
        if single:  # one policy under every seed's noise: one unit
            units = [{**units[0], "unit": 0,
                      "in_rows": [row for u in units for row in u["in_rows"]]}]
        out[nc.name] = units
    if not out:
        raise ValueError(f"--heldout-period {period:g}: no entry of the study acts at it; its "
                         f"periods are {st['config']['periods']}")
    return out


def _flat(rows: list) -> list[dict]:
    """A record's rows as one list: a fair study's ``[scenario][draw]`` scenario by scenario,
    a deployment study's (one row per scenario) as they are."""
    return [r for per in rows for r in (per if isinstance(per, list) else [per])]


def fair_heldout_units(study: Path, st: dict, period: float, activity_budget: str,
                       ) -> tuple[dict[str, list[dict]], dict]:
    """Every entry of a fair study (`fohflc.studies.fair`) at ``period`` under one activity
    budget, one unit per tuning or training seed.

    A tuned kind's unit is one tuning seed's design under ``activity_budget`` in the cell of
    the pipeline the study chose at ``period`` (`fohflc.studies.robustness.fair_designs`,
    which checks each cell's configuration); its in-distribution rows are the design's judged
    episodes (every scenario x noise draw), and it is run held out through its cell's pipeline.
    Learned entries (at 10 ms) have one unit per model zip, whose SHA-256 must be the one the
    study recorded, or one for a shipped policy (its draws pooled). NMPC is left out (it
    previews the 16's trajectory).

    Parameters
    ----------
    study : Path
        The fair study's folder.
    st : dict
        Its ``study.json``.
    period : float
        The control period [s], one of the study's.
    activity_budget : str
        A name of the study's ``activity_budgets``.

    Returns
    -------
    tuple of (dict of str to list of dict, dict)
        Entry -> units as `heldout_units` gives them (a tuned unit adds ``pipeline``,
        ``pipeline_fields``, ``sha256`` of its cell file and ``activity``, its judged mean
        [N m/s]), and `fohflc.studies.robustness.fair_designs`'s result (for `verify_fair`).

    Raises
    ------
    ValueError
        A period the study did not run, a cell of another configuration or missing, a kind
        with no design under the budget, a cell that differs from ``study.json``'s record, or
        a model zip that is not the one the study judged.
    """
    from agents.rl.record import file_digest
    from fohflc.studies.robustness import fair_designs
    from fohflc.studies.toolkit import LEARNED_DT

    fcfg = st["config"]
    if not any(abs(q - period) <= 1e-12 * period for q in fcfg["periods"]):
        raise ValueError(f"--heldout-period {period:g}: the fair study in {study} ran at "
                         f"{', '.join(f'{q:g}' for q in fcfg['periods'])} s")
    period = next(q for q in fcfg["periods"] if abs(q - period) <= 1e-12 * period)
    source = fair_designs(study, period, activity_budget, None, flag="--study")
    cells = study_cells(st)
    out: dict[str, list[dict]] = {}
    for kind, entries in source["cells"].items():
        recorded = {r["config"]["seed"]: r for r in cells.get((kind, period), [])}
        units = []
        for e in entries:
            d = e["design"]
            rec = recorded.get(e["seed"])
            if rec is None or rec["config"]["pipeline"] != e["pipeline"] \
                    or not _same(rec["designs"][activity_budget], d):
                raise ValueError(f"--study {study}: {e['path'].name} is not the "
                                 f"{activity_budget} design study.json records for {kind} "
                                 f"seed {e['seed']}: one of them was edited")
            units.append({"unit": e["seed"], "form": "gains", "kind": kind, "x": d["x"],
                          "pipeline": e["pipeline"],
                          "pipeline_fields": fcfg["pipelines"][e["pipeline"]],
                          "activity": float(np.mean([r["activity"] for r in d["rows"][0]])),
                          "in_rows": _flat(d["rows"]), "source": f"cells/{e['path'].name}",
                          "sha256": e["sha256"]})
        out[kind] = units
    if abs(period - LEARNED_DT) <= 1e-12 * period:
        for name, recs in st.get("learned", {}).items():
            models = [r["config"].get("model") for r in recs]
            if all(m is not None for m in models):
                for r in recs:
                    m, want = r["config"]["model"], r["config"].get("model_sha256")
                    if not Path(m).is_file() or (want is not None and file_digest(m) != want):
                        raise ValueError(f"--study {study}: the {name} model {m} is missing "
                                         "or not the one the fair study judged (its SHA-256 "
                                         "differs)")
                out[name] = [{"unit": i, "form": "zip", "model": m, "source": m,
                              "in_rows": _flat(r["rows"])}
                             for i, (m, r) in enumerate(zip(models, recs, strict=True))]
            else:
                out[name] = [{"unit": 0, "form": "shipped", "model": recs[0]["config"]["policy"],
                              "source": f"agents/models ({recs[0]['config']['policy']})",
                              "in_rows": [row for r in recs for row in _flat(r["rows"])]}]
    if not out:
        raise ValueError(f"--heldout-period {period:g}: no entry of the fair study in {study} "
                         "acts at it")
    return out, source


def verify_fair(study: Path, st: dict, source: dict, progress=None) -> dict:
    """Check a fair study before its numbers are trusted: each design used is evaluated again
    on the nominal scenario under its first noise draw and must equal its judged row bit for
    bit (`fohflc.studies.robustness.verify_fair_design`), and ``cells.csv``, rebuilt from
    ``study.json`` (`fohflc.studies.fair.cells_csv`), must equal the folder's byte for byte.

    Parameters
    ----------
    study : Path
        The fair study's folder.
    st : dict
        Its ``study.json``.
    source : dict
        `fair_heldout_units`'s designs.
    progress : callable, optional
        Called once per re-evaluated design.

    Returns
    -------
    dict
        ``designs`` (re-evaluated), ``cells_csv`` (whether the folder has one, checked) and
        ``activity_budget``.

    Raises
    ------
    ValueError
        A design does not match its re-evaluation, or ``cells.csv`` differs from the records.
    """
    from fohflc.studies.fair import cells_csv
    from fohflc.studies.robustness import verify_fair_design

    n = 0
    for kind, entries in source["cells"].items():
        for e in entries:
            verify_fair_design(kind, e, source, flag="--study")
            n += 1
            if progress is not None:
                progress()
    csv = study / "cells.csv"
    if csv.is_file() and csv.read_text() != cells_csv(study_cells(st)):
        raise ValueError(f"--study {study}: cells.csv does not match the rows of study.json: "
                         "one of them was edited")
    return {"designs": n, "cells_csv": csv.is_file(),
            "activity_budget": source["activity_budget"]}


def heldout_rows(unit: dict, cases: list, cfg: dict, period: float) -> list[dict]:
    """One unit's episodes on the held-out family, under the study's profile at ``period``.

    Each case runs with its own scenario, start state and noise seed
    (`fohflc_gym.scenarios.HeldOutCase`), shortened to the study's ``duration`` if it has one;
    a fair study's design through its cell's pipeline (`fohflc.studies.fair.conditions`:
    the profile's deployment with the pipeline's fields, and its operator options).

    Parameters
    ----------
    unit : dict
        A unit of `heldout_units`.
    cases : list of HeldOutCase
        The family (`fohflc_gym.scenarios.heldout_family`).
    cfg : dict
        The reused study's configuration (``profile``, ``duration``).
    period : float
        The control period [s].

    Returns
    -------
    list of dict
        Per case, the study's result row with ``noise_seed`` and ``x0`` (a fair study's also
        with ``activity`` [N m/s], `fohflc.studies.fair.activity`).
    """
    from fohflc.studies.deployment import deployment_for
    from fohflc_gym.control.options import DEFAULT_OPTIONS
    from fohflc_gym.evaluate import evaluate, evaluate_batch
    from fohflc_gym.validation import DEFAULT_TORQUE_LIMIT

    pol = None
    if unit["form"] in ("zip", "shipped"):
        from agents.rl.policies import load_learned

        pol = load_learned(unit["model"])
    elif unit["form"] != "gains":
        pol = unit["object"]
    rows = []
    for c in cases:
        sc = c.scenario if cfg.get("duration") is None else \
            c.scenario.replace(duration=cfg["duration"])
        dep = deployment_for(cfg["profile"], period, c.noise_seed)
        options = unit.get("options", DEFAULT_OPTIONS)
        if "pipeline" in unit:  # a fair study's design: as its cell judged it
            from fohflc.studies.fair import conditions

            dep, options = conditions(cfg, unit["pipeline"], period, c.noise_seed)
        if pol is None:
            x = np.asarray(unit["object"] if "object" in unit else unit["x"], dtype=np.float64)
            r = evaluate_batch(unit["kind"], x[None, :], sc, "sampled", period, options,
                               torque_limit=DEFAULT_TORQUE_LIMIT, deployment=dep, x0=c.x0)[0]
        else:
            r = evaluate(pol, sc, timing="sampled", control_dt=period,
                         torque_limit=DEFAULT_TORQUE_LIMIT, deployment=dep, x0=c.x0)
        row = r.row(c.scenario.name)
        if "activity_budgets" in cfg:  # a fair study's: the activity its budgets bound
            from fohflc.studies.fair import activity

            row["activity"] = float(activity(row["torque_variation"], sc.duration))
        rows.append({**row, "noise_seed": c.noise_seed, "x0": list(c.x0)})
    return rows


def _unit_mean(rows: list[dict], key: str) -> float:
    return float(np.mean([r[key] for r in rows]))


def heldout_summary(entries: dict[str, list[dict]], reps: int) -> dict[str, dict]:
    """Per entry, in-distribution and held-out side by side, units resampled whole.

    Parameters
    ----------
    entries : dict of str to list of dict
        `heldout_units` with each unit's ``rows`` (`heldout_rows`).
    reps : int
        Bootstrap replicates.

    Returns
    -------
    dict of str to dict
        Entry -> ``units``, ``in_distribution`` and ``heldout`` (IQM over units of a unit's
        mean COF and mean torque variation, with intervals, and a fair study's mean activity
        as ``activity_iqm``; diverged episodes), the held-out
        IQM per scenario, ``vs_best_tuned`` (the IQM difference to the tuned kind best on
        the held-out family, units resampled independently) and, for an entry that is not a
        tuned kind, ``vs_tuned`` (the same difference to every tuned kind) with
        ``worse_than_every_tuned`` and ``better_than_every_tuned`` (never claimed for a
        one-unit entry, ``single_unit``).

    Notes
    -----
    "Worse than every tuned kind" is an intersection of pairwise claims, so it is tested as
    an intersection-union test (Berger, 1982): it holds at level 5 % when every pairwise 95 %
    interval lies above 0, with no multiplicity correction; overlapping single-entry
    intervals are not that test.
    """
    from fohflc_gym import stats

    out: dict[str, dict] = {}
    for name, units in entries.items():
        e: dict[str, Any] = {"units": len(units)}
        for part, key in (("in_distribution", "in_rows"), ("heldout", "rows")):
            cof = np.array([_unit_mean(u[key], "cof") for u in units])
            tv = np.array([_unit_mean(u[key], "torque_variation") for u in units])
            e[part] = {"episodes_per_unit": [len(u[key]) for u in units],
                       "unit_mean_cof": cof.tolist(),
                       "cof_iqm": stats.unit_bootstrap_ci(cof, reps=reps),
                       "torque_variation_iqm": stats.unit_bootstrap_ci(tv, reps=reps),
                       "diverged": int(sum(r["diverged"] for u in units for r in u[key]))}
        for part, key in (("in_distribution", "in_rows"), ("heldout", "rows")):
            if all("activity" in r for u in units for r in u[key]):  # a fair study's
                act = np.array([_unit_mean(u[key], "activity") for u in units])
                e[part]["activity_iqm"] = stats.unit_bootstrap_ci(act, reps=reps)
        names = list(dict.fromkeys(r["scenario"] for r in units[0]["rows"]))
        e["heldout_by_scenario"] = {
            n: stats.iqm([np.mean([r["cof"] for r in u["rows"] if r["scenario"] == n])
                          for u in units]) for n in names}
        out[name] = e
    tuned = [n for n, us in entries.items() if us[0]["form"] == "gains" and "object" not in us[0]]
    if tuned:
        best = min(tuned, key=lambda n: out[n]["heldout"]["cof_iqm"][0])
        out[best]["best_tuned"] = True

        def versus(e: dict, kinds: list[str]) -> dict:
            return stats.versus_each(e["heldout"]["unit_mean_cof"],
                                     {t: out[t]["heldout"]["unit_mean_cof"] for t in kinds},
                                     reps=reps)

        for name, e in out.items():
            if name not in tuned:
                v = versus(e, tuned)
                e["vs_tuned"] = v["vs"]
                e["worse_than_every_tuned"] = v["worse_than_every"]
                e["better_than_every_tuned"] = v["better_than_every"]
                e["single_unit"] = v["single_unit"]
            if name != best:
                d = e["vs_tuned"][best] if "vs_tuned" in e else versus(e, [best])["vs"][best]
                e["vs_best_tuned"] = {"against": best, **d}
    return out


def _fair_head(study: Path, st: dict, period: float, entries: dict, verified: dict) -> list:
    """The head of a fair study's held-out report: the budget, the pipelines, the rows."""
    from fohflc.studies.fair import DRAW_STRIDE
    from fohflc.studies.toolkit import EVAL_NOISE_OFFSET
    from fohflc_gym.provenance import display_path

    cfg = st["config"]
    b = verified["activity_budget"]
    pipes = ", ".join(f"{k} `{us[0]['pipeline']}`" for k, us in entries.items()
                      if "pipeline" in us[0])
    return [f"# Held-out family beside the 16 scenarios, `{display_path(study)}` at "
            f"{period:g} s, activity budget `{b}`", "",
            f"Every entry of the fair study acting at {period:g} s, under its profile "
            f"`{cfg['profile']}`: each tuned kind's design under the `{b}` activity budget "
            f"(<= {cfg['activity_budgets'][b]:g} N m/s), one per tuning seed, run through the "
            f"pipeline the study chose for it at this period ({pipes}); each learned model, "
            "whatever its activity (the fair study admits a learned entry at a budget only "
            "when its judged activity is within it). In distribution: the fair study's judged "
            f"episodes, the {len(cfg['scenarios'])} scenarios x {cfg['noise_draws']} noise "
            f"draws of each unit (evaluation noise {EVAL_NOISE_OFFSET} + {DRAW_STRIDE} x seed "
            f"+ draw; {verified['designs']} designs re-checked bit for bit"
            + (", cells.csv rebuilt from study.json byte for byte" if verified["cells_csv"]
               else "") + "), every scenario weighing alike (the fair report's overall score "
            "weighs its two scenario families equally instead).", ""]


def heldout_markdown(study: Path, st: dict, summary: dict, period: float, cases: list,
                     verified: dict, entries: dict | None = None) -> str:
    """The held-out report: conditions, the side-by-side table, per scenario, the profiles
    (a fair study's, ``verified`` by `verify_fair`, names its activity budget; ``entries``:
    its units)."""
    from fohflc.studies._report import with_interval
    from fohflc.studies.deployment import EVAL_NOISE_OFFSET
    from fohflc_gym.provenance import display_path
    from fohflc_gym.scenarios import HELDOUT_NOISE_OFFSET

    cfg = st["config"]
    names = list(dict.fromkeys(c.scenario.name for c in cases))
    held = (f"`fohflc_gym.scenarios.heldout_family`: {len(names)} scenarios (other reference "
            f"trajectories, a rising or heavy payload, disturbances none of the 16 has) x "
            f"{len(cases) // len(names)} noise seeds ({HELDOUT_NOISE_OFFSET}-"
            f"{HELDOUT_NOISE_OFFSET + len(cases) - 1}), each started 0.05 rad off the "
            "reference, the same episodes for every unit. Nothing was tuned or trained again.")
    fair = "activity_budget" in verified
    if fair:
        lines = [*_fair_head(study, st, period, entries or {}, verified),
                 f"Held out: {held}", ""]
    else:
        lines = [f"# Held-out family beside the 16 scenarios, `{display_path(study)}` at "
                 f"{period:g} s", "",
                 f"Every entry of the study acting at {period:g} s, under its profile "
                 f"`{cfg['profile']}`: in distribution, the study's own records (the "
                 f"{len(cfg['scenarios'])} scenarios, evaluation noise {EVAL_NOISE_OFFSET} + "
                 f"seed; {verified['cells']} tuned cells re-checked bit for bit); held out, "
                 + held, ""]
    lines += ["A unit is a tuning seed (a tuned kind) or a training seed (a learned entry with "
              "one model per seed); a shipped policy is one model, one unit (its "
              "in-distribution figure pools its noise draws), so it has no interval across "
              "seeds. A unit's score is its mean COF over its episodes; IQM over units, 95 % "
              "intervals resampling units whole (`fohflc_gym.stats.unit_bootstrap_ci`, "
              f"{st['config'].get('reps', '')} replicates as the study's). Torque variation "
              "(sum of |delta tau| per episode, N m) beside it"
              + (", and the torque activity (its total variation per second, N m/s, what "
                 "the fair study's budgets bound; a design meets its budget on the nominal "
                 "scenario of the 16, not necessarily held out)" if fair else "") + ".", "",
              "| entry | units | COF, 16 scenarios | COF, held out | held out / 16 | torque "
              "variation, 16 [N m] | held out [N m] | diverged (16 / held out) | held out minus "
              "the best tuned kind |"
              + (" activity, 16 [N m/s] | held out [N m/s] |" if fair else ""),
              "|---|---|---|---|---|---|---|---|---|" + ("---|---|" if fair else "")]

    def ci(t, one: bool) -> str:
        return f"{t[0]:.3g}" if one else with_interval(t)

    for name, e in summary.items():
        i, h = e["in_distribution"], e["heldout"]
        one = e["units"] == 1  # one model: no interval across seeds
        vs = e.get("vs_best_tuned")
        vs_s = "(best tuned)" if vs is None and e.get("best_tuned", False) else \
            ("–" if vs is None else
             f"{with_interval((vs['point'], vs['low'], vs['high']))} vs {vs['against']}")
        act = "".join(f" {ci(x['activity_iqm'], one)} |" if "activity_iqm" in x else " – |"
                      for x in (i, h)) if fair else ""
        lines.append(f"| {name} | {e['units']} | {ci(i['cof_iqm'], one)} | "
                     f"{ci(h['cof_iqm'], one)} | {h['cof_iqm'][0] / i['cof_iqm'][0]:.3g} | "
                     f"{ci(i['torque_variation_iqm'], one)} | "
                     f"{ci(h['torque_variation_iqm'], one)} | {i['diverged']} / "
                     f"{h['diverged']} | {vs_s} |{act}")
    pairs = {n: e for n, e in summary.items() if "vs_tuned" in e}
    if pairs:
        kinds = list(next(iter(pairs.values()))["vs_tuned"])
        lines += ["", "Held out, every entry that is not a tuned kind minus each tuned kind "
                  "(IQM difference, 95 % intervals resampling both sides' units "
                  "independently). \"Worse than every tuned kind\" is an intersection-union "
                  "test: it holds at 5 % when every interval of its row lies above 0; a "
                  "one-unit entry's intervals are the tuned side's spread alone, so no verdict "
                  "is given for it.", "",
                  "| entry | " + " | ".join(kinds) + " | worse than every tuned kind |",
                  "|---|" + "---|" * (len(kinds) + 1)]
        for name, e in pairs.items():
            d = e["vs_tuned"]
            verdict = ("- (1 unit)" if e.get("single_unit") else
                       "yes" if e["worse_than_every_tuned"] else
                       "no: better than every one" if e["better_than_every_tuned"] else "no")
            lines.append(f"| {name} | " + " | ".join(
                with_interval((d[k]["point"], d[k]["low"], d[k]["high"])) for k in kinds)
                + f" | {verdict} |")
    lines += ["", "Held out, per scenario (IQM over units of a unit's mean COF over the "
              "scenario's noise seeds and start states):", "",
              "| entry | " + " | ".join(n.removeprefix("heldout-") for n in names) + " |",
              "|---|" + "---|" * len(names)]
    for name, e in summary.items():
        lines.append(f"| {name} | " + " | ".join(f"{e['heldout_by_scenario'][n]:.3g}"
                                                 for n in names) + " |")
    lines += ["", "`profiles.png`: performance profiles (the fraction of a unit's episodes "
              "with COF <= tau, mean over units, band resampling units), the 16 scenarios and "
              "the held-out family side by side. `heldout.csv`: every held-out episode.", ""]
    return "\n".join(lines)


def heldout_csv(entries: dict[str, list[dict]]) -> str:
    """Every held-out episode: entry, unit, scenario, noise seed, start state and its row
    (a fair study's with its activity [N m/s])."""
    keys = ["cof", "iae1", "iae2", "peak_torque1", "peak_torque2", "effort",
            "torque_variation", "diverged"]
    if all("activity" in r for us in entries.values() for u in us for r in u["rows"]):
        keys.append("activity")
    lines = ["entry,unit,scenario,noise_seed,x0," + ",".join(keys)]
    for name, units in entries.items():
        for u in units:
            for r in u["rows"]:
                x0 = " ".join(f"{v:g}" for v in r["x0"])
                lines.append(f"{name},{u['unit']},{r['scenario']},{r['noise_seed']},{x0},"
                             + ",".join(repr(r[k]) for k in keys))
    return "\n".join(lines) + "\n"


def run_heldout(args: argparse.Namespace, study: Path, out: Path, st: dict,
                newcomers: list[Newcomer]) -> int:
    """``fohflc study score --heldout``: the study's entries at a period on the held-out family.

    Parameters
    ----------
    args : argparse.Namespace
        The command line (``heldout_period``, ``heldout_noise_seeds``, ``overwrite``, ``quiet``).
    study, out : Path
        The reused study's folder (only read) and the output folder.
    st : dict
        The study's ``study.json``.
    newcomers : list of Newcomer
        ``--add`` entries (may be empty).

    Returns
    -------
    int
        0.
    """
    from tqdm.auto import tqdm

    from agents.rl.curves import performance_profile, plot_profiles, profile_taus
    from agents.rl.record import file_digest
    from fohflc.studies.toolkit import StudyFolder, period_label
    from fohflc_gym.provenance import display_path, provenance, write_json
    from fohflc_gym.scenarios import heldout_family

    t0 = time.perf_counter()
    period = float(args.heldout_period)
    cases = heldout_family(args.heldout_noise_seeds)  # a bad count refused before any work
    budget = getattr(args, "activity_budget", None)
    source = None
    if st.get("study") == "fair":  # `check_activity_budget` has checked the budget
        entries, source = fair_heldout_units(study, st, period, str(budget))
        period = source["period"]
    else:
        entries = heldout_units(st, period, newcomers)
    cfg = st["config"]
    reps = int(cfg.get("reps", 10_000))
    with StudyFolder(out, "heldout", HELDOUT_FILES, resumable=False, overwrite=args.overwrite,
                     record="heldout.json"):
        if source is not None:
            n_designs = sum(len(es) for es in source["cells"].values())
            with tqdm(total=n_designs, desc="verifying the fair study's designs",
                      disable=args.quiet) as bar:
                verified = verify_fair(study, st, source, progress=lambda: bar.update())
        else:
            keys = {f"{k}-{period_label(period)}" for k in entries}
            n_tuned = sum("tune" in rec for key, recs in st["cells"].items() if key in keys
                          for rec in recs)
            with tqdm(total=n_tuned, desc="verifying the study's cells",
                      disable=args.quiet) as bar:
                verified = verify_study(study, st, progress=lambda: bar.update(), only=keys)
        total = sum(len(us) for us in entries.values())
        with tqdm(total=total, desc="held-out family", disable=args.quiet) as bar:
            for units in entries.values():
                for u in units:
                    u["rows"] = heldout_rows(u, cases, cfg, period)
                    bar.update()
        summary = heldout_summary(entries, reps)
        (out / "heldout.md").write_text(heldout_markdown(study, st, summary, period, cases,
                                                         verified, entries))
        (out / "heldout.csv").write_text(heldout_csv(entries))
        ind = {n: np.array([[r["cof"] for r in u["in_rows"]] for u in us])
               for n, us in entries.items()}
        held = {n: np.array([[r["cof"] for r in u["rows"]] for u in us])
                for n, us in entries.items()}
        taus = profile_taus(*ind.values(), *held.values(), n=121)
        profiles = {f"the {len(cfg['scenarios'])} scenarios (in distribution)":
                    {n: performance_profile(s, taus, reps=reps) for n, s in ind.items()},
                    "the held-out family": {n: performance_profile(s, taus, reps=reps)
                                            for n, s in held.items()}}
        plot_profiles(profiles, out / "profiles.png")
        conditions = {"study": display_path(study),
                      "study_json_sha256": file_digest(study / "study.json"),
                      "period": period, "noise_seeds_per_scenario": args.heldout_noise_seeds,
                      "cases": [{"scenario": c.scenario.name, "x0": list(c.x0),
                                 "noise_seed": c.noise_seed} for c in cases]}
        fair = {} if source is None else {"activity_budget": budget}
        if source is not None:
            conditions = {**conditions, "kind": "fair", "activity_budget": budget,
                          "activity": source["activity"]}
        write_json(out / "heldout.json", {
            "study": "heldout", "reused": {**conditions, "verified": verified},
            "config": {**cfg, "heldout_period": period,
                       "heldout_noise_seeds": args.heldout_noise_seeds, **fair},
            "summary": summary,
            "profiles": {t: {n: {k: v.tolist() for k, v in p.items()} for n, p in pr.items()}
                         for t, pr in profiles.items()},
            # the in-distribution rows are the study's (its study.json, by SHA-256 above)
            "entries": {n: [{k: (v.to_dict() if k == "options" else v) for k, v in u.items()
                             if k not in ("object", "in_rows")} for u in us]
                        for n, us in entries.items()},
            "wall_time_s": round(time.perf_counter() - t0, 1),
            "provenance": provenance(conditions)})
    print(f"wrote {display_path(out / 'heldout.md')}, heldout.json, heldout.csv, profiles.png "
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
    p.add_argument("--add", nargs="+", default=None, metavar="NAME=WHAT",
                   help="newcomers: NAME=gains.json[,...] (a registered kind's gains), "
                        "NAME=GLOB.zip (SB3 zips with a fohflc-gym record), NAME=MODULE:ATTR "
                        "(a predict policy from your module: its code runs) or NAME=EXPORT_DIR "
                        "(fohflc export's C folder); required without --heldout")
    p.add_argument("--heldout", action="store_true",
                   help="instead of the scorecard: every entry of the study acting at "
                        "--heldout-period (tuned kinds, learned models, the newcomers) on the "
                        "held-out family, beside its records on the 16 scenarios; writes "
                        + ", ".join(HELDOUT_FILES))
    p.add_argument("--heldout-period", type=float, default=1e-2, metavar="S",
                   help="the control period of the held-out comparison [s] (the learned "
                        "policies')")
    p.add_argument("--heldout-noise-seeds", type=int, default=HELDOUT_NOISE_SEEDS, metavar="N",
                   help="noise seeds (episodes) per held-out scenario")
    p.add_argument("--activity-budget", default=None, metavar="NAME",
                   help="with --heldout on a fair study's folder (fohflc study fair), required: "
                        "the activity budget (one of its activity_budgets, e.g. quiet, "
                        "moderate, brisk) whose designs are judged; not for a deployment study")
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
