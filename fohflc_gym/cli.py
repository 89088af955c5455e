"""The ``fohflc`` command line: ``fohflc simulate`` (more jobs join as the project grows)."""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np


def _controllers() -> dict:
    from agents import PD

    return {"pd": PD}


def cmd_simulate(args: argparse.Namespace) -> int:
    import gymnasium as gym

    import fohflc_gym
    from fohflc_gym.plots import plot_episodes
    from fohflc_gym.rollout import rollout
    from fohflc_gym.scenarios import get_scenario

    scenario = get_scenario(args.scenario)
    policy = _controllers()[args.controller]()
    env = gym.make("fohflc_gym/TwoLinkArm-v0", scenario=scenario, control_dt=args.control_dt,
                   torque_limit=args.torque_limit)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    ep = rollout(policy, env, seed=args.seed)
    wall = time.perf_counter() - t0
    result = {
        "command": "simulate",
        "config": {"controller": args.controller,
                   "params": getattr(policy, "params", None).__dict__,
                   "scenario": scenario.to_dict(), "control_dt": args.control_dt,
                   "torque_limit": args.torque_limit, "seed": args.seed},
        "metrics": ep.metrics(),
        "wall_time_s": wall,
        "provenance": {"fohflc_gym": fohflc_gym.__version__, "python": platform.python_version(),
                       "numpy": np.__version__, "gymnasium": gym.__version__},
    }
    (out / "simulate.json").write_text(json.dumps(result, indent=2))
    fig = plot_episodes({args.controller: ep}, out / "simulate.png",
                        scenario.plant_params(), title=f"{args.controller} on {scenario.name}")
    m = result["metrics"]
    print(f"{args.controller} on {scenario.name}: IAE1 = {m['iae'][0]:.4g} rad s, "
          f"IAE2 = {m['iae'][1]:.4g} rad s, COF = {m['cof']:.4g}, "
          f"peak torque = {max(m['peak_torque']):.3g} N m, diverged = {m['diverged']}")
    print(f"wrote {out / 'simulate.json'} and {fig}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    from fohflc_gym.scenarios import SCENARIOS

    p = argparse.ArgumentParser(prog="fohflc", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)
    s = sub.add_parser("simulate", help="run one controller on one scenario, save JSON and plot")
    s.add_argument("--controller", choices=sorted(_controllers()), default="pd")
    s.add_argument("--scenario", choices=list(SCENARIOS), default="nominal")
    s.add_argument("--control-dt", type=float, default=1e-3, help="env step [s]")
    s.add_argument("--torque-limit", type=float, default=20.0, help="[N m]")
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--out", default="runs/simulate", help="output folder")
    s.set_defaults(func=cmd_simulate)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except ValueError as exc:
        print(f"fohflc {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
