"""The (mu + lambda) evolution strategy ``es``: progress, determinism, exact early stopping,
resume and budget extension, settings validation."""

from __future__ import annotations

import numpy as np
import pytest
from _helpers import same_run as same
from conftest import short_scenario

import tuners
from fohflc_gym.objective import ControllerObjective
from tuners.checkpoint import Checkpoint
from tuners.es import EvolutionStrategy, reflect
from tuners.testfunctions import FUNCTIONS, rastrigin, sphere

D = 18
BOX = np.tile([-3.0, 7.0], (D, 1))


class BoundedSphere:
    """Sphere that, given bounds, stops a point above its bound halfway to its true value."""

    supports_bound = True

    def __init__(self):
        self.bounds_seen = []

    def __call__(self, X, bound=None):
        y = sphere(X)
        if bound is None:
            return y
        self.bounds_seen.append(np.asarray(bound).copy())
        stop = y > bound
        return np.where(stop, (y + bound) / 2, y), stop

    def describe(self):
        return {"objective": "bounded-sphere"}


def test_registered_budget_free_and_defaults():
    assert "es" in tuners.available()
    t = tuners.get("es")()
    assert isinstance(t, EvolutionStrategy) and type(t).budget_free
    s = t.settings()
    assert (s["mu"], s["lam"], s["sigma0"], s["boundary"]) == (5, 20, 0.3, "reflect")
    assert t.min_budget(3) == 5 and t.default_budget(3) == 5 + 20 * 250


@pytest.mark.parametrize("fname", ["sphere", "rosenbrock", "rastrigin"])
def test_improves_and_respects_bounds_and_budget(fname):
    f = FUNCTIONS[fname]
    res = tuners.get("es")().minimize(f, BOX, budget=1505, seed=0)
    h = res.history
    assert res.nfev == len(h) == 1505
    assert np.all(h.x >= BOX[:, 0]) and np.all(h.x <= BOX[:, 1])
    first = h.fun[h.batch == 0]
    assert len(first) == 5
    assert res.fun <= 0.6 * first.min()
    # batches: mu, then lam each
    assert np.array_equal(np.bincount(h.batch)[1:], np.full(75, 20)) and h.batch.max() == 75


def test_same_seed_same_result_other_seed_other_result():
    a = tuners.get("es")().minimize(rastrigin, BOX, budget=300, seed=4)
    b = tuners.get("es")().minimize(rastrigin, BOX, budget=300, seed=4)
    c = tuners.get("es")().minimize(rastrigin, BOX, budget=300, seed=5)
    assert same(a, b) and not np.array_equal(a.history.x, c.history.x)


def test_step_size_follows_the_one_fifth_rule():
    t = EvolutionStrategy(mu=2, lam=5, step_factor=0.5)
    pop = np.zeros((2, 1))
    fit = np.array([1.0, 2.0])
    kids = np.ones((5, 1))
    parent = np.array([0, 0, 1, 1, 1])
    # successes (strictly better than their own parent): 0.5 < 1 and 1.5 < 2 -> 2/5 > 1/5
    _, f, s = t.step(pop, fit, kids, np.array([0.5, 1.0, 1.5, 3.0, 2.0]), parent, 0.2)
    assert s == 0.4 and np.array_equal(f, [0.5, 1.0])  # the tie 1.0 keeps the parent
    # one success (1/5): unchanged; none: shrunk, clamped to sigma_min and to 1
    assert t.step(pop, fit, kids, np.array([0.5, 9, 9, 9, 9.0]), parent, 0.2)[2] == 0.2
    assert t.step(pop, fit, kids, np.full(5, 9.0), parent, 0.2)[2] == 0.1
    assert t.step(pop, fit, kids, np.full(5, 9.0), parent, 1e-8)[2] == 1e-8
    assert t.step(pop, fit, kids, np.zeros(5), parent, 0.9)[2] == 1.0


def test_reflection_and_clipping_stay_in_the_cube():
    U = np.array([[-0.25, 1.25, 0.5, 2.5, -1.75, 1.0, 0.0]])
    assert np.allclose(reflect(U), [[0.25, 0.75, 0.5, 0.5, 0.25, 1.0, 0.0]])
    res = EvolutionStrategy(sigma0=1.0, boundary="clip").minimize(sphere, BOX, budget=105,
                                                                   seed=0)
    assert np.any(res.history.x == BOX[:, 0]) or np.any(res.history.x == BOX[:, 1])


