"""The compiled kernels (hybrid fuzzy, PID, model-based, sliding mode) in both timings
(docs/design.md), packed form.

A controller *kind* (`fohflc_gym.control`) runs on one of these kernels: FOHFLC and IOHFLC
on ``HYBRID``, PID (and any kind that packs onto its gains, e.g. a PD with Ki = 0) on ``PID``,
the model-based kinds (computed torque ``ctc``, PD with gravity compensation ``pd-gravity``) on
``MODEL``, sliding-mode control with a boundary layer on ``SMC`` (the worked example of a new
law: no shipped kind runs on it; ``examples/kinds_sliding.py`` is the kind a user writes for it,
docs/new-law.md the route to the export).

Every law sees the full measured state and reference in both timings:

- ``continuous``: ``x`` (the ODE state: theta1, theta2, dtheta1, dtheta2, then the controller's
  own states) and ``td``, the engine's time data (`fohflc_gym.engine.time_data`: theta_ref,
  dtheta_ref, ddtheta_ref per link at ``td[0:6]``, the time ``t`` at ``td[TD_T]``);
- ``sampled``: ``obs``, one measured observation row in the layout of
  `fohflc_gym.engine.OBS_SLICES` (errors, their rates, theta, dtheta, theta_ref,
  dtheta_ref, ddtheta_ref, t), after the deployment conditions' encoder, noise and delay.

A new law is one ``*_continuous``/``*_sampled`` pair below, its branch in
`continuous_torque`/`sampled_torque` and a kind module that packs for it.

A controller reaches the kernels as a *packed* tuple ``ctrl = (p, sec, sos, rules7, rules3)``:

- ``p``: float64 (P_LEN,) — torque limit, gains and operator bookkeeping (layout below);
- ``sec``: float64 (M, 3) — first-order sections ``(b1, b0, p)`` of the operators in
  ``continuous`` timing (`fohflc_gym.fractional.cascade_output_and_deriv`);
- ``sos``: float64 (M, 6) — second-order sections of the operators in ``sampled`` timing
  (`fohflc_gym.fractional.sos_step`);
- ``rules7``, ``rules3``: int64 rule bases of the FOFLC (Table 2) and the C-FOFLC (Table 3).

Operators are stacked in the order D^gamma1 e1, D^gamma2 e2, then the operators on the fuzzy
outputs y1, y2 (D^(1-delta) in the default ``pi_form="literal"``, I^delta in ``"integral"``). An
exact derivative (gamma = 1) has no sections: both timings use the measured error rate
``de = dtheta_ref - dtheta`` instead, the derivative a tachometer gives; an output operator with
no sections is the identity (``pi_form="literal"`` with delta = 1). The derivative source
(`fohflc_gym.control.options.DERIVATIVE_SOURCES`) can make both come from one sensor:
``p[H_DSRC] = 1`` feeds the derivative slots' sections the error rate ``de`` (they then hold
I^(1-gamma)), and an exact derivative packed with the backward difference's section filters
the angle's error ``e`` in sampled timing. Every controller kind
uses the same tuple type, so one compiled variant of the simulator serves all of them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from fohflc_gym.fractional import cascade_output_and_deriv, sos_step
from fohflc_gym.fuzzy import CFOFLC_RULES, FOFLC_RULES, mamdani_centroid
from fohflc_gym.payload import payload_at
from fohflc_gym.plant import B11, B21, N_PLANT_PARAMS, _coriolis, _gravity, _mass, plant_coefs

NONE, HYBRID, PID, MODEL, SMC = 0, 1, 2, 3, 4
#: The kernel codes a controller kind may run on (a new law adds its code here).
KERNELS = (HYBRID, PID, MODEL, SMC)
#: Each kernel's name (in errors, export manifests and C comments; a new law adds its own).
KERNEL_NAMES = {HYBRID: "HYBRID", PID: "PID", MODEL: "MODEL", SMC: "SMC"}


def kernel_name(kernel: int) -> str:
    """The name of kernel code ``kernel`` (`KERNEL_NAMES`), or ``"kernel <code>"``."""
    return KERNEL_NAMES.get(kernel, f"kernel {kernel}")

# p layout, shared head
P_LIMIT = 0
# hybrid: gains Kp1 Kr1 Ku1 Kd1 Kp2 Kr2 Ku2 Kp3 Kr3 Ku3 Kp4 Kr4 Ku4 Kd2 at 1..14
H_CROSS = 15
H_NSEC = 16   # 4 section counts (continuous), operators D1 D2 I1 I2
H_GAIN = 20   # 4 cascade output gains (continuous)
H_NSOS = 24   # 4 sos counts (sampled)
H_DSRC = 28   # 1: the D^gamma slots filter the error rate de (I^(1-gamma) de), 0: the error e
# pid: Kp1 Ki1 Kd1 Kp2 Ki2 Kd2 at 1..6; its two integrators are one section each
# model: the same six gains at 1..6, then
M_INVDYN = 7   # 1: computed torque (M^ (ddtheta_ref + v) + c^ + b^ dtheta + g^), 0: v + g^
M_PLANT = 8    # the designer's plant (fohflc_gym.plant layout, N_PLANT_PARAMS entries)
M_PAYLOAD = M_PLANT + N_PLANT_PARAMS   # the designer's payload table (PayloadSchedule.as_array)
M_MAX_BREAKS = 8                       # breakpoints that table may hold
P_LEN = M_PAYLOAD + 2 + 2 * M_MAX_BREAKS
# smc: lambda1 Kd1 K1 phi1 lambda2 Kd2 K2 phi2 at 1..8 (smc_sampled); no controller states
# Offset of the time t in the engine's time data (fohflc_gym.engine.time_data).
TD_T = 13

# Writable copies: numba types read-only arrays apart, which would double the compiled variants.
RULES7 = np.array(FOFLC_RULES, dtype=np.int64)
RULES3 = np.array(CFOFLC_RULES, dtype=np.int64)


# ---------------------------------------------------------------------------------------------
# Kernels


@njit(cache=True, inline="always")
def _clip(u: float, lim: float) -> float:
    return min(max(u, -lim), lim)


@njit(cache=True, inline="always")
def _hybrid_fuzzy(e1, e2, d1, d2, p, rules7):
    """FOFLC outputs y1, y2 (dimensionless, in the centroid range)."""
    n7 = rules7.shape[0]
    y1 = mamdani_centroid(p[1] * e1, p[2] * d1, rules7, n7)
    y2 = mamdani_centroid(p[11] * e2, p[12] * d2, rules7, n7)
    return y1, y2


@njit(cache=True, inline="always")
def _hybrid_torque(e1, e2, d1, d2, y1, y2, i1, i2, p, rules3):
    """Eq. 6: FOFLC (PI part on the fuzzy output) plus C-FOFLC of each link, then the limit."""
    n3 = rules3.shape[0]
    tf1 = p[3] * y1 + p[4] * i1
    tf2 = p[13] * y2 + p[14] * i2
    if p[H_CROSS] != 0.0:
        c1 = p[7] * mamdani_centroid(p[5] * e2, p[6] * d2, rules3, n3)
        c2 = p[10] * mamdani_centroid(p[8] * e1, p[9] * d1, rules3, n3)
    else:
        c1 = p[7] * mamdani_centroid(p[5] * e1, p[6] * d1, rules3, n3)
        c2 = p[10] * mamdani_centroid(p[8] * e2, p[9] * d2, rules3, n3)
    lim = p[P_LIMIT]
    return _clip(tf1 + c1, lim), _clip(tf2 + c2, lim)


@njit(cache=True, inline="always")
def hybrid_continuous(x, ref, ctrl, dx):
    """Hybrid fuzzy torque at one RK4 stage; writes the operators' state derivatives."""
    p, sec, _sos, rules7, rules3 = ctrl
    e1 = ref[0] - x[0]
    e2 = ref[1] - x[1]
    de1 = ref[2] - x[2]
    de2 = ref[3] - x[3]
    u1, u2 = e1, e2
    if p[H_DSRC] != 0.0:
        u1, u2 = de1, de2
    o = 4
    s = 0
    m = int(p[H_NSEC])
    d1 = de1
    if m > 0:
        d1 = cascade_output_and_deriv(u1, x[o:o + m], sec[s:s + m], p[H_GAIN], dx[o:o + m])
    o += m
    s += m
    m = int(p[H_NSEC + 1])
    d2 = de2
    if m > 0:
        d2 = cascade_output_and_deriv(u2, x[o:o + m], sec[s:s + m], p[H_GAIN + 1], dx[o:o + m])
    o += m
    s += m
    y1, y2 = _hybrid_fuzzy(e1, e2, d1, d2, p, rules7)
    m = int(p[H_NSEC + 2])
    i1 = cascade_output_and_deriv(y1, x[o:o + m], sec[s:s + m], p[H_GAIN + 2], dx[o:o + m])
    o += m
    s += m
    m = int(p[H_NSEC + 3])
    i2 = cascade_output_and_deriv(y2, x[o:o + m], sec[s:s + m], p[H_GAIN + 3], dx[o:o + m])
    return _hybrid_torque(e1, e2, d1, d2, y1, y2, i1, i2, p, rules3)


