"""Fractional-order differentiators and integrators (paper section 3.2, eqs. 7-10).

The operator ``s^c`` is replaced by Oustaloup's recursive approximation (eq. 7)

    s^c ~= k * prod_{k=-N}^{N} (s + w_z,k) / (s + w_p,k)

with the zeros, poles and gain of eqs. 8-10 over the band ``[wb, wh]`` (rad/s). The module offers
two realisations of every operator, one per controller timing of the specification:

``continuous``
    A cascade of first-order sections in state space, to be integrated together with the plant by
    a fixed-step RK4 (`FractionalOperator.continuous_sections` and the compiled kernel
    `cascade_output_and_deriv`).
``sampled``
    Zero-order-hold control at period ``T``: the continuous operator discretised by Tustin and run
    as float64 second-order sections in transposed direct form II (`FractionalOperator.sos`
    and the compiled kernel `sos_step`). The direct ``(b, a)`` form is never used: at order
    11 its coefficients cannot represent poles clustered near ``z = 1`` in float64.

Operator realisations (``c`` is the order, ``0 < c <= 1``):

- derivative, ``c < 1``: Oustaloup ``s^c``;
- integral, ``c < 1``, ``integral="exact-dc"`` (default): ``(1/s) * Oustaloup(s^(1-c))``, so the
  integral action is exact at DC; ``integral="plain"``: Oustaloup ``s^(-c)``, whose DC gain is
  only ``wb^(-c)``;
- ``c == 1``: the exact integer operator. Continuous: ``1/s`` for the integral; the derivative has
  no proper state-space form, so `FractionalOperator.continuous_sections` raises
  `ExactDerivativeError` and the closed-loop kernel must use the analytic error rate
  (``FractionalOperator.is_exact_derivative`` tells the caller). Sampled: the derivative is the
  backward difference ``(1 - z^-1)/T`` of the paper's eqs. 2 and 4, the integral the trapezoid
  (Tustin) rule ``T/2 (1 + z^-1)/(1 - z^-1)``.

Section ordering and gain distribution (both realisations): the first-order factors are sorted by
ascending corner frequency, the pure integrator (if any) last so that only one state grows without
bound under a constant input. Each Oustaloup factor ``(s + z)/(s + p)`` is scaled by
``sqrt(p/z)`` so that it has unit gain at its own centre frequency ``sqrt(z p)``; its gain then
stays within ``[sqrt(z/p), sqrt(p/z)]`` and every signal along the cascade stays of the size of
the input. The gain left over is ``wh^c * prod sqrt(z/p) = (wb wh)^(c/2)``, which is exactly 1
for the default band ``[1e-3, 1e3]`` rad/s. In the sampled form the factors are paired into
second-order sections slowest-with-fastest, so no section holds two poles near ``z = 1`` (see
`FractionalOperator.sos`).

Low-frequency behaviour of the integrals (below ``wb``): the exact-dc realisation tends to
``wb^(1-c) / s``, a true integrator whose step response grows with slope ``wb^(1-c)`` for
``t >> 1/wb``; the plain one tends to the finite DC gain ``wb^(-c)``.
"""

from __future__ import annotations

import math
from numbers import Real
from typing import Literal

import numpy as np
from numba import njit

from fohflc_gym import validation as check
from fohflc_gym.validation import TIMINGS

OPERATOR_KINDS = ("derivative", "integral")
INTEGRAL_MODES = ("exact-dc", "plain")

__all__ = [
    "INTEGRAL_MODES",
    "OPERATOR_KINDS",
    "ExactDerivativeError",
    "FractionalOperator",
    "cascade_output_and_deriv",
    "oustaloup",
    "pad_sections",
    "pad_sos",
    "sos_step",
]


class ExactDerivativeError(ValueError):
    """The exact integer derivative ``s`` has no proper state-space (cascade) realisation."""


# --------------------------------------------------------------------------------------------
# Input validation
# --------------------------------------------------------------------------------------------


