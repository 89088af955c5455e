"""A plain (mu + lambda) evolution strategy with the 1/5th success rule: the no-metaphor control.

Why it is here: critiques of metaphor-based metaheuristics (cuckoo search among them) ask that a
new method be compared with the textbook algorithm it resembles before its metaphor is credited
with anything. Cuckoo search with ``"same"`` replacement is an elitist population method with
Gaussian-like perturbations and greedy selection; the textbook algorithm of that family is the
(mu + lambda) evolution strategy. This tuner is that control, written as plainly as possible.

The algorithm, in the unit cube of the search space (so in log10 of a log-scaled gain):

1. ``mu`` parents drawn uniformly in the cube and evaluated (one batch).
2. Each generation: ``lam`` children, each a copy of a parent drawn uniformly (with
   replacement) plus ``sigma * N(0, I)``; coordinates outside ``[0, 1]`` are reflected at the
   faces (``boundary="reflect"``) or clipped (``"clip"``). One batch of ``lam`` evaluations.
3. Selection (plus): the ``mu`` best of parents and children, parents first on ties (a
   child enters only if strictly better than the worst parent it displaces).
4. Rechenberg's 1/5th success rule, once per generation: ``p`` = fraction of the children
   strictly better than their own parent; ``sigma /= c`` if ``p > 1/5``, ``sigma *= c`` if
   ``p < 1/5`` (``c = step_factor``), then ``sigma`` is kept in ``[sigma_min, 1]``.

Defaults: ``mu = 5``, ``lam = 20``, initial ``sigma = 0.3`` (of the unit box), ``c = 0.85``
(Beyer & Schwefel 2002 recommend ``0.85 <= c < 1``), reflection at the box.

Early stopping: a child matters to the selection only if it beats the worst parent, and to the
success rule only if it beats its own parent (whose value is no worse than the worst's). The
worst parent's value is therefore passed as every child's bound: an objective stops a child
once its partial value exceeds it, and such a child neither enters the population nor counts
as a success, exactly as with its true value. Same decisions, same run, with or without it.

The points asked for never depend on the budget (a generation is drawn whole and the last batch
is cut), so the tuner is ``budget_free``: a finished run extends to a larger budget. Every draw
comes from ``problem.rng`` and only multiplications touch ``sigma``, so a seed gives the same
bits on every CPU.

References
----------
H.-G. Beyer and H.-P. Schwefel, "Evolution strategies - A comprehensive introduction",
Natural Computing 1 (2002) 3-52.
I. Rechenberg, Evolutionsstrategie: Optimierung technischer Systeme nach Prinzipien der
biologischen Evolution, Frommann-Holzboog, 1973 (the 1/5th success rule).
"""

from __future__ import annotations

import numpy as np

from tuners import _checks
from tuners.base import Problem, Tuner

BOUNDARIES = ("reflect", "clip")


def reflect(U: np.ndarray) -> np.ndarray:
    """Fold points into ``[0, 1]`` by reflection at the faces (period 2).

    Parameters
    ----------
    U : ndarray
        Points, any shape.

    Returns
    -------
    ndarray
        The folded points, same shape.
    """
    V = np.mod(U, 2.0)
    return np.clip(np.where(V > 1.0, 2.0 - V, V), 0.0, 1.0)


