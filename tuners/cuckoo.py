"""Cuckoo search (Yang & Deb 2009), the tuner of the paper.

It follows Yang's reference implementation, which the paper's settings match (25 nests,
discovery probability 0.25, Lévy exponent 1.5, step scale 0.01):

1. ``n_nests`` nests drawn uniformly in the box and evaluated.
2. Lévy flights: every nest ``s`` lays a cuckoo
   ``s + alpha * L * (s - best) * N(0, 1)``, ``L`` a Lévy step by Mantegna's algorithm,
   ``L = u / |v| ** (1 / beta)``, ``u ~ N(0, sigma_u^2)``, ``v ~ N(0, 1)``; the cuckoo replaces
   its nest if it is no worse (``replacement="same"``, the reference code) or replaces a nest
   chosen at random (``"random"``, the paper's step 3 read literally).
3. Discovery: a coordinate of a nest is moved where a uniform draw exceeds ``pa``, by a biased
   random walk ``s + r * (s_p - s_q)`` with ``r ~ U(0, 1)`` (one draw per batch) and ``s_p``,
   ``s_q`` two random permutations of the nests; the new nest replaces the old one if no worse.
   Both details are the reference code's: it moves a coordinate with probability ``1 - pa``,
   not ``pa`` as the prose of the method suggests, and so does this tuner.
4. Repeat 2-3. Bounds are kept by clipping.

Early stopping: each candidate is only ever compared with one value, so the tuner passes it as
the candidate's bound (``problem.evaluate(U, bound=...)``): a Lévy cuckoo the fitness of the
nest it competes with (its own with ``"same"``; with ``"random"`` the chosen nest's, as it stands
when the batch is drawn: a cuckoo of the same batch that wins the nest first only lowers the
value to beat, so the bound stays correct), a discovery candidate its own nest's. Replacement is
``f_new <= fit``, and an objective stops a run only when its partial value is ``> bound``, so a
tie still runs to the end: every decision is the same as without early stopping.

Each phase is one batch of ``n_nests`` evaluations, so ``n_iterations`` iterations cost
``n_nests * (1 + 2 * n_iterations)`` evaluations: 5,025 for the paper's 25 x 100. A budget
that ends inside a phase evaluates only the first nests' new candidates, so the budget is used
exactly. Everything runs in the unit cube of the search space, i.e. in log10 of a log-scaled
gain: the Lévy steps and random walks are then relative, as the six decades of the paper's
gain range need.
"""

from __future__ import annotations

import math

import numpy as np

from tuners import _checks, _portable
from tuners.base import Problem, Tuner

REPLACEMENTS = ("same", "random")


def mantegna_sigma(beta: float) -> float:
    """Compute the scale of the numerator of Mantegna's Lévy step.

    Parameters
    ----------
    beta : float
        Lévy exponent, in (0, 2).

    Returns
    -------
    float
        The standard deviation of the numerator's normal draw.
    """
    num = math.gamma(1 + beta) * math.sin(math.pi * beta / 2)
    den = math.gamma((1 + beta) / 2) * beta * 2 ** ((beta - 1) / 2)
    return (num / den) ** (1 / beta)


class CuckooSearch(Tuner):
    """Cuckoo search via Lévy flights.

    Parameters
    ----------
    n_nests : int
        Nests (population size; one batch).
    pa : float
        Discovery probability, [0, 1]; a coordinate moves in the random walk where a
        uniform draw exceeds it (as in the reference code).
    beta : float
        Lévy exponent, (0, 2).
    alpha : float
        Step scale of the Lévy flights, > 0.
    n_iterations : int
        Iterations when ``minimize`` is given no budget.
    replacement : str
        ``"same"`` (a cuckoo competes with its own nest, Yang's reference code) or
        ``"random"`` (with a nest chosen at random).
    """

    name = "cuckoo"
    budget_free = True

    def __init__(self, n_nests: int = 25, pa: float = 0.25, beta: float = 1.5,
                 alpha: float = 0.01, n_iterations: int = 100,
                 replacement: str = "same") -> None:
        self.n_nests = _checks.integer("n_nests", n_nests, 2)
        self.pa = _checks.real("pa", pa, 0.0, 1.0)
        self.beta = _checks.real("beta", beta, 0.0, 2.0, low_open=True, high_open=True)
        self.alpha = _checks.real("alpha", alpha, 0.0, math.inf, low_open=True, high_open=True)
        self.n_iterations = _checks.integer("n_iterations", n_iterations, 0)
        self.replacement = _checks.choice("replacement", replacement, REPLACEMENTS)

    @staticmethod
    def budget_for(n_iterations: int, n_nests: int = 25) -> int:
        """Return the evaluations of ``n_iterations`` full iterations.

        Parameters
        ----------
        n_iterations : int
            Iterations.
        n_nests : int
            Nests.

        Returns
        -------
        int
            ``n_nests * (1 + 2 n_iterations)``.
        """
        return n_nests * (1 + 2 * n_iterations)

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
        return self.budget_for(self.n_iterations, self.n_nests)

    def search(self, problem: Problem) -> None:
        """Search ``problem`` until the budget is spent (`tuners.Tuner.search`).

        Parameters
        ----------
        problem : tuners.base.Problem
            The problem to search.
        """
        rng, n, d = problem.rng, self.n_nests, problem.dim
        sigma = mantegna_sigma(self.beta)
        nests = rng.random((n, d))
        fit = problem.evaluate(nests)
        problem.state.update(nests=nests, fitness=fit)
        while problem.remaining > 0:
            best = nests[np.argmin(fit)]
            u = rng.standard_normal((n, d)) * sigma
            v = rng.standard_normal((n, d))
            # scalar libm pow, not numpy's SIMD one: the same bits on every CPU
            step = u / _portable.pow(np.abs(v), 1.0 / self.beta)
            # (nests - best) makes the flights relative to the distance from the best nest,
            # which therefore never moves in this phase (elitism, as in the reference code).
            new = nests + self.alpha * step * (nests - best) * rng.standard_normal((n, d))
            new = np.clip(new, 0.0, 1.0)
            k = min(n, problem.remaining)
            if self.replacement == "same":
                target = np.arange(k)
                f_new = problem.evaluate(new[:k], bound=fit[target])
            else:
                # Drawn before the evaluation (the generator's stream is unchanged: nothing
                # else draws in between), so that each cuckoo's rival is known as its bound.
                target = rng.integers(n, size=k)
                f_new = problem.evaluate(new[:k], bound=fit[target])
            self._keep_better(nests, fit, new[:k], f_new, target)
            if problem.remaining == 0:
                break
            # "> pa", as the reference code has it (a coordinate moves with probability 1 - pa)
            abandon = rng.random((n, d)) > self.pa
            walk = rng.random() * (nests[rng.permutation(n)] - nests[rng.permutation(n)])
            new = np.clip(nests + walk * abandon, 0.0, 1.0)
            k = min(n, problem.remaining)
            f_new = problem.evaluate(new[:k], bound=fit[:k])
            self._keep_better(nests, fit, new[:k], f_new, np.arange(k))

    @staticmethod
    def _keep_better(nests: np.ndarray, fit: np.ndarray, new: np.ndarray, f_new: np.ndarray,
                     target: np.ndarray) -> None:
        # In order, so that with random targets a later cuckoo competes with an earlier winner.
        for i, j in enumerate(target):
            if f_new[i] <= fit[j]:
                nests[j] = new[i]
                fit[j] = f_new[i]
