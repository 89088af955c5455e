"""How robust is robust: tuned controllers under model errors far past the paper's +-5 percent.

The paper tests robustness only at +-5 % of m1, m2, b11, b21 (Table 5) and with one
disturbance, 1.0 sin(25 t) N m (Table 6). This study tunes every compiled controller kind
(FOHFLC, IOHFLC, PID, computed torque and PD + gravity compensation on the designer's model) on
the nominal scenario with cuckoo search over several seeds, then evaluates each tuned controller
while one model error at a time grows well past that range, the rest nominal (`SWEEPS`):
the payload mass, the link masses and inertias together, the joint frictions together, and the
amplitude of the disturbance on both links. The model-based kinds keep their designer's model;
computed torque is also run with the exact model of each perturbed scenario, the *oracle*
(labelled as such; it is not a controller one can build). In sampled timing the shipped
learned policies (at their 10 ms) and an untuned NMPC join.

Per controller and sweep it reports the COF against the error (median over seeds with a 95 %
interval), the degradation COF(error) / COF(nominal) and the break point: the first error,
going out from nominal in each direction, at which the COF exceeds `BREAK_RATIO` times
the controller's own nominal COF or the run diverges.

    fohflc study robustness --budget quick --out runs/robustness-quick

With ``--designs-from DIR`` nothing is tuned: the sweeps run the fair study's own designs
(`fohflc.studies.fair`, its folder ``DIR``), per kind the pipeline it chose at the period and
each tuning seed's design within ``--activity-budget``, under the conditions and evaluation
noise draws it judged them with (`fair_designs`, checked before use by `verify_fair_design`),
so that the robustness answer is about the same controllers as the fair verdict:

    fohflc study robustness --designs-from docs/results/deployment/fair \
        --timing sampled --control-dt 1e-3 --out runs/robustness-fair-1e-3

Every tune is checkpointed (``tuning/``) and every tuned controller saved (``cells/``, the
records of `fohflc.studies.deployment.run_cell`, re-checked bit for bit on reuse); the
sweep evaluations are saved per controller (``sweeps/``), so ``--resume`` continues an
interrupted run.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from fohflc._labels import LABELS as ENTRY_LABELS
from fohflc._labels import NMPC_ENTRY, ORACLE
from fohflc.studies._report import with_interval
from fohflc.studies.deployment import run_cell
from fohflc.studies.toolkit import (
    CONTROLLERS,
    LEARNED,
    LEARNED_DT,
    StudyFolder,
    parse_budget,
    period_label,
    resolve_kinds,
)
from fohflc.studies.toolkit import study_scenario as _scenario
from fohflc_gym.validation import DEFAULT_TORQUE_LIMIT, TIMINGS

NMPC_HORIZON = 10


class _Labels(Mapping):
    """Display label of every entry (table, legend, text): the front ends' (`fohflc._labels`),
    the model-based baselines qualified by the model they are built on; the registered kinds
    (live: a kind registered later has one), then the oracle, the learned policies and NMPC.
    Its order fixes the colours."""

    def _entries(self) -> list[str]:
        from fohflc_gym.control import KINDS

        return [*KINDS, ORACLE, "sac", "ppo", "residual-sac", NMPC_ENTRY]

    def __getitem__(self, e: str) -> str:
        from fohflc_gym.control import KINDS

        if e not in self._entries():
            raise KeyError(e)
        if e == NMPC_ENTRY:
            return f"{ENTRY_LABELS[NMPC_ENTRY]} (designer's model, untuned)"
        if e in KINDS and KINDS[e].baseline:
            return f"{ENTRY_LABELS[e]} (designer's model)"
        return ENTRY_LABELS[e]

    def __iter__(self) -> Iterator[str]:
        return iter(self._entries())

    def __len__(self) -> int:
        return len(self._entries())


LABELS: Mapping[str, str] = _Labels()
#: A break: the COF above this many times the controller's own nominal COF (or divergence).
BREAK_RATIO = 10.0
#: Profile handed to `fohflc.studies.deployment.run_cell` in sampled timing: sampling
#: alone (no encoder, noise, delay or slew limit), i.e. an ideal deployment.
PROFILE = "ideal"
#: The disturbance the sweep scales: Table 6's 1.0 sin(25 t) N m, here on both links.
DIST_AMPLITUDE = 1.0
DIST_OMEGA = 25.0

#: Each sweep: the factors (1, or 0 for the disturbance, is nominal), the factor that is
#: nominal, the factors the paper tested (marked on the plots) and what is scaled.
SWEEPS: dict[str, dict[str, Any]] = {
    "payload": {"factors": (0.0, 0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 1.75, 2.0), "nominal": 1.0,
                "paper": (), "what": "payload mass (every level of the Fig. 2 staircase)"},
    "links": {"factors": (0.7, 0.8, 0.9, 0.95, 1.0, 1.05, 1.1, 1.2, 1.3), "nominal": 1.0,
              "paper": (0.95, 1.05), "what": "link masses and inertias m1, m2, I11, I22"},
    "friction": {"factors": (0.5, 0.67, 0.8, 0.95, 1.0, 1.05, 1.25, 1.5, 2.0), "nominal": 1.0,
                 "paper": (0.95, 1.05), "what": "joint frictions b11, b21"},
    "disturbance": {"factors": (0.0, 0.5, 1.0, 2.0, 3.0, 4.0), "nominal": 0.0, "paper": (1.0,),
                    "what": f"amplitude of {DIST_AMPLITUDE:g} sin({DIST_OMEGA:g} t) N m on both "
                            "links"},
}
LINK_FIELDS = ("m1", "m2", "I11", "I22")
FRICTION_FIELDS = ("b11", "b21")
OUT_FILES = ("study.json", "report.md", "robustness.png", "cof.csv")


# -- the perturbed scenarios ---------------------------------------------------------------------

def perturbed(sweep: str, factor: float, base) -> Any:
    """``base`` (a `fohflc_gym.scenarios.Scenario`) with one model error: ``sweep``'s
    quantity times ``factor``, everything else as in ``base``."""
    from fohflc_gym.disturbance import Disturbance

    f = float(factor)
    name = f"{sweep} x{f:g}"
    if sweep == "payload":
        pay = dataclasses.replace(base.payload, values=tuple(v * f for v in base.payload.values))
        return base.replace(name=name, payload=pay)
    if sweep in ("links", "friction"):
        fields = LINK_FIELDS if sweep == "links" else FRICTION_FIELDS
        plant = dataclasses.replace(base.plant, **{k: getattr(base.plant, k) * f for k in fields})
        return base.replace(name=name, plant=plant)
    if sweep == "disturbance":
        return base.replace(name=name,
                            disturbance=Disturbance(DIST_AMPLITUDE * f, DIST_OMEGA, (1, 2)))
    raise ValueError(f"unknown sweep {sweep!r}; one of {list(SWEEPS)}")


def sweep_scenarios(sweep: str, duration: float | None) -> list:
    """The perturbed scenarios of ``sweep``, one per factor, on the (shortened) nominal."""
    base = _scenario("nominal", duration)
    return [perturbed(sweep, f, base) for f in SWEEPS[sweep]["factors"]]


# -- break points and summaries (pure numbers) ---------------------------------------------------

def break_points(factors, nominal: float, degradation, diverged,
                 ratio: float = BREAK_RATIO) -> dict:
    """The break point in each direction from ``nominal``.

    Parameters
    ----------
    factors : sequence of float
        The error magnitudes of a sweep (``nominal`` among them or not).
    nominal : float
        The magnitude of no error.
    degradation : sequence of float
        COF(error) / COF(nominal) at each factor (here the median over seeds).
    diverged : sequence of bool
        Whether the run at each factor diverged (here: the median run, i.e. most seeds).
    ratio : float
        A degradation above this is a break.

    Returns
    -------
    dict
        ``{"below": ..., "above": ...}`` (factors below and above nominal): ``None`` where
        the sweep has no factor on that side, else ``{"factor": f, "reason": "diverged" |
        "cof > 10x nominal"}`` for the factor nearest to nominal that breaks, or
        ``{"factor": None, "reason": "none in range"}``.
    """
    f = np.asarray(factors, dtype=float)
    d = np.asarray(degradation, dtype=float)
    div = np.asarray(diverged, dtype=bool)
    if not (f.shape == d.shape == div.shape and f.ndim == 1):
        raise ValueError("factors, degradation and diverged must be 1-D of one length")
    out: dict[str, dict | None] = {}
    for side, mask, order in (("below", f < nominal, -1), ("above", f > nominal, 1)):
        idx = np.flatnonzero(mask)
        if idx.size == 0:
            out[side] = None
            continue
        idx = idx[np.argsort(order * f[idx], kind="stable")]  # nearest to nominal first
        out[side] = {"factor": None, "reason": "none in range"}
        for i in idx:
            if div[i] or not d[i] <= ratio:
                out[side] = {"factor": float(f[i]),
                             "reason": "diverged" if div[i] else f"cof > {ratio:g}x nominal"}
                break
    return out


def interval(values, reps: int) -> tuple[tuple[float, float, float], str]:
    """Median over runs with its interval: a 95 % stratified bootstrap (one task) for 3 runs or
    more, else the min-max band (a single run: the point)."""
    from fohflc_gym import stats

    v = np.asarray(values, dtype=float)
    if v.size >= 3:
        return stats.stratified_bootstrap_ci(v, "median", reps), "bootstrap"
    return (float(np.median(v)), float(v.min()), float(v.max())), (
        "min-max" if v.size > 1 else "single run")


def summarise_entry(recs: list[dict], sweeps: list[str], reps: int) -> dict:
    """Per sweep: COF median and interval per factor, per-seed degradation and its median,
    divergences, the break points and the worst degradation, of one entry's runs ``recs``."""
    nom = np.array([r["nominal"]["cof"] for r in recs])
    out = {}
    for sw in sweeps:
        spec = SWEEPS[sw]
        rows = [r["sweeps"][sw]["rows"] for r in recs]
        cof = np.array([[x["cof"] for x in rr] for rr in rows])          # (runs, factors)
        div = np.array([[x["diverged"] for x in rr] for rr in rows])
        deg = cof / nom[:, None]
        med_deg = np.median(deg, axis=0)
        div_major = div.sum(axis=0) * 2 > len(recs)
        ci, how = zip(*(interval(cof[:, j], reps) for j in range(cof.shape[1])), strict=True)
        worst = int(np.argmax(med_deg))
        paper = [j for j, f in enumerate(spec["factors"]) if f in spec["paper"]]
        out[sw] = {
            "factors": list(spec["factors"]), "cof": [list(c) for c in ci],
            "interval": how[0], "cof_values": cof.tolist(), "degradation": med_deg.tolist(),
            "degradation_values": deg.tolist(), "diverged_runs": div.sum(axis=0).tolist(),
            "runs": len(recs),
            "break": break_points(spec["factors"], spec["nominal"], med_deg, div_major),
            "worst_degradation": {"factor": spec["factors"][worst],
                                  "degradation": float(med_deg[worst])},
            "paper_degradation": (None if not paper else
                                  float(max(med_deg[j] for j in paper))),
        }
    return out


