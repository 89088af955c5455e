"""The paper's Tables 4-6 and Figures 2, 5, 6, 8, 9 reproduced in one run.

``fohflc reproduce`` (also ``fohflc study reproduce``) runs it in phases, each saved as soon as
it finishes so an interrupted run loses nothing finished:

1. ``tune-<kind>``: cuckoo search (25 nests x 100 iterations for ``--budget paper``) of FOHFLC,
   IOHFLC and PID on the nominal scenario, checkpointed after every batch; then, beyond the
   paper, of the model-based baselines ``ctc`` and ``pd-gravity`` (`EXTENDED`) the same
   way (seeds after the paper's three, so the paper's part is unchanged);
2. ``evaluate``: the tuned controllers and the paper's Table 4 gains on all 16 scenarios in
   ``continuous`` timing, and the tuned ones in ``sampled`` timing at 1e-4 s;
   ``evaluate-extended``: the baselines (and computed torque with the exact model, the oracle)
   on the 16 scenarios in the same conditions;
3. ``report``: tables (Markdown and CSV; the baselines in their own ``beyond_paper`` table, apart
   from Tables 4-6), figures (PNG), ``report.md`` and ``results.json``.

The numerics live in `fohflc_gym.evaluate` and `tuners`; this module orchestrates,
formats and plots. `add_subcommands` registers the ``reproduce`` command;
`fohflc.studies.studies` lists this module too (`add_arguments`, `run`, `WRITES`).
"""

from __future__ import annotations

import argparse
import csv
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fohflc._labels import LABELS, ORACLE
from fohflc.studies.toolkit import BUDGETS as STUDY_BUDGETS
from fohflc.studies.toolkit import StudyFolder
from fohflc_gym.control import get_kind
from fohflc_gym.control.hybrid import FOHFLC_TABLE4, HYBRID_KINDS, IOHFLC_TABLE4
from fohflc_gym.control.options import DEFAULT_OPTIONS
from fohflc_gym.control.pid import PID_GAINS
from fohflc_gym.paper_data import lookup
from fohflc_gym.provenance import write_json
from fohflc_gym.scenarios import SCENARIOS
from fohflc_gym.validation import DEFAULT_TORQUE_LIMIT
from tuners.cuckoo import CuckooSearch

#: The paper's three controllers, in its ranking order FOHFLC < IOHFLC < PID: this study
#: reproduces its tables, so the list is the paper's, not the registry of controller kinds.
PAPER_KINDS = (*HYBRID_KINDS, "pid")
#: Beyond the paper: the baselines a control engineer expects, tuned and judged in the paper's
#: conditions, reported in a table of their own.
EXTENDED = ("ctc", "pd-gravity")
SAMPLED_DT = 1e-4
#: The paper's world has no actuator limit; every run here passes it explicitly and reports
#: each controller's peak torque against the env's default limit (DEFAULT_TORQUE_LIMIT).
PAPER_TORQUE_LIMIT = np.inf
TABLES = {
    "table4": ("Table 4: nominal", ["nominal"]),
    "table5": ("Table 5: +-5 % parameter variations",
               [s for s in SCENARIOS if s[-2:] == "5%"]),
    "table6": ("Table 6: disturbance 1.0 sin(25 t) N m",
               [s for s in SCENARIOS if s.startswith("dist-")]),
}


@dataclass(frozen=True)
class Budget:
    """Cuckoo-search settings of one tuning.

    Parameters
    ----------
    n_nests
        nests
    n_iterations
        iterations; evaluations: `tuners.cuckoo.CuckooSearch.budget_for`
    """

    name: str
    n_nests: int
    n_iterations: int

    @property
    def evaluations(self) -> int:
        return CuckooSearch.budget_for(self.n_iterations, self.n_nests)


#: ``--budget``: the paper's cuckoo search (25 nests x 100 iterations: 5025 evaluations, the
#: studies' ``paper``) or a smoke run (4 nests x 2 iterations).
BUDGETS = {"paper": Budget("paper", 25, 100), "smoke": Budget("smoke", 4, 2)}
#: Old names: ``quick`` was this command's smoke run, but it is 500 evaluations in the studies
#: (`fohflc.studies.toolkit.BUDGETS`); accepted with a warning.
DEPRECATED_BUDGETS = {"quick": "smoke"}


def budget_name(name: str) -> str:
    """``--budget``'s name, a deprecated one replaced (with a `FutureWarning`).

    Raises
    ------
    ValueError
        Not a name of `BUDGETS` (or `DEPRECATED_BUDGETS`).
    """
    if name in DEPRECATED_BUDGETS:
        import warnings

        new = DEPRECATED_BUDGETS[name]
        warnings.warn(f"fohflc reproduce --budget {name} is now --budget {new} ({name} means "
                      f"{STUDY_BUDGETS[name]} evaluations per tune in the studies)",
                      FutureWarning, stacklevel=2)
        return new
    if name not in BUDGETS:
        raise ValueError(f"budget must be one of {list(BUDGETS)}, got {name!r}")
    return name


