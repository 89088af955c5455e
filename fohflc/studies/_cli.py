"""What every study's ``main`` shares: ``python -m fohflc.studies.<name>``."""

from __future__ import annotations

import argparse


def standalone(name: str, doc: str, add_arguments, run, argv: list[str] | None = None) -> int:
    """The study's own parser (its options, its first doc line as description), then its
    ``run``; a module apart from the package so that studies do not import their registry."""
    ap = argparse.ArgumentParser(prog=f"python -m fohflc.studies.{name}",
                                 description=doc.splitlines()[0],
                                 formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    add_arguments(ap)
    return run(ap.parse_args(argv))
