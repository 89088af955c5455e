"""The IAE-versus-effort trade-off of a controller: a weighted-sum sweep and its Pareto front.

Each weight ``rho`` of the sweep is one tune of ``COF + rho * effort``
(`fohflc_gym.objective.ControllerObjective` with ``effort_weight=rho``); each tuned
point is then evaluated for its COF and effort separately, and the non-dominated points form
the front. A weighted sum finds the supported (convex) part of the front only, which is the
part one picks a weight from; it reuses the project's single-objective tuners with their exact
budgets, seeds and checkpoints (docs/design.md, "Deployment conditions").

    fohflc study pareto --controller pid --control-dt 0.01 --weights 0 1e-4 1e-3 1e-2 \\
        --budget 500 --out runs/pareto
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from fohflc.studies.toolkit import StudyFolder, parse_budget


def pareto_mask(cost: npt.ArrayLike, effort: npt.ArrayLike) -> np.ndarray:
    """True for the points no other point beats in both ``cost`` and ``effort`` (lower is
    better; a point equal to another in both is kept)."""
    c, e = np.asarray(cost, dtype=float), np.asarray(effort, dtype=float)
    keep = np.ones(len(c), dtype=bool)
    for i in range(len(c)):
        dominated = (c <= c[i]) & (e <= e[i]) & ((c < c[i]) | (e < e[i]))
        keep[i] = not dominated.any()
    return keep


def sweep(kind: str, weights, budget: int, seed: int = 0, measure: str = "squared",
          out: Path | None = None, progress: bool = False, **objective_kwargs) -> dict:
    """Tune ``kind`` once per effort weight; the points, their COF and effort, and the front."""
    from fohflc_gym.objective import ControllerObjective
    from tuners.cuckoo import CuckooSearch

    points: list[dict[str, Any]] = []
    for rho in weights:
        f = ControllerObjective(kind, effort_weight=rho, effort_measure=measure,
                                **objective_kwargs)
        ckpt = None if out is None else out / "tuning" / f"rho-{rho:g}"
        res = CuckooSearch().minimize(f, f.bounds, budget=budget, seed=seed, scale=f.scale,
                                      checkpoint=ckpt, resume=ckpt is not None)
        r = f.evaluate(res.x)
        effort = r.effort if measure == "squared" else r.torque_variation
        points.append({"effort_weight": float(rho), "objective": float(res.fun),
                       "cof": float(r.cof), "effort": float(effort),
                       "peak_torque": [float(v) for v in r.peak_torque],
                       "diverged": bool(r.diverged), "params": f.params(res.x)})
        if progress:
            print(f"rho = {rho:g}: COF {r.cof:.4g}, effort {effort:.4g}")
    mask = pareto_mask([p["cof"] for p in points], [p["effort"] for p in points])
    for p, m in zip(points, mask, strict=True):
        p["on_front"] = bool(m)
    return {"controller": kind, "measure": measure, "budget": budget, "seed": seed,
            "points": points}


def plot_front(res: dict, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    from fohflc_gym.plots import controller_colors

    color = controller_colors([res["controller"]])[res["controller"]]
    fig = Figure(figsize=(5.5, 4), layout="constrained")
    ax = fig.subplots()
    pts = sorted(res["points"], key=lambda p: p["effort"])
    front = [p for p in pts if p["on_front"]]
    ax.plot([p["effort"] for p in front], [p["cof"] for p in front], "-", color=color, lw=1)
    for p in pts:
        ax.plot(p["effort"], p["cof"], "o" if p["on_front"] else "x", color=color)
        ax.annotate(f"ρ={p['effort_weight']:g}", (p["effort"], p["cof"]), fontsize=7,
                    xytext=(3, 3), textcoords="offset points")
    ax.set_xscale("log")
    ax.set_yscale("log")
    unit = "N² m² s" if res["measure"] == "squared" else "N m"
    ax.set_xlabel(f"effort ({res['measure']}) [{unit}]")
    ax.set_ylabel("COF [rad s]")
    ax.set_title(f"{res['controller']}: COF against effort")
    ax.grid(True, which="both", alpha=0.3)
    fig.savefig(path, dpi=120)
    return path


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--controller", default="pid", help="controller kind")
    p.add_argument("--weights", type=float, nargs="+", default=[0.0, 1e-4, 1e-3, 1e-2],
                   help="effort weights rho >= 0, one tune each")
    p.add_argument("--measure", choices=("squared", "variation"), default="squared")
    from fohflc._options import add_budget, add_control_dt, add_output_arguments

    add_budget(p, "quick")
    p.add_argument("--seed", type=int, default=0)
    add_control_dt(p, "sampled timing at this period [s] (default: continuous)")
    p.add_argument("--duration", type=float, default=None, help="shorten the scenario [s]")
    add_output_arguments(p, "runs/pareto", resume="continue the sweep in --out",
                         overwrite="replace the outputs in --out")


def run(args: argparse.Namespace) -> int:
    """``fohflc study pareto``: check the options and the folder, then sweep."""
    from fohflc_gym.scenarios import get_scenario

    budget = parse_budget(args.budget)
    if any(not (math.isfinite(w) and w >= 0) for w in args.weights):
        raise ValueError(f"--weights must be finite numbers >= 0, got {args.weights}")
    sc = get_scenario("nominal")
    if args.duration is not None:
        sc = sc.replace(duration=args.duration)
    kw = ({"timing": "continuous"} if args.control_dt is None else
          {"timing": "sampled", "control_dt": args.control_dt})
    from fohflc_gym.objective import ControllerObjective

    ControllerObjective(args.controller, sc, **kw)  # bad kind / period: refused before work
    conditions = {"controller": args.controller, **kw, "weights": args.weights,
                  "budget": budget, "seed": args.seed, "duration": sc.duration}
    # more weights may be added to a sweep: each has its own checkpoint
    with StudyFolder(args.out, "pareto", ("front.json", "front.png"), ("tuning",),
                     resume=args.resume, overwrite=args.overwrite,
                     config={**conditions, "measure": args.measure}, extendable=("weights",),
                     record="front.json", config_of=lambda rec: {
                         **rec["provenance"]["conditions"], "measure": rec.get("measure")}
                     ) as out:
        return _run(args, sc, kw, conditions, out)


def _run(args: argparse.Namespace, sc, kw: dict, conditions: dict, out: Path) -> int:
    from fohflc_gym.provenance import display_path, provenance, write_json

    t0 = time.perf_counter()
    res = sweep(args.controller, args.weights, conditions["budget"], args.seed, args.measure,
                out, progress=True, scenario=sc, **kw)
    res["wall_time_s"] = round(time.perf_counter() - t0, 1)
    res["provenance"] = provenance(conditions)
    write_json(out / "front.json", res)
    plot_front(res, out / "front.png")
    n = sum(p["on_front"] for p in res["points"])
    print(f"{n} of {len(res['points'])} points on the front; wrote "
          f"{display_path(out / 'front.json')} and front.png")
    return 0


def main(argv: list[str] | None = None) -> int:
    from fohflc.studies._cli import standalone

    return standalone("pareto", __doc__, add_arguments, run, argv)


if __name__ == "__main__":
    raise SystemExit(main())
