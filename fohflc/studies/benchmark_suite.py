"""Write a finished tuner-suite folder's benchmark report from its runs (no run is repeated).

    python -m fohflc.studies.benchmark_suite docs/results/tuners/suite-paper \\
        --reference docs/results/tuners/suite docs/results/tuners/reference/suite

writes ``benchmark.md``, ``benchmark.json`` and ``benchmark-ecdf.png``
(`fohflc.studies.tuner_benchmark`) into the folder, beside its report.md, which it leaves as it
is. A module apart from `fohflc.studies.tuner_benchmark`, which the suite itself calls.
"""

from __future__ import annotations

import json
from pathlib import Path

from fohflc.studies.tuner_benchmark import write


def load_suite(folder: Path) -> tuple[dict, dict]:
    """A suite folder's configuration and runs (problem -> tuner -> results per seed).

    Raises
    ------
    ValueError
        If ``folder`` holds no ``study.json`` of the tuner suite.
    """
    from fohflc.studies import tuner_suite as ts

    st_path = folder / "study.json"
    if not st_path.is_file() or json.loads(st_path.read_text()).get("study") != "tuner-suite":
        raise ValueError(f"folder: {folder} holds no tuner-suite study.json")
    cfg = json.loads(st_path.read_text())["config"]
    results: dict[str, dict[str, list]] = {p: {t: [] for t in cfg["tuners"]}
                                           for p in cfg["problems"]}
    for p in cfg["problems"]:
        for t in cfg["tuners"]:
            for s in cfg["seeds"]:
                base = folder / "runs" / p / f"{t}-seed{s}"
                results[p][t].append(ts._load_result(
                    json.loads(base.with_suffix(".json").read_text()), base.with_suffix(".npz")))
    return cfg, results


def main(argv: list[str] | None = None) -> int:
    """Write a finished suite folder's benchmark report from its runs (no run is repeated).

    ``python -m fohflc.studies.benchmark_suite FOLDER --reference DIR ...``

    Parameters
    ----------
    argv : list of str, optional
        Arguments (default: the command line).

    Returns
    -------
    int
        0.
    """
    import argparse
    import os

    from fohflc.studies import tuner_suite as ts

    ap = argparse.ArgumentParser(prog="python -m fohflc.studies.benchmark_suite",
                                 description=(main.__doc__ or "").splitlines()[0])
    ap.add_argument("folder", type=Path)
    ap.add_argument("--reference", nargs="+", default=[], metavar="FOLDER")
    a = ap.parse_args(argv)
    for r in a.reference:
        if not Path(r).is_dir():
            raise ValueError(f"--reference: {r!r} is not a folder")
    cfg, results = load_suite(a.folder)
    legacy = ts.summarise(results, cfg)["ranking"]
    write(results, cfg, a.folder, [os.path.relpath(r, a.folder) for r in a.reference],
          ts.objective, legacy)
    print(f"wrote {a.folder / 'benchmark.md'}, benchmark.json, benchmark-ecdf.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
