"""Mamdani fuzzy inference for the FOFLC and C-FOFLC controllers (paper section 3.3).

Conventions:

* Universe. Every variable (input 1 = scaled error, input 2 = scaled fractional rate of
  change of error, output = normalised control action) lives on the dimensionless universe
  ``[-1, 1]``. Inputs are saturated to ``[-1, 1]`` before fuzzification, so the caller's
  scaling gains (Kp, Kr) decide where saturation starts and the output gain (Ku) turns the
  result into N·m.
* Fuzzy sets. ``n`` triangles with 50 % overlap and evenly spaced peaks
  ``c_k = -1 + k·h``, ``h = 2 / (n - 1)``, ``k = 0 … n-1``, so the peaks include ±1 and the two
  end sets are half triangles on the universe. The sets form a partition of unity: any input
  belongs to at most two adjacent sets whose memberships sum to 1.
  FOFLC uses ``n = 7`` (`FOFLC_LABELS`), C-FOFLC uses ``n = 3`` (`CFOFLC_LABELS`).
* Rule base. ``rules[i, j]`` is the index of the output set fired by "input 1 is set ``i``
  AND input 2 is set ``j``". The paper prints its tables with the error along the columns and
  the fractional rate of change of error along the rows, i.e. transposed with respect to this
  convention; both tables are symmetric, so the numbers are the same either way.
  Table 2 equals ``clip(i + j - 3, 0, 6)`` and Table 3 equals ``clip(i + j - 1, 0, 2)``.
* Inference. Mamdani: min for AND, min implication (each output set clipped at its rule
  strength), max aggregation, then the centroid of the aggregated output set on ``[-1, 1]``.

Exact centroid. The aggregated output set is piecewise linear, so its centroid has a closed form
and no sampled universe is needed. Because of the 50 % overlap, at most two sets per input are
active, so at most four rules fire; the clip level ``w_k`` of output set ``k`` is the max of the
strengths of its firing rules. On the interval ``[c_k, c_{k+1}]`` between adjacent output peaks
only sets ``k`` and ``k+1`` are non-zero; with ``u = (y - c_k) / h`` in ``[0, 1]``::

    mu(u) = max(g(u), r(u)),   g(u) = min(w_k, 1 - u),   r(u) = min(w_{k+1}, u).

``g`` is non-increasing and ``r`` non-decreasing, so ``mu = g`` left of a single crossover
``u*`` and ``mu = r`` right of it, where ``u* = 0.5`` if both levels are at least 0.5,
``u* = w_k`` if ``w_k <= w_{k+1}`` (and ``w_k < 0.5``), otherwise ``u* = 1 - w_{k+1}``.
Each of ``g`` and ``r`` has one more breakpoint (its clip point ``1 - w_k`` resp. ``w_{k+1}``),
so every interval splits into at most four linear pieces whose zeroth and first moments are
integrated exactly. Summing the moments over intervals gives the centroid to rounding error.

Properties (checked in ``tests/test_fuzzy.py``). Odd symmetry ``f(-a, -b) = -f(a, b)`` (to
rounding) for the paper's tables; outputs within `centroid_range`; agreement with scikit-fuzzy
on a 2401-point universe to ~1e-13 for inputs on that grid and to ~1e-6 (an O(dx^2) sampling
error of skfuzzy) off it. The output is monotone on the lattice of set peaks but NOT monotone in
between: an output set named by two adjacent rules gets the level ``max(mu_i(x), mu_{i+1}(x))``,
which dips to 0.5 halfway between two peaks, so e.g. the C-FOFLC output falls by 0.09 from
``(-0.5, -0.865)`` to ``(-0.135, -0.865)`` (0.03 at most for FOFLC). This is a property of
min-max Mamdani inference (scikit-fuzzy gives the same numbers), not of this implementation.

Performance. The scalar kernel `mamdani_centroid` is a ``numba.njit`` function that allocates
nothing, so it can be called from other compiled code (e.g. once per controller per RK4 stage of
a closed-loop simulation). `MamdaniFLC` wraps it for numpy arrays and also offers a scikit-fuzzy
backend and a sampled-universe backend for cross-checks.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import Any

import numba
import numpy as np

__all__ = [
    "BACKENDS",
    "CFOFLC_LABELS",
    "CFOFLC_RULES",
    "FOFLC_LABELS",
    "FOFLC_RULES",
    "MamdaniFLC",
    "centroid_range",
    "grid_centroid",
    "mamdani_centroid",
    "mamdani_centroid_batch",
    "membership",
    "plot_membership",
    "plot_surface",
    "rules_from_labels",
    "set_centers",
    "validate_rules",
]

FOFLC_LABELS: tuple[str, ...] = ("NL", "NM", "NS", "ZO", "PS", "PM", "PL")
"""Linguistic labels of the 7 FOFLC sets, in order of increasing peak (-1 … 1)."""

CFOFLC_LABELS: tuple[str, ...] = ("NL", "ZE", "PL")
"""Linguistic labels of the 3 C-FOFLC sets, in order of increasing peak (-1, 0, 1)."""

BACKENDS: tuple[str, ...] = ("exact", "skfuzzy", "grid")
"""Allowed values of ``MamdaniFLC(backend=...)``."""


def rules_from_labels(table: Sequence[Sequence[str]], labels: Sequence[str]) -> np.ndarray:
    """Convert a rule table of label strings into an array of output-set indices.

    Parameters
    ----------
    table : sequence of sequences of str
        ``table[i][j]`` is the label of the output set for input-1 set ``i`` and input-2
        set ``j`` (the module's ``rules[i, j]`` convention). Must be rectangular.
    labels : sequence of str
        The set labels in order of increasing peak; a label's position is its index.

    Returns
    -------
    numpy.ndarray
        Int64 array of shape ``(len(table), len(table[0]))``.

    Raises
    ------
    ValueError
        If a label in ``table`` is not in ``labels`` (the message names it and its position),
        if ``labels`` has duplicates, or if ``table`` is ragged or empty.
    """
    labels = tuple(labels)
    if len(set(labels)) != len(labels):
        raise ValueError(f"labels must be unique, got {labels!r}")
    index = {lab: k for k, lab in enumerate(labels)}
    rows = [list(row) for row in table]
    if not rows or not rows[0]:
        raise ValueError("table must be a non-empty 2-D table of labels")
    width = len(rows[0])
    out = np.empty((len(rows), width), dtype=np.int64)
    for i, row in enumerate(rows):
        if len(row) != width:
            raise ValueError(
                f"table must be rectangular: row {i} has {len(row)} entries, row 0 has {width}"
            )
        for j, lab in enumerate(row):
            if lab not in index:
                raise ValueError(
                    f"table[{i}][{j}] has unknown label {lab!r}; allowed labels: {labels!r}"
                )
            out[i, j] = index[lab]
    return out


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a, dtype=np.int64)
    a.setflags(write=False)
    return a


# Transcribed as printed in the paper: rows = fractional rate of change of error (input 2),
# columns = error (input 1). Transposed below into the rules[input1, input2] convention.
_PAPER_TABLE_2 = (
    ("NL", "NL", "NL", "NL", "NM", "NS", "ZO"),
    ("NL", "NL", "NL", "NM", "NS", "ZO", "PS"),
    ("NL", "NL", "NM", "NS", "ZO", "PS", "PM"),
    ("NL", "NM", "NS", "ZO", "PS", "PM", "PL"),
    ("NM", "NS", "ZO", "PS", "PM", "PL", "PL"),
    ("NS", "ZO", "PS", "PM", "PL", "PL", "PL"),
    ("ZO", "PS", "PM", "PL", "PL", "PL", "PL"),
)
_PAPER_TABLE_3 = (
    ("NL", "NL", "ZE"),
    ("NL", "ZE", "PL"),
    ("ZE", "PL", "PL"),
)

FOFLC_RULES: np.ndarray = _frozen(rules_from_labels(_PAPER_TABLE_2, FOFLC_LABELS).T)
"""Paper Table 2 (7x7, read-only int64): ``FOFLC_RULES[i, j]`` = output set for error set
``i`` and fractional-rate set ``j``; equals ``clip(i + j - 3, 0, 6)``."""

CFOFLC_RULES: np.ndarray = _frozen(rules_from_labels(_PAPER_TABLE_3, CFOFLC_LABELS).T)
"""Paper Table 3 (3x3, read-only int64): ``CFOFLC_RULES[i, j]`` = output set for error set
``i`` and fractional-rate set ``j``; equals ``clip(i + j - 1, 0, 2)``."""


def validate_rules(rules: Any, name: str = "rules") -> np.ndarray:
    """Check a rule base and return it as a fresh, writable, C-contiguous int64 array.

    The returned array has exactly the type the compiled kernels are specialised for
    (``int64[:, ::1]``), so passing it avoids extra numba compilations.

    Parameters
    ----------
    rules : array_like of int, shape (n, n)
        Output-set index for every pair of input sets, ``n >= 2``.
    name : str
        Parameter name used in error messages.

    Returns
    -------
    ndarray of int64, shape (n, n)
        A fresh, writable, C-contiguous copy of ``rules``.

    Raises
    ------
    ValueError
        If ``rules`` is not a square 2-D integer array with ``n >= 2`` and entries in ``[0, n)``.
    """
    arr = np.asarray(rules)
    if arr.ndim != 2 or arr.shape[0] != arr.shape[1] or arr.shape[0] < 2:
        raise ValueError(f"{name} must be a square 2-D array of shape (n, n), n >= 2; "
                         f"got shape {arr.shape}")
    if arr.dtype == np.bool_ or not np.issubdtype(arr.dtype, np.integer):
        raise ValueError(f"{name} must have an integer dtype, got {arr.dtype}")
    n = arr.shape[0]
    if arr.min() < 0 or arr.max() >= n:
        raise ValueError(f"{name} entries must be output-set indices in [0, {n}), "
                         f"got min {arr.min()}, max {arr.max()}")
    return np.array(arr, dtype=np.int64, order="C", copy=True)


def set_centers(n_sets: int) -> np.ndarray:
    """Return the peaks ``c_k = -1 + 2k/(n_sets-1)`` of the ``n_sets`` triangular sets.

    Parameters
    ----------
    n_sets : int
        Number of sets (>= 2).

    Returns
    -------
    ndarray, shape (n_sets,)
        The peaks, float64, from -1 to 1.

    Raises
    ------
    ValueError
        If ``n_sets`` is not an integer >= 2.
    """
    n_sets = _check_n_sets(n_sets)
    return np.linspace(-1.0, 1.0, n_sets)


def membership(x: Any, n_sets: int) -> np.ndarray:
    """Membership grades of ``x`` in each of the ``n_sets`` triangular sets.

    Parameters
    ----------
    x : array_like of float
        Crisp values; saturated to ``[-1, 1]`` first, as the controllers do.
    n_sets : int
        Number of sets (>= 2).

    Returns
    -------
    numpy.ndarray
        Shape ``x.shape + (n_sets,)``, grades in ``[0, 1]`` summing to 1 along the last axis.
    """
    c = set_centers(n_sets)
    h = 2.0 / (n_sets - 1)
    xs = np.clip(np.asarray(x, dtype=np.float64), -1.0, 1.0)[..., None]
    return np.maximum(0.0, 1.0 - np.abs(xs - c) / h)


def centroid_range(n_sets: int) -> tuple[float, float]:
    """Return the centroids of the fully fired end sets, the range of every output.

    Every output of the controller lies in this interval: it is reached at
    ``(x1, x2) = (-1, -1)`` and ``(1, 1)`` for the paper's rule bases.

    Parameters
    ----------
    n_sets : int
        Number of sets (>= 2).

    Returns
    -------
    tuple of float
        ``(-1 + h/3, 1 - h/3)``, ``h = 2/(n_sets-1)``.

    Raises
    ------
    ValueError
        If ``n_sets`` is not an integer >= 2.
    """
    n_sets = _check_n_sets(n_sets)
    h = 2.0 / (n_sets - 1)
    return -1.0 + h / 3.0, 1.0 - h / 3.0


def _check_n_sets(n_sets: Any) -> int:
    if isinstance(n_sets, bool) or not isinstance(n_sets, (int, np.integer)) or n_sets < 2:
        raise ValueError(f"n_sets must be an integer >= 2, got {n_sets!r}")
    return int(n_sets)


# --------------------------------------------------------------------------------------------
# Compiled exact kernel
# --------------------------------------------------------------------------------------------


_THIRD = 1.0 / 3.0  # multiplication instead of division (no fastmath, so not done for us)


@numba.njit(cache=True, inline="always")
def _interval_moments(wa, wb):
    """Moments (int mu du, int u mu du) over u in [0, 1] of max(min(wa, 1-u), min(wb, u))."""
    # Single crossover u* of the non-increasing left set and the non-decreasing right set.
    if wa >= 0.5 and wb >= 0.5:
        us = 0.5
    elif wa <= wb:
        us = wa
    else:
        us = 1.0 - wb
    # Left set on [0, u*]: plateau at wa up to its clip point, then the falling edge 1 - u.
    p = min(us, 1.0 - wa)
    m0 = wa * p
    m1 = 0.5 * wa * p * p
    if us > p:
        d2 = 0.5 * (us * us - p * p)
        d3 = (us * us * us - p * p * p) * _THIRD
        m0 += (us - p) - d2
        m1 += d2 - d3
    # Right set on [u*, 1]: rising edge u up to its clip point, then the plateau at wb.
    q = max(us, wb)
    if q > us:
        m0 += 0.5 * (q * q - us * us)
        m1 += (q * q * q - us * us * us) * _THIRD
    m0 += wb * (1.0 - q)
    m1 += 0.5 * wb * (1.0 - q * q)
    return m0, m1


@numba.njit(cache=True, inline="always")
def _level(k, o0, w0, o1, w1, o2, w2, o3, w3):
    """Clip level of output set k: max strength of the (<= 4) firing rules that name it."""
    # Branch-free: ``(o == k) * w`` is w or 0 exactly (w >= 0, finite), and max picks one of its
    # operands, so this equals the first-match scan; a mispredicted branch per rule cost more.
    return max(max(max(0.0, (o0 == k) * w0), (o1 == k) * w1),
               max((o2 == k) * w2, (o3 == k) * w3))


@numba.njit(cache=True)
def mamdani_centroid(x1, x2, rules, n_sets):
    """Exact Mamdani min-max centroid output for one input pair (numba-compiled, no allocation).

    Parameters
    ----------
    x1 : float64
        Input 1 (scaled error), dimensionless; saturated to [-1, 1].
    x2 : float64
        Input 2 (scaled fractional rate of change of error), dimensionless; saturated to [-1, 1].
    rules : int64[:, ::1]
        Rule base, shape ``(n_sets, n_sets)``, ``rules[i, j]`` in ``[0, n_sets)``. Not checked
        here for speed: prepare it once with `validate_rules`.
    n_sets : int64
        Number of sets per variable; must equal ``rules.shape[0]`` (>= 2).

    Returns
    -------
    float64
        Centroid of the aggregated output set, in ``centroid_range(n_sets)``; NaN if an input
        is NaN (so a diverging simulation stays visibly diverged); 0.0 if no rule fires.
    """
    if x1 != x1 or x2 != x2:
        return np.nan
    m = n_sets - 1
    # Saturation keeps the index arithmetic in range (also maps +-inf to +-1).
    x1 = min(max(x1, -1.0), 1.0)
    x2 = min(max(x2, -1.0), 1.0)
    s1 = (x1 + 1.0) * 0.5 * m
    s2 = (x2 + 1.0) * 0.5 * m
    i = min(int(s1), m - 1)
    j = min(int(s2), m - 1)
    t1 = s1 - i
    t2 = s2 - j
    u1 = 1.0 - t1
    u2 = 1.0 - t2
    o0 = rules[i, j]
    o1 = rules[i, j + 1]
    o2 = rules[i + 1, j]
    o3 = rules[i + 1, j + 1]
    w0 = min(u1, u2)
    w1 = min(u1, t2)
    w2 = min(t1, u2)
    w3 = min(t1, t2)
    lo = min(min(o0, o1), min(o2, o3))
    hi = max(max(o0, o1), max(o2, o3))
    # Only the intervals touching a fired output set carry membership.
    k0 = max(lo - 1, 0)
    k1 = min(hi, m - 1)
    h = 2.0 / m
    area = 0.0
    moment = 0.0
    wb = _level(k0, o0, w0, o1, w1, o2, w2, o3, w3)
    for k in range(k0, k1 + 1):
        wa = wb
        wb = _level(k + 1, o0, w0, o1, w1, o2, w2, o3, w3)
        if wa > 0.0 or wb > 0.0:
            a0, a1 = _interval_moments(wa, wb)
            area += a0
            moment += (-1.0 + k * h) * a0 + h * a1
    if area <= 0.0:
        return 0.0
    return moment / area


@numba.njit(cache=True, parallel=False)
def mamdani_centroid_batch(x1, x2, rules, n_sets, out):
    """Apply `mamdani_centroid` element-wise over flat arrays.

    Parameters
    ----------
    x1, x2 : float64[::1]
        Inputs, same length ``N``.
    rules : int64[:, ::1]
        Rule base (see `mamdani_centroid`).
    n_sets : int64
        Number of sets, ``rules.shape[0]``.
    out : float64[::1]
        Output buffer of length ``N``; written in place.

    Returns
    -------
    float64[::1]
        ``out``.
    """
    for k in range(x1.shape[0]):
        out[k] = mamdani_centroid(x1[k], x2[k], rules, n_sets)
    return out


# --------------------------------------------------------------------------------------------
# Reference backends (cross-checks only; slow)
# --------------------------------------------------------------------------------------------


def grid_centroid(x1: Any, x2: Any, rules: Any, n_points: int = 2401) -> np.ndarray:
    """Brute-force Mamdani centroid on a sampled output universe (trapezoid rule).

    Deliberately independent of the exact kernel: memberships of all ``n x n`` rules are
    evaluated, the aggregated set is sampled on ``n_points`` evenly spaced points of [-1, 1]
    and both moments are integrated with the trapezoid rule.

    Parameters
    ----------
    x1, x2 : array_like of float
        Inputs of equal (flattened) size; saturated to [-1, 1].
    rules : array_like of int, shape (n, n)
        Rule base.
    n_points : int
        Number of universe samples (>= 3).

    Returns
    -------
    numpy.ndarray
        Float64 array of ``x1``'s flattened size; NaN where an input is NaN.
    """
    rules = validate_rules(rules)
    if isinstance(n_points, bool) or not isinstance(n_points, (int, np.integer)) or n_points < 3:
        raise ValueError(f"n_points must be an integer >= 3, got {n_points!r}")
    n = rules.shape[0]
    a1 = np.asarray(x1, dtype=np.float64).ravel()
    a2 = np.asarray(x2, dtype=np.float64).ravel()
    y = np.linspace(-1.0, 1.0, n_points)
    mu_y = membership(y, n)  # (P, n)
    fire = np.minimum(membership(a1, n)[:, :, None], membership(a2, n)[:, None, :])
    levels = np.zeros((a1.size, n))
    for k in range(n):
        mask = rules == k
        if mask.any():
            levels[:, k] = fire[:, mask].max(axis=1)
    out = np.empty(a1.size)
    chunk = max(1, 4_000_000 // n_points)  # bound the (chunk, P) temporaries to ~32 MB
    for s in range(0, a1.size, chunk):
        lev = levels[s:s + chunk]
        agg = np.zeros((lev.shape[0], n_points))
        for k in range(n):
            np.maximum(agg, np.minimum(lev[:, k, None], mu_y[None, :, k]), out=agg)
        area = np.trapezoid(agg, y, axis=1)
        mom = np.trapezoid(agg * y, y, axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            out[s:s + chunk] = np.where(area > 0.0, mom / np.where(area > 0, area, 1.0), 0.0)
    out[np.isnan(a1) | np.isnan(a2)] = np.nan
    return out


def _build_skfuzzy(rules: np.ndarray, labels: tuple[str, ...], n_points: int):
    """scikit-fuzzy ``ControlSystem`` equivalent to the exact controller.

    Antecedents ``"x1"``, ``"x2"`` and consequent ``"y"`` share one universe of ``n_points``
    samples of [-1, 1]; the terms are ``trimf`` triangles named by ``labels``; one rule per
    pair of input sets; skfuzzy's defaults give min AND, min implication and max aggregation.
    """
    import skfuzzy as fuzz  # deferred: heavy, and only needed for cross-checks
    from skfuzzy import control as ctrl

    n = rules.shape[0]
    h = 2.0 / (n - 1)
    universe = np.linspace(-1.0, 1.0, n_points)
    x1 = ctrl.Antecedent(universe, "x1")
    x2 = ctrl.Antecedent(universe, "x2")
    y = ctrl.Consequent(universe, "y", defuzzify_method="centroid")
    for var in (x1, x2, y):
        for k, lab in enumerate(labels):
            c = -1.0 + k * h
            var[lab] = fuzz.trimf(universe, [c - h, c, c + h])
    rule_list = [
        ctrl.Rule(x1[labels[i]] & x2[labels[j]], y[labels[int(rules[i, j])]])
        for i in range(n)
        for j in range(n)
    ]
    return ctrl.ControlSystem(rule_list)


# Exact types (not subclasses) that numba types as float64 without a new specialization.
_FAST_SCALARS = (float, np.float64)


class MamdaniFLC:
    """Two-input, one-output Mamdani fuzzy controller on the universe [-1, 1].

    Parameters
    ----------
    rules : array_like of int, shape (n, n)
        ``rules[i, j]`` = output-set index for input-1 set ``i`` and input-2 set ``j``;
        e.g. `FOFLC_RULES` (n = 7) or `CFOFLC_RULES` (n = 3).
    backend : {"exact", "skfuzzy", "grid"}
        ``"exact"`` (default): closed-form centroid, compiled. ``"skfuzzy"``: scikit-fuzzy's
        control API on a sampled universe (slow, cross-check); arrays go through skfuzzy's
        array inputs, which defuzzify element by element exactly as scalar ``compute()`` calls.
        ``"grid"``: numpy brute force on a sampled universe with the trapezoid rule.
    n_points : int, keyword-only
        Universe samples for the ``"skfuzzy"`` and ``"grid"`` backends. The default 2401
        (spacing 1/1200) puts every peak and midpoint of the 3- and 7-set partitions on the
        grid and, for inputs on the same grid, every breakpoint of the aggregated set too.
    labels : sequence of str, optional, keyword-only
        Set labels (only used for skfuzzy term names and plots). Default: the paper's labels
        for n = 7 or n = 3, otherwise ``"S0", "S1", ...``.

    Notes
    -----
    ``flc(x1, x2)`` accepts floats or arrays of any broadcastable shapes and returns float64
    values of the broadcast shape (a numpy float64 scalar for scalar inputs). Inputs are
    saturated to [-1, 1]; NaN inputs give NaN.
    """

    def __init__(
        self,
        rules: Any,
        backend: str = "exact",
        *,
        n_points: int = 2401,
        labels: Sequence[str] | None = None,
    ) -> None:
        self._rules = validate_rules(rules, "rules")
        self.n_sets = int(self._rules.shape[0])
        self._n_sets64 = np.int64(self.n_sets)
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
        self.backend = backend
        if isinstance(n_points, bool) or not isinstance(n_points, (int, np.integer)) \
                or n_points < 3:
            raise ValueError(f"n_points must be an integer >= 3, got {n_points!r}")
        self.n_points = int(n_points)
        if labels is None:
            if self.n_sets == len(FOFLC_LABELS):
                labels = FOFLC_LABELS
            elif self.n_sets == len(CFOFLC_LABELS):
                labels = CFOFLC_LABELS
            else:
                labels = tuple(f"S{k}" for k in range(self.n_sets))
        labels = tuple(str(lab) for lab in labels)
        if len(labels) != self.n_sets or len(set(labels)) != self.n_sets:
            raise ValueError(f"labels must be {self.n_sets} unique strings, got {labels!r}")
        self.labels = labels
        self._sk_system = _build_skfuzzy(self._rules, labels, self.n_points) \
            if backend == "skfuzzy" else None

    def skfuzzy_simulation(self):
        """Make a new ``skfuzzy.control.ControlSystemSimulation`` of this controller.

        Inputs are named ``"x1"`` and ``"x2"``, the output ``"y"``. Only for the ``"skfuzzy"``
        backend (benchmarks and cross-checks drive it directly).

        Returns
        -------
        skfuzzy.control.ControlSystemSimulation
            The simulation, clipping inputs to the universe.

        Raises
        ------
        ValueError
            For another backend.
        """
        if self._sk_system is None:
            raise ValueError("skfuzzy_simulation() needs backend='skfuzzy'")
        from skfuzzy import control as ctrl

        return ctrl.ControlSystemSimulation(self._sk_system, clip_to_bounds=True)

    @property
    def rules(self) -> np.ndarray:
        """The rule base (read-only int64 view)."""
        view = self._rules.view()
        view.setflags(write=False)
        return view

    @property
    def kernel_args(self) -> tuple[np.ndarray, np.int64]:
        """``(rules, n_sets)`` exactly as `mamdani_centroid` wants them, for njit callers."""
        return self._rules, self._n_sets64

    def __repr__(self) -> str:
        """Return the number of sets and the backend."""
        return f"MamdaniFLC(n_sets={self.n_sets}, backend={self.backend!r})"

    def __call__(self, x1: Any, x2: Any) -> Any:
        """Crisp output for inputs ``x1`` (scaled error) and ``x2`` (scaled fractional rate)."""
        if self.backend == "exact" and type(x1) in _FAST_SCALARS and type(x2) in _FAST_SCALARS:
            # Fast path for the common scalar call: skip numpy's broadcasting machinery.
            return np.float64(mamdani_centroid(x1, x2, self._rules, self._n_sets64))
        a1 = _as_float_array(x1, "x1")
        a2 = _as_float_array(x2, "x2")
        if a1.shape == a2.shape:
            shape = a1.shape  # np.broadcast_shapes costs ~2 us, a lot for small batches
        else:
            try:
                shape = np.broadcast_shapes(a1.shape, a2.shape)
            except ValueError:
                raise ValueError(
                    f"x1 and x2 must have broadcastable shapes, got {a1.shape} and {a2.shape}"
                ) from None
        f1 = _flat_kernel_input(a1, shape)
        f2 = _flat_kernel_input(a2, shape)
        if self.backend == "exact":
            out = mamdani_centroid_batch(f1, f2, self._rules, self._n_sets64,
                                         np.empty(f1.size))
        elif self.backend == "grid":
            out = grid_centroid(f1, f2, self._rules, self.n_points)
        else:
            out = self._skfuzzy_eval(f1, f2)
        out = out.reshape(shape)
        return out[()] if shape == () else out

    def _skfuzzy_eval(self, f1: np.ndarray, f2: np.ndarray) -> np.ndarray:
        out = np.full(f1.size, np.nan)
        ok = ~(np.isnan(f1) | np.isnan(f2))
        if ok.any():
            # skfuzzy's array inputs: one compute() derives the rule order once, then
            # defuzzifies element by element with the same code as scalar compute() calls
            # (identical numbers), about 10x faster than one compute() per element. A fresh
            # simulation per call avoids skfuzzy's warnings when the array shape changes.
            sim = self.skfuzzy_simulation()
            sim.input["x1"] = f1[ok]
            sim.input["x2"] = f2[ok]
            with warnings.catch_warnings():
                # skfuzzy 0.5 calls np.maximum(a, b, out) positionally, deprecated in numpy 2.4.
                warnings.filterwarnings("ignore", category=DeprecationWarning,
                                        message=".*positional arguments to np.maximum.*")
                sim.compute()
            out[ok] = sim.output["y"]
        return out


def _as_float_array(x: Any, name: str) -> np.ndarray:
    try:
        a = np.asarray(x)
        if a.dtype.kind == "c":
            raise TypeError
        return a.astype(np.float64, copy=False)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be real numbers (float or array_like), got {x!r}") from None


def _flat_kernel_input(a: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    """Flat, writable, C-contiguous float64 view or copy of ``a`` broadcast to ``shape``."""
    if a.shape != shape:
        a = np.broadcast_to(a, shape)
    # Broadcast views and read-only arrays would each compile another specialization of the
    # batch kernel, so they are copied (cheap next to ~50 ns of inference per element).
    if not (a.flags.c_contiguous and a.flags.writeable):
        a = np.array(a, order="C")
    return a.reshape(-1)


# --------------------------------------------------------------------------------------------
# Plots (paper Fig. 5 and Fig. 6); matplotlib is only touched through the given axes
# --------------------------------------------------------------------------------------------


def plot_membership(ax: Any, n_sets: int, labels: Sequence[str] | None = None) -> list:
    """Draw the ``n_sets`` triangular sets on ``ax`` (paper Fig. 5).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Target axes.
    n_sets : int
        Number of sets (7 for FOFLC, 3 for C-FOFLC).
    labels : sequence of str, optional
        One label per set, drawn above its peak; default as in `MamdaniFLC`.

    Returns
    -------
    list of matplotlib.lines.Line2D
        One line per set.
    """
    n_sets = _check_n_sets(n_sets)
    if labels is None:
        labels = {7: FOFLC_LABELS, 3: CFOFLC_LABELS}.get(
            n_sets, tuple(f"S{k}" for k in range(n_sets)))
    labels = tuple(labels)
    if len(labels) != n_sets:
        raise ValueError(f"labels must have {n_sets} entries, got {len(labels)}")
    h = 2.0 / (n_sets - 1)
    lines = []
    for c, lab in zip(set_centers(n_sets), labels, strict=True):
        # The sets are exactly piecewise linear: their vertices draw them without sampling.
        xs = np.clip([c - h, c, c + h], -1.0, 1.0)
        ys = np.maximum(0.0, 1.0 - np.abs(xs - c) / h)
        (line,) = ax.plot(xs, ys, label=lab)
        lines.append(line)
        ax.text(c, 1.02, lab, ha="center", va="bottom")
    ax.set_xlim(-1.0, 1.0)
    ax.set_ylim(0.0, 1.12)
    ax.set_xlabel("universe of discourse (normalised)")
    ax.set_ylabel("degree of membership")
    return lines


def plot_surface(ax3d: Any, flc: MamdaniFLC, n: int = 41, cmap: str = "viridis") -> Any:
    """Draw the control surface ``flc(x1, x2)`` on a 3-D axes (paper Fig. 6).

    Parameters
    ----------
    ax3d : mpl_toolkits.mplot3d.axes3d.Axes3D
        Target axes (``fig.add_subplot(projection="3d")``).
    flc : MamdaniFLC or callable
        Controller evaluated on an ``n x n`` grid of [-1, 1]^2.
    n : int
        Grid points per input (>= 2).
    cmap : str
        Matplotlib colormap name.

    Returns
    -------
    mpl_toolkits.mplot3d.art3d.Poly3DCollection
        The surface.
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 2:
        raise ValueError(f"n must be an integer >= 2, got {n!r}")
    g = np.linspace(-1.0, 1.0, int(n))
    e, r = np.meshgrid(g, g, indexing="ij")
    z = np.asarray(flc(e, r), dtype=np.float64)
    surf = ax3d.plot_surface(e, r, z, cmap=cmap, linewidth=0, antialiased=True)
    ax3d.set_xlabel("error")
    ax3d.set_ylabel("fractional rate of change of error")
    ax3d.set_zlabel("output")
    return surf