# -- evaluating one controller on the sweeps -----------------------------------------------------

def _classical_row(kind: str, x, sc, cfg: dict, oracle: bool) -> dict:
    from fohflc_gym.control import get_kind
    from fohflc_gym.control.model_based import EXACT
    from fohflc_gym.control.options import DEFAULT_OPTIONS
    from fohflc_gym.evaluate import evaluate_batch

    template = (dataclasses.replace(get_kind(kind).default_params, model=EXACT) if oracle
                else None)
    r = evaluate_batch(kind, np.asarray(x, dtype=float)[None, :], sc, cfg["timing"],
                       cfg["control_dt"], DEFAULT_OPTIONS, torque_limit=DEFAULT_TORQUE_LIMIT,
                       template=template)[0]
    return r.row(sc.name)


def _learned_row(policy, sc, cfg: dict) -> dict:
    from fohflc_gym.evaluate import evaluate

    # one env episode reset with seed 0 (ideal sensing: the seed draws nothing)
    return evaluate(policy, sc, timing="sampled", control_dt=cfg["control_dt"],
                    torque_limit=DEFAULT_TORQUE_LIMIT).row(sc.name)


def _nmpc_row(policy, sc, cfg: dict) -> dict:
    from agents.nmpc import evaluate_nmpc
    from fohflc_gym.evaluate import result_row

    r = evaluate_nmpc(policy, sc)
    row = result_row(sc.name, r["iae"], r["cof"], r["peak_torque"], r["effort"],
                     r["torque_variation"], r["diverged"])
    row["nmpc_failures"] = r["failures"]
    row["solve_time_median_s"] = r["solve_time"]["median"]
    return row


def _check_nominal(path: Path, rec: dict, again: dict) -> None:
    if again["cof"] != rec["nominal"]["cof"]:
        raise ValueError(f"{path} does not match a re-evaluation of its controller (COF "
                         f"{again['cof']!r} against {rec['nominal']['cof']!r}): it was edited, "
                         "or the engine changed; pass --overwrite")


def run_sweeps(entry: str, evaluate, config: dict, cfg: dict, out: Path, progress=None,
               recheck: bool = True) -> dict:
    """The nominal run and the sweeps of one controller (``evaluate(scenario) -> row``), saved
    to ``out/sweeps``; a saved record of the same ``config`` is reused (its nominal run
    re-evaluated and compared bit for bit when ``recheck``) and completed with any missing
    sweep. Every sweep's nominal point must equal the nominal run bit for bit."""
    from fohflc_gym.provenance import json_safe, write_json

    seed = config.get("seed")
    path = out / "sweeps" / (f"{entry}-{period_label(cfg['control_dt'])}"
                             + ("" if seed is None else f"-seed{seed}") + ".json")
    config = json_safe(config)  # as it was written: strict JSON, inf as "inf"
    nominal = _scenario("nominal", cfg["duration"])
    if path.exists():
        rec = json.loads(path.read_text())
        if rec.get("config") != config:
            raise ValueError(f"{path} is from another configuration of the study; pass "
                             "--overwrite to start afresh")
        if recheck:
            _check_nominal(path, rec, evaluate(nominal))
    else:
        rec = {"config": config, "nominal": evaluate(nominal), "sweeps": {}}
    if progress:
        progress(1)
    changed = not path.exists()
    for sw in cfg["sweeps"]:
        scs = sweep_scenarios(sw, cfg["duration"])
        described = json.loads(json.dumps([sc.to_dict() for sc in scs]))
        old = rec["sweeps"].get(sw)
        if old is None or old["scenarios"] != described:
            rows = []
            for sc in scs:
                rows.append(evaluate(sc))
                if progress:
                    progress(1)
            rec["sweeps"][sw] = {"factors": list(SWEEPS[sw]["factors"]),
                                 "scenarios": described, "rows": rows}
            changed = True
        elif progress:
            progress(len(scs))
        j = SWEEPS[sw]["factors"].index(SWEEPS[sw]["nominal"])
        if rec["sweeps"][sw]["rows"][j]["cof"] != rec["nominal"]["cof"]:
            raise ValueError(f"{path}: the nominal point of the {sw} sweep (COF "
                             f"{rec['sweeps'][sw]['rows'][j]['cof']!r}) is not the nominal run "
                             f"({rec['nominal']['cof']!r}); pass --overwrite")
    if changed:
        write_json(path, rec)
    return rec


def _evaluation_count(cfg: dict) -> int:
    return 1 + sum(len(SWEEPS[s]["factors"]) for s in cfg["sweeps"])


