"""Checks of user-supplied settings, shared by the arm envs, the evaluator and the policies.

Every public entry point that takes a number (an env keyword, an ``evaluate`` keyword, a policy
constructor argument) checks it here, once, before any work starts. The checks refuse what
Python or NumPy would otherwise coerce silently: ``str`` (``float("5")`` is 5), ``complex``
(NumPy drops the imaginary part), ``None`` (NaN in a float array), ``bool`` (``True`` is 1)
and NaN (every comparison with it is false, so a NaN bound switches a check off). Errors are
``ValueError("<param> must be <what is allowed>, got <value>")``.

This module also holds `DEFAULT_TORQUE_LIMIT`, the one default torque limit of the
project: the env's action bound and the default of ``evaluate``, ``evaluate_batch``,
``run_packed`` and the FOHFLC, IOHFLC and PID policies. ``np.inf`` (no limit, the paper's
continuous world) must be asked for explicitly; and `MAX_MEMORY_SAMPLES`, the cap on the
settings whose memory grows with their value (a measurement delay, a Grünwald–Letnikov memory).

It imports nothing of the project, so that every module (the plant, the fractional operators,
the controller kinds) can use it without an import cycle.
"""

from __future__ import annotations

import numbers
from pathlib import Path

import numpy as np

__all__ = ["DEFAULT_TORQUE_LIMIT", "MAX_MEMORY_SAMPLES", "MULTIPLE_RTOL", "TIMINGS", "array",
           "control_dt", "control_dt_for_timing", "delay_within_episode", "existing_file",
           "is_real", "memory_samples", "multiple_of", "real", "sim_dt", "timing", "torque_limit",
           "weights"]

#: The controller timings (docs/design.md): the one owner of the names, here so that this
#: module imports nothing of the project and every module may use it.
TIMINGS = ("continuous", "sampled")

#: Default joint-torque limit [N m]: actions (env) and controller outputs (evaluator, policies)
#: are clipped to +-DEFAULT_TORQUE_LIMIT unless another limit, or ``np.inf``, is passed.
DEFAULT_TORQUE_LIMIT = 20.0

#: Relative tolerance of "a whole multiple of": ``value / step`` may differ from an integer by
#: this much times that integer (floating-point rounding of e.g. 1e-3 / 1e-4), no more.
MULTIPLE_RTOL = 1e-9

#: Cap on a memory counted in samples: a measurement delay in control periods
#: (`fohflc_gym.deployment.Deployment`'s ``delay``) and a Grünwald–Letnikov memory
#: (`fohflc_gym.control.options.OperatorOptions`' ``gl_memory``). 100,000 samples are 2.5 times
#: the paper's whole episode at the finest control period (4 s / 1e-4 s = 40,000 samples), so
#: no meaningful setting is refused; the buffers they size stay small (a delay's ring buffer
#: 3.2 MB per arm, a GL operator's weights and past inputs about 4 MB) and a GL operator's work
#: per sample, which grows with its memory, stays bounded. Without the cap a delay or a memory
#: of 1e6 s at 1e-3 s asked for a 30 GB buffer and ended in a MemoryError or a SystemError.
MAX_MEMORY_SAMPLES = 100_000


def _fmt(x: float) -> str:
    return f"{x:g}"


def _describe(low, high, allow_inf, strict_low, strict_high, unit) -> str:
    what = "a number" if allow_inf else "a finite number"
    if low is not None and high is not None:
        what += (f" in {'(' if strict_low else '['}{_fmt(low)}, "
                 f"{_fmt(high)}{')' if strict_high else ']'}")
    elif low is not None:
        what += f" {'>' if strict_low else '>='} {_fmt(low)}"
    elif high is not None:
        what += f" {'<' if strict_high else '<='} {_fmt(high)}"
    if unit:
        what += f" {unit}"
    if allow_inf:
        what += " or inf"
    return what


def _is_real_scalar(v) -> bool:
    if isinstance(v, np.ndarray) and v.ndim == 0:
        v = v[()]
    return isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_))


def is_real(value) -> bool:
    """Tell whether ``value`` is a real number.

    Parameters
    ----------
    value : object
        What the caller passed.

    Returns
    -------
    bool
        True for ``int``, ``float``, NumPy integer or floating, or a 0-d array of one; False
        for ``str``, ``bytes``, ``complex``, ``None``, ``bool`` and anything else.
    """
    return _is_real_scalar(value)