class RunFolder:
    """The output folder (`fohflc.studies.toolkit.StudyFolder`: the folder is the run's
    alone) and its phase bookkeeping (``state.json``); `close` releases its lock."""

    def __init__(self, out: str | Path, overwrite: bool, resume: bool, config: dict) -> None:
        def recorded(state: dict) -> dict:
            old = dict(state["config"])
            budget = old.get("budget")
            old["budget"] = (DEPRECATED_BUDGETS.get(budget, budget) if isinstance(budget, str)
                             else budget)
            return old

        self.folder = StudyFolder(out, "reproduce", ("state.json",), resume=resume,
                                  overwrite=overwrite, config={k: config.get(k) for k in
                                                               ("budget", "seed")},
                                  record="state.json", config_of=recorded, whole=True)
        self.out = self.folder.open()
        if self.folder.previous is not None:
            self.state = self.folder.previous
        elif resume and (self.out / "state.json").exists():
            self.state = json.loads((self.out / "state.json").read_text())
        else:
            self.state = {"config": config, "phases": {}}
            self._save()

    def close(self) -> None:
        """Release the folder's lock."""
        self.folder.close()

    def _save(self) -> None:
        tmp = self.out / "state.json.tmp"
        tmp.write_text(json.dumps(self.state, indent=2))
        tmp.replace(self.out / "state.json")

    def done(self, phase: str) -> dict | None:
        return self.state["phases"].get(phase)

    def finish(self, phase: str, result: dict) -> None:
        self.state["phases"][phase] = result
        self._save()


# ---------------------------------------------------------------------------------------------
# Phases


def tune(kind: str, budget: Budget, seed: int, folder: RunFolder, executor=None) -> dict:
    """Cuckoo search of one controller kind on the nominal COF, checkpointed."""
    from tqdm.auto import tqdm

    from fohflc_gym.objective import ControllerObjective

    phase = f"tune-{kind}"
    if (done := folder.done(phase)) is not None:
        return done
    spec = get_kind(kind)
    layout = spec.layout
    tuner = CuckooSearch(n_nests=budget.n_nests, n_iterations=budget.n_iterations)
    ckpt = folder.out / "tuning" / kind
    bar = tqdm(total=budget.evaluations, desc=f"tune {LABELS[kind]}", unit="eval")

    def progress(p) -> None:
        bar.n = p.n_evals
        bar.set_postfix(best_cof=f"{p.best_fun:.4g}")
        bar.refresh()

    objective = ControllerObjective(spec, "nominal", torque_limit=PAPER_TORQUE_LIMIT)
    res = tuner.minimize(objective, layout.bounds,
                         budget=budget.evaluations, seed=seed,
                         scale=["log" if s else "linear" for s in layout.log_scale],
                         callback=progress, checkpoint=ckpt, resume=True, executor=executor)
    bar.close()
    res.history.save(folder.out / "tuning" / f"{kind}_history.npz")
    out = {"kind": kind, "params": dict(zip(layout.names, map(float, res.x), strict=True)),
           "cof": float(res.fun), "nfev": res.nfev, "wall_time_s": res.wall_time,
           "tuner": res.to_dict()}
    write_json(folder.out / f"gains_{kind}.json",
               {"kind": kind, "params": out["params"], "cof_nominal": out["cof"],
                "tuner": "cuckoo", "budget": budget.name, "seed": seed,
                "conditions": {"scenario": "nominal", "timing": "continuous",
                               "torque_limit": PAPER_TORQUE_LIMIT}})
    folder.finish(phase, out)
    return out


def controllers(tuned: dict[str, dict]) -> dict[str, tuple[str, np.ndarray]]:
    """label -> (kind, parameter vector): the tuned three and the paper's Table 4 gains."""
    out = {}
    for kind in PAPER_KINDS:
        names = get_kind(kind).layout.names
        out[kind] = (kind, np.array([tuned[kind]["params"][n] for n in names]))
    for kind in HYBRID_KINDS:  # the kinds the paper gives gains for (Table 4)
        spec = get_kind(kind)
        out[f"{kind}-paper"] = (kind, spec.layout.to_vector(spec.paper()))
    return out