def _tuned_entries(cells: dict, cfg: dict, out: Path, progress) -> dict[str, list[dict]]:
    """Sweeps of every tuned controller (and of CTC's gains with the oracle's model)."""
    runs: dict[str, list[dict]] = {}
    for kind in cfg["kinds"]:
        variants = [(kind, False)] + ([(ORACLE, True)] if kind == "ctc" else [])
        for entry, oracle in variants:
            for cell in cells[kind]:
                x = cell["tune"]["x"]
                seed = cell["config"]["seed"]
                config = {"entry": entry, "kind": kind, "oracle": oracle, "seed": seed,
                          "timing": cfg["timing"], "control_dt": cfg["control_dt"],
                          "duration": cfg["duration"], "torque_limit": DEFAULT_TORQUE_LIMIT, "x": x}

                def evaluate(sc, kind=kind, x=x, oracle=oracle):
                    return _classical_row(kind, x, sc, cfg, oracle)

                rec = run_sweeps(entry, evaluate, config, cfg, out, progress)
                if not oracle and rec["nominal"]["cof"] != cell["rows"][0]["cof"]:
                    raise ValueError(f"the sweeps of {entry} seed {seed} do not start from "
                                     "its tuned cell's nominal evaluation; pass --overwrite")
                runs.setdefault(entry, []).append(rec)
    return runs


def _policy_entries(cfg: dict, out: Path, progress) -> dict[str, list[dict]]:
    """Sweeps of the shipped learned policies and of the untuned NMPC (one run each: they are
    deterministic and not tuned here)."""
    runs: dict[str, list[dict]] = {}
    base = {"timing": cfg["timing"], "control_dt": cfg["control_dt"],
            "duration": cfg["duration"], "torque_limit": DEFAULT_TORQUE_LIMIT}
    if cfg["learned"]:
        from agents.rl.policies import load_learned

        for name in LEARNED:
            pol = None

            def evaluate(sc, name=name):
                nonlocal pol
                if pol is None:
                    pol = load_learned(name)
                return _learned_row(pol, sc, cfg)

            # float64 policies: their reproducibility is checked by the tests of agents.rl,
            # not re-run here (as in the deployment study)
            runs[name] = [run_sweeps(name, evaluate, {"entry": name, "policy": name, **base},
                                     cfg, out, progress, recheck=False)]
    if cfg["nmpc"]:
        from agents.nmpc import NMPC

        trajectory = _scenario("nominal", cfg["duration"]).trajectory
        policy = None

        def evaluate_nmpc(sc):
            nonlocal policy
            if policy is None:  # its NLP is built once; evaluate_nmpc checks the trajectory
                policy = NMPC(cfg["control_dt"], horizon=NMPC_HORIZON,
                              torque_limit=DEFAULT_TORQUE_LIMIT, trajectory=trajectory)
            return _nmpc_row(policy, sc, cfg)

        config = {"entry": NMPC_ENTRY, "horizon": NMPC_HORIZON, "weights": "default",
                  "model": "designer's model (default)", **base}
        # an NMPC episode costs hundreds of solves: a saved one is not re-run
        runs[NMPC_ENTRY] = [run_sweeps(NMPC_ENTRY, evaluate_nmpc, config, cfg, out, progress,
                                       recheck=False)]
    return runs


# -- the fair study's own designs (--designs-from) ------------------------------------------------

#: The activity budget whose designs ``--designs-from`` sweeps by default: the fair study's
#: middle one (`fohflc.studies.fair.ACTIVITY_BUDGETS`).
FAIR_ACTIVITY_BUDGET = "moderate"


def _sha256(path: Path) -> str:
    import hashlib

    return hashlib.sha256(path.read_bytes()).hexdigest()


def fair_designs(folder: str | Path, period: float | None, activity_budget: str,
                 kinds: list[str] | None, flag: str = "--designs-from") -> dict:
    """The designs a fair study (`fohflc.studies.fair`) chose at ``period`` under
    ``activity_budget``, each tuning seed's, read and checked before any simulation.

    Per kind: the pipeline the study chose at that period (``study.json``'s
    ``pipelines_chosen``, else the one pipeline with cells at the study's budget, not the
    screening's), its cell of every tuning seed (``cells/<kind>-<period>-<pipeline>-b<budget>-
    seed<s>.json``), whose configuration must be the one `fohflc.studies.fair.cell_config`
    gives today from the study's configuration, and the cell's design under the budget.

    Parameters
    ----------
    folder : path
        The fair study's folder (its ``study.json`` and ``cells/``).
    period : float or None
        Control period [s] (None: the continuous reference).
    activity_budget : str
        A name of the study's activity budgets.
    kinds : list of str or None
        Controller kinds, all among the study's (None: the study's kinds).
    flag : str
        The option that named ``folder``, as the refusals name it (the held-out scorecard's
        is ``--study``).

    Returns
    -------
    dict
        ``folder`` (as `fohflc_gym.provenance.display_path` writes it), ``study_sha256`` (of
        its ``study.json``), ``fair_config`` (the study's configuration), ``period``,
        ``activity_budget``, ``activity`` [N m/s], ``kinds``, and ``cells``: kind -> one
        entry per seed (``seed``, ``pipeline``, ``path``, ``sha256`` of the cell file,
        ``design``: its record under the budget, ``tune``: the cell's).

    Raises
    ------
    ValueError
        One line naming the flag: not a fair study's folder, a period it did not run, a budget
        it does not have, a kind it did not tune, a missing cell, a cell of another
        configuration, a kind with no design under the budget (naming the seeds short of it).
    """
    from fohflc.studies import fair
    from fohflc_gym.provenance import display_path, json_safe

    root = Path(folder)
    try:
        st = json.loads((root / "study.json").read_text())
    except (OSError, ValueError):
        st = None
    if not isinstance(st, dict) or st.get("study") != "fair" or \
            not isinstance(st.get("config"), dict) or not (root / "cells").is_dir():
        raise ValueError(f"{flag} {root}: not a fair study folder (a study.json of "
                         "`fohflc study fair` and its cells/)")
    fcfg = st["config"]
    if period is not None and period not in fcfg["periods"]:
        ran = ", ".join(f"{q:g} s" for q in fcfg["periods"])
        raise ValueError(f"--control-dt {period:g}: the fair study in {root} ran at {ran} "
                         "and continuous time")
    budgets = fcfg["activity_budgets"]
    if activity_budget not in budgets:
        raise ValueError(f"--activity-budget {activity_budget!r}: the fair study in {root} has "
                         f"the budgets {list(budgets)}")
    kinds = list(fcfg["kinds"]) if kinds is None else list(kinds)
    bad = [k for k in kinds if k not in fcfg["kinds"]]
    if bad:
        raise ValueError(f"--kinds {' '.join(bad)}: the fair study in {root} tuned "
                         f"{list(fcfg['kinds'])}")
    recorded = st.get("pipelines_chosen") or {}
    lab = period_label(period)
    cells: dict[str, list[dict]] = {}
    for kind in kinds:
        pipe = recorded.get(f"{kind}-{lab}")
        if pipe is None:  # a record without the choice: the pipeline that has budget cells
            found = [n for n in fcfg["pipelines"] if any(
                (root / "cells" / f"{fair.cell_key(kind, period, n, s, fcfg['budget'])}.json"
                 ).is_file() for s in fcfg["seeds"])]
            if len(found) != 1:
                raise ValueError(f"{flag} {root}: {kind} at {lab} has cells of "
                                 f"{len(found)} pipelines at budget {fcfg['budget']} "
                                 f"({found}) and study.json records no choice")
            pipe = found[0]
        paths = {s: root / "cells" / f"{fair.cell_key(kind, period, pipe, s, fcfg['budget'])}"
                 ".json" for s in fcfg["seeds"]}
        missing = [s for s, q in paths.items() if not q.is_file()]
        if missing:
            raise ValueError(f"{flag} {root}: no cell of {kind} at {lab} ({pipe}) for "
                             f"seeds {missing}")
        entries, short = [], []
        for s, q in paths.items():
            rec = json.loads(q.read_text())
            want = json_safe(fair.cell_config(kind, period, pipe, s, fcfg["budget"], fcfg))
            if rec.get("config") != want:
                raise ValueError(f"{flag}: {q} is not the cell the fair study's "
                                 "configuration makes today (edited, or another version of "
                                 "the study)")
            d = rec["designs"].get(activity_budget)
            if d is None:
                short.append(s)
                continue
            entries.append({"seed": s, "pipeline": pipe, "path": q, "sha256": _sha256(q),
                            "design": d, "tune": rec["tune"]})
        if short:
            raise ValueError(f"--activity-budget {activity_budget}: {kind} at {lab} has no "
                             f"design within {budgets[activity_budget]:g} N m/s for seeds "
                             f"{short} of the fair study in {root}")
        cells[kind] = entries
    return {"folder": display_path(root), "study_sha256": _sha256(root / "study.json"),
            "fair_config": fcfg, "period": period,
            "activity_budget": activity_budget, "activity": float(budgets[activity_budget]),
            "kinds": kinds, "cells": cells}


