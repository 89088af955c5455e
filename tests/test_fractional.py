"""Tests of the fractional operators (paper section 3.2, eqs. 7-10)."""

from __future__ import annotations

from math import gamma

import numba
import numpy as np
import pytest
from scipy import signal

from fohflc_gym.fractional import (
    ExactDerivativeError,
    FractionalOperator,
    cascade_output_and_deriv,
    oustaloup,
    pad_sections,
    pad_sos,
    sos_step,
)

WB, WH = 1e-3, 1e3
FRACTIONAL_ORDERS = (1e-4, 0.05, 0.2, 0.5, 0.8, 0.95, 0.9999)
# (kind, integral) for every realisation of a fractional operator.
VARIANTS = (("derivative", "exact-dc"), ("integral", "exact-dc"), ("integral", "plain"))


def _log_errors(h: np.ndarray, w: np.ndarray, c: float) -> tuple[float, float]:
    """Max |ln|H| - c ln w| and max phase error (degrees) against (j w)^c."""
    exact = (1j * w) ** c
    mag = np.max(np.abs(np.log(np.abs(h) / np.abs(exact))))
    phase = np.degrees(np.max(np.abs(np.angle(h / exact))))
    return float(mag), float(phase)


def _target_order(kind: str, c: float) -> float:
    return c if kind == "derivative" else -c


# --------------------------------------------------------------------------------------------
# oustaloup()
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("c", [-0.9999, -0.9, -0.5, -0.1, 0.1, 0.3, 0.5, 0.7, 0.9, 0.9999])
def test_oustaloup_matches_fractional_power_inside_band(c: float) -> None:
    zeros, poles, gain = oustaloup(c, WB, WH, 5)
    assert zeros.dtype == poles.dtype == np.float64
    assert zeros.shape == poles.shape == (11,)
    assert np.all(zeros < 0) and np.all(poles < 0)
    assert gain == pytest.approx(WH**c)

    def errors(lo: float, hi: float) -> tuple[float, float]:
        w = np.logspace(np.log10(lo), np.log10(hi), 1201)
        _, h = signal.freqs_zpk(zeros, poles, gain, w)
        return _log_errors(h, w, c)

    # Measured maxima for N = 5 over [1e-3, 1e3] (ratio to |c|): middle two decades
    # 0.8e-3 in ln|H|, 0.58 deg; middle four decades 5.0e-3, 5.7 deg; the whole band (edges
    # included, where the phase is only half of c * 90 deg) 0.35, 45.0 deg.
    mag, phase = errors(1e-1, 1e1)
    assert mag <= 1e-3 and phase <= 0.65 * abs(c)
    mag, phase = errors(1e-2, 1e2)
    assert mag <= 6e-3 and phase <= 6.0 * abs(c)
    mag, phase = errors(WB, WH)
    assert mag <= 0.36 * abs(c) and phase <= 46.0 * abs(c)


@pytest.mark.parametrize("c", [-0.7, 0.3, 0.9])
def test_oustaloup_eqs_8_to_10(c: float) -> None:
    wb, wh, n = 1e-2, 1e4, 3
    zeros, poles, gain = oustaloup(c, wb, wh, n)
    k = np.arange(-n, n + 1)
    np.testing.assert_allclose(-poles, wb * (wh / wb) ** ((k + n + 0.5 + c / 2) / (2 * n + 1)))
    np.testing.assert_allclose(-zeros, wb * (wh / wb) ** ((k + n + 0.5 - c / 2) / (2 * n + 1)))
    assert gain == pytest.approx(wh**c)
    # The approximation's DC gain is wb^c and its gain at infinity wh^c.
    assert gain * np.prod(zeros / poles) == pytest.approx(wb**c)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"order": 1.0}, "order"),
        ({"order": -1.0}, "order"),
        ({"order": float("nan")}, "order"),
        ({"order": 0.5, "wb": 1e3, "wh": 1e3}, "wb"),
        ({"order": 0.5, "wb": 10.0, "wh": 1.0}, "wb"),
        ({"order": 0.5, "wb": 0.0}, "wb"),
        ({"order": 0.5, "wb": -1.0}, "wb"),
        ({"order": 0.5, "wh": float("inf")}, "wh"),
        ({"order": 0.5, "n": 0}, "n"),
        ({"order": 0.5, "n": 2.5}, "n"),
        ({"order": 0.5, "n": True}, "n"),
    ],
)
def test_oustaloup_bad_input(kwargs: dict, name: str) -> None:
    with pytest.raises(ValueError, match=rf"\b{name}\b"):
        oustaloup(**kwargs)


