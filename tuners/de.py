"""Differential evolution: scipy's `scipy.optimize.differential_evolution`, vectorised.

scipy runs its own loop; this tuner hands it the unit cube and a vectorised objective that goes
through `Problem.evaluate`, so it gets the same budget accounting, history, executors and
checkpoints as every other tuner. scipy's own stopping rules are switched off (``tol = atol =
0``, no polishing, ``maxiter`` beyond the budget): the budget alone ends the run. A generation
that the budget cuts short evaluates only its first trial vectors; the others are given ``+inf``,
which scipy's greedy selection never keeps, and the run ends at the next call.

Exact early stopping: in deferred updating scipy compares trial ``i`` with population member
``i`` only (kept when ``trial <= member``, then the best member is swapped to the front). The
objective keeps a copy of the population's energies by the same rules, so each trial's bound is
the energy of the member it will be compared with: a trial stopped above it is rejected by scipy
exactly as its true value would be, and a run is the same with and without stopping (scipy
1.17's order of operations; tests/test_early_stop.py checks it against scipy's own run).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import differential_evolution

from tuners import _checks
from tuners.base import Problem, Tuner

STRATEGIES = ("best1bin", "best1exp", "rand1bin", "rand1exp", "rand2bin", "rand2exp",
              "randtobest1bin", "randtobest1exp", "currenttobest1bin", "currenttobest1exp",
              "best2exp", "best2bin")
INITS = ("latinhypercube", "sobol", "halton", "random")


class _Passthrough(Exception):  # noqa: N818
    """Carries an exception of ours through scipy, which re-raises ValueError as RuntimeError."""


class DifferentialEvolution(Tuner):
    """SciPy's differential evolution in its vectorised, deferred-updating mode.

    Parameters
    ----------
    strategy : str
        Scipy's mutation strategy name.
    popsize : int
        Population size multiplier: the population is ``max(5, popsize * d)``.
    mutation : float or tuple[float, float]
        Differential weight, a number in [0, 2) or a dithering range (min, max).
    recombination : float
        Crossover probability in [0, 1].
    init : str
        Scipy's initialisation (``"latinhypercube"``, ``"sobol"``, ``"halton"``,
        ``"random"``).
    """

    name = "de"
    budget_free = True

    def __init__(self, strategy: str = "best1bin", popsize: int = 15,
                 mutation: float | tuple[float, float] = (0.5, 1.0),
                 recombination: float = 0.7, init: str = "latinhypercube") -> None:
        self.strategy = _checks.choice("strategy", strategy, STRATEGIES)
        self.popsize = _checks.integer("popsize", popsize, 1)
        self.mutation: float | tuple[float, float]
        if isinstance(mutation, (tuple, list)):
            if len(mutation) != 2:
                raise ValueError(f"mutation must be a number or a pair (min, max), "
                                 f"got {mutation!r}")
            lo = _checks.real("mutation[0]", mutation[0], 0.0, 2.0, high_open=True)
            hi = _checks.real("mutation[1]", mutation[1], 0.0, 2.0, high_open=True)
            if lo > hi:
                raise ValueError(f"mutation must be (min, max) with min <= max, got {mutation!r}")
            self.mutation = (lo, hi)
        else:
            self.mutation = _checks.real("mutation", mutation, 0.0, 2.0, high_open=True)
        self.recombination = _checks.real("recombination", recombination, 0.0, 1.0)
        self.init = _checks.choice("init", init, INITS)

    def population(self, dim: int) -> int:
        """Return the population size in ``dim`` dimensions (scipy's rule).

        Parameters
        ----------
        dim : int
            Dimension of the search space.

        Returns
        -------
        int
            ``max(5, popsize * dim)``.
        """
        return max(5, self.popsize * dim)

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
        error: list[BaseException] = []
        # scipy's population energies, in scipy's order (None before the initial population)
        energies: list[np.ndarray] = []

        def promote(e: np.ndarray) -> None:  # scipy's _promote_lowest_energy
            b = int(np.argmin(e))
            e[[0, b]] = e[[b, 0]]

        def objective(x: np.ndarray) -> np.ndarray:
            # scipy passes (d, S) in vectorised mode.
            U = np.clip(np.atleast_2d(x.T), 0.0, 1.0)
            try:
                if problem.remaining <= 0:
                    problem.evaluate(U[:1])  # raises BudgetExhausted
                k = min(len(U), problem.remaining)
                y = np.full(len(U), np.inf)
                if not energies:  # the initial population: nothing to compare with yet
                    y[:k] = problem.evaluate(U[:k])
                    energies.append(y.copy())
                else:
                    e = energies[0]
                    y[:k] = problem.evaluate(U[:k], bound=e[:k])
                    e[:] = np.where(y <= e, y, e)  # scipy's selection, deferred updating
                promote(energies[0])
                return y
            except BaseException as exc:
                error.append(exc)
                raise _Passthrough from exc

        try:
            differential_evolution(
                objective, [(0.0, 1.0)] * problem.dim, strategy=self.strategy,
                maxiter=problem.budget + 1, popsize=self.popsize, tol=0.0, atol=0.0,
                mutation=self.mutation, recombination=self.recombination, rng=problem.rng,
                polish=False, init=self.init, updating="deferred", vectorized=True)
        except _Passthrough:
            raise error[0] from None
        return "scipy's differential_evolution converged (all energies equal)"
