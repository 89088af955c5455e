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
    """Convert what an objective returned to float64 values (the shape is the caller's to check).

    Raises
    ------
    ValueError
        ``out`` holds strings, bools, complex numbers or ``None`` (a failed point is NaN, which
        counts as +inf), or is not numbers at all.
    """
    return real_array("the values returned by the objective f", out,
                      "real numbers (NaN for a failed point)")


def short(value, limit: int = 60) -> str:
    """Return ``repr(value)`` cut to about ``limit`` characters (arrays printed compactly)."""
    if isinstance(value, np.ndarray):
        text = np.array2string(value, precision=6, separator=", ", threshold=8)
    else:
        text = repr(value)
    return text if len(text) <= limit else text[:limit - 3] + "..."


class _Absent:
    def __repr__(self) -> str:
        return "absent"


_ABSENT = _Absent()


def _differing(old, new, path: str) -> list[tuple[str, object, object]]:
    """List the leaves where two JSON-like values differ, as ``(path, old, new)``."""
    if isinstance(old, dict) and isinstance(new, dict):
        out: list[tuple[str, object, object]] = []
        for k in list(old) + [k for k in new if k not in old]:
            out += _differing(old.get(k, _ABSENT), new.get(k, _ABSENT), f"{path}.{k}")
        return out
    if (isinstance(old, list) and isinstance(new, list) and len(old) == len(new)
            and len(old) > 0):
        out = []
        for i, (a, b) in enumerate(zip(old, new, strict=True)):
            out += _differing(a, b, f"{path}[{i}]")
        return out
    return [] if old == new else [(path, old, new)]


def difference(old, new, name: str, most: int = 3) -> str:
    """Say in one line where ``old`` (recorded) and ``new`` (this run) differ.

    A checkpoint's settings, space or objective description is a nested dict of up to a few
    kilobytes; a refusal names the differing keys and both values, cut short, not the dicts.
    """
    diffs = _differing(old, new, name) or [(name, old, new)]
    parts = [f"{p} {short(a)} (checkpoint) vs {short(b)} (this run)" for p, a, b in diffs[:most]]
    more = f"; and {len(diffs) - most} more" if len(diffs) > most else ""
    return "; ".join(parts) + more