# --------------------------------------------------------------------------------------------
# FractionalOperator: construction, realisations
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("args", "kwargs", "name"),
    [
        (("differentiator", 0.5), {}, "kind"),
        (("derivative", 0.0), {}, "order"),
        (("integral", 1.5), {}, "order"),
        (("integral", -0.5), {}, "order"),
        (("derivative", float("nan")), {}, "order"),
        (("integral", 0.5), {"integral": "exact"}, "integral"),
        (("derivative", 0.5), {"wb": 1e3, "wh": 1e-3}, "wb"),
        (("derivative", 0.5), {"n": -1}, "n"),
    ],
)
def test_operator_bad_input(args: tuple, kwargs: dict, name: str) -> None:
    with pytest.raises(ValueError, match=rf"\b{name}\b"):
        FractionalOperator(*args, **kwargs)


def test_operator_bad_call_arguments() -> None:
    op = FractionalOperator("derivative", 0.5)
    with pytest.raises(ValueError, match=r"\bdt\b"):
        op.sos(0.0)
    with pytest.raises(ValueError, match=r"\bdt\b"):
        op.simulate(np.zeros(4), dt=float("nan"))
    with pytest.raises(ValueError, match=r"\btiming\b"):
        op.simulate(np.zeros(4), dt=1e-3, timing="zoh")
    with pytest.raises(ValueError, match=r"\bu\b"):
        op.simulate(np.zeros((2, 2)), dt=1e-3)


def test_error_message_lists_allowed_values() -> None:
    with pytest.raises(ValueError, match=r"derivative.*integral"):
        FractionalOperator("fractional", 0.5)
    with pytest.raises(ValueError, match=r"exact-dc.*plain"):
        FractionalOperator("integral", 0.5, integral="dc")


@pytest.mark.parametrize(("kind", "integral"), VARIANTS)
@pytest.mark.parametrize("c", [0.2, 0.7])
def test_sections_realise_oustaloup(kind: str, integral: str, c: float) -> None:
    wb, wh = 1e-2, 1e4  # an asymmetric band, so the leftover gain (wb wh)^(c/2) is not 1
    op = FractionalOperator(kind, c, wb=wb, wh=wh, integral=integral)
    sec, gain = op.continuous_sections()
    assert sec.dtype == np.float64 and sec.flags.c_contiguous and sec.shape[1] == 3
    exact_dc = kind == "integral" and integral == "exact-dc"
    assert sec.shape[0] == (12 if exact_dc else 11) == op.n_states
    if exact_dc:
        np.testing.assert_array_equal(sec[-1], [0.0, 1.0, 0.0])  # the integrator, last
    assert np.all(np.diff(sec[:11, 2]) > 0)  # ascending corner frequencies

    base = 1.0 - c if exact_dc else _target_order(kind, c)
    zeros, poles, k = oustaloup(base, wb, wh, 5)
    w = np.logspace(-5, 6, 300)
    _, h_ref = signal.freqs_zpk(zeros, poles, k, w)
    if exact_dc:
        h_ref = h_ref / (1j * w)
    np.testing.assert_allclose(op.frequency_response(w), h_ref, rtol=1e-12)
    z, p, kk = op.zpk()
    np.testing.assert_allclose(signal.freqs_zpk(z, p, kk, w)[1], h_ref, rtol=1e-12)
    # Each factor has unit gain at its centre frequency (the conditioning choice).
    lead = sec[sec[:, 0] != 0.0]
    wc = np.sqrt(lead[:, 1] / lead[:, 0] * lead[:, 2])
    np.testing.assert_allclose(
        np.abs((lead[:, 0] * 1j * wc + lead[:, 1]) / (1j * wc + lead[:, 2])), 1.0, rtol=1e-12
    )
    assert gain == pytest.approx((wb * wh) ** (base / 2))


