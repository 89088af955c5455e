"""Transcendental functions that give the same bits on every x86-64 CPU.

numpy dispatches ``np.exp``, ``np.log``, ``np.log10``, ``np.power`` (non-integer exponents) and
friends to SIMD implementations chosen at run time. The AVX-512 ones differ in the last bit from
the AVX2 and scalar ones for a few percent of arguments, and a tuner's comparisons amplify such a
difference into another search path. The functions here apply Python's scalar `math`
functions (the C library's libm) element by element instead, which give the same result on every
machine with the same libm. Basic arithmetic (``+ - * /``, ``sqrt``) is exactly rounded in any
SIMD width and needs no such care; BLAS (``@``, ``np.dot``) does, and is not used on the tuners'
path either.

Each function takes array_like input and returns a float64 array of the broadcast shape, with
numpy's conventions for the special cases (``log(0) = -inf``, ``log(-1) = nan``, overflow gives
``inf``) instead of `math`'s exceptions. They are slow per element (about 0.1 us) and meant
for the small arrays of a tuner's bookkeeping (a population, a batch of points), not for an
objective's inner loop.
"""

from __future__ import annotations

import importlib
import math
import os

import numpy as np

__all__ = ["cos", "exp", "exp10", "kernels", "log", "log10", "numpy_simd_level", "pow"]


def numpy_simd_level() -> str | None:
    """Return the x86-64 ISA level whose kernels numpy dispatches to.

    ``"x86-64-v4"``: AVX-512, ``"x86-64-v3"``: AVX2 + FMA, after ``NPY_DISABLE_CPU_FEATURES``;
    None below v3 or on other architectures.
    """
    feats: dict[str, bool] = {}
    # a private module without stubs, so imported by name; numpy < 2 names it numpy.core
    for module in ("numpy._core._multiarray_umath", "numpy.core._multiarray_umath"):
        try:
            feats = importlib.import_module(module).__cpu_features__
            break
        except (ImportError, AttributeError):
            continue
    for level, keys in (("x86-64-v4", ("AVX512F", "AVX512_SKX")), ("x86-64-v3", ("AVX2", "FMA3"))):
        if feats and all(feats.get(k) for k in keys):
            return level
    return None


def kernels() -> dict[str, str | None]:
    """Describe the SIMD kernels this process computes with.

    As far as they change a non-portable result (BLAS, numpy's vectorised maths): numpy's ISA
    level and the variables that move numpy and OpenBLAS to other kernels. A checkpoint
    records it so that a resume on other kernels can say so.
    """
    return {"numpy_simd": numpy_simd_level(),
            "NPY_DISABLE_CPU_FEATURES": os.environ.get("NPY_DISABLE_CPU_FEATURES") or None,
            "OPENBLAS_CORETYPE": os.environ.get("OPENBLAS_CORETYPE") or None}

_INF = math.inf
_NAN = math.nan


def _map(fast, safe, *args) -> np.ndarray:
    """Map ``fast`` (a bare math function) over the broadcast arguments.

    Falls back to ``safe`` (its wrapper with numpy's special cases) if ``fast`` raises for
    some element. Both give the same bits where ``fast`` returns.
    """
    arrays = np.broadcast_arrays(*(np.asarray(a, dtype=np.float64) for a in args))
    shape = arrays[0].shape
    lists = [a.ravel().tolist() for a in arrays]
    try:
        values = list(map(fast, *lists))
    except (ValueError, OverflowError, ZeroDivisionError):
        values = list(map(safe, *lists))
    return np.array(values, dtype=np.float64).reshape(shape)


def _exp(v: float) -> float:
    try:
        return math.exp(v)
    except OverflowError:
        return _INF


def _log_of(fn):
    def f(v: float) -> float:
        if v > 0.0:
            return fn(v)
        if v == 0.0:
            return -_INF
        return _NAN  # negative or nan

    return f


_log = _log_of(math.log)
_log10 = _log_of(math.log10)


def _pow(x: float, y: float) -> float:
    try:
        return math.pow(x, y)
    except OverflowError:
        odd = float(y).is_integer() and int(y) % 2 == 1
        return -_INF if (x < 0.0 and odd) else _INF
    except ValueError:
        if x == 0.0:  # 0 ** negative
            odd = float(y).is_integer() and int(y) % 2 == 1
            return math.copysign(_INF, x) if odd else _INF
        return _NAN  # negative base, non-integer exponent


def _cos(v: float) -> float:
    try:
        return math.cos(v)
    except ValueError:  # +-inf
        return _NAN


def exp(x) -> np.ndarray:
    """``e ** x`` element-wise."""
    return _map(math.exp, _exp, x)


def log(x) -> np.ndarray:
    """Natural logarithm element-wise."""
    return _map(math.log, _log, x)


def log10(x) -> np.ndarray:
    """Base-10 logarithm element-wise."""
    return _map(math.log10, _log10, x)


def pow(x, y) -> np.ndarray:  # noqa: A001 - the name of the operation
    """``x ** y`` element-wise, broadcasting ``x`` against ``y``."""
    return _map(math.pow, _pow, x, y)


def exp10(x) -> np.ndarray:
    """``10 ** x`` element-wise (as ``pow(10, x)``)."""
    return _map(math.pow, _pow, 10.0, x)


def cos(x) -> np.ndarray:
    """Cosine element-wise."""
    return _map(math.cos, _cos, x)
