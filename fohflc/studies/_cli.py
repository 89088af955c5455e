"""What every study's ``main`` shares: ``python -m fohflc.studies.<name>``."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from fohflc._options import add_output_arguments, add_progress


def standalone(name: str, doc: str, add_arguments, run, argv: Sequence[str] | None = None) -> int:
    """The study's own parser (its options, its first doc line as description), then its
    ``run``; a module apart from the package so that studies do not import their registry."""
    from fohflc._options import preload_kind_modules

    preload_kind_modules(list(sys.argv[1:] if argv is None else argv))
    ap = argparse.ArgumentParser(prog=f"python -m fohflc.studies.{name}",
                                 description=doc.splitlines()[0],
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    add_arguments(ap)
    return run(ap.parse_args(argv))


def add_run_arguments(p: argparse.ArgumentParser, out: str, nmpc_help: str) -> None:
    """The flags the tuning studies share: shortening, bootstrap replicates, which policies to
    leave out, the output folder, resume or overwrite, the progress bar."""
    p.add_argument("--duration", type=float, default=None,
                   help="shorten every scenario to this many seconds (smoke runs and tests)")
    p.add_argument("--reps", type=int, default=10_000, help="bootstrap replicates")
    p.add_argument("--no-rl", action="store_true",
                   help="leave out the learned policies (they act at 0.01 s)")
    p.add_argument("--no-nmpc", action="store_true", help=nmpc_help)
    add_study_output(p, out)
    add_progress(p)


def add_study_output(p: argparse.ArgumentParser, out: str) -> None:
    """``--out`` and the resumable studies' ``--resume`` / ``--overwrite``."""
    add_output_arguments(p, out, resume="continue the study in --out",
                         overwrite="start afresh in --out")