def _check_band(wb: float, wh: float) -> tuple[float, float]:
    for name, w in (("wb", wb), ("wh", wh)):
        if not isinstance(w, Real) or isinstance(w, bool) or not math.isfinite(w) or w <= 0:
            raise ValueError(f"{name} must be a positive finite frequency in rad/s, got {w!r}")
    if wb >= wh:
        raise ValueError(f"wb must be below wh (band [wb, wh] in rad/s), got wb={wb!r}, wh={wh!r}")
    return float(wb), float(wh)


def _check_n(n: int) -> int:
    ok = isinstance(n, Real) and not isinstance(n, bool) and math.isfinite(n)
    if not ok or int(n) != n or n < 1:
        raise ValueError(f"n must be an integer >= 1 (approximation order 2n+1), got {n!r}")
    return int(n)


def _check_dt(dt: float) -> float:
    if not isinstance(dt, Real) or isinstance(dt, bool) or not math.isfinite(dt) or dt <= 0:
        raise ValueError(f"dt must be a positive finite sampling period in s, got {dt!r}")
    return float(dt)


# --------------------------------------------------------------------------------------------
# Oustaloup's approximation
# --------------------------------------------------------------------------------------------


def oustaloup(
    order: float, wb: float = 1e-3, wh: float = 1e3, n: int = 5
) -> tuple[np.ndarray, np.ndarray, float]:
    """Compute Oustaloup's recursive approximation of ``s^order`` (paper eqs. 7-10).

    Parameters
    ----------
    order : float
        Fractional order ``c`` of the operator ``s^c``, ``-1 < c < 1`` (negative: an integrator).
    wb, wh : float
        Lower and upper edges of the approximation band, rad/s, ``0 < wb < wh``.
    n : int
        ``N`` of eq. 7; the filter has ``2n + 1`` zero/pole pairs, ``k = -n .. n``.

    Returns
    -------
    zeros, poles : ndarray of float64, shape (2n+1,)
        ``-w_z,k`` and ``-w_p,k`` (scipy's zpk convention: the negative real roots), rad/s,
        ordered by ascending ``k`` (ascending frequency).
    gain : float
        ``wh^order`` (eq. 10).

    Raises
    ------
    ValueError
        If ``order`` is outside ``(-1, 1)`` or not finite, the band is not ``0 < wb < wh`` with
        finite edges, or ``n`` is not an integer ``>= 1``.
    """
    if (
        not isinstance(order, Real)
        or isinstance(order, bool)
        or not math.isfinite(order)
        or not -1.0 < order < 1.0
    ):
        raise ValueError(f"order must be a finite number in (-1, 1) for s^order, got {order!r}")
    wb, wh = _check_band(wb, wh)
    n = _check_n(n)
    c = float(order)
    ratio = wh / wb
    # Scalar libm pow, not numpy's array power: numpy dispatches an AVX-512 pow whose last bits
    # differ from the AVX2 one, and the tuners amplify 1e-16 into another optimum
    # (docs/reproducibility.md).
    w_z = np.array([wb * math.pow(ratio, (k + n + 0.5 - c / 2.0) / (2 * n + 1))  # eq. 9
                    for k in range(-n, n + 1)])
    w_p = np.array([wb * math.pow(ratio, (k + n + 0.5 + c / 2.0) / (2 * n + 1))  # eq. 8
                    for k in range(-n, n + 1)])
    gain = math.pow(wh, c)  # eq. 10
    return -w_z, -w_p, float(gain)


# --------------------------------------------------------------------------------------------
# Compiled kernels
# --------------------------------------------------------------------------------------------


@njit(cache=True)
def cascade_output_and_deriv(
    u: float, x: np.ndarray, sec: np.ndarray, gain: float, dx: np.ndarray
) -> float:
    """Output and state derivative of a cascade of first-order sections (continuous timing).

    Section ``i`` is ``H_i(s) = (b1_i s + b0_i) / (s + p_i)`` realised as
    ``x_i' = -p_i x_i + u_i``, ``y_i = (b0_i - b1_i p_i) x_i + b1_i u_i``; ``u_0 = u``,
    ``u_{i+1} = y_i``, and the operator's output is ``gain * y_{m-1}``. Allocation-free, for
    use inside another ``njit`` RK4 loop.

    Parameters
    ----------
    u : float
        Input of the operator at the current time.
    x : ndarray of float64, shape (m,)
        State of the cascade (may be a view into a larger state vector).
    sec : ndarray of float64, shape (m, 3), C-contiguous
        Columns ``(b1, b0, p)`` from `FractionalOperator.continuous_sections`; ``p`` in
        rad/s.
    gain : float
        Overall gain applied to the cascade's output.
    dx : ndarray of float64, shape (m,)
        Written with ``x'`` (may be a view).

    Returns
    -------
    float
        The operator's output ``y``.
    """
    v = u
    for i in range(sec.shape[0]):
        b1 = sec[i, 0]
        b0 = sec[i, 1]
        p = sec[i, 2]
        xi = x[i]
        dx[i] = v - p * xi
        v = (b0 - b1 * p) * xi + b1 * v
    return gain * v


