"""``fohflc tune`` and ``fohflc compare-tuners``: the tuners of `tuners` on the core's
tuning objective (`fohflc_gym.objective.ControllerObjective`).

Wire them into a program with `add_subcommands` (``fohflc.cli`` does)::

    sub = parser.add_subparsers(dest="command", required=True)
    fohflc.tune.add_subcommands(sub)
    args = parser.parse_args(argv)
    return args.func(args)          # an int exit code; a ValueError means bad input
"""

from __future__ import annotations

import argparse
import csv
import json
import shutil
from pathlib import Path
from typing import Any

import numpy as np

from fohflc._options import (
    add_control_dt,
    add_deployment_arguments,
    add_executor,
    add_progress,
    add_torque_limit,
    resolve_deployment,
)
from fohflc._options import number as _number
from fohflc_gym.objective import OBJECTIVES  # --objective's choices

#: What ``fohflc tune`` writes into ``--out`` (besides ``checkpoint/``).
TUNE_FILES = ("gains.json", "tune.json", "history.npz", "history.csv", "convergence.png")
#: What ``fohflc compare-tuners`` writes into ``--out`` (besides ``runs/<tuner>-seed<s>/``).
COMPARE_FILES = ("compare.json", "compare.md", "compare.csv", "convergence.png", "ecdf.png",
                 "leaderboard.json")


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
    from fohflc_gym.objective import tuning_objective
    from fohflc_gym.scenarios import SCENARIOS, get_scenario

    objective = getattr(args, "objective", "nominal")
    design = getattr(args, "design_scenarios", None)
    n_seeds = getattr(args, "noise_seeds", None)
    if objective not in OBJECTIVES:  # argparse's choices catch it on the command line
        raise ValueError(f"--objective must be one of {list(OBJECTIVES)}, got {objective!r}")
    robust = OBJECTIVES[objective] is not None
    if not robust:
        for flag, v in (("--design-scenarios", design), ("--noise-seeds", n_seeds)):
            if v is not None:
                raise ValueError(f"{flag} belongs to --objective scenarios-mean or "
                                 "scenarios-worst (the nominal objective is the COF of "
                                 "--scenario)")
    elif args.scenario not in (None, "nominal"):  # the default: not a choice the user made
        raise ValueError("--scenario is the nominal objective's: with --objective "
                         f"{objective} the scenarios are --design-scenarios (default: all 16)")
    if n_seeds is not None and (isinstance(n_seeds, bool) or n_seeds < 1):
        raise ValueError(f"--noise-seeds must be an integer >= 1, got {n_seeds}")
    if design is not None:
        bad = [n for n in design if n not in SCENARIOS]
        if bad or not design:
            raise ValueError(f"--design-scenarios takes names among {list(SCENARIOS)}, got "
                             f"{bad or design}")
        if len(set(design)) != len(design):
            raise ValueError(f"--design-scenarios lists a scenario twice: {design}")
    names = ([args.scenario or "nominal"] if not robust
             else list(design) if design is not None else list(SCENARIOS))
    scs = [get_scenario(n) for n in names]
    if args.duration is not None:
        scs = [sc.replace(duration=args.duration) for sc in scs]
    sc = scs[0]
    from fohflc_gym.validation import control_dt_for_timing

    # continuous timing would ignore it (and tune the wrong loop): refused, as by the evaluator
    control_dt_for_timing(args.timing, args.control_dt, "--control-dt")
    period = args.control_dt if args.control_dt is not None else sc.sim_dt
    dep = resolve_deployment(args, args.timing, period if args.timing == "sampled" else None)
    common = dict(timing=args.timing, control_dt=args.control_dt,
                  torque_limit=args.torque_limit, deployment=dep,
                  effort_weight=args.effort_weight, effort_measure=args.effort_measure)
    if not robust:
        return tuning_objective(args.controller, scenario=sc, **common)
    n = 1 if n_seeds is None else int(n_seeds)
    if n > 1 and not dep.noisy:
        raise ValueError(f"--noise-seeds {n} needs sensor noise (--sensor-noise, or a --profile "
                         "with noise): without it every noise seed gives the same runs")
    seeds = range(dep.noise_seed, dep.noise_seed + n)
    return tuning_objective(args.controller, objective=objective, design_scenarios=scs,
                            noise_seeds=seeds, **common)


