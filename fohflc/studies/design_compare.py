"""Robust against nominal design: two finished deployment studies judged on the same scenarios.

At the period where the answer is least sure, every classical controller is also tuned
robustly (``fohflc study deployment --objective scenarios-mean``: the mean COF over a design
set) and judged on the scenarios outside that set. This study reads such a robust run
and the nominal-tuned run it is set against (the same profile, budget, seeds and evaluation
noise, so the pairs share their noise streams) and asks, per period they share:

- per kind, is the robust design better than the nominal one on the judged scenarios
  (probability of improvement over seeds x scenarios, with its 95 % interval);
- which entry wins among all of them (each kind in both designs, and NMPC from the nominal run,
  which is not tuned), by `fohflc.studies.deployment.pick_winner`'s rule, the conditioning of
  each cell folded in;
- does FOHFLC, in either design, beat the best baseline in either design.

Every number on the judged scenarios is read from the two studies' ``study.json``. For contrast,
both designs' tuned gains are also run on the design set itself (`on_design_set`: the same
evaluation noise, a few seconds; NMPC is left out there): what the robust design buys where it
was designed.

    fohflc study design-compare --robust docs/results/deployment/paper-industrial-robust-1e-3 \\
        --nominal docs/results/deployment/paper-industrial
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from fohflc.studies._report import markdown_table, number, with_interval
from fohflc.studies.deployment import conditioning_spreads, pick_winner, study_kinds
from fohflc.studies.toolkit import StudyFolder, baselines

OUT_FILES = ("design.json", "design.md", "design.png")
WRITES = ("into --out (default: --robust): design.json, design.md and design.png; refuses to "
          "replace them without --overwrite")
#: The settings both studies must share to be compared.
SHARED = ("budget", "profile", "seeds", "duration", "torque_limit", "tuner", "eval_noise_offset")


def load_study(path: str | Path, flag: str) -> dict:
    """A finished deployment study's ``study.json``; ValueError naming ``flag`` otherwise."""
    p = Path(path) / "study.json"
    if not p.is_file():
        raise ValueError(f"{flag} {path}: no study.json there (a finished `fohflc study "
                         "deployment` run writes one)")
    try:
        st = json.loads(p.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"{flag} {p}: not JSON ({exc})") from None
    if st.get("study") != "deployment" or not {"config", "cells"} <= set(st):
        raise ValueError(f"{flag} {p} is not a deployment study's record")
    return st


def _cofs(recs: list[dict], scenarios: list[str], where: str) -> np.ndarray:
    """COFs (seeds, scenarios) of a cell's records, in the order of ``scenarios``."""
    out = []
    for rec in recs:
        by = {r["scenario"]: r["cof"] for r in rec["rows"]}
        missing = [s for s in scenarios if s not in by]
        if missing:
            raise ValueError(f"{where}: no rows for scenarios {missing}")
        out.append([by[s] for s in scenarios])
    return np.array(out, dtype=float)


def check_pair(robust: dict, nominal: dict) -> tuple[list[str], list[float]]:
    """The judged scenarios and the shared periods; ValueError if the studies differ."""
    rc, nc = robust["config"], nominal["config"]
    if rc.get("objective", "nominal") == "nominal":
        raise ValueError("--robust must be a robust run (`fohflc study deployment --objective "
                         "scenarios-mean`)")
    if nc.get("objective", "nominal") != "nominal":
        raise ValueError("--nominal must be a nominal-tuned run (no --objective)")
    diff = [k for k in SHARED if rc.get(k) != nc.get(k)]
    if diff:
        raise ValueError("the studies differ in " + ", ".join(
            f"{k} ({rc.get(k)!r} against {nc.get(k)!r})" for k in diff))
    judged = list(rc["scenarios"])
    missing = [s for s in judged if s not in nc["scenarios"]]
    if missing:
        raise ValueError(f"--nominal has no rows for the judged scenarios {missing}")
    periods = [p for p in rc["periods"] if p in nc["periods"]]
    if not periods:
        raise ValueError(f"the studies share no period ({rc['periods']} against "
                         f"{nc['periods']})")
    return judged, periods


def _kinds(robust: dict, nominal: dict) -> list[str]:
    """The kinds either study tuned (`fohflc.studies.deployment.study_kinds`), in order."""
    return list(dict.fromkeys([*study_kinds(robust["config"]),
                               *study_kinds(nominal["config"])]))


