"""tuners.benchmarking: targets a benchmarker accepts, and sentences only the pairwise tests
support."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import friedmanchisquare

from tuners import benchmarking as bm


def test_precision_grid_is_fixed_and_below_the_design():
    g = bm.precision_grid(1234.0)
    assert g[0] < 1234.0 and g[0] == pytest.approx(1000.0)  # the first grid point below
    assert g[-1] == pytest.approx(bm.HARDEST)
    np.testing.assert_allclose(np.diff(np.log10(g)), -1 / bm.PER_DECADE)
    # a design at exactly a grid point: the easiest target is the next one, strictly below
    assert bm.precision_grid(10.0)[0] < 10.0
    with pytest.raises(ValueError, match="easiest"):
        bm.precision_grid(1e-6)


def test_a_target_set_the_initial_design_reaches_is_refused():
    rng = np.random.default_rng(0)
    runs = [rng.uniform(1.0, 10.0, 100) for _ in range(15)]
    design = bm.design_median(runs, 25)
    assert design == np.median([r[:25].min() for r in runs])
    f_ref = 0.5
    ok = f_ref * (1 + bm.precision_grid(design / f_ref - 1))
    bm.check_targets(ok, design)  # all strictly below what the design's median run reaches
    # the old ladder started at the median of the first batch: reached by the design
    with pytest.raises(ValueError, match="reached by the median run of the initial design"):
        bm.check_targets(np.geomspace(np.median(np.concatenate([r[:25] for r in runs])),
                                      f_ref, 7), design)
    with pytest.raises(ValueError, match="fewer than n"):
        bm.design_median([np.ones(10)], 25)


def test_the_hardest_target_is_never_one_runs_value():
    finals = np.array([7.4198e-6, 7.5e-6, 1.1e-5, 2e-5])
    f_ref, src = bm.reference_value({f"run{i}": v for i, v in enumerate(finals)})
    assert (f_ref, src) == (7.4198e-6, "run0")
    tg = f_ref * (1 + bm.precision_grid(1e3))
    bm.check_not_a_run_value(tg, finals)
    assert tg.min() > f_ref and not np.isin(tg, finals).any()
    # a ladder ending at the best run's value (the old targets) is refused
    with pytest.raises(ValueError, match="own best value"):
        bm.check_not_a_run_value(np.geomspace(1.0, finals.min(), 7), finals)


def _synthetic():
    """Three tuners x 10 seeds: a and b interleave (a wins every seed by a hair), c is far
    behind: Friedman is significant, a-vs-b is not."""
    a = np.arange(1.0, 20.0, 2.0)
    b = a + 1.0
    c = a + 100.0
    return {"a": a, "b": b, "c": c}


def test_leads_only_when_the_pairwise_test_says_so():
    v = _synthetic()
    omnibus = friedmanchisquare(*v.values()).pvalue
    assert omnibus < 1e-3
    pairs = bm.pairwise_tests(v)
    ab = next(r for r in pairs if {r["a"], r["b"]} == {"a", "b"})
    assert ab["p_holm"] > bm.ALPHA and ab["better"] is None
    s = bm.leader_sentence(["a", "b", "c"], pairs, "the synthetic problem", omnibus)
    assert "leads" in s and s.startswith("No tuner leads")
    assert "a leads" not in s and "omnibus Friedman test is significant" in s
    assert not any(x.startswith("a beats b") for x in bm.beats_sentences(pairs, "it"))
    # a tuner the tests separate from every other does lead
    v2 = {"a": v["a"], "b": v["b"] + 100.0, "c": v["c"] + 100.0}
    s2 = bm.leader_sentence(["a", "b", "c"], bm.pairwise_tests(v2), "the problem")
    assert s2.startswith("a leads on the problem")


def test_permutation_test_counts_ties():
    same = np.array([1.0, 1.0, 2.0, 3.0])
    p, exact = bm.permutation_p(same, same.copy())
    assert exact and p == 1.0
    p, exact = bm.permutation_p(np.arange(5.0), np.arange(5.0) + 10)
    assert exact and p == pytest.approx(2 / 252)  # the exact two-sided minimum, C(10, 5)


def test_order_statistic_interval_is_as_named():
    lo, hi, cov = bm.order_statistic_ci(np.arange(1.0, 11.0))
    assert (lo, hi) == (2.0, 9.0) and cov == pytest.approx(1 - 2 * 11 / 1024)


def test_run_auc_and_hit_indices():
    bsf = np.array([5.0, 3.0, 3.0, 1.0])
    np.testing.assert_array_equal(bm.hit_indices(bsf, [6.0, 3.0, 0.5]), [1, 2, np.inf])
    assert bm.run_auc(np.array([1.0]), 4) == 1.0
    assert bm.run_auc(np.array([np.inf]), 4) == 0.0


def test_rank_distribution_sees_a_clear_winner():
    rng = np.random.default_rng(1)
    d = bm.rank_distribution({"x": rng.normal(10, 1, 15), "y": rng.normal(0, 1, 15)}, 200)
    assert d["x"]["rank"] == 1 and d["x"]["p_first"] == 1.0 and d["y"]["low"] == 2


def test_bipop_reference_optimiser_reproduces():
    from tuners.library.cma_bipop import BIPOPCMAES

    def f(X):
        return np.sum((np.asarray(X) - 0.3) ** 2, axis=1)

    r1 = BIPOPCMAES().minimize(f, [[0, 1]] * 4, budget=600, seed=3)
    r2 = BIPOPCMAES().minimize(f, [[0, 1]] * 4, budget=600, seed=3)
    assert r1.nfev == 600 and r1.fun == r2.fun and r1.fun < 1e-8
    assert "cma-bipop" not in __import__("tuners").available()