@njit(cache=True)
def hybrid_sampled(obs, ctrl, z):
    """Hybrid fuzzy torque at one sample; advances the operators' section states ``z``."""
    p, _sec, sos, rules7, rules3 = ctrl
    e1, e2, de1, de2 = obs[0], obs[1], obs[2], obs[3]
    u1, u2 = e1, e2
    if p[H_DSRC] != 0.0:
        u1, u2 = de1, de2
    s = 0
    m = int(p[H_NSOS])
    d1 = de1
    if m > 0:
        d1 = sos_step(u1, sos[s:s + m], z[s:s + m])
    s += m
    m = int(p[H_NSOS + 1])
    d2 = de2
    if m > 0:
        d2 = sos_step(u2, sos[s:s + m], z[s:s + m])
    s += m
    y1, y2 = _hybrid_fuzzy(e1, e2, d1, d2, p, rules7)
    m = int(p[H_NSOS + 2])
    i1 = sos_step(y1, sos[s:s + m], z[s:s + m])
    s += m
    m = int(p[H_NSOS + 3])
    i2 = sos_step(y2, sos[s:s + m], z[s:s + m])
    return _hybrid_torque(e1, e2, d1, d2, y1, y2, i1, i2, p, rules3)


@njit(cache=True, inline="always")
def pid_continuous(x, ref, ctrl, dx):
    p = ctrl[0]
    e1 = ref[0] - x[0]
    e2 = ref[1] - x[1]
    dx[4] = e1
    dx[5] = e2
    lim = p[P_LIMIT]
    return (_clip(p[1] * e1 + p[2] * x[4] + p[3] * (ref[2] - x[2]), lim),
            _clip(p[4] * e2 + p[5] * x[5] + p[6] * (ref[3] - x[3]), lim))