def on_design_set(robust: dict, nominal: dict, period: float) -> dict[str, np.ndarray]:
    """Entry -> COFs (seeds, design scenarios) of each kind's tuned gains in both designs on
    the robust run's design set, with the evaluation noise of the cells (1000 + seed)."""
    from fohflc.studies.deployment import evaluate_gains
    from fohflc.studies.toolkit import EVAL_NOISE_OFFSET, period_label

    rc = robust["config"]
    names = rc["design_scenarios"]
    cfg = {"duration": rc["duration"], "profile": rc["profile"]}
    out = {}
    for design, st in (("robust", robust), ("nominal", nominal)):
        for k in _kinds(robust, nominal):
            recs = st["cells"].get(f"{k}-{period_label(period)}")
            if recs:
                out[f"{k} ({design})"] = np.array([
                    [r["cof"] for r in evaluate_gains(
                        k, np.array(rec["tune"]["x"]), period,
                        EVAL_NOISE_OFFSET + rec["config"]["seed"], cfg, names)]
                    for rec in recs])
    return out


def compare(robust: dict, nominal: dict, reps: int | None = None) -> dict[str, Any]:
    """Per shared period: the two designs per kind, the winner over all, FOHFLC against the
    best baseline. ``reps``: bootstrap replicates (default: the robust study's)."""
    from fohflc_gym import stats

    judged, periods = check_pair(robust, nominal)
    reps = int(reps or robust["config"]["reps"])
    out: dict[str, Any] = {"judged_scenarios": judged,
                           "design_scenarios": robust["config"]["design_scenarios"],
                           "objective": robust["config"]["objective"], "reps": reps,
                           "periods": {}}
    for period in periods:
        lab = f"{period:g}"
        comp: dict[str, np.ndarray] = {}
        info: dict[str, dict] = {}
        for design, st in (("robust", robust), ("nominal", nominal)):
            for k in _kinds(robust, nominal):
                recs = st["cells"].get(f"{k}-{lab}")
                if recs:
                    name = f"{k} ({design})"
                    comp[name] = _cofs(recs, judged, f"{design} {k} at {lab} s")
                    info[name] = {"conditioning_per_seed": conditioning_spreads(recs)}
        for recs in [nominal["cells"].get(f"nmpc-{lab}")]:
            if recs:
                comp["nmpc"] = _cofs(recs, judged, f"nominal nmpc at {lab} s")
                info["nmpc"] = {"conditioning_per_seed": None}  # not measured
        poi = {f"{a} < {b}": stats.poi_ci(comp[a], comp[b], reps=reps)
               for a in comp for b in comp if a != b}
        kinds = {}
        for k in _kinds(robust, nominal):
            r, n = f"{k} (robust)", f"{k} (nominal)"
            if r in comp and n in comp:
                kinds[k] = {
                    "robust_mean_iqm": stats.stratified_bootstrap_ci(comp[r].mean(axis=1),
                                                                     "iqm", reps),
                    "nominal_mean_iqm": stats.stratified_bootstrap_ci(comp[n].mean(axis=1),
                                                                      "iqm", reps),
                    "poi_robust_better": poi[f"{r} < {n}"],
                    "robust_sure_better": poi[f"{r} < {n}"][1] > 0.5,
                    "nominal_sure_better": poi[f"{r} < {n}"][2] < 0.5,
                    "robust_conditioning": max(info[r]["conditioning_per_seed"] or [np.nan]),
                    "nominal_conditioning": max(info[n]["conditioning_per_seed"] or [np.nan]),
                    "diverged_runs": {"robust": int(sum(
                        r_["diverged"] for rec in robust["cells"][f"{k}-{lab}"]
                        for r_ in rec["rows"] if r_["scenario"] in judged)),
                        "nominal": int(sum(
                            r_["diverged"] for rec in nominal["cells"][f"{k}-{lab}"]
                            for r_ in rec["rows"] if r_["scenario"] in judged))},
                }
        entry: dict[str, Any] = {"kinds": kinds,
                                 "mean_iqm": {e: stats.stratified_bootstrap_ci(
                                     c.mean(axis=1), "iqm", reps) for e, c in comp.items()},
                                 "values": {e: c.tolist() for e, c in comp.items()},
                                 "conditioning_per_seed": {e: i["conditioning_per_seed"]
                                                           for e, i in info.items()}}
        entry.update(pick_winner(comp, info, poi, list(comp), reps))
        fo = [e for e in comp if e.startswith("fohflc ")]
        base = [e for e in comp if e.split(" ")[0] in baselines()]
        pairs = {f"{a} < {b}": poi[f"{a} < {b}"] for a in fo for b in base}
        # FOHFLC's better design against the baseline entry it is least likely to beat
        best_fo = max(fo, key=lambda a: min(poi[f"{a} < {b}"][0] for b in base))
        top = min(base, key=lambda b: poi[f"{best_fo} < {b}"][0])
        entry["fohflc_vs_best_baseline"] = {"fohflc": best_fo, "baseline": top,
                                            "poi": poi[f"{best_fo} < {top}"], "all": pairs}
        ds = on_design_set(robust, nominal, period)
        entry["design_set"] = {
            "values": {e: c.tolist() for e, c in ds.items()},
            "kinds": {k: {"robust_mean_iqm": stats.stratified_bootstrap_ci(
                              ds[f"{k} (robust)"].mean(axis=1), "iqm", reps),
                          "nominal_mean_iqm": stats.stratified_bootstrap_ci(
                              ds[f"{k} (nominal)"].mean(axis=1), "iqm", reps),
                          "poi_robust_better": stats.poi_ci(ds[f"{k} (robust)"],
                                                            ds[f"{k} (nominal)"], reps=reps)}
                      for k in kinds}}
        out["periods"][lab] = entry
    return out


