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
from typing import Any, cast

import numpy as np
from numpy.typing import ArrayLike

from tuners import registry as _registry
from tuners.base import Progress, TuneResult
from tuners.executors import BatchRunner
from tuners.registry import get, load_module

DISTRIBUTE = ("batches", "runs")


def run_one(name: str, settings: dict, f: Callable, bounds, scale, budget: int, seed: int,
            checkpoint: str | None = None, resume: bool = False, executor: Any = None,
            callback: Callable[[Progress], Any] | None = None,
            early_stop: bool = True, module: str | None = None) -> TuneResult:
    """Make one (tuner, seed) run; a module-level function so it can be shipped to a Dask worker.

    Parameters
    ----------
    name : str
        Registry name of the tuner.
    settings : dict
        Its settings (keyword arguments).
    f : callable
        The objective, as in `tuners.Tuner.minimize`.
    bounds : array_like, shape (d, 2)
        As in `tuners.Tuner.minimize`.
    scale : str or sequence of str
        As in `tuners.Tuner.minimize`.
    budget : int
        Objective evaluations.
    seed : int
        The run's seed (a `numpy.random.SeedSequence` of it).
    checkpoint : str, optional
        The run's checkpoint folder.
    resume : bool
        Continue the run saved there.
    executor : optional
        As in `tuners.Tuner.minimize`.
    callback : callable, optional
        As in `tuners.Tuner.minimize`.
    early_stop : bool
        As in `tuners.Tuner.minimize`.
    module : str, optional
        The `tuners.load_module` spec the tuner was loaded from, loaded again where the run
        executes (a worker process has none of the caller's registrations).

    Returns
    -------
    TuneResult
        The run's result.
    """
    if module is not None:
        load_module(module)
    tuner = get(name)(**settings)
    return tuner.minimize(f, bounds, budget=budget, seed=np.random.SeedSequence(seed),
                          scale=scale, callback=callback, checkpoint=checkpoint,
                          resume=resume, executor=executor, early_stop=early_stop)