def real(name: str, value, *, low: float | None = None, high: float | None = None,
         allow_inf: bool = False, strict_low: bool = True, strict_high: bool = False,
         unit: str = "") -> float:
    """Check a real number within a range, and return it as a ``float``.

    Parameters
    ----------
    name : str
        The parameter's name, used in the error message.
    value : object
        What the caller passed. ``int``, ``float``, NumPy integer and floating scalars (and 0-d
        arrays of them) are accepted; ``str``, ``bytes``, ``complex``, ``None`` and ``bool``
        are not.
    low, high : float, optional
        Bounds of the allowed range (``None``: unbounded on that side).
    allow_inf : bool
        Accept +-inf (if the bounds do).
    strict_low : bool
        ``value > low`` if true, ``value >= low`` otherwise.
    strict_high : bool
        ``value < high`` if true, ``value <= high`` otherwise.
    unit : str
        Unit named in the error message (e.g. ``"s"``).

    Returns
    -------
    float
        ``value``.

    Raises
    ------
    ValueError
        ``"<name> must be <allowed range>, got <value>"`` for anything else, NaN included.
    """
    what = _describe(low, high, allow_inf, strict_low, strict_high, unit)
    if not _is_real_scalar(value):
        raise ValueError(f"{name} must be {what}, got {value!r}")
    v = float(value)
    ok = not np.isnan(v) and (allow_inf or np.isfinite(v))
    if ok and low is not None:
        ok = v > low if strict_low else v >= low
    if ok and high is not None:
        ok = v < high if strict_high else v <= high
    if not ok:
        raise ValueError(f"{name} must be {what}, got {value!r}")
    return v


def _refuse_non_real(name: str, value, what: str) -> None:
    """Walk nested lists/tuples and refuse entries NumPy would coerce (bool, str, None...)."""
    if isinstance(value, (list, tuple)):
        for v in value:
            _refuse_non_real(name, v, what)
    elif isinstance(value, np.ndarray):
        if value.dtype.kind not in "iuf" and value.dtype != object:
            raise ValueError(f"{name} must be {what}, got an array of dtype {value.dtype}")
        if value.dtype == object:
            for v in value.ravel():
                _refuse_non_real(name, v, what)
    elif not _is_real_scalar(value):
        raise ValueError(f"{name} must be {what}, got {value!r} in it")


def array(name: str, value, *, shape: tuple | None = None, finite: bool = True,
          what: str | None = None) -> np.ndarray:
    """Check an array of real numbers, and return it as a new float64 array.

    Parameters
    ----------
    name : str
        The parameter's name, used in the error message.
    value : array_like
        Nested lists/tuples or an integer or floating array. Entries that are ``bool``,
        ``str``, ``bytes``, ``complex`` or ``None`` are refused, as are bool, string, complex
        and object arrays holding them.
    shape : tuple, optional
        Required shape (``None``: any).
    finite : bool
        Refuse NaN and inf entries.
    what : str, optional
        Description of what is allowed for the error message (default: "finite numbers").

    Returns
    -------
    numpy.ndarray
        A float64 copy.

    Raises
    ------
    ValueError
        ``"<name> must be <what>, got <value>"``.
    """
    what = what or ("finite numbers" if finite else "numbers")
    _refuse_non_real(name, value, what)
    try:
        a = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be {what}, got {value!r}") from None
    if shape is not None and a.shape != tuple(shape):
        raise ValueError(f"{name} must be {what} of shape {tuple(shape)}, got shape {a.shape}")
    if finite and not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be {what}, got {value!r}")
    return a


def multiple_of(name: str, value, step: float, step_name: str = "the step") -> int:
    """Return the whole number ``k >= 1`` with ``value = k * step``.

    Parameters
    ----------
    name : str
        The parameter's name, used in the error message.
    value : float
        A finite period > 0 [s].
    step : float
        The base period [s] (already validated).
    step_name : str
        How the message names ``step`` (e.g. ``"sim_dt"``).

    Returns
    -------
    int
        ``k``; ``value / step`` is within `MULTIPLE_RTOL` (relative) of it.

    Raises
    ------
    ValueError
        If ``value`` is not a finite number > 0 or not such a multiple (``1.5e-4`` of a
        ``1e-4`` step is refused, not rounded).
    """
    v = real(name, value, low=0.0, unit="s")
    ratio = v / step
    k = int(round(ratio))
    if k < 1 or abs(ratio - k) > MULTIPLE_RTOL * k:
        raise ValueError(f"{name} must be a whole multiple (>= 1) of {step_name} "
                         f"({_fmt(step)} s), got {value!r}")
    return k


