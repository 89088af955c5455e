"""BIPOP-CMA-ES (Hansen's ``cma`` package, ``cma.fmin2(..., bipop=True)``): a reference optimiser.

Not registered as a tuner (`tuners.available` does not list it): it is the long, restarted run
that sets a benchmark's reference value (`tuners.benchmarking`), not one of the compared tuners.
"""

from __future__ import annotations

import math

import numpy as np

from tuners import _checks
from tuners.base import BudgetExhausted, Problem, Tuner
from tuners.library import need


class BIPOPCMAES(Tuner):
    """CMA-ES with cma's own BIPOP restarts (Hansen 2009), on the unit cube.

    ``cma.fmin2`` runs the restarts: alternately large populations doubling each time (IPOP,
    ``incpopsize = 2``) and small, short runs with a random smaller step size, each from a new
    uniform random start drawn from the run's generator, until ``restarts`` large restarts are
    done or the budget is spent. cma's own termination criteria (its defaults) end each run.
    cma's generator is seeded from the run's, so a run replays from its checkpoint.

    Parameters
    ----------
    sigma0 : float
        Initial step size of every restart, in (0, 1] (a fraction of the cube's side).
    restarts : int
        Large (IPOP) restarts cma may make, >= 0.
    """

    name = "cma-bipop"
    budget_free = True

    def __init__(self, sigma0: float = 0.3, restarts: int = 9) -> None:
        self.sigma0 = _checks.real("sigma0", sigma0, 0.0, 1.0, low_open=True)
        self.restarts = _checks.integer("restarts", restarts, 0)

    def min_budget(self, dim: int) -> int:
        """Return the smallest budget accepted: cma's default first population.

        Parameters
        ----------
        dim : int
            Dimension of the search space.

        Returns
        -------
        int
            ``4 + floor(3 ln dim)`` evaluations.
        """
        return 4 + int(math.floor(3 * math.log(dim)))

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

        Raises
        ------
        tuners.base.BudgetExhausted
            When the budget runs out inside a generation (ends the run; caught by `minimize`).
        """
        cma = need("cma", self.name)
        seed = int(problem.rng.integers(1, 2**31 - 1))

        def batch(X):
            if problem.remaining <= 0:
                raise BudgetExhausted(f"budget of {problem.budget} evaluations used")
            U = np.clip(np.asarray(X, dtype=np.float64), 0.0, 1.0)
            k = min(len(U), problem.remaining)
            y = problem.evaluate(U[:k])
            if k < len(U):
                raise BudgetExhausted(f"budget of {problem.budget} evaluations used")
            return [float(v) if np.isfinite(v) else 1e300 for v in y]

        _, es = cma.fmin2(None, lambda: problem.rng.random(problem.dim), self.sigma0,
                          {"bounds": [0.0, 1.0], "seed": seed, "verbose": -9, "verb_log": 0,
                           "verb_disp": 0, "maxfevals": problem.budget},
                          restarts=self.restarts, bipop=True, parallel_objective=batch)
        return f"cma ended after {problem.n_evals} evaluations ({es.stop()})"