def test_default_band_needs_no_leftover_gain() -> None:
    for kind, integral in VARIANTS:
        _, gain = FractionalOperator(kind, 0.6, integral=integral).continuous_sections()
        assert gain == pytest.approx(1.0, rel=1e-12)


def test_exact_derivative_has_no_state_space_form() -> None:
    op = FractionalOperator("derivative", 1.0)
    assert op.is_exact_derivative and op.n_states == 0
    with pytest.raises(ExactDerivativeError, match="is_exact_derivative"):
        op.continuous_sections()
    assert issubclass(ExactDerivativeError, ValueError)
    w = np.logspace(-2, 2, 5)
    np.testing.assert_allclose(op.frequency_response(w), 1j * w)
    assert op.initial_state("continuous").shape == (0,)
    np.testing.assert_array_equal(op.sos(1e-4), [[1e4, -1e4, 0.0, 1.0, 0.0, 0.0]])
    assert not FractionalOperator("integral", 1.0).is_exact_derivative
    assert not FractionalOperator("derivative", 0.9999).is_exact_derivative


def test_integer_integral_realisations() -> None:
    for integral in ("exact-dc", "plain"):
        op = FractionalOperator("integral", 1.0, integral=integral)
        sec, gain = op.continuous_sections()
        np.testing.assert_array_equal(sec, [[0.0, 1.0, 0.0]])
        assert gain == 1.0
        np.testing.assert_array_equal(op.sos(1e-3), [[5e-4, 5e-4, 0.0, 1.0, -1.0, 0.0]])


# --------------------------------------------------------------------------------------------
# Time responses
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("timing", ["continuous", "sampled"])
@pytest.mark.parametrize(("kind", "integral"), VARIANTS)
@pytest.mark.parametrize("c", [0.2, 0.5, 0.8, 0.9999])
def test_ramp_response(timing: str, kind: str, integral: str, c: float) -> None:
    # D^c t = t^(1-c)/Gamma(2-c), I^c t = t^(1+c)/Gamma(2+c). The window t in [1, 100] s maps
    # to frequencies ~1/t well inside [1e-3, 1e3] rad/s. The error comes from the low band
    # edge: the ramp's spectrum is concentrated at low frequency, so the relative error grows
    # like wb * t (measured: at most 1.67 wb t over every case here, i.e. <= 0.17 % at t = 1 s,
    # <= 1.7 % at 10 s, <= 17 % at 100 s); the high edge contributes < 1e-6. dt = 1e-3 s keeps
    # RK4 and Tustin far below that (they agree to ~1e-6).
    dt = 1e-3
    t = np.arange(0.0, 100.0 + dt / 2, dt)
    op = FractionalOperator(kind, c, integral=integral)
    y = op.simulate(t, dt, timing=timing)
    c_out = 1.0 - c if kind == "derivative" else 1.0 + c
    exact = t**c_out / gamma(1.0 + c_out)
    sel = t >= 1.0
    rel = np.abs(y[sel] / exact[sel] - 1.0)
    assert np.all(rel <= 1.8 * WB * t[sel])


