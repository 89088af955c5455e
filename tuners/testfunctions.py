"""Batched test functions, ``f(X: (n, d)) -> (n,)``, for tuners and their tests.

Module-level functions, so that they pickle for process pools and Dask workers. They use basic
arithmetic and scalar libm calls only (`tuners._portable`), so their values, and therefore
a seeded tuner's whole run on them, are the same bits on every CPU.
"""

from __future__ import annotations

import numpy as np

from tuners import _portable

__all__ = ["FUNCTIONS", "rastrigin", "rosenbrock", "sphere"]


def _rows(X) -> np.ndarray:
    X = np.asarray(X, dtype=np.float64)
    if X.ndim != 2:
        raise ValueError(f"X must have shape (n, d), got {X.shape}")
    return X


def sphere(X) -> np.ndarray:
    """Compute the sphere function ``sum x_i^2``; minimum 0 at the origin.

    Parameters
    ----------
    X : array_like, shape (n, d)
        Points.

    Returns
    -------
    ndarray, shape (n,)
        The values.

    Raises
    ------
    ValueError
        If ``X`` is not two-dimensional.
    """
    X = _rows(X)
    return np.sum(X * X, axis=1)


def rosenbrock(X) -> np.ndarray:
    """Compute Rosenbrock's ``sum 100 (x_{i+1} - x_i^2)^2 + (1 - x_i)^2``; minimum 0 at (1, ..., 1).

    Parameters
    ----------
    X : array_like, shape (n, d)
        Points.

    Returns
    -------
    ndarray, shape (n,)
        The values.

    Raises
    ------
    ValueError
        If ``X`` is not two-dimensional.
    """
    X = _rows(X)
    a, b = X[:, :-1], X[:, 1:]
    return np.sum(100.0 * (b - a * a) ** 2 + (1.0 - a) ** 2, axis=1)


def rastrigin(X) -> np.ndarray:
    """Compute Rastrigin's ``10 d + sum x_i^2 - 10 cos(2 pi x_i)``; minimum 0 at the origin.

    It has about 10^d local minima.

    Parameters
    ----------
    X : array_like, shape (n, d)
        Points.

    Returns
    -------
    ndarray, shape (n,)
        The values.

    Raises
    ------
    ValueError
        If ``X`` is not two-dimensional.
    """
    X = _rows(X)
    return 10.0 * X.shape[1] + np.sum(X * X - 10.0 * _portable.cos(2 * np.pi * X), axis=1)


FUNCTIONS = {"sphere": sphere, "rosenbrock": rosenbrock, "rastrigin": rastrigin}