def evaluate_all(ctrls: dict[str, tuple[str, np.ndarray]], folder: RunFolder) -> dict:
    """Every controller on every scenario (continuous), the tuned ones also sampled."""
    from tqdm.auto import tqdm

    from fohflc_gym.evaluate import evaluate_batch

    if (done := folder.done("evaluate")) is not None:
        return done
    rows = []
    t0 = time.perf_counter()
    # One batch per (kind, scenario, timing): the candidates of a batch run on all cores.
    groups: dict[tuple[str, str, str], list[str]] = {}
    for lab, (kind, _x) in ctrls.items():
        for sc in SCENARIOS:
            groups.setdefault((kind, sc, "continuous"), []).append(lab)
            if lab in PAPER_KINDS:
                groups.setdefault((kind, sc, "sampled"), []).append(lab)
    for (kind, sc, timing), labs in tqdm(groups.items(), desc="evaluate", unit="batch"):
        X = np.stack([ctrls[lab][1] for lab in labs])
        res = evaluate_batch(kind, X, sc, timing=timing,
                             control_dt=SAMPLED_DT if timing == "sampled" else None,
                             torque_limit=PAPER_TORQUE_LIMIT)
        for i, lab in enumerate(labs):
            rows.append({"controller": lab, "kind": kind, "scenario": sc, "timing": timing,
                         **res[i].to_dict()})
    out = {"rows": rows, "wall_time_s": time.perf_counter() - t0}
    folder.finish("evaluate", out)
    return out


def evaluate_extended(tuned: dict[str, dict], folder: RunFolder) -> dict:
    """The tuned baselines on every scenario (continuous, no torque limit), and computed
    torque's tuned gains on the exact model of each scenario (the oracle)."""
    from tqdm.auto import tqdm

    from fohflc_gym.control.model_based import CTC_DEFAULT
    from fohflc_gym.evaluate import evaluate_batch

    if (done := folder.done("evaluate-extended")) is not None:
        return done
    t0 = time.perf_counter()
    rows = []
    oracle = CTC_DEFAULT.__class__(**{**CTC_DEFAULT.__dict__, "model": "exact"})
    runs = [(k, k, None) for k in EXTENDED] + [(ORACLE, "ctc", oracle)]
    for sc in tqdm(SCENARIOS, desc="evaluate baselines", unit="scenario"):
        for lab, kind, template in runs:
            x = np.array([tuned[kind]["params"][n] for n in get_kind(kind).layout.names])
            r = evaluate_batch(kind, x[None, :], sc, torque_limit=PAPER_TORQUE_LIMIT,
                               template=template)[0]
            rows.append({"controller": lab, "kind": kind, "scenario": sc,
                         "timing": "continuous", "model": r.config["model"], **r.to_dict()})
    out = {"rows": rows, "wall_time_s": time.perf_counter() - t0}
    folder.finish("evaluate-extended", out)
    return out


# ---------------------------------------------------------------------------------------------
# Tables


def _index(rows: list[dict]) -> dict:
    return {(r["controller"], r["scenario"], r["timing"]): r for r in rows}


def _g(v: float) -> str:
    return f"{v:.3e}"


def ranking_holds(idx: dict, scenario: str, link: int) -> bool:
    """Does FOHFLC < IOHFLC < PID hold for our tuned controllers on this (scenario, link)?"""
    v = [idx[(k, scenario, "continuous")] for k in PAPER_KINDS]
    if any(r["diverged"] for r in v):
        return False
    a, b, c = (r["iae"][link] for r in v)
    return a < b < c


def table_rows(idx: dict, scenarios: list[str]) -> list[dict]:
    """One row per (scenario, controller): ours, the paper's, the ratio, the paper gains."""
    rows = []
    for sc in scenarios:
        for kind in PAPER_KINDS:
            ours = idx[(kind, sc, "continuous")]
            samp = idx[(kind, sc, "sampled")]
            paper = lookup(sc, kind)
            pg = idx.get((f"{kind}-paper", sc, "continuous"))
            row: dict[str, object] = {"scenario": sc, "controller": LABELS[kind],
                                      "source": f"{paper.table}, {paper.row}"}
            for j in (0, 1):
                paper_iae = (paper.iae1, paper.iae2)[j]
                row[f"iae{j+1}"] = ours["iae"][j]
                row[f"paper_iae{j+1}"] = paper_iae
                row[f"ratio{j+1}"] = ours["iae"][j] / paper_iae
                row[f"paper_gains_iae{j+1}"] = None if pg is None else pg["iae"][j]
                row[f"sampled_iae{j+1}"] = samp["iae"][j]
                row[f"peak_torque{j+1}"] = ours["peak_torque"][j]
                row[f"ranking{j+1}"] = ranking_holds(idx, sc, j)
            row["over_limit"] = max(ours["peak_torque"]) > DEFAULT_TORQUE_LIMIT
            row["diverged"] = ours["diverged"]
            row["sampled_diverged"] = samp["diverged"]
            rows.append(row)
    return rows


