"""The ``fohflc`` command line: simulate a controller, reproduce the paper, tune, compare tuners,
train and evaluate learned policies, run the studies.

This module is the one place where subcommands are registered: it imports each command module
of `fohflc` and calls its ``add_subcommands``. A handler returns an exit code and raises
`ValueError` for bad input, which `main` prints as one line with exit code 2.
"""

from __future__ import annotations

import argparse
import sys

from fohflc import __version__, export, reproduce, rl, simulate, studies, tune

DESCRIPTION = ("Fractional-order hybrid fuzzy control of a two-link arm: simulate a controller, "
               "reproduce the paper, tune, compare tuners, train and evaluate learned policies, "
               "run the studies.")
#: The command modules, in the order their subcommands are listed by ``fohflc --help``.
COMMAND_MODULES = (simulate, reproduce, tune, rl, studies, export)
#: The commands that run the compiled engine (a first run compiles it and says so).
ENGINE_COMMANDS = ("simulate", "reproduce", "tune", "compare-tuners", "train-rl", "search-rl",
                   "evaluate", "study")


def build_parser() -> argparse.ArgumentParser:
    """The ``fohflc`` parser with every subcommand."""
    p = argparse.ArgumentParser(prog="fohflc", description=DESCRIPTION,
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    for module in COMMAND_MODULES:
        module.add_subcommands(sub)
    return p


def preload_tuner_modules(argv: list[str]) -> None:
    """Register the tuners of every ``--tuner-module`` in ``argv`` before the parser is built,
    so that ``--tuner`` accepts them and ``--help`` lists them (``tuners.load_module``)."""
    pre = argparse.ArgumentParser(add_help=False, allow_abbrev=False)  # not --tuner
    pre.add_argument("--tuner-module", action="append", default=[])
    known, _ = pre.parse_known_args(argv)
    if known.tuner_module:
        import tuners

        for spec in known.tuner_module:
            tuners.load_module(spec)


def main(argv: list[str] | None = None) -> int:
    """Run ``fohflc`` with ``argv`` (default: the process's arguments); the exit code.

    In-process, tuners registered with ``tuners.register`` before the call are available to
    ``tune`` and ``compare-tuners`` like built-ins, and kinds registered with
    ``fohflc_gym.control.register`` to every command that takes a kind (the parser is built at
    each call); ``--kind-module`` registers a module's kinds first."""
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        preload_tuner_modules(argv)
    except ValueError as exc:
        print(f"fohflc: error: --tuner-module: {exc}", file=sys.stderr)
        return 2
    from fohflc._options import preload_kind_modules

    try:  # the kinds' choices are built with the parser
        preload_kind_modules(argv)
    except ValueError as exc:
        print(f"fohflc: error: --kind-module: {exc}", file=sys.stderr)
        return 2
    args = build_parser().parse_args(argv)
    args.cli_argv = argv
    if args.command in ENGINE_COMMANDS:
        from fohflc_gym._jit import COMPILE_NOTICE, engine_cache_empty

        if engine_cache_empty():  # else a silent minute at 0 % on the progress bar
            print(f"fohflc {args.command}: {COMPILE_NOTICE}", file=sys.stderr, flush=True)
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
