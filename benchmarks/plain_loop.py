"""A plain numba loop of the FOHFLC closed loop in ``continuous`` timing: the speed reference.

This is the loop a competent engineer writes first, straight from the paper and docs/design.md, and
deliberately independent of ``fohflc_gym.engine`` and ``fohflc_gym.control.kernels``:

- one flat state vector: 4 plant states, then the states of the four operators
  (D^gamma1 e1, D^gamma2 e2, then the operators on the fuzzy outputs y1, y2);
- a derivative function computing the reference (cubic segments, eqs. 15-17), the errors, the
  operators as first-order cascades, the four Mamdani inferences
  (:func:`fohflc_gym.fuzzy.mamdani_centroid`, the model itself), eq. 6, the payload staircase and
  the plant (eq. 1, written out here from the paper and Table 1);
- the project's default readings (docs/assumptions.md): eqs. 4-5 as printed,
  ``tau_F = Ku y + Kd I^delta(dy/dt) = Ku y + Kd D^(1-delta) y`` (``pi_form="literal"``), and
  gravity on joint 1 only (``g22 = 0``); the original design brief's first readings,
  ``tau_F = Ku y + Kd I^delta y`` (``pi_form="integral"``) and eq. 1 with ``g22``, are options;
- classical RK4 with the controllers evaluated at every stage, trapezoid IAE on the step grid.

The operators are realised from Oustaloup's zeros and poles
(:func:`fohflc_gym.fractional.oustaloup`, eqs. 7-10) as *unnormalised* factors
``(s + z)/(s + p)``, state ``x' = -p x + v``, output ``v + (z - p) x``, the gain ``wh^c``
applied at the end; the exact-dc integral ``(1/s) Oustaloup(s^(1-delta))`` (integral form) has
its integrator *first*. This differs from the project's realisation (unit-gain factors,
integrator last) by a linear change of state coordinates only, under which RK4 is invariant in
exact arithmetic, so both must give the same IAE to rounding.
Orders equal to 1 (IOHFLC) use the measured error rate (derivative), and on the fuzzy output
the identity (literal form) or a bare integrator (integral form).

Only the nominal scenario (Table 1 plant, staircase payload, paper reference, no disturbance,
zero initial state, no torque limit), Oustaloup N = 5 on [1e-3, 1e3] rad/s, the exact-dc
integral and cross coupling are implemented.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from fohflc_gym.fractional import oustaloup
from fohflc_gym.fuzzy import CFOFLC_RULES, FOFLC_RULES, mamdani_centroid

# Table 1 (SI units) and gravity.
M1, M2 = 0.392924, 0.094403
L1, L2 = 0.2032, 0.1524
LC1, LC2 = 0.104648, 0.081788
I11, I22 = 0.0011411, 0.0020247
B11, B21 = 0.141231, 0.3530776
GRAV = 9.81
# Fig. 2 payload staircase [kg], changing at t = 1, 2, 3 s.
PAYLOAD = np.array([0.56699, 0.42524, 0.28349, 0.14174])
DURATION = 4.0
MAX_ANGLE, MAX_RATE = 100.0, 1.0e4  # the evaluator's divergence box

RULES7 = np.ascontiguousarray(np.array(FOFLC_RULES, dtype=np.int64))
RULES3 = np.ascontiguousarray(np.array(CFOFLC_RULES, dtype=np.int64))
MAX_FACTORS = 11  # 2n + 1 with n = 5


@njit(cache=True)
def reference(t):
    """theta_ref and its rate for both joints: cubic via-point segments, zero end velocities."""
    if t <= 0.0:
        return 0.0, 0.0, 0.0, 0.0
    if t >= 4.0:
        return 0.5, 4.0, 0.0, 0.0
    if t < 2.0:
        s, a1, b1, a2, b2 = t / 2.0, 0.0, 1.0, 0.0, 2.0
    else:
        s, a1, b1, a2, b2 = (t - 2.0) / 2.0, 1.0, 0.5, 2.0, 4.0
    shape = 3.0 * s * s - 2.0 * s * s * s
    dshape = (6.0 * s - 6.0 * s * s) / 2.0
    return (a1 + (b1 - a1) * shape, a2 + (b2 - a2) * shape,
            (b1 - a1) * dshape, (b2 - a2) * dshape)


@njit(cache=True)
def payload(t):
    if t < 1.0:
        return PAYLOAD[0]
    if t < 2.0:
        return PAYLOAD[1]
    if t < 3.0:
        return PAYLOAD[2]
    return PAYLOAD[3]


@njit(cache=True)
def plant_accel(th1, th2, w1, w2, tau1, tau2, mo, g22_on):
    """Eq. 1 solved for the joint accelerations; ``g22_on = 0`` drops gravity on joint 2."""
    c2 = np.cos(th2)
    s2 = np.sin(th2)
    z11 = (I11 + I22 + M1 * LC1 ** 2 + M2 * L1 ** 2 + M2 * LC2 ** 2 + 2 * M2 * L1 * LC2 * c2
           + mo * L1 ** 2 + mo * L2 ** 2 + 2 * mo * L1 * L2 * c2)
    z12 = I22 + M2 * LC2 ** 2 + M2 * L1 * LC2 * c2 + mo * L2 ** 2 + mo * L1 * L2 * c2
    z22 = I22 + M2 * LC2 ** 2 + mo * L2 ** 2
    b1 = -(M2 * L1 * LC2 + mo * L1 * L2) * (2 * w1 + w2) * w2 * s2
    b2 = (M2 * L1 * LC2 + mo * L1 * L2) * w1 * w1 * s2
    c12 = np.cos(th1 + th2)
    g1 = (M1 * LC1 * GRAV * np.cos(th1) + M2 * GRAV * (LC2 * c12 + L1 * np.cos(th1))
          + mo * GRAV * (L2 * c12 + L1 * np.cos(th1)))
    g2 = g22_on * (M2 * LC2 * GRAV * c12 + mo * L2 * GRAV * c12)
    r1 = tau1 - b1 - B11 * w1 - g1
    r2 = tau2 - b2 - B21 * w2 - g2
    det = z11 * z22 - z12 * z12
    return (z22 * r1 - z12 * r2) / det, (z11 * r2 - z12 * r1) / det


@njit(cache=True)
def operator(j, u, x, dx, off, integ, nfac, fz, fp, fk):
    """Output of operator j for input u; writes its state derivatives into dx."""
    o = off[j]
    v = u
    if integ[j]:
        dx[o] = v
        v = x[o]
        o += 1
    for i in range(nfac[j]):
        dx[o + i] = v - fp[j, i] * x[o + i]
        v = v + (fz[j, i] - fp[j, i]) * x[o + i]
    return fk[j] * v


@njit(cache=True)
def deriv(t, x, dx, g, off, integ, nfac, fz, fp, fk, use_rate, g22_on, r7, r3):
    """Closed-loop right-hand side. g: the 14 gains Kp1 Kr1 Ku1 Kd1 Kp2 Kr2 Ku2 Kp3 Kr3 Ku3
    Kp4 Kr4 Ku4 Kd2."""
    ref1, ref2, dref1, dref2 = reference(t)
    e1 = ref1 - x[0]
    e2 = ref2 - x[1]
    if use_rate[0]:
        d1 = dref1 - x[2]
    else:
        d1 = operator(0, e1, x, dx, off, integ, nfac, fz, fp, fk)
    if use_rate[1]:
        d2 = dref2 - x[3]
    else:
        d2 = operator(1, e2, x, dx, off, integ, nfac, fz, fp, fk)
    # FOFLC of each link (7x7 rules), the operator on its output, the cross C-FOFLCs (3x3).
    y1 = mamdani_centroid(g[0] * e1, g[1] * d1, r7, 7)
    y2 = mamdani_centroid(g[10] * e2, g[11] * d2, r7, 7)
    i1 = operator(2, y1, x, dx, off, integ, nfac, fz, fp, fk)
    i2 = operator(3, y2, x, dx, off, integ, nfac, fz, fp, fk)
    c1 = g[6] * mamdani_centroid(g[4] * e2, g[5] * d2, r3, 3)
    c2 = g[9] * mamdani_centroid(g[7] * e1, g[8] * d1, r3, 3)
    tau1 = g[2] * y1 + g[3] * i1 + c1
    tau2 = g[12] * y2 + g[13] * i2 + c2
    a1, a2 = plant_accel(x[0], x[1], x[2], x[3], tau1, tau2, payload(t), g22_on)
    dx[0] = x[2]
    dx[1] = x[3]
    dx[2] = a1
    dx[3] = a2


@njit(cache=True)
def run_one(g, off, integ, nfac, fz, fp, fk, use_rate, n_states, n_steps, dt, g22_on, r7, r3,
            out):
    """One 4 s episode from rest; out = [IAE1, IAE2, diverged, t_end]."""
    x = np.zeros(n_states)
    xs = np.empty(n_states)
    k1 = np.empty(n_states)
    k2 = np.empty(n_states)
    k3 = np.empty(n_states)
    k4 = np.empty(n_states)
    iae1 = 0.0
    iae2 = 0.0
    ea1 = 0.0  # the reference starts at the initial state
    ea2 = 0.0
    diverged = 0.0
    k = 0
    while k < n_steps:
        t = k * dt
        deriv(t, x, k1, g, off, integ, nfac, fz, fp, fk, use_rate, g22_on, r7, r3)
        for i in range(n_states):
            xs[i] = x[i] + 0.5 * dt * k1[i]
        deriv(t + 0.5 * dt, xs, k2, g, off, integ, nfac, fz, fp, fk, use_rate, g22_on, r7, r3)
        for i in range(n_states):
            xs[i] = x[i] + 0.5 * dt * k2[i]
        deriv(t + 0.5 * dt, xs, k3, g, off, integ, nfac, fz, fp, fk, use_rate, g22_on, r7, r3)
        for i in range(n_states):
            xs[i] = x[i] + dt * k3[i]
        deriv(t + dt, xs, k4, g, off, integ, nfac, fz, fp, fk, use_rate, g22_on, r7, r3)
        for i in range(n_states):
            x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        k += 1
        if not (abs(x[0]) <= MAX_ANGLE and abs(x[1]) <= MAX_ANGLE
                and abs(x[2]) <= MAX_RATE and abs(x[3]) <= MAX_RATE):
            diverged = 1.0
            break
        ref1, ref2, _, _ = reference(k * dt)
        eb1 = abs(ref1 - x[0])
        eb2 = abs(ref2 - x[1])
        iae1 += 0.5 * dt * (ea1 + eb1)
        iae2 += 0.5 * dt * (ea2 + eb2)
        ea1 = eb1
        ea2 = eb2
    out[0] = iae1
    out[1] = iae2
    out[2] = diverged
    out[3] = k * dt


@njit(cache=True, parallel=True)
def run_many(G, OFF, INTEG, NFAC, FZ, FP, FK, RATE, NST, n_steps, dt, g22_on, r7, r3, OUT):
    """run_one for every candidate (leading axis), in parallel over candidates."""
    for c in prange(G.shape[0]):
        run_one(G[c], OFF[c], INTEG[c], NFAC[c], FZ[c], FP[c], FK[c], RATE[c], NST[c],
                n_steps, dt, g22_on, r7, r3, OUT[c])


# ---------------------------------------------------------------------------------------------
# Setup (Python): gains and operator tables of one controller.

GAIN_NAMES = ("Kp1", "Kr1", "Ku1", "Kd1", "Kp2", "Kr2", "Ku2",
              "Kp3", "Kr3", "Ku3", "Kp4", "Kr4", "Ku4", "Kd2")


def build(params, pi_form: str = "literal", wb: float = 1e-3, wh: float = 1e3,
          n: int = 5) -> tuple:
    """Kernel arguments ``(g, off, integ, nfac, fz, fp, fk, use_rate, n_states)`` for a
    controller with the 14 gains and the orders gamma1, gamma2, delta1, delta2 as attributes
    (e.g. :class:`fohflc_gym.control.hybrid.HybridParams`); ``pi_form`` "literal" (Kd D^(1-delta) y)
    or "integral" (Kd I^delta y)."""
    if pi_form not in ("literal", "integral"):
        raise ValueError(f"pi_form must be 'literal' or 'integral', got {pi_form!r}")
    g = np.array([float(getattr(params, k)) for k in GAIN_NAMES])
    out_kind = "i" if pi_form == "integral" else "o"
    orders = (("d", params.gamma1), ("d", params.gamma2),
              (out_kind, params.delta1), (out_kind, params.delta2))
    off = np.zeros(4, dtype=np.int64)
    integ = np.zeros(4, dtype=np.int64)
    nfac = np.zeros(4, dtype=np.int64)
    use_rate = np.zeros(2, dtype=np.int64)
    fz = np.zeros((4, MAX_FACTORS))
    fp = np.zeros((4, MAX_FACTORS))
    fk = np.ones(4)
    o = 4
    for j, (kind, c) in enumerate(orders):
        off[j] = o
        if c == 1.0:  # integer operator
            if kind == "d":
                use_rate[j] = 1
            elif kind == "i":
                integ[j] = 1
                o += 1
            continue  # "o" with delta = 1: D^0, the identity (no states)
        if kind == "d":
            z, p, k = oustaloup(c, wb, wh, n)
        elif kind == "o":  # literal form: I^delta (dy/dt) = D^(1 - delta) y
            z, p, k = oustaloup(1.0 - c, wb, wh, n)
        else:  # exact-dc fractional integral: (1/s) * Oustaloup(s^(1 - delta))
            z, p, k = oustaloup(1.0 - c, wb, wh, n)
            integ[j] = 1
            o += 1
        nfac[j] = len(z)
        fz[j, :len(z)] = -z
        fp[j, :len(p)] = -p
        fk[j] = k
        o += len(z)
    return g, off, integ, nfac, fz, fp, fk, use_rate, o


def stack(built: list[tuple]) -> tuple:
    """Stack several :func:`build` results along a leading candidate axis (for run_many)."""
    cols = list(zip(*built, strict=True))
    arrays = [np.ascontiguousarray(np.stack(c)) for c in cols[:-1]]
    return (*arrays, np.array(cols[-1], dtype=np.int64))


def simulate(params, dt: float = 1e-4, pi_form: str = "literal",
             g22: bool = False) -> np.ndarray:
    """[IAE1, IAE2, diverged, t_end] of one nominal episode (``g22``: gravity on joint 2)."""
    n_steps = int(round(DURATION / dt))
    out = np.zeros(4)
    run_one(*build(params, pi_form), n_steps, dt, float(g22), RULES7, RULES3, out)
    return out


def simulate_many(params_list, dt: float = 1e-4, pi_form: str = "literal",
                  g22: bool = False) -> np.ndarray:
    """(n, 4) results of :func:`simulate` for many controllers, in parallel."""
    n_steps = int(round(DURATION / dt))
    out = np.zeros((len(params_list), 4))
    run_many(*stack([build(p, pi_form) for p in params_list]), n_steps, dt, float(g22),
             RULES7, RULES3, out)
    return out