def report_markdown(res: dict, robust_dir: str, nominal_dir: str) -> str:
    lines = ["# Robust against nominal design", "",
             f"Robust run: `{robust_dir}` (tuned on the mean COF over "
             + ", ".join(f"`{n}`" for n in res["design_scenarios"])
             + f"); nominal-tuned run: `{nominal_dir}`. Both judged on the "
             f"{len(res['judged_scenarios'])} scenarios outside the design set: "
             + ", ".join(f"`{n}`" for n in res["judged_scenarios"]) + ". "
             "Mean COF: per seed, the mean over those scenarios; IQM over seeds with its 95 % "
             f"stratified-bootstrap interval ({res['reps']} replicates). P(robust better): the "
             "probability that a robust seed beats a nominal-tuned seed on a scenario, over "
             "seeds x scenarios. Conditioning: the largest relative COF spread of a cell's "
             "gains under last-bit perturbations (nominal scenario).", ""]
    for lab, e in res["periods"].items():
        lines += [f"## {lab} s", ""]
        rows = []
        for k, v in e["kinds"].items():
            verdict = ("robust" if v["robust_sure_better"] else
                       "nominal" if v["nominal_sure_better"] else "not sure")
            rows.append([k, with_interval(v["robust_mean_iqm"]),
                         with_interval(v["nominal_mean_iqm"]),
                         with_interval(v["poi_robust_better"]), verdict,
                         f"{number(100 * v['robust_conditioning'], 2)} % / "
                         f"{number(100 * v['nominal_conditioning'], 2)} %",
                         f"{v['diverged_runs']['robust']} / {v['diverged_runs']['nominal']}"])
        lines += [markdown_table(["kind", "robust: mean COF IQM", "nominal-tuned: mean COF IQM",
                                  "P(robust better)", "better design", "conditioning r / n",
                                  "diverged runs r / n"], rows, right_from=1), ""]
        sure = ("sure" if e["winner_sure"] else
                "not sure (within the conditioning of "
                + ", ".join(e["winner_within_conditioning"]) + ")"
                if e["winner_within_conditioning"] else "not sure")
        lines += ["**Winner over every entry (each kind in both designs"
                  + (", and NMPC" if "nmpc" in e["mean_iqm"] else "")
                  + f"): {e['winner']}** ({sure}; lowest interval bound of its probability of "
                  "improvement over each other entry: "
                  + ", ".join(f"{k} {v:.3g}" for k, v in sorted(
                      e["winner_poi_low"].items(), key=lambda kv: kv[1])[:3])
                  + ", ...).", ""]
        fb = e["fohflc_vs_best_baseline"]
        lines += [f"FOHFLC against the baseline entry its better design is least likely to "
                  f"beat, {fb['baseline']}: P(FOHFLC better) = "
                  + ", ".join(f"{with_interval(v)} ({k.split(' < ')[0]})"
                              for k, v in fb["all"].items()
                              if k.endswith(f" < {fb['baseline']}")) + ".", "",
                  "![mean COF per seed](design.png)", ""]
        rows = []
        for k, v in e["design_set"]["kinds"].items():
            p_ = v["poi_robust_better"]
            rows.append([k, with_interval(v["robust_mean_iqm"]),
                         with_interval(v["nominal_mean_iqm"]), with_interval(p_),
                         "robust" if p_[1] > 0.5 else "nominal" if p_[2] < 0.5 else "not sure"])
        lines += ["For contrast, on the design set itself (" + ", ".join(
                      f"`{n}`" for n in res["design_scenarios"]) + "; the same evaluation "
                  "noise; NMPC not run):", "",
                  markdown_table(["kind", "robust: mean COF IQM", "nominal-tuned: mean COF IQM",
                                  "P(robust better)", "better design"], rows, right_from=1),
                  ""]
    return "\n".join(lines) + "\n"