def _mean_row(name: str, rows: list[dict]) -> dict:
    """One seed's row on a scenario: the mean over its noise draws of every number
    (diverged: any draw diverged), the draws' own rows under ``draws``."""
    out: dict[str, Any] = {"scenario": name}
    for k in rows[0]:
        if k in ("scenario", "diverged"):
            continue
        out[k] = float(np.mean([r[k] for r in rows]))
    out["diverged"] = any(r["diverged"] for r in rows)
    out["diverged_draws"] = sum(bool(r["diverged"]) for r in rows)
    out["draws"] = rows
    return out


def verify_fair_design(kind: str, entry: dict, source: dict,
                       flag: str = "--designs-from") -> None:
    """Re-evaluate ``entry``'s design (a `fair_designs` cell) on the nominal scenario under its
    first evaluation draw, as `fohflc.studies.fair.run_cell` re-checks a saved cell, and
    compare with the cell's judged row bit for bit (every number of it).

    Parameters
    ----------
    kind : str
        The design's controller kind.
    entry : dict
        One of ``source["cells"][kind]``.
    source : dict
        `fair_designs`'s result.
    flag : str
        The option that named the fair study's folder, as the refusal names it.

    Raises
    ------
    ValueError
        The re-evaluation differs from the record.
    """
    from fohflc.studies import fair
    from fohflc_gym.provenance import json_safe

    fcfg = source["fair_config"]
    nom = fcfg["scenarios"].index("nominal")
    d = entry["design"]
    again = fair.judge(kind, np.array([d["x"]]), source["period"], entry["pipeline"],
                       entry["seed"], {**fcfg, "noise_draws": 1}, ["nominal"])[0][0][0]
    if json_safe(again) != d["rows"][nom][0]:  # every number of the row, bit for bit
        raise ValueError(f"{flag}: {entry['path']} does not match a re-evaluation of "
                         f"its {source['activity_budget']} design (COF {again['cof']!r} "
                         f"against {d['rows'][nom][0]['cof']!r}): it was edited, or the engine "
                         "changed")


def _fair_entries(source: dict, cfg: dict, out: Path, progress) -> dict[str, list[dict]]:
    """Sweeps of the fair study's designs (and of CTC's with the oracle's model): each seed's
    design under its cell's conditions (profile, period, pipeline) and on its evaluation noise
    draws (`fohflc.studies.fair.draw_seed`), a row per scenario the mean over the draws; every
    draw's nominal row must equal the cell's judged one bit for bit."""
    from fohflc.studies import fair
    from fohflc_gym.control import get_kind
    from fohflc_gym.control.model_based import EXACT
    from fohflc_gym.provenance import json_safe

    fcfg = source["fair_config"]
    period = source["period"]
    nom = fcfg["scenarios"].index("nominal")
    runs: dict[str, list[dict]] = {}
    for kind in cfg["kinds"]:
        variants = [(kind, False)] + ([(ORACLE, True)] if kind == "ctc" else [])
        for entry, oracle in variants:
            template = (dataclasses.replace(get_kind(kind).default_params, model=EXACT)
                        if oracle else None)
            for cell in source["cells"][kind]:
                d, seed, pipe = cell["design"], cell["seed"], cell["pipeline"]
                config = {"entry": entry, "kind": kind, "oracle": oracle, "seed": seed,
                          "timing": cfg["timing"], "control_dt": cfg["control_dt"],
                          "duration": cfg["duration"], "torque_limit": DEFAULT_TORQUE_LIMIT,
                          "x": d["x"], "profile": fcfg["profile"] if period is not None
                          else None, "pipeline": pipe,
                          "pipeline_fields": fcfg["pipelines"][pipe],
                          "activity_budget": source["activity_budget"],
                          "noise_seeds": [fair.draw_seed(seed, r)
                                          for r in range(fair.n_draws(fcfg, period))],
                          "source": {"cell": cell["path"].name, "sha256": cell["sha256"]}}

                def evaluate(sc, kind=kind, x=d["x"], seed=seed, pipe=pipe, template=template):
                    rows = fair.judge(kind, np.array([x]), period, pipe, seed, fcfg, [sc],
                                      template=template)[0][0]
                    return _mean_row(sc.name, rows)

                rec = run_sweeps(entry, evaluate, config, cfg, out, progress)
                if not oracle and json_safe(rec["nominal"]["draws"]) != d["rows"][nom]:
                    raise ValueError(f"the sweeps of {entry} seed {seed} do not start from "
                                     f"its fair cell's judged nominal rows ({cell['path'].name})"
                                     "; pass --overwrite")
                runs.setdefault(entry, []).append(rec)
    return runs


# -- the report -----------------------------------------------------------------------------------

def _factor(f: float | None, nominal: float) -> str:
    if f is None:
        return "none in range"
    if nominal == 0.0:
        return f"x{f:g}"
    return f"x{f:g} ({100 * (f - nominal):+.0f} %)"


def _break_text(b: dict | None, nominal: float) -> str:
    if b is None:
        return "–"
    if b["factor"] is None:
        return "none in range"
    return f"{_factor(b['factor'], nominal)}, {b['reason']}"


def _buildable(entries) -> list[str]:
    return [e for e in entries if e != ORACLE]