class EvolutionStrategy(Tuner):
    """(mu + lambda) evolution strategy, isotropic Gaussian mutation, 1/5th success rule.

    Parameters
    ----------
    mu : int
        Parents (the first batch: ``mu`` uniform points), >= 1.
    lam : int
        Children per generation (one batch), >= 1.
    sigma0 : float
        Initial step size, a fraction of the unit box, in (0, 1].
    step_factor : float
        ``c`` of the 1/5th rule, in (0, 1): ``sigma`` is divided by it after a generation with
        more than 1/5 successes and multiplied by it after one with fewer.
    sigma_min : float
        Smallest step size, in (0, sigma0].
    boundary : str
        ``"reflect"`` or ``"clip"``: how children leaving the box are brought back.
    n_generations : int
        Generations when ``minimize`` is given no budget (``mu + lam * n_generations``).

    Notes
    -----
    The algorithm, its early-stopping bound (the worst parent's value) and why this tuner is
    here (the textbook control for cuckoo search) are in the module docstring.

    References
    ----------
    H.-G. Beyer and H.-P. Schwefel, Natural Computing 1 (2002) 3-52; I. Rechenberg,
    Evolutionsstrategie, 1973 (the 1/5th success rule).
    """

    name = "es"
    budget_free = True

    def __init__(self, mu: int = 5, lam: int = 20, sigma0: float = 0.3,
                 step_factor: float = 0.85, sigma_min: float = 1e-8,
                 boundary: str = "reflect", n_generations: int = 250) -> None:
        self.mu = _checks.integer("mu", mu, 1)
        self.lam = _checks.integer("lam", lam, 1)
        self.sigma0 = _checks.real("sigma0", sigma0, 0.0, 1.0, low_open=True)
        self.step_factor = _checks.real("step_factor", step_factor, 0.0, 1.0, low_open=True,
                                        high_open=True)
        self.sigma_min = _checks.real("sigma_min", sigma_min, 0.0, self.sigma0, low_open=True)
        self.boundary = _checks.choice("boundary", boundary, BOUNDARIES)
        self.n_generations = _checks.integer("n_generations", n_generations, 0)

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
        return self.mu

    def default_budget(self, dim: int) -> int:
        """Return the budget used when ``minimize`` is given none (`tuners.Tuner.default_budget`).

        Parameters
        ----------
        dim : int
            Dimension of the search space.

        Returns
        -------
        int
            Evaluations.
        """
        return self.mu + self.lam * self.n_generations

    def search(self, problem: Problem) -> None:
        """Search ``problem`` until the budget is spent (`tuners.Tuner.search`).

        Parameters
        ----------
        problem : tuners.base.Problem
            The problem to search.
        """
        rng, mu, lam, d = problem.rng, self.mu, self.lam, problem.dim
        pop = rng.random((mu, d))
        fit = problem.evaluate(pop)
        order = np.argsort(fit, kind="stable")
        pop, fit = pop[order], fit[order]
        sigma = self.sigma0
        problem.state.update(population=pop, fitness=fit, sigma=np.array(sigma))
        while problem.remaining > 0:
            parent = rng.integers(mu, size=lam)
            kids = pop[parent] + sigma * rng.standard_normal((lam, d))
            kids = reflect(kids) if self.boundary == "reflect" else np.clip(kids, 0.0, 1.0)
            k = min(lam, problem.remaining)
            # A child matters only if it beats the worst parent (selection) or its own parent,
            # which is no worse (success rule): the worst parent's value bounds every child.
            f_kids = problem.evaluate(kids[:k], bound=np.full(k, fit[-1]))
            pop, fit, sigma = self.step(pop, fit, kids[:k], f_kids, parent[:k], sigma)
            problem.state.update(population=pop, fitness=fit, sigma=np.array(sigma))

    def step(self, pop: np.ndarray, fit: np.ndarray, kids: np.ndarray, f_kids: np.ndarray,
             parent: np.ndarray, sigma: float) -> tuple[np.ndarray, np.ndarray, float]:
        """Apply plus selection and the 1/5th rule for one generation.

        Parameters
        ----------
        pop : ndarray, shape (mu, d)
            The parents, best first.
        fit : ndarray, shape (mu,)
            Their values, sorted.
        kids : ndarray, shape (k, d)
            The children.
        f_kids : ndarray, shape (k,)
            Their values.
        parent : ndarray of int, shape (k,)
            Index in ``pop`` of each child's parent.
        sigma : float
            The step size (of the unit cube).

        Returns
        -------
        pop : ndarray, shape (mu, d)
            The new population, best first.
        fit : ndarray, shape (mu,)
            Its values.
        sigma : float
            The new step size.
        """
        allx = np.concatenate([pop, kids])
        allf = np.concatenate([fit, f_kids])
        order = np.argsort(allf, kind="stable")[:self.mu]  # parents first on ties
        rate = float(np.mean(f_kids < fit[parent]))
        if rate > 0.2:
            sigma = sigma / self.step_factor
        elif rate < 0.2:
            sigma = sigma * self.step_factor
        sigma = min(max(sigma, self.sigma_min), 1.0)
        return allx[order], allf[order], sigma
