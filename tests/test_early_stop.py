"""Exact early stopping: tuning with bounds gives the same decisions and result as without.

Short scenarios (0.3 s) and small budgets keep this fast; the identity holds for any length.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import short_scenario

import tuners
from fohflc_gym.objective import ControllerObjective
from tuners.base import History
from tuners.checkpoint import Checkpoint
from tuners.cuckoo import CuckooSearch
from tuners.testfunctions import rosenbrock

SEEDS = (0, 1, 2)
TIMINGS = {"continuous": None, "sampled": 1e-3}
CONFIGS = [("cuckoo", {"n_nests": 4, "replacement": "same"}, 28),
           ("cuckoo", {"n_nests": 4, "replacement": "random"}, 28),
           ("random", {"batch_size": 4}, 16),
           # scipy's DE: 18 members (d = 18), the initial population and two generations
           ("de", {"popsize": 1}, 54)]


def _objective(timing: str) -> ControllerObjective:
    return ControllerObjective("fohflc", short_scenario(0.3), timing, TIMINGS[timing])


def _run(name, kw, budget, seed, f, **extra):
    tuner = tuners.get(name)(**kw)
    return tuner.minimize(f, f.bounds, budget=budget, seed=seed, scale=f.scale, **extra)


@pytest.fixture
def record_decisions(monkeypatch):
    """Log the nests and fitness after every cuckoo replacement step."""
    log: list = []
    orig = CuckooSearch._keep_better

    def spy(nests, fit, new, f_new, target):
        orig(nests, fit, new, f_new, target)
        log.append((nests.copy(), fit.copy(), np.asarray(target).copy()))

    monkeypatch.setattr(CuckooSearch, "_keep_better", staticmethod(spy))
    return log


def _same_decisions(a: list, b: list) -> bool:
    return len(a) == len(b) and all(
        np.array_equal(x[0], y[0]) and np.array_equal(x[1], y[1]) and np.array_equal(x[2], y[2])
        for x, y in zip(a, b, strict=True))


@pytest.mark.parametrize("timing", list(TIMINGS))
@pytest.mark.parametrize("name,kw,budget", CONFIGS,
                         ids=["cuckoo-same", "cuckoo-random", "random", "de"])
def test_early_stopping_is_exact(tmp_path, record_decisions, timing, name, kw, budget):
    f = _objective(timing)
    saved = 0
    for seed in SEEDS:
        record_decisions.clear()
        full = _run(name, kw, budget, seed, f, early_stop=False)
        dec_full = list(record_decisions)
        record_decisions.clear()
        ck = tmp_path / f"{seed}-full"
        es = _run(name, kw, budget, seed, f, checkpoint=ck)
        dec_es = list(record_decisions)
        hf, he = full.history, es.history
        assert not hf.is_bound.any()
        assert _same_decisions(dec_full, dec_es)
        assert np.array_equal(hf.x, he.x) and np.array_equal(hf.batch, he.batch)
        assert np.array_equal(full.x, es.x) and full.fun == es.fun
        ok = ~he.is_bound
        assert np.array_equal(hf.fun[ok], he.fun[ok])
        # a bound exceeds the value it was compared with and never exceeds the true value
        bound = Checkpoint(ck).load()[1]["bound"]
        assert np.all(he.fun[he.is_bound] > bound[he.is_bound])
        assert np.all(he.fun[he.is_bound] <= hf.fun[he.is_bound])
        assert np.all(bound[~np.isfinite(bound)] == np.inf)
        # the best is never a bound
        best = int(np.argmin(he.true_fun()))
        assert not he.is_bound[best] and he.fun[best] == es.fun
        assert np.array_equal(hf.best_so_far(), he.best_so_far())
        assert es.to_dict()["early_stop"] is True and full.to_dict()["early_stop"] is False
        saved += int(he.is_bound.sum())
        # interrupted by the callback after two batches (StopTuning inside), then resumed
        ck2 = tmp_path / f"{seed}-stopped"
        part = _run(name, kw, budget, seed, f, checkpoint=ck2,
                    callback=lambda p: p.n_batches >= 2)
        assert part.nfev < budget
        record_decisions.clear()
        res = _run(name, kw, budget, seed, f, checkpoint=ck2, resume=True)
        assert np.array_equal(res.history.x, he.x) and np.array_equal(res.history.fun, he.fun)
        assert np.array_equal(res.history.is_bound, he.is_bound)
        assert np.array_equal(res.x, es.x) and res.fun == es.fun
        if name == "cuckoo":
            # the replayed decisions are the same too
            assert _same_decisions(record_decisions, dec_es)
    assert saved > 0, "early stopping never stopped a run: no RK4 work saved"


def test_a_budget_split_resumes_to_the_same_bounds(tmp_path):
    f = _objective("continuous")
    name, kw, _ = CONFIGS[0]
    whole = _run(name, kw, 28, 0, f)
    ck = tmp_path / "ck"
    # the first session is killed after 3 batches (a budget split is a run cut short)
    with pytest.raises(RuntimeError):
        _run(name, kw, 28, 0, f, checkpoint=ck,
             callback=lambda p: (_ for _ in ()).throw(RuntimeError("killed"))
             if p.n_batches == 3 else None)
    res = _run(name, kw, 28, 0, f, checkpoint=ck, resume=True)
    assert np.array_equal(res.history.fun, whole.history.fun)
    assert np.array_equal(res.history.is_bound, whole.history.is_bound)
    assert np.array_equal(res.x, whole.x) and res.fun == whole.fun
    # resuming with early stopping switched off is another run: refused
    with pytest.raises(ValueError, match="early_stop"):
        _run(name, kw, 28, 0, f, checkpoint=ck, resume=True, early_stop=False)


def test_history_file_keeps_is_bound(tmp_path):
    f = _objective("sampled")
    res = _run("random", {"batch_size": 4}, 12, 0, f)
    res.history.save(tmp_path / "h.npz")
    h = History.load(tmp_path / "h.npz")
    assert np.array_equal(h.is_bound, res.history.is_bound)
    assert np.array_equal(h.fun, res.history.fun)


def test_generic_objectives_never_see_bounds():
    seen = []

    def f(X):  # a plain function: no bound= keyword, no supports_bound
        seen.append(len(X))
        return rosenbrock(X)

    bounds = np.tile([-2.0, 2.0], (3, 1))
    a = tuners.get("cuckoo")(n_nests=5).minimize(f, bounds, budget=35, seed=3)
    b = tuners.get("cuckoo")(n_nests=5).minimize(f, bounds, budget=35, seed=3, early_stop=False)
    assert np.array_equal(a.history.fun, b.history.fun) and a.fun == b.fun
    assert not a.history.is_bound.any() and sum(seen) == 70


@pytest.mark.parametrize("timing", list(TIMINGS))
def test_evaluate_batch_stop_above(timing):
    from fohflc_gym.evaluate import evaluate_batch
    from tuners.space import Space

    sc = short_scenario(0.3)
    f = _objective(timing)
    X = Space(f.bounds, f.scale).from_unit(np.random.default_rng(7).random((6, 18)))
    full = evaluate_batch("fohflc", X, sc, timing, TIMINGS[timing])
    b = np.full(6, np.median(full.cof))
    b[0] = np.inf
    b[1] = 2e4  # at or above the divergence penalty: ignored (a later divergence could score less)
    es = evaluate_batch("fohflc", X, sc, timing, TIMINGS[timing], stop_above=b)
    s = es.stopped_early
    assert not full.stopped_early.any() and not s[:2].any() and s.any()
    assert np.array_equal(es.cof[~s], full.cof[~s]) and np.array_equal(es.iae[~s], full.iae[~s])
    assert np.all(es.cof[s] > b[s]) and np.all(es.cof[s] <= full.cof[s])
    assert np.all(es.t_end[s] < sc.duration)
    with pytest.raises(ValueError, match="stop_above"):
        evaluate_batch("fohflc", X, sc, timing, TIMINGS[timing], stop_above=b[:3])
