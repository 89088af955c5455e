"""The checkpoint replay of a resumed run: a recorded run answered batch by batch, verified.

A tuner is a deterministic function of its seed and of the values it is told, so a resumed run
starts the tuner afresh with the same seed and `tuners.base.Problem` answers its batches from
the checkpoint's history through a `Replay`: each requested batch must be bit for bit the
recorded one (its unit-cube points, its bounds, and the box points must be the images of the
cube points), and the generator must end the replay in the recorded state. Past the end of the
history the objective is called again; the best point, if its value came from the checkpoint,
is re-evaluated once and must give the recorded value bit for bit (`Replay.verify_best`).

Extending a finished run to a larger budget (`tuners.base.Tuner.budget_free` tuners): its last
batch may have been cut to the old budget; `Replay.cut_at` says where, and the problem
evaluates the rows the cut batch lacked.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from tuners import _portable
from tuners.space import Space

__all__ = ["Replay"]


def _kernel_text(k: dict) -> str:
    return ", ".join(f"{key} {'unset' if v is None else v}" for key, v in sorted(k.items()))


class Replay:
    """A checkpoint's run, as `tuners.base.Problem` replays it to a resumed tuner.

    Parameters
    ----------
    meta : dict
        The checkpoint's metadata (counters, generator state, ...; `tuners.checkpoint`).
    arrays : dict of str to ndarray
        Its arrays: ``U``, ``X``, ``fun``, ``is_bound``, ``bound``, ``batch_sizes``,
        ``batch_time``.
    where : str
        How errors name the checkpoint (``"checkpoint <its meta file>"``).
    tuner : str
        The tuner's name, for errors.
    extending : bool
        The run extends a finished one to a larger budget: a cut last batch is completed.

    Attributes
    ----------
    n_evals : int
        Evaluations the checkpoint records.
    """

    def __init__(self, meta: dict, arrays: dict[str, np.ndarray], where: str, tuner: str,
                 extending: bool = False) -> None:
        self.meta = meta
        self.arrays = arrays
        self.where = where
        self.tuner = tuner
        self.extending = bool(extending)
        self.n_evals = len(arrays["fun"])
        self.sizes = arrays["batch_sizes"]

    def covers(self, n_evals: int) -> bool:
        """Tell whether the evaluation after the first ``n_evals`` is still recorded.

        Parameters
        ----------
        n_evals : int
            Evaluations made so far.

        Returns
        -------
        bool
            True while the checkpoint answers.
        """
        return n_evals < self.n_evals

    def cut_at(self, batch: int, k: int) -> int | None:
        """Find where the cut last batch of an extended run ends.

        Parameters
        ----------
        batch : int
            Index of the batch the tuner asks for.
        k : int
            Rows it asks for.

        Returns
        -------
        int or None
            Rows recorded of batch ``batch`` if it is the cut last batch of an extended run
            that the tuner now asks for in full; else None.
        """
        m = int(self.sizes[batch]) if batch < len(self.sizes) else -1
        if self.extending and batch == len(self.sizes) - 1 and 0 < m < k:
            return m
        return None

    def recorded(self, batch: int, start: int, U: np.ndarray, bound: np.ndarray,
                 space: Space) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
        """Answer a batch from the checkpoint, after checking it is the recorded one.

        Parameters
        ----------
        batch : int
            Index of the batch.
        start : int
            Index of its first evaluation.
        U : ndarray, shape (k, d)
            Its unit-cube points, as the tuner asks for them now.
        bound : ndarray, shape (k,)
            Its bounds, as the tuner passes them now.
        space : tuners.space.Space
            The search space, to check the recorded box points against ``U``.

        Returns
        -------
        fun : ndarray, shape (k,)
            The recorded values.
        X : ndarray, shape (k, d)
            The recorded box points.
        is_bound : ndarray of bool, shape (k,)
            Where a value is only a bound.
        n_nan : int
            The NaN count of the run before that batch.

        Raises
        ------
        ValueError
            The batch, its bounds or its box points differ from the recorded ones.
        """
        m = int(self.sizes[batch]) if batch < len(self.sizes) else -1
        rows = slice(start, start + len(U))
        if m != len(U) or not np.array_equal(self.arrays["U"][rows], U):
            then, now = self.meta.get("kernels"), _portable.kernels()
            kernels = (f"the checkpoint was written on other SIMD kernels ({_kernel_text(then)}; "
                       f"this process: {_kernel_text(now)}) and" if isinstance(then, dict)
                       and then != now else "the checkpoint was written on a CPU with other "
                       "SIMD kernels and")
            raise ValueError(
                f"{self.where} does not match this run: batch {batch} asked for by tuner "
                f"{self.tuner!r} differs from the recorded one. The tuner is not deterministic "
                f"for this seed, its code changed since the checkpoint was written, or {kernels} "
                "the tuner uses BLAS or numpy's vectorised maths (the library tuners do): "
                "docs/reproducibility.md, 'Resuming on another CPU', says how to resume it "
                "there.")
        if not np.array_equal(self.arrays["bound"][rows], bound):
            raise ValueError(
                f"{self.where} does not match this run: the bounds tuner {self.tuner!r} passed "
                f"with batch {batch} differ from the recorded ones")
        X = self.arrays["X"][rows]
        if X.shape != U.shape or not np.array_equal(X, space.from_unit(U)):
            raise ValueError(
                f"{self.where} does not match this run: the box points recorded for batch "
                f"{batch} are not the images of its unit-cube points (the checkpoint was "
                "edited, or the mapping of the search space changed since it was written)")
        try:
            n_nan = int(self.meta["counters"]["n_nan_at"][batch])
        except (IndexError, TypeError, ValueError):
            raise ValueError(f"{self.where} has no NaN count for batch {batch}") from None
        return (self.arrays["fun"][rows].astype(np.float64), X.astype(np.float64),
                self.arrays["is_bound"][rows].astype(bool), n_nan)

    def batch_time(self, batch: int) -> float:
        """Return the recorded wall time at the end of a batch.

        Parameters
        ----------
        batch : int
            Index of the batch.

        Returns
        -------
        float
            Wall time since the start of the run [s].
        """
        return float(self.arrays["batch_time"][batch])

    def end(self, rng_state: dict, n_evals: int,
            check_rng: bool = True) -> tuple[dict, float, float]:
        """End the replay, after checking the generator's state.

        Parameters
        ----------
        rng_state : dict
            The generator's state now, as JSON reads it back.
        n_evals : int
            Evaluations replayed, for the error message.
        check_rng : bool
            Check that ``rng_state`` is the recorded one.

        Returns
        -------
        rng_state : dict
            The recorded generator state.
        eval_time : float
            The recorded time spent in the objective [s].
        elapsed : float
            The recorded wall time of the run [s].

        Raises
        ------
        ValueError
            The generator state after the replay differs from the recorded one.
        """
        if check_rng and rng_state != self.meta["rng_state"]:
            raise ValueError(f"{self.where} does not match this run: the generator state after "
                             f"replaying {n_evals} evaluations differs from the recorded one")
        c = self.meta["counters"]
        return self.meta["rng_state"], float(c["eval_time"]), float(c["elapsed"])

    def check_done(self, n_evals: int) -> None:
        """Refuse a run that ended before the recorded history did.

        Parameters
        ----------
        n_evals : int
            Evaluations the run made.

        Raises
        ------
        ValueError
            If ``n_evals`` is fewer than the checkpoint records.
        """
        if n_evals < self.n_evals:
            raise ValueError(f"{self.where} records {self.n_evals} evaluations but this run "
                             f"ended after {n_evals}: it is not the same run")

    def verify_best(self, f: Callable, index: int, fun: float, x: Callable[[int], np.ndarray]
                    ) -> None:
        """Re-evaluate the best point if its value came from the checkpoint, not the objective.

        A digest shows that the files are as written, not that what was written is true: an
        edited history re-signed with fresh digests would otherwise report a value nobody
        computed. Costs one evaluation, outside the budget.

        Parameters
        ----------
        f : callable
            The objective.
        index : int
            Index of the best evaluation (nothing is done unless it was replayed).
        fun : float
            Its value.
        x : callable
            ``x(index)`` gives its box point, shape (d,).

        Raises
        ------
        ValueError
            The re-evaluation fails or gives another value.
        """
        if not 0 <= index < self.n_evals:
            return
        try:
            y = np.asarray(f(x(index)[None, :]), dtype=np.float64).reshape(-1)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"re-evaluating the best point of {self.where} failed: {exc}") \
                from exc
        v = float(y[0]) if y.size == 1 else np.nan
        if np.isnan(v):
            v = np.inf
        if v != float(fun):
            raise ValueError(
                f"{self.where} does not match this run: its best point (evaluation {index}) "
                f"re-evaluates to {v!r}, but the checkpoint records {float(fun)!r} (the "
                "checkpoint was edited, or the objective changed since it was written)")
