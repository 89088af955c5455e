"""Fair comparison of tuners: the same objective, budget and seeds for each; statistics and plots.

Tuner ``t`` on seed ``s`` runs with ``SeedSequence(s)`` whatever ``t`` is, so for the same seed
all tuners start from the same stream (common random numbers). Each run keeps a checkpoint under
``out/runs/<tuner>-seed<s>``, so an interrupted comparison resumes where it stopped.
"""

from __future__ import annotations

import itertools
import json
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tuners.base import Progress, TuneResult
from tuners.executors import BatchRunner
from tuners.registry import get

DISTRIBUTE = ("batches", "runs")


def run_one(name: str, settings: dict, f: Callable, bounds, scale, budget: int, seed: int,
            checkpoint: str | None = None, resume: bool = False, executor: Any = None,
            callback: Callable[[Progress], Any] | None = None,
            early_stop: bool = True) -> TuneResult:
    """One (tuner, seed) run; a module-level function so it can be shipped to a Dask worker."""
    tuner = get(name)(**settings)
    return tuner.minimize(f, bounds, budget=budget, seed=np.random.SeedSequence(seed),
                          scale=scale, callback=callback, checkpoint=checkpoint,
                          resume=resume, executor=executor, early_stop=early_stop)


@dataclass
class Comparison:
    """Results of :func:`compare`.

    :param results: tuner -> one :class:`TuneResult` per seed, in seed order
    :param seeds: the seeds
    :param budget: evaluations per run
    :param summary: tuner -> statistics of the best values over seeds
    :param p_values: ``{(a, b): p}`` two-sided Mann-Whitney U test on the best values
    :param wall_time: wall time of the whole comparison [s]
    """

    results: dict[str, list[TuneResult]]
    seeds: list[int]
    budget: int
    summary: dict[str, dict]
    p_values: dict[tuple[str, str], float]
    wall_time: float

    def to_dict(self) -> dict:
        return {
            "budget": self.budget, "seeds": self.seeds, "wall_time_s": self.wall_time,
            "summary": self.summary,
            "mann_whitney_u": [{"a": a, "b": b, "p": p} for (a, b), p in self.p_values.items()],
            "runs": {t: [r.to_dict() for r in rs] for t, rs in self.results.items()},
        }

    def markdown(self, value_name: str = "best value") -> str:
        """The summary table and the matrix of pairwise p-values, as Markdown."""
        names = list(self.results)
        lines = [f"The {value_name} reached by each run, over {len(self.seeds)} seeds:", "",
                 "| tuner | runs | evaluations per run | median | IQR (q25 - q75) | best "
                 "| median wall time per run [s] |",
                 "|---|---:|---:|---:|---:|---:|---:|"]
        for t in names:
            s = self.summary[t]
            lines.append(f"| {t} | {s['runs']} | {s['evaluations']} | {s['median']:.4g} | "
                         f"{s['q25']:.4g} - {s['q75']:.4g} | {s['best']:.4g} | "
                         f"{s['median_wall_time_s']:.3g} |")
        if len(names) > 1:
            lines += ["", f"Two-sided Mann-Whitney U p-values of the {value_name} over "
                      f"{len(self.seeds)} seeds:", "",
                      "| | " + " | ".join(names) + " |", "|---" * (len(names) + 1) + "|"]
            for a in names:
                row = []
                for b in names:
                    p = self.p_values.get((a, b), self.p_values.get((b, a)))
                    row.append("-" if a == b else f"{p:.3g}")
                lines.append(f"| {a} | " + " | ".join(row) + " |")
        return "\n".join(lines) + "\n"


def summarize(results: Mapping[str, Sequence[TuneResult]]) -> tuple[dict, dict]:
    """Per-tuner statistics of the best values, and pairwise Mann-Whitney U p-values."""
    from scipy.stats import mannwhitneyu

    summary = {}
    for t, rs in results.items():
        v = np.array([r.fun for r in rs])
        q25, med, q75 = np.percentile(v, [25, 50, 75])
        nfev = sorted({r.nfev for r in rs})
        summary[t] = {"runs": len(rs), "median": float(med), "q25": float(q25),
                      "q75": float(q75), "best": float(v.min()), "worst": float(v.max()),
                      "evaluations": nfev[0] if len(nfev) == 1 else f"{nfev[0]}-{nfev[-1]}",
                      "median_wall_time_s": float(np.median([r.wall_time for r in rs])),
                      "total_wall_time_s": float(np.sum([r.wall_time for r in rs])),
                      "best_values": v.tolist()}
    p_values = {}
    for a, b in itertools.combinations(results, 2):
        va = [r.fun for r in results[a]]
        vb = [r.fun for r in results[b]]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            p = float(mannwhitneyu(va, vb, alternative="two-sided").pvalue)
        p_values[(a, b)] = 1.0 if np.isnan(p) else p
    return summary, p_values