def answer(summary: dict, cfg: dict) -> str:
    """The short answer, generated from the numbers of ``summary`` (entry -> sweep -> ...)."""
    entries = list(summary)
    build = _buildable(entries)
    parts = [f"Degradation is each controller's COF under the error over its own nominal COF "
             f"(median over its runs); a break is the first error, going out from nominal, at "
             f"which that exceeds {BREAK_RATIO:g}x or the median run diverges. The ranking "
             f"is over the controllers one can build (the CTC oracle, which knows the exact "
             f"model, is reported apart)."]
    worst: dict[str, list[float]] = {e: [] for e in build}
    for sw in cfg["sweeps"]:
        spec = SWEEPS[sw]
        w = {e: summary[e][sw]["worst_degradation"] for e in entries}
        for e in build:
            worst[e].append(w[e]["degradation"])
        least = _tied_best(build, {e: w[e]["degradation"] for e in build})
        most = max(build, key=lambda e: w[e]["degradation"])
        fs = spec["factors"]
        text = (f"**{sw}** ({spec['what']}, x{min(fs):g} to x{max(fs):g}): "
                f"{_names(least)} {'degrade' if len(least) > 1 else 'degrades'} least (at "
                f"worst {w[least[0]]['degradation']:.3g}x {'their' if len(least) > 1 else 'its'}"
                f" nominal COF, at {_factor(w[least[0]]['factor'], spec['nominal'])})")
        if most not in least:
            text += (f", {LABELS[most]} most ({w[most]['degradation']:.3g}x, at "
                     f"{_factor(w[most]['factor'], spec['nominal'])})")
        lows = []
        for j in (j for j in (0, len(fs) - 1) if fs[j] != spec["nominal"]):
            cof_at = {e: summary[e][sw]["cof"][j][0] for e in build}
            best = min(build, key=cof_at.__getitem__)
            lows.append(f"at x{fs[j]:g} the lowest COF is {LABELS[best]}'s "
                        f"({summary[best][sw]['cof'][j][0]:.3g})")
        if lows:
            text += "; " + " and ".join(lows)
        broken, whole = [], []
        for e in entries:
            b = summary[e][sw]["break"]
            sides = []
            for side in ("below", "above"):
                if b[side] is None or b[side]["factor"] is None:
                    continue
                txt = f"{side} nominal at {_break_text(b[side], spec['nominal'])}"
                # a relative break need not be a bad COF: say so when it is still the best
                j = fs.index(b[side]["factor"])
                here = {o: summary[o][sw]["cof"][j][0] for o in entries}
                if min(here, key=here.__getitem__) == e and len(entries) > 1:
                    txt += f" (yet the lowest COF there, {here[e]:.3g})"
                sides.append(txt)
            if sides:
                broken.append(f"{LABELS[e]} breaks " + " and ".join(sides))
            else:
                whole.append(e)
        if whole:
            broken.append(f"{'No' if not broken else 'no'} break in range for {_names(whole)}")
        parts.append(text + ". " + "; ".join(broken) + ".")
    marks = [(e, sw, summary[e][sw]["paper_degradation"]) for e in build for sw in cfg["sweeps"]
             if summary[e][sw]["paper_degradation"] is not None]
    if marks:
        e, sw, v = max(marks, key=lambda t: t[2])
        parts.append(f"At the paper's own test points (the +-5 % analogues of links and "
                     f"friction, the {DIST_AMPLITUDE:g} N m disturbance on both links) the "
                     f"largest degradation of any buildable controller is {v:.3g}x "
                     f"({LABELS[e]}, {sw}).")
    if len(build) > 1 and cfg["sweeps"]:
        gm = {e: float(np.exp(np.mean(np.log(v)))) for e, v in worst.items()}
        rank = sorted(build, key=gm.__getitem__)
        least = _tied_best(build, gm)
        verb = "degrade least (equal to 3 significant figures)" if len(least) > 1 else (
            "degrades least")
        parts.append(f"Over the {len(cfg['sweeps'])} sweep(s) (geometric mean of the worst "
                     "degradations): " + ", ".join(f"{LABELS[e]} {gm[e]:.3g}x" for e in rank)
                     + f"; {_names(least)} {verb}. These are medians over "
                     f"{len(cfg['seeds'])} tuning seed(s); the tables give their spread.")
    return "\n\n".join(parts)


def _tied_best(keys, value: dict) -> list:
    """The keys of the smallest value, with those equal to it at 3 significant figures."""
    best = min(keys, key=value.__getitem__)
    return [best] + [k for k in keys if k != best and f"{value[k]:.3g}" == f"{value[best]:.3g}"]


def _names(keys) -> str:
    labels = [LABELS[k] for k in keys]
    return labels[0] if len(labels) == 1 else ", ".join(labels[:-1]) + " and " + labels[-1]


def report_markdown(summary: dict, cells: dict, cfg: dict, answer_text: str) -> str:
    seeds = cfg["seeds"]
    how = ("median over tuning seeds with a 95 % stratified-bootstrap interval "
           f"(fohflc_gym.stats, {cfg['reps']} replicates)" if len(seeds) >= 3 else
           "median over tuning seeds with the min-max band (fewer than 3 seeds)")
    timing = ("continuous time (the paper's world)" if cfg["timing"] == "continuous" else
              f"sampled at {cfg['control_dt']:g} s (zero-order hold, ideal sensing)")
    if cfg.get("designs_from"):
        how = ("median over tuning seeds (a seed's COF at each error: the mean over its noise "
               "draws) with a 95 % stratified-bootstrap interval over the seeds "
               f"(fohflc_gym.stats, {cfg['reps']} replicates)" if len(seeds) >= 3 else
               "median over tuning seeds (a seed's COF at each error: the mean over its noise "
               "draws) with the min-max band (fewer than 3 seeds)")
        timing = ("in continuous time (ideal sensing)" if cfg["timing"] == "continuous" else
                  f"sampled at {cfg['control_dt']:g} s under the `{cfg['profile']}` profile")
        origin = (f"Every controller kind's design from the fair study in "
                  f"`{cfg['designs_from']}` (`fohflc study fair`: NSGA-II fronts of COF and "
                  f"torque activity on the nominal scenario, {cfg['budget']} evaluations per "
                  f"tune, seeds {seeds}): each seed's design within the "
                  f"`{cfg['activity_budget']}` activity budget ({cfg['activity']:g} N m/s), "
                  f"{timing}, in the measurement pipeline the fair study chose per kind ("
                  + ", ".join(f"{ENTRY_LABELS.get(k, k)} `{v}`"
                              for k, v in cfg["pipelines"].items())
                  + f"), with the {DEFAULT_TORQUE_LIMIT:g} N m torque limit, on the "
                  f"{cfg['noise_draws']} evaluation noise draw(s) the fair study judged it on "
                  f"(seeds {cfg['eval_noise']})")
    else:
        origin = (f"Every controller kind tuned on the nominal scenario by cuckoo search "
                  f"({cfg['budget']} evaluations per tune, seeds {seeds}), in {timing} with "
                  f"the {DEFAULT_TORQUE_LIMIT:g} N m torque limit")
    lines = ["# Robustness study: how robust is robust?", "",
             origin
             + ("" if cfg["duration"] is None else f", every scenario shortened to "
                f"{cfg['duration']:g} s") + ". Each tuned controller is then evaluated while "
             "one model error grows, the rest nominal. The model-based controllers keep their "
             "designer's model (Table 1, a constant 0.354365 kg payload): they do not learn "
             "the error. **CTC (oracle: exact model)** runs CTC's tuned gains with the exact "
             "model of every perturbed scenario; it is a reference, not a controller one can "
             "build.", "",
             f"Intervals: {how}. " + (
                 "The fair study's NMPC designs and learned entries are not swept here."
                 if cfg.get("designs_from") else
                 "The learned policies and NMPC (if present) are single deterministic runs: "
                 "no interval."), "",
             "Marked points: the paper's Table 5 scales m1 and m2 (not the inertias) and b11, "
             "b21 by +-5 %; the links sweep scales m1, m2, I11 and I22 together, so its x0.95 "
             "and x1.05 are the analogue of Table 5's m1m2 rows, the friction sweep's those of "
             "its b11b21 rows. The disturbance sweep's x1 is Table 6's dist-both scenario "
             f"({DIST_AMPLITUDE:g} sin({DIST_OMEGA:g} t) N m on both links). The paper does "
             "not perturb the payload.", "", "## Answer", "", answer_text, "",
             "## Degradation and break points", "",
             f"Degradation: COF(error) / COF(nominal) per run, median over runs. Break: the "
             f"error nearest to nominal, in each direction, at which it exceeds "
             f"{BREAK_RATIO:g}x or the median run diverges.", "",
             "| sweep | controller | nominal COF | degradation at the paper's marks | worst "
             "degradation | break below nominal | break above nominal |",
             "|---|---|---|---|---|---|---|"]
    for sw in cfg["sweeps"]:
        nomf = SWEEPS[sw]["nominal"]
        for e, s in summary.items():
            d = s[sw]
            j = d["factors"].index(nomf)
            pd = "–" if d["paper_degradation"] is None else f"{d['paper_degradation']:.3g}x"
            wd = d["worst_degradation"]
            lines.append(f"| {sw} | {LABELS[e]} | {d['cof'][j][0]:.4g} | {pd} | "
                         f"{wd['degradation']:.3g}x at {_factor(wd['factor'], nomf)} | "
                         f"{_break_text(d['break']['below'], nomf)} | "
                         f"{_break_text(d['break']['above'], nomf)} |")
    for sw in cfg["sweeps"]:
        spec = SWEEPS[sw]
        fs = spec["factors"]
        head = [f"x{f:g}" + (" (nominal)" if f == spec["nominal"] else
                             " (paper)" if f in spec["paper"] else "") for f in fs]
        lines += ["", f"## {sw}: COF against {spec['what']}", "",
                  "Median [95 % interval or band]; `(k/n div)`: k of n runs diverged (COF = "
                  "divergence penalty).", "",
                  "| controller | " + " | ".join(head) + " |", "|---|" + "---|" * len(fs)]
        for e, s in summary.items():
            d = s[sw]
            vals = []
            for j in range(len(fs)):
                c = d["cof"][j]
                txt = f"{c[0]:.3g}" if d["runs"] == 1 else with_interval(c)
                if d["diverged_runs"][j]:
                    txt += f" ({d['diverged_runs'][j]}/{d['runs']} div)"
                vals.append(txt)
            lines.append(f"| {LABELS[e]} | " + " | ".join(vals) + " |")
    lines += ["", "## Tuned gains (the seed with the lowest tuning COF)", ""]
    for kind in cfg["kinds"]:
        best = min(cells[kind], key=lambda r: r["tune"]["fun"])
        names = list(best["tune"]["params"])
        lines += [f"### {LABELS[kind]}", "",
                  "| seed | tuning COF | " + " | ".join(names) + " |",
                  "|---|---|" + "---|" * len(names),
                  f"| {best['config']['seed']} | {best['tune']['fun']:.4g} | " + " | ".join(
                      f"{best['tune']['params'][n]:.4g}" for n in names) + " |", ""]
    lines += ["![COF against each model error](robustness.png)", ""]
    return "\n".join(lines) + "\n"


