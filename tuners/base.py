"""The tuner interface: a `Tuner` searches a `Problem`, giving a `TuneResult`.

A tuner implements one method, `Tuner.search`, which asks ``problem.evaluate(U)`` for
batches of points ``U`` of the unit cube ``[0, 1]^d`` until the budget is spent. Everything else
is done once, here, for every tuner: mapping the cube onto the (linear or log) box, budget
accounting, the history, NaN handling, callbacks, executors and checkpoints.

Resuming is a verified replay (`tuners.replay`, to which `Problem` delegates it). A tuner is a
deterministic function of its seed and of the values it is told, so a resumed run starts the
tuner afresh with the same seed and answers its batches from the checkpoint's history, checking
that each requested batch is bit-for-bit the recorded one and that the generator ends in the
recorded state; the objective is called again only past the end of the history, and once more
for the best point if its value came from the checkpoint (re-evaluated, it must give the
recorded value bit for bit). The checkpoint's files are verified against their SHA-256 digests
first (`tuners.checkpoint`), and every replayed batch's box points against the mapping of its
cube points. This makes every tuner resumable, plugins and tuners that drive another library's
closed loop (scipy, stable-baselines3) included, and a resumed run ends with exactly the result
of an uninterrupted one.

Early stopping. A tuner that compares a candidate with one threshold only (the nest it may
replace, the best so far) may pass it: ``problem.evaluate(U, bound=b)``, ``b`` of shape (k,),
``inf`` where there is none. An objective that says it supports bounds (``supports_bound =
True``) is then called as ``f(X, bound=b)`` and returns ``(values, is_bound)``: where
``is_bound`` is True it stopped the run once its partial value exceeded the bound, and the value
is only a lower bound of the true one (itself ``> b``). Any other objective is called as
``f(X)`` and never sees a bound. The history records ``is_bound``; a bound value is never taken
as the best (with correct bounds it cannot be: it exceeds a value already seen).
``minimize(..., early_stop=False)`` passes no bounds at all.
"""

from __future__ import annotations

import inspect
import json
import sys
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, cast

import numpy as np

from tuners import _checks, _portable
from tuners.checkpoint import Checkpoint, RunLock
from tuners.executors import BatchRunner
from tuners.replay import Replay
from tuners.space import Space

__all__ = ["BudgetExhausted", "History", "Problem", "Progress", "StopTuning", "TuneResult",
           "Tuner", "as_seed_sequence"]


class StopTuning(Exception):  # noqa: N818 - a control-flow signal, not an error
    """Raised by `Problem.evaluate` to end a search; caught by `Tuner.minimize`.

    It derives from `Exception`, not `ValueError`, so that loops of other libraries
    that catch ``ValueError`` (scipy's) let it through.
    """


class BudgetExhausted(StopTuning):
    """The tuner asked for an evaluation after the budget was spent."""


class StopRequested(StopTuning):
    """The callback asked the run to stop."""


def as_seed_sequence(seed) -> np.random.SeedSequence:
    """Make the run's `numpy.random.SeedSequence` from ``seed``.

    Parameters
    ----------
    seed : None, int or numpy.random.SeedSequence
        ``None`` (fresh entropy, recorded in the result so the run can be repeated), a
        non-negative int, or a `numpy.random.SeedSequence` (e.g. one of
        ``SeedSequence(k).spawn(n)``), returned as it is.

    Returns
    -------
    numpy.random.SeedSequence
        The run's seed sequence.

    Raises
    ------
    ValueError
        If ``seed`` is none of these (a `numpy.random.Generator` included: a run records its
        seed so that it can be resumed).
    """
    if isinstance(seed, np.random.SeedSequence):
        return seed
    if seed is None:
        return np.random.SeedSequence()
    if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool) and seed >= 0:
        return np.random.SeedSequence(int(seed))
    raise ValueError("seed must be None, an int >= 0 or a numpy.random.SeedSequence (not a "
                     f"Generator: a run records its seed so it can be resumed), got {seed!r}")


def _seed_dict(ss: np.random.SeedSequence) -> dict:
    return {"entropy": ss.entropy, "spawn_key": [int(k) for k in ss.spawn_key]}


def _jsonable(v: Any) -> Any:
    """Round-trip through JSON so values compare the same before and after a checkpoint."""
    return json.loads(json.dumps(v, default=_json_default))


def _json_default(o: Any) -> Any:
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    return repr(o)


def describe_objective(f: Callable) -> Any:
    """Describe the objective as a checkpoint records it.

    Parameters
    ----------
    f : callable
        The objective.

    Returns
    -------
    object
        ``f.describe()`` as JSON data if ``f`` has that method, else
        ``{"callable": "<module>.<qualified name>"}``.
    """
    if hasattr(f, "describe"):
        return _jsonable(f.describe())
    name = getattr(f, "__qualname__", None) or type(f).__qualname__
    return {"callable": f"{getattr(f, '__module__', None) or type(f).__module__}.{name}"}