def markdown_table(title: str, rows: list[dict]) -> str:
    head = ("| scenario | controller | IAE1 ours | IAE1 paper | ratio | IAE2 ours | IAE2 paper | "
            "ratio | peak torque [N m] (1, 2) | ranking holds (1, 2) | "
            "Table 4 gains, ours (1, 2) | sampled 1e-4 s (1, 2) |")
    lines = [f"### {title}", "",
             "Continuous timing, no torque limit (the paper's setting); peak torques above the "
             f"env's default limit of {DEFAULT_TORQUE_LIMIT:g} N m are marked (!).", "",
             head, "|" + "---|" * 12]
    for r in rows:
        pg = ("—" if r["paper_gains_iae1"] is None
              else f"{_g(r['paper_gains_iae1'])}, {_g(r['paper_gains_iae2'])}")
        samp = ("diverged" if r["sampled_diverged"]
                else f"{_g(r['sampled_iae1'])}, {_g(r['sampled_iae2'])}")
        rank = f"{'yes' if r['ranking1'] else 'no'}, {'yes' if r['ranking2'] else 'no'}"
        peak = f"{r['peak_torque1']:.3g}, {r['peak_torque2']:.3g}" + (
            " (!)" if r["over_limit"] else "")
        lines.append(
            f"| {r['scenario']} | {r['controller']} | {_g(r['iae1'])} | {_g(r['paper_iae1'])} | "
            f"{r['ratio1']:.3g} | {_g(r['iae2'])} | {_g(r['paper_iae2'])} | {r['ratio2']:.3g} | "
            f"{peak} | {rank} | {pg} | {samp} |")
    return "\n".join(lines) + "\n"


def beyond_rows(idx: dict) -> list[dict]:
    """One row per (scenario, controller) for the paper's three and the baselines."""
    rows = []
    for sc in SCENARIOS:
        for lab in (*PAPER_KINDS, *EXTENDED, ORACLE):
            r = idx[(lab, sc, "continuous")]
            rows.append({"scenario": sc, "controller": LABELS[lab], "iae1": r["iae"][0],
                         "iae2": r["iae"][1], "cof": r["cof"],
                         "peak_torque1": r["peak_torque"][0], "peak_torque2": r["peak_torque"][1],
                         "diverged": r["diverged"]})
    return rows


def beyond_summary(rows: list[dict]) -> dict:
    """Per controller: the mean COF over the 16 scenarios, the peak torque, and the scenarios
    where it beats our tuned FOHFLC."""
    by: dict[str, list[dict]] = {}
    for r in rows:
        by.setdefault(r["controller"], []).append(r)
    fo = {r["scenario"]: r["cof"] for r in by["FOHFLC"]}
    return {c: {"mean_cof": float(np.mean([r["cof"] for r in rs])),
                "peak_torque": float(max(max(r["peak_torque1"], r["peak_torque2"])
                                         for r in rs)),
                "beats_fohflc": int(sum(r["cof"] < fo[r["scenario"]] for r in rs)),
                "diverged": int(sum(r["diverged"] for r in rs))}
            for c, rs in by.items()}


def beyond_markdown(rows: list[dict], summ: dict) -> str:
    lines = ["### Beyond the paper: the model-based baselines beside the paper's three", "",
             "Not part of the paper's Tables 4-6. Continuous timing, no torque limit (the "
             "paper's setting), every controller tuned by the same cuckoo search at the same "
             "budget on the nominal scenario. CTC and PD+gravity use the designer's model "
             "(Table 1, payload assumed constant at 0.354365 kg, the middle of Fig. 2's range); "
             "**CTC (oracle: exact model)** runs CTC's tuned gains on each scenario's exact "
             "plant and payload schedule, a bound no real controller reaches.", "",
             "| controller | mean COF over the 16 | peak torque [N m] | scenarios where its "
             "COF < FOHFLC's | diverged |", "|---|---|---|---|---|"]
    for c, v in summ.items():
        lines.append(f"| {c} | {_g(v['mean_cof'])} | {v['peak_torque']:.3g} | "
                     f"{v['beats_fohflc']} of 16 | {v['diverged']} |")
    lines += ["", "| scenario | controller | IAE1 | IAE2 | COF | peak torque [N m] (1, 2) |",
              "|---|---|---|---|---|---|"]
    for r in rows:
        peak = f"{r['peak_torque1']:.3g}, {r['peak_torque2']:.3g}"
        cof = "diverged" if r["diverged"] else _g(r["cof"])
        lines.append(f"| {r['scenario']} | {r['controller']} | {_g(r['iae1'])} | "
                     f"{_g(r['iae2'])} | {cof} | {peak} |")
    return "\n".join(lines) + "\n"


