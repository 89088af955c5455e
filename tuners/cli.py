"""``fohflc tune`` and ``fohflc compare-tuners``.

Wire them into the ``fohflc`` program with :func:`add_subcommands`::

    sub = parser.add_subparsers(dest="command", required=True)
    tuners.cli.add_subcommands(sub)
    args = parser.parse_args(argv)
    return args.func(args)          # an int exit code; a ValueError means bad input
"""

from __future__ import annotations

import argparse
import csv
import json
import platform
import time
from pathlib import Path
from typing import Any

import numpy as np

CONTROLLERS = ("fohflc", "iohflc", "pid")


def _value(text: str) -> Any:
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def _settings(items: list[str] | None, prefixed: bool) -> dict:
    """``KEY=VALUE`` (or ``TUNER.KEY=VALUE``) items -> settings; values are JSON, else strings."""
    out: dict = {}
    for item in items or []:
        key, sep, val = item.partition("=")
        if not sep or not key:
            form = "TUNER.KEY=VALUE" if prefixed else "KEY=VALUE"
            raise ValueError(f"--set takes {form}, got {item!r}")
        if prefixed:
            tuner, dot, key = key.partition(".")
            if not dot or not key:
                raise ValueError(f"--set takes TUNER.KEY=VALUE (e.g. cuckoo.pa=0.3), got {item!r}")
            out.setdefault(tuner, {})[key] = _value(val)
        else:
            out[key] = _value(val)
    return out


def _objective(args: argparse.Namespace):
    from fohflc_gym.scenarios import get_scenario
    from tuners.objectives import ControllerObjective

    sc = get_scenario(args.scenario)
    if args.duration is not None:
        if not args.duration > 0:
            raise ValueError(f"--duration must be > 0 s, got {args.duration}")
        sc = sc.replace(duration=args.duration)
    return ControllerObjective(args.controller, sc, timing=args.timing,
                               control_dt=args.control_dt)


def _provenance() -> dict:
    import os

    import fohflc_gym

    return {"fohflc_gym": fohflc_gym.__version__, "python": platform.python_version(),
            "numpy": np.__version__, "machine": platform.machine(),
            "cpu_count": os.cpu_count(), "date": time.strftime("%Y-%m-%d %H:%M:%S %z")}


def _make_tuner(name: str, settings: dict):
    import inspect

    import tuners

    cls = tuners.get(name)
    try:
        return cls(**settings)
    except TypeError as exc:  # an unknown keyword
        known = [p for p in inspect.signature(cls.__init__).parameters if p != "self"]
        raise ValueError(f"tuner {name!r}: {exc}; its settings are {known}") from exc