def cof_csv(runs: dict[str, list[dict]], cfg: dict) -> str:
    """``cof.csv``: one line per (entry, run, sweep, factor) of ``runs`` (entry -> its runs,
    each with ``config``, ``nominal`` and ``sweeps``), numbers as Python's shortest exact
    repr; an untuned entry's seed is left empty."""
    lines = ["timing,entry,label,seed,sweep,factor,scenario,iae1,iae2,cof,degradation,diverged"]
    for e, recs in runs.items():
        for rec in recs:
            seed = rec["config"].get("seed", "")
            for sw in cfg["sweeps"]:
                for f, r in zip(SWEEPS[sw]["factors"], rec["sweeps"][sw]["rows"], strict=True):
                    lines.append(f"{period_label(cfg['control_dt'])},{e},\"{LABELS[e]}\","
                                 f"{seed},{sw},{f!r},{r['scenario']},{r['iae1']!r},"
                                 f"{r['iae2']!r},{r['cof']!r},"
                                 f"{r['cof'] / rec['nominal']['cof']!r},{int(r['diverged'])}")
    return "\n".join(lines) + "\n"


def plot_robustness(summary: dict, cfg: dict, path: Path) -> Path:
    """One panel per sweep: COF (log) against the error factor, one colour per controller in
    every panel, the interval as a band; the paper's test points as vertical dotted lines,
    nominal as a thin line; a diverged median as a cross at the top of the panel."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    from fohflc_gym.control import KINDS
    from fohflc_gym.plots import controller_colors

    entries = list(summary)
    colors = controller_colors(list(LABELS))  # the same colours whichever entries ran
    sweeps = cfg["sweeps"]
    fig = Figure(figsize=(4.3 * len(sweeps), 4.6), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(sweeps)))
    for ax, sw in zip(axes, sweeps, strict=True):
        spec = SWEEPS[sw]
        x = np.array(spec["factors"])
        ok = [np.array(summary[e][sw]["cof"])[~_diverged_mask(summary[e][sw])] for e in entries]
        finite = np.concatenate([v[:, 0] for v in ok] + [np.empty(0)])
        finite = finite[finite > 0] if np.any(finite > 0) else np.array([1.0])
        top = float(finite.max()) * 10.0
        bottom = float(finite.min()) / 3.0
        for e in entries:
            d = summary[e][sw]
            c = np.array(d["cof"])
            div = _diverged_mask(d)
            y = np.where(div, top, c[:, 0])
            style = {"color": colors[e], "label": LABELS[e],
                     "ls": "--" if e == ORACLE else (":" if e not in KINDS else "-"),
                     "marker": "o" if e in KINDS or e == ORACLE else "s", "ms": 3.5}
            ax.plot(x, y, **style)
            if d["runs"] > 1:
                ax.fill_between(x, np.minimum(c[:, 1], top), np.minimum(c[:, 2], top),
                                color=colors[e], alpha=0.15, lw=0)
            if div.any():
                ax.plot(x[div], y[div], "x", color=colors[e], ms=9, mew=2)
        for f in spec["paper"]:
            ax.axvline(f, color="0.4", ls=":", lw=1.2)
        ax.axvline(spec["nominal"], color="k", lw=0.6)
        ax.set_yscale("log")
        ax.set_ylim(bottom, top * 1.5)
        ax.set_xlabel(f"{sw}: x factor")
        ax.set_title(spec["what"], fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
    band = ("95 % bootstrap interval" if len(cfg["seeds"]) >= 3 else "min-max band")
    axes[0].set_ylabel(f"COF (median over seeds, {band})")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=min(6, len(labels)),
               fontsize=8, title="dotted verticals: the paper's test points (±5 % analogues, "
               "Table 6's 1 N m); x at the top: the median run diverged", title_fontsize=8)
    fig.savefig(path, dpi=120)
    return path


def _diverged_mask(d: dict) -> np.ndarray:
    """Factors at which most of an entry's runs diverged."""
    return np.array(d["diverged_runs"]) * 2 > d["runs"]


# -- the whole study ------------------------------------------------------------------------------

def _choices(flag: str, values, allowed) -> list[str]:
    values = list(dict.fromkeys(values))
    bad = [v for v in values if v not in allowed]
    if bad or not values:
        raise ValueError(f"{flag} must name some of {list(allowed)}, got {bad or values}")
    return [v for v in allowed if v in values]


@dataclasses.dataclass(frozen=True)
class RobustnessConfig:
    """The configuration of a robustness study run, as `check_args` builds it.

    What ``--resume`` compares, and the ``config`` a ``study.json`` records. Its checks are
    `check_args`'s, which name the flags.

    Parameters
    ----------
    budget : int
        Evaluations per tune (`fohflc.studies.toolkit.parse_budget`).
    seeds : tuple of int
        Tuning seeds.
    timing : str
        ``"continuous"`` or ``"sampled"``.
    control_dt : float or None
        The control period [s] of sampled timing (None: continuous).
    kinds : tuple of str
        The tuned controller kinds, in registration order (`fohflc_gym.control.KINDS`).
    sweeps : tuple of str
        The model errors swept, in the order of `SWEEPS`.
    duration : float or None
        Scenario duration [s] (None: the scenarios' own).
    reps : int
        Bootstrap replicates.
    learned : bool
        The shipped learned policies join (sampled at their 10 ms only).
    nmpc : bool
        An untuned NMPC joins (sampled timing only).
    design_space : str
        Where the cells are tuned: ``"paper"`` (the layout's box) or ``"fair"`` (each kind's
        registered `fohflc_gym.control.base.DesignSpace`); recorded only when ``"fair"``, so
        the committed folders' configurations compare as before.
    designs_from : str or None
        The fair study's folder whose designs are swept (``--designs-from``; None: the kinds
        are tuned here); recorded only when given, with ``activity_budget``.
    activity_budget : str or None
        The name of the fair study's activity budget whose designs are swept.
    """

    budget: int
    seeds: tuple[int, ...]
    timing: str
    control_dt: float | None
    kinds: tuple[str, ...]
    sweeps: tuple[str, ...]
    duration: float | None
    reps: int
    learned: bool
    nmpc: bool
    design_space: str = "paper"
    designs_from: str | None = None
    activity_budget: str | None = None

    def to_dict(self) -> dict[str, Any]:
        """The configuration as recorded: JSON-ready, its fields in order, sequences as lists.

        Returns
        -------
        dict
            One entry per field.
        """
        return {"budget": self.budget, "seeds": list(self.seeds), "timing": self.timing,
                "control_dt": self.control_dt, "kinds": list(self.kinds),
                "sweeps": list(self.sweeps), "duration": self.duration, "reps": self.reps,
                "learned": self.learned, "nmpc": self.nmpc,
                **({} if self.design_space == "paper" else {"design_space": self.design_space}),
                **({} if self.designs_from is None else {
                    "designs_from": self.designs_from, "activity_budget": self.activity_budget})}