def test_integer_operators_on_sine() -> None:
    dt = 1e-4
    t = np.arange(0.0, 10.0, dt)
    u = np.sin(t)
    d = FractionalOperator("derivative", 1.0)
    i = FractionalOperator("integral", 1.0)
    # Backward difference: (sin t_k - sin t_{k-1})/T = cos(t_k - T/2) + O(T^2).
    y = d.simulate(u, dt, "sampled")
    np.testing.assert_allclose(y[1:], np.cos(t[1:] - dt / 2), atol=1e-8)
    assert np.abs(y[1:] - np.cos(t[1:])).max() <= 0.51 * dt
    # Continuous: the exact derivative of the samples (second-order differences).
    y = d.simulate(u, dt, "continuous")
    np.testing.assert_allclose(y[1:-1], np.cos(t[1:-1]), atol=dt**2)
    # Integrals: trapezoid (sampled) and RK4 of 1/s with linear interpolation, both O(T^2).
    for timing in ("sampled", "continuous"):
        y = i.simulate(u, dt, timing)
        np.testing.assert_allclose(y, 1.0 - np.cos(t), atol=1e-8)


def test_continuous_and_sampled_agree_as_dt_shrinks() -> None:
    for kind, integral in VARIANTS:
        for c in (0.3, 0.9999):
            op = FractionalOperator(kind, c, integral=integral)
            errs = []
            for dt in (1e-3, 1e-4):
                t = np.arange(0.0, 2.0 + dt / 2, dt)
                u = 1.0 - np.cos(3.0 * t)
                y_s = op.simulate(u, dt, "sampled")
                y_c = op.simulate(u, dt, "continuous")
                errs.append(np.abs(y_s - y_c).max() / np.abs(y_c).max())
            # Both discretisations are second order in dt: measured ratios 69-120. The one
            # exception is I^0.9999 (exact-dc), nearly a pure integrator, where RK4 on the
            # interpolated input and the trapezoid rule are the same algorithm and only
            # round-off (~1e-9) is left.
            assert errs[1] <= 1e-5, (kind, integral, c, errs)
            assert errs[0] / errs[1] >= 50.0 or max(errs) <= 1e-8, (kind, integral, c, errs)


def test_exact_dc_integral_action() -> None:
    # Below wb, Oustaloup(s^(1-c)) tends to its DC gain wb^(1-c), so the exact-dc realisation
    # (1/s) Oustaloup(s^(1-c)) tends to wb^(1-c)/s: a true integrator (infinite DC gain),
    # whose step response grows with slope wb^(1-c) for t >> 1/wb. The plain Oustaloup s^(-c)
    # tends to the finite DC gain wb^(-c).
    w = np.array([1e-9, 1e-8])
    for c in (0.1, 0.5, 0.9):
        h = FractionalOperator("integral", c).frequency_response(w)
        np.testing.assert_allclose(1j * w * h, WB ** (1 - c), rtol=1e-5)
        h = FractionalOperator("integral", c, integral="plain").frequency_response(w)
        np.testing.assert_allclose(h, WB ** (-c), rtol=1e-5)

    # Step responses with a narrow band so that t >> 1/wb is reached quickly.
    wb, wh, c, dt = 0.1, 10.0, 0.5, 1e-2
    t = np.arange(0.0, 400.0 + dt / 2, dt)
    u = np.ones_like(t)
    for timing in ("continuous", "sampled"):
        y = FractionalOperator("integral", c, wb=wb, wh=wh).simulate(u, dt, timing)
        slope = (y[-1] - y[-10001]) / 100.0
        assert slope == pytest.approx(wb ** (1 - c), rel=1e-6)
        y = FractionalOperator("integral", c, wb=wb, wh=wh, integral="plain").simulate(
            u, dt, timing
        )
        assert y[-1] == pytest.approx(wb ** (-c), rel=1e-6)


