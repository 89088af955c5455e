"""Optuna's tree-structured Parzen estimator through ask/tell, in memory."""

from __future__ import annotations

import numpy as np

from tuners import _checks
from tuners.base import Problem, Tuner
from tuners.library import need


class OptunaTPE(Tuner):
    """``optuna.samplers.TPESampler`` on an in-memory study (no storage, nothing written).

    Each of the ``d`` coordinates is a float in [0, 1] of the unit cube (log scales come from
    `tuners.Space`). A batch asks ``batch_size`` trials before telling their values, so
    they are proposed from the same history; the sampler is seeded from the run's generator.

    Parameters
    ----------
    batch_size : int
        Trials per batch (parallel evaluations).
    n_startup_trials : int
        Random trials before TPE takes over (Optuna's default 10).
    multivariate : bool
        TPE over the joint distribution (Optuna's ``multivariate=True``).
    """

    name = "optuna-tpe"
    budget_free = True

    def __init__(self, batch_size: int = 25, n_startup_trials: int = 10,
                 multivariate: bool = True) -> None:
        self.batch_size = _checks.integer("batch_size", batch_size, 1)
        self.n_startup_trials = _checks.integer("n_startup_trials", n_startup_trials, 0)
        if not isinstance(multivariate, bool):
            raise ValueError(f"multivariate must be True or False, got {multivariate!r}")
        self.multivariate = multivariate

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
        import warnings

        optuna = need("optuna", self.name)
        optuna.logging.set_verbosity(optuna.logging.WARNING)
        seed = int(problem.rng.integers(0, 2**31 - 1))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # multivariate TPE is marked experimental
            sampler = optuna.samplers.TPESampler(seed=seed, multivariate=self.multivariate,
                                                 n_startup_trials=self.n_startup_trials)
        study = optuna.create_study(direction="minimize", sampler=sampler)
        dist = {f"u{i}": optuna.distributions.FloatDistribution(0.0, 1.0)
                for i in range(problem.dim)}
        while problem.remaining > 0:
            k = min(self.batch_size, problem.remaining)
            trials = [study.ask(dist) for _ in range(k)]
            U = np.array([[t.params[f"u{i}"] for i in range(problem.dim)] for t in trials])
            y = problem.evaluate(U)
            for t, v in zip(trials, y, strict=True):
                if np.isfinite(v):
                    study.tell(t, float(v))
                else:
                    study.tell(t, state=optuna.trial.TrialState.FAIL)
        return None