@njit(cache=True)
def pid_sampled(obs, ctrl, z):
    p, _sec, sos = ctrl[0], ctrl[1], ctrl[2]
    e1, e2, de1, de2 = obs[0], obs[1], obs[2], obs[3]
    i1 = sos_step(e1, sos[0:1], z[0:1])
    i2 = sos_step(e2, sos[1:2], z[1:2])
    lim = p[P_LIMIT]
    return (_clip(p[1] * e1 + p[2] * i1 + p[3] * de1, lim),
            _clip(p[4] * e2 + p[5] * i2 + p[6] * de2, lim))


@njit(cache=True, inline="always")
def _model_torque(q1, q2, w1, w2, e1, e2, de1, de2, dd1, dd2, i1, i2, t, p):
    """The model-based laws on the designer's model (plant and payload packed in ``p``).

    ``v_i = Kp_i e_i + Ki_i int e_i + Kd_i de_i``; computed torque (``p[M_INVDYN] = 1``):
    ``tau = M^(theta) (ddtheta_ref + v) + c^(theta, dtheta) + b^ dtheta + g^(theta)``, the
    inverse dynamics of eq. 1 on the designer's model; PD with gravity compensation (0):
    ``tau = v + g^(theta)``. Then the torque limit.
    """
    plant = p[M_PLANT:M_PAYLOAD]
    pc = plant_coefs(plant, payload_at(t, p[M_PAYLOAD:P_LEN]))
    v1 = p[1] * e1 + p[2] * i1 + p[3] * de1
    v2 = p[4] * e2 + p[5] * i2 + p[6] * de2
    g1, g2 = _gravity(q1, q2, plant, pc)
    if p[M_INVDYN] != 0.0:
        a1 = dd1 + v1
        a2 = dd2 + v2
        z11, z12, z22 = _mass(q2, pc)
        c1, c2 = _coriolis(q2, w1, w2, pc)
        u1 = z11 * a1 + z12 * a2 + c1 + plant[B11] * w1 + g1
        u2 = z12 * a1 + z22 * a2 + c2 + plant[B21] * w2 + g2
    else:
        u1 = v1 + g1
        u2 = v2 + g2
    lim = p[P_LIMIT]
    return _clip(u1, lim), _clip(u2, lim)