# --------------------------------------------------------------------------------------------
# Sampled realisation
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("dt", [5e-5, 1e-4, 1e-3])
def test_sos_poles_inside_unit_circle(dt: float) -> None:
    orders = np.concatenate([[1e-4, 1e-3], np.linspace(0.01, 0.99, 50), [0.999, 0.9999]])
    integrator = np.array([1.0, -1.0, 0.0])
    for kind, integral in VARIANTS:
        for c in orders:
            sos = FractionalOperator(kind, float(c), integral=integral).sos(dt)
            assert sos.dtype == np.float64 and sos.flags.c_contiguous and sos.shape[1] == 6
            assert np.all(sos[:, 3] == 1.0)
            for row in sos:
                if np.array_equal(row[3:], integrator):
                    assert kind == "integral" and integral == "exact-dc"
                    continue
                roots = np.roots(np.trim_zeros(row[3:], "b"))
                assert np.all(np.abs(roots) < 1.0), (kind, integral, c, dt, roots)
            n_int = sum(np.array_equal(r[3:], integrator) for r in sos)
            assert n_int == (1 if integral == "exact-dc" and kind == "integral" else 0)


@pytest.mark.parametrize(("kind", "integral"), VARIANTS)
@pytest.mark.parametrize("dt", [5e-5, 1e-4, 1e-3])
def test_sos_is_tustin_of_the_cascade(kind: str, integral: str, dt: float) -> None:
    # Tustin maps the analog response at w_a = (2/T) tan(w T/2) to the digital one at w.
    op = FractionalOperator(kind, 0.6, integral=integral)
    w = np.concatenate([np.logspace(-6, 0, 30), np.linspace(1.0, 0.95 * np.pi / dt, 500)])
    w_analog = 2.0 / dt * np.tan(w * dt / 2.0)
    np.testing.assert_allclose(
        op.frequency_response(w, dt=dt), op.frequency_response(w_analog), rtol=5e-6
    )


def test_sos_stays_accurate_where_transfer_function_form_fails() -> None:
    # The same order-11 filter in direct (b, a) form: the coefficients cannot hold the poles
    # clustered near z = 1 (1 - p T for p in [1e-3, 1e3] rad/s), so the recomputed roots leave
    # the unit circle and the filter diverges, while the sections track the continuous cascade.
    op = FractionalOperator("derivative", 0.5)
    dt = 1e-4
    sos = op.sos(dt)
    b, a = signal.sos2tf(sos)
    assert np.abs(np.roots(a)).max() > 1.01
    t = np.arange(0.0, 2.0, dt)
    u = 1.0 - np.cos(3.0 * t)
    y_sos = op.simulate(u, dt, "sampled")
    y_ref = op.simulate(u, dt, "continuous")
    assert np.abs(y_sos - y_ref).max() <= 1e-5 * np.abs(y_ref).max()
    with np.errstate(all="ignore"):
        y_tf = signal.lfilter(b, a, u)
    assert not np.all(np.abs(y_tf - y_ref) <= 1e-2 * np.abs(y_ref).max())