def write_csv(path: Path, rows: list[dict]) -> None:
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def gains_table(tuned: dict[str, dict]) -> str:
    lines = ["| parameter | FOHFLC tuned | FOHFLC Table 4 | IOHFLC tuned | IOHFLC Table 4 |",
             "|---|---|---|---|---|"]
    for n in get_kind("fohflc").layout.names:
        io_t = tuned["iohflc"]["params"].get(n)
        io_p = getattr(IOHFLC_TABLE4, n)
        lines.append(f"| {n} | {tuned['fohflc']['params'][n]:.4g} | "
                     f"{getattr(FOHFLC_TABLE4, n):.4g} | "
                     f"{'1 (fixed)' if io_t is None else f'{io_t:.4g}'} | {io_p:.4g} |")
    lines += ["", "| PID parameter | tuned |", "|---|---|"]
    lines += [f"| {n} | {tuned['pid']['params'][n]:.4g} |" for n in PID_GAINS]
    return "\n".join(lines) + "\n"


def gains_table_extended(tuned: dict[str, dict]) -> str:
    lines = ["", "Beyond the paper (CTC: Kp [1/s^2], Ki [1/s^3], Kd [1/s]; PD+gravity: Kp "
             "[N m/rad], Kd [N m s/rad]):", "", "| parameter | " +
             " | ".join(f"{LABELS[k]} tuned" for k in tuned) + " |",
             "|---|" + "---|" * len(tuned)]
    names = dict.fromkeys(n for k in tuned for n in get_kind(k).layout.names)
    for n in names:
        vals = [tuned[k]["params"].get(n) for k in tuned]
        lines.append(f"| {n} | " + " | ".join("—" if v is None else f"{v:.4g}" for v in vals)
                     + " |")
    return "\n".join(lines) + "\n"


def summary(all_rows: list[dict]) -> dict:
    """Counts over the 32 (scenario, link) cells and the 96 (scenario, link, controller) ones."""
    cells = {(r["scenario"], j): r[f"ranking{j}"] for r in all_rows for j in (1, 2)}
    beats = {LABELS[k]: sum(r[f"ratio{j}"] < 1 for r in all_rows if r["controller"] == LABELS[k]
                            for j in (1, 2)) for k in PAPER_KINDS}
    survive = {LABELS[k]: sum(not r["sampled_diverged"] for r in all_rows
                              if r["controller"] == LABELS[k]) for k in PAPER_KINDS}
    over = {LABELS[k]: sum(bool(r["over_limit"]) for r in all_rows
                           if r["controller"] == LABELS[k]) for k in PAPER_KINDS}
    peak = {LABELS[k]: max(max(r["peak_torque1"], r["peak_torque2"]) for r in all_rows
                           if r["controller"] == LABELS[k]) for k in PAPER_KINDS}
    return {"ranking_cells": int(sum(cells.values())), "n_cells": len(cells),
            "beats_paper": beats, "sampled_survives": survive,
            "over_default_torque_limit": over, "peak_torque": peak,
            "n_scenarios": len({r["scenario"] for r in all_rows})}


# ---------------------------------------------------------------------------------------------
# Figures


