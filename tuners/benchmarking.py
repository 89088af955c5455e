"""Benchmarking statistics for tuner comparisons.

Reference-relative targets, runtime ECDFs, rank distributions and multiplicity-corrected
pairwise tests. Generic (it knows runs only as best-so-far traces and final values):

- targets are **relative precisions** ``f / f_ref - 1`` on a fixed log grid (`precision_grid`),
  ``f_ref`` a reference value (`reference_value`) set apart from the compared runs; the easiest
  target lies just beyond what the median run of an initial design reaches, and a target set an
  initial design reaches is refused (`check_targets`);
- the **aggregated runtime ECDF** of COCO (Hansen et al., "COCO: a platform for comparing
  continuous optimizers in a black-box setting", 2021): per (problem, target) the runtimes of
  simulated restarts (`simulated_runtimes`, COCO's bootstrap), pooled over problems and targets
  (`bootstrapped_ecdf`);
- **rank distributions** over resamples of the runs (`rank_distribution`);
- **pairwise tests**: two-sided permutation tests of the Mann-Whitney U statistic (mid-ranks,
  so ties count), exact when the permutations are few, Holm-adjusted over all pairs
  (`pairwise_tests`), beside Friedman's omnibus test and Nemenyi's critical difference
  (`tuners.compare.friedman`); `leader_sentence` says "X leads" only when the pairwise tests do.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from itertools import combinations
from typing import Any

import numpy as np

from tuners import _portable
from tuners.compare import a12, holm

ALPHA = 0.05
#: Targets per decade of relative precision (COCO uses 5 as well, 10^2 .. 10^-8).
PER_DECADE = 5
#: The hardest relative precision of the grid: a fixed end, not any run's value.
HARDEST = 1e-5
#: Above this many permutations a pairwise test samples them (`pairwise_tests`).
EXACT_LIMIT = 200_000


# -- reference value and targets ---------------------------------------------------------------

def reference_value(candidates: Mapping[str, float]) -> tuple[float, str]:
    """Return the reference value ``f_ref``: the lowest finite value among ``candidates``.

    Parameters
    ----------
    candidates : mapping of str to float
        Where a value comes from (a run's name) -> the best value that run found.

    Returns
    -------
    tuple of (float, str)
        ``f_ref`` and the name of its source.

    Raises
    ------
    ValueError
        If no candidate is finite and > 0 (a relative precision needs ``f_ref > 0``).
    """
    ok = {k: float(v) for k, v in candidates.items() if np.isfinite(v)}
    if not ok:
        raise ValueError("candidates: no finite value to take the reference from")
    src = min(ok, key=lambda k: (ok[k], k))
    if ok[src] <= 0:
        raise ValueError(f"candidates: the reference value must be > 0 for relative "
                         f"precisions, got {ok[src]!r} from {src!r}")
    return ok[src], src


def design_median(first_values: Sequence[np.ndarray], n: int) -> float:
    """Return what the median run of an ``n``-point initial design reaches.

    Parameters
    ----------
    first_values : sequence of ndarray
        Per run of a design (uniform random search, say), its values in evaluation order.
    n : int
        Points of the design, >= 1; every run must have at least ``n`` values.

    Returns
    -------
    float
        The median over runs of the best of their first ``n`` values.

    Raises
    ------
    ValueError
        If ``n < 1``, there is no run, or a run has fewer than ``n`` values.
    """
    if n < 1 or not len(first_values):
        raise ValueError(f"n must be >= 1 and first_values non-empty, got n = {n}, "
                         f"{len(first_values)} runs")
    best = []
    for i, v in enumerate(first_values):
        v = np.asarray(v, dtype=float)
        if len(v) < n:
            raise ValueError(f"first_values[{i}] has {len(v)} values, fewer than n = {n}")
        best.append(float(np.min(v[:n])))
    return float(np.median(best))


def precision_grid(easiest: float, per_decade: int = PER_DECADE,
                   hardest: float = HARDEST) -> np.ndarray:
    """Return the relative precisions ``10**(-k / per_decade)``, easiest first.

    From the first grid point strictly below ``easiest`` down to ``hardest``.

    Parameters
    ----------
    easiest : float
        The precision an initial design's median run reaches (`design_median`, relative to
        ``f_ref``); every target is strictly below it. > ``hardest``.
    per_decade : int
        Grid points per decade, >= 1.
    hardest : float
        The last grid point, > 0 (rounded onto the grid).

    Returns
    -------
    ndarray
        The precisions, decreasing.

    Raises
    ------
    ValueError
        If ``per_decade < 1``, ``hardest <= 0`` or ``easiest <= hardest``.
    """
    if per_decade < 1:
        raise ValueError(f"per_decade must be >= 1, got {per_decade}")
    if not hardest > 0 or not np.isfinite(hardest):
        raise ValueError(f"hardest must be a finite precision > 0, got {hardest!r}")
    if not easiest > hardest:
        raise ValueError(f"easiest ({easiest!r}) must be above hardest ({hardest!r})")
    k0 = math.floor(-math.log10(easiest) * per_decade) + 1
    k1 = round(-math.log10(hardest) * per_decade)
    # 10**(-k/m) computed from integers: the same grid on every machine
    return np.array([10.0 ** (-k / per_decade) for k in range(k0, k1 + 1)])


def check_targets(targets: np.ndarray, design_value: float) -> None:
    """Refuse a target set that the median run of an initial design reaches.

    Parameters
    ----------
    targets : ndarray
        Absolute target values.
    design_value : float
        What the median run of the initial design reaches (`design_median`).

    Raises
    ------
    ValueError
        If a target is ``>= design_value``: a run hits it by its initial design, so its
        runtime measures the design, not the tuner.
    """
    t = np.asarray(targets, dtype=float)
    bad = np.flatnonzero(t >= design_value)
    if bad.size:
        raise ValueError(f"targets: {bad.size} target(s) (the easiest {t[bad].max():.6g}) are "
                         f"reached by the median run of the initial design "
                         f"({design_value:.6g}); start the targets below it")


def check_not_a_run_value(targets: np.ndarray, finals: np.ndarray) -> None:
    """Refuse a target set whose hardest target is one run's own final value.

    Parameters
    ----------
    targets : ndarray
        Absolute target values.
    finals : ndarray
        Every compared run's best value.

    Raises
    ------
    ValueError
        If the smallest target equals a run's best value (that run's tuner would rank first on
        it by construction).
    """
    hardest = float(np.min(targets))
    if np.any(np.asarray(finals, dtype=float) == hardest):
        raise ValueError(f"targets: the hardest target {hardest!r} is a compared run's own "
                         "best value")


# -- runtimes ----------------------------------------------------------------------------------

def runtimes(best_so_far: Sequence[np.ndarray], target: float) -> tuple[np.ndarray, np.ndarray]:
    """Return per run the evaluations until its best-so-far value is ``<= target``.

    1-based; the run's length if never, with whether it got there.

    Parameters
    ----------
    best_so_far : sequence of ndarray
        Per run, its best value so far after each evaluation.
    target : float
        The target value.

    Returns
    -------
    tuple of ndarray
        ``(evaluations (int), hit (bool))``, one per run.
    """
    n = np.empty(len(best_so_far), dtype=np.int64)
    hit = np.zeros(len(best_so_far), dtype=bool)
    for i, b in enumerate(best_so_far):
        idx = np.flatnonzero(np.asarray(b) <= target)
        hit[i] = idx.size > 0
        n[i] = idx[0] + 1 if hit[i] else len(b)
    return n, hit


def ert(n: np.ndarray, hit: np.ndarray) -> float:
    """Compute COCO's expected running time: evaluations of all runs over the runs that hit.

    Parameters
    ----------
    n, hit : ndarray
        As `runtimes` returns them.

    Returns
    -------
    float
        The ERT; ``inf`` if no run hits.
    """
    return float(n.sum() / hit.sum()) if hit.any() else float("inf")


def simulated_runtimes(n: np.ndarray, hit: np.ndarray, size: int,
                       rng: np.random.Generator) -> np.ndarray:
    """Draw COCO's simulated restarts: ``size`` runtimes.

    Each draws runs with replacement until one hits and sums their evaluations (an
    unsuccessful run's whole length).

    Parameters
    ----------
    n, hit : ndarray
        As `runtimes` returns them.
    size : int
        Simulated runtimes.
    rng : numpy.random.Generator
        The draws' generator.

    Returns
    -------
    ndarray
        The runtimes (float); all ``inf`` if no run hits.
    """
    if not hit.any():
        return np.full(size, np.inf)
    total = np.zeros(size, dtype=np.int64)
    todo = np.arange(size)
    while todo.size:
        pick = rng.integers(0, len(n), size=todo.size)
        total[todo] += n[pick]
        todo = todo[~hit[pick]]
    return total.astype(float)


def bootstrapped_ecdf(cases: Sequence[tuple[np.ndarray, np.ndarray]], grid: np.ndarray,
                      per_case: int = 100, seed: int = 0) -> np.ndarray:
    """Compute COCO's aggregated runtime ECDF of one tuner.

    The fraction of simulated runtimes, pooled over ``cases`` ((problem, target) pairs, equal
    weight), at most each evaluation count of ``grid``.

    Parameters
    ----------
    cases : sequence of (ndarray, ndarray)
        Per (problem, target): `runtimes` of the tuner's runs.
    grid : ndarray
        Evaluation counts to read the ECDF at.
    per_case : int
        Simulated runtimes per case.
    seed : int
        Seed of the simulated restarts.

    Returns
    -------
    ndarray
        The ECDF at ``grid``, in [0, 1].
    """
    rng = np.random.default_rng(seed)
    sims = np.concatenate([simulated_runtimes(n, h, per_case, rng) for n, h in cases])
    sims.sort()
    return np.searchsorted(sims, np.asarray(grid, dtype=float), side="right") / len(sims)


def hit_indices(best_so_far: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Return per target the evaluations (1-based) until a run's best so far is ``<= target``.

    ``inf`` where it never is.

    Parameters
    ----------
    best_so_far : ndarray
        The run's best value so far after each evaluation (non-increasing).
    targets : ndarray
        Absolute targets.

    Returns
    -------
    ndarray
        One count per target (float, ``inf`` for a miss).
    """
    b = np.asarray(best_so_far, dtype=float)
    i = np.searchsorted(-b, -np.asarray(targets, dtype=float), side="left")
    return np.where(i < len(b), i + 1.0, np.inf)


def run_auc(idx: np.ndarray, budget: int) -> float:
    """Return the area under one run's runtime ECDF over ``log(evaluations)``, 1 to ``budget``.

    Normalised to [0, 1]: 1 if the run hits every target at its first evaluation.

    Parameters
    ----------
    idx : ndarray
        `hit_indices` of the run for the targets.
    budget : int
        The budget (> 1).

    Returns
    -------
    float
        The normalised area.
    """
    span = math.log(budget)
    hit = np.isfinite(idx) & (idx <= budget)
    # a target hit at evaluation k counts from log k to log budget
    # scalar libm (tuners._portable): the same bits on every CPU, as a committed report needs
    logs = _portable.log(np.where(hit, idx, 1.0))
    # fsum: exactly rounded, so no SIMD summation order shows in a committed number
    return math.fsum(np.where(hit, (span - logs) / span, 0.0).tolist()) / len(idx)


# -- rankings with their uncertainty -----------------------------------------------------------

def ranks_of(scores: Mapping[str, float], higher_is_better: bool = True) -> dict[str, float]:
    """Rank ``scores`` (1 = best, ties share the mean rank).

    Parameters
    ----------
    scores : mapping of str to float
        Tuner -> score.
    higher_is_better : bool
        Whether a larger score ranks first.

    Returns
    -------
    dict of str to float
        Tuner -> rank.
    """
    from scipy.stats import rankdata

    names = list(scores)
    v = np.array([scores[t] for t in names], dtype=float)
    r = rankdata(-v if higher_is_better else v)
    return dict(zip(names, map(float, r), strict=True))


def rank_distribution(samples: Mapping[str, np.ndarray], n_resamples: int = 2000,
                      seed: int = 0) -> dict[str, dict]:
    """Rank the tuners' mean scores over bootstrap resamples of their runs.

    Parameters
    ----------
    samples : mapping of str to ndarray
        Tuner -> one score per run (higher is better), or per run and problem, shape
        (runs, problems): the runs are resampled with replacement within each problem.
    n_resamples : int
        Bootstrap resamples.
    seed : int
        Seed of the resampling.

    Returns
    -------
    dict of str to dict
        Tuner -> ``{"rank": rank of the observed means, "p_first": share of resamples it
        ranks first (ties share), "median": median rank, "low", "high": 5th and 95th percentile
        ranks}``.
    """
    from scipy.stats import rankdata

    rng = np.random.default_rng(seed)
    names = list(samples)
    arrs = [np.asarray(samples[t], dtype=float).reshape(len(samples[t]), -1) for t in names]
    means = np.empty((n_resamples, len(names)))
    for j, a in enumerate(arrs):
        k, m = a.shape
        pick = rng.integers(0, k, size=(n_resamples, k, m))
        means[:, j] = np.take_along_axis(a[None, :, :].repeat(n_resamples, 0), pick,
                                         axis=1).mean(axis=(1, 2))
    R = np.array([rankdata(-row) for row in means])
    obs = ranks_of({t: float(a.mean()) for t, a in zip(names, arrs, strict=True)})
    out = {}
    for j, t in enumerate(names):
        # a tie for first shares the resample: count it 1 / (tied tuners)
        tied = (R == R.min(axis=1, keepdims=True)).sum(axis=1)
        first = np.where(R[:, j] == R.min(axis=1), 1.0 / tied, 0.0)
        out[t] = {"rank": obs[t], "p_first": float(first.mean()),
                  "median": float(np.median(R[:, j])),
                  "low": float(np.percentile(R[:, j], 5)),
                  "high": float(np.percentile(R[:, j], 95))}
    return out


# -- pairwise tests ----------------------------------------------------------------------------

def permutation_p(a: np.ndarray, b: np.ndarray, n_resamples: int = 9_999,
                  seed: int = 0) -> tuple[float, bool]:
    """Two-sided permutation test of the Mann-Whitney U statistic (mid-ranks: ties count).

    Parameters
    ----------
    a, b : ndarray
        The two samples (lower is better; the test is two-sided).
    n_resamples : int
        Random permutations if the exact test would need more than `EXACT_LIMIT`.
    seed : int
        Seed of the random permutations.

    Returns
    -------
    tuple of (float, bool)
        The p-value and whether it is exact (every permutation).
    """
    from scipy.stats import permutation_test, rankdata

    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    n_a = len(a)
    exact = math.comb(len(a) + len(b), n_a) <= EXACT_LIMIT

    def u_stat(x, y, axis=-1):
        r = rankdata(np.concatenate([x, y], axis=axis), axis=axis)
        return r[..., :n_a].sum(axis=-1) - n_a * (n_a + 1) / 2.0

    res = permutation_test((a, b), u_stat, permutation_type="independent", vectorized=True,
                           n_resamples=np.inf if exact else n_resamples,
                           alternative="two-sided", rng=np.random.default_rng(seed))
    return float(min(1.0, res.pvalue)), exact


def pairwise_tests(values: Mapping[str, np.ndarray], n_resamples: int = 9_999,
                   seed: int = 0) -> list[dict]:
    """Test every pair of tuners: A12, the permutation p and its Holm-adjusted value.

    The p-values are two-sided (`permutation_p`), adjusted over all pairs.

    Parameters
    ----------
    values : mapping of str to ndarray
        Tuner -> one value per run (lower is better).
    n_resamples : int
        As in `permutation_p`.
    seed : int
        As in `permutation_p`.

    Returns
    -------
    list of dict
        Per pair ``{"a", "b", "a12", "p", "p_holm", "exact", "better"}`` (``better``: the tuner
        the adjusted test says is better at `ALPHA`, else None).
    """
    names = list(values)
    rows: list[dict[str, Any]] = []
    for x, y in combinations(names, 2):
        p, exact = permutation_p(values[x], values[y], n_resamples, seed)
        rows.append({"a": x, "b": y, "a12": a12(values[x], values[y]), "p": p,
                     "exact": exact})
    for r, ph in zip(rows, holm([r["p"] for r in rows]) if rows else [], strict=True):
        r["p_holm"] = ph
        r["better"] = (None if ph >= ALPHA else r["a"] if r["a12"] > 0.5 else r["b"]
                       if r["a12"] < 0.5 else None)
    return rows


def nemenyi_separated(mean_ranks: Mapping[str, float], cd: float) -> set[frozenset]:
    """List the pairs whose Friedman mean ranks differ by at least Nemenyi's critical difference.

    Parameters
    ----------
    mean_ranks : mapping of str to float
        Tuner -> mean rank.
    cd : float
        The critical difference.

    Returns
    -------
    set of frozenset
        The separated pairs.
    """
    return {frozenset((x, y)) for x, y in combinations(mean_ranks, 2)
            if abs(mean_ranks[x] - mean_ranks[y]) >= cd}


def leader_sentence(order: Sequence[str], pairs: Sequence[dict], what: str,
                    omnibus_p: float | None = None) -> str:
    """One sentence on who leads, as far as the pairwise tests support it.

    ``"X leads"`` only if X's adjusted pairwise test separates it from every other tuner (and
    in X's favour); otherwise the sentence names the tuners it is not separated from, and says
    so if the omnibus test is significant nonetheless.

    Parameters
    ----------
    order : sequence of str
        The tuners, best point estimate first.
    pairs : sequence of dict
        `pairwise_tests` rows.
    what : str
        What is ranked ("the best COF on fohflc-nominal", say).
    omnibus_p : float, optional
        The omnibus (Friedman) p-value, if any.

    Returns
    -------
    str
        The sentence.
    """
    top = order[0]
    mine = {(r["b"] if r["a"] == top else r["a"]): r for r in pairs if top in (r["a"], r["b"])}
    tied = [t for t in order[1:] if mine[t]["better"] != top]
    if not tied:
        return (f"{top} leads on {what}: the pairwise tests separate it from every other tuner "
                f"(Holm-adjusted p <= {max(r['p_holm'] for r in mine.values()):.2g}).")
    ps = ", ".join(f"{t} (A12 {_a12_for(mine[t], top):.2f}, Holm p {mine[t]['p_holm']:.2g})"
                   for t in tied)
    s = (f"No tuner leads on {what}: {top} has the best point estimate, but the pairwise tests "
         f"do not separate it from {ps}.")
    if omnibus_p is not None and omnibus_p < ALPHA:
        s += (f" The omnibus Friedman test is significant (p = {omnibus_p:.2g}): it says the "
              "tuners differ, not which one is first.")
    return s


def _a12_for(row: dict, who: str) -> float:
    """A12 of ``who`` against the other tuner of ``row``."""
    return row["a12"] if row["a"] == who else 1.0 - row["a12"]


def beats_sentences(pairs: Sequence[dict], what: str,
                    order: Sequence[str] | None = None) -> list[str]:
    """``"X beats Y"`` for every pair the adjusted test separates, none for the others.

    Parameters
    ----------
    pairs : sequence of dict
        `pairwise_tests` rows.
    what : str
        On what ("the best COF on fohflc-nominal", say).
    order : sequence of str, optional
        The tuners in the order to write the sentences and the losers in (default: as the
        pairs first name them).

    Returns
    -------
    list of str
        One sentence per winner, naming whom it beats.
    """
    wins: dict[str, list[str]] = {}
    for r in pairs:
        if r["better"] is not None:
            loser = r["b"] if r["better"] == r["a"] else r["a"]
            wins.setdefault(r["better"], []).append(loser)
    pos = {t: i for i, t in enumerate(order or [])}

    def key(t: str) -> int:
        return pos.get(t, len(pos))

    return [f"{w} beats {', '.join(sorted(wins[w], key=key))} on {what}."
            for w in sorted(wins, key=key)]


def order_statistic_ci(values: np.ndarray, level: float = 1 - ALPHA) -> tuple[float, float, float]:
    """Return the distribution-free interval of the median from order statistics (binomial).

    Parameters
    ----------
    values : ndarray
        The sample.
    level : float
        The confidence wanted.

    Returns
    -------
    tuple of float
        ``(low, high, coverage)``: the narrowest symmetric pair of order statistics whose
        coverage is at least ``level``; the sample's range (with its coverage, below
        ``level``) if none is.
    """
    from scipy.stats import binom

    v = np.sort(np.asarray(values, dtype=float))
    n = len(v)
    best = (float(v[0]), float(v[-1]), float(1 - 2 * binom.cdf(0, n, 0.5)))
    for j in range(1, n // 2 + 1):
        # P(X_(j) <= m <= X_(n-j+1)) = 1 - 2 P(Bin(n, 1/2) <= j - 1)
        cov = float(1 - 2 * binom.cdf(j - 1, n, 0.5))
        if cov < level:
            break
        best = (float(v[j - 1]), float(v[n - j]), cov)
    return best