@njit(cache=True)
def sos_step(u: float, sos: np.ndarray, zi: np.ndarray) -> float:
    """One sample of a cascade of second-order sections, transposed direct form II.

    Parameters
    ----------
    u : float
        Input sample.
    sos : ndarray of float64, shape (m, 6)
        Rows ``(b0, b1, b2, 1, a1, a2)`` as `FractionalOperator.sos` returns them
        (``a0 = 1`` is assumed, not read).
    zi : ndarray of float64, shape (m, 2)
        Section states, updated in place (may be a view). Zeros is the state at rest (zero input
        for all past time).

    Returns
    -------
    float
        Output sample.
    """
    if sos.shape[0] > 0 and sos[0, 3] < 0.0:  # a Grunwald-Letnikov block (gl_block)
        return _gl_step(u, sos, zi)
    v = u
    for i in range(sos.shape[0]):
        y = sos[i, 0] * v + zi[i, 0]
        zi[i, 0] = sos[i, 1] * v - sos[i, 4] * y + zi[i, 1]
        zi[i, 1] = sos[i, 2] * v - sos[i, 5] * y
        v = y
    return v


@njit(cache=True)
def _gl_step(u: float, blk: np.ndarray, zi: np.ndarray) -> float:
    """One sample of a Grunwald-Letnikov block (layout in `FractionalOperator.gl_block`).

    ``y = scale * sum_j w_j u[k - j]`` over the last ``N`` inputs, held in ``zi[1:]`` as a
    shift register (newest first), then the trapezoid integrator when flagged, whose state is
    ``zi[0]`` (its last output, its last input).
    """
    m = blk.shape[0]
    acc = blk[0, 0] * u
    for r in range(1, m):
        acc += blk[r, 0] * zi[r, 0] + blk[r, 1] * zi[r, 1]
    for r in range(m - 1, 1, -1):
        zi[r, 1] = zi[r, 0]
        zi[r, 0] = zi[r - 1, 1]
    if m > 1:
        zi[1, 1] = zi[1, 0]
        zi[1, 0] = u
    v = blk[0, 1] * acc
    if blk[0, 4] > 0.0:  # followed by dt/2 (1 + z^-1)/(1 - z^-1)
        y = zi[0, 0] + blk[0, 4] * (v + zi[0, 1])
        zi[0, 0] = y
        zi[0, 1] = v
        return y
    return v


def gl_weights(alpha: float, n: int) -> np.ndarray:
    """Grunwald-Letnikov weights ``w_j = (-1)^j binom(alpha, j)``, ``j = 0..n``.

    By the recursion ``w_0 = 1``, ``w_j = w_{j-1} (1 - (alpha + 1) / j)`` in plain float
    arithmetic (the same bits on every CPU). ``alpha > 0``: derivative, ``< 0``: integral.

    Parameters
    ----------
    alpha : float
        The order.
    n : int
        The last index.

    Returns
    -------
    ndarray, shape (n + 1,)
        The weights ``w_0 .. w_n``.
    """
    w = np.empty(n + 1)
    w[0] = 1.0
    for j in range(1, n + 1):
        w[j] = w[j - 1] * (1.0 - (alpha + 1.0) / j)
    return w


@njit(cache=True)
def _sosfilt(u: np.ndarray, sos: np.ndarray, zi: np.ndarray) -> np.ndarray:
    y = np.empty(u.shape[0])
    for k in range(u.shape[0]):
        y[k] = sos_step(u[k], sos, zi)
    return y