def _is_robust(f) -> bool:
    return hasattr(f, "parts")


def _objective_record(f, objective: str) -> dict:
    """What a tune record says of its objective (the design set for a robust one)."""
    if not _is_robust(f):
        return {"objective": objective}
    return {"objective": objective, "aggregate": f.aggregate,
            "design_scenarios": [p.scenario.name for p in f.parts[::len(f.noise_seeds)]],
            "noise_seeds": list(f.noise_seeds)}


def _conditions(f, **extra) -> dict:
    """The physical and numerical conditions of a run, for `fohflc_gym.provenance`."""
    if _is_robust(f):  # the parts share every condition but the scenario and noise seed
        rec = _conditions(f.parts[0], **extra)
        rec["deployment"] = {**rec["deployment"], "noise_seed": list(f.noise_seeds)}
        rec.update(scenario=None, **_objective_record(f, extra.get("objective", "")))
        return rec
    sc = f.scenario
    control_dt = f.control_dt
    if control_dt is None and f.timing == "sampled":
        control_dt = sc.sim_dt  # evaluate_batch's default
    return {"controller": f.kind, "scenario": sc.name, "duration": sc.duration,
            "timing": f.timing, "control_dt": control_dt, "sim_dt": sc.sim_dt,
            "torque_limit": f.torque_limit, "gravity": sc.plant.gravity,
            "pi_form": f.options.pi_form, "weights": list(f.weights),
            "deployment": f.deployment.to_dict(),
            "effort": {"weight": f.effort_weight, "measure": f.effort_measure}, **extra}


def load_tuner_modules(args: argparse.Namespace) -> list[str]:
    """Register the tuners of every ``--tuner-module`` (idempotent; ``fohflc.cli.main`` loads
    them once before building the parser, so that ``--tuner`` and ``--help`` list them)."""
    import tuners

    names: list[str] = []
    for spec in getattr(args, "tuner_module", None) or []:
        names += tuners.load_module(spec)
    return names


def _module_specs(args: argparse.Namespace) -> list[str]:
    """The ``--tuner-module`` specs as records hold them (no absolute paths)."""
    from tuners.registry import display_spec

    return [display_spec(spec) for spec in getattr(args, "tuner_module", None) or []]


def _origins(names) -> dict:
    """Where each tuner comes from and its version (`tuners.origin`), for provenance."""
    import tuners

    return {t: tuners.origin(t) for t in names}


def _check_checkpoint(folder: Path) -> bool:
    """Verify the checkpoint in ``folder`` if there is one (before any work); True if there is."""
    from tuners.checkpoint import Checkpoint

    ckpt = Checkpoint(folder)
    if not ckpt.exists():
        return False
    ckpt.load()  # ValueError naming the file: digest mismatch, truncated, missing key, ...
    return True


def _clear(path: Path) -> None:
    """Remove an output that ``--overwrite`` replaces."""
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path)
    elif path.exists() or path.is_symlink():
        path.unlink()


def _make_tuner(name: str, settings: dict):
    import inspect

    import tuners

    cls = tuners.get(name)
    try:
        return cls(**settings)
    except TypeError as exc:  # an unknown keyword
        known = [p for p in inspect.signature(cls.__init__).parameters if p != "self"]
        raise ValueError(f"tuner {name!r}: {exc}; its settings are {known}") from exc


