"""``fohflc export``: a tuned controller as a self-contained C99 module that computes the torques
of the project's sampled engine (bit for bit in double precision).

Writes ``fohflc_<name>.h``, ``fohflc_<name>.c`` and ``export.json`` into ``--out``; with
``--compile`` also the shared library ``agents.exported.CPolicy`` loads (it builds it on first
use otherwise). The files are moved into ``--out`` only once all are written and built, so a
failed ``--compile`` leaves ``--out`` as it was. Register it with `add_subcommands`; its handler
raises `ValueError` for bad input, which ``fohflc``'s ``main`` turns into exit code 2.
"""

from __future__ import annotations

import argparse
import math
import sys
import warnings


def _period(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a finite number > 0 [s], got {text!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0 [s], got {text!r}")
    return v


def cmd_export(args: argparse.Namespace) -> int:
    """Handler of ``fohflc export``."""
    from agents.exported import export_controller, library_path, read_manifest
    from fohflc.simulate import default_gains
    from fohflc_gym.control import get_kind
    from fohflc_gym.provenance import command_line

    spec = get_kind(args.controller)  # the kind, looked up once
    gains = args.gains or default_gains(spec)
    if args.profile is not None and gains != "tuned":
        raise ValueError("--profile picks the file of --gains tuned (the profile the gains "
                         "were tuned under); it needs --gains tuned")
    profile = args.profile or "ideal"
    if gains == "tuned":  # the file, named before any work (or a refusal listing them)
        from agents.gains import describe_tuned_under, gains_conditions, tuned_gains_path
        from fohflc_gym.provenance import display_path

        other = "paper" if spec.paper_params is not None else "default"
        path = tuned_gains_path(spec.name, args.control_dt, profile,
                                flags=("--gains", f"--gains {other}"))
        print(f"--gains tuned: {display_path(path)} (tuned under "
              f"{describe_tuned_under(gains_conditions(path))})")
    command = command_line(["fohflc", *getattr(args, "cli_argv", [])]) \
        if getattr(args, "cli_argv", None) else None
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = export_controller(spec, gains, control_dt=args.control_dt,
                                out=args.out, precision=args.precision,
                                fo_discretization=args.fo_discretization,
                                gl_memory=args.gl_memory, torque_limit=args.torque_limit,
                                name=args.name, overwrite=args.overwrite, command=command,
                                build=args.compile, profile=profile)
    for w in caught:
        print(f"fohflc export: warning: {w.message}", file=sys.stderr)
    if not spec.takes_options and (args.fo_discretization or args.gl_memory):
        print(f"fohflc export: note: {args.controller} has no fractional operators; "
              "--fo-discretization and --gl-memory change nothing", file=sys.stderr)
    m = read_manifest(out)
    print(f"exported {m['label']} ({gains} gains, control_dt = {m['control_dt']:g} s, "
          f"{m['precision']}) to {out / m['header']} and {out / m['source']}")
    if args.compile:
        print(f"built {library_path(out)}")
    print(f"run it in the env: agents.exported.CPolicy({str(out)!r}).predict(obs)")
    return 0


class _OldSpelling(argparse.Action):
    """``--fo-discretisation``: stored as ``--fo-discretization``, with a warning."""

    def __call__(self, parser, namespace, values, option_string=None):
        warnings.warn("--fo-discretisation is now spelled --fo-discretization", FutureWarning,
                      stacklevel=2)
        setattr(namespace, self.dest, values)


def add_subcommands(subparsers) -> None:
    """Register ``export`` on an ``argparse`` subparsers object."""
    from fohflc.simulate import torque_limit_arg
    from fohflc_gym.control import KINDS
    from fohflc_gym.control.options import FO_DISCRETIZATIONS
    from fohflc_gym.export import PRECISIONS
    from fohflc_gym.validation import DEFAULT_TORQUE_LIMIT

    s = subparsers.add_parser(
        "export", help="write a controller as a self-contained C99 module (header + source) "
                       "that computes the sampled engine's torques",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    from fohflc._options import add_kind_module

    s.add_argument("--controller", choices=list(KINDS), default="fohflc")
    add_kind_module(s)
    s.add_argument("--gains", default=None,
                   help="'paper' (Table 4), 'default', 'tuned' (the shipped or committed file "
                        "of the kind tuned at --control-dt under --profile, named in the "
                        "output; refused, listing the files there are, when none is) or a "
                        "gains JSON file from `fohflc tune` (default: paper where the paper "
                        "gives gains, else default)")
    from fohflc_gym.deployment import PROFILES

    s.add_argument("--profile", choices=list(PROFILES), default=None,
                   help="with --gains tuned: the profile the gains were tuned under (default: "
                        "%(default)s = ideal); the C code is the law alone either way")
    s.add_argument("--control-dt", type=_period, required=True,
                   help="the sample period the C code runs at [s]; the operators are "
                        "discretised for it")
    s.add_argument("--precision", choices=list(PRECISIONS), default="double",
                   help="C arithmetic: double (the engine's torques bit for bit) or float")
    s.add_argument("--fo-discretization", choices=list(FO_DISCRETIZATIONS), default=None,
                   help="fractional operators as Tustin of Oustaloup's approximation or "
                        "Grunwald-Letnikov (default: the gains file's, else tustin-oustaloup; "
                        "kinds without fractional operators ignore it)")
    # the old spelling, hidden; it warns (`_OldSpelling`)
    s.add_argument("--fo-discretisation", dest="fo_discretization",
                   choices=list(FO_DISCRETIZATIONS), action=_OldSpelling,
                   help=argparse.SUPPRESS)
    s.add_argument("--gl-memory", type=_period, default=None,
                   help="Grunwald-Letnikov memory [s] (default: the gains file's, else 1)")
    s.add_argument("--torque-limit", type=torque_limit_arg, default=DEFAULT_TORQUE_LIMIT,
                   help="output clip [N m], the env's default; 'inf' for none")
    s.add_argument("--name", default=None,
                   help="middle part of the C names fohflc_<name>_step (default: the kind, "
                        "'-' as '_')")
    s.add_argument("--out", required=True, help="output folder")
    s.add_argument("--overwrite", action="store_true",
                   help="replace an export already in --out")
    s.add_argument("--compile", action="store_true",
                   help="also build the shared library with the system C compiler")
    s.set_defaults(func=cmd_export)