def compare(f: Callable, bounds, tuners: Mapping[str, dict] | Sequence[str], budget: int,
            seeds: Sequence[int], *, scale="linear", out: str | Path | None = None,
            resume: bool = False, executor: Any = None, distribute: str = "batches",
            progress: bool = False, value_name: str = "best value",
            early_stop: bool = True) -> Comparison:
    """Run every tuner on every seed with the same budget.

    Parameters
    ----------
    f, bounds, scale
        As in :meth:`tuners.Tuner.minimize`.
    tuners : mapping or sequence
        Tuner names, or ``{name: settings}``.
    budget : int
        Evaluations per run, the same for every tuner.
    seeds : sequence of int
        The same seeds for every tuner.
    out : path, optional
        Folder for the runs' checkpoints (``out/runs/<tuner>-seed<s>``).
    resume : bool
        Continue the runs checkpointed in ``out``.
    executor : optional
        As in ``minimize``. With ``distribute="runs"`` whole runs are submitted to it instead
        (a Dask client or a ``concurrent.futures`` executor); their batches then run in-process
        on the worker.
    distribute : {"batches", "runs"}
    progress : bool
        Show a tqdm progress bar.
    early_stop : bool
        As in ``minimize``: pass the tuners' bounds on to an objective that supports them.
    """
    specs = {t: {} for t in tuners} if not isinstance(tuners, Mapping) else dict(tuners)
    if not specs:
        raise ValueError("tuners must name at least one tuner")
    for t, settings in specs.items():
        cls = get(t)  # unknown names and bad settings fail before any run
        try:
            tuner = cls(**settings)
        except TypeError as exc:
            raise ValueError(f"tuner {t!r}: {exc}") from exc
        first = tuner.min_budget(len(np.asarray(bounds)))
        if budget < first:
            raise ValueError(f"budget ({budget}) is smaller than one batch of tuner {t!r} "
                             f"({first} evaluations)")
    seeds = [int(s) for s in seeds]
    if not seeds or len(set(seeds)) != len(seeds) or min(seeds) < 0:
        raise ValueError(f"seeds must be distinct integers >= 0, got {seeds!r}")
    if distribute not in DISTRIBUTE:
        raise ValueError(f"distribute must be one of {DISTRIBUTE}, got {distribute!r}")
    jobs = [(t, s) for t in specs for s in seeds]
    out = None if out is None else Path(out)

    def ckpt(t: str, s: int) -> str | None:
        return None if out is None else str(out / "runs" / f"{t}-seed{s}")

    t0 = time.perf_counter()
    done: dict[tuple[str, int], TuneResult] = {}
    from tqdm.auto import tqdm

    if distribute == "runs" and executor is not None:
        runner = BatchRunner(executor)
        try:
            submit = (lambda *a: runner.executor.submit(run_one, *a, pure=False)) \
                if runner.kind == "dask" else (lambda *a: runner.executor.submit(run_one, *a))
            futures = {submit(t, specs[t], f, bounds, scale, budget, s, ckpt(t, s), resume,
                              None, None, early_stop): (t, s) for t, s in jobs}
            with tqdm(total=len(jobs), unit="run", disable=not progress,
                      desc="compare-tuners") as bar:
                for fut, key in futures.items():
                    done[key] = fut.result()
                    bar.update(1)
                    bar.set_postfix_str(f"{key[0]} seed {key[1]}: {done[key].fun:.4g}")
        finally:
            runner.close()
    else:
        with tqdm(total=len(jobs) * budget, unit="eval", disable=not progress,
                  desc="compare-tuners") as bar:
            for t, s in jobs:
                base = bar.n

                def cb(p: Progress, base=base, t=t, s=s) -> None:
                    bar.update(base + p.n_evals - bar.n)
                    bar.set_postfix_str(f"{t} seed {s}, best {p.best_fun:.4g}")

                done[(t, s)] = run_one(t, specs[t], f, bounds, scale, budget, s, ckpt(t, s),
                                       resume, executor, cb, early_stop)
                bar.update(base + budget - bar.n)
    results = {t: [done[(t, s)] for s in seeds] for t in specs}
    summary, p_values = summarize(results)
    return Comparison(results=results, seeds=seeds, budget=budget, summary=summary,
                      p_values=p_values, wall_time=time.perf_counter() - t0)


def _strict(obj: Any) -> Any:
    """``obj`` as strict JSON data: non-finite floats become ``"inf"``, ``"-inf"``, ``"nan"``."""
    if isinstance(obj, Mapping):
        return {str(k): _strict(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple, np.ndarray)):
        return [_strict(v) for v in obj]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        return v if np.isfinite(v) else ("nan" if np.isnan(v) else ("inf" if v > 0 else "-inf"))
    return obj


def write_report(cmp: Comparison, out: str | Path, config: dict, value_name: str = "best value",
                 title: str = "") -> dict[str, Path]:
    """Write ``compare.json``, ``compare.md``, ``compare.csv`` and ``convergence.png``."""
    from tuners.plots import plot_convergence

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"json": out / "compare.json", "md": out / "compare.md", "csv": out / "compare.csv",
             "png": out / "convergence.png"}
    config = _strict(config)
    text = json.dumps(_strict({"config": config, **cmp.to_dict()}), indent=2, allow_nan=False)
    tmp = paths["json"].with_name(f".{paths['json'].name}.tmp")
    tmp.write_text(text + "\n")
    tmp.replace(paths["json"])  # atomic: a reader never sees half a report
    md = [f"# {title or 'Tuner comparison'}", "",
          f"Budget {cmp.budget} evaluations per run, seeds {cmp.seeds}, the same for every "
          f"tuner; whole comparison {cmp.wall_time:.1f} s.", "",
          cmp.markdown(value_name), "", "Configuration:", "", "```json",
          json.dumps(config, indent=1), "```", ""]
    paths["md"].write_text("\n".join(md))
    rows = ["tuner,seed,best,nfev,wall_time_s,eval_time_s,n_nan"]
    for t, rs in cmp.results.items():
        for s, r in zip(cmp.seeds, rs, strict=True):
            rows.append(f"{t},{s},{r.fun:.10g},{r.nfev},{r.wall_time:.4f},{r.eval_time:.4f},"
                        f"{r.n_nan}")
    paths["csv"].write_text("\n".join(rows) + "\n")
    plot_convergence({t: [r.history for r in rs] for t, rs in cmp.results.items()}, cmp.budget,
                     paths["png"], title=title, ylabel=value_name)
    return paths