@dataclass
class History:
    """Every evaluation of a run, in order.

    Attributes
    ----------
    x : ndarray, shape (n, d)
        Evaluated points, in the box.
    fun : ndarray, shape (n,)
        Their values (NaN returned by the objective is stored as ``+inf``, the worst value).
    batch : ndarray of int, shape (n,)
        Batch index of each evaluation.
    time : ndarray, shape (n_batches,)
        Wall time since the start of the run when each batch was done [s] (not reproducible,
        unlike everything else).
    is_bound : ndarray of bool, shape (n,)
        True where `fun` is only a lower bound of the value: the objective stopped that
        run early, once it was sure to exceed the value the tuner compared it with (see the
        module docstring). All False without early stopping.
    """

    x: np.ndarray
    fun: np.ndarray
    batch: np.ndarray
    time: np.ndarray
    # None means all False: __post_init__ always replaces it with an array, so the field is
    # typed as what it holds after construction
    is_bound: np.ndarray = cast(np.ndarray, None)

    def __post_init__(self) -> None:
        """Make ``is_bound`` a bool array (all False if omitted)."""
        if self.is_bound is None:
            self.is_bound = np.zeros(len(self.fun), dtype=bool)
        self.is_bound = np.asarray(self.is_bound, dtype=bool)

    def __len__(self) -> int:
        """Return the number of evaluations."""
        return len(self.fun)

    def true_fun(self) -> np.ndarray:
        """Return the true values: `fun` with bound values replaced by ``+inf``.

        Returns
        -------
        ndarray, shape (n,)
            The values; a bound value becomes ``+inf``, so it is never the best.
        """
        return np.where(self.is_bound, np.inf, self.fun)

    def best_so_far(self) -> np.ndarray:
        """Return the running minimum of the true values (bound values never count).

        Returns
        -------
        ndarray, shape (n,)
            Best true value up to each evaluation.
        """
        f = self.true_fun()
        return np.minimum.accumulate(f) if len(f) else f

    def save(self, path: str | Path) -> None:
        """Write the history to a compressed ``.npz`` file.

        Parameters
        ----------
        path : str or pathlib.Path
            The file (numpy adds ``.npz`` if it lacks it).
        """
        np.savez_compressed(path, x=self.x, fun=self.fun, batch=self.batch, time=self.time,
                            is_bound=self.is_bound)

    @classmethod
    def load(cls, path: str | Path) -> History:
        """Read a history written by `save`.

        Parameters
        ----------
        path : str or pathlib.Path
            The ``.npz`` file.

        Returns
        -------
        History
            The history; one written before early stopping existed gets ``is_bound`` all False.
        """
        with np.load(path, allow_pickle=False) as z:
            return cls(x=z["x"], fun=z["fun"], batch=z["batch"], time=z["time"],
                       is_bound=(z["is_bound"] if "is_bound" in z.files
                                 else np.zeros(len(z["fun"]), dtype=bool)))


@dataclass
class TuneResult:
    """What `Tuner.minimize` returns (names as in `scipy.optimize.OptimizeResult`).

    Attributes
    ----------
    x : ndarray, shape (d,)
        Best point found, in the box.
    fun : float
        Its value.
    nfev : int
        Objective evaluations made (never more than the budget).
    nit : int
        Batches evaluated.
    history : History
        Every evaluation in order.
    message : str
        Why the run ended.
    success : bool
        True if a finite value was found.
    tuner : str
        Registry name of the tuner.
    settings : dict
        The tuner's settings (`Tuner.settings`).
    seed : dict
        ``{"entropy", "spawn_key"}`` of the run's SeedSequence.
    budget : int
        The budget (objective evaluations).
    wall_time : float
        Wall time of the run [s], summed over resumed sessions, replay excluded.
    eval_time : float
        The part of ``wall_time`` spent in the objective [s].
    n_nan : int
        Evaluations for which the objective returned NaN.
    executor : str
        Where the batches ran.
    early_stop : bool
        Whether the tuner's bounds were passed on to the objective.
    extra : dict
        Further entries a caller adds to `to_dict`.
    """

    x: np.ndarray
    fun: float
    nfev: int
    nit: int
    history: History
    message: str
    success: bool
    tuner: str
    settings: dict
    seed: dict
    budget: int
    wall_time: float
    eval_time: float
    n_nan: int = 0
    executor: str = "in-process"
    early_stop: bool = True
    extra: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """Summarise the result as JSON data.

        Returns
        -------
        dict
            The fields, times as ``wall_time_s`` and ``eval_time_s``, the count and fraction of
            bound values and ``extra``; not the history (it goes to a file of its own:
            `History.save`).
        """
        return _jsonable({
            "x": self.x.tolist(), "fun": float(self.fun), "nfev": self.nfev, "nit": self.nit,
            "message": self.message, "success": self.success, "tuner": self.tuner,
            "settings": self.settings, "seed": self.seed, "budget": self.budget,
            "wall_time_s": self.wall_time, "eval_time_s": self.eval_time, "n_nan": self.n_nan,
            "executor": self.executor, "early_stop": self.early_stop,
            "n_bound": int(self.history.is_bound.sum()),
            "bound_fraction": (float(self.history.is_bound.mean()) if len(self.history)
                               else 0.0),
            **self.extra})


