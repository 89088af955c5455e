"""A (1+lambda) evolution strategy with the 1/5 success rule, as a fohflc-gym tuner plugin."""

from __future__ import annotations

import numpy as np

from tuners import Problem, Tuner


class OnePlusLambdaES(Tuner):
    """Keep one parent; each batch tries ``n_offspring`` Gaussian mutations of it.

    :param n_offspring: mutations per batch (the batch size)
    :param sigma0: initial mutation step, as a fraction of the unit cube
    """

    name = "example-es"

    def __init__(self, n_offspring: int = 10, sigma0: float = 0.2) -> None:
        if not (isinstance(n_offspring, int) and n_offspring >= 1):
            raise ValueError(f"n_offspring must be an integer >= 1, got {n_offspring!r}")
        if not 0 < sigma0 <= 1:
            raise ValueError(f"sigma0 must be in (0, 1], got {sigma0!r}")
        self.n_offspring = n_offspring
        self.sigma0 = sigma0

    def min_budget(self, dim: int) -> int:
        return 1  # the first batch is the parent alone

    def search(self, problem: Problem) -> None:
        rng = problem.rng  # the only source of randomness: runs repeat and resume exactly
        parent = rng.random((1, problem.dim))
        f_parent = problem.evaluate(parent)[0]
        sigma = self.sigma0
        while problem.remaining > 0:
            k = min(self.n_offspring, problem.remaining)
            kids = np.clip(parent + sigma * rng.standard_normal((k, problem.dim)), 0.0, 1.0)
            f_kids = problem.evaluate(kids)
            best = int(np.argmin(f_kids))
            success = f_kids[best] < f_parent
            if success:
                parent, f_parent = kids[best:best + 1], f_kids[best]
            # 1/5 success rule: widen after a success, narrow slowly after a failure
            sigma = float(np.clip(sigma * (1.5 if success else 1.5 ** -0.25), 1e-6, 1.0))
            problem.state.update(parent=parent, sigma=np.array(sigma))
