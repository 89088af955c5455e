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
continuous world) must be asked for explicitly.
"""

from __future__ import annotations

import numbers

import numpy as np

from fohflc_gym.controllers import TIMINGS

__all__ = ["DEFAULT_TORQUE_LIMIT", "MULTIPLE_RTOL", "array", "control_dt", "multiple_of",
           "real", "sim_dt", "timing", "torque_limit", "weights"]

#: Default joint-torque limit [N m]: actions (env) and controller outputs (evaluator, policies)
#: are clipped to +-DEFAULT_TORQUE_LIMIT unless another limit, or ``np.inf``, is passed.
DEFAULT_TORQUE_LIMIT = 20.0

#: Relative tolerance of "a whole multiple of": ``value / step`` may differ from an integer by
#: this much times that integer (floating-point rounding of e.g. 1e-3 / 1e-4), no more.
MULTIPLE_RTOL = 1e-9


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


def real(name: str, value, *, low: float | None = None, high: float | None = None,
         allow_inf: bool = False, strict_low: bool = True, strict_high: bool = False,
         unit: str = "") -> float:
    """A real number within a range, as a ``float``.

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
    """An array of real numbers, as a new float64 array.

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
        float64, a copy.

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
    """The whole number ``k >= 1`` with ``value = k * step``.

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
    """An RK4 step [s]: a finite number > 0 that divides ``duration`` into whole steps."""
    v = real("sim_dt", value, low=0.0, unit="s")
    n = duration / v
    if abs(n - round(n)) > MULTIPLE_RTOL * n or round(n) < 1:
        raise ValueError(f"sim_dt must be a step that divides the episode duration "
                         f"({_fmt(duration)} s) into whole steps, got {value!r}")
    return v


def control_dt(value, sim_dt: float, name: str = "control_dt") -> tuple[float, int]:
    """A control period [s] and its number of RK4 steps ``n_sub >= 1``.

    ``value`` must be a whole multiple of ``sim_dt`` (see `multiple_of`).
    """
    n_sub = multiple_of(name, value, sim_dt, "sim_dt")
    return float(value), n_sub


def torque_limit(value) -> float:
    """A torque limit [N m]: a number > 0, or ``inf`` for no limit."""
    return real("torque_limit", value, low=0.0, allow_inf=True, unit="N m")


def weights(value) -> tuple[float, float]:
    """COF weights (w1, w2) of eq. 13: two finite numbers >= 0, not both 0."""
    what = "two finite numbers >= 0, not both 0"
    w = array("weights", value, what=what)
    if w.shape != (2,) or np.any(w < 0) or not np.any(w > 0):
        raise ValueError(f"weights must be {what}, got {value!r}")
    return float(w[0]), float(w[1])


def timing(value) -> str:
    """One of `fohflc_gym.controllers.TIMINGS` (``"continuous"``, ``"sampled"``)."""
    if not isinstance(value, str) or value not in TIMINGS:
        raise ValueError(f"timing must be one of {TIMINGS}, got {value!r}")
    return value
