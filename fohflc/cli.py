"""The ``fohflc`` command line: simulate a controller, tune it, compare tuners."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np


def load_controller(kind: str, gains: str, timing: str, control_dt: float | None,
                    torque_limit: float):
    """A policy of ``kind`` from ``gains``: "paper", "default" or a JSON file.

    The JSON file holds ``{"kind": ..., "params": {name: value}}`` (what ``fohflc tune``
    writes). Its kind must match. ``torque_limit`` [N m] is the actuator clip (inf: none).
    """
    from agents import POLICIES

    cls = POLICIES[kind]
    kw = {"control_dt": control_dt} if timing == "sampled" and control_dt else {}
    kw["torque_limit"] = torque_limit
    if gains == "paper":
        return cls.paper(**kw)
    if gains == "default":
        return cls(**kw) if kind == "pid" else cls.paper(**kw)
    path = Path(gains)
    if not path.is_file():
        raise ValueError(f"--gains must be 'paper', 'default' or an existing JSON file, "
                         f"got {gains!r}")
    try:
        data = json.loads(path.read_text())
        file_kind, params = data["kind"], data["params"]
    except (json.JSONDecodeError, KeyError, TypeError) as exc:
        raise ValueError(f"--gains file {path} must hold {{'kind': ..., 'params': {{...}}}}: "
                         f"{exc}") from None
    if file_kind != kind:
        raise ValueError(f"--gains file {path} holds {file_kind} gains, not {kind}")
    layout = cls.layout()
    missing = set(layout.names) - set(params)
    if missing:
        raise ValueError(f"--gains file {path} lacks {sorted(missing)}")
    return cls.from_vector([params[n] for n in layout.names], **kw)


SIMULATE_FILES = ("simulate.json", "simulate.png", "simulate.csv")


def torque_limit_arg(text: str) -> float:
    """``--torque-limit``: a number > 0 [N m], or ``inf`` for no limit."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"must be a number > 0 [N m] or 'inf', got {text!r}") from None
    if not v > 0:  # also refuses nan
        raise argparse.ArgumentTypeError(
            f"must be a number > 0 [N m] or 'inf', got {text!r}") from None
    return v


def write_series_csv(path: Path, ep) -> None:
    """The episode's time series, one row per sample: t [s], theta, theta_ref, e [rad],
    tau [N m] of both links."""
    cols = np.column_stack([ep.t, ep.q, ep.q_ref, ep.e, ep.tau])
    header = "t,theta1,theta2,theta_ref1,theta_ref2,e1,e2,tau1,tau2"
    np.savetxt(path, cols, delimiter=",", header=header, comments="", fmt="%.17g")


def cmd_simulate(args: argparse.Namespace) -> int:
    from fohflc_gym import metrics
    from fohflc_gym.evaluate import evaluate
    from fohflc_gym.plots import plot_episodes
    from fohflc_gym.provenance import prepare_out, provenance, write_json
    from fohflc_gym.episode import Episode
    from fohflc_gym.scenarios import get_scenario

    scenario = get_scenario(args.scenario)
    gains = args.gains or ("default" if args.controller == "pid" else "paper")
    ctrl = load_controller(args.controller, gains, args.timing, args.control_dt,
                           args.torque_limit)
    out = prepare_out(args.out, SIMULATE_FILES, args.overwrite)
    t0 = time.perf_counter()
    res = evaluate(ctrl, scenario, timing=args.timing, control_dt=args.control_dt,
                   torque_limit=args.torque_limit, return_series=True)
    wall = time.perf_counter() - t0
    ep = Episode.from_result(res, scenario)
    m = res.to_dict()
    if len(ep.t) > 1:
        m.update({k: v for k, v in metrics.summary(ep.t, ep.e, ep.tau).items()
                  if k in ("ise", "itae", "rms_torque", "peak_error")})
    conditions = {"timing": args.timing, "control_dt": res.config.get("control_dt"),
                  "sim_dt": res.config["sim_dt"], "torque_limit": args.torque_limit,
                  "gravity": scenario.plant.gravity, "pi_form": ctrl.options.pi_form,
                  "scenario": scenario.name}
    result = {
        "command": "simulate",
        "config": {**res.config, "controller": args.controller, "gains": gains,
                   "params": ctrl.params.to_dict(), "options": ctrl.options.to_dict(),
                   "scenario": scenario.to_dict()},
        "metrics": m,
        "wall_time_s": wall,
        "provenance": provenance(conditions),
    }
    write_json(out / "simulate.json", result)
    write_series_csv(out / "simulate.csv", ep)
    lim = args.torque_limit
    lim_s = f"{lim:g} N m" if np.isfinite(lim) else "none"
    fig = plot_episodes({args.controller: ep}, out / "simulate.png", scenario.plant_params(),
                        title=f"{args.controller} ({gains} gains) on {scenario.name}, "
                              f"{args.timing} timing, torque limit {lim_s}",
                        torque_limit=lim)
    print(f"{args.controller} ({gains} gains) on {scenario.name}, {args.timing}, torque limit "
          f"{lim_s}: IAE1 = {m['iae'][0]:.4g} rad s, IAE2 = {m['iae'][1]:.4g} rad s, "
          f"COF = {m['cof']:.4g}, peak torque = {max(m['peak_torque']):.3g} N m, "
          f"diverged = {m['diverged']}")
    print(f"wrote {out / 'simulate.json'}, {out / 'simulate.csv'} and {fig}")
    return 0