def test_sos_step_matches_scipy_sosfilt() -> None:
    rng = np.random.default_rng(0)
    u = rng.standard_normal(3000)
    for kind, integral, c in (*((k, i, 0.4) for k, i in VARIANTS), ("derivative", "plain", 1.0)):
        op = FractionalOperator(kind, c, integral=integral)
        sos = op.sos(1e-3)
        zi = op.initial_state("sampled", 1e-3)
        assert zi.shape == (sos.shape[0], 2) and not zi.any()
        y = np.array([sos_step(x, sos, zi) for x in u])
        np.testing.assert_allclose(y, signal.sosfilt(sos, u), rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(op.simulate(u, 1e-3), y, rtol=1e-12, atol=1e-14)


# --------------------------------------------------------------------------------------------
# Kernels inside another compiled loop, on views of larger arrays
# --------------------------------------------------------------------------------------------


@numba.njit(cache=False)
def _two_operators_rk4(u, dt, sec_a, gain_a, sec_b, gain_b, sos, zi):
    # What a closed-loop kernel does: several operators' states packed in one vector; the
    # continuous operators integrated by RK4 (input held over the step), a sampled one beside.
    ma = sec_a.shape[0]
    m = ma + sec_b.shape[0]
    x = np.zeros(m)
    k1 = np.empty(m)
    k2 = np.empty(m)
    k3 = np.empty(m)
    k4 = np.empty(m)
    xt = np.empty(m)
    out = np.empty((u.shape[0], 3))
    for n in range(u.shape[0]):
        ya = cascade_output_and_deriv(u[n], x[:ma], sec_a, gain_a, k1[:ma])
        yb = cascade_output_and_deriv(u[n], x[ma:], sec_b, gain_b, k1[ma:])
        out[n, 0] = ya
        out[n, 1] = yb
        out[n, 2] = sos_step(u[n], sos, zi[1])
        for stage in range(3):
            kin = k1 if stage == 0 else (k2 if stage == 1 else k3)
            kout = k2 if stage == 0 else (k3 if stage == 1 else k4)
            h = 0.5 * dt if stage < 2 else dt
            for j in range(m):
                xt[j] = x[j] + h * kin[j]
            cascade_output_and_deriv(u[n], xt[:ma], sec_a, gain_a, kout[:ma])
            cascade_output_and_deriv(u[n], xt[ma:], sec_b, gain_b, kout[ma:])
        for j in range(m):
            x[j] += dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
    return out


def test_kernels_compose_in_njit_on_views() -> None:
    dt = 1e-3
    a = FractionalOperator("derivative", 0.7)
    b = FractionalOperator("integral", 0.3)
    sec_a, gain_a = a.continuous_sections()
    sec_b, gain_b = b.continuous_sections()
    sos = a.sos(dt)
    zi = np.zeros((3, sos.shape[0], 2))  # a batch of states; the kernel updates zi[1] only
    u = np.ones(2000)  # a held step: RK4 with held input equals the interpolated one here
    out = _two_operators_rk4(u, dt, sec_a, gain_a, sec_b, gain_b, sos, zi)
    np.testing.assert_allclose(out[:, 0], a.simulate(u, dt, "continuous"), rtol=1e-12)
    np.testing.assert_allclose(out[:, 1], b.simulate(u, dt, "continuous"), rtol=1e-12, atol=0)
    np.testing.assert_allclose(out[:, 2], a.simulate(u, dt, "sampled"), rtol=1e-12)
    assert not zi[0].any() and not zi[2].any() and zi[1].any()


def test_cascade_kernel_formula() -> None:
    sec = np.array([[1.0, 2.0, 3.0], [0.0, 1.0, 0.0], [0.5, 0.25, 4.0]])
    x = np.array([0.1, -0.2, 0.3])
    dx = np.empty(3)
    u = 0.7
    y = cascade_output_and_deriv(u, x, sec, 2.0, dx)
    v, expect_dx = u, []
    for (b1, b0, p), xi in zip(sec, x, strict=True):
        expect_dx.append(v - p * xi)
        v = (b0 - b1 * p) * xi + b1 * v
    np.testing.assert_allclose(dx, expect_dx, rtol=1e-15)
    assert y == pytest.approx(2.0 * v, rel=1e-15)


def test_padding_is_identity() -> None:
    dt = 1e-3
    rng = np.random.default_rng(1)
    u = rng.standard_normal(500)
    op = FractionalOperator("integral", 1.0)
    sec, gain = op.continuous_sections()
    padded = pad_sections(sec, 12)
    assert padded.shape == (12, 3) and padded.flags.c_contiguous
    x, dx = np.zeros(12), np.empty(12)
    x[0] = 2.0  # integrator state: output 2.0, passed through by the padding
    x[1:] = 2.0  # padding states in equilibrium with that input
    y = cascade_output_and_deriv(0.3, x, padded, gain, dx)
    assert y == 2.0 and dx[0] == 0.3 and np.all(dx[1:] == 0.0)
    sos = pad_sos(op.sos(dt), 6)
    zi = np.zeros((6, 2))
    y = np.array([sos_step(v, sos, zi) for v in u])
    np.testing.assert_allclose(y, op.simulate(u, dt), rtol=1e-13, atol=1e-15)
    with pytest.raises(ValueError, match=r"\bm\b"):
        pad_sos(sos, 2)
