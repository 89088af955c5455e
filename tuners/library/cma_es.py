"""CMA-ES (Hansen's ``cma`` package) through its ask/tell interface."""

from __future__ import annotations

import math

import numpy as np

from tuners import _checks
from tuners.base import Problem, Tuner
from tuners.library import need


class CMAES(Tuner):
    """Covariance matrix adaptation evolution strategy, ``cma.CMAEvolutionStrategy``.

    It searches the unit cube with ``bounds=[0, 1]`` (cma's own boundary handling) from a
    uniform random start drawn from the run's generator, step size ``sigma0`` (in cube units),
    one generation per batch. When cma's termination criteria fire before the budget is spent it
    restarts from a new random point with the same population (a plain restart; no IPOP
    doubling). cma's generator is seeded from the run's.

    Parameters
    ----------
    popsize : int, optional
        Offspring per generation (default: cma's ``4 + floor(3 ln d)``).
    sigma0 : float
        Initial step size, in (0, 1] (a fraction of the cube's side).
    """

    name = "cma-es"
    budget_free = True

    def __init__(self, popsize: int | None = None, sigma0: float = 0.3) -> None:
        self.popsize = None if popsize is None else _checks.integer("popsize", popsize, 2)
        self.sigma0 = _checks.real("sigma0", sigma0, 0.0, 1.0, low_open=True)

    def population(self, dim: int) -> int:
        """Return the population size in ``dim`` dimensions.

        Parameters
        ----------
        dim : int
            Dimension of the search space.

        Returns
        -------
        int
            ``popsize``, else CMA-ES's default ``4 + floor(3 ln dim)``.
        """
        return self.popsize or 4 + int(math.floor(3 * math.log(dim)))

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
        return self.population(dim)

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
        cma = need("cma", self.name)
        lam = self.population(problem.dim)
        restarts = 0
        while problem.remaining > 0:
            x0 = problem.rng.random(problem.dim)
            seed = int(problem.rng.integers(1, 2**31 - 1))
            es = cma.CMAEvolutionStrategy(
                x0.tolist(), self.sigma0,
                {"popsize": lam, "bounds": [0.0, 1.0], "seed": seed, "verbose": -9,
                 "verb_log": 0, "verb_disp": 0, "maxfevals": math.inf, "maxiter": math.inf,
                 "tolfun": 0.0, "tolfunhist": 0.0, "tolx": 1e-12})
            while problem.remaining > 0 and not es.stop():
                X = es.ask()
                U = np.clip(np.asarray(X, dtype=np.float64), 0.0, 1.0)
                k = min(lam, problem.remaining)
                y = problem.evaluate(U[:k])
                if k < lam:
                    break
                es.tell(X, [float(v) if np.isfinite(v) else 1e300 for v in y])
            restarts += 1
        return f"budget used ({restarts - 1} restarts)"