def figures(tuned: dict, ctrls: dict, out: Path, histories: dict) -> dict[str, str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from fohflc_gym.episode import Episode
    from fohflc_gym.evaluate import evaluate_batch
    from fohflc_gym.fuzzy import (
        CFOFLC_LABELS,
        CFOFLC_RULES,
        FOFLC_LABELS,
        FOFLC_RULES,
        MamdaniFLC,
        plot_membership,
        plot_surface,
    )
    from fohflc_gym.plots import plot_episodes
    from tuners.plots import plot_convergence

    figs = {}
    sc = SCENARIOS["nominal"]
    t = np.linspace(0, sc.duration, 801)
    fig, ax = plt.subplots(figsize=(6, 3.2), dpi=120)
    ax.plot(t, sc.payload(t), lw=2)
    ax.set(xlabel="t [s]", ylabel="payload m_o [kg]", title="Fig. 2: payload variation")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "fig2_payload.png")
    plt.close(fig)
    figs["fig2"] = "fig2_payload.png"

    fig, axs = plt.subplots(1, 2, figsize=(10, 3.2), dpi=120)
    plot_membership(axs[0], 3, CFOFLC_LABELS)
    axs[0].set_title("(a) C-FOFLC")
    plot_membership(axs[1], 7, FOFLC_LABELS)
    axs[1].set_title("(b) FOFLC")
    fig.suptitle("Fig. 5: membership functions (inputs and output)")
    fig.tight_layout()
    fig.savefig(out / "fig5_membership.png")
    plt.close(fig)
    figs["fig5"] = "fig5_membership.png"

    fig = plt.figure(figsize=(11, 4.5), dpi=120)
    for i, (rules, name) in enumerate(((CFOFLC_RULES, "(a) C-FOFLC"), (FOFLC_RULES, "(b) FOFLC"))):
        a3 = fig.add_subplot(1, 2, i + 1, projection="3d")
        plot_surface(a3, MamdaniFLC(rules), n=61)
        a3.set_title(name)
    fig.suptitle("Fig. 6: control surfaces (exact centroid)")
    fig.savefig(out / "fig6_surfaces.png")
    plt.close(fig)
    figs["fig6"] = "fig6_surfaces.png"

    for key, scen in (("fig8", "nominal"), ("fig9", "dist-both")):
        eps = {}
        for kind in PAPER_KINDS:
            k, x = ctrls[kind]
            r = evaluate_batch(k, x[None, :], scen, return_series=True, series_dt=1e-3,
                               torque_limit=PAPER_TORQUE_LIMIT)[0]
            eps[LABELS[kind]] = Episode.from_result(r, scen)
        name = f"{key}_{scen}.png"
        plot_episodes(eps, out / name, SCENARIOS[scen].plant_params(),
                      title=f"{'Fig. 8' if key == 'fig8' else 'Fig. 9'}: tuned controllers, "
                            f"{scen}, continuous, no torque limit",
                      torque_limit=DEFAULT_TORQUE_LIMIT,
                      limit_label=f"env default limit ±{DEFAULT_TORQUE_LIMIT:g} N m (not "
                                  "applied here)")
        figs[key] = name

    budget = max(len(h.fun) for h in histories.values())
    plot_convergence({LABELS[k]: [h] for k, h in histories.items()}, budget,
                     out / "convergence.png", title="Cuckoo search on the nominal COF",
                     ylabel="best COF")
    figs["convergence"] = "convergence.png"
    return figs


# ---------------------------------------------------------------------------------------------
# The whole run


def reproduce(out: str | Path, budget: str = "paper", seed: int = 0, overwrite: bool = False,
              resume: bool = False, executor=None) -> dict:
    """Run every phase and write the report; returns ``results.json``'s content.

    Parameters
    ----------
    out
        output folder
    budget
        ``"paper"`` (25 nests x 100 iterations per controller) or ``"smoke"`` (4 x 2; the
        old name ``"quick"`` warns)
    seed
        seed of the three tuner runs (FOHFLC, IOHFLC, PID get seed, seed+1, seed+2)
    overwrite
        replace a previous run in ``out``
    resume
        continue an interrupted run in ``out`` from its finished phases and
        tuner checkpoints
    executor
        where tuner batches run (see `tuners.Tuner.minimize`)
    """

    budget = budget_name(budget)
    if overwrite and resume:
        raise ValueError("pass at most one of --overwrite and --resume")
    b = BUDGETS[budget]
    config = {"budget": budget, "seed": seed, "cuckoo": {"n_nests": b.n_nests,
              "n_iterations": b.n_iterations, "evaluations": b.evaluations},
              "options": DEFAULT_OPTIONS.to_dict(), "sampled_dt": SAMPLED_DT,
              "torque_limit": "inf"}
    folder = RunFolder(out, overwrite, resume, config)
    try:
        return _reproduce(folder, config, b, seed, executor)
    finally:
        folder.close()


