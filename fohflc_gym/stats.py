"""Interval estimates across training or tuning seeds, as rliable computes them.

Agarwal et al., "Deep reinforcement learning at the edge of the statistical precipice",
NeurIPS 2021: with few runs per method, report the interquartile mean (IQM) with a stratified
bootstrap confidence interval, and the probability of improvement, not a mean or a win count
alone. These are the same estimators as ``rliable`` 1.2 (``metrics.aggregate_iqm``,
``metrics.probability_of_improvement``, ``library.get_interval_estimates`` with its default
percentile method), written on numpy and scipy so that the core does not depend on rliable and
its statsmodels/arch stack; ``tests/test_stats.py`` checks them against rliable.

Scores are arrays of shape ``(n_runs, n_tasks)``: one row per seed, one column per task
(here: scenario). The bootstrap is stratified by task: every replicate resamples the runs of
each task with replacement, independently per task, and keeps the tasks. A
`numpy.random.Generator` drives it, so a seed gives the same interval on every machine.
Lower-is-better is a parameter of the probability of improvement, since costs (COF) are lower
is better while rliable's scores are higher is better.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from scipy import stats as _st

__all__ = ["iqm", "probability_of_improvement", "stratified_bootstrap_ci", "poi_ci",
           "unit_bootstrap_ci", "unit_difference_ci", "versus_each", "group_balanced_mean",
           "STATISTICS", "REPS", "CONFIDENCE"]

#: rliable's defaults
REPS = 50_000
CONFIDENCE = 0.95


def _scores(scores, name: str = "scores") -> np.ndarray:
    a = np.asarray(scores, dtype=np.float64)
    if a.ndim == 1:
        a = a[:, None]
    if a.ndim != 2 or a.shape[0] < 1 or a.shape[1] < 1:
        raise ValueError(f"{name} must have shape (n_runs, n_tasks) with both >= 1, "
                         f"got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite (a diverged run needs a finite cost, e.g. its "
                         "penalty)")
    return a


def iqm(scores) -> float:
    """Compute the interquartile mean of all runs x tasks: the mean of the middle 50 %.

    ``scipy.stats.trim_mean(..., 0.25)`` of the flattened scores, as rliable's
    ``aggregate_iqm``.

    Parameters
    ----------
    scores : array_like, shape (n_runs, n_tasks) or (n_runs,)
        One row per run (seed), one column per task; finite.

    Returns
    -------
    float
        The IQM, in the scores' units.

    Raises
    ------
    ValueError
        If the scores are not finite real numbers of shape (n_runs, n_tasks) or (n_runs,).
    """
    return float(_st.trim_mean(_scores(scores).ravel(), 0.25))


def _iqm_batch(s: np.ndarray) -> np.ndarray:
    return _st.trim_mean(s.reshape(len(s), -1), 0.25, axis=1)


#: statistics of ``(reps, n_runs, n_tasks)`` replicates -> ``(reps,)``
STATISTICS: dict[str, Callable[[np.ndarray], np.ndarray]] = {
    "iqm": _iqm_batch,
    "mean": lambda s: s.reshape(len(s), -1).mean(axis=1),
    "median": lambda s: np.median(s.reshape(len(s), -1), axis=1),
}


def _resample(a: np.ndarray, reps: int, rng: np.random.Generator) -> np.ndarray:
    n, m = a.shape
    idx = rng.integers(0, n, size=(reps, n, m))
    return a[idx, np.arange(m)]


def _check(reps: int, confidence: float) -> None:
    if isinstance(reps, bool) or not isinstance(reps, (int, np.integer)) or reps < 100:
        raise ValueError(f"reps must be an integer >= 100 (bootstrap replicates), got {reps!r}")
    if not (isinstance(confidence, (int, float)) and 0.0 < confidence < 1.0):
        raise ValueError(f"confidence must be in (0, 1), got {confidence!r}")


def _percentile(values: np.ndarray, confidence: float) -> tuple[float, float]:
    lo, hi = np.percentile(values, [50 * (1 - confidence), 50 * (1 + confidence)])
    return float(lo), float(hi)


def stratified_bootstrap_ci(scores, statistic: str = "iqm", reps: int = REPS,
                            confidence: float = CONFIDENCE,
                            seed: int = 0) -> tuple[float, float, float]:
    """Point estimate and percentile confidence interval of an aggregate over runs x tasks.

    Parameters
    ----------
    scores : array_like, shape (n_runs, n_tasks) or (n_runs,)
        One row per run (seed), one column per task.
    statistic : {"iqm", "mean", "median"}
        The aggregate, over all runs and tasks.
    reps : int
        Bootstrap replicates (rliable's default 50,000).
    confidence : float
        Coverage of the interval.
    seed : int
        Seed of the bootstrap's generator.

    Returns
    -------
    point : float
        The aggregate of ``scores``.
    low, high : float
        The percentile interval's ends.

    Raises
    ------
    ValueError
        If ``statistic`` is unknown, ``reps < 100``, ``confidence`` is not in (0, 1), or the
        scores are not finite real numbers of shape (n_runs, n_tasks) or (n_runs,).
    """
    if statistic not in STATISTICS:
        raise ValueError(f"statistic must be one of {sorted(STATISTICS)}, got {statistic!r}")
    _check(reps, confidence)
    a = _scores(scores)
    f = STATISTICS[statistic]
    point = float(f(a[None])[0])
    lo, hi = _percentile(f(_resample(a, reps, np.random.default_rng(seed))), confidence)
    return point, lo, hi


def _poi_batch(x: np.ndarray, y: np.ndarray, lower_is_better: bool) -> np.ndarray:
    # x: (reps, nx, m), y: (reps, ny, m); Mann-Whitney's U / (nx ny) per task, ties count 1/2
    d = x[:, :, None, :] - y[:, None, :, :]
    better = (d < 0) if lower_is_better else (d > 0)
    p = better.mean(axis=(1, 2)) + 0.5 * (d == 0).mean(axis=(1, 2))
    return p.mean(axis=1)


def probability_of_improvement(x, y, lower_is_better: bool = True) -> float:
    """Compute P(X_m better than Y_m), ties counting one half, averaged over tasks m.

    Parameters
    ----------
    x : array_like, shape (n_runs_x, n_tasks) or (n_runs_x,)
        Scores of the first method.
    y : array_like, shape (n_runs_y, n_tasks) or (n_runs_y,)
        Scores of the second, on the same tasks.
    lower_is_better : bool
        "Better" is lower (costs), else higher (rliable's scores).

    Returns
    -------
    float
        The probability, in [0, 1].

    Raises
    ------
    ValueError
        If the scores are not finite, or ``x`` and ``y`` have different tasks.
    """
    a, b = _scores(x, "x"), _scores(y, "y")
    if a.shape[1] != b.shape[1]:
        raise ValueError(f"x and y must have the same tasks (columns), got {a.shape[1]} and "
                         f"{b.shape[1]}")
    return float(_poi_batch(a[None], b[None], lower_is_better)[0])


def poi_ci(x, y, lower_is_better: bool = True, reps: int = REPS,
           confidence: float = CONFIDENCE, seed: int = 0) -> tuple[float, float, float]:
    """Compute the probability of improvement of ``x`` over ``y`` and its percentile interval.

    ``x`` and ``y`` are resampled independently, each stratified by task (rliable's
    ``StratifiedIndependentBootstrap``).

    Parameters
    ----------
    x : array_like, shape (n_runs_x, n_tasks) or (n_runs_x,)
        Scores of the first method.
    y : array_like, shape (n_runs_y, n_tasks) or (n_runs_y,)
        Scores of the second, on the same tasks.
    lower_is_better : bool
        "Better" is lower (costs), else higher (rliable's scores).
    reps : int
        Bootstrap replicates, >= 100.
    confidence : float
        Coverage of the interval, in (0, 1).
    seed : int
        Seed of the bootstrap's generator.

    Returns
    -------
    point : float
        `probability_of_improvement` of ``x`` over ``y``.
    low, high : float
        The percentile interval's ends.

    Raises
    ------
    ValueError
        If ``reps`` or ``confidence`` is out of range, the scores are not finite, or ``x`` and
        ``y`` have different tasks.
    """
    _check(reps, confidence)
    a, b = _scores(x, "x"), _scores(y, "y")
    point = probability_of_improvement(a, b, lower_is_better)
    rng = np.random.default_rng(seed)
    vals = np.empty(reps)
    step = max(1, 2_000_000 // (a.shape[0] * b.shape[0] * a.shape[1]))  # bounded memory
    for i in range(0, reps, step):
        k = min(step, reps - i)
        vals[i:i + k] = _poi_batch(_resample(a, k, rng), _resample(b, k, rng), lower_is_better)
    lo, hi = _percentile(vals, confidence)
    return point, lo, hi


# -- units resampled whole: a tuning seed with all its scenarios and noise draws ----------------

def _units(scores, name: str = "scores") -> np.ndarray:
    a = np.asarray(scores, dtype=np.float64)
    if a.ndim < 1 or a.shape[0] < 1 or a.size < 1:
        raise ValueError(f"{name} must have shape (n_units, ...) with n_units >= 1, got "
                         f"shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite (a diverged run needs a finite cost, e.g. its "
                         "penalty)")
    return a


def group_balanced_mean(scores, groups) -> np.ndarray:
    """Per unit, the mean over ``groups`` of each group's mean: every group weighs the same.

    Parameters
    ----------
    scores : array_like, shape (n_units, n_tasks, ...)
        One row per unit (tuning seed), tasks (scenarios) on axis 1, anything after (noise
        draws) averaged within the task.
    groups : sequence of sequence of int
        The tasks of each group (scenario family), by column; every group non-empty.

    Returns
    -------
    ndarray, shape (n_units,)
        Each unit's mean of its groups' means.

    Raises
    ------
    ValueError
        For an empty group, a column out of range, or scores of fewer than two axes.
    """
    a = _units(scores)
    if a.ndim < 2:
        raise ValueError(f"scores must have shape (n_units, n_tasks, ...), got {a.shape}")
    per_task = a.reshape(a.shape[0], a.shape[1], -1).mean(axis=2)
    means = []
    for g in groups:
        idx = list(g)
        if not idx or min(idx) < 0 or max(idx) >= a.shape[1]:
            raise ValueError(f"each group must name columns in [0, {a.shape[1]}), got {idx}")
        means.append(per_task[:, idx].mean(axis=1))
    if not means:
        raise ValueError("groups must hold at least one group")
    return np.mean(means, axis=0)


def _unit_values(scores, reduce) -> np.ndarray:
    a = _units(scores)
    v = a.reshape(a.shape[0], -1).mean(axis=1) if reduce is None else \
        np.asarray(reduce(a), dtype=np.float64)
    if v.shape != (a.shape[0],):
        raise ValueError(f"reduce must give one value per unit, shape ({a.shape[0]},), got "
                         f"{v.shape}")
    return v


def unit_bootstrap_ci(scores, reduce: Callable[[np.ndarray], np.ndarray] | None = None,
                      statistic: str = "iqm", reps: int = REPS,
                      confidence: float = CONFIDENCE,
                      seed: int = 0) -> tuple[float, float, float]:
    """Point estimate and percentile interval of an aggregate over units resampled whole.

    The unit of the experiment is the tuning seed: one seed's tuned gains serve every scenario
    and every noise draw it is judged on, so its results are not independent of each other.
    Every replicate draws ``n_units`` units with replacement and keeps *all* of each drawn
    unit's entries together (its scenarios, its noise draws), unlike
    `stratified_bootstrap_ci`, which draws seeds independently per task and so averages a
    seed's shared luck away and gives an interval too narrow for this design.

    Parameters
    ----------
    scores : array_like, shape (n_units, ...)
        One leading row per unit; any shape after it.
    reduce : callable, optional
        ``(n_units, ...) -> (n_units,)``, a unit's score (default: the mean of its entries;
        e.g. `group_balanced_mean` with the scenario families).
    statistic : {"iqm", "mean", "median"}
        The aggregate of the units' scores.
    reps : int
        Bootstrap replicates, >= 100.
    confidence : float
        Coverage of the interval, in (0, 1).
    seed : int
        Seed of the bootstrap's generator.

    Returns
    -------
    point : float
        The aggregate of the units' scores.
    low, high : float
        The percentile interval's ends.

    Raises
    ------
    ValueError
        As `stratified_bootstrap_ci`, or if ``reduce`` does not give one value per unit.
    """
    if statistic not in STATISTICS:
        raise ValueError(f"statistic must be one of {sorted(STATISTICS)}, got {statistic!r}")
    _check(reps, confidence)
    v = _unit_values(scores, reduce)
    f = STATISTICS[statistic]
    point = float(f(v[None, :])[0])
    idx = np.random.default_rng(seed).integers(0, len(v), size=(reps, len(v)))
    lo, hi = _percentile(f(v[idx]), confidence)
    return point, lo, hi


def unit_difference_ci(x, y, reduce: Callable[[np.ndarray], np.ndarray] | None = None,
                       statistic: str = "iqm", reps: int = REPS,
                       confidence: float = CONFIDENCE,
                       seed: int = 0) -> tuple[float, float, float]:
    """Compute the aggregate of ``x`` minus that of ``y`` and its interval, units resampled whole.

    The units of each are resampled independently of the other's (two entries tuned from
    their own seeds).

    Parameters
    ----------
    x, y : array_like, shape (n_units, ...)
        The two entries' scores (`unit_bootstrap_ci`); their unit counts may differ.
    reduce : callable, optional
        A unit's score, as in `unit_bootstrap_ci`.
    statistic : {"iqm", "mean", "median"}
        The aggregate of the units' scores.
    reps : int
        Bootstrap replicates, >= 100.
    confidence : float
        Coverage of the interval, in (0, 1).
    seed : int
        Seed of the bootstrap's generator.

    Returns
    -------
    point : float
        ``statistic(x) - statistic(y)`` (negative: ``x`` lower, better for a cost).
    low, high : float
        The percentile interval's ends.

    Raises
    ------
    ValueError
        As `unit_bootstrap_ci`.
    """
    if statistic not in STATISTICS:
        raise ValueError(f"statistic must be one of {sorted(STATISTICS)}, got {statistic!r}")
    _check(reps, confidence)
    a, b = _unit_values(x, reduce), _unit_values(y, reduce)
    f = STATISTICS[statistic]
    rng = np.random.default_rng(seed)
    ia = rng.integers(0, len(a), size=(reps, len(a)))
    ib = rng.integers(0, len(b), size=(reps, len(b)))
    point = float(f(a[None, :])[0] - f(b[None, :])[0])
    lo, hi = _percentile(f(a[ia]) - f(b[ib]), confidence)
    return point, lo, hi


def versus_each(x, others: Mapping[str, Any],
                reduce: Callable[[np.ndarray], np.ndarray] | None = None,
                statistic: str = "iqm", reps: int = REPS, confidence: float = CONFIDENCE,
                seed: int = 0) -> dict[str, Any]:
    """Compare one entry with each of several, and test "worse (better) than every one".

    Parameters
    ----------
    x : array_like, shape (n_units, ...)
        The entry's scores, a cost (lower is better), as in `unit_difference_ci`.
    others : mapping of str to array_like
        Name -> another entry's scores, shape (m_units, ...).
    reduce : callable, optional
        A unit's score, as in `unit_bootstrap_ci`.
    statistic : {"iqm", "mean", "median"}
        The aggregate of the units' scores.
    reps : int
        Bootstrap replicates, >= 100.
    confidence : float
        Coverage of each pairwise interval, in (0, 1).
    seed : int
        Seed of every pair's bootstrap generator.

    Returns
    -------
    dict
        ``vs``: name -> ``{"point", "low", "high"}`` (``x`` minus that entry, its interval);
        ``worse_than_every`` and ``better_than_every``: every interval above 0, below 0;
        ``single_unit``: ``x`` or some other entry has one unit, and then neither claim is made.

    Raises
    ------
    ValueError
        If ``others`` is empty, or as `unit_difference_ci`.

    Notes
    -----
    "Worse than every other" is an intersection of pairwise claims, so it is tested as an
    intersection-union test (Berger, 1982): at level ``1 - confidence`` it holds when every
    pairwise interval excludes 0 on the same side, with no multiplicity correction.
    Overlapping or disjoint single-entry intervals are not that test. A side with one unit
    (a shipped model) resamples to itself, so its interval is the other side's spread alone,
    not a difference between populations: the differences are reported, the claims are not.
    """
    if not others:
        raise ValueError("others must name at least one entry to compare with, got none")
    vs = {k: dict(zip(("point", "low", "high"),
                      unit_difference_ci(x, y, reduce, statistic, reps, confidence, seed),
                      strict=True)) for k, y in others.items()}
    single = min(len(np.asarray(v)) for v in (x, *others.values())) < 2
    return {"vs": vs,
            "worse_than_every": not single and all(d["low"] > 0 for d in vs.values()),
            "better_than_every": not single and all(d["high"] < 0 for d in vs.values()),
            "single_unit": single}