def _ioh_plan(args: argparse.Namespace, f, settings: dict[str, dict], budget: int,
              early_stop: bool, resuming: bool) -> dict | None:
    """Check ``--log-ioh DIR`` before any work; None without it.

    ``ioh`` must be installed, and ``DIR/<tuner>`` (one IOHprofiler data set per tuner) must not
    exist unless ``--overwrite`` or a resumed run replaces it. The attributes every data set
    will carry are built now, so that they fail here rather than after the runs.
    """
    if getattr(args, "log_ioh", None) is None:
        return None
    try:
        import tuners.ioh  # noqa: F401  (the optional ioh package)
    except ImportError as exc:
        raise ValueError(f"--log-ioh needs the ioh package (pip install -e '.[ioh]'): {exc}") \
            from None
    from fohflc_gym.ioh_problems import log_attributes
    from fohflc_gym.provenance import prepare_out

    try:
        folder = prepare_out(args.log_ioh, list(settings), overwrite=args.overwrite or resuming,
                             flag="--overwrite (or --resume to continue the run)")
    except ValueError as exc:  # prepare_out names --out; here the folder is --log-ioh's
        msg = str(exc)
        raise ValueError("--log-ioh" + msg[len("--out"):] if msg.startswith("--out")
                         else msg) from None
    for t, s in settings.items():
        log_attributes(f, t, s, budget, early_stop=early_stop)
    return {"folder": folder, "settings": settings, "budget": budget, "early_stop": early_stop}


def _ioh_write(plan: dict | None, f, histories: dict[str, list], seeds: list[int]) -> list:
    """Write each tuner's runs into ``DIR/<tuner>`` (``fohflc_gym.ioh_problems``)."""
    if plan is None:
        return []
    from fohflc_gym.ioh_problems import log_tuner_runs

    return [log_tuner_runs(plan["folder"] / t, f, t, plan["settings"][t], plan["budget"], hs,
                           seeds, overwrite=True, early_stop=plan["early_stop"])
            for t, hs in histories.items()]