def _reproduce(folder: RunFolder, config: dict, b: Budget, seed: int, executor) -> dict:
    from fohflc_gym.provenance import provenance
    from fohflc_gym.scenarios import get_scenario
    from tuners.base import History

    budget = b.name
    tuned = {k: tune(k, b, seed + i, folder, executor) for i, k in enumerate(PAPER_KINDS)}
    tuned_ext = {k: tune(k, b, seed + len(PAPER_KINDS) + i, folder, executor)
                 for i, k in enumerate(EXTENDED)}
    ctrls = controllers(tuned)
    ev = evaluate_all(ctrls, folder)
    ev_ext = evaluate_extended(tuned_ext, folder)
    idx = _index(ev["rows"])

    t0 = time.perf_counter()
    o = folder.out
    all_rows, tables = [], {}
    for name, (title, scen) in TABLES.items():
        rows = table_rows(idx, scen)
        all_rows += rows
        md = markdown_table(title, rows)
        (o / f"{name}.md").write_text(md)
        write_csv(o / f"{name}.csv", rows)
        tables[name] = rows
    ext_rows = beyond_rows({**idx, **_index(ev_ext["rows"])})
    ext_summary = beyond_summary(ext_rows)
    (o / "beyond_paper.md").write_text(beyond_markdown(ext_rows, ext_summary))
    write_csv(o / "beyond_paper.csv", ext_rows)
    (o / "gains.md").write_text(gains_table(tuned) + gains_table_extended(tuned_ext))
    histories = {k: History.load(o / "tuning" / f"{k}_history.npz") for k in PAPER_KINDS}
    figs = figures(tuned, ctrls, o, histories)
    summ = summary(all_rows)
    phase_wall = {f"tune-{k}": tuned[k]["wall_time_s"] for k in PAPER_KINDS}
    phase_wall.update({f"tune-{k}": tuned_ext[k]["wall_time_s"] for k in EXTENDED})
    phase_wall["evaluate"] = ev["wall_time_s"]
    phase_wall["evaluate-extended"] = ev_ext["wall_time_s"]
    phase_wall["report"] = time.perf_counter() - t0
    wall = sum(phase_wall.values())
    nominal = get_scenario("nominal")
    conditions = {"timing": "continuous", "sim_dt": nominal.sim_dt,
                  "torque_limit": PAPER_TORQUE_LIMIT,
                  "sampled_column": {"timing": "sampled", "control_dt": SAMPLED_DT,
                                     "torque_limit": PAPER_TORQUE_LIMIT},
                  "gravity": nominal.plant.gravity, "pi_form": DEFAULT_OPTIONS.pi_form,
                  "weights": [1.0, 1.0], "tuner": "cuckoo", "budget": budget,
                  "seeds": {k: seed + i for i, k in enumerate((*PAPER_KINDS, *EXTENDED))},
                  "designer_model": "Table 1, g22 = 0, constant payload 0.354365 kg"}
    results = {
        "summary": summ, "tables": tables, "tuned": tuned, "evaluations": ev["rows"],
        "beyond_paper": {"summary": ext_summary, "rows": ext_rows, "tuned": tuned_ext,
                         "evaluations": ev_ext["rows"]},
        "figures": figs, "config": config,
        "scenarios": {n: s.to_dict() for n, s in SCENARIOS.items()},
        "assumptions": {"timing": "continuous", "plant": "eq. 1 with g22 = 0 (PAPER_PLANT)",
                        "pi_form": DEFAULT_OPTIONS.pi_form, "see": "docs/assumptions.md"},
        "provenance": provenance(conditions), "wall_time_s": wall,
        "phase_wall_time_s": phase_wall,
    }
    write_json(o / "results.json", results)
    (o / "report.md").write_text(report(results))
    folder.finish("report", {"wall_time_s": wall})
    return results


def report(results: dict) -> str:
    s = results["summary"]
    t = results["tuned"]
    nom = {r["controller"]: r for r in results["tables"]["table4"]}
    lines = [
        "# Reproduction of the paper's Tables 4-6", "",
        f"Budget `{results['config']['budget']}` (cuckoo search, "
        f"{results['config']['cuckoo']['evaluations']} evaluations per controller), seed "
        f"{results['config']['seed']}, wall time {results['wall_time_s']:.0f} s. Made by "
        f"`fohflc reproduce --budget {results['config']['budget']} --seed "
        f"{results['config']['seed']}`; every number here is in `results.json`.", "",
        "## Summary", "",
        f"- The paper's ranking FOHFLC < IOHFLC < PID holds in {s['ranking_cells']} of the "
        f"{s['n_cells']} (scenario, link) cells for our tuned controllers.",
        "- Cells (of 32 per controller) where our tuned IAE beats the paper's: " + ", ".join(
            f"{k} {v}" for k, v in s["beats_paper"].items()) + ".",
        "- Nominal IAE, ours vs paper: " + "; ".join(
            f"{c} ({_g(r['iae1'])}, {_g(r['iae2'])}) vs ({_g(r['paper_iae1'])}, "
            f"{_g(r['paper_iae2'])})" for c, r in nom.items()) + ".",
        "- No torque limit (the paper's setting). Peak torques: " + ", ".join(
            f"{k} {v:.3g} N m" for k, v in s["peak_torque"].items())
        + f"; rows above the env's default {DEFAULT_TORQUE_LIMIT:g} N m limit (of "
        f"{s['n_scenarios']}): " + ", ".join(
            f"{k} {v}" for k, v in s["over_default_torque_limit"].items()) + ".",
        "- Tuned nominal COF: " + ", ".join(
            f"{LABELS[k]} {t[k]['cof']:.4g}" for k in PAPER_KINDS) + ".",
        "- Sampled at 1e-4 s (a digital implementation), the tuned controllers stay stable in "
        + ", ".join(f"{k} {v}" for k, v in s["sampled_survives"].items())
        + f" of {s['n_scenarios']} scenarios; nominal sampled IAE: " + "; ".join(
            f"{c} " + ("diverged" if r["sampled_diverged"] else
                       f"({_g(r['sampled_iae1'])}, {_g(r['sampled_iae2'])})")
            for c, r in nom.items()) + ".", "",
        "## Tables", "",
        "- [Table 4](table4.md) ([CSV](table4.csv)), [Table 5](table5.md) "
        "([CSV](table5.csv)), [Table 6](table6.md) ([CSV](table6.csv))",
        "- [Tuned gains beside Table 4's](gains.md)", "",
        "## Beyond the paper", "",
        "The model-based baselines (computed torque and PD with gravity compensation on a "
        "designer's model that does not know the payload), tuned and judged like the paper's "
        "three: [beyond_paper.md](beyond_paper.md) ([CSV](beyond_paper.csv)). Mean COF over "
        "the 16 scenarios: " + ", ".join(
            f"{c} {_g(v['mean_cof'])} (peak {v['peak_torque']:.3g} N m)"
            for c, v in results["beyond_paper"]["summary"].items()) + ".", "",
        "## Figures", "",
    ]
    for key, name in results["figures"].items():
        lines.append(f"![{key}]({name})")
    lines += ["", "## Assumptions", "",
              "Continuous timing (the controllers inside the RK4 ODE at 1e-4 s), no actuator "
              "torque limit, eq. 1 with g22 = 0, eqs. 4-5 read as printed; see "
              "`docs/assumptions.md`. The conditions, versions, git commit and CPU of this run "
              "are in `results.json` under `provenance`.", ""]
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------
# Command line