def cmd_tune(args: argparse.Namespace) -> int:
    """Tune one controller with one tuner; write gains, history, plot and a summary."""
    from tqdm.auto import tqdm

    from tuners.executors import make_executor
    from tuners.plots import plot_convergence

    f = _objective(args)
    tuner = _make_tuner(args.tuner, _settings(args.set, prefixed=False))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    budget = args.budget if args.budget is not None else tuner.default_budget(f.layout.dim)
    if budget is None:
        raise ValueError(f"--budget is required for tuner {args.tuner!r}")
    executor, close = make_executor(args.executor)
    bar = tqdm(total=budget, unit="eval", desc=f"tune {args.controller} ({args.tuner})",
               disable=args.quiet)

    def progress(p) -> None:
        bar.update(p.n_evals - bar.n)
        bar.set_postfix_str(f"best COF {p.best_fun:.5g}")

    try:
        res = tuner.minimize(f, f.bounds, budget=budget, seed=args.seed, scale=f.scale,
                             callback=progress, checkpoint=out / "checkpoint",
                             resume=args.resume, executor=executor)
    finally:
        bar.close()
        close()
    final = f.evaluate(res.x)  # per-link IAE of the best point; not counted in the budget
    config = {"controller": args.controller, "tuner": args.tuner, "settings": res.settings,
              "budget": budget, "seed": args.seed, "scenario": f.scenario.to_dict(),
              "timing": args.timing, "control_dt": args.control_dt,
              "executor": args.executor or "none"}
    gains = {"kind": args.controller, "params": f.params(res.x), "cof": res.fun,
             "iae": [float(v) for v in final.iae], "diverged": final.diverged,
             "scenario": f.scenario.name, "tuner": args.tuner, "seed": args.seed,
             "budget": budget, "nfev": res.nfev, "provenance": _provenance()}
    (out / "gains.json").write_text(json.dumps(gains, indent=2))
    summary = {"command": "tune", "config": config, "result": res.to_dict(),
               "best": {"params": f.params(res.x), "cof": res.fun,
                        "iae": gains["iae"], "diverged": final.diverged,
                        "peak_torque": [float(v) for v in final.peak_torque]},
               "provenance": _provenance()}
    (out / "tune.json").write_text(json.dumps(summary, indent=2))
    res.history.save(out / "history.npz")
    with open(out / "history.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["evaluation", "batch", "cof", "best_cof", *f.names])
        best = res.history.best_so_far()
        for i, (x, v) in enumerate(zip(res.history.x, res.history.fun, strict=True)):
            w.writerow([i + 1, int(res.history.batch[i]), f"{v:.10g}", f"{best[i]:.10g}",
                        *(f"{t:.10g}" for t in x)])
    png = plot_convergence({args.tuner: [res.history]}, budget, out / "convergence.png",
                           title=f"{args.tuner} on {args.controller}, {f.scenario.name}, "
                                 f"seed {args.seed}", ylabel="COF", points=True)
    print(f"{args.tuner} on {args.controller} ({f.scenario.name}): best COF = {res.fun:.6g} "
          f"(IAE1 = {final.iae[0]:.4g}, IAE2 = {final.iae[1]:.4g} rad s) after {res.nfev} "
          f"evaluations in {res.wall_time:.1f} s; {res.message}")
    print(f"wrote {out / 'gains.json'}, {out / 'tune.json'}, {out / 'history.csv'} and {png}")
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    """Compare tuners at equal budget and seeds; write table, p-values and plot."""
    from tuners.compare import compare, write_report
    from tuners.executors import make_executor

    f = _objective(args)
    names = [t.strip() for t in args.tuners.split(",") if t.strip()]
    if len(set(names)) != len(names):
        raise ValueError(f"--tuners lists a tuner twice: {args.tuners!r}")
    settings = _settings(args.set, prefixed=True)
    unknown = set(settings) - set(names)
    if unknown:
        raise ValueError(f"--set names tuners not in --tuners: {sorted(unknown)}")
    if args.seeds < 1:
        raise ValueError(f"--seeds must be >= 1, got {args.seeds}")
    specs = {t: settings.get(t, {}) for t in names}
    seeds = list(range(args.seed0, args.seed0 + args.seeds))
    out = Path(args.out)
    executor, close = make_executor(args.executor)
    try:
        cmp = compare(f, f.bounds, specs, args.budget, seeds, scale=f.scale, out=out,
                      resume=args.resume, executor=executor, distribute=args.distribute,
                      progress=not args.quiet, value_name="best COF")
    finally:
        close()
    config = {"controller": args.controller, "tuners": specs, "budget": args.budget,
              "seeds": seeds, "scenario": f.scenario.to_dict(), "timing": args.timing,
              "control_dt": args.control_dt, "executor": args.executor or "none",
              "distribute": args.distribute, "provenance": _provenance()}
    paths = write_report(cmp, out, config, value_name="best COF",
                         title=f"{args.controller} on {f.scenario.name}: {', '.join(names)}")
    print(cmp.markdown("best COF"))
    print("wrote " + ", ".join(str(p) for p in paths.values()))
    return 0


def _common(p: argparse.ArgumentParser) -> None:
    from fohflc_gym.scenarios import SCENARIOS

    p.add_argument("--controller", choices=CONTROLLERS, default="fohflc")
    p.add_argument("--scenario", choices=list(SCENARIOS), default="nominal")
    p.add_argument("--duration", type=float, default=None,
                   help="shorten the scenario to this many seconds (quick runs and tests)")
    p.add_argument("--timing", choices=("continuous", "sampled"), default="continuous")
    p.add_argument("--control-dt", type=float, default=None,
                   help="sample period for --timing sampled [s]")
    p.add_argument("--executor", default=None,
                   help="none (default: in-process, all cores), processes[:N], threads[:N], "
                        "dask-local[:N], or a Dask scheduler address tcp://host:port")
    p.add_argument("--resume", action="store_true",
                   help="continue the run checkpointed in --out")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def add_subcommands(subparsers) -> None:
    """Register ``tune`` and ``compare-tuners`` on an ``argparse`` subparsers object."""
    t = subparsers.add_parser(
        "tune", help="tune a controller's parameters on a scenario's COF",
        description="Tune FOHFLC, IOHFLC or PID parameters by minimising the COF (eq. 13). "
                    "Writes gains.json (for fohflc simulate --gains), tune.json, history.csv, "
                    "history.npz, convergence.png and a resumable checkpoint/ into --out.")
    _common(t)
    t.add_argument("--tuner", default="cuckoo", help="a name from tuners.available()")
    t.add_argument("--budget", type=int, default=None,
                   help="objective evaluations (default: the tuner's own, e.g. 5025 for cuckoo's "
                        "25 nests x 100 iterations)")
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="a tuner setting, e.g. --set n_nests=30 (value parsed as JSON)")
    t.add_argument("--out", default="runs/tune", help="output folder")
    t.set_defaults(func=cmd_tune)

    c = subparsers.add_parser(
        "compare-tuners", help="compare tuners at equal budget and seeds",
        description="Run each tuner on each seed with the same budget; write compare.md "
                    "(median, IQR and best of the best COF, wall time, evaluations; pairwise "
                    "Mann-Whitney U p-values), compare.json, compare.csv and convergence.png.")
    _common(c)
    c.add_argument("--tuners", default="cuckoo,random,de,rl", help="comma-separated names")
    c.add_argument("--budget", type=int, required=True, help="objective evaluations per run")
    c.add_argument("--seeds", type=int, default=5, help="number of seeds (the same for all)")
    c.add_argument("--seed0", type=int, default=0, help="first seed")
    c.add_argument("--set", action="append", metavar="TUNER.KEY=VALUE",
                   help="a tuner setting, e.g. --set de.popsize=5")
    c.add_argument("--distribute", choices=("batches", "runs"), default="batches",
                   help="with --executor: fan out each batch (default) or whole runs")
    c.add_argument("--out", default="runs/compare-tuners", help="output folder")
    c.set_defaults(func=cmd_compare)