def plot(res: dict, path: Path) -> Path:
    """Per shared period, each entry's per-seed mean COF on the judged scenarios (dots) and its
    IQM (bar); one colour per controller kind, the robust design hatched."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from fohflc_gym.plots import controller_colors

    periods = list(res["periods"])
    fig, axes = plt.subplots(1, len(periods), figsize=(9, 4.2), squeeze=False)
    for ax, lab in zip(axes[0], periods, strict=True):
        e = res["periods"][lab]
        names = list(e["values"])
        colours = controller_colors(names)  # by the first word: the kind
        for i, n in enumerate(names):
            vals = np.array(e["values"][n]).mean(axis=1)
            c = colours[n]
            ax.bar(i, e["mean_iqm"][n][0], color=c, alpha=0.45,
                   hatch="//" if "(robust)" in n else None, edgecolor=c)
            ax.plot(np.full(vals.size, i), vals, "o", color=c, ms=4)
        ax.set_xticks(range(len(names)), names, rotation=60, ha="right", fontsize=8)
        ax.set_yscale("log")
        ax.set_ylabel("mean COF over the judged scenarios")
        ax.set_title(f"{lab} s: winner {e['winner']}")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def run(args: argparse.Namespace) -> int:
    """``fohflc study design-compare``: check both studies and the folder, then compare."""
    robust = load_study(args.robust, "--robust")
    nominal = load_study(args.nominal, "--nominal")
    if args.reps is not None and args.reps < 100:
        raise ValueError(f"--reps must be >= 100 bootstrap replicates, got {args.reps}")
    check_pair(robust, nominal)
    # it writes beside the robust deployment study it reads (its default --out)
    with StudyFolder(args.out or args.robust, "design-compare", OUT_FILES,
                     overwrite=args.overwrite, record="design.json",
                     foreign=("deployment",), resumable=False) as out:
        return _run(args, robust, nominal, out)


def _run(args: argparse.Namespace, robust: dict, nominal: dict, out: Path) -> int:
    from fohflc_gym.provenance import display_path, provenance, write_json

    res = compare(robust, nominal, args.reps)
    rd, nd = display_path(Path(args.robust)), display_path(Path(args.nominal))
    (out / "design.md").write_text(report_markdown(res, rd, nd))
    plot(res, out / "design.png")
    conditions = {"robust": rd, "nominal": nd, "reps": res["reps"],
                  "robust_config": robust["config"], "nominal_config": nominal["config"]}
    write_json(out / "design.json", {"study": "design-compare", "config": conditions, **res,
                                     "provenance": provenance(conditions)})
    print((out / "design.md").read_text())
    print(f"wrote {display_path(out / 'design.md')}, design.json, design.png")
    return 0


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--robust", required=True,
                   help="a finished robust deployment study (--objective scenarios-mean)")
    p.add_argument("--nominal", required=True,
                   help="the finished nominal-tuned deployment study to set it against")
    from fohflc._options import add_output_arguments

    add_output_arguments(p, None, out_help="output folder (default: --robust)",
                         overwrite="replace earlier results")
    p.add_argument("--reps", type=int, default=None,
                   help="bootstrap replicates (default: the robust study's)")


def main(argv: list[str] | None = None) -> int:
    from fohflc.studies._cli import standalone

    return standalone("design_compare", __doc__, add_arguments, run, argv)


if __name__ == "__main__":
    raise SystemExit(main())
