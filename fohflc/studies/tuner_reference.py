"""Reference runs for the tuner suite: BIPOP-CMA-ES at several times the suite's budget.

A benchmark's targets are relative precisions ``f / f_ref - 1`` (`tuners.benchmarking`), and
``f_ref`` must not be one compared run's own value. Per problem of
`fohflc.studies.tuner_suite.PROBLEMS` this runs the ``cma`` package's BIPOP-CMA-ES
(`tuners.library.cma_bipop.BIPOPCMAES`, restarts and all) for ``--budget`` evaluations and
``--seeds`` seeds, through the suite's own objective, and saves each run as the suite does
(``runs/<problem>/cma-bipop-seed<k>.json`` and ``.npz``). ``f_ref`` of a problem is then the
best of these and of every committed suite run.

    python -m fohflc.studies.tuner_reference --out docs/results/tuners/reference \\
        --budget 4000 --seeds 3

Every run is checkpointed (``tuning/``) and a finished one never run again (``--resume``).
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path
from typing import Any

NAME = "cma-bipop"
SETTINGS: dict[str, Any] = {"sigma0": 0.3, "restarts": 9}


def run_reference(problem: str, seed: int, budget: int, out: Path, quiet: bool = True):
    """One reference run of ``problem`` (loaded from ``out/runs`` if finished).

    Parameters
    ----------
    problem : str
        A key of `fohflc.studies.tuner_suite.PROBLEMS`.
    seed : int
        The run's seed.
    budget : int
        Evaluations.
    out : Path
        The folder (``runs/`` and ``tuning/`` inside).
    quiet : bool
        No progress line per batch.

    Returns
    -------
    tuners.base.TuneResult
        The run's result.

    Raises
    ------
    ValueError
        If a finished record there is of another configuration.
    """
    from fohflc.studies import tuner_suite as ts
    from fohflc_gym.provenance import json_safe, write_json
    from fohflc_gym.validation import DEFAULT_TORQUE_LIMIT
    from tuners.library.cma_bipop import BIPOPCMAES

    key = f"{NAME}-seed{seed}"
    rec = out / "runs" / problem / f"{key}.json"
    npz = out / "runs" / problem / f"{key}.npz"
    config = {"problem": problem, "spec": list(ts.PROBLEMS[problem]), "tuner": NAME,
              "settings": dict(SETTINGS), "seed": seed, "budget": budget, "duration": None,
              "torque_limit": DEFAULT_TORQUE_LIMIT}
    if rec.exists() and npz.exists():
        r = json.loads(rec.read_text())
        if r.get("config") != json_safe(config):
            raise ValueError(f"{rec} is from another configuration")
        return ts._load_result(r, npz)
    f = ts.objective(problem)
    ckpt = out / "tuning" / problem / key

    def progress(pr):
        if not quiet:
            print(f"{problem} seed {seed}: {pr.n_evals}/{budget} best {pr.best_fun:.6g}",
                  flush=True)

    res = BIPOPCMAES(**SETTINGS).minimize(f, f.bounds, budget=budget,
                                          seed=__import__("numpy").random.SeedSequence(seed),
                                          scale=f.scale, checkpoint=str(ckpt), resume=True,
                                          callback=progress)
    rec.parent.mkdir(parents=True, exist_ok=True)
    ts.save_trace(res.history, npz)
    write_json(rec, {"config": config, "result": res.to_dict()})
    shutil.rmtree(ckpt, ignore_errors=True)
    return res


def flat(problem: str, folders: list[Path], sweep: int = 11, tol: float = 1e-6,
         gap: float = 1e-4) -> dict:
    """The flat directions of ``problem``'s best points: per parameter, the largest relative
    change of the COF when that parameter alone moves over its whole range.

    The points: per tuner, the best run of ``folders`` (``runs/<problem>/*.json``) whose value
    is within ``gap`` relative of the best of all. Each parameter is set, in turn, to ``sweep``
    evenly spaced points of its unit-cube coordinate (log-scaled gains in log coordinates),
    the others held, through the engine (`fohflc_gym.evaluate.evaluate_batch`, as the suite's
    objective calls it).

    Parameters
    ----------
    problem : str
        A key of `fohflc.studies.tuner_suite.PROBLEMS`.
    folders : list of Path
        Folders of run records.
    sweep : int
        Points per parameter, >= 2.
    tol : float
        A parameter is flat if the COF changes by less than this, relative.
    gap : float
        Which runs' best points are examined (relative to the best of all).

    Returns
    -------
    dict
        ``{"problem", "sweep", "tol", "points": [{"source", "fun", "x", "max_rel_change",
        "flat"}]}``.

    Raises
    ------
    ValueError
        If ``sweep < 2`` or no record is found.
    """
    import numpy as np

    from fohflc.studies import tuner_suite as ts
    from fohflc_gym.evaluate import evaluate_batch
    from tuners.space import Space

    if sweep < 2:
        raise ValueError(f"sweep must be >= 2, got {sweep}")
    recs = {}
    for d in folders:
        for r in sorted((d / "runs" / problem).glob("*.json")):
            rec = json.loads(r.read_text())
            res = rec["result"]
            recs[f"{d.as_posix()}/runs/{problem}/{r.stem}"] = (res["tuner"], float(res["fun"]),
                                                              res["x"])
    if not recs:
        raise ValueError(f"folders: no run records of {problem!r}")
    best = min(v[1] for v in recs.values())
    per: dict[str, tuple[str, float, list]] = {}
    for k, (t, fun, x) in recs.items():
        if fun <= best * (1 + gap) and (t not in per or fun < per[t][1]):
            per[t] = (k, fun, x)
    f = ts.objective(problem)
    space = Space(f.bounds, f.scale)
    names = list(f.names)
    points = []
    for _t, (k, fun, x) in sorted(per.items(), key=lambda kv: kv[1][1]):
        x = np.asarray(x, dtype=float)
        u0 = space.to_unit(x[None, :])[0]
        U = np.repeat(u0[None, :], len(names) * sweep, axis=0)
        grid = np.linspace(0.0, 1.0, sweep)
        for i in range(len(names)):
            U[i * sweep:(i + 1) * sweep, i] = grid
        X = np.vstack([x[None, :], space.from_unit(U)])
        cof = evaluate_batch(f.spec, X, f.scenario, f.timing, f.control_dt, f.options,
                             weights=f.weights, torque_limit=f.torque_limit,
                             deployment=f.deployment).cof
        f0 = float(cof[0])
        rel = np.abs(cof[1:].reshape(len(names), sweep) - f0).max(axis=1) / f0
        points.append({"source": k, "fun": fun, "cof_recomputed": f0, "x": x.tolist(),
                       "max_rel_change": dict(zip(names, rel.tolist(), strict=True)),
                       "flat": [n for n, v in zip(names, rel, strict=True) if v < tol]})
    return {"problem": problem, "sweep": sweep, "tol": tol, "gap": gap, "points": points}


def main(argv: list[str] | None = None) -> int:
    """Run the reference runs (``python -m fohflc.studies.tuner_reference --help``).

    Parameters
    ----------
    argv : list of str, optional
        Arguments (default: the command line).

    Returns
    -------
    int
        0.
    """
    from fohflc.studies import tuner_suite as ts

    ap = argparse.ArgumentParser(prog="python -m fohflc.studies.tuner_reference",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--budget", type=int, default=4000)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--problems", nargs="+", default=list(ts.PROBLEMS))
    ap.add_argument("--quiet", action="store_true")
    ap.add_argument("--flat", nargs="+", type=Path, default=None, metavar="FOLDER",
                    help="instead of running: write flat-<problem>.json into --out, the flat "
                         "directions of the best points of these folders' runs")
    a = ap.parse_args(argv)
    if a.flat:
        from fohflc_gym.provenance import write_json

        for p in a.problems:
            write_json(a.out / f"flat-{p}.json", flat(p, a.flat))
            print(f"wrote {a.out / f'flat-{p}.json'}")
        return 0
    for p in a.problems:
        if p not in ts.PROBLEMS:
            raise ValueError(f"--problems: unknown problem {p!r}; one of {list(ts.PROBLEMS)}")
    if a.budget < 1 or a.seeds < 1:
        raise ValueError("--budget and --seeds must be >= 1")
    from fohflc_gym.provenance import provenance, write_json

    runs = {}
    for p in a.problems:
        for s in range(a.seeds):
            r = run_reference(p, s, a.budget, a.out, a.quiet)
            runs[f"{p}/{NAME}-seed{s}"] = {"fun": r.fun, "nfev": r.nfev,
                                           "wall_time_s": r.wall_time, "message": r.message}
            print(f"done {p} seed {s}: best {r.fun!r} in {r.wall_time:.0f} s", flush=True)
    # written once every run is there (a later invocation only loads them)
    conditions = {"tuner": NAME, "settings": SETTINGS, "budget": a.budget,
                  "seeds": list(range(a.seeds)), "problems": a.problems,
                  "problem_specs": {p: list(ts.PROBLEMS[p]) for p in a.problems}}
    write_json(a.out / "reference.json", {"config": conditions, "runs": runs,
                                          "provenance": provenance(conditions)})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
