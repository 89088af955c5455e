"""fohflc_gym.stats against rliable's estimators, scipy's bootstrap and hand-computed cases.

rliable 1.2's bootstrap module needs ``arch`` < 8, whose 7.x releases fail to import with
pandas 3, so the bootstrap is checked against scipy's (one task) and against the exact bootstrap
distribution enumerated by hand (two runs, two tasks); the point estimates against rliable's
``metrics`` module, which imports without arch.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy import stats as st

from fohflc_gym import stats


def test_iqm_and_poi_by_hand():
    # 8 values: the IQM drops the 2 lowest and 2 highest
    assert stats.iqm([[1, 2, 3, 4, 5, 6, 7, 100]]) == pytest.approx(4.5)
    assert stats.iqm(np.arange(8.0).reshape(2, 4)) == pytest.approx(3.5)
    # one task: x = [1, 3], y = [2]: P(x < y) = 1/2; ties count 1/2
    assert stats.probability_of_improvement([[1], [3]], [[2]]) == 0.5
    assert stats.probability_of_improvement([[1], [2]], [[2]]) == 0.75
    assert stats.probability_of_improvement([[1], [2]], [[2]], lower_is_better=False) == 0.25
    # averaged over tasks: task 1 always better, task 2 never
    assert stats.probability_of_improvement([[0, 9]], [[1, 1], [2, 2]]) == 0.5


def test_point_estimates_equal_rliable():
    metrics = pytest.importorskip("rliable.metrics")
    rng = np.random.default_rng(4)
    for nx, ny, m in [(3, 3, 16), (5, 2, 4), (10, 1, 1)]:
        x, y = rng.lognormal(size=(nx, m)), rng.lognormal(0.2, size=(ny, m))
        x[0, 0] = y[0, 0]  # a tie
        assert stats.iqm(x) == pytest.approx(metrics.aggregate_iqm(x), rel=1e-14)
        # rliable's scores are higher-is-better: the same numbers negated
        assert stats.probability_of_improvement(x, y) == pytest.approx(
            metrics.probability_of_improvement(-x, -y), rel=1e-14)
        assert stats.probability_of_improvement(x, y, lower_is_better=False) == pytest.approx(
            metrics.probability_of_improvement(x, y), rel=1e-14)


def test_bootstrap_one_task_equals_scipy_percentile():
    x = np.random.default_rng(0).lognormal(size=12)
    point, lo, hi = stats.stratified_bootstrap_ci(x, "mean", reps=50_000, seed=1)
    ref = st.bootstrap((x,), np.mean, n_resamples=50_000, method="percentile",
                       rng=np.random.default_rng(2)).confidence_interval
    assert point == pytest.approx(x.mean())
    width = ref.high - ref.low
    assert abs(lo - ref.low) < 0.03 * width and abs(hi - ref.high) < 0.03 * width


def test_bootstrap_is_stratified_by_task_exactly():
    # Two runs x two tasks: 16 equally likely stratified resamples. Their exact mean
    # distribution gives the percentile interval the bootstrap must approach.
    a = np.array([[0.0, 10.0], [1.0, 30.0]])
    means = [np.mean([a[i, 0], a[j, 0], a[k, 1], a[m, 1]])
             for i, j, k, m in itertools.product(range(2), repeat=4)]
    exact_lo, exact_hi = np.percentile(means, [2.5, 97.5])
    point, lo, hi = stats.stratified_bootstrap_ci(a, "mean", reps=200_000, seed=3)
    assert point == 10.25
    # task 1's values never mix with task 2's: every replicate mean is one of the 9 sums / 4
    assert set(np.round(means, 9)) == {round(v, 9) for v in
                                       (np.add.outer([0, 0.5, 1], [10, 20, 30]) / 2).ravel()}
    assert lo == pytest.approx(exact_lo, abs=0.26) and hi == pytest.approx(exact_hi, abs=0.26)
    # each task's runs are drawn independently: a replicate mixes run 0 of task 1 with run 1
    # of task 2 (about 1 in 4 of them), which resampling whole rows never does
    rep = stats._resample(a, 40_000, np.random.default_rng(0))
    assert set(np.unique(rep[:, :, 0])) == {0.0, 1.0} and set(np.unique(rep[:, :, 1])) == {10, 30}
    mixed = np.mean((rep[:, 0, 0] == 0.0) & (rep[:, 0, 1] == 30.0))
    assert mixed == pytest.approx(0.25, abs=0.01)


def test_poi_interval_contains_the_point_and_is_seeded():
    rng = np.random.default_rng(5)
    x, y = rng.normal(0, 1, (3, 16)), rng.normal(0.5, 1, (3, 16))
    p, lo, hi = stats.poi_ci(x, y, reps=5_000, seed=7)
    assert lo <= p <= hi and 0 <= lo and hi <= 1
    assert stats.poi_ci(x, y, reps=5_000, seed=7) == (p, lo, hi)
    # a single deterministic baseline run (n_y = 1) works: a policy against a fixed controller
    p1, lo1, hi1 = stats.poi_ci(x, y[:1], reps=2_000)
    assert 0 <= lo1 <= p1 <= hi1 <= 1


@pytest.mark.parametrize("bad,match", [
    (np.zeros((0, 3)), r"shape \(n_runs, n_tasks\)"),
    ([[1.0, np.inf]], "finite"),
])
def test_bad_scores_are_refused(bad, match):
    with pytest.raises(ValueError, match=match):
        stats.iqm(bad)


def test_bad_settings_are_refused():
    with pytest.raises(ValueError, match="statistic must be one of"):
        stats.stratified_bootstrap_ci([[1.0]], "mode")
    with pytest.raises(ValueError, match="reps must be an integer >= 100"):
        stats.stratified_bootstrap_ci([[1.0]], reps=10)
    with pytest.raises(ValueError, match=r"confidence must be in \(0, 1\)"):
        stats.poi_ci([[1.0]], [[2.0]], confidence=95)
    with pytest.raises(ValueError, match="same tasks"):
        stats.probability_of_improvement([[1.0, 2.0]], [[1.0]])