def check_args(args: argparse.Namespace) -> dict:
    """The study's configuration from the command line; ValueError naming the flag for bad
    input, before any work.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of `add_arguments`.

    Returns
    -------
    dict
        `RobustnessConfig.to_dict` of the run's configuration.

    Raises
    ------
    ValueError
        For a bad option, naming its flag.
    """
    return _check(args)[0]


#: The options ``--designs-from`` refuses beside it (the designs come from the fair study's
#: folder): flag -> the argparse field.
FROM_FOLDER = {"--budget": "budget", "--seeds": "seeds", "--design-space": "design_space",
               "--executor": "executor"}


def _check(args: argparse.Namespace) -> tuple[dict, dict | None]:
    """`check_args`'s configuration and, with ``--designs-from``, `fair_designs`'s designs."""
    from fohflc_gym import validation as check

    designs_from = getattr(args, "designs_from", None)
    activity_budget = getattr(args, "activity_budget", None)
    if designs_from is not None:
        given = [f for f, k in FROM_FOLDER.items() if getattr(args, k, None) is not None]
        if given:
            raise ValueError(f"{given[0]} cannot be given with --designs-from: the designs, "
                             "their budget, seeds and design space are the fair study's")
    elif activity_budget is not None:
        raise ValueError("--activity-budget is for --designs-from (it picks the fair study's "
                         "designs under that budget)")
    budget = parse_budget("quick" if getattr(args, "budget", None) is None else args.budget)
    if getattr(args, "seeds", None) is None:
        args = argparse.Namespace(**{**vars(args), "seeds": 3})
    if isinstance(args.seeds, bool) or not isinstance(args.seeds, int) or args.seeds < 1:
        raise ValueError(f"--seeds must be an integer >= 1, got {args.seeds!r}")
    if args.timing not in TIMINGS:
        raise ValueError(f"--timing must be one of {list(TIMINGS)}, got {args.timing!r}")
    if args.reps < 100:
        raise ValueError(f"--reps must be >= 100 bootstrap replicates, got {args.reps}")
    kinds = resolve_kinds(args.kinds)  # with --designs-from: among the fair study's, below
    sweeps = _choices("--sweeps", args.sweeps, tuple(SWEEPS))
    if args.duration is not None:
        try:
            _scenario("nominal", args.duration)
        except ValueError as exc:
            raise ValueError(f"--duration: {exc}") from None
    sim_dt = _scenario("nominal", args.duration).sim_dt
    dt = args.control_dt
    if args.timing == "sampled":
        if dt is None:
            raise ValueError("--timing sampled needs --control-dt (the control period [s])")
        try:
            check.control_dt(dt, sim_dt, name="--control-dt")
        except ValueError as exc:
            raise ValueError(str(exc)) from None
    elif dt is not None:
        raise ValueError("--control-dt is for --timing sampled; continuous timing has no "
                         "control period")
    sampled = args.timing == "sampled"
    if designs_from is not None:
        return _from_fair(args, designs_from, activity_budget or FAIR_ACTIVITY_BUDGET,
                          float(dt) if sampled else None, sweeps)
    learned = sampled and dt == LEARNED_DT and not args.no_rl
    nmpc = sampled and not args.no_nmpc
    if learned:
        try:
            import agents.rl.policies  # noqa: F401
        except ImportError as exc:
            raise ValueError(f"the learned policies need the rl extra ({exc}); pass "
                             "--no-rl") from None
    if nmpc:
        try:
            import agents.nmpc  # noqa: F401
        except ImportError as exc:
            raise ValueError(f"NMPC needs casadi, the mpc extra ({exc}); pass "
                             "--no-nmpc") from None
    return RobustnessConfig(
        budget=budget, seeds=tuple(range(args.seeds)), timing=args.timing,
        control_dt=float(dt) if sampled else None, kinds=tuple(kinds), sweeps=tuple(sweeps),
        duration=args.duration, reps=args.reps, learned=learned, nmpc=nmpc,
        design_space=getattr(args, "design_space", None) or "paper").to_dict(), None


def _from_fair(args: argparse.Namespace, folder: str, activity_budget: str,
               period: float | None, sweeps: list[str]) -> tuple[dict, dict]:
    """The configuration of a run on a fair study's designs: its budget, seeds, kinds (or
    some of them), duration and design space; no learned policies, no untuned NMPC."""
    src = fair_designs(folder, period, activity_budget,
                       None if args.kinds is None else resolve_kinds(args.kinds))
    fcfg = src["fair_config"]
    if args.duration is not None and args.duration != fcfg["duration"]:
        raise ValueError(f"--duration {args.duration:g}: the fair study's designs were judged "
                         f"on scenarios of {fcfg['duration'] or 'their own length'}"
                         f"{' s' if fcfg['duration'] else ''}; leave it out")
    cfg = RobustnessConfig(
        budget=fcfg["budget"], seeds=tuple(fcfg["seeds"]), timing=args.timing,
        control_dt=period, kinds=tuple(src["kinds"]), sweeps=tuple(sweeps),
        duration=fcfg["duration"], reps=args.reps, learned=False, nmpc=False,
        design_space="fair", designs_from=src["folder"],
        activity_budget=activity_budget).to_dict()
    return cfg, src


#: Fields of the configuration a resumed study may change: more seeds, kinds or sweeps (each
#: has its own records), another bootstrap.
EXTENDABLE = ("seeds", "reps", "kinds", "sweeps")


def run(args: argparse.Namespace) -> int:
    """``fohflc study robustness``: check the options and the folder, then run the study."""
    cfg, source = _check(args)
    with StudyFolder(args.out, "robustness", OUT_FILES, ("cells", "tuning", "sweeps"),
                     resume=args.resume, overwrite=args.overwrite, config=cfg,
                     extendable=EXTENDABLE) as out:
        if source is not None:
            return _run_fair(args, cfg, source, out)
        return _run(args, cfg, out)


def _run(args: argparse.Namespace, cfg: dict, out: Path) -> int:
    from tqdm.auto import tqdm

    t0 = time.perf_counter()
    budget = cfg["budget"]
    # deployment.run_cell's configuration: the nominal scenario, ideal sensing when sampled
    tune_cfg = {"budget": budget, "profile": PROFILE, "duration": cfg["duration"],
                "scenarios": ["nominal"], "design_space": cfg.get("design_space", "paper")}
    jobs = [(k, s) for k in cfg["kinds"] for s in cfg["seeds"]]
    cells: dict[str, list[dict]] = {}
    bar = tqdm(total=len(jobs) * budget, unit="eval", desc="robustness: tuning",
               disable=args.quiet)
    from fohflc.studies.toolkit import run_cells

    done = run_cells(run_cell, {(k, s): (k, cfg["control_dt"], s, tune_cfg, out)
                                for k, s in jobs}, budget, bar,
                     getattr(args, "executor", None), label=lambda j: f"{j[0]} seed {j[1]}")
    for (k, _s), rec in done.items():
        cells.setdefault(k, []).append(rec)
    bar.close()
    n_tuned = sum(len(v) for v in cells.values()) + len(cells.get("ctc", []))
    n_policies = (len(LEARNED) if cfg["learned"] else 0) + (1 if cfg["nmpc"] else 0)
    bar = tqdm(total=(n_tuned + n_policies) * _evaluation_count(cfg), unit="run",
               desc="robustness: sweeps", disable=args.quiet)
    runs = _tuned_entries(cells, cfg, out, bar.update)
    runs.update(_policy_entries(cfg, out, bar.update))
    bar.close()
    conditions = {**cfg, "torque_limit": DEFAULT_TORQUE_LIMIT, "tuner": "cuckoo",
                  "tuning_scenario": "nominal", "break_ratio": BREAK_RATIO,
                  "sweeps_spec": {s: SWEEPS[s] for s in cfg["sweeps"]},
                  "nmpc_horizon": NMPC_HORIZON if cfg["nmpc"] else None,
                  "interval": ("stratified bootstrap, 95 %, of the median" if
                               len(cfg["seeds"]) >= 3 else "min-max band")}
    summary = {e: summarise_entry(recs, cfg["sweeps"], cfg["reps"]) for e, recs in runs.items()}
    return _write(out, summary, cells, runs, cfg, conditions, t0,
                  # the tunes' own time, summed over the cells: what a resumed run did not
                  # repeat
                  round(sum(r["tune"]["wall_s"] for recs in cells.values() for r in recs), 3),
                  {k: [{"seed": r["config"]["seed"], "tune": r["tune"], "nominal": r["rows"][0]}
                       for r in recs] for k, recs in cells.items()})