@njit(cache=True)
def _rk4_cascade(
    u: np.ndarray, dt: float, sec: np.ndarray, gain: float, x: np.ndarray
) -> np.ndarray:
    # The input is linearly interpolated between samples, so the RK4 midpoint stages see the
    # average of the two neighbouring samples; the output is taken at the sample instants.
    m = sec.shape[0]
    n = u.shape[0]
    y = np.empty(n)
    k1 = np.empty(m)
    k2 = np.empty(m)
    k3 = np.empty(m)
    k4 = np.empty(m)
    xt = np.empty(m)
    for k in range(n):
        y[k] = cascade_output_and_deriv(u[k], x, sec, gain, k1)
        if k == n - 1:
            break
        u0 = u[k]
        u1 = u[k + 1]
        um = 0.5 * (u0 + u1)
        for j in range(m):
            xt[j] = x[j] + 0.5 * dt * k1[j]
        cascade_output_and_deriv(um, xt, sec, gain, k2)
        for j in range(m):
            xt[j] = x[j] + 0.5 * dt * k2[j]
        cascade_output_and_deriv(um, xt, sec, gain, k3)
        for j in range(m):
            xt[j] = x[j] + dt * k3[j]
        cascade_output_and_deriv(u1, xt, sec, gain, k4)
        for j in range(m):
            x[j] += dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
    return y


def pad_sections(sec: np.ndarray, m: int) -> np.ndarray:
    """Append identity sections ``(s + 1)/(s + 1)`` so that ``sec`` has ``m`` rows.

    Lets operators of different sizes (e.g. an integer-order integral, ``m = 1``, beside
    fractional ones) share one ``(batch, m, 3)`` array. The padding rows ``(1, 1, 1)`` pass their
    input through unchanged and their states stay bounded (a pole at -1 rad/s), so they are
    harmless in an RK4 loop.

    Parameters
    ----------
    sec : ndarray, shape (k, 3)
        The continuous sections.
    m : int
        The number of rows wanted, >= k.

    Returns
    -------
    ndarray, shape (m, 3)
        ``sec`` followed by ``m - k`` identity sections.

    Raises
    ------
    ValueError
        If ``sec`` is not of shape (k, 3) or ``m < k``.
    """
    sec = np.asarray(sec, dtype=np.float64)
    if sec.ndim != 2 or sec.shape[1] != 3 or m < sec.shape[0]:
        raise ValueError(f"m must be >= the {sec.shape[0]} rows of sec (shape (k, 3)), got {m}")
    out = np.ones((m, 3))
    out[: sec.shape[0]] = sec
    return out


def pad_sos(sos: np.ndarray, m: int) -> np.ndarray:
    """Append identity sections ``(1, 0, 0, 1, 0, 0)`` so that ``sos`` has ``m`` rows.

    Parameters
    ----------
    sos : ndarray, shape (k, 6)
        Second-order sections.
    m : int
        The number of rows wanted, >= k.

    Returns
    -------
    ndarray, shape (m, 6)
        ``sos`` followed by ``m - k`` identity sections.

    Raises
    ------
    ValueError
        If ``sos`` is not of shape (k, 6) or ``m < k``.
    """
    sos = np.asarray(sos, dtype=np.float64)
    if sos.ndim != 2 or sos.shape[1] != 6 or m < sos.shape[0]:
        raise ValueError(f"m must be >= the {sos.shape[0]} rows of sos (shape (k, 6)), got {m}")
    out = np.zeros((m, 6))
    out[:, 0] = 1.0
    out[:, 3] = 1.0
    out[: sos.shape[0]] = sos
    return out


# --------------------------------------------------------------------------------------------
# The operator
# --------------------------------------------------------------------------------------------