def sim_dt(value, duration: float) -> float:
    """Check an RK4 step: a finite number > 0 that divides ``duration`` into whole steps.

    Parameters
    ----------
    value : object
        What the caller passed.
    duration : float
        Episode duration [s].

    Returns
    -------
    float
        The step [s].

    Raises
    ------
    ValueError
        If ``value`` is not such a step.
    """
    v = real("sim_dt", value, low=0.0, unit="s")
    n = duration / v
    if abs(n - round(n)) > MULTIPLE_RTOL * n or round(n) < 1:
        raise ValueError(f"sim_dt must be a step that divides the episode duration "
                         f"({_fmt(duration)} s) into whole steps, got {value!r}")
    return v


def control_dt(value, sim_dt: float, name: str = "control_dt") -> tuple[float, int]:
    """Check a control period and count its RK4 steps.

    ``value`` must be a whole multiple of ``sim_dt`` (see `multiple_of`).

    Parameters
    ----------
    value : object
        What the caller passed.
    sim_dt : float
        The RK4 step [s].
    name : str
        The parameter's name, used in the error message.

    Returns
    -------
    control_dt : float
        The period [s].
    n_sub : int
        RK4 steps per period, >= 1.

    Raises
    ------
    ValueError
        If ``value`` is not a whole multiple (>= 1) of ``sim_dt``.
    """
    n_sub = multiple_of(name, value, sim_dt, "sim_dt")
    return float(value), n_sub


def torque_limit(value) -> float:
    """Check a torque limit: a number > 0, or ``inf`` for no limit.

    Parameters
    ----------
    value : object
        What the caller passed.

    Returns
    -------
    float
        The limit [N m].

    Raises
    ------
    ValueError
        If ``value`` is not a number > 0 (NaN included).
    """
    return real("torque_limit", value, low=0.0, allow_inf=True, unit="N m")


def weights(value) -> tuple[float, float]:
    """Check the COF weights (w1, w2) of eq. 13: two finite numbers >= 0, not both 0.

    Parameters
    ----------
    value : object
        What the caller passed.

    Returns
    -------
    tuple of float
        ``(w1, w2)``.

    Raises
    ------
    ValueError
        If ``value`` is not two such numbers.
    """
    what = "two finite numbers >= 0, not both 0"
    w = array("weights", value, what=what)
    if w.shape != (2,) or np.any(w < 0) or not np.any(w > 0):
        raise ValueError(f"weights must be {what}, got {value!r}")
    return float(w[0]), float(w[1])


def timing(value) -> str:
    """Check a timing: one of `TIMINGS` (``"continuous"``, ``"sampled"``).

    Parameters
    ----------
    value : object
        What the caller passed.

    Returns
    -------
    str
        ``value``.

    Raises
    ------
    ValueError
        If ``value`` is not one of `TIMINGS`.
    """
    if not isinstance(value, str) or value not in TIMINGS:
        raise ValueError(f"timing must be one of {TIMINGS}, got {value!r}")
    return value


def control_dt_for_timing(timing: str, control_dt, name: str = "control_dt") -> None:
    """Refuse a control period given with continuous timing, where nothing would use it.

    In ``continuous`` timing the controller is integrated inside the ODE at ``sim_dt`` and has
    no sample period, so a ``control_dt`` given with it was ignored without a word:
    ``evaluate(policy, control_dt=1e-3)`` (``timing="sampled"`` forgotten) reported the
    continuous loop as if it were the sampled one. The project's rule, for the evaluator, the
    tuning objective, ``GainTuning-v0`` and ``fohflc tune`` alike (as for the deployment
    conditions and the Grünwald–Letnikov discretisation): an error, not a warning. ``None``,
    every default, means "not given".

    Parameters
    ----------
    timing : str
        ``"continuous"`` or ``"sampled"`` (already checked).
    control_dt : float or None
        What the caller passed.
    name : str
        How the message names it (``"--control-dt"`` on the command line).

    Raises
    ------
    ValueError
        ``control_dt`` is not None and ``timing`` is ``"continuous"``.
    """
    if timing == "continuous" and control_dt is not None:
        raise ValueError(f"{name} is for timing 'sampled': continuous timing has no control "
                         f"period (the controller is integrated inside the ODE at sim_dt), so "
                         f"{name} = {control_dt!r} would be ignored; drop it, or use timing "
                         f"'sampled'")