def _write(out: Path, summary: dict, cells: dict, runs: dict, cfg: dict, conditions: dict,
           t0: float, tuning_wall: float | None, cell_records: dict,
           extra: dict | None = None) -> int:
    """The report, plot, table and ``study.json`` of a finished run."""
    from fohflc_gym.provenance import display_path, provenance, write_json

    text = answer(summary, cfg)
    wall = time.perf_counter() - t0
    (out / "report.md").write_text(report_markdown(summary, cells, conditions, text))
    plot_robustness(summary, cfg, out / "robustness.png")
    (out / "cof.csv").write_text(cof_csv(runs, cfg))
    write_json(out / "study.json", {
        "study": "robustness", "config": conditions, "labels": {e: LABELS[e] for e in runs},
        "summary": summary, "answer": text, **(extra or {}),
        "cells": cell_records,
        "rows": {e: [{"seed": r["config"].get("seed"), "nominal": r["nominal"],
                      "sweeps": {s: r["sweeps"][s]["rows"] for s in cfg["sweeps"]}}
                     for r in recs] for e, recs in runs.items()},
        "wall_time_s": round(wall, 1), "tuning_wall_s": tuning_wall,
        "provenance": provenance(conditions)})
    print(text)
    print(f"\nwrote {display_path(out / 'report.md')}, study.json, cof.csv, robustness.png "
          f"in {wall:.0f} s")
    return 0


def _run_fair(args: argparse.Namespace, cfg: dict, source: dict, out: Path) -> int:
    """The sweeps of a fair study's designs (`fair_designs`), each checked first
    (`verify_fair_design`); nothing is tuned."""
    from tqdm.auto import tqdm

    from fohflc.studies import fair

    t0 = time.perf_counter()
    for kind, entries in source["cells"].items():
        for e in entries:
            verify_fair_design(kind, e, source)
    fcfg, period = source["fair_config"], source["period"]
    n_runs = sum(len(v) for v in source["cells"].values()) + len(source["cells"].get("ctc", []))
    bar = tqdm(total=n_runs * _evaluation_count(cfg), unit="run", desc="robustness: sweeps",
               disable=args.quiet)
    runs = _fair_entries(source, cfg, out, bar.update)
    bar.close()
    cells = {k: [{"config": {"seed": e["seed"]},
                  "tune": {"fun": e["design"]["tuning"]["cof"],
                           "activity": e["design"]["tuning"]["activity"],
                           "params": e["design"]["params"], "x": e["design"]["x"],
                           "nfev": e["tune"]["nfev"], "wall_s": e["tune"]["wall_s"]}}
                 for e in entries] for k, entries in source["cells"].items()}
    sources = {k: [{"seed": e["seed"], "pipeline": e["pipeline"],
                    "cell": f"cells/{e['path'].name}", "sha256": e["sha256"]}
                   for e in entries] for k, entries in source["cells"].items()}
    conditions = {**cfg, "torque_limit": DEFAULT_TORQUE_LIMIT,
                  "tuner": "the fair study's (pymoo NSGA-II fronts of COF and activity)",
                  "tuning_scenario": "nominal", "break_ratio": BREAK_RATIO,
                  "sweeps_spec": {s: SWEEPS[s] for s in cfg["sweeps"]}, "nmpc_horizon": None,
                  "interval": ("stratified bootstrap, 95 %, of the median" if
                               len(cfg["seeds"]) >= 3 else "min-max band"),
                  "profile": fcfg["profile"] if period is not None else None,
                  "activity": source["activity"],
                  "pipelines": {k: v[0]["pipeline"] for k, v in sources.items()},
                  "pipeline_fields": {k: fcfg["pipelines"][v[0]["pipeline"]]
                                      for k, v in sources.items()},
                  "noise_draws": fair.n_draws(fcfg, period),
                  "eval_noise": f"{fair.EVAL_NOISE_OFFSET} + {fair.DRAW_STRIDE} seed + draw",
                  "sources": sources, "designs_from_study_sha256": source["study_sha256"]}
    summary = {e: summarise_entry(recs, cfg["sweeps"], cfg["reps"]) for e, recs in runs.items()}
    records = {k: [{"seed": r["config"]["seed"], "tune": c["tune"], "nominal": r["nominal"]}
                   for c, r in zip(cells[k], runs[k], strict=True)] for k in cells}
    return _write(out, summary, cells, runs, cfg, conditions, t0, None, records)


def add_arguments(p: argparse.ArgumentParser) -> None:
    from fohflc._options import add_budget, add_executor

    add_budget(p, None, what="evaluations per tune (default quick)")
    add_executor(p, "each (controller, seed) tune")
    from fohflc.studies.deployment import DESIGN_SPACES

    p.add_argument("--design-space", choices=list(DESIGN_SPACES), default=None,
                   help="where the gains are tuned: paper (the layout's box: gains in "
                        "[1e-4, 300]; the default) or fair (each kind's registered design "
                        "space, whose faces are named physical limits)")
    p.add_argument("--seeds", type=int, default=None, help="tuning seeds 0..N-1 (default 3)")
    from fohflc.studies.fair import ACTIVITY_BUDGETS

    p.add_argument("--designs-from", metavar="DIR", default=None,
                   help="sweep the designs of the fair study in DIR (`fohflc study fair`) "
                        "instead of tuning: each kind's chosen pipeline at the period, each "
                        "seed's design under --activity-budget, run under the conditions and "
                        "noise draws the fair study judged it in (not with --budget, --seeds, "
                        "--design-space or --executor; no learned policies, no untuned NMPC)")
    p.add_argument("--activity-budget", default=None, metavar="NAME",
                   help="with --designs-from: the fair study's activity budget whose designs "
                        f"are swept ({', '.join(ACTIVITY_BUDGETS)}; default "
                        f"{FAIR_ACTIVITY_BUDGET})")
    p.add_argument("--timing", default="continuous",
                   help="continuous (the paper's world) or sampled (with --control-dt)")
    from fohflc._options import add_control_dt

    add_control_dt(p, "control period [s] of --timing sampled; at 0.01 the shipped learned "
                      "policies join")
    p.add_argument("--kinds", nargs="+", default=None, metavar="KIND",
                   help="controller kinds to tune ('all': every registered kind, "
                        "--kind-module's included; ctc brings its oracle; default "
                        f"{' '.join(CONTROLLERS)}, with --designs-from the fair study's)")
    from fohflc._options import add_kind_module

    add_kind_module(p)
    p.add_argument("--sweeps", nargs="+", default=list(SWEEPS), help="model errors to sweep")
    from fohflc.studies._cli import add_run_arguments

    add_run_arguments(p, "runs/robustness", "leave out NMPC (sampled only; its episodes are slow)")


def main(argv: list[str] | None = None) -> int:
    from fohflc.studies._cli import standalone

    return standalone("robustness", __doc__, add_arguments, run, argv)


if __name__ == "__main__":
    raise SystemExit(main())
