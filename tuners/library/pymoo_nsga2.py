"""NSGA-II of pymoo through ask/tell: a multi-objective tuner of a batched vector objective.

Unlike the scalar tuners (`tuners.Tuner`), this one minimises ``m >= 2`` objectives at once
and returns the whole set of its evaluations with its non-dominated front (`FrontResult`):
one run gives the trade-off (e.g. tracking cost against torque activity) that a weighted sum
would need one run per weight to sketch, and a point of the front at any budget of the second
objective is read off it afterwards. It knows nothing of the problem: ``f(X)`` takes an
``(n, d)`` batch of box points and returns an ``(n, m)`` array of finite values.

It searches the unit cube of `tuners.space.Space` (log scales as the scalar tuners) and is
checkpointed by replay, as the library tuners are (`tuners.library`): every evaluated batch
and its values are saved after each generation; ``resume=True`` re-runs pymoo from its seed
and feeds it the saved values instead of evaluating, which restores its state exactly
because NSGA-II is driven only by its own generator (``numpy.random.default_rng(seed)``) and
the values it is told. A saved batch that is not the one asked (another seed, setting or
library version) is refused. Reproducible on one machine; pymoo's operators use numpy's
vectorised transcendentals, so not bit for bit across CPUs (docs/reproducibility.md).
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tuners import _checks
from tuners.library import need
from tuners.space import Space

__all__ = ["FrontResult", "PymooNSGA2", "non_dominated"]


def non_dominated(F) -> np.ndarray:
    """Mask of the rows of ``F`` that no other row dominates (all objectives minimised).

    A row is dominated by another that is no worse in every objective and better in one;
    of identical rows the first is kept.

    Parameters
    ----------
    F : array_like, shape (n, m)
        Objective values.

    Returns
    -------
    ndarray of bool, shape (n,)
        True for the non-dominated rows.
    """
    F = np.asarray(F, dtype=np.float64)
    if F.ndim != 2:
        raise ValueError(f"F must have shape (n, m), got {F.shape}")
    keep = np.ones(len(F), dtype=bool)
    for i in range(len(F)):
        if not keep[i]:
            continue
        le = np.all(F <= F[i], axis=1)
        lt = np.any(F < F[i], axis=1)
        if np.any(le & lt):
            keep[i] = False
            continue
        same = np.all(F == F[i], axis=1)
        same[: i + 1] = False
        keep[same] = False
    return keep


@dataclass
class FrontResult:
    """Everything a multi-objective run evaluated, and its non-dominated front.

    Attributes
    ----------
    X : ndarray, shape (n, d)
        Every evaluated box point, in the order evaluated.
    F : ndarray, shape (n, m)
        Their objective values.
    front : ndarray of int
        Indices into ``X``/``F`` of the non-dominated points, sorted by the last objective.
    nfev : int
        Evaluations made (``n``).
    wall_time : float
        Seconds spent, replayed evaluations excluded.
    settings : dict
        The tuner's settings.
    """

    X: np.ndarray
    F: np.ndarray
    front: np.ndarray
    nfev: int
    wall_time: float
    settings: dict

    def to_dict(self) -> dict:
        """Describe the result as JSON data.

        Returns
        -------
        dict
            ``front_x``, ``front_f`` (the front's points and values), ``nfev``, ``wall_s``
            and ``settings``.
        """
        return {"front_x": self.X[self.front].tolist(), "front_f": self.F[self.front].tolist(),
                "nfev": self.nfev, "wall_s": round(self.wall_time, 3),
                "settings": self.settings}


class PymooNSGA2:
    """NSGA-II (Deb et al. 2002) of ``pymoo`` on a batched vector objective.

    Parameters
    ----------
    pop_size : int
        Population (and batch) size, >= 4.
    """

    name = "pymoo-nsga2"

    def __init__(self, pop_size: int = 50) -> None:
        self.pop_size = _checks.integer("pop_size", pop_size, 4)

    def settings(self) -> dict:
        """Return the tuner's settings, as recorded.

        Returns
        -------
        dict
            ``tuner`` (its name) and ``pop_size``.
        """
        return {"tuner": self.name, "pop_size": self.pop_size}

    def minimize(self, f: Callable[[np.ndarray], np.ndarray], bounds, budget: int,
                 n_obj: int = 2, seed: int = 0, scale="linear",
                 checkpoint: str | Path | None = None, resume: bool = False,
                 callback: Callable[[int], None] | None = None) -> FrontResult:
        """Minimise the ``n_obj`` objectives of ``f`` over ``bounds`` in ``budget`` evaluations.

        Parameters
        ----------
        f : callable
            ``f(X) -> (n, n_obj)`` finite values for an ``(n, d)`` batch of box points.
        bounds : array_like, shape (d, 2)
            The box (`tuners.space.Space`).
        budget : int
            Evaluations, >= ``pop_size`` (whole generations: the last one may be cut).
        n_obj : int
            Number of objectives, >= 2.
        seed : int
            Seed of pymoo's generator.
        scale : str or sequence
            Per-dimension ``"linear"`` or ``"log"`` (`tuners.space.Space`).
        checkpoint : path, optional
            A folder; the run's record ``front.npz`` and ``meta.json`` are saved there after
            every generation.
        resume : bool
            Continue the run saved in ``checkpoint`` (by replay); without it a folder that
            holds a record is refused.
        callback : callable, optional
            ``callback(n_evaluations)`` after every generation.

        Returns
        -------
        FrontResult
            Every evaluation and the indices of its non-dominated front.

        Raises
        ------
        ValueError
            For a bad budget, seed or ``n_obj``, values of the wrong shape or not finite, a
            checkpoint of another run, or a checkpoint without ``resume``.
        """
        space = Space(bounds, scale)
        budget = _checks.integer("budget", budget, self.pop_size)
        n_obj = _checks.integer("n_obj", n_obj, 2)
        seed = _checks.integer("seed", seed, 0)
        meta = {**self.settings(), "budget": budget, "n_obj": n_obj, "seed": seed,
                "space": space.to_dict()}
        saved_U, saved_F = np.zeros((0, space.dim)), np.zeros((0, n_obj))
        ckpt = None if checkpoint is None else Path(checkpoint)
        if ckpt is not None and (ckpt / "meta.json").exists():
            if not resume:
                raise ValueError(f"checkpoint {ckpt} holds a run; pass resume=True to "
                                 "continue it, or another folder")
            old = json.loads((ckpt / "meta.json").read_text())
            if {k: v for k, v in old.items() if k != "budget"} != \
                    {k: v for k, v in meta.items() if k != "budget"}:
                raise ValueError(f"checkpoint {ckpt} is of another run (its settings "
                                 f"{old}); use another folder")
            with np.load(ckpt / "front.npz") as z:
                saved_U, saved_F = z["U"], z["F"]
        pymoo = need("pymoo", self.name)
        from pymoo.algorithms.moo.nsga2 import NSGA2
        from pymoo.core.problem import Problem

        del pymoo
        problem = Problem(n_var=space.dim, n_obj=n_obj, xl=0.0, xu=1.0)
        algo = NSGA2(pop_size=self.pop_size, seed=seed)
        algo.setup(problem, termination=("n_eval", budget))
        Us, Fs = [], []
        n, wall = 0, 0.0
        while n < budget:
            pop = algo.ask()
            U = np.clip(np.asarray(pop.get("X"), dtype=np.float64), 0.0, 1.0)
            U = U[: budget - n]
            k = len(U)
            if n + k <= len(saved_U):
                if not np.array_equal(saved_U[n:n + k], U):
                    raise ValueError(f"checkpoint {ckpt}: the saved batch at evaluation {n} is "
                                     "not the one asked (another pymoo version or run); use "
                                     "another folder")
                F = saved_F[n:n + k]
            else:
                t0 = time.perf_counter()
                F = np.asarray(f(space.from_unit(U)), dtype=np.float64)
                wall += time.perf_counter() - t0
                if F.shape != (k, n_obj) or not np.all(np.isfinite(F)):
                    raise ValueError(f"f must return finite values of shape ({k}, {n_obj}), "
                                     f"got shape {F.shape}")
            if k < len(pop):  # the last generation cut by the budget: told whole, the rest
                pop = pop[:k]  # unevaluated points are dropped
            pop.set("F", F)
            algo.tell(infills=pop)
            Us.append(U)
            Fs.append(F)
            n += k
            if ckpt is not None and n > len(saved_U):
                _save(ckpt, meta, np.vstack(Us), np.vstack(Fs))
            if callback is not None:
                callback(n)
        U_all, F_all = np.vstack(Us), np.vstack(Fs)
        front = np.flatnonzero(non_dominated(F_all))
        front = front[np.argsort(F_all[front, -1], kind="stable")]
        return FrontResult(space.from_unit(U_all), F_all, front, n, wall, self.settings())


def _save(folder: Path, meta: dict, U: np.ndarray, F: np.ndarray) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    tmp = folder / "front.tmp.npz"
    np.savez(tmp, U=U, F=F)
    os.replace(tmp, folder / "front.npz")
    (folder / "meta.json").write_text(json.dumps(meta))
