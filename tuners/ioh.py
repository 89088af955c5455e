"""IOHprofiler: runs logged in IOHexperimenter's format, objectives exposed as ``ioh`` problems.

Two directions, both through the ``ioh`` package (IOHexperimenter's Python interface, the
``[ioh]`` extra):

- ``log_runs`` writes the histories of runs (``tuners.History``, every evaluation in
  order) as one IOHprofiler data set: the JSON info file and the ``.dat`` file of ``ioh``'s own
  ``ioh.logger.Analyzer``. Each history is replayed through a problem that serves its recorded
  values with the logger attached (trigger ``ALWAYS``), so the files are the tool's own format,
  readable by IOHanalyzer and ``iohinspector``.
- ``SpaceProblem`` turns any batched objective and its ``Space`` into an
  ``ioh.problem.RealSingleObjective``, so that any IOHexperimenter algorithm (a callable taking a
  problem) runs on it, with ``ioh``'s loggers if wanted.

Coordinates. Both live on the unit cube ``[0, 1]^d`` that the tuners search, not on the box: an
``ioh`` point ``u`` is evaluated at ``space.from_unit(u)`` (log10-uniform along log dimensions),
and a logged run's points are ``space.to_unit(history.x)``. An algorithm that samples its
problem's bounds uniformly then searches what the project's tuners search (six decades of a
controller gain evenly, not 99.99 % of them above 0.03), and runs of either kind are of the same
problem. A point outside the cube is evaluated at its projection onto the cube
(``Space.from_unit`` clips), as ``ioh`` leaves its bounds unenforced by default.

Values. ``ioh``'s Analyzer writes ``raw_y`` with ten decimals (``{:.10f}``: an absolute
resolution of 1e-10, so 1e-12 is written as 0), and ``+inf`` as ``None``. ``log_runs``
therefore adds the column ``raw_y_exact``, the same value with 17 significant digits (every
float64 reads back bit for bit), through ``ioh``'s own property mechanism. Values that are only
lower bounds (early stopping, ``history.is_bound``) are logged as ``+inf`` (``None``), their
true value being unknown; the column ``is_bound`` marks them, and ``batch`` gives each
evaluation's batch. The best-so-far curve of the log is therefore ``History.best_so_far``.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import zlib
from collections.abc import Callable, Mapping, Sequence
from numbers import Integral, Real
from pathlib import Path
from typing import Any

import numpy as np

from tuners.base import History
from tuners.space import Space

try:
    import ioh
except ImportError as exc:  # the optional [ioh] extra
    raise ImportError("tuners.ioh needs the 'ioh' package (IOHexperimenter): "
                      "pip install -e '.[ioh]'") from exc

__all__ = ["DATA_COLUMNS", "RESERVED_ATTRIBUTES", "SpaceProblem", "UnitCubeProblem",
           "flat_attributes", "log_runs", "stable_problem_id", "tuner_attributes"]

#: The columns of a logged ``.dat`` file, after ``ioh``'s ``evaluations`` and ``raw_y``.
DATA_COLUMNS = ("raw_y_exact", "batch", "is_bound")
#: Attribute names ``iohinspector`` uses for its own columns (it would rename them, warning).
RESERVED_ATTRIBUTES = ("data_id", "algorithm_name", "algorithm_info", "suite", "function_name",
                       "function_id", "dimension", "instance", "run_id", "evals", "best_y")
#: Problem ids of ``stable_problem_id``: above ``ioh``'s own (BBOB 1-24, CEC up to 1120,
#: the ids ``wrap_real_problem`` hands out next) and below 2^16 (``iohinspector`` stores ids
#: as UInt16).
ID_RANGE = (20000, 60000)
_NAME_CHARS = frozenset("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789._+-")


def stable_problem_id(*keys: str) -> int:
    """Derive a problem id in ``ID_RANGE`` from ``keys`` alone (CRC-32).

    The same keys give the same id on every machine and in every process, unlike the ids that
    ``ioh.problem.wrap_real_problem`` hands out in registration order. Different keys collide
    with probability 1/40,000 per pair; pass an explicit id where that matters.

    Parameters
    ----------
    *keys : str
        What identifies the problem (its name, a description of its conditions).

    Returns
    -------
    int
        The problem id.

    Raises
    ------
    ValueError
        If a key is not a str.
    """
    for i, k in enumerate(keys):
        if not isinstance(k, str):
            raise ValueError(f"keys[{i}] must be a str, got {type(k).__name__}")
    lo, hi = ID_RANGE
    return lo + zlib.crc32("\0".join(keys).encode()) % (hi - lo)


def _check_name(what: str, name) -> str:
    if not isinstance(name, str) or not name or not set(name) <= _NAME_CHARS:
        raise ValueError(f"{what} must be a non-empty str of letters, digits and . _ + - (it "
                         f"names the IOHprofiler files), got {name!r}")
    return name


def _check_id(problem_id) -> int:
    if isinstance(problem_id, bool) or not isinstance(problem_id, Integral) \
            or not 0 < int(problem_id) < 2 ** 16:
        raise ValueError(f"problem_id must be an integer in [1, 65535], got {problem_id!r}")
    return int(problem_id)


def _check_instance(instance) -> int:
    if isinstance(instance, bool) or not isinstance(instance, Integral) or instance < 1:
        raise ValueError(f"instance must be an integer >= 1, got {instance!r}")
    return int(instance)


class UnitCubeProblem(ioh.problem.RealSingleObjective):
    """An ``ioh`` minimisation problem on ``[0, 1]^dim`` with a fixed name and id.

    The base of ``SpaceProblem`` and of the replay behind ``log_runs``; subclasses
    define ``evaluate(x)``.

    Parameters
    ----------
    name : str
        Problem name (letters, digits, ``. _ + -``; it names the IOHprofiler files).
    dim : int
        Number of variables.
    instance : int
        ``ioh`` instance id (>= 1).
    problem_id : int, optional
        ``ioh`` function id in [1, 65535]; default ``stable_problem_id`` of ``name``.
    """

    def __init__(self, name: str, dim: int, instance: int = 1,
                 problem_id: int | None = None) -> None:
        _check_name("name", name)
        if isinstance(dim, bool) or not isinstance(dim, Integral) or dim < 1:
            raise ValueError(f"dim must be an integer >= 1, got {dim!r}")
        instance = _check_instance(instance)
        problem_id = stable_problem_id(name) if problem_id is None else _check_id(problem_id)
        super().__init__(name, int(dim), instance, True,
                         ioh.RealBounds([0.0] * int(dim), [1.0] * int(dim)))
        self.set_id(problem_id)


class SpaceProblem(UnitCubeProblem):
    """A batched objective on a ``Space`` as an ``ioh`` problem.

    ``problem(u)`` with ``u`` of shape (d,) in the unit cube returns ``f(space.from_unit(u))``
    as a float; ``problem(U)`` with ``U`` of shape (k, d) returns a list of k values, computed
    by *one* call ``f(X)`` (a batch runs in parallel in the project's objectives) and then
    counted and logged point by point by ``ioh`` as usual. NaN becomes ``+inf``, as in
    ``tuners.Problem.evaluate``. Evaluations are counted in ``problem.state.evaluations``;
    there is no budget (an ``ioh`` algorithm keeps its own).

    Parameters
    ----------
    f : callable
        ``f(X)`` with ``X`` of shape (n, d) in the box returns values of shape (n,).
    space : Space
        The box and its scales (``tuners.Space(bounds, scale)``).
    name : str
        Problem name (letters, digits, ``. _ + -``).
    instance : int
        ``ioh`` instance id (>= 1); the objective does not depend on it.
    problem_id : int, optional
        ``ioh`` function id; default ``stable_problem_id`` of ``name``.

    Attributes
    ----------
    objective : callable
        ``f``.
    space : Space
        The space; ``to_box`` maps a problem point to the parameters it stands for.
    """

    def __init__(self, f: Callable, space: Space, name: str, *, instance: int = 1,
                 problem_id: int | None = None) -> None:
        if not callable(f):
            raise ValueError(f"f must be callable (X: (n, d) -> (n,)), got {type(f).__name__}")
        if not isinstance(space, Space):
            raise ValueError(f"space must be a tuners.Space, got {type(space).__name__}")
        super().__init__(name, space.dim, instance, problem_id)
        self.objective = f
        self.space = space
        self._pending: list[float] | None = None

    def to_box(self, u) -> np.ndarray:
        """Map unit-cube point(s) to the box.

        Parameters
        ----------
        u : array_like, shape (..., d)
            Points of ``[0, 1]^d``.

        Returns
        -------
        ndarray, shape (..., d)
            The parameters they stand for, in the box's units.
        """
        return self.space.from_unit(u)

    def values(self, U) -> np.ndarray:
        """Evaluate the objective at unit-cube points, in one call of ``f``; not counted nor logged.

        Parameters
        ----------
        U : array_like, shape (d,) or (k, d)
            Points of ``[0, 1]^d``.

        Returns
        -------
        ndarray, shape (k,)
            ``f(to_box(U))``, NaN replaced by ``+inf``.
        """
        U = self._points(U)
        y = np.asarray(self.objective(self.space.from_unit(U)), dtype=np.float64)
        if y.shape != (len(U),):
            raise ValueError(f"f returned shape {y.shape} for {len(U)} points; it must return "
                             f"({len(U)},)")
        return np.where(np.isnan(y), np.inf, y)

    def _points(self, U) -> np.ndarray:
        try:
            U = np.asarray(U, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError("x must be numbers of shape (d,) or (k, d)") from None
        U2 = U[None, :] if U.ndim == 1 else U
        d = self.space.dim
        if U2.ndim != 2 or U2.shape[1] != d or len(U2) == 0:
            raise ValueError(f"x must have shape ({d},) or (k, {d}) with k >= 1, got {U.shape}")
        if not np.all(np.isfinite(U2)):
            raise ValueError("x must be finite")
        return U2

    def __call__(self, x):
        """Evaluate, count and log one point, shape (d,), or a batch, shape (k, d)."""
        U = self._points(x)
        if np.ndim(x) == 1:
            return super().__call__(U[0])
        self._pending = [float(v) for v in self.values(U)]
        try:
            return super().__call__(U)  # ioh counts and logs each row through evaluate
        finally:
            self._pending = None

    def evaluate(self, x) -> float:
        """Evaluate one point (``ioh`` calls this once per row it counts).

        Parameters
        ----------
        x : array_like, shape (d,)
            A point of ``[0, 1]^d``.

        Returns
        -------
        float
            Its value (NaN replaced by ``+inf``).
        """
        if self._pending is not None:
            return self._pending.pop(0)
        return float(self.values(np.asarray(x, dtype=np.float64)[None, :])[0])


class _Replay(UnitCubeProblem):
    """Serves a recorded run's values in order; ``batch`` and ``is_bound`` are logged columns."""

    def __init__(self, name: str, dim: int, instance: int, problem_id: int | None) -> None:
        super().__init__(name, dim, instance, problem_id)
        self.batch = 0.0
        self.is_bound = 0.0
        self._run: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._i = 0

    def play(self, U: np.ndarray, values: np.ndarray, batch: np.ndarray,
             is_bound: np.ndarray) -> None:
        self._run, self._i = (values, batch, is_bound), 0
        try:
            super().__call__(U)
        finally:
            self._run = None

    def evaluate(self, x) -> float:
        if self._run is None:  # only ``play`` calls the problem
            raise RuntimeError("a replay is evaluated only through play()")
        values, batch, is_bound = self._run
        i = self._i
        self._i += 1
        # read by the logger's watched properties right after this evaluation
        self.batch, self.is_bound = float(batch[i]), float(is_bound[i])
        return float(values[i])


class _RunInfo:
    """Holds a run's attributes as Python floats for ``ioh``'s ``add_run_attributes``."""


def _text(v: Any) -> str:
    if v is None:
        return "null"
    if isinstance(v, (bool, np.bool_)):
        return "True" if v else "False"
    if isinstance(v, (Integral, np.integer)):
        return str(int(v))
    if isinstance(v, (Real, np.floating)):
        return repr(float(v))
    if isinstance(v, str):
        return v
    if isinstance(v, (list, tuple, np.ndarray)):
        return " ".join(_text(e) for e in v)
    return str(v)


def flat_attributes(mapping: Mapping[str, Any], prefix: str = "") -> dict[str, str]:
    """Nested settings as the flat text attributes of an IOHprofiler data set.

    Nested mappings become dotted names (``settings.n_nests``); sequences become their items
    separated by spaces (``"0.5 1.0"``); ``None`` becomes ``"null"``, booleans ``"True"`` /
    ``"False"``, floats their shortest round-trip text (``"inf"`` for an infinity). Flat,
    scalar-looking text is what IOHanalyzer shows and ``iohinspector`` turns into typed columns.

    Parameters
    ----------
    mapping : mapping of str
        The settings.
    prefix : str
        Put before every name, e.g. ``"setting."``.

    Returns
    -------
    dict of str to str
        The flat attributes.

    Raises
    ------
    ValueError
        If ``mapping`` is not a mapping or a name is not a non-empty str.
    """
    if not isinstance(mapping, Mapping):
        raise ValueError(f"mapping must be a mapping, got {type(mapping).__name__}")
    out: dict[str, str] = {}
    for k, v in mapping.items():
        if not isinstance(k, str) or not k:
            raise ValueError(f"attribute names must be non-empty str, got {k!r}")
        if isinstance(v, Mapping):
            out.update(flat_attributes(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = _text(v)
    return out


def tuner_attributes(tuner: str, settings: Mapping[str, Any], budget: int,
                     **extra: Any) -> dict[str, str]:
    """Make the attributes that say how a tuner's runs were made (for ``log_runs``).

    Parameters
    ----------
    tuner : str
        Registry name of the tuner.
    settings : mapping
        Its full settings (``tuners.Tuner.settings``), as ``setting.<name>``.
    budget : int
        Objective evaluations per run.
    **extra
        Further attributes (e.g. ``early_stop=True``).

    Returns
    -------
    dict of str to str
        ``tuner``, ``budget``, the settings as ``setting.<name>`` and ``extra``, as text.

    Raises
    ------
    ValueError
        If ``tuner`` is not a non-empty str or ``budget`` not an integer >= 1.
    """
    if not isinstance(tuner, str) or not tuner:
        raise ValueError(f"tuner must be a non-empty str, got {tuner!r}")
    if isinstance(budget, bool) or not isinstance(budget, Integral) or budget < 1:
        raise ValueError(f"budget must be an integer >= 1 (evaluations), got {budget!r}")
    more = flat_attributes(extra)
    clash = sorted(k for k in more if k in ("tuner", "budget") or k.startswith("setting."))
    if clash:
        raise ValueError(f"extra must not name tuner, budget or setting.*, got {clash}")
    return {"tuner": tuner, "budget": str(int(budget)),
            **flat_attributes(settings, "setting."), **more}


def _escaped(s: str) -> str:
    # ioh writes attribute and algorithm texts between quotes without escaping them: escape
    # here, so that the JSON file stays valid and reads back as ``s``.
    return json.dumps(s)[1:-1]


def _check_attributes(attributes) -> dict[str, str]:
    if attributes is None:
        return {}
    if not isinstance(attributes, Mapping):
        raise ValueError(f"attributes must be a mapping of str to str (see flat_attributes), "
                         f"got {type(attributes).__name__}")
    for k, v in attributes.items():
        if not isinstance(k, str) or not k:
            raise ValueError(f"attributes: names must be non-empty str, got {k!r}")
        if k in RESERVED_ATTRIBUTES:
            raise ValueError(f"attributes: {k!r} is a column iohinspector makes itself; "
                             f"reserved: {list(RESERVED_ATTRIBUTES)}")
        if not isinstance(v, str):
            raise ValueError(f"attributes[{k!r}] must be a str (see flat_attributes), got "
                             f"{type(v).__name__}")
    return dict(attributes)


def _check_run_attributes(run_attributes, n: int) -> list[dict[str, float]]:
    if run_attributes is None:
        return [{} for _ in range(n)]
    if isinstance(run_attributes, (str, Mapping)) or not isinstance(run_attributes, Sequence) \
            or len(run_attributes) != n:
        raise ValueError(f"run_attributes must be a sequence of {n} mappings (one per history), "
                         f"got {run_attributes!r}")
    out = []
    keys = None
    for i, ra in enumerate(run_attributes):
        if not isinstance(ra, Mapping):
            raise ValueError(f"run_attributes[{i}] must be a mapping of str to number, got "
                             f"{type(ra).__name__}")
        if keys is None:
            keys = list(ra)
        elif list(ra) != keys:
            raise ValueError(f"run_attributes[{i}] has the names {list(ra)}, run_attributes[0] "
                             f"{keys}: every run needs the same")
        row = {}
        for k, v in ra.items():
            _check_name(f"run_attributes[{i}] name", k)
            if k in RESERVED_ATTRIBUTES:
                raise ValueError(f"run_attributes[{i}]: {k!r} is reserved: "
                                 f"{list(RESERVED_ATTRIBUTES)}")
            if isinstance(v, bool) or not isinstance(v, Real) or not math.isfinite(v):
                raise ValueError(f"run_attributes[{i}][{k!r}] must be a finite number (ioh "
                                 f"stores run attributes as float64), got {v!r}")
            row[k] = float(v)
        out.append(row)
    return out


def log_runs(folder: str | Path, histories: Sequence[History], space: Space, *,
             problem: str, algorithm: str, algorithm_info: str = "",
             problem_id: int | None = None, instance: int = 1,
             attributes: Mapping[str, str] | None = None,
             run_attributes: Sequence[Mapping[str, float]] | None = None,
             store_positions: bool = False, overwrite: bool = False) -> Path:
    """Write runs of one algorithm on one problem as an IOHprofiler data set.

    Every evaluation of every history is logged, in order, with ``ioh``'s ``Analyzer``
    (trigger ``ALWAYS``): ``folder/IOHprofiler_f<id>_<problem>.json`` (algorithm, attributes,
    one entry per run with its evaluations, best point and run attributes) and
    ``folder/data_f<id>_<problem>/IOHprofiler_f<id>_DIM<d>.dat`` (one block per run, header
    ``evaluations raw_y raw_y_exact batch is_bound`` and, with ``store_positions``, ``x0 ..``).
    The values are ``History.true_fun`` (bound values as ``+inf``, written ``None``),
    minimised. The data set is written into a temporary folder beside ``folder`` and renamed
    into place, so a reader never sees half of it.

    Parameters
    ----------
    folder : path
        The data set's folder (one per algorithm, as IOHanalyzer expects).
    histories : sequence of History
        The runs, e.g. one per seed; each becomes an ``ioh`` run, in this order.
    space : Space
        The space the runs searched; points are logged in its unit cube.
    problem : str
        Problem name (letters, digits, ``. _ + -``), as of ``SpaceProblem``.
    algorithm : str
        Algorithm name, e.g. the tuner's registry name.
    algorithm_info : str
        Free text about the algorithm (its settings).
    problem_id : int, optional
        ``ioh`` function id; default ``stable_problem_id`` of ``problem``.
    instance : int
        ``ioh`` instance id of every run (>= 1).
    attributes : mapping of str to str, optional
        Experiment attributes, constant over the runs (see ``flat_attributes`` and
        ``tuner_attributes``).
    run_attributes : sequence of mapping of str to float, optional
        Per run, e.g. ``{"seed": 0}``; the same names for every run (``ioh`` stores floats).
    store_positions : bool
        Also log every point (unit cube; ``ioh`` writes six decimals).
    overwrite : bool
        Replace an existing ``folder``; without it one is refused.

    Returns
    -------
    Path
        ``folder``.

    Raises
    ------
    ValueError
        Before anything is written: ``folder`` exists (without ``overwrite``) or is not in a
        writable folder; a history that is not a ``History``, of another dimension, or
        with no finite value (IOHprofiler's format has no place for such a run); bad names,
        attributes or ids.
    """
    folder = Path(folder)
    if isinstance(histories, (History, str)) or not isinstance(histories, Sequence) \
            or len(histories) == 0:
        raise ValueError("histories must be a non-empty sequence of tuners.History, got "
                         f"{type(histories).__name__}")
    if not isinstance(space, Space):
        raise ValueError(f"space must be a tuners.Space, got {type(space).__name__}")
    for i, h in enumerate(histories):
        if not isinstance(h, History):
            raise ValueError(f"histories[{i}] must be a tuners.History, got {type(h).__name__}")
        if h.x.ndim != 2 or h.x.shape[1] != space.dim or len(h) == 0:
            raise ValueError(f"histories[{i}] has points of shape {h.x.shape}; space has "
                             f"{space.dim} dimensions (and a run needs an evaluation)")
        if not np.isfinite(h.true_fun()).any():
            raise ValueError(f"histories[{i}] has no finite value: an IOHprofiler run needs "
                             "one (ioh drops a run without a best point)")
    _check_name("problem", problem)
    for what, s in (("algorithm", algorithm), ("algorithm_info", algorithm_info)):
        if not isinstance(s, str) or (what == "algorithm" and not s):
            raise ValueError(f"{what} must be a{' non-empty' if what == 'algorithm' else ''} "
                             f"str, got {s!r}")
    attrs = _check_attributes(attributes)
    runs = _check_run_attributes(run_attributes, len(histories))
    instance = _check_instance(instance)
    problem_id = stable_problem_id(problem) if problem_id is None else _check_id(problem_id)
    if not isinstance(store_positions, bool):
        raise ValueError(f"store_positions must be a bool, got {store_positions!r}")
    if folder.exists() and not overwrite:
        raise ValueError(f"folder {folder} already exists; pass overwrite=True (--overwrite) "
                         "to replace it, or choose another")
    parent = folder.parent
    parent.mkdir(parents=True, exist_ok=True)
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ValueError(f"folder {folder}: {parent} is not a writable folder")

    tmp = parent / f".{folder.name}.ioh-tmp-{os.getpid()}"
    if tmp.exists():
        shutil.rmtree(tmp)
    replay = _Replay(problem, space.dim, instance, problem_id)
    exact = ioh.logger.property.RawY("raw_y_exact", "{:.17g}")  # must outlive the logger
    logger = ioh.logger.Analyzer(
        triggers=[ioh.logger.trigger.ALWAYS], additional_properties=[exact],
        root=str(parent), folder_name=tmp.name, algorithm_name=_escaped(algorithm),
        algorithm_info=_escaped(algorithm_info), store_positions=store_positions)
    info = _RunInfo()
    try:
        try:
            for k, v in attrs.items():
                logger.add_experiment_attribute(_escaped(k), _escaped(v))
            names = list(runs[0])
            for k in names:
                setattr(info, k, 0.0)
            if names:
                logger.add_run_attributes(info, names)
            logger.watch(replay, ["batch", "is_bound"])
            replay.attach_logger(logger)
            for h, ra in zip(histories, runs, strict=True):
                for k, value in ra.items():
                    setattr(info, k, value)
                replay.play(space.to_unit(h.x), h.true_fun(), h.batch, h.is_bound)
                replay.reset()  # ends the run: ioh writes its entry with the run attributes
        finally:
            logger.close()  # also on failure: no open file is left in the temporary folder
            replay.detach_logger()
        if folder.exists():
            shutil.rmtree(folder) if folder.is_dir() else folder.unlink()
        tmp.replace(folder)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return folder
