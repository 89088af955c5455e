"""NiaPy's cuckoo search, an independent implementation to cross-check the project's own."""

from __future__ import annotations

from collections import deque

import numpy as np

from tuners import _checks
from tuners.base import Problem, Tuner
from tuners.library import need


class _Bridge:
    """Feeds NiaPy's one-point-at-a-time ``task.eval`` from batches evaluated beforehand.

    NiaPy's cuckoo search makes a whole population of candidates and then evaluates it row by
    row. The hooks below hand each population to `Problem.evaluate` as one batch (so
    executors and the engine's parallel batch work), queue the values, and serve them to
    NiaPy's evaluations in order, checking that each is asked for the very point that was
    evaluated.
    """

    def __init__(self, problem: Problem) -> None:
        self.problem = problem
        self.queue: deque[tuple[np.ndarray, float]] = deque()

    def prefetch(self, U: np.ndarray, bound: np.ndarray | None = None) -> None:
        # NiaPy's task answers +inf without evaluating once its max_evals (= the budget) is
        # reached, so only the first `remaining` rows are ever asked for.
        k = min(len(U), self.problem.remaining)
        if k == 0:
            return
        y = self.problem.evaluate(np.clip(U[:k], 0.0, 1.0),
                                  bound=None if bound is None else bound[:k])
        self.queue.extend((U[i].copy(), float(y[i])) for i in range(k))

    def value(self, x: np.ndarray) -> float:
        if not self.queue:
            raise RuntimeError("NiaPy evaluated a point outside the batches it generated; this "
                               "NiaPy version's cuckoo search differs from the one bridged here")
        u, y = self.queue.popleft()
        if not np.array_equal(u, x):
            raise RuntimeError("NiaPy evaluated another point than the one batched for it; this "
                               "NiaPy version's cuckoo search differs from the one bridged here")
        return y


def _algorithm(niapy_cs, bridge: _Bridge, n_nests: int, pa: float, seed: int):
    """NiaPy's ``CuckooSearch`` with a hook after each population is made; its logic untouched."""

    class Batched(niapy_cs.CuckooSearch):
        def run_iteration(self, task, population, population_fitness, best_x, best_fitness,
                          **params):
            # NiaPy updates this array in place, so the discovery phase sees the new values
            self._fitness = population_fitness
            return super().run_iteration(task, population, population_fitness, best_x,
                                         best_fitness, **params)

        def get_cuckoos(self, population, best_x, task):
            new = super().get_cuckoos(population, best_x, task)
            # NiaPy keeps a cuckoo if strictly better than the nest at its index: that is its
            # bound (a stopped run's value exceeds it, so the decision is the same)
            bridge.prefetch(new, self._fitness.copy())
            return new

        def empty_nests(self, population, task):
            new = super().empty_nests(population, task)
            bridge.prefetch(new, self._fitness.copy())
            return new

    def init(task, population_size, rng, **_kwargs):
        # NiaPy's default_numpy_init, with the population evaluated as one batch
        pop = rng.uniform(task.lower, task.upper, (population_size, task.dimension))
        bridge.prefetch(pop)
        return pop, np.apply_along_axis(task.eval, 1, pop)

    return Batched(population_size=n_nests, pa=pa, seed=seed, initialization_function=init)


class NiapyCuckoo(Tuner):
    """Cuckoo search of NiaPy (``niapy.algorithms.basic.CuckooSearch``), run on the unit cube.

    The algorithm is NiaPy's own code; only the evaluations are batched (`_Bridge`). It
    differs from `tuners.cuckoo.CuckooSearch` in NiaPy's choices: a candidate replaces
    its nest only if strictly better (``<``, ours ``<=``), the Lévy step (alpha 0.01, beta 1.5)
    is fixed, and NiaPy draws from its own generator, seeded from the run's. One iteration is
    two batches of ``n_nests`` evaluations, as in ours, so the paper's 25 nests x 100 iterations
    is again 5,025 evaluations. Reproducible on one machine (NiaPy's ``abs(v) ** (1 / beta)``
    is numpy's vectorised power), not bit for bit across CPUs.

    Parameters
    ----------
    n_nests : int
        Nests (population size; one batch).
    pa : float
        Discovery probability in [0, 1] (a coordinate moves where a uniform draw exceeds it).
    """

    name = "niapy-cuckoo"
    budget_free = True

    def __init__(self, n_nests: int = 25, pa: float = 0.25) -> None:
        self.n_nests = _checks.integer("n_nests", n_nests, 2)
        self.pa = _checks.real("pa", pa, 0.0, 1.0)

    def min_budget(self, dim: int) -> int:
        """Return the smallest budget accepted: the first batch (`tuners.Tuner.min_budget`).

        Parameters
        ----------
        dim : int
            Dimension of the search space.

        Returns
        -------
        int
            Evaluations.
        """
        return self.n_nests

    def search(self, problem: Problem) -> str | None:
        """Search ``problem`` until the budget is spent (`tuners.Tuner.search`).

        Parameters
        ----------
        problem : tuners.base.Problem
            The problem to search.

        Returns
        -------
        str or None
            Why the search ended early, or None (the budget was spent).
        """
        need("niapy", self.name)
        import logging

        from niapy.algorithms.basic import cs as niapy_cs
        from niapy.problems import Problem as NiaProblem
        from niapy.task import Task

        logging.getLogger("niapy").setLevel(logging.WARNING)
        bridge = _Bridge(problem)

        class Served(NiaProblem):
            def _evaluate(self, x):
                return bridge.value(x)

        task = Task(problem=Served(dimension=problem.dim, lower=0.0, upper=1.0),
                    max_evals=problem.budget)
        algo = _algorithm(niapy_cs, bridge, self.n_nests, self.pa,
                          seed=int(problem.rng.integers(0, 2**63 - 1)))
        algo.run(task)
        if algo.exception is not None:  # outside the main thread NiaPy keeps it, not raises it
            raise algo.exception
        if bridge.queue:
            raise RuntimeError(f"NiaPy left {len(bridge.queue)} batched evaluations unused")
        return None