class FractionalOperator:
    """Fractional differentiator ``D^c`` or integrator ``I^c``, ``0 < c <= 1``.

    The realisations are computed at construction; treat the object as read-only. It holds no
    simulation state (hence no ``reset``): the caller owns the state arrays
    (`initial_state`), so one operator serves any number of parallel simulations.

    Parameters
    ----------
    kind : {"derivative", "integral"}
        ``D^c`` (``s^c``) or ``I^c`` (``s^-c``).
    order : float
        ``c``, ``0 < c <= 1``; ``c == 1`` gives the exact integer operator.
    wb, wh : float
        Oustaloup band, rad/s, ``0 < wb < wh`` (unused when ``order == 1``, still validated).
    n : int
        Oustaloup ``N``: ``2n + 1`` zero/pole pairs (eq. 7).
    integral : {"exact-dc", "plain"}
        Realisation of a fractional integral: ``(1/s) * Oustaloup(s^(1-c))`` (exact integral
        action at DC) or Oustaloup ``s^(-c)``. Ignored for derivatives and for ``order == 1``.

    Raises
    ------
    ValueError
        Naming the parameter and its allowed values for an unknown ``kind`` or ``integral``, an
        order outside ``(0, 1]``, a bad band or a bad ``n``.
    """

    def __init__(
        self,
        kind: Literal["derivative", "integral"],
        order: float,
        wb: float = 1e-3,
        wh: float = 1e3,
        n: int = 5,
        integral: Literal["exact-dc", "plain"] = "exact-dc",
    ) -> None:
        if kind not in OPERATOR_KINDS:
            raise ValueError(f"kind must be one of {OPERATOR_KINDS}, got {kind!r}")
        if integral not in INTEGRAL_MODES:
            raise ValueError(f"integral must be one of {INTEGRAL_MODES}, got {integral!r}")
        if (
            not isinstance(order, Real)
            or isinstance(order, bool)
            or not math.isfinite(order)
            or not 0.0 < order <= 1.0
        ):
            raise ValueError(
                f"order must be a finite number in (0, 1] for the {kind}, got {order!r}"
            )
        self.kind: str = kind
        self.order: float = float(order)
        band: tuple[float, float] = _check_band(wb, wh)
        self.wb: float = band[0]
        self.wh: float = band[1]
        self.n: int = _check_n(n)
        self.integral: str = integral
        self.is_exact_derivative: bool = kind == "derivative" and self.order == 1.0
        self.is_integer: bool = self.order == 1.0
        sections: tuple[np.ndarray, float] = self._build_sections()
        self._sec: np.ndarray = sections[0]
        self._gain: float = sections[1]
        self._sos_cache: dict[float, np.ndarray] = {}
        self._gl_cache: dict[tuple[float, float], np.ndarray] = {}

    def __repr__(self) -> str:
        """Return the kind, order, band, size and integral form."""
        return (
            f"FractionalOperator(kind={self.kind!r}, order={self.order!r}, wb={self.wb!r}, "
            f"wh={self.wh!r}, n={self.n!r}, integral={self.integral!r})"
        )

    # ---- continuous realisation ------------------------------------------------------------

    def _build_sections(self) -> tuple[np.ndarray, float]:
        if self.is_exact_derivative:
            return np.empty((0, 3)), 1.0
        if self.is_integer:
            return np.array([[0.0, 1.0, 0.0]]), 1.0
        if self.kind == "derivative":
            c, with_integrator = self.order, False
        elif self.integral == "exact-dc":
            c, with_integrator = 1.0 - self.order, True
        else:
            c, with_integrator = -self.order, False
        zeros, poles, k = oustaloup(c, self.wb, self.wh, self.n)
        wz, wp = -zeros, -poles
        # Unit gain of each factor at its centre frequency sqrt(wz wp), see the module docstring.
        scale = np.sqrt(wp / wz)
        rows = [np.column_stack([scale, scale * wz, wp])]
        if with_integrator:
            rows.append(np.array([[0.0, 1.0, 0.0]]))
        sec = np.ascontiguousarray(np.vstack(rows), dtype=np.float64)
        gain = float(k * math.prod((1.0 / scale).tolist()))  # sequential, ISA-independent
        return sec, gain

    def continuous_sections(self) -> tuple[np.ndarray, float]:
        """First-order sections of the continuous realisation, for `cascade_output_and_deriv`.

        Returns
        -------
        sec : ndarray of float64, shape (m, 3), C-contiguous
            Rows ``(b1, b0, p)`` of ``H_i(s) = (b1 s + b0) / (s + p)`` (``b0``, ``p`` in rad/s),
            ascending corner frequency, the pure integrator ``(0, 1, 0)`` last. A fresh copy.
            ``m = 2n + 1`` for a fractional derivative or plain integral, ``2n + 2`` for the
            exact-dc integral, 1 for the integer integral.
        gain : float
            Overall gain on the cascade's output.

        Raises
        ------
        ExactDerivativeError
            For the exact integer derivative (``is_exact_derivative``): ``s`` is improper and has
            no state-space form; the closed loop must use the analytic error rate instead.
        """
        if self.is_exact_derivative:
            raise ExactDerivativeError(
                "the exact derivative (kind='derivative', order=1) has no state-space form; "
                "use the analytic rate of the input (check is_exact_derivative)"
            )
        return self._sec.copy(), self._gain

    @property
    def n_states(self) -> int:
        """Number of continuous states ``m`` (0 for the exact derivative)."""
        return int(self._sec.shape[0])

    def zpk(self) -> tuple[np.ndarray, np.ndarray, float]:
        """Return the continuous transfer function as (zeros, poles, gain), scipy convention.

        Returns
        -------
        zeros : ndarray
            The zeros [rad/s].
        poles : ndarray
            The poles [rad/s].
        gain : float
            The gain.
        """
        if self.is_exact_derivative:
            return np.zeros(1), np.zeros(0), 1.0
        b1, b0, p = self._sec.T
        lead = b1 != 0.0
        zeros = -b0[lead] / b1[lead]
        gain = self._gain * math.prod(b1[lead].tolist()) * math.prod(b0[~lead].tolist())
        return zeros, -p, gain

    def frequency_response(self, w: np.ndarray, dt: float | None = None) -> np.ndarray:
        """Frequency response ``H(j w)``.

        Parameters
        ----------
        w : array_like of float
            Angular frequencies, rad/s.
        dt : float, optional
            If given, the response of the sampled realisation `sos` at period ``dt`` (s),
            ``H(exp(j w dt))``; otherwise that of the continuous realisation.

        Returns
        -------
        ndarray of complex128, same shape as ``w``
            The response at each frequency.
        """
        w = np.asarray(w, dtype=np.float64)
        if dt is not None:
            sos = self.sos(dt)
            z = np.exp(1j * w * dt)
            zi1 = 1.0 / z
            h = np.ones(w.shape, dtype=np.complex128)
            for b0, b1, b2, _, a1, a2 in sos:
                h *= (b0 + b1 * zi1 + b2 * zi1**2) / (1.0 + a1 * zi1 + a2 * zi1**2)
            return h
        s = 1j * w
        if self.is_exact_derivative:
            return s.astype(np.complex128)
        h = np.full(w.shape, self._gain, dtype=np.complex128)
        # Product of the sections, not of expanded polynomials, to stay well conditioned.
        for b1, b0, p in self._sec:
            h *= (b1 * s + b0) / (s + p)
        return h

    # ---- sampled realisation ---------------------------------------------------------------

    def sos(self, dt: float = 1e-4) -> np.ndarray:
        """Second-order sections of the sampled realisation, for `sos_step`.

        Fractional operators: Tustin (``scipy.signal.bilinear_zpk``, no prewarping) of the
        continuous cascade's factors, the slowest factor paired with the fastest, the next
        slowest with the next fastest, and so on (``scipy.signal.zpk2sos`` per pair), the middle
        factor alone, and the integrator of the exact-dc integral alone in a last section
        ``dt/2 (1 + z^-1)/(1 - z^-1)`` with its pole exactly at ``z = 1``. The per-factor gain
        normalisation of the continuous cascade carries over (Tustin keeps gains at warped
        frequencies). Integer operators: backward difference ``(1 - z^-1)/dt`` (derivative, eqs.
        2 and 4) or trapezoid ``dt/2 (1 + z^-1)/(1 - z^-1)`` (integral).

        Parameters
        ----------
        dt : float
            Sampling period, s.

        Returns
        -------
        ndarray of float64, shape (m, 6), C-contiguous
            Rows ``(b0, b1, b2, 1, a1, a2)``; a fresh copy. ``m = n + 1`` for a fractional
            derivative or plain integral (the middle factor alone, ``b2 = a2 = 0``), ``n + 2``
            for the exact-dc integral, 1 for integer operators.
        """
        dt = _check_dt(dt)
        cached = self._sos_cache.get(dt)
        if cached is None:
            cached = self._build_sos(dt)
            self._sos_cache[dt] = cached
        return cached.copy()

    def _build_sos(self, dt: float) -> np.ndarray:
        if self.is_exact_derivative:
            return np.array([[1.0 / dt, -1.0 / dt, 0.0, 1.0, 0.0, 0.0]])
        if self.is_integer:
            # bilinear_zpk of 1/s is exactly the trapezoid rule; written out to avoid rounding.
            return np.array([[0.5 * dt, 0.5 * dt, 0.0, 1.0, -1.0, 0.0]])
        sec = self._sec
        integrator = sec[-1, 0] == 0.0
        lead = sec[:-1] if integrator else sec
        # Pair the slowest factor with the fastest, the next slowest with the next fastest, ...:
        # a section holding two poles (or zeros) near z = 1 would fix them only to
        # ~eps / |z1 - z2| through a1, a2 (about 1e-3 of the slow corners at dt = 1e-4) and
        # amplify the round-off of the state update by ~1/(1 - z)^2. The exact integrator keeps
        # its own section, so its pole stays exactly at z = 1.
        m = lead.shape[0]
        groups = [[i, m - 1 - i] for i in range(m // 2)]
        if m % 2:
            groups.append([m // 2])
        rows = [self._tustin_section(lead[g], dt) for g in groups]
        if integrator:
            rows.append(np.array([[0.5 * dt, 0.5 * dt, 0.0, 1.0, -1.0, 0.0]]))
        sos = np.vstack(rows)
        # The leftover gain, (wb wh)^(c/2) (1 for the default band), rides on section 0.
        sos[0, :3] *= self._gain
        return np.ascontiguousarray(sos, dtype=np.float64)

    @staticmethod
    def _tustin_section(factors: np.ndarray, dt: float) -> np.ndarray:
        # factors: rows (b1, b0, p) of one or two first-order lead/lag factors (b1 != 0).
        zeros = -factors[:, 1] / factors[:, 0]
        poles = -factors[:, 2]
        # Imported here: scipy.signal costs ~2 s at import, and only the sampled design needs it.
        from scipy import signal

        k = math.prod(factors[:, 0].tolist())
        zd, pd, kd = signal.bilinear_zpk(zeros, poles, k, 1.0 / dt)
        return signal.zpk2sos(zd, pd, kd)

    def gl_block(self, dt: float, memory: float) -> np.ndarray:
        """Build the Grunwald-Letnikov realisation at period ``dt`` with ``memory`` seconds of past.

        ``D^c u(t_k) ~ dt^-c sum_{j=0}^{N} w_j u(t_{k-j})``, ``N = round(memory / dt)``, at
        most `fohflc_gym.validation.MAX_MEMORY_SAMPLES` (100,000; else ``ValueError``) (the
        short-memory principle: older inputs are dropped; zero input before ``t_0``), with
        `gl_weights` of ``alpha = c``; a plain integral ``I^c`` uses ``alpha = -c``, the
        exact-dc integral ``(1/s) D^(1-c)`` the derivative of order ``1 - c`` followed by the
        trapezoid integrator. Integer orders keep `sos` (backward difference, trapezoid).

        Parameters
        ----------
        dt : float
            The sample period [s], > 0.
        memory : float
            The memory [s], finite and >= ``dt``.

        Returns
        -------
        ndarray of float64, shape (1 + ceil(N / 2), 6)
            A block `sos_step` recognises by ``[0, 3] = -1``: row 0 ``(w_0, dt^-alpha,
            N, -1, dt/2 or 0, 0)``, then ``(w_{2r-1}, w_{2r}, 0, 0, 0, 0)`` for row ``r``. Its
            state (``initial_state``-like zeros of shape (rows, 2)) holds the last N inputs.

        Raises
        ------
        ValueError
            If ``dt`` or ``memory`` is out of range, or N exceeds
            `fohflc_gym.validation.MAX_MEMORY_SAMPLES`.
        """
        dt = _check_dt(dt)
        if not (isinstance(memory, Real) and not isinstance(memory, bool)
                and math.isfinite(memory) and memory >= dt):
            raise ValueError(f"gl_memory must be a finite number >= the sample period "
                             f"({dt:g} s), got {memory!r}")
        # N past inputs are held and summed at every sample: capped, or a memory of 1e6 s at
        # 1e-3 s asked for 1e9 weights (a MemoryError, or a SystemError from numpy)
        check.memory_samples("gl_memory", float(memory), dt, "the sample period")
        if self.is_integer:
            return self.sos(dt)
        key = (dt, float(memory))
        cached = self._gl_cache.get(key)
        if cached is not None:
            return cached.copy()
        n = max(1, int(round(memory / dt)))
        trapezoid = 0.0
        if self.kind == "derivative":
            alpha = self.order
        elif self.integral == "plain":
            alpha = -self.order
        else:
            alpha, trapezoid = 1.0 - self.order, 0.5 * dt
        w = gl_weights(alpha, n)
        rows = 1 + (n + 1) // 2
        blk = np.zeros((rows, 6))
        blk[0, :5] = (w[0], math.pow(dt, -alpha), float(n), -1.0, trapezoid)
        tail = np.zeros(2 * (rows - 1))
        tail[:n] = w[1:]
        blk[1:, 0] = tail[0::2]
        blk[1:, 1] = tail[1::2]
        self._gl_cache[key] = blk
        return blk.copy()

    # ---- state and simulation --------------------------------------------------------------

    def initial_state(
        self, timing: Literal["sampled", "continuous"] = "sampled", dt: float = 1e-4
    ) -> np.ndarray:
        """Return the state at rest (zero input for all past time): zeros.

        Parameters
        ----------
        timing : {"sampled", "continuous"}, default "sampled"
            The realisation the state is for.
        dt : float, default 1e-4
            The sample period of the sampled realisation [s].

        Returns
        -------
        ndarray of float64
            Shape ``(m, 2)`` for ``timing="sampled"`` (matching ``sos(dt)``), ``(m,)`` for
            ``"continuous"`` (matching ``continuous_sections()``; shape ``(0,)`` for the exact
            derivative, which has no states).

        Raises
        ------
        ValueError
            For another timing.
        """
        if timing == "sampled":
            return np.zeros((self.sos(dt).shape[0], 2))
        if timing == "continuous":
            return np.zeros(self.n_states)
        raise ValueError(f"timing must be one of {TIMINGS}, got {timing!r}")

    def simulate(
        self,
        u: np.ndarray,
        dt: float = 1e-4,
        timing: Literal["sampled", "continuous"] = "sampled",
    ) -> np.ndarray:
        """Response to the input samples ``u[k] = u(k dt)`` from rest.

        ``timing="sampled"`` runs the second-order sections of `sos` at period ``dt``
        (output sample ``y[k]`` is computed from ``u[0..k]``). ``timing="continuous"`` integrates
        the cascade by fixed-step RK4 with step ``dt``, the input linearly interpolated between
        samples, and returns the output at the sample instants; for the exact derivative (no
        states) it returns the derivative of the samples by second-order finite differences
        (``numpy.gradient``), since the interpolant has no derivative at the knots.

        Parameters
        ----------
        u : array_like of float, shape (N,)
            Input samples.
        dt : float, default 1e-4
            Sampling period / RK4 step [s].
        timing : {"sampled", "continuous"}, default "sampled"
            The realisation to run.

        Returns
        -------
        ndarray of float64, shape (N,)
            The output samples.
        """
        dt = _check_dt(dt)
        u = np.ascontiguousarray(u, dtype=np.float64)
        if u.ndim != 1:
            raise ValueError(f"u must be one-dimensional, got shape {u.shape}")
        if timing == "sampled":
            return _sosfilt(u, self.sos(dt), self.initial_state("sampled", dt))
        if timing == "continuous":
            if self.is_exact_derivative:
                return np.gradient(u, dt) if u.size > 1 else np.zeros_like(u)
            sec, gain = self.continuous_sections()
            return _rk4_cascade(u, dt, sec, gain, np.zeros(sec.shape[0]))
        raise ValueError(f"timing must be one of {TIMINGS}, got {timing!r}")