def cmd_reproduce(args: argparse.Namespace) -> int:
    from fohflc_gym.reproduce import reproduce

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


def _add_optional(sub, module: str) -> None:
    """Subcommands that live beside their packages (tuners, RL), when those are installed."""
    import importlib

    try:
        mod = importlib.import_module(module)
    except ImportError as exc:  # e.g. the rl extra is not installed
        missing = exc.name
        p = sub.add_parser(module.split(".")[0] + "-unavailable", help=argparse.SUPPRESS)
        p.set_defaults(func=lambda _a: print(f"needs {missing}") or 2)
        return
    mod.add_subcommands(sub)


def build_parser() -> argparse.ArgumentParser:
    from fohflc_gym.envs._arm_config import DEFAULT_TORQUE_LIMIT
    from fohflc_gym.scenarios import SCENARIOS

    p = argparse.ArgumentParser(prog="fohflc", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)
    s = sub.add_parser("simulate", help="run one controller on one scenario, save JSON and plot",
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    s.add_argument("--controller", choices=["fohflc", "iohflc", "pid"], default="fohflc")
    s.add_argument("--gains", default=None,
                   help="'paper' (Table 4), 'default' or a JSON file from `fohflc tune` "
                        "(default: paper, or default for pid)")
    s.add_argument("--scenario", choices=list(SCENARIOS), default="nominal")
    s.add_argument("--timing", choices=["continuous", "sampled"], default="continuous")
    s.add_argument("--control-dt", type=float, default=None,
                   help="sample period for --timing sampled [s] (default: sim_dt = 1e-4)")
    s.add_argument("--torque-limit", type=torque_limit_arg, default=DEFAULT_TORQUE_LIMIT,
                   help="actuator torque limit [N m], the env's default; 'inf' for none (the "
                        "paper's setting)")
    s.add_argument("--out", default="runs/simulate", help="output folder")
    s.add_argument("--overwrite", action="store_true",
                   help="replace simulate.json/.csv/.png already in --out")
    s.set_defaults(func=cmd_simulate)

    r = sub.add_parser("reproduce", help="reproduce the paper's Tables 4-6 and figures",
                       formatter_class=argparse.ArgumentDefaultsHelpFormatter,
                       description="Tune FOHFLC, IOHFLC and PID with cuckoo search, evaluate them "
                                   "and the paper's gains on all 16 scenarios, and write tables, "
                                   "figures, report.md and results.json into --out.")
    r.add_argument("--out", default="runs/reproduce", help="output folder")
    r.add_argument("--budget", choices=["paper", "quick"], default="paper",
                   help="paper: 25 nests x 100 iterations per controller; quick: a smoke run")
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--executor", default=None,
                   help="Dask scheduler address for the tuner batches (default: in-process)")
    g = r.add_mutually_exclusive_group()
    g.add_argument("--overwrite", action="store_true", help="replace a previous run in --out")
    g.add_argument("--resume", action="store_true", help="continue an interrupted run")
    r.set_defaults(func=cmd_reproduce)

    _add_optional(sub, "tuners.cli")
    _add_optional(sub, "agents.rl.cli")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except ValueError as exc:
        print(f"fohflc {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # a file that vanished or a disk that filled mid-run
        where = f" {exc.filename}:" if exc.filename else ""
        print(f"fohflc {args.command}: error:{where} {exc.strerror or exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