#: What the run writes, for ``--help`` (``fohflc reproduce`` and ``fohflc study reproduce``).
WRITES = ("into --out: table4/5/6.md and .csv, beyond_paper.md and .csv, gains.md, "
          "gains_<kind>.json, fig2_payload.png, fig5_membership.png, fig6_surfaces.png, "
          "fig8_nominal.png, fig9_dist-both.png, convergence.png, report.md, results.json, and "
          "state.json with the tuner checkpoints in tuning/ (for --resume)")


def run(args: argparse.Namespace) -> int:
    """Handler of ``fohflc reproduce`` and ``fohflc study reproduce``.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of `add_arguments`.

    Returns
    -------
    int
        The exit code, 0.

    Raises
    ------
    ValueError
        For a bad option or output folder, before any work.
    """
    res = reproduce(args.out, budget=args.budget, seed=args.seed, overwrite=args.overwrite,
                    resume=args.resume, executor=args.executor)
    s = res["summary"]
    nom = {r["controller"]: r for r in res["tables"]["table4"]}["FOHFLC"]
    print(f"ranking FOHFLC < IOHFLC < PID holds in {s['ranking_cells']} of {s['n_cells']} "
          f"(scenario, link) cells; FOHFLC nominal IAE ({nom['iae1']:.3e}, {nom['iae2']:.3e}) "
          f"vs paper ({nom['paper_iae1']:.3e}, {nom['paper_iae2']:.3e}); "
          f"wall time {res['wall_time_s']:.0f} s")
    print(f"wrote {Path(args.out) / 'report.md'}")
    return 0


def add_subcommands(subparsers) -> None:
    """Register ``reproduce`` on an ``argparse`` subparsers object (the same command is also
    ``fohflc study reproduce``, through `add_arguments` and `run`)."""
    r = subparsers.add_parser("reproduce", help="reproduce the paper's Tables 4-6 and figures",
                              formatter_class=argparse.ArgumentDefaultsHelpFormatter,
                              description="Tune FOHFLC, IOHFLC and PID (and, beyond the "
                                          "paper, ctc and pd-gravity) with cuckoo search, "
                                          "evaluate them and the paper's gains on all 16 "
                                          f"scenarios. Writes {WRITES}.")
    add_arguments(r)


def add_arguments(r: argparse.ArgumentParser) -> None:
    """Add ``reproduce``'s options to ``r``.

    Parameters
    ----------
    r : argparse.ArgumentParser
        The parser of ``fohflc reproduce`` or of ``fohflc study reproduce``.
    """
    from fohflc._options import add_output_arguments

    add_output_arguments(r, "runs/reproduce", resume="continue an interrupted run",
                         overwrite="replace a previous run in --out")
    r.add_argument("--budget", choices=[*BUDGETS, *DEPRECATED_BUDGETS], default="paper",
                   metavar="{" + ",".join(BUDGETS) + "}",
                   help="paper: 25 nests x 100 iterations per controller; smoke: 4 x 2, a "
                        "smoke run (quick, its old name, warns)")
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--executor", default=None,
                   help="Dask scheduler address for the tuner batches (default: %(default)s = "
                        "in-process)")
    r.set_defaults(func=run)