@dataclass
class Comparison:
    """Results of `compare`.

    Attributes
    ----------
    results : dict of str to list of TuneResult
        Tuner -> one `TuneResult` per seed, in seed order.
    seeds : list of int
        The seeds.
    budget : int
        Evaluations per run.
    summary : dict of str to dict
        Tuner -> statistics of the best values over seeds.
    p_values : dict of (str, str) to float
        ``{(a, b): p}`` two-sided Mann-Whitney U test on the best values.
    wall_time : float
        Wall time of the whole comparison [s].
    pairwise : dict of (str, str) to dict
        ``{(a, b): {"p", "p_holm", "a12", "magnitude"}}``: the Mann-Whitney p,
        Holm-adjusted over all pairs, and Vargha-Delaney A12 (P(a beats b)).
    friedman : dict or None
        `friedman` of the results (None with fewer than 3 tuners).
    warnings : list of str
        Why the tests cannot say much (too few seeds), in words.
    """

    results: dict[str, list[TuneResult]]
    seeds: list[int]
    budget: int
    summary: dict[str, dict]
    p_values: dict[tuple[str, str], float]
    wall_time: float
    # None means "compute from results": __post_init__ always sets pairwise and warnings, so
    # they are typed as what they hold after construction
    pairwise: dict[tuple[str, str], dict] = cast(dict, None)
    friedman: dict | None = None
    warnings: list[str] = cast(list, None)

    def __post_init__(self) -> None:
        """Compute ``pairwise``, ``friedman`` and ``warnings`` where not given."""
        if self.pairwise is None:
            self.pairwise = pairwise(self.results, self.p_values)
        if self.friedman is None:
            self.friedman = friedman(self.results)
        if self.warnings is None:
            self.warnings = significance_warnings(self.results)

    def to_dict(self) -> dict:
        """Describe the comparison as JSON data (``compare.json``).

        Returns
        -------
        dict
            Budget, seeds, summary, tests, ECDF and every run's `TuneResult.to_dict`.
        """
        return {
            "budget": self.budget, "seeds": self.seeds, "wall_time_s": self.wall_time,
            "summary": self.summary,
            "mann_whitney_u": [{"a": a, "b": b, "p": p} for (a, b), p in self.p_values.items()],
            "pairwise": [{"a": a, "b": b, **v} for (a, b), v in self.pairwise.items()],
            "friedman": self.friedman, "warnings": self.warnings, "alpha": ALPHA,
            "ecdf": self.ecdf(),
            "runs": {t: [r.to_dict() for r in rs] for t, rs in self.results.items()},
        }

    def ecdf(self, n_targets: int = 31) -> dict:
        """Summarise the runs as a fixed-target view (`tuners.plots.runtime_ecdf`).

        Parameters
        ----------
        n_targets : int
            Number of targets (`tuners.plots.ecdf_targets`).

        Returns
        -------
        dict
            ``{"targets": [...], "fraction_reached": {tuner: {evaluations: fraction}}}``: per
            tuner, the fraction of (seed, target) pairs reached after 10 %, 50 % and 100 % of
            the budget.
        """
        from tuners.plots import ecdf_targets, runtime_ecdf

        runs = {t: [r.history for r in rs] for t, rs in self.results.items()}
        targets = ecdf_targets(runs, n_targets)
        marks = sorted({max(1, self.budget // 10), max(1, self.budget // 2), self.budget})
        out = {}
        for t, hs in runs.items():
            curve = runtime_ecdf(hs, targets, self.budget)
            out[t] = {str(m): float(curve[m - 1]) for m in marks}
        return {"targets": targets.tolist(), "fraction_reached": out}

    def markdown(self, value_name: str = "best value") -> str:
        """Write the summary table and the matrix of pairwise p-values as Markdown.

        Parameters
        ----------
        value_name : str
            What the objective's value is called in the text.

        Returns
        -------
        str
            The Markdown.
        """
        names = list(self.results)
        lines = [f"The {value_name} reached by each run, over {len(self.seeds)} seeds:", "",
                 "| tuner | runs | evaluations per run | median | 95 % CI of the median "
                 "| IQR (q25 - q75) | best | median wall time per run [s] |",
                 "|---|---:|---:|---:|---:|---:|---:|---:|"]
        for t in names:
            s = self.summary[t]
            lo, hi = s["median_ci95"]
            ci = f"{lo:.4g} - {hi:.4g}"
            if s["runs"] < median_ci_min_runs():
                ci += " (too few runs: see the warning)"
            lines.append(f"| {t} | {s['runs']} | {s['evaluations']} | {s['median']:.4g} | "
                         f"{ci} | {s['q25']:.4g} - {s['q75']:.4g} | "
                         f"{s['best']:.4g} | {s['median_wall_time_s']:.3g} |")
        for w in self.warnings:
            lines += ["", f"**Warning:** {w}."]
        if len(names) > 1:
            lines += ["", "Pairs (a, b): Vargha-Delaney A12 = P(a run of a reaches a lower "
                      "value than one of b), two-sided Mann-Whitney p, Holm-adjusted over all "
                      f"{len(self.pairwise)} pairs:", "",
                      "| a | b | A12 | effect | p | p (Holm) |", "|---|---|---:|---|---:|---:|"]
            for (a, b), v in self.pairwise.items():
                lines.append(f"| {a} | {b} | {v['a12']:.3f} | {v['magnitude']} | "
                             f"{v['p']:.3g} | {v['p_holm']:.3g} |")
        if self.friedman is not None:
            fr = self.friedman
            ranked = sorted(fr["mean_ranks"].items(), key=lambda kv: kv[1])
            lines += ["", f"Friedman test over {len(names)} tuners with the {fr['blocks']} seeds "
                      f"as blocks: p = {fr['p']:.3g}. Mean ranks (1 = best) and Nemenyi's "
                      f"critical difference CD = {fr['critical_difference']:.3g} at "
                      f"{fr['alpha']}: tuners closer than CD are not distinguishable.", "",
                      "| tuner | mean rank |", "|---|---:|"]
            lines += [f"| {t} | {r:.2f} |" for t, r in ranked]
        e = self.ecdf()
        marks = list(next(iter(e["fraction_reached"].values())))
        lines += ["", f"Fixed targets ({len(e['targets'])}, log-spaced from "
                  f"{e['targets'][0]:.4g} to {e['targets'][-1]:.4g}, the best any run reached): "
                  "fraction of (seed, target) pairs reached after", "",
                  "| tuner | " + " | ".join(f"{m} evaluations" for m in marks) + " |",
                  "|---|" + "---:|" * len(marks)]
        for t in names:
            fr = e["fraction_reached"][t]
            lines.append(f"| {t} | " + " | ".join(f"{fr[m]:.2f}" for m in marks) + " |")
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


ALPHA = 0.05  # significance level of every test and interval here (two-sided, 95 %)


def a12(a: ArrayLike, b: ArrayLike) -> float:
    """Compute Vargha-Delaney A12 for minimisation: P(``a`` beats ``b``) + P(tie) / 2.

    0.5: no difference; 1: every run of ``a`` reached a lower value than every run of ``b``.
    Vargha & Delaney (2000), J. Educ. Behav. Stat. 25(2), computed over all pairs of runs.

    Parameters
    ----------
    a, b : array_like
        The best values of the runs of two tuners.

    Returns
    -------
    float
        A12, in [0, 1].
    """
    x, y = np.asarray(a, dtype=float)[:, None], np.asarray(b, dtype=float)[None, :]
    return float(np.mean((x < y) + 0.5 * (x == y)))


def a12_magnitude(value: float) -> str:
    """Label an A12 value as Vargha and Delaney do.

    Parameters
    ----------
    value : float
        A12.

    Returns
    -------
    str
        ``|A12 - 0.5|`` < 0.06: ``"negligible"``, < 0.14: ``"small"``, < 0.21: ``"medium"``,
        else ``"large"``.
    """
    d = abs(value - 0.5)
    return "negligible" if d < 0.06 else "small" if d < 0.14 else "medium" if d < 0.21 \
        else "large"


def holm(p: ArrayLike) -> list[float]:
    """Adjust a family of p-values by Holm's step-down method (Holm 1979).

    Parameters
    ----------
    p : array_like
        The p-values.

    Returns
    -------
    list of float
        The adjusted p-values, in the input order.
    """
    p = np.asarray(p, dtype=float)
    m = len(p)
    order = np.argsort(p, kind="stable")
    adj = np.empty(m)
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * p[i]))
        adj[i] = running
    return adj.tolist()


def min_mann_whitney_p(n_a: int, n_b: int) -> float:
    """Return the smallest two-sided p the exact Mann-Whitney U test can give.

    Parameters
    ----------
    n_a, n_b : int
        Runs of the two tuners.

    Returns
    -------
    float
        ``2 / C(n_a + n_b, n_a)`` (complete separation), at most 1; e.g. 0.1 for 3 against 3.
    """
    from math import comb

    return min(1.0, 2.0 / comb(n_a + n_b, n_a))


def range_coverage(n: int) -> float:
    """Return the probability that the range of ``n`` runs covers the median of their distribution.

    Parameters
    ----------
    n : int
        Independent runs, >= 1.

    Returns
    -------
    float
        ``1 - 2**(1 - n)`` (any continuous distribution; 0.75 for 3 runs).

    Raises
    ------
    ValueError
        If ``n < 1``.
    """
    if n < 1:
        raise ValueError(f"n (runs) must be >= 1, got {n!r}")
    return 1.0 - 2.0 ** (1 - n)


def median_ci_min_runs(confidence: float = 1 - ALPHA) -> int:
    """Return the fewest runs for which an interval of the median fits inside the sample.

    That is where the range's coverage reaches ``confidence``: 6 at 95 %. With fewer, any
    honest, distribution-free 95 % interval is wider than the sample's range, and a bootstrap
    interval, which never leaves the range, claims more than the runs can tell.

    Parameters
    ----------
    confidence : float
        Confidence level, in (0, 1).

    Returns
    -------
    int
        Runs.
    """
    n = 1
    while range_coverage(n) < confidence:
        n += 1
    return n


def median_ci(values: ArrayLike, seed: int = 0) -> tuple[float, float]:
    """Compute the 95 % percentile-bootstrap interval of the median.

    Parameters
    ----------
    values : array_like
        The sample.
    seed : int
        Seed of the resampling (`scipy.stats.bootstrap`, 9,999 resamples), so that a report
        reproduces.

    Returns
    -------
    tuple of float
        ``(low, high)``; ``(v, v)`` when all values are equal or there is one.
    """
    from scipy.stats import bootstrap

    v = np.asarray(values, dtype=float)
    if len(v) < 2 or np.all(v == v[0]):
        return float(v[0]), float(v[0])
    res = bootstrap((v,), np.median, confidence_level=1 - ALPHA, n_resamples=9999,
                    method="percentile", rng=np.random.default_rng(seed))
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


def friedman(results: Mapping[str, Sequence[TuneResult]]) -> dict | None:
    """Run the Friedman test over >= 3 tuners with seeds as blocks.

    With the mean ranks and Nemenyi's critical difference (Demsar 2006, JMLR 7): two tuners
    whose mean ranks differ by less than ``cd`` are not distinguishable at ALPHA. Blocks pair
    the runs of one seed, which all tuners start from the same random stream (common random
    numbers).

    Parameters
    ----------
    results : mapping of str to sequence of TuneResult
        Tuner -> its runs, in seed order.

    Returns
    -------
    dict or None
        The p-value, blocks, mean ranks and critical difference; None with < 3 tuners or
        < 2 seeds.
    """
    from scipy.stats import friedmanchisquare, rankdata, studentized_range

    names = list(results)
    n = min(len(rs) for rs in results.values())
    if len(names) < 3 or n < 2:
        return None
    V = np.array([[r.fun for r in results[t][:n]] for t in names]).T  # (seeds, tuners)
    ranks = np.array([rankdata(row) for row in V])
    mean_ranks = ranks.mean(axis=0)
    k = len(names)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        p = float(friedmanchisquare(*V.T).pvalue)
    q = float(studentized_range.ppf(1 - ALPHA, k, np.inf)) / np.sqrt(2.0)
    cd = q * np.sqrt(k * (k + 1) / (6.0 * n))
    return {"p": 1.0 if np.isnan(p) else p, "blocks": n,
            "mean_ranks": dict(zip(names, map(float, mean_ranks), strict=True)),
            "critical_difference": float(cd), "alpha": ALPHA}


def significance_warnings(results: Mapping[str, Sequence[TuneResult]]) -> list[str]:
    """Say in words when the number of runs cannot support the tests.

    Parameters
    ----------
    results : mapping of str to sequence of TuneResult
        Tuner -> its runs.

    Returns
    -------
    list of str
        The warnings (none if the runs suffice).
    """
    sizes = [len(rs) for rs in results.values()]
    pairs = len(sizes) * (len(sizes) - 1) // 2
    out = []
    n = min(sizes) if sizes else 0
    need = median_ci_min_runs()
    if 0 < n < need:
        out.append(f"with {n} run{'s' if n > 1 else ''} per tuner no 95 % interval of the median "
                   f"fits inside the sample: even its range [min, max] covers the median with "
                   f"probability {range_coverage(n):.3g} (1 - 2^(1 - n)); the intervals shown "
                   f"are the bootstrap's, which never leave the range, and claim more than "
                   f"the runs can tell; use at least {need} seeds")
    if pairs == 0:
        return out
    floor = min_mann_whitney_p(n, n)
    if floor > ALPHA:
        out.append(f"with {n} runs per tuner the smallest two-sided Mann-Whitney p is "
                   f"{floor:.3g} > {ALPHA}: no pair can be significant; use at least "
                   f"{_runs_needed(ALPHA)} seeds per tuner")
    elif pairs > 1 and floor > ALPHA / pairs:
        out.append(f"with {n} runs per tuner the smallest p ({floor:.3g}) cannot survive Holm's "
                   f"correction over {pairs} pairs; use at least {_runs_needed(ALPHA / pairs)} "
                   f"seeds per tuner")
    return out


def _runs_needed(level: float) -> int:
    n = 2
    while min_mann_whitney_p(n, n) > level:
        n += 1
    return n


def summarize(results: Mapping[str, Sequence[TuneResult]]) -> tuple[dict, dict]:
    """Compute per-tuner statistics of the best values, and pairwise Mann-Whitney U p-values.

    Parameters
    ----------
    results : mapping of str to sequence of TuneResult
        Tuner -> its runs.

    Returns
    -------
    summary : dict of str to dict
        Tuner -> runs, median, quartiles, 95 % interval of the median, best, wall times.
    p_values : dict of (str, str) to float
        Two-sided Mann-Whitney U p of every pair of tuners.
    """
    from scipy.stats import mannwhitneyu

    summary = {}
    for t, rs in results.items():
        v = np.array([r.fun for r in rs])
        q25, med, q75 = np.percentile(v, [25, 50, 75])
        lo, hi = median_ci(v)
        nfev = sorted({r.nfev for r in rs})
        summary[t] = {"runs": len(rs), "median": float(med), "q25": float(q25),
                      "q75": float(q75), "median_ci95": [lo, hi],
                      # False: fewer runs than a 95 % interval of the median needs
                      "median_ci95_supported": len(rs) >= median_ci_min_runs(),
                      "range_coverage": range_coverage(len(rs)), "best": float(v.min()),
                      "worst": float(v.max()),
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


def pairwise(results: Mapping[str, Sequence[TuneResult]],
             p_values: Mapping[tuple[str, str], float]) -> dict[tuple[str, str], dict]:
    """Compute A12, its magnitude, and the Holm-adjusted p of every pair in ``p_values``.

    Parameters
    ----------
    results : mapping of str to sequence of TuneResult
        Tuner -> its runs.
    p_values : mapping of (str, str) to float
        The pairs and their Mann-Whitney p (`summarize`).

    Returns
    -------
    dict of (str, str) to dict
        ``{(a, b): {"p", "p_holm", "a12", "magnitude"}}``.
    """
    keys = list(p_values)
    adjusted = holm([p_values[k] for k in keys])
    out = {}
    for (a, b), p_adj in zip(keys, adjusted, strict=True):
        e = a12([r.fun for r in results[a]], [r.fun for r in results[b]])
        out[(a, b)] = {"p": p_values[(a, b)], "p_holm": p_adj, "a12": e,
                       "magnitude": a12_magnitude(e)}
    return out


def compare(f: Callable, bounds, tuners: Mapping[str, dict] | Sequence[str], budget: int,
            seeds: Sequence[int], *, scale="linear", out: str | Path | None = None,
            resume: bool = False, executor: Any = None, distribute: str = "batches",
            progress: bool = False, value_name: str = "best value",
            early_stop: bool = True) -> Comparison:
    """Run every tuner on every seed with the same budget.

    Parameters
    ----------
    f : callable
        As in `tuners.Tuner.minimize`.
    bounds : array_like, shape (d, 2)
        As in `tuners.Tuner.minimize`.
    tuners : mapping or sequence
        Tuner names, or ``{name: settings}``.
    budget : int
        Evaluations per run, the same for every tuner.
    seeds : sequence of int
        The same seeds for every tuner.
    scale : str or sequence of str
        As in `tuners.Tuner.minimize`.
    out : path, optional
        Folder for the runs' checkpoints (``out/runs/<tuner>-seed<s>``).
    resume : bool
        Continue the runs checkpointed in ``out``.
    executor : optional
        As in ``minimize``. With ``distribute="runs"`` whole runs are submitted to it instead
        (a Dask client or a ``concurrent.futures`` executor); their batches then run in-process
        on the worker.
    distribute : {"batches", "runs"}
        What is submitted to ``executor``: each run's batches, or whole runs.
    progress : bool
        Show a tqdm progress bar.
    value_name : str
        Not used by the runs (`write_report` and `Comparison.markdown` take the name).
    early_stop : bool
        As in ``minimize``: pass the tuners' bounds on to an objective that supports them.

    Returns
    -------
    Comparison
        Every run, the statistics and the tests.

    Raises
    ------
    ValueError
        If no tuner is named, a tuner's settings are refused, the budget is smaller than a
        tuner's first batch, the seeds are not distinct integers >= 0, or ``distribute`` is
        unknown (all before any run).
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
                              None, None, early_stop,
                              _registry.load_specs.get(t)): (t, s) for t, s in jobs}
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
    """Write a comparison's report files into a folder.

    The files: ``compare.json``, ``compare.md``, ``compare.csv``, ``convergence.png``,
    ``ecdf.png`` (fixed-target runtime ECDF) and ``leaderboard.json`` (``{"budget",
    "objective", "tuners": {name: {"seeds", "best", "wall_s", ...}}}``, ``objective`` from
    ``config["objective"]`` or the whole config).

    Parameters
    ----------
    cmp : Comparison
        The comparison.
    out : str or pathlib.Path
        The folder (created if missing; files in it are replaced).
    config : dict
        How the comparison was made, recorded in ``compare.json`` and ``compare.md``.
    value_name : str
        What the objective's value is called in the text and plots.
    title : str
        Heading of ``compare.md`` (default ``"Tuner comparison"``).

    Returns
    -------
    dict of str to pathlib.Path
        Each file written, by kind (``"json"``, ``"md"``, ``"csv"``, ...).
    """
    from tuners.plots import plot_convergence, plot_ecdf

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"json": out / "compare.json", "md": out / "compare.md", "csv": out / "compare.csv",
             "png": out / "convergence.png", "ecdf": out / "ecdf.png",
             "leaderboard": out / "leaderboard.json"}
    config = _strict(config)
    text = json.dumps(_strict({"config": config, **cmp.to_dict()}), indent=2, allow_nan=False)
    tmp = paths["json"].with_name(f".{paths['json'].name}.tmp")
    tmp.write_text(text + "\n")
    tmp.replace(paths["json"])  # atomic: a reader never sees half a report
    for key, text in report_texts(cmp, config, value_name, title).items():
        paths[key].write_text(text)
    histories = {t: [r.history for r in rs] for t, rs in cmp.results.items()}
    plot_convergence(histories, cmp.budget, paths["png"], title=title, ylabel=value_name)
    plot_ecdf(histories, cmp.budget, paths["ecdf"])
    return paths


def report_texts(cmp: Comparison, config: dict, value_name: str = "best value",
                 title: str = "") -> dict[str, str]:
    """Render the text files of `write_report` but ``compare.json``.

    Parameters
    ----------
    cmp : Comparison
        The comparison.
    config : dict
        The run's configuration (``objective`` names the objective).
    value_name : str
        What the tuners minimised, in words.
    title : str
        The report's heading.

    Returns
    -------
    dict[str, str]
        ``leaderboard`` (leaderboard.json), ``md`` (compare.md) and ``csv`` (compare.csv).
    """
    config = _strict(config)
    board = {"budget": cmp.budget, "objective": config.get("objective", config),
             "alpha": ALPHA, "tuners": {t: {
                 "seeds": cmp.seeds, "best": [r.fun for r in rs],
                 "wall_s": [r.wall_time for r in rs],
                 "median": cmp.summary[t]["median"],
                 "median_ci95": cmp.summary[t]["median_ci95"]}
                 for t, rs in cmp.results.items()}}
    md = [f"# {title or 'Tuner comparison'}", "",
          f"Budget {cmp.budget} evaluations per run, seeds {cmp.seeds}, the same for every "
          f"tuner; whole comparison {cmp.wall_time:.1f} s.", "",
          cmp.markdown(value_name), "", "Configuration:", "", "```json",
          json.dumps(config, indent=1), "```", ""]
    rows = ["tuner,seed,best,nfev,wall_time_s,eval_time_s,n_nan"]
    for t, rs in cmp.results.items():
        for s, r in zip(cmp.seeds, rs, strict=True):
            rows.append(f"{t},{s},{r.fun:.10g},{r.nfev},{r.wall_time:.4f},{r.eval_time:.4f},"
                        f"{r.n_nan}")
    return {"leaderboard": json.dumps(_strict(board), indent=1, allow_nan=False) + "\n",
            "md": "\n".join(md), "csv": "\n".join(rows) + "\n"}
