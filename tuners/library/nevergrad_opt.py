"""Nevergrad's optimisers through ask/tell (TwoPointsDE by default)."""

from __future__ import annotations

import numpy as np

from tuners import _checks
from tuners.base import Problem, Tuner
from tuners.library import need


class Nevergrad(Tuner):
    """A nevergrad optimiser on ``ng.p.Array`` bounded to the unit cube.

    The optimiser is told the whole budget and ``num_workers = batch_size``; the
    parametrization's random state is seeded from the run's generator.

    The default is TwoPointsDE, not NGOpt, nevergrad's algorithm selector: with nevergrad 1.0.12
    and numpy 2.4, NGOpt on 18 dimensions picks a metamodel optimiser that fails in its own code
    (``float()`` of a 1-element array: "TypeError: only 0-dimensional arrays can be converted to
    Python scalars", measured 2026-12-17). ``optimizer="NGOpt"`` is still accepted.

    Parameters
    ----------
    optimizer : str
        A name of ``nevergrad.optimizers.registry`` (``"TwoPointsDE"``,
        ``"NGOpt"``, ``"PSO"``, ``"CMA"``, ...).
    batch_size : int
        Candidates asked per batch (parallel evaluations).
    """

    name = "nevergrad"

    def __init__(self, optimizer: str = "TwoPointsDE", batch_size: int = 25) -> None:
        if not isinstance(optimizer, str) or not optimizer:
            raise ValueError(f"optimizer must be a nevergrad optimiser name, got {optimizer!r}")
        self.optimizer = optimizer
        self.batch_size = _checks.integer("batch_size", batch_size, 1)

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
        ng = need("nevergrad", self.name)
        if self.optimizer not in ng.optimizers.registry:
            raise ValueError(f"optimizer {self.optimizer!r} is not in nevergrad's registry; "
                             f"e.g. NGOpt, TwoPointsDE, PSO, CMA")
        param = ng.p.Array(shape=(problem.dim,), lower=0.0, upper=1.0)
        param.random_state = np.random.RandomState(int(problem.rng.integers(0, 2**31 - 1)))
        opt = ng.optimizers.registry[self.optimizer](parametrization=param,
                                                     budget=problem.budget,
                                                     num_workers=self.batch_size)
        while problem.remaining > 0:
            k = min(self.batch_size, problem.remaining)
            cands = [opt.ask() for _ in range(k)]
            U = np.clip(np.array([c.value for c in cands], dtype=np.float64), 0.0, 1.0)
            y = problem.evaluate(U)
            for c, v in zip(cands, y, strict=True):
                opt.tell(c, float(v) if np.isfinite(v) else 1e300)
        return None
