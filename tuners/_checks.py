"""Validation of tuner settings: a ValueError that names the setting and what it may be."""

from __future__ import annotations

import math
from numbers import Integral, Real

import numpy as np


def integer(name: str, value, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, Integral) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def real(name: str, value, low: float, high: float, *, low_open: bool = False,
         high_open: bool = False) -> float:
    ok = isinstance(value, Real) and not isinstance(value, bool) and math.isfinite(value)
    if ok:
        ok = (value > low if low_open else value >= low) and (
            value < high if high_open else value <= high)
    if not ok:
        lo, hi = ("(" if low_open else "["), (")" if high_open else "]")
        raise ValueError(f"{name} must be a number in {lo}{low}, {high}{hi}, got {value!r}")
    return float(value)


def choice(name: str, value, allowed: tuple) -> str:
    if value not in allowed:
        raise ValueError(f"{name} must be one of {list(allowed)}, got {value!r}")
    return value


def _refuse_non_real(name: str, value, what: str) -> None:
    """Walk nested lists/tuples and object arrays; refuse what NumPy would coerce silently."""
    if isinstance(value, (list, tuple)):
        for v in value:
            _refuse_non_real(name, v, what)
    elif isinstance(value, np.ndarray):
        if value.dtype == object:
            for v in value.ravel():
                _refuse_non_real(name, v, what)
        elif value.dtype.kind not in "iuf":
            raise ValueError(f"{name} must be {what}, got an array of dtype {value.dtype}")
    else:
        v = value[()] if isinstance(value, np.ndarray) else value
        if not isinstance(v, Real) or isinstance(v, (bool, np.bool_)):
            raise ValueError(f"{name} must be {what}, got {value!r} in it")


def real_array(name: str, value, what: str = "real numbers") -> np.ndarray:
    """``value`` as a new float64 array, refusing entries that are not real numbers.

    ``str`` (``float("1")`` is 1), ``bool`` (``True`` is 1), ``complex`` (NumPy drops the
    imaginary part with only a warning) and ``None`` (NaN), alone, nested in lists or in arrays
    of those dtypes, raise ``ValueError("<name> must be <what>, got ...")``; NaN and inf pass
    (the caller decides about them). The tuners' copy of `fohflc_gym.validation.array`: this
    layer imports nothing of the project.
    """
    _refuse_non_real(name, value, what)
    try:
        return np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be {what}, got {value!r}") from None


def objective_values(out) -> np.ndarray:
    """What an objective returned, as float64 values (the shape is the caller's to check).

    Raises
    ------
    ValueError
        ``out`` holds strings, bools, complex numbers or ``None`` (a failed point is NaN, which
        counts as +inf), or is not numbers at all.
    """
    return real_array("the values returned by the objective f", out,
                      "real numbers (NaN for a failed point)")