@njit(cache=True, inline="always")
def model_continuous(x, td, ctrl, dx):
    """Model-based torque inside the ODE; its two states are the integrals of the errors."""
    p = ctrl[0]
    e1 = td[0] - x[0]
    e2 = td[1] - x[1]
    dx[4] = e1
    dx[5] = e2
    return _model_torque(x[0], x[1], x[2], x[3], e1, e2, td[2] - x[2], td[3] - x[3], td[4],
                         td[5], x[4], x[5], td[TD_T], p)


@njit(cache=True)
def model_sampled(obs, ctrl, z):
    """Model-based torque at one sample from the measured row ``obs``; Tustin integrators."""
    p, sos = ctrl[0], ctrl[2]
    i1 = sos_step(obs[0], sos[0:1], z[0:1])
    i2 = sos_step(obs[1], sos[1:2], z[1:2])
    return _model_torque(obs[4], obs[5], obs[6], obs[7], obs[0], obs[1], obs[2], obs[3],
                         obs[12], obs[13], i1, i2, obs[14], p)


@njit(cache=True, inline="always")
def _smc_torque(e1, e2, de1, de2, p):
    """Sliding mode with a boundary layer, per link, then the torque limit (`smc_sampled`)."""
    s1 = de1 + p[1] * e1
    s2 = de2 + p[5] * e2
    lim = p[P_LIMIT]
    return (_clip(p[2] * s1 + p[3] * _clip(s1 / p[4], 1.0), lim),
            _clip(p[6] * s2 + p[7] * _clip(s2 / p[8], 1.0), lim))


@njit(cache=True, inline="always")
def smc_continuous(x, td, ctrl, dx):
    """Sliding-mode torque inside the ODE (`smc_sampled`); the law has no states of its own.

    Parameters
    ----------
    x : ndarray
        The ODE state (theta1, theta2, dtheta1, dtheta2) [rad, rad/s].
    td : ndarray
        The engine's time data (theta_ref, dtheta_ref per link at ``td[0:4]``).
    ctrl : tuple
        The packed controller (``p[1:9]`` as in `smc_sampled`).
    dx : ndarray
        The state derivative (not written: no controller states).

    Returns
    -------
    tau1, tau2 : float
        The joint torques [N m].
    """
    p = ctrl[0]
    return _smc_torque(td[0] - x[0], td[1] - x[1], td[2] - x[2], td[3] - x[3], p)


