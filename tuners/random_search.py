"""Uniform random search in the (scaled) box: the baseline every tuner has to beat."""

from __future__ import annotations

import numpy as np

from tuners import _checks
from tuners.base import Problem, Tuner


class RandomSearch(Tuner):
    """Points drawn independently and uniformly in the unit cube of the search space.

    Uniform in the cube is log-uniform along a ``"log"`` dimension.

    Early stopping: a point matters only if it beats the best value so far, so each batch passes
    the best at its start as every point's bound (``inf`` for the first batch).

    Parameters
    ----------
    batch_size : int
        Points per batch (how often callbacks and checkpoints happen, and how many
        evaluations run in parallel); the last batch is cut to the budget.
    """

    name = "random"
    budget_free = True

    def __init__(self, batch_size: int = 25) -> None:
        self.batch_size = _checks.integer("batch_size", batch_size, 1)

    def search(self, problem: Problem) -> None:
        """Search ``problem`` until the budget is spent (`tuners.Tuner.search`).

        Parameters
        ----------
        problem : tuners.base.Problem
            The problem to search.
        """
        while problem.remaining > 0:
            k = min(self.batch_size, problem.remaining)
            U = problem.rng.random((k, problem.dim))
            problem.evaluate(U, bound=np.full(k, problem.best_fun))
