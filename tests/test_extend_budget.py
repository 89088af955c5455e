"""Resuming a finished run with a larger budget gives the run started with that budget.

For every tuner whose points do not depend on its budget (``Tuner.budget_free``): the extended
run's history, ``x`` and ``fun`` equal a fresh run's bit for bit, whether the old budget ended
inside a batch (the cut batch is completed) or on a batch boundary. Tuners told their budget and
budgets that shrink are refused before any evaluation.
"""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest
from _helpers import same_run
from conftest import short_scenario

import tuners
from fohflc_gym.objective import ControllerObjective
from tuners.library import LIBRARY
from tuners.testfunctions import rastrigin

D = 5
BOX = np.tile([-3.0, 7.0], (D, 1))
CASES = {  # name: (settings, budgets (the first inside a batch, the second on a boundary))
    "cuckoo": ({"n_nests": 6}, (23, 30)),
    "cuckoo-random": ({"n_nests": 6, "replacement": "random"}, (23, 30)),
    "random": ({"batch_size": 7}, (17, 21)),
    "de": ({"popsize": 2}, (23, 30)),
    "cma-es": ({"popsize": 6}, (23, 30)),
    "optuna-tpe": ({"batch_size": 6, "n_startup_trials": 4}, (23, 30)),
    "niapy-cuckoo": ({"n_nests": 6}, (23, 30)),
}
LARGER = 61


def _tuner(case: str):
    name = case.split("-random")[0]
    if name in LIBRARY and importlib.util.find_spec(LIBRARY[name][1]) is None:
        pytest.skip(f"{LIBRARY[name][1]} is not installed")
    return tuners.get(name)(**CASES[case][0])


@pytest.mark.parametrize("case", list(CASES))
def test_extended_run_equals_a_run_with_the_larger_budget(tmp_path, case):
    fresh = _tuner(case).minimize(rastrigin, BOX, budget=LARGER, seed=3)
    for old in CASES[case][1]:
        ck = tmp_path / f"b{old}"
        short = _tuner(case).minimize(rastrigin, BOX, budget=old, seed=3, checkpoint=ck)
        assert short.nfev == old
        calls = []

        def f(X, calls=calls):
            calls.append(len(X))
            return rastrigin(X)

        f.__qualname__ = rastrigin.__qualname__  # the same objective description as the run's
        f.__module__ = rastrigin.__module__
        longer = _tuner(case).minimize(f, BOX, budget=LARGER, seed=3, checkpoint=ck, resume=True)
        assert same_run(longer, fresh), (case, old)
        # only the new evaluations ran (plus the re-check of a replayed best point)
        assert sum(calls) in (LARGER - old, LARGER - old + 1)
        # and the extended checkpoint resumes as a finished run of the larger budget
        again = _tuner(case).minimize(rastrigin, BOX, budget=LARGER, seed=3, checkpoint=ck,
                                      resume=True)
        assert same_run(again, fresh)


@pytest.mark.parametrize("name,kw", [("cuckoo", {"n_nests": 4}), ("random", {"batch_size": 4})])
def test_extension_with_early_stopping(tmp_path, name, kw):
    f = ControllerObjective("fohflc", short_scenario(0.2), "sampled", 1e-3)
    run = lambda b, **k: tuners.get(name)(**kw).minimize(  # noqa: E731
        f, f.bounds, budget=b, seed=1, scale=f.scale, **k)
    fresh = run(22)
    run(14, checkpoint=tmp_path / "c")
    longer = run(22, checkpoint=tmp_path / "c", resume=True)
    assert same_run(longer, fresh) and fresh.history.is_bound.any()


def test_refusals(tmp_path):
    ck = tmp_path / "c"
    tuners.get("cuckoo")(n_nests=6).minimize(rastrigin, BOX, budget=30, seed=3, checkpoint=ck)
    with pytest.raises(ValueError, match="only extend it to a larger budget, not 24"):
        tuners.get("cuckoo")(n_nests=6).minimize(rastrigin, BOX, budget=24, seed=3,
                                                 checkpoint=ck, resume=True)
    with pytest.raises(ValueError, match="seed"):
        tuners.get("cuckoo")(n_nests=6).minimize(rastrigin, BOX, budget=40, seed=4,
                                                 checkpoint=ck, resume=True)

    class Planned(tuners.get("random")):  # a tuner that is told its budget
        name = "planned"
        budget_free = False

    ck2 = tmp_path / "p"
    Planned(batch_size=5).minimize(rastrigin, BOX, budget=10, seed=0, checkpoint=ck2)
    with pytest.raises(ValueError, match="plans its search from its budget"):
        Planned(batch_size=5).minimize(rastrigin, BOX, budget=20, seed=0, checkpoint=ck2,
                                       resume=True)

    ck3 = tmp_path / "u"

    def crash(p):
        if p.n_batches == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        tuners.get("random")(batch_size=5).minimize(rastrigin, BOX, budget=20, seed=0,
                                                    checkpoint=ck3, callback=crash)
    with pytest.raises(ValueError, match="unfinished run with budget 20"):
        tuners.get("random")(batch_size=5).minimize(rastrigin, BOX, budget=30, seed=0,
                                                    checkpoint=ck3, resume=True)


def test_flags():
    flags = {n: tuners.get(n).budget_free for n in tuners.available()}
    assert flags["cuckoo"] and flags["random"] and flags["de"]
    assert not flags["rl"]
    if "nevergrad" in flags:  # told its budget at construction
        assert not flags["nevergrad"]
