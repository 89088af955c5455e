"""The library tuners (cma-es, optuna-tpe, nevergrad, niapy-cuckoo): the built-ins' contract.

Budget exactness, seeding, log scales, executors and checkpoint replay are the same promises the
built-in tuners keep (tests/test_tuners.py); each test is skipped when its library is missing.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from _helpers import same_run

import tuners
from tuners.library import LIBRARY
from tuners.testfunctions import rastrigin, sphere

D = 6
BOX = np.tile([-3.0, 7.0], (D, 1))
SETTINGS = {"cma-es": {}, "optuna-tpe": {"batch_size": 8}, "nevergrad": {"batch_size": 8},
            "niapy-cuckoo": {"n_nests": 8}}
NAMES = sorted(LIBRARY)


def lib(name):
    pytest.importorskip(LIBRARY[name][1])
    return tuners.get(name)(**SETTINGS[name])


def same(a, b) -> bool:
    """`same_run` over the history's points and values only."""
    return same_run(a, b, history=("x", "fun"))


@pytest.mark.parametrize("name", NAMES)
def test_budget_seed_and_progress(name):
    t = lib(name)
    assert name in tuners.available()
    budget = 203  # not a multiple of any batch: the last batch is cut exactly
    a = t.minimize(rastrigin, BOX, budget=budget, seed=5)
    b = tuners.get(name)(**SETTINGS[name]).minimize(rastrigin, BOX, budget=budget, seed=5)
    c = tuners.get(name)(**SETTINGS[name]).minimize(rastrigin, BOX, budget=budget, seed=6)
    assert a.nfev == budget == len(a.history)
    assert same(a, b) and not np.array_equal(a.history.x, c.history.x)
    assert np.all(a.history.x >= BOX[:, 0]) and np.all(a.history.x <= BOX[:, 1])
    s = tuners.get(name)(**SETTINGS[name]).minimize(sphere, BOX, budget=budget, seed=5)
    assert s.fun < 0.5 * s.history.fun[:8].min()  # it optimises, not just samples


@pytest.mark.parametrize("name", NAMES)
def test_log_scale_and_executor_give_the_same_run(name):
    lib(name)
    box = np.tile([1e-4, 300.0], (D, 1))
    ref = tuners.get(name)(**SETTINGS[name]).minimize(sphere, box, budget=80, seed=2,
                                                      scale="log")
    with ThreadPoolExecutor(2) as ex:
        par = tuners.get(name)(**SETTINGS[name]).minimize(sphere, box, budget=80, seed=2,
                                                          scale="log", executor=ex)
    assert same(ref, par)
    # log scale: the points are spread over decades, not crowded at the top of the box
    assert np.median(np.log10(ref.history.x)) < 1.5


@pytest.mark.parametrize("name", NAMES)
def test_stopped_and_resumed_run_equals_uninterrupted_run(name, tmp_path):
    lib(name)
    budget = 120

    def make():
        return tuners.get(name)(**SETTINGS[name])

    full = make().minimize(rastrigin, BOX, budget=budget, seed=3)
    part = make().minimize(rastrigin, BOX, budget=budget, seed=3, checkpoint=tmp_path,
                           callback=lambda p: p.n_evals >= budget // 2)
    assert part.message == "stopped by the callback" and part.nfev < budget
    resumed = make().minimize(rastrigin, BOX, budget=budget, seed=3, checkpoint=tmp_path,
                              resume=True)
    assert same(full, resumed)


def test_missing_library_names_the_extra(monkeypatch):
    import tuners.library as library

    def no_module(name, *a, **k):
        raise ImportError(f"No module named {name!r}")

    monkeypatch.setattr(library.importlib, "import_module", no_module)
    with pytest.raises(ValueError, match=r"needs the 'cma' package.*\[tuners\]"):
        tuners.get("cma-es")
    with pytest.raises(ValueError, match="popsize"):
        monkeypatch.undo()
        pytest.importorskip("cma")
        tuners.get("cma-es")(popsize=1)


def test_niapy_cuckoo_early_stopping_is_exact():
    pytest.importorskip("niapy")
    from conftest import short_scenario

    from fohflc_gym.objective import ControllerObjective

    f = ControllerObjective("fohflc", short_scenario(0.2), "sampled", 1e-3)
    runs = [tuners.get("niapy-cuckoo")(n_nests=4).minimize(f, f.bounds, budget=28, seed=2,
                                                           scale=f.scale, early_stop=es)
            for es in (False, True)]
    full, es = runs
    assert not full.history.is_bound.any() and es.history.is_bound.any()
    assert np.array_equal(full.history.x, es.history.x)
    assert full.fun == es.fun and np.array_equal(full.x, es.x)
    ok = ~es.history.is_bound
    assert np.array_equal(full.history.fun[ok], es.history.fun[ok])