def test_early_stopping_is_exact_on_a_bounded_objective():
    f = BoundedSphere()
    full = EvolutionStrategy().minimize(f, BOX, budget=405, seed=1, early_stop=False)
    assert not f.bounds_seen and not full.history.is_bound.any()
    es = EvolutionStrategy().minimize(f, BOX, budget=405, seed=1)
    he, hf = es.history, full.history
    assert he.is_bound.sum() > 100  # most children lose to the worst parent
    assert np.array_equal(he.x, hf.x) and np.array_equal(he.batch, hf.batch)
    assert es.fun == full.fun and np.array_equal(es.x, full.x)
    ok = ~he.is_bound
    assert np.array_equal(he.fun[ok], hf.fun[ok])
    assert np.all(he.fun[he.is_bound] < hf.fun[he.is_bound])
    assert np.array_equal(he.best_so_far(), hf.best_so_far())
    # each generation's bound is the worst of the mu parents, i.e. the 5th best value kept
    assert all(np.all(b == b[0]) for b in f.bounds_seen)


def test_early_stopping_is_exact_on_the_controller_objective(tmp_path):
    f = ControllerObjective("fohflc", short_scenario(0.2), "continuous", None)
    kw = {"mu": 3, "lam": 4}
    full = EvolutionStrategy(**kw).minimize(f, f.bounds, budget=19, seed=0, scale=f.scale,
                                            early_stop=False)
    ck = tmp_path / "ck"
    es = EvolutionStrategy(**kw).minimize(f, f.bounds, budget=19, seed=0, scale=f.scale,
                                          checkpoint=ck)
    assert np.array_equal(full.history.x, es.history.x) and full.fun == es.fun
    ok = ~es.history.is_bound
    assert np.array_equal(full.history.fun[ok], es.history.fun[ok])
    bound = Checkpoint(ck).load()[1]["bound"]
    assert np.all(es.history.fun[es.history.is_bound] > bound[es.history.is_bound])


@pytest.mark.parametrize("early", [True, False])
def test_stopped_and_resumed_run_equals_uninterrupted_run(tmp_path, early):
    f = BoundedSphere()
    full = EvolutionStrategy().minimize(f, BOX, budget=605, seed=3, early_stop=early)
    ck = tmp_path / "ck"
    part = EvolutionStrategy().minimize(f, BOX, budget=605, seed=3, checkpoint=ck,
                                        early_stop=early, callback=lambda p: p.n_evals >= 300)
    assert part.message == "stopped by the callback" and part.nfev < 605
    seen = []
    resumed = EvolutionStrategy().minimize(f, BOX, budget=605, seed=3, checkpoint=ck,
                                           resume=True, early_stop=early,
                                           callback=lambda p: seen.append(p.replayed))
    assert same(full, resumed) and any(seen) and not all(seen)
    again = EvolutionStrategy().minimize(f, BOX, budget=605, seed=3, checkpoint=ck, resume=True,
                                         early_stop=early)
    assert same(full, again)


@pytest.mark.parametrize("old", [47, 45])  # inside a generation, on a boundary
def test_extended_run_equals_a_run_with_the_larger_budget(tmp_path, old):
    fresh = EvolutionStrategy().minimize(rastrigin, BOX, budget=105, seed=2)
    ck = tmp_path / "ck"
    short = EvolutionStrategy().minimize(rastrigin, BOX, budget=old, seed=2, checkpoint=ck)
    assert short.nfev == old
    longer = EvolutionStrategy().minimize(rastrigin, BOX, budget=105, seed=2, checkpoint=ck,
                                          resume=True)
    assert same(longer, fresh)


@pytest.mark.parametrize("kw, match", [
    ({"mu": 0}, "mu must be an integer >= 1"),
    ({"lam": 1.5}, "lam must be an integer"),
    ({"sigma0": 0.0}, "sigma0 must be a number in"),
    ({"sigma0": 1.5}, "sigma0 must be a number in"),
    ({"step_factor": 1.0}, "step_factor must be a number in"),
    ({"sigma_min": 0.5}, "sigma_min must be a number in"),
    ({"boundary": "wrap"}, "boundary must be one of"),
])
def test_bad_settings_name_the_parameter(kw, match):
    with pytest.raises(ValueError, match=match):
        EvolutionStrategy(**kw)


def test_budget_below_the_first_batch_is_refused():
    with pytest.raises(ValueError, match="smaller than one batch"):
        EvolutionStrategy().minimize(sphere, BOX, budget=4, seed=0)