@njit(cache=True)
def smc_sampled(obs, ctrl, z):
    """Sliding-mode control with a boundary layer at one sample (Slotine & Li 1991, ch. 7).

    Per link ``i``, with ``e_i = theta_ref,i - theta_i`` and ``de_i = dtheta_ref,i -
    dtheta_i`` (the measured rate), the sliding variable and the torque are

        s_i   = de_i + lambda_i e_i
        tau_i = Kd_i s_i + K_i sat(s_i / phi_i),   sat(v) = min(max(v, -1), 1)

    then the torque limit. This is the model-free form (no equivalent control from a model,
    no gravity compensation): the switching term ``K sgn(s)`` of Slotine & Li's section 7.1
    (*Applied Nonlinear Control*, 1991), made continuous inside a boundary layer of thickness
    ``phi`` (their section 7.2), plus the linear ``Kd s`` of their robot controllers
    (section 9.1), which is a PD with ``Kp = Kd lambda``. ``phi`` must be > 0 (the kind
    checks it).

    Parameters
    ----------
    obs : ndarray
        One measured observation row (`fohflc_gym.engine.OBS_SLICES`); ``obs[0:4]`` are the
        errors and their rates [rad, rad/s].
    ctrl : tuple
        The packed controller: ``p[0]`` the torque limit [N m], ``p[1:9]`` lambda1 [1/s], Kd1
        [N m s/rad], K1 [N m], phi1 [rad/s], then link 2's four.
    z : ndarray
        Section states (unused: the law has none).

    Returns
    -------
    tau1, tau2 : float
        The joint torques [N m].
    """
    p = ctrl[0]
    return _smc_torque(obs[0], obs[1], obs[2], obs[3], p)


@njit(cache=True, inline="always")
def continuous_torque(kind, x, ref, ctrl, dx):
    """Controller torque inside the ODE (``continuous`` timing), by kind code."""
    if kind == HYBRID:
        return hybrid_continuous(x, ref, ctrl, dx)
    if kind == PID:
        return pid_continuous(x, ref, ctrl, dx)
    if kind == MODEL:
        return model_continuous(x, ref, ctrl, dx)
    if kind == SMC:
        return smc_continuous(x, ref, ctrl, dx)
    return 0.0, 0.0


@njit(cache=True)
def sampled_torque(kind, obs, ctrl, z):
    """Controller torque at one sample (``sampled`` timing) from the measured observation row
    ``obs`` (layout `fohflc_gym.engine.OBS_SLICES`), by kind code."""
    if kind == HYBRID:
        return hybrid_sampled(obs, ctrl, z)
    if kind == PID:
        return pid_sampled(obs, ctrl, z)
    if kind == MODEL:
        return model_sampled(obs, ctrl, z)
    if kind == SMC:
        return smc_sampled(obs, ctrl, z)
    return 0.0, 0.0


@njit(cache=True)
def sampled_torque_rows(kind, obs, ctrl, Z, out):
    """`sampled_torque` for a batch of observation rows (policies in vector envs)."""
    for i in range(obs.shape[0]):
        out[i, 0], out[i, 1] = sampled_torque(kind, obs[i], ctrl, Z[i])


# ---------------------------------------------------------------------------------------------
# Packed controllers


@dataclass(frozen=True)
class Packed:
    """A controller ready for the kernels.

    Parameters
    ----------
    kind
        kernel code (HYBRID, PID, MODEL or SMC)
    ctrl
        ``(p, sec, sos, rules7, rules3)``
    n_states
        continuous-timing controller states (after the plant's four)
    n_sos
        sampled-timing section states (rows of a (n_sos, 2) array)
    """

    kind: int
    ctrl: tuple
    n_states: int
    n_sos: int


def no_controller() -> tuple:
    """The ``ctrl`` tuple of ``kind == NONE`` (the plant under a held torque)."""
    return (np.zeros(P_LEN), np.zeros((1, 3)), np.zeros((1, 6)), RULES7, RULES3)


def stack(packed: list[Packed]) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
    """Stack packed controllers of one kind into padded batch arrays (P, SEC, SOS).

    Rows are padded with zeros; the counts in each ``P`` row say how many are real.
    """
    kinds = {pk.kind for pk in packed}
    if len(kinds) != 1:
        raise ValueError("all controllers in a batch must be of one kind")
    n = len(packed)
    m_sec = max(pk.ctrl[1].shape[0] for pk in packed)
    m_sos = max(pk.ctrl[2].shape[0] for pk in packed)
    P = np.zeros((n, P_LEN))
    SEC = np.zeros((n, max(m_sec, 1), 3))
    SOS = np.zeros((n, max(m_sos, 1), 6))
    for i, pk in enumerate(packed):
        P[i] = pk.ctrl[0]
        SEC[i, :pk.ctrl[1].shape[0]] = pk.ctrl[1]
        SOS[i, :pk.ctrl[2].shape[0]] = pk.ctrl[2]
    return kinds.pop(), P, SEC, SOS