def memory_samples(name: str, value: float, period: float, period_name: str = "control_dt",
                   cap: int = MAX_MEMORY_SAMPLES) -> int:
    """Return the samples ``round(value / period)`` of a memory, if it is within the cap.

    Parameters
    ----------
    name : str
        The parameter's name, used in the error message (``"delay"``, ``"gl_memory"``).
    value : float
        The memory [s], a finite number >= 0 (already checked).
    period : float
        The sample period [s] it is counted in (already checked).
    period_name : str
        How the message names ``period``.
    cap : int
        The largest number of samples allowed (default `MAX_MEMORY_SAMPLES`).

    Returns
    -------
    int
        ``round(value / period)``.

    Raises
    ------
    ValueError
        ``"<name> must be at most <cap> samples of <period_name> (<cap * period> s ...), got
        <value> s (<n> samples) ..."``.
    """
    ratio = value / period
    if not ratio <= cap + 0.5:  # also a ratio that overflowed to inf
        raise ValueError(f"{name} must be at most {cap} samples of {period_name} "
                         f"({_fmt(cap * period)} s at {period_name} = {_fmt(period)} s), got "
                         f"{value!r} s ({ratio:.4g} samples); the cap "
                         f"(fohflc_gym.validation.MAX_MEMORY_SAMPLES) bounds the memory and the "
                         f"work it takes")
    return int(round(ratio))


def delay_within_episode(delay_samples: int, n_samples: int, control_dt: float | None = None,
                         name: str = "delay") -> None:
    """Refuse a measurement delay as long as the episode or longer.

    A controller delayed by ``d`` samples sees, at sample ``k``, the measurement of sample
    ``k - d`` (the first one while ``k < d``, `fohflc_gym.engine.measure`). With ``d`` at
    least the episode's number of samples it sees the initial state throughout, and the run
    reports a result of a loop that was never closed; the delay cap
    (`MAX_MEMORY_SAMPLES`) alone let that through for any episode shorter than the cap. To be
    called once, before any work starts, wherever both the control period and the episode's
    duration are known (the arm envs, the evaluator, the tuning objective).

    Parameters
    ----------
    delay_samples : int
        The delay in control periods (`fohflc_gym.deployment.Deployment.delay_samples`).
    n_samples : int
        The episode's number of control samples (duration / control period).
    control_dt : float, optional
        The control period [s], to state both in seconds in the message.
    name : str
        How the message names the delay (``"--delay"`` on the command line).

    Raises
    ------
    ValueError
        ``delay_samples >= n_samples``: ``"<name> must be shorter than the episode ..."``.
    """
    if delay_samples < n_samples:
        return
    if control_dt is None:
        got, episode = f"{delay_samples} samples", f"{n_samples} samples"
    else:
        got = (f"{_fmt(delay_samples * control_dt)} s ({delay_samples} samples of "
               f"{_fmt(control_dt)} s)")
        episode = f"{_fmt(n_samples * control_dt)} s, {n_samples} samples"
    raise ValueError(f"{name} must be shorter than the episode ({episode}), got {got}: the "
                     f"controller would see only the initial measurement")


def existing_file(what: str, path) -> Path:
    """Check that ``path`` names an existing file (not a folder), and return it as a `pathlib.Path`.

    Parameters
    ----------
    what : str
        What the file is, for the message (``"policy file"``, ``"gains file"``).
    path : str or os.PathLike
        What the caller passed.

    Returns
    -------
    pathlib.Path
        The file.

    Raises
    ------
    ValueError
        ``path`` is not a path, does not exist, or is a folder (the message then names the
        ``.zip`` files in it, if it is a policy's and holds some).
    """
    if not isinstance(path, (str, Path)) or str(path) == "":
        raise ValueError(f"{what} must be a path, got {path!r}")
    p = Path(path)
    if p.is_dir():
        zips = sorted(q.name for q in p.glob("*.zip")) if "policy" in what else []
        hint = f" (it holds {', '.join(zips[:3])}: pass one of them, e.g. {p / zips[0]})" \
            if zips else ""
        raise ValueError(f"{what} {p} is a folder, not a file{hint}")
    if not p.is_file():
        raise ValueError(f"{what} {p} does not exist")
    return p