@dataclass
class Progress:
    """Passed to the callback after every batch.

    Attributes
    ----------
    n_evals : int
        Evaluations so far.
    budget : int
        The budget (objective evaluations).
    n_batches : int
        Batches so far.
    best_x : ndarray, shape (d,)
        Best point so far, in the box.
    best_fun : float
        Its value.
    batch_x : ndarray, shape (k, d)
        This batch's points, in the box.
    batch_fun : ndarray, shape (k,)
        Their values.
    elapsed : float
        Wall time of the run so far [s].
    replayed : bool
        True while a resumed run replays its checkpoint.
    batch_is_bound : ndarray of bool, shape (k,) or None
        True where a value is only a lower bound (early stopping).
    """

    n_evals: int
    budget: int
    n_batches: int
    best_x: np.ndarray
    best_fun: float
    batch_x: np.ndarray
    batch_fun: np.ndarray
    elapsed: float
    replayed: bool
    batch_is_bound: np.ndarray | None = None


class Problem:
    """What a tuner sees: the unit cube, a batched objective on it, the budget and a generator.

    Made by `Tuner.minimize`; a tuner only reads the attributes below and calls
    `evaluate`.

    Parameters
    ----------
    f : callable
        The batched objective on box points, ``f(X) -> (n,)``.
    space : tuners.space.Space
        The box and its scales.
    budget : int
        Evaluations allowed in all.
    rng : numpy.random.Generator
        The run's generator.
    runner : tuners.executors.BatchRunner
        Where the batches run.
    tuner_name : str
        The tuner's name, for errors.
    callback : callable, optional
        Called with a `Progress` after every batch; a true return value stops the run.
    checkpoint : tuners.checkpoint.Checkpoint, optional
        Where the run is saved after every batch.
    meta : dict, optional
        What identifies the run (tuner, settings, space, seed, ...), saved with it.
    replay : tuple of (dict, dict of str to ndarray), optional
        A loaded checkpoint to replay (`tuners.replay.Replay`).
    early_stop : bool
        Pass the tuner's bounds on to an objective that supports them.
    extending : bool
        The run extends a finished one to a larger budget.

    Attributes
    ----------
    dim : int
        Dimension d.
    budget : int
        Evaluations allowed in all.
    rng : numpy.random.Generator
        The run's generator (its only source of randomness).
    space : tuners.space.Space
        The search space (for tuners that want the real bounds).
    state : dict of str to ndarray
        Arrays a tuner may publish (its population, say); saved in each checkpoint for
        inspection, never read back (resuming replays instead).
    n_evals : int
        Evaluations so far.
    n_batches : int
        Batches so far.
    n_nan : int
        Evaluations so far for which the objective returned NaN.
    """

    def __init__(self, f: Callable, space: Space, budget: int, rng: np.random.Generator,
                 runner: BatchRunner, tuner_name: str, callback: Callable | None = None,
                 checkpoint: Checkpoint | None = None, meta: dict | None = None,
                 replay: tuple[dict, dict[str, np.ndarray]] | None = None,
                 early_stop: bool = True, extending: bool = False) -> None:
        self.dim = space.dim
        self.budget = budget
        self.rng = rng
        self.space = space
        self.state: dict[str, np.ndarray] = {}
        self._f = f
        self._runner = runner
        self._tuner = tuner_name
        self._callback = callback
        self._ckpt = checkpoint
        self._meta = meta or {}
        self._U: list[np.ndarray] = []
        self._X: list[np.ndarray] = []
        self._y: list[np.ndarray] = []
        self._isb: list[np.ndarray] = []
        self._bnd: list[np.ndarray] = []
        self._pass_bounds = bool(early_stop) and getattr(f, "supports_bound", False) is True
        self._batch_t: list[float] = []
        self._nan_at: list[int] = []
        self._rng_at_batch: dict | None = None
        self.n_evals = 0
        self.n_batches = 0
        self.n_nan = 0
        self._best = -1
        self._best_fun = np.inf
        self._eval_time = 0.0
        self._t0 = time.perf_counter()
        self._elapsed0 = 0.0
        # Extending a finished run to a larger budget: its last batch may have been cut to the
        # old budget, and is then completed here (the objective runs its missing rows).
        self._replay = None if not replay else Replay(
            replay[0], replay[1], f"checkpoint {checkpoint.meta_path if checkpoint else '?'}",
            tuner_name, extending)

    # -- what tuners use ---------------------------------------------------------------------
    @property
    def remaining(self) -> int:
        """Evaluations left in the budget."""
        return self.budget - self.n_evals

    @property
    def best_fun(self) -> float:
        """Best true value so far (``inf`` before the first batch)."""
        return float(self._best_fun)

    @property
    def replaying(self) -> bool:
        """Whether the next evaluation is answered from the checkpoint being resumed."""
        return self._replay is not None and self._replay.covers(self.n_evals)

    def evaluate(self, U, bound=None) -> np.ndarray:
        """Evaluate a batch of points of the unit cube.

        Parameters
        ----------
        U : array_like, shape (k, d)
            Points in ``[0, 1]^d``, ``1 <= k <= remaining``.
        bound : array_like, shape (k,), optional
            For each point, the value it must beat to matter to the tuner (``inf``: none). An
            objective that supports bounds may stop a run once its value is sure to exceed it
            and return that partial value, a lower bound ``> bound``; a point whose true value
            is ``<= bound`` always gets its true value. Pass only a bound the tuner really
            compares the value with, and only with a ``<`` or ``<=`` comparison.

        Returns
        -------
        ndarray, shape (k,)
            Objective values (NaN replaced by ``+inf``).

        Raises
        ------
        BudgetExhausted
            If the budget is already spent (the run then ends normally).
        StopRequested
            After the batch, if the callback asked to stop.
        """
        if self.remaining <= 0:
            raise BudgetExhausted(f"budget of {self.budget} evaluations used")
        U = self._check_points(U)
        k = len(U)
        b = self._check_bound(bound, k)
        if not self._pass_bounds:  # what the objective is given (and the checkpoint records)
            b = np.full(k, np.inf)
        if self.replaying:
            y, X, isb, n_new = self._replayed(U, b)
            replayed = n_new == 0
        else:
            y, X, isb = self._evaluate_new(U, b)
            replayed = False
        self._U.append(U)
        self._X.append(X)
        self._y.append(y)
        self._isb.append(isb)
        self._bnd.append(b)
        # A bound value is never the best (with a correct bound it exceeds a value seen).
        true = np.where(isb, np.inf, y)
        i = int(np.argmin(true))
        if not isb[i] and (self._best < 0 or true[i] < self._best_fun):
            self._best, self._best_fun = self.n_evals + i, true[i]
        self.n_evals += k
        self.n_batches += 1
        self._nan_at.append(self.n_nan)
        if replayed:
            replay = cast(Replay, self._replay)  # replayed: the batch came from self._replayed
            self._batch_t.append(replay.batch_time(self.n_batches - 1))
            if self.n_evals == replay.n_evals:
                self._end_replay()
        else:
            if self._replay is not None and self._replay.covers(self.n_evals - k):
                # a cut last batch completed: the generator state recorded after the cut batch
                # is not this one's (a tuner may draw per row asked), so only the points, which
                # were compared row by row, vouch for the replay
                self._end_replay(check_rng=False)
            self._batch_t.append(self.elapsed)
            if self._ckpt is not None:
                # The state right after the batch, not at save time: a tuner may draw numbers
                # after its last batch (scipy prepares the next generation) and a finished
                # run's replay must still end in the recorded state.
                self._rng_at_batch = _jsonable(self.rng.bit_generator.state)
                self._save(finished=False, message="running")
        if self._callback is not None:
            stop = self._callback(Progress(
                n_evals=self.n_evals, budget=self.budget, n_batches=self.n_batches,
                best_x=self._X_at(self._best), best_fun=float(self._best_fun), batch_x=X.copy(),
                batch_fun=y.copy(), elapsed=self.elapsed, replayed=replayed,
                batch_is_bound=isb.copy()))
            if stop:
                raise StopRequested("stopped by the callback")
        return y.copy()

    # -- engine ------------------------------------------------------------------------------
    @property
    def elapsed(self) -> float:
        """Wall time of the run so far [s], summed over resumed sessions."""
        return self._elapsed0 + time.perf_counter() - self._t0

    def _X_at(self, i: int) -> np.ndarray:
        for X in self._X:
            if i < len(X):
                return X[i].copy()
            i -= len(X)
        raise IndexError(i)

    def _check_points(self, U) -> np.ndarray:
        try:
            U = np.array(U, dtype=np.float64, copy=True)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"tuner {self._tuner!r} asked to evaluate non-numeric points") from exc
        if U.ndim != 2 or U.shape[1] != self.dim or len(U) < 1:
            raise ValueError(f"tuner {self._tuner!r} asked to evaluate points of shape {U.shape};"
                             f" expected (k, {self.dim}) with k >= 1")
        if len(U) > self.remaining:
            raise ValueError(f"tuner {self._tuner!r} asked for {len(U)} evaluations with "
                             f"{self.remaining} left in the budget")
        if not (np.all(np.isfinite(U)) and U.min() >= 0.0 and U.max() <= 1.0):
            raise ValueError(f"tuner {self._tuner!r} asked to evaluate points outside the unit "
                             "cube [0, 1]^d (tuners must clip)")
        return U

    def _check_bound(self, bound, k: int) -> np.ndarray:
        if bound is None:
            return np.full(k, np.inf)
        try:
            b = np.array(bound, dtype=np.float64, copy=True)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"tuner {self._tuner!r} passed non-numeric bounds") from exc
        if b.shape != (k,) or np.isnan(b).any():
            raise ValueError(f"tuner {self._tuner!r} passed bounds of shape {b.shape}; expected "
                             f"({k},) numbers, no NaN (inf for no bound)")
        return b

    def _call(self, X: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        bounded = self._pass_bounds and bool(np.any(b < np.inf))
        parts, flags = [], []
        f, Xin = (_WithBound(self._f), np.column_stack([X, b])) if bounded else (self._f, X)
        for n, out in self._runner.map_chunks(f, Xin):
            isb = np.zeros(n, dtype=bool)
            if bounded:
                if not (isinstance(out, tuple) and len(out) == 2):
                    raise ValueError("an objective with supports_bound = True must return "
                                     "(values, is_bound) when called with bound=")
                out, isb = out
                isb = np.asarray(isb, dtype=bool)
                if isb.shape != (n,):
                    raise ValueError(f"the objective returned is_bound of shape {isb.shape} "
                                     f"for {n} points")
            y = _checks.objective_values(out)  # str, bool, complex, None: ValueError
            if y.shape != (n,):
                raise ValueError(f"the objective f must return an array of shape (n,) for X of "
                                 f"shape (n, d) = ({n}, {self.dim}); it returned shape {y.shape}")
            parts.append(y)
            flags.append(isb)
        y = np.concatenate(parts) if len(parts) > 1 else parts[0].copy()
        isb = np.concatenate(flags) if len(flags) > 1 else flags[0].copy()
        # -inf would be taken as the best and make the tuners' arithmetic NaN (inf - inf); no
        # cost to minimise reaches it, so it is a broken objective, refused before the batch is
        # recorded (NaN, a failed point, stays the worst value).
        low = np.flatnonzero(y == -np.inf)
        if low.size:
            i = int(low[0])
            raise ValueError(
                f"the objective f returned -inf for the point x = {_checks.short(X[i])} "
                f"(evaluation {self.n_evals + i}, batch {self.n_batches}"
                + (f", and {low.size - 1} more in it" if low.size > 1 else "")
                + "): values must be > -inf (NaN marks a failed point)")
        nan = np.isnan(y)
        if nan.any():
            if self.n_nan == 0:
                warnings.warn(f"the objective returned NaN for {int(nan.sum())} of {len(y)} "
                              f"points in batch {self.n_batches}; NaN counts as +inf (the worst "
                              "value). Further NaNs are only counted (TuneResult.n_nan).",
                              RuntimeWarning, stacklevel=2)
            self.n_nan += int(nan.sum())
            y[nan] = np.inf
            isb[nan] = False
        # Only a finite bound can make a value a bound, and only by exceeding it.
        isb &= np.isfinite(b)
        if np.any(isb & ~(y > b)):
            raise ValueError("the objective returned a stopped (bound) value that does not "
                             "exceed its bound")
        return y, isb

    def _evaluate_new(self, U: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray,
                                                                    np.ndarray]:
        """``(values, box points, is_bound)`` of cube points ``U`` from the objective."""
        X = self.space.from_unit(U)
        t = time.perf_counter()
        y, isb = self._call(X, b)
        self._eval_time += time.perf_counter() - t
        return y, X, isb

    def _replayed(self, U: np.ndarray, bnd: np.ndarray) -> tuple[np.ndarray, np.ndarray,
                                                                 np.ndarray, int]:
        """Answer batch ``U`` from the checkpoint.

        Returns the recorded values, and how many rows at its end were evaluated anew (only
        when extending: the rows a cut last batch lacked).
        """
        b, a = self.n_batches, self.n_evals
        replay = cast(Replay, self._replay)  # evaluate calls this only while self.replaying
        m = replay.cut_at(b, len(U))
        if m is not None:
            y, X, isb, self.n_nan = replay.recorded(b, a, U[:m], bnd[:m], self.space)
            y_new, X_new, isb_new = self._evaluate_new(U[m:], bnd[m:])
            return (np.concatenate([y, y_new]), np.concatenate([X, X_new]),
                    np.concatenate([isb, isb_new]), len(U) - m)
        y, X, isb, self.n_nan = replay.recorded(b, a, U, bnd, self.space)
        return y, X, isb, 0

    def _end_replay(self, check_rng: bool = True) -> None:
        replay = cast(Replay, self._replay)  # evaluate calls this only with a replay under way
        self._rng_at_batch, self._eval_time, self._elapsed0 = replay.end(
            _jsonable(self.rng.bit_generator.state), self.n_evals, check_rng)
        self._t0 = time.perf_counter()

    def verify_replayed_best(self) -> None:
        """Re-evaluate the best point if its value came from the checkpoint, not the objective.

        See `tuners.replay.Replay.verify_best`.

        Raises
        ------
        ValueError
            If the re-evaluation fails or gives another value than the recorded one.
        """
        if self._replay is not None:
            self._replay.verify_best(self._f, self._best, self._best_fun, self._X_at)

    def check_replay_done(self) -> None:
        """Refuse a resumed run that ended before the checkpoint's history did.

        Raises
        ------
        ValueError
            If fewer evaluations were made than the checkpoint records.
        """
        if self._replay is not None:
            self._replay.check_done(self.n_evals)

    def history(self) -> History:
        """Collect the run's evaluations so far.

        Returns
        -------
        History
            Every evaluation, in order.
        """
        d = self.dim
        X = np.concatenate(self._X) if self._X else np.zeros((0, d))
        y = np.concatenate(self._y) if self._y else np.zeros(0)
        sizes = [len(v) for v in self._y]
        batch = np.repeat(np.arange(len(sizes), dtype=np.int64), sizes)
        isb = np.concatenate(self._isb) if self._isb else np.zeros(0, dtype=bool)
        return History(x=X, fun=y, batch=batch, time=np.asarray(self._batch_t, dtype=np.float64),
                       is_bound=isb)

    def _save(self, finished: bool, message: str) -> None:
        h = self.history()
        meta = {
            **self._meta,
            "counters": {"n_evals": self.n_evals, "n_batches": self.n_batches,
                         "n_nan": self.n_nan, "n_nan_at": self._nan_at, "elapsed": self.elapsed,
                         "eval_time": self._eval_time},
            "rng_state": self._rng_at_batch,
            "best": {"index": int(self._best), "fun": float(self._best_fun)},
            "finished": finished, "message": message, "written": time.time(),
        }
        arrays: dict[str, np.ndarray] = {
            "U": np.concatenate(self._U) if self._U else np.zeros((0, self.dim)),
            "X": h.x, "fun": h.fun, "is_bound": h.is_bound,
            "bound": np.concatenate(self._bnd) if self._bnd else np.zeros(0),
            "batch_sizes": np.array([len(v) for v in self._y], dtype=np.int64),
            "batch_time": h.time}
        for k, v in self.state.items():
            arrays[f"state_{k}"] = np.asarray(v)
        # evaluate and finish call this only with a checkpoint
        cast(Checkpoint, self._ckpt).save(meta, arrays)

    def finish(self, message: str) -> None:
        """Save the checkpoint as finished (nothing without a checkpoint).

        Parameters
        ----------
        message : str
            Why the run ended.
        """
        if self._ckpt is not None:
            self._save(finished=True, message=message)


class _WithBound:
    """``f(X, bound=b)`` on rows ``[x | b]``: bounds travel with their rows through executors."""

    def __init__(self, f: Callable) -> None:
        self.f = f

    def __call__(self, XB: np.ndarray):
        """Call the objective on ``XB[:, :-1]`` with bounds ``XB[:, -1]``."""
        return self.f(XB[:, :-1], bound=XB[:, -1].copy())


class Tuner:
    """Base class of all tuners.

    A subclass takes its settings as keyword arguments of ``__init__``, stores each under an
    attribute of the same name (that is how `settings` finds them, as scikit-learn's
    ``get_params`` does), and implements `search`. It may override `min_budget`
    (the smallest budget it accepts) and `default_budget`.

    Every random number must come from ``problem.rng``: the run is then a function of its seed,
    which is what makes same-seed runs identical and checkpoints resumable.
    """

    name: ClassVar[str] = ""
    #: True when the points the tuner asks for do not depend on the budget (the last batch is
    #: only cut to what is left): a finished run can then be resumed with a larger budget and
    #: gives exactly the run started with that budget. False for tuners told their budget.
    budget_free: ClassVar[bool] = False

    # -- to override -------------------------------------------------------------------------
    def search(self, problem: Problem) -> str | None:
        """Minimise ``problem`` by calling ``problem.evaluate(U)`` until the budget is spent.

        May return early (with a message saying why); `BudgetExhausted` raised by
        ``evaluate`` may simply be left to propagate.

        Parameters
        ----------
        problem : Problem
            The problem to search.

        Returns
        -------
        str or None
            Why the search ended, or None (the budget was spent).
        """
        raise NotImplementedError

    def min_budget(self, dim: int) -> int:
        """Return the evaluations in the tuner's first batch; a smaller budget is refused.

        Parameters
        ----------
        dim : int
            Dimension of the search space.

        Returns
        -------
        int
            Evaluations.
        """
        return 1

    def default_budget(self, dim: int) -> int | None:
        """Return the budget used when ``minimize`` is given none.

        Parameters
        ----------
        dim : int
            Dimension of the search space.

        Returns
        -------
        int or None
            Evaluations, or None: a budget is required.
        """
        return None

    # -- provided ----------------------------------------------------------------------------
    @property
    def tuner_name(self) -> str:
        """The registry name (`name`), else the class name."""
        return self.name or type(self).__name__

    def settings(self) -> dict[str, Any]:
        """Return the tuner's settings: its ``__init__`` keywords and their current values.

        Returns
        -------
        dict
            Setting name to value, as JSON data.
        """
        out = {}
        for p in inspect.signature(type(self).__init__).parameters.values():
            if p.name == "self" or p.kind in (p.VAR_POSITIONAL, p.VAR_KEYWORD):
                continue
            out[p.name] = getattr(self, p.name, p.default)
        return _jsonable(out)

    def __repr__(self) -> str:
        """Show the class and its settings."""
        args = ", ".join(f"{k}={v!r}" for k, v in self.settings().items())
        return f"{type(self).__name__}({args})"

    def minimize(self, f: Callable[[np.ndarray], np.ndarray], bounds, budget: int | None = None,
                 seed=None, *, scale="linear", callback: Callable[[Progress], Any] | None = None,
                 checkpoint: str | Path | None = None, resume: bool = False,
                 executor: Any = None, early_stop: bool = True) -> TuneResult:
        """Minimise a batched objective over a box.

        Parameters
        ----------
        f : callable
            ``f(X)`` with ``X`` of shape (n, d) returns values of shape (n,). Must be a function
            of each row alone (rows may be evaluated in chunks, on other machines).
        bounds : array_like, shape (d, 2)
            Lower and upper bound per dimension, finite, lower < upper.
        budget : int, optional
            Objective evaluations allowed (at least one batch: `min_budget`); the tuner's
            `default_budget` if omitted.
        seed : None, int or numpy.random.SeedSequence
            The run's random stream; the same seed gives the same result.
        scale : str or sequence of str
            ``"linear"`` or ``"log"``, for all dimensions or per dimension (see
            `tuners.space.Space`).
        callback : callable, optional
            Called with a `Progress` after every batch; a true return value stops the run.
        checkpoint : path, optional
            Folder for the run's checkpoint, written atomically after every batch. The run
            holds the lock file ``<folder>.lock`` while it lasts (`tuners.checkpoint.RunLock`):
            a second process given the same folder raises `tuners.checkpoint.RunLocked`
            naming the holder.
        resume : bool
            Continue the run saved in ``checkpoint`` (start afresh if there is none). Without it
            a folder that already holds a checkpoint is refused rather than overwritten.
        executor : optional
            ``None`` (in-process), a `concurrent.futures.Executor`, a Dask
            ``distributed.Client`` or a scheduler address; the result does not depend on it.
        early_stop : bool
            Pass the tuner's bounds on to an objective that supports them (``f.supports_bound``
            True: it is called as ``f(X, bound=b)``) so that runs sure to lose stop early. The
            selections, ``x``, ``fun`` and every true value are the same either way; values
            that are only bounds are marked in ``history.is_bound``. Generic objectives are
            always called as ``f(X)``.

        Returns
        -------
        TuneResult
            The best point and its value, the history and how the run was made.

        Raises
        ------
        ValueError
            If an input is not as described above (before any evaluation), a checkpoint folder
            holds another run or a run without ``resume``, a resumed run does not replay its
            checkpoint, or the objective returns values that are not real numbers of shape
            (n,) or ``-inf``.
        tuners.checkpoint.RunLocked
            If another process holds the checkpoint's lock.
        """
        space = Space(bounds, scale)
        if not callable(f):
            raise ValueError(f"f must be callable (X: (n, d) -> (n,)), got {type(f).__name__}")
        if callback is not None and not callable(callback):
            raise ValueError(f"callback must be callable, got {type(callback).__name__}")
        budget = self._check_budget(budget, space.dim)
        ss = as_seed_sequence(seed)
        meta = {"tuner": self.tuner_name, "settings": self.settings(), "space": space.to_dict(),
                "budget": budget, "seed": _jsonable(_seed_dict(ss)),
                "objective": describe_objective(f), "early_stop": bool(early_stop),
                "kernels": _portable.kernels()}
        # a tuner of the user's file: other code, another run (the registry is loaded if a
        # file's tuner is; looked up, not imported: it imports this module)
        registry = sys.modules.get("tuners.registry")
        code = registry.code_identity(type(self)) if registry is not None else None
        if code is not None:
            meta["tuner_code"] = code
        # one process at a time continues a checkpoint; taken before the folder is read
        lock = RunLock(checkpoint) if checkpoint is not None else None
        if lock is not None:
            lock.acquire()
        try:
            ckpt = replay = None
            extending = False
            if checkpoint is not None:
                ckpt = Checkpoint(checkpoint)
                if ckpt.exists():
                    if not resume:
                        raise ValueError(
                            f"checkpoint folder {ckpt.directory} already holds a run; pass "
                            "resume=True (--resume) to continue it, or use another folder")
                    replay = ckpt.load()
                    extending = self._check_same_run(ckpt, replay[0], meta)
            elif resume:
                raise ValueError("resume=True needs checkpoint= (the folder to resume from)")
            runner = BatchRunner(executor)
            problem = Problem(f, space, budget, np.random.default_rng(ss), runner, self.tuner_name,
                              callback, ckpt, meta, replay, early_stop=bool(early_stop),
                              extending=extending)
            try:
                try:
                    message = self.search(problem) or (
                        f"budget of {budget} evaluations used" if problem.remaining == 0
                        else "the tuner finished early")
                except StopTuning as stop:
                    message = str(stop)
            finally:
                runner.close()
            problem.check_replay_done()
            problem.verify_replayed_best()
            if problem.n_evals == 0:
                raise ValueError(f"tuner {self.tuner_name!r} ended without evaluating anything")
            if problem.n_nan:
                message += f"; the objective returned NaN {problem.n_nan} times (counted as +inf)"
            problem.finish(message)
            h = problem.history()
            best = int(np.argmin(h.true_fun()))
            if h.is_bound[best]:  # every value a bound: only a tuner passing wrong bounds gets here
                raise ValueError(f"tuner {self.tuner_name!r} got only bound values (early stopping)"
                                 "; it passed bounds below every value it had seen")
            return TuneResult(
                x=h.x[best].copy(), fun=float(h.fun[best]), nfev=problem.n_evals,
                nit=problem.n_batches, history=h, message=message,
                success=bool(np.isfinite(h.fun[best])), tuner=self.tuner_name,
                settings=self.settings(), seed=_seed_dict(ss), budget=budget,
                wall_time=problem.elapsed, eval_time=problem._eval_time, n_nan=problem.n_nan,
                executor=runner.kind, early_stop=bool(early_stop))
        finally:
            if lock is not None:
                lock.release()

    def _check_budget(self, budget, dim: int) -> int:
        if budget is None:
            budget = self.default_budget(dim)
            if budget is None:
                raise ValueError(f"budget is required for tuner {self.tuner_name!r} "
                                 "(objective evaluations)")
        if isinstance(budget, bool) or not isinstance(budget, (int, np.integer)):
            raise ValueError(f"budget must be an integer number of evaluations, got {budget!r}")
        first = self.min_budget(dim)
        if budget < first:
            raise ValueError(f"budget ({budget}) is smaller than one batch of tuner "
                             f"{self.tuner_name!r} ({first} evaluations in {dim} dimensions)")
        return int(budget)

    def _check_same_run(self, ckpt: Checkpoint, stored: dict, meta: dict) -> bool:
        """Refuse a checkpoint of another run; True if this run extends it to a larger budget."""
        labels = {"tuner": "tuner", "settings": "tuner settings", "space": "bounds and scale",
                  "seed": "seed", "objective": "objective", "early_stop": "early_stop"}
        extending = False
        old = stored.get("budget")
        if old != meta["budget"]:
            if not type(self).budget_free:
                raise ValueError(
                    f"checkpoint {ckpt.meta_path} is from a run with budget {old!r}, not "
                    f"{meta['budget']!r}: tuner {self.tuner_name!r} plans its search from its "
                    "budget, so a run cannot be resumed with another one (start a new run)")
            if not (isinstance(old, int) and meta["budget"] > old):
                raise ValueError(
                    f"checkpoint {ckpt.meta_path} holds a run with budget {old!r}; resuming can "
                    f"only extend it to a larger budget, not {meta['budget']!r}")
            if not stored.get("finished"):
                raise ValueError(
                    f"checkpoint {ckpt.meta_path} holds an unfinished run with budget {old!r}: "
                    f"resume it with that budget first, then extend it to {meta['budget']!r}")
            extending = True
        old_code, new_code = stored.get("tuner_code"), meta.get("tuner_code")
        if old_code != new_code:
            raise ValueError(f"checkpoint {ckpt.meta_path} is from another problem (the tuner's "
                             f"code: {_checks.difference(old_code, new_code, 'tuner_code')}); "
                             "pass the same --tuner-module, unchanged")
        for key, label in labels.items():
            if stored.get(key) != meta[key]:
                raise ValueError(f"checkpoint {ckpt.meta_path} is from another problem ({label}): "
                                 f"{_checks.difference(stored.get(key), meta[key], key)}")
        return extending
