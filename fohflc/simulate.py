"""``fohflc simulate``: run one controller on one scenario; write JSON, CSV and a plot.

Register it with `add_subcommands`; its handler raises `ValueError` for bad input,
which ``fohflc``'s ``main`` turns into exit code 2.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from fohflc._options import (
    TORQUE_LIMIT,
    add_control_dt,
    add_deployment_arguments,
    add_output_arguments,
    add_torque_limit,
    resolve_deployment,
)

SIMULATE_FILES = ("simulate.json", "simulate.png", "simulate.csv")


#: ``--torque-limit``'s parser (its owner: `fohflc._options.TORQUE_LIMIT`), kept under its old
#: name for the commands that import it here.
torque_limit_arg = TORQUE_LIMIT


def write_series_csv(path: Path, ep) -> None:
    """The episode's time series, one row per sample: t [s], theta, theta_ref, e [rad],
    tau [N m] of both links."""
    cols = np.column_stack([ep.t, ep.q, ep.q_ref, ep.e, ep.tau])
    header = "t,theta1,theta2,theta_ref1,theta_ref2,e1,e2,tau1,tau2"
    np.savetxt(path, cols, delimiter=",", header=header, comments="", fmt="%.17g")


def default_gains(kind) -> str:
    """``--gains`` when not given: ``"paper"`` for a kind (a name or the `ControllerKind`) the
    paper gives gains of, else ``"default"``."""
    from fohflc_gym.control import get_kind

    return "paper" if get_kind(kind).paper_params is not None else "default"


def cmd_simulate(args: argparse.Namespace) -> int:
    """Handler of ``fohflc simulate``."""
    from agents.gains import (
        GAINS_WORDS,
        conditions_mismatch,
        describe_tuned_under,
        gains_conditions,
        policy_from_gains,
        profile_of,
        tuned_gains_path,
    )
    from fohflc_gym import metrics
    from fohflc_gym.control import get_kind
    from fohflc_gym.episode import Episode
    from fohflc_gym.evaluate import evaluate
    from fohflc_gym.plots import plot_episodes
    from fohflc_gym.provenance import display_path, prepare_out, provenance, write_json
    from fohflc_gym.scenarios import get_scenario

    scenario = get_scenario(args.scenario)
    spec = get_kind(args.controller)  # the kind, looked up once
    gains = args.gains or default_gains(spec)
    if gains != "tuned":  # with --gains tuned it picks the gains file, in either timing
        from fohflc_gym.validation import control_dt_for_timing

        control_dt_for_timing(args.timing, args.control_dt, "--control-dt")
    period = args.control_dt if args.control_dt is not None else scenario.sim_dt
    dep = resolve_deployment(args, args.timing, period if args.timing == "sampled" else None)
    gains_file = None
    if gains == "tuned" and args.control_dt is not None:
        # the file tuned at --control-dt under the profile of the run (ideal in continuous
        # timing), or a refusal listing the files there are
        gains_file = tuned_gains_path(spec.name, args.control_dt,
                                      profile_of(dep, period if args.timing == "sampled"
                                                 else None),
                                      flags=("--gains", "--gains paper"
                                             if spec.paper_params is not None
                                             else "--gains default"))
        print(f"--gains tuned: {display_path(gains_file)} (tuned under "
              f"{describe_tuned_under(gains_conditions(gains_file))})")
    elif gains not in GAINS_WORDS:
        gains_file = Path(gains)
    ctrl = policy_from_gains(spec, gains if gains_file is None else gains_file,
                             control_dt=args.control_dt, torque_limit=args.torque_limit,
                             timing=args.timing)
    dep.delay_samples(period)  # a delay of whole control periods, before any work
    if gains_file is not None:
        off = conditions_mismatch(gains_conditions(gains_file), args.timing,
                                  period if args.timing == "sampled" else None, dep,
                                  args.torque_limit)
        if off is not None:
            print(f"fohflc simulate: warning: gains file {display_path(gains_file)}: {off}",
                  file=sys.stderr)
    out = prepare_out(args.out, SIMULATE_FILES, args.overwrite)
    t0 = time.perf_counter()
    res = evaluate(ctrl, scenario, timing=args.timing,
                   control_dt=args.control_dt if args.timing == "sampled" else None,
                   torque_limit=args.torque_limit, return_series=True, deployment=dep)
    wall = time.perf_counter() - t0
    ep = Episode.from_result(res, scenario)
    m = res.to_dict()
    if len(ep.t) > 1:
        m.update({k: v for k, v in metrics.summary(ep.t, ep.e, ep.tau).items()
                  if k in ("ise", "itae", "rms_torque", "peak_error")})
    conditions = {"timing": args.timing, "control_dt": res.config.get("control_dt"),
                  "sim_dt": res.config["sim_dt"], "torque_limit": args.torque_limit,
                  "gravity": scenario.plant.gravity, "pi_form": ctrl.options.pi_form,
                  "scenario": scenario.name, "deployment": dep.to_dict(),
                  "profile": args.profile}
    result = {
        "command": "simulate",
        "config": {**res.config, "controller": args.controller, "gains": gains,
                   **({"gains_file": display_path(gains_file)} if gains_file is not None
                      else {}),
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
    cond_s = "" if dep.ideal else f", {args.profile or 'custom'} sensing"
    fig = plot_episodes({args.controller: ep}, out / "simulate.png", scenario.plant_params(),
                        title=f"{args.controller} ({gains} gains) on {scenario.name}, "
                              f"{args.timing} timing, torque limit {lim_s}{cond_s}",
                        torque_limit=lim)
    print(f"{args.controller} ({gains} gains) on {scenario.name}, {args.timing}, torque limit "
          f"{lim_s}{cond_s}: IAE1 = {m['iae'][0]:.4g} rad s, IAE2 = {m['iae'][1]:.4g} rad s, "
          f"COF = {m['cof']:.4g}, peak torque = {max(m['peak_torque']):.3g} N m, "
          f"diverged = {m['diverged']}")
    print(f"wrote {out / 'simulate.json'}, {out / 'simulate.csv'} and {fig}")
    return 0


def add_subcommands(subparsers) -> None:
    """Register ``simulate`` on an ``argparse`` subparsers object."""
    from agents import POLICIES
    from fohflc_gym.scenarios import SCENARIOS
    from fohflc_gym.validation import TIMINGS

    s = subparsers.add_parser("simulate",
                              help="run one controller on one scenario, save JSON and plot",
                              formatter_class=argparse.ArgumentDefaultsHelpFormatter,
                              description="Run one controller on one scenario, like the "
                                          "paper's Fig. 8. Writes into --out: simulate.json "
                                          "(metrics, configuration, provenance), simulate.csv "
                                          "(the time series) and simulate.png (tracking, "
                                          "torques, path, errors); refuses to replace them "
                                          "without --overwrite.")
    from fohflc._options import add_kind_module

    s.add_argument("--controller", choices=list(POLICIES), default="fohflc")
    add_kind_module(s)
    s.add_argument("--gains", default=None,
                   help="'paper' (Table 4), 'default', 'tuned' (the shipped or committed file "
                        "tuned at --control-dt under the run's profile, named in the output) or "
                        "a JSON file from `fohflc tune`; a file tuned under other conditions "
                        "than the run's is used with a warning (default: %(default)s = paper "
                        "where the paper gives gains, else default)")
    s.add_argument("--scenario", choices=list(SCENARIOS), default="nominal")
    s.add_argument("--timing", choices=TIMINGS, default="continuous")
    add_control_dt(s, "sample period for --timing sampled [s] (default: %(default)s = "
                      "sim_dt = 1e-4)")
    add_torque_limit(s, "actuator torque limit [N m], the env's default; 'inf' for none (the "
                        "paper's setting)")
    add_output_arguments(s, "runs/simulate",
                         overwrite="replace simulate.json/.csv/.png already in --out")
    add_deployment_arguments(s, "deployment conditions (--timing sampled; "
                                "fohflc_gym.deployment)")
    s.set_defaults(func=cmd_simulate)