def cmd_tune(args: argparse.Namespace) -> int:
    """Tune one controller with one tuner; write gains, history, plot and a summary."""
    from tqdm.auto import tqdm

    from agents.gains import tuned_under
    from fohflc_gym.provenance import display_path, prepare_out, provenance, write_json
    from tuners.executors import make_executor
    from tuners.plots import plot_convergence

    load_tuner_modules(args)
    f = _objective(args)
    tuner = _make_tuner(args.tuner, _settings(args.set, prefixed=False))
    budget = args.budget if args.budget is not None else tuner.default_budget(f.layout.dim)
    if budget is None:
        raise ValueError(f"--budget is required for tuner {args.tuner!r}")
    budget = tuner._check_budget(budget, f.layout.dim)
    # Everything is checked before any work: the folder, what it holds, the checkpoint.
    out, ckpt = Path(args.out), Path(args.out) / "checkpoint"
    resuming = False
    if args.resume and out.is_dir():
        resuming = _check_checkpoint(ckpt)
    out = prepare_out(out, (*TUNE_FILES, "checkpoint"), overwrite=args.overwrite or resuming,
                      flag="--overwrite (or --resume to continue its run)")
    early_stop = (not args.no_early_stop) and getattr(f, "supports_bound", False) is True
    ioh_plan = _ioh_plan(args, f, {args.tuner: tuner.settings()}, budget, early_stop, resuming)
    if args.overwrite:
        _clear(ckpt)  # a fresh run; the other outputs are replaced as they are written
    executor, close = make_executor(args.executor)
    bar = tqdm(total=budget, unit="eval", desc=f"tune {args.controller} ({args.tuner})",
               disable=args.quiet)

    def progress(p) -> None:
        bar.update(p.n_evals - bar.n)
        bar.set_postfix_str(f"best COF {p.best_fun:.5g}")

    try:
        res = tuner.minimize(f, f.bounds, budget=budget, seed=args.seed, scale=f.scale,
                             callback=progress, checkpoint=ckpt, resume=args.resume,
                             executor=executor, early_stop=not args.no_early_stop)
    finally:
        bar.close()
        close()
    objective = getattr(args, "objective", "nominal")
    what = _objective_record(f, objective)
    # the best point's runs in full (not counted in the budget): per-link IAE, peak torque;
    # of a robust objective every (scenario, noise seed) part, and the IAE of the worst part
    # (scenarios-worst) or the mean over the parts (scenarios-mean)
    parts = [(p, p.evaluate(res.x)) for p in getattr(f, "parts", [f])]
    if _is_robust(f):
        x1 = np.asarray(res.x, dtype=np.float64)[None, :]
        values = [float(p(x1)[0]) for p, _ in parts]  # what f aggregates
        if f.aggregate == "max":
            worst = parts[int(max(range(len(values)), key=values.__getitem__))][1]
            iae, peak = [float(v) for v in worst.iae], [float(v) for v in worst.peak_torque]
        else:
            iae = [sum(float(r.iae[i]) for _, r in parts) / len(parts) for i in range(2)]
            peak = [max(float(r.peak_torque[i]) for _, r in parts) for i in range(2)]
        what["parts"] = [{"scenario": p.scenario.name, "noise_seed": p.deployment.noise_seed,
                          "value": v, "iae": [float(x) for x in r.iae],
                          "diverged": bool(r.diverged)}
                         for (p, r), v in zip(parts, values, strict=True)]
    else:
        iae = [float(v) for v in parts[0][1].iae]
        peak = [float(v) for v in parts[0][1].peak_torque]
    diverged = any(bool(r.diverged) for _, r in parts)
    prov = provenance(_conditions(f, seed=args.seed, budget=budget, tuner=args.tuner,
                                  tuner_settings=res.settings, executor=args.executor or "none",
                                  resumed=bool(args.resume), profile=args.profile,
                                  tuner_origins=_origins([args.tuner]),
                                  tuner_modules=_module_specs(args),
                                  **({"objective": objective} if _is_robust(f) else {})))
    design = {k: v for k, v in what.items() if k != "parts"}
    config = {"controller": args.controller, "tuner": args.tuner, "settings": res.settings,
              "budget": budget, "seed": args.seed, "scenario": f.scenario.to_dict(),
              "timing": args.timing, "control_dt": args.control_dt,
              "torque_limit": f.torque_limit, "executor": args.executor or "none",
              "early_stop": early_stop, **design,
              **({"log_ioh": display_path(ioh_plan["folder"] / args.tuner)} if ioh_plan
                 else {})}
    label = f.scenario.name if not _is_robust(f) else \
        f"{objective} of {len(design['design_scenarios'])} scenarios"
    gains = {"kind": args.controller, "params": f.params(res.x), "cof": res.fun,
             "iae": iae, "diverged": diverged,
             "scenario": label, "torque_limit": f.torque_limit, "tuner": args.tuner,
             "seed": args.seed, "budget": budget, "nfev": res.nfev,
             "config": {"objective": design, "timing": args.timing,
                        "control_dt": args.control_dt,
                        "deployment": prov["conditions"]["deployment"],
                        "early_stop": early_stop},
             # what `fohflc evaluate`/`simulate` compare their conditions with, and
             # `--gains tuned` matches (agents.gains)
             "tuned_under": tuned_under(args.timing, prov["conditions"]["control_dt"],
                                        prov["conditions"]["deployment"], f.torque_limit),
             "provenance": prov}
    write_json(out / "gains.json", gains)
    steps = None
    if executor is None:  # workers count on their copies
        counts = [p.step_counts() for p in getattr(f, "parts", [f])]
        steps = {k: sum(c[k] for c in counts) for k in ("simulated", "full",
                                                         "cut_by_early_stop")}
        steps["saved_fraction"] = (1.0 - steps["simulated"] / steps["full"]) \
            if steps["full"] else 0.0
    summary = {"command": "tune", "config": config, "objective": what, "result": res.to_dict(),
               "rk4_steps": steps,
               "best": {"params": f.params(res.x), "cof": res.fun,
                        "iae": iae, "diverged": diverged, "peak_torque": peak},
               "provenance": prov}
    write_json(out / "tune.json", summary)
    res.history.save(out / "history.npz")
    with open(out / "history.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        # cof_is_bound = 1: the run was stopped early, its cof only a lower bound (last column,
        # so readers of the earlier layout are unaffected)
        w.writerow(["evaluation", "batch", "cof", "best_cof", *f.names, "cof_is_bound"])
        best = res.history.best_so_far()
        for i, (x, v) in enumerate(zip(res.history.x, res.history.fun, strict=True)):
            w.writerow([i + 1, int(res.history.batch[i]), f"{v:.10g}", f"{best[i]:.10g}",
                        *(f"{t:.10g}" for t in x), int(res.history.is_bound[i])])
    png = plot_convergence({args.tuner: [res.history]}, budget, out / "convergence.png",
                           title=f"{args.tuner} on {args.controller}, {label}, "
                                 f"seed {args.seed}", ylabel="COF", points=True)
    print(f"{args.tuner} on {args.controller} ({label}, torque limit "
          f"{f.torque_limit:g} N m): best COF = {res.fun:.6g} "
          f"(IAE1 = {iae[0]:.4g}, IAE2 = {iae[1]:.4g} rad s) after {res.nfev} "
          f"evaluations in {res.wall_time:.1f} s; {res.message}")
    if steps is not None and steps["full"]:
        print(f"RK4 steps simulated: {steps['simulated']:,} of {steps['full']:,} for full-length "
              f"runs ({100 * steps['saved_fraction']:.1f} % saved; early stopping cut "
              f"{steps['cut_by_early_stop']:,})")
    logged = _ioh_write(ioh_plan, f, {args.tuner: [res.history]}, [args.seed])
    shown = [display_path(out / n) for n in ("gains.json", "tune.json", "history.csv")]
    print(f"wrote {', '.join(shown)} and {display_path(png)}")
    if logged:
        print(f"wrote the IOHprofiler data set {display_path(logged[0])} (IOHanalyzer, "
              "iohinspector)")
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    """Compare tuners at equal budget and seeds; write table, p-values and plot."""
    from fohflc_gym.provenance import display_path, prepare_out, provenance
    from tuners.compare import compare, write_report
    from tuners.executors import make_executor

    load_tuner_modules(args)
    f = _objective(args)
    names = [t.strip() for t in args.tuners.split(",") if t.strip()]
    if not names:
        raise ValueError(f"--tuners must name at least one tuner, got {args.tuners!r}")
    if len(set(names)) != len(names):
        raise ValueError(f"--tuners lists a tuner twice: {args.tuners!r}")
    settings = _settings(args.set, prefixed=True)
    unknown = set(settings) - set(names)
    if unknown:
        raise ValueError(f"--set names tuners not in --tuners: {sorted(unknown)}")
    specs = {t: settings.get(t, {}) for t in names}
    full = {}
    for t, kw in specs.items():  # unknown tuners, bad settings and budgets fail before any work
        tuner = _make_tuner(t, kw)
        tuner._check_budget(args.budget, f.layout.dim)
        full[t] = tuner.settings()
    seeds = list(range(args.seed0, args.seed0 + args.seeds))
    runs = [f"runs/{t}-seed{s}" for t in names for s in seeds]
    out = Path(args.out)
    resuming = False
    if args.resume and out.is_dir():
        found = [_check_checkpoint(out / r) for r in runs]
        resuming = any(found)
    out = prepare_out(out, (*COMPARE_FILES, *runs), overwrite=args.overwrite or resuming,
                      flag="--overwrite (or --resume to continue its runs)")
    early_stop = (not args.no_early_stop) and getattr(f, "supports_bound", False) is True
    ioh_plan = _ioh_plan(args, f, full, args.budget, early_stop, resuming)
    if args.overwrite:
        for r in runs:
            _clear(out / r)
    executor, close = make_executor(args.executor)
    try:
        cmp = compare(f, f.bounds, specs, args.budget, seeds, scale=f.scale, out=out,
                      resume=args.resume, executor=executor, distribute=args.distribute,
                      progress=not args.quiet, value_name="best COF",
                      early_stop=not args.no_early_stop)
    finally:
        close()
    prov = provenance(_conditions(f, seeds=seeds, budget=args.budget, tuner_settings=full,
                                  executor=args.executor or "none", distribute=args.distribute,
                                  resumed=bool(args.resume), profile=args.profile,
                                  tuner_origins=_origins(names),
                                  tuner_modules=_module_specs(args)))
    config = {"controller": args.controller, "tuners": specs, "budget": args.budget,
              "seeds": seeds, "scenario": f.scenario.to_dict(), "timing": args.timing,
              "control_dt": args.control_dt, "torque_limit": f.torque_limit,
              "executor": args.executor or "none", "distribute": args.distribute,
              "early_stop": not args.no_early_stop,
              "bound_fraction": _bound_fraction(cmp), "provenance": prov,
              **({"log_ioh": {t: display_path(ioh_plan["folder"] / t) for t in names}}
                 if ioh_plan else {}),
              "objective": {"value": "COF (eq. 13), w = (1, 1)", "controller": args.controller,
                            **f.describe()}}
    paths = write_report(cmp, out, config, value_name="best COF",
                         title=f"{args.controller} on {f.scenario.name}: {', '.join(names)}")
    logged = _ioh_write(ioh_plan, f, {t: [r.history for r in rs]
                                      for t, rs in cmp.results.items()}, seeds)
    print(cmp.markdown("best COF"))
    print("wrote " + ", ".join(display_path(p) for p in paths.values()))
    if logged:
        print("wrote the IOHprofiler data sets " + ", ".join(display_path(p) for p in logged)
              + " (IOHanalyzer, iohinspector)")
    return 0


def _common(p: argparse.ArgumentParser) -> None:
    from agents import POLICIES
    from fohflc._options import add_kind_module
    from fohflc_gym.scenarios import SCENARIOS
    from fohflc_gym.validation import TIMINGS

    p.add_argument("--controller", choices=list(POLICIES), default="fohflc",
                   help="controller kind")
    add_kind_module(p)
    p.add_argument("--scenario", choices=list(SCENARIOS), default="nominal", metavar="NAME",
                   help="scenario, one of " + ", ".join(SCENARIOS).replace("%", "%%"))
    p.add_argument("--duration", type=_number(float, 0.0, strict=True, unit=" s"), default=None,
                   help="shorten the scenario to this many seconds, for quick runs and tests [s] "
                        "(default: %(default)s = the scenario's own)")
    p.add_argument("--timing", choices=TIMINGS, default="continuous",
                   help="controller timing")
    add_control_dt(p, "sample period for --timing sampled [s] (default: %(default)s = sim_dt); "
                      "refused with --timing continuous, which has no control period")
    add_torque_limit(p)
    d = add_deployment_arguments(p, "deployment conditions (--timing sampled; "
                                    "fohflc_gym.deployment)")
    d.add_argument("--effort-weight", type=_number(float, 0.0), default=0.0,
                   help="rho: minimise COF + rho * effort (turns early stopping off)")
    d.add_argument("--effort-measure", choices=("squared", "variation"), default="squared",
                   help="effort: int tau^2 dt [N^2 m^2 s] or the torque's total variation "
                        "[N m]")
    add_executor(p)
    g = p.add_mutually_exclusive_group()
    g.add_argument("--resume", action="store_true",
                   help="continue the run checkpointed in --out, replacing its outputs")
    g.add_argument("--overwrite", action="store_true",
                   help="replace the outputs and checkpoints already in --out")
    p.add_argument("--tuner-module", action="append", default=None, metavar="MOD[:CLASS]",
                   help="register the tuners of an importable module or a .py file (every "
                        "tuners.Tuner subclass it defines, under its name; or only CLASS) "
                        "before the run, without packaging it; repeatable; recorded with its "
                        "version or SHA-256 in the provenance")
    p.add_argument("--log-ioh", default=None, metavar="DIR",
                   help="also write every run in the IOHprofiler format, for IOHanalyzer and "
                        "iohinspector (ioh's Analyzer logger; needs the [ioh] extra): one data "
                        "set per tuner, DIR/<tuner>/IOHprofiler_f<id>_<problem>.json and "
                        "DIR/<tuner>/data_f<id>_<problem>/IOHprofiler_f<id>_DIM<d>.dat, every "
                        "evaluation, one ioh run per seed, points in the unit cube; refused if "
                        "DIR/<tuner> exists, unless --overwrite (or --resume)")
    add_progress(p)
    p.add_argument("--no-early-stop", action="store_true",
                   help="run every candidate to the end; by default a cuckoo or random-search "
                        "candidate stops once its partial COF exceeds the value it competes "
                        "with (the same result, bit for bit; the history marks such values as "
                        "bounds)")


def _bound_fraction(cmp) -> float:
    """Fraction of all evaluations of a comparison whose value is only a bound."""
    n = sum(len(r.history) for rs in cmp.results.values() for r in rs)
    k = sum(int(r.history.is_bound.sum()) for rs in cmp.results.values() for r in rs)
    return k / n if n else 0.0


def add_subcommands(subparsers) -> None:
    """Register ``tune`` and ``compare-tuners`` on an ``argparse`` subparsers object."""
    import tuners

    fmt = argparse.ArgumentDefaultsHelpFormatter
    t = subparsers.add_parser(
        "tune", help="tune a controller's parameters on a scenario's COF", formatter_class=fmt,
        description="Tune a controller's parameters by minimising the COF (eq. 13). "
                    "Writes into --out: gains.json (for fohflc simulate --gains), tune.json, "
                    "history.csv, history.npz, convergence.png and a resumable checkpoint/; "
                    "with --log-ioh DIR, the IOHprofiler data set DIR/<tuner>/ too; "
                    "refuses to replace them without --overwrite (or --resume).")
    _common(t)
    o = t.add_argument_group("objective (recorded in tune.json and gains.json)")
    o.add_argument("--objective", choices=list(OBJECTIVES), default="nominal",
                   help="nominal: the COF of --scenario; scenarios-mean / scenarios-worst: the "
                        "mean / the worst COF over --design-scenarios x --noise-seeds "
                        "(fohflc_gym.objective.ScenarioSetObjective; no early stopping)")
    o.add_argument("--design-scenarios", nargs="+", default=None, metavar="NAME",
                   help="the design set of a scenarios-* objective (default: %(default)s = "
                        "all 16)")
    o.add_argument("--noise-seeds", type=int, default=None, metavar="N",
                   help="a scenarios-* objective runs every scenario with the sensor-noise "
                        "seeds --noise-seed .. --noise-seed + N - 1 (default: %(default)s = 1; "
                        "N > 1 needs sensor noise)")
    t.add_argument("--tuner", choices=tuners.available(), default="cuckoo",
                   help="tuner (one of your own: --tuner-module FILE.py first)")
    t.add_argument("--budget", type=_number(int, 1), default=None,
                   help="objective evaluations (default: %(default)s = the tuner's own, e.g. "
                        "5025 for cuckoo's 25 nests x 100 iterations)")
    t.add_argument("--seed", type=_number(int, 0), default=0, help="the run's seed")
    t.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="a tuner setting, e.g. --set n_nests=30 (value parsed as JSON)")
    t.add_argument("--out", default="runs/tune", help="output folder")
    t.set_defaults(func=cmd_tune)

    c = subparsers.add_parser(
        "compare-tuners", help="compare tuners at equal budget and seeds", formatter_class=fmt,
        description="Run each tuner on each seed with the same budget. Writes into --out: "
                    "compare.md (median with its 95 % interval, IQR and best of the best COF, "
                    "wall time, evaluations; A12, Holm-adjusted Mann-Whitney p, Friedman ranks, "
                    "fixed-target fractions, warnings when the seeds are too few), "
                    "compare.json, compare.csv, leaderboard.json, convergence.png, ecdf.png "
                    "and a resumable checkpoint per run in runs/<tuner>-seed<s>/; with --log-ioh "
                    "DIR, an IOHprofiler data set per tuner in DIR/<tuner>/; refuses to "
                    "replace them without --overwrite (or --resume).")
    _common(c)
    c.add_argument("--tuners", default="cuckoo,random,de,rl",
                   help="comma-separated names, of " + ", ".join(tuners.available()) +
                        " (yours: --tuner-module FILE.py)")
    c.add_argument("--budget", type=_number(int, 1), required=True,
                   help="objective evaluations per run")
    c.add_argument("--seeds", type=_number(int, 1), default=5,
                   help="number of seeds (the same for all)")
    c.add_argument("--seed0", type=_number(int, 0), default=0, help="first seed")
    c.add_argument("--set", action="append", metavar="TUNER.KEY=VALUE",
                   help="a tuner setting, e.g. --set de.popsize=5")
    c.add_argument("--distribute", choices=("batches", "runs"), default="batches",
                   help="with --executor: fan out each batch or whole runs")
    c.add_argument("--out", default="runs/compare-tuners", help="output folder")
    c.set_defaults(func=cmd_compare)
