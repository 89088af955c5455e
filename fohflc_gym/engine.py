"""The compiled simulation core: one RK4 for the plant alone and for whole closed loops.

The ODE state is a flat float64 vector ``x = [theta1, theta2, dtheta1, dtheta2, xc...]``: the
plant's four states followed by any controller states (operator sections, integrators). Its
right-hand side `system_deriv` applies the torque

    tau = tau_hold + controller(t, x) + disturbance(t)                              (eq. 6)

where ``tau_hold`` is a torque held constant over the step (zero-order hold, one env step) and
``controller`` is evaluated at every RK4 stage from the states it owns (the ``continuous``
timing of docs/design.md). ``ctrl_kind == 0`` means no controller inside the ODE: the plant under a
held torque, which is what one Gymnasium step is. The same `rk4_step` advances both.

Scenario data reach the kernels as flat float64 tables built by the ``as_array`` methods of
`fohflc_gym.plant.PlantParams`, `fohflc_gym.payload.PayloadSchedule`,
`fohflc_gym.disturbance.Disturbance` and `fohflc_gym.trajectory.Trajectory`,
so one compiled variant serves every scenario.

Errors are ``e = theta_ref - theta``. The IAE of each link is integrated by the trapezoidal
rule on the ``sim_dt`` grid, the same rule `fohflc_gym.metrics.iae` applies to a
recorded series, so an env episode's return and the metrics agree to rounding.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from fohflc_gym.control.kernels import continuous_torque, sampled_torque
from fohflc_gym.deployment import (
    DEP_ACTIVE,
    DEP_CONTROL_DT,
    DEP_DELAY,
    DEP_MODEL,
    DEP_PRED_H,
    DEP_PRED_NSUB,
    DEP_PREDICT,
    DEP_RATE_STEP,
    DEP_RESOLUTION,
    DEP_SD_ANGLE,
    DEP_SD_RATE,
    DEP_VEL_POLE,
    DEP_VELOCITY,
)
from fohflc_gym.disturbance import disturbance_at
from fohflc_gym.payload import payload_at
from fohflc_gym.plant import N_PLANT_PARAMS, accel_coefs, plant_coefs
from fohflc_gym.trajectory import reference

N_PLANT_STATES = 4
OBS_DIM = 15
#: The observation layout (the one owner; ``TwoLinkArmEnv``'s docstring tables it): errors
#: e = theta_ref - theta [rad], their rates [rad/s], theta, dtheta, theta_ref, dtheta_ref,
#: ddtheta_ref (link 1, link 2 each) and the time t [s].
OBS_SLICES = {"e": slice(0, 2), "de": slice(2, 4), "q": slice(4, 6), "dq": slice(6, 8),
              "q_ref": slice(8, 10), "dq_ref": slice(10, 12), "ddq_ref": slice(12, 14),
              "t": slice(14, 15)}
OBS_T = 14  # the time entry, for row-wise access: obs[:, OBS_T]
# A run has diverged once |theta| or |dtheta| leaves these bounds [rad, rad/s] (or a state is not
# finite); they also bound a finite run's COF (see fohflc_gym.metrics.DIVERGENCE_PENALTY).
DEFAULT_MAX_ANGLE = 100.0
DEFAULT_MAX_RATE = 1.0e4
# Scratch rows per arm: four RK4 slopes, the stage state and the candidate next state.
WORK_ROWS = 6


# Everything the right-hand side needs that depends on time alone, as one tuple ``td``:
# the reference (6 entries, see fohflc_gym.trajectory.reference), the disturbance torques
# (2) and the payload's plant coefficients (5, fohflc_gym.plant.plant_coefs). An RK4 step
# needs it at t, t + dt/2 (twice) and t + dt, and the next step starts where this one ended,
# so computing it once per time point saves three of five evaluations per step.
TD_REF, TD_DIST, TD_PLANT = 0, 6, 8
# ... and the time itself at TD_T (owned by the kernels, which read it: the designer's payload
# schedule of the model-based laws).


@njit(cache=True, inline="always")
def time_data(t: float, plant_p: np.ndarray, pay_tab: np.ndarray, dist_tab: np.ndarray,
              traj_tab: np.ndarray) -> tuple:
    """The time-only inputs of `system_deriv` at ``t`` (layout ``TD_*`` above)."""
    r = reference(t, traj_tab)
    d1, d2 = disturbance_at(t, dist_tab)
    pc = plant_coefs(plant_p, payload_at(t, pay_tab))
    return (r[0], r[1], r[2], r[3], r[4], r[5], d1, d2, pc[0], pc[1], pc[2], pc[3], pc[4], t)


@njit(cache=True, inline="always")
def system_deriv_td(x: np.ndarray, tau1: float, tau2: float, plant_p: np.ndarray, td: tuple,
                    ctrl_kind: int, ctrl: tuple, dx: np.ndarray) -> tuple[float, float]:
    """`system_deriv` from precomputed `time_data` ``td``."""
    u1, u2 = tau1, tau2
    if ctrl_kind != 0:
        c1, c2 = continuous_torque(ctrl_kind, x, td, ctrl, dx)
        u1 += c1
        u2 += c2
    pc = (td[TD_PLANT], td[TD_PLANT + 1], td[TD_PLANT + 2], td[TD_PLANT + 3], td[TD_PLANT + 4])
    a1, a2 = accel_coefs(x[0], x[1], x[2], x[3], u1 + td[TD_DIST], u2 + td[TD_DIST + 1],
                         plant_p, pc)
    dx[0] = x[2]
    dx[1] = x[3]
    dx[2] = a1
    dx[3] = a2
    return u1, u2


@njit(cache=True)
def system_deriv(t: float, x: np.ndarray, tau1: float, tau2: float, plant_p: np.ndarray,
                 pay_tab: np.ndarray, dist_tab: np.ndarray, traj_tab: np.ndarray,
                 ctrl_kind: int, ctrl: tuple, dx: np.ndarray) -> tuple[float, float]:
    """Right-hand side of the closed-loop ODE (plant eq. 1 plus controller states).

    Returns the torque applied before the disturbance (held torque plus controller output).
    """
    td = time_data(t, plant_p, pay_tab, dist_tab, traj_tab)
    return system_deriv_td(x, tau1, tau2, plant_p, td, ctrl_kind, ctrl, dx)


@njit(cache=True, inline="always")
def rk4_step_td(x: np.ndarray, dt: float, tau1: float, tau2: float, plant_p: np.ndarray,
                td0: tuple, td_half: tuple, td1: tuple, ctrl_kind: int, ctrl: tuple,
                work: np.ndarray, out: np.ndarray) -> tuple[float, float]:
    """`rk4_step` from the `time_data` at t, t + dt/2 and t + dt."""
    n = x.shape[0]
    k1, k2, k3, k4, xs = work[0], work[1], work[2], work[3], work[4]
    h2 = 0.5 * dt
    u1 = u2 = 0.0
    # One call site for the right-hand side in a loop over the stages: the same operations as
    # four written-out stages, but one inlined copy of the controller to compile, not four.
    for st in range(4):
        if st == 0:
            src = x
        else:
            c = dt if st == 3 else h2
            kp = work[st - 1]
            for i in range(n):
                xs[i] = x[i] + c * kp[i]
            src = xs
        td = td0 if st == 0 else (td1 if st == 3 else td_half)
        a1, a2 = system_deriv_td(src, tau1, tau2, plant_p, td, ctrl_kind, ctrl, work[st])
        if st == 0:
            u1, u2 = a1, a2
    h6 = dt / 6.0
    for i in range(n):
        out[i] = x[i] + h6 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])
    return u1, u2


@njit(cache=True)
def rk4_step(t: float, x: np.ndarray, dt: float, tau1: float, tau2: float, plant_p: np.ndarray,
             pay_tab: np.ndarray, dist_tab: np.ndarray, traj_tab: np.ndarray, ctrl_kind: int,
             ctrl: tuple, work: np.ndarray, out: np.ndarray) -> tuple[float, float]:
    """One classical fixed-step RK4 step from ``x`` at ``t`` to ``out`` at ``t + dt``.

    ``work`` is scratch of shape (5, len(x)); ``out`` may not alias ``x``. Returns the torque
    (before disturbance) at the start of the step.
    """
    td0 = time_data(t, plant_p, pay_tab, dist_tab, traj_tab)
    td_half = time_data(t + 0.5 * dt, plant_p, pay_tab, dist_tab, traj_tab)
    td1 = time_data(t + dt, plant_p, pay_tab, dist_tab, traj_tab)
    return rk4_step_td(x, dt, tau1, tau2, plant_p, td0, td_half, td1, ctrl_kind, ctrl, work,
                       out)


@njit(cache=True, inline="always")
def next_time_data(k: int, sim_dt: float, t_end: float, td_end: tuple, plant_p: np.ndarray,
                   pay_tab: np.ndarray, dist_tab: np.ndarray, traj_tab: np.ndarray) -> tuple:
    """The `time_data` at step ``k``, ``t = k * sim_dt``: the step's own ``td_end`` when
    its end time ``t_end`` (``t + dt``, rounded) is the same double, else computed."""
    t = k * sim_dt
    if t == t_end:
        return td_end
    return time_data(t, plant_p, pay_tab, dist_tab, traj_tab)


@njit(cache=True, inline="always")
def is_diverged(x: np.ndarray, max_angle: float, max_rate: float) -> bool:
    """True when the plant state is non-finite or outside the sane box."""
    # No early exit: the OR over all states vectorises, a per-state branch does not.
    bad = False
    for i in range(x.shape[0]):
        bad |= not np.isfinite(x[i])
    if bad:
        return True
    return (abs(x[0]) > max_angle or abs(x[1]) > max_angle
            or abs(x[2]) > max_rate or abs(x[3]) > max_rate)


@njit(cache=True)
def observe(x: np.ndarray, t: float, traj_tab: np.ndarray, obs: np.ndarray) -> None:
    """Fill one observation row (layout documented in ``TwoLinkArmEnv``)."""
    r = reference(t, traj_tab)
    obs[0] = r[0] - x[0]
    obs[1] = r[1] - x[1]
    obs[2] = r[2] - x[2]
    obs[3] = r[3] - x[3]
    obs[4] = x[0]
    obs[5] = x[1]
    obs[6] = x[2]
    obs[7] = x[3]
    obs[8] = r[0]
    obs[9] = r[1]
    obs[10] = r[2]
    obs[11] = r[3]
    obs[12] = r[4]
    obs[13] = r[5]
    obs[14] = t


# The measurement path's own state per run (`measure`'s ``ms``): the encoder velocity filter's
# previous angles and outputs, the predictor's state and RK4 scratch (4 + 6 x 4), then a ring
# of the torques applied over the last d samples (the predictor's inputs), two per sample.
MS_QPREV, MS_VEL, MS_X, MS_WORK, MS_RING = 0, 2, 4, 8, 32


@njit(cache=True)
def measure_state_size(delay_samples: int) -> int:
    """Length of `measure`'s state array ``ms`` for a delay of ``delay_samples`` periods."""
    return MS_RING + 2 * max(int(delay_samples), 1)


@njit(cache=True, inline="always")
def _model_deriv(x0, x1, x2, x3, u1, u2, plant, pc, k):
    a1, a2 = accel_coefs(x0, x1, x2, x3, u1, u2, plant, pc)
    k[0] = x2
    k[1] = x3
    k[2] = a1
    k[3] = a2


@njit(cache=True)
def predict(x: np.ndarray, k0: int, n: int, dep: np.ndarray, ring: np.ndarray, first: int,
            work: np.ndarray) -> None:
    """Advance the measured state ``x`` (4,) of engine step ``k0`` by ``n`` control periods on
    the designer's model (``dep[DEP_MODEL:]``) under the applied torques of ``ring`` (rows
    ``(first + i) % rows``, i < n), by RK4 at ``dep[DEP_PRED_H]`` (``sim_dt``).

    The operations of `advance_held` (`rk4_step_td` with no controller inside the ODE and a
    zero disturbance) in their order, and its time grid ``k * sim_dt``, so when the model is
    the plant the prediction is the plant's state bit for bit. ``work`` is scratch (6, 4).
    """
    plant = dep[DEP_MODEL:DEP_MODEL + N_PLANT_PARAMS]
    pay = dep[DEP_MODEL + N_PLANT_PARAMS:]
    h = dep[DEP_PRED_H]
    n_sub = int(dep[DEP_PRED_NSUB])
    h2 = 0.5 * h
    h6 = h / 6.0
    k1, k2, k3, k4, xs, xn = work[0], work[1], work[2], work[3], work[4], work[5]
    m = ring.shape[0]
    k = k0
    for i in range(n):
        r = (first + i) % m
        # the disturbance is the designer's: zero, added as the plant's own is
        u1 = ring[r, 0] + 0.0
        u2 = ring[r, 1] + 0.0
        pc = plant_coefs(plant, payload_at(k * h, pay))
        for _ in range(n_sub):
            t = k * h
            pch = plant_coefs(plant, payload_at(t + 0.5 * h, pay))
            t_end = t + h
            pce = plant_coefs(plant, payload_at(t_end, pay))
            _model_deriv(x[0], x[1], x[2], x[3], u1, u2, plant, pc, k1)
            for q in range(4):
                xs[q] = x[q] + h2 * k1[q]
            _model_deriv(xs[0], xs[1], xs[2], xs[3], u1, u2, plant, pch, k2)
            for q in range(4):
                xs[q] = x[q] + h2 * k2[q]
            _model_deriv(xs[0], xs[1], xs[2], xs[3], u1, u2, plant, pch, k3)
            for q in range(4):
                xs[q] = x[q] + h * k3[q]
            _model_deriv(xs[0], xs[1], xs[2], xs[3], u1, u2, plant, pce, k4)
            for q in range(4):
                xn[q] = x[q] + h6 * (k1[q] + 2.0 * (k2[q] + k3[q]) + k4[q])
            x[:] = xn
            k += 1
            if k * h == t_end:
                pc = pce
            else:
                pc = plant_coefs(plant, payload_at(k * h, pay))


@njit(cache=True, inline="always")
def measure(obs: np.ndarray, j: int, dep: np.ndarray, noise: np.ndarray,
            hist: np.ndarray, u_prev: np.ndarray, ms: np.ndarray) -> None:
    """Turn a true observation row into what a sampled controller measures at sample ``j``.

    Encoder quantisation, sensor noise (``noise``: this sample's 4 standard normals), the
    encoder velocity (``dep[DEP_VELOCITY]``), a delay of ``hist.shape[0] - 1`` samples and the
    predictor (``dep[DEP_PREDICT]``), as `fohflc_gym.deployment` specifies; the errors are
    recomputed from the measured angles and rates and the true reference. ``hist`` is the ring
    buffer of past measurements (filled with the first at ``j = 0``); ``u_prev`` the torque
    `actuate` applied at sample ``j - 1`` (zeros at ``j = 0``); ``ms`` the state of the
    options (`measure_state_size`; the velocity filter and the predictor's torque ring).
    """
    q1, q2, w1, w2 = obs[4], obs[5], obs[6], obs[7]
    res = dep[DEP_RESOLUTION]
    if res > 0.0:
        q1 = res * np.floor(q1 / res + 0.5)
        q2 = res * np.floor(q2 / res + 0.5)
    if dep[DEP_SD_ANGLE] > 0.0 or dep[DEP_SD_RATE] > 0.0:
        q1 += dep[DEP_SD_ANGLE] * noise[0]
        q2 += dep[DEP_SD_ANGLE] * noise[1]
        w1 += dep[DEP_SD_RATE] * noise[2]
        w2 += dep[DEP_SD_RATE] * noise[3]
    if dep[DEP_VELOCITY] != 0.0:
        if j == 0:
            ms[MS_QPREV], ms[MS_QPREV + 1] = q1, q2
            ms[MS_VEL], ms[MS_VEL + 1] = 0.0, 0.0
        a = dep[DEP_VEL_POLE]
        T = dep[DEP_CONTROL_DT]
        w1 = a * ms[MS_VEL] + (1.0 - a) * ((q1 - ms[MS_QPREV]) / T)
        w2 = a * ms[MS_VEL + 1] + (1.0 - a) * ((q2 - ms[MS_QPREV + 1]) / T)
        ms[MS_QPREV], ms[MS_QPREV + 1] = q1, q2
        ms[MS_VEL], ms[MS_VEL + 1] = w1, w2
    m = hist.shape[0]
    first = 0 if j == 0 else j % m
    last = m if j == 0 else first + 1
    for r in range(first, last):
        hist[r, 0], hist[r, 1], hist[r, 2], hist[r, 3] = q1, q2, w1, w2
    r = (j + 1) % m  # the oldest entry: sample j - d (or the first, while j < d)
    obs[4], obs[5], obs[6], obs[7] = hist[r, 0], hist[r, 1], hist[r, 2], hist[r, 3]
    if dep[DEP_PREDICT] != 0.0:
        d = m - 1
        n = min(j, d)
        if n > 0:
            ring = ms[MS_RING:MS_RING + 2 * d].reshape((d, 2))
            # the torque applied at sample j - 1 joins the ring; samples j - n .. j - 1 are in it
            ring[(j - 1) % d, 0], ring[(j - 1) % d, 1] = u_prev[0], u_prev[1]
            x = ms[MS_X:MS_X + 4]
            x[0], x[1], x[2], x[3] = obs[4], obs[5], obs[6], obs[7]
            predict(x, (j - n) * int(dep[DEP_PRED_NSUB]), n, dep, ring, (j - n) % d,
                    ms[MS_WORK:MS_RING].reshape((6, 4)))
            obs[4], obs[5], obs[6], obs[7] = x[0], x[1], x[2], x[3]
    obs[0] = obs[8] - obs[4]
    obs[1] = obs[9] - obs[5]
    obs[2] = obs[10] - obs[6]
    obs[3] = obs[11] - obs[7]


@njit(cache=True, inline="always")
def actuate(u1: float, u2: float, torque_limit: float, dep: np.ndarray,
            u_prev: np.ndarray) -> tuple[float, float]:
    """The torque the actuator applies for a commanded one: clipped to +-``torque_limit``, then
    moved from the previous sample's torque ``u_prev`` (updated) by at most
    ``dep[DEP_RATE_STEP]`` = slew limit x control period."""
    u1 = min(max(u1, -torque_limit), torque_limit)
    u2 = min(max(u2, -torque_limit), torque_limit)
    step = dep[DEP_RATE_STEP]
    if step < np.inf:
        u1 = u_prev[0] + min(max(u1 - u_prev[0], -step), step)
        u2 = u_prev[1] + min(max(u2 - u_prev[1], -step), step)
    u_prev[0], u_prev[1] = u1, u2
    return u1, u2


@njit(cache=True)
def measure_arm(obs: np.ndarray, j: int, dep: np.ndarray, noise: np.ndarray,
                hist: np.ndarray, u_prev: np.ndarray, ms: np.ndarray) -> None:
    """`measure` for the env (one arm, called from Python)."""
    measure(obs, j, dep, noise, hist, u_prev, ms)


@njit(cache=True)
def actuate_arm(tau: np.ndarray, torque_limit: float, dep: np.ndarray,
                u_prev: np.ndarray) -> None:
    """`actuate` for the env: ``tau`` (2,) is replaced by the applied torque."""
    tau[0], tau[1] = actuate(tau[0], tau[1], torque_limit, dep, u_prev)


@njit(cache=True)
def advance_held(x: np.ndarray, k: int, n_sub: int, n_end: int, tau1: float, tau2: float,
                 sim_dt: float, plant_p: np.ndarray, pay_tab: np.ndarray, dist_tab: np.ndarray,
                 traj_tab: np.ndarray, max_angle: float, max_rate: float, ctrl: tuple,
                 work: np.ndarray, iae: np.ndarray) -> tuple[int, bool]:
    """Advance the plant under a held torque by up to ``n_sub`` RK4 steps, not past ``n_end``.

    ``x`` (4,) is updated in place and left at the last finite, in-bounds state; ``iae`` (2,)
    receives this stretch's trapezoidal IAE per link. ``ctrl`` is any packed controller tuple
    (unused: no controller runs inside the ODE here; it keeps one compiled RK4 for all paths).
    Returns (new step index, diverged).
    """
    iae[0] = 0.0
    iae[1] = 0.0
    xn = work[5, :4]
    td = time_data(k * sim_dt, plant_p, pay_tab, dist_tab, traj_tab)
    ea1, ea2 = abs(td[0] - x[0]), abs(td[1] - x[1])
    stop = min(k + n_sub, n_end)
    while k < stop:
        t = k * sim_dt
        td_half = time_data(t + 0.5 * sim_dt, plant_p, pay_tab, dist_tab, traj_tab)
        t_end = t + sim_dt
        td_end = time_data(t_end, plant_p, pay_tab, dist_tab, traj_tab)
        rk4_step_td(x[:4], sim_dt, tau1, tau2, plant_p, td, td_half, td_end, 0, ctrl, work, xn)
        if is_diverged(xn, max_angle, max_rate):
            return k, True
        k += 1
        x[:4] = xn
        td = next_time_data(k, sim_dt, t_end, td_end, plant_p, pay_tab, dist_tab, traj_tab)
        eb1, eb2 = abs(td[0] - x[0]), abs(td[1] - x[1])
        iae[0] += 0.5 * sim_dt * (ea1 + eb1)
        iae[1] += 0.5 * sim_dt * (ea2 + eb2)
        ea1, ea2 = eb1, eb2
    return k, False


@njit(cache=True)
def _step_one(i: int, X: np.ndarray, K: np.ndarray, tau: np.ndarray, n_sub: int, n_end: int,
              sim_dt: float, plant_p: np.ndarray, pay_tab: np.ndarray, dist_tab: np.ndarray,
              traj_tab: np.ndarray, max_angle: float, max_rate: float, ctrl: tuple,
              work: np.ndarray, iae: np.ndarray, diverged: np.ndarray, obs: np.ndarray) -> None:
    K[i], diverged[i] = advance_held(X[i], K[i], n_sub, n_end, tau[i, 0], tau[i, 1], sim_dt,
                                     plant_p, pay_tab, dist_tab, traj_tab, max_angle, max_rate,
                                     ctrl, work[i], iae[i])
    observe(X[i], K[i] * sim_dt, traj_tab, obs[i])


@njit(cache=True)
def step_arms(X, K, tau, n_sub, n_end, sim_dt, plant_p, pay_tab, dist_tab, traj_tab, max_angle,
              max_rate, ctrl, work, iae, diverged, obs) -> None:
    """Step arms ``X`` (N, 4) at step indices ``K`` (N,) under held torques ``tau`` (N, 2).

    ``work`` is scratch of shape (N, WORK_ROWS, 4). Outputs: ``iae`` (N, 2), ``diverged`` (N,),
    ``obs`` (N, OBS_DIM) float64. Serial: for one env or a few, where waking the thread pool
    would cost more than it saves.
    """
    for i in range(X.shape[0]):
        _step_one(i, X, K, tau, n_sub, n_end, sim_dt, plant_p, pay_tab, dist_tab, traj_tab,
                  max_angle, max_rate, ctrl, work, iae, diverged, obs)


@njit(cache=True, parallel=True)
def step_arms_parallel(X, K, tau, n_sub, n_end, sim_dt, plant_p, pay_tab, dist_tab, traj_tab,
                       max_angle, max_rate, ctrl, work, iae, diverged, obs) -> None:
    """`step_arms` spread over cores with ``prange``."""
    for i in prange(X.shape[0]):
        _step_one(i, X, K, tau, n_sub, n_end, sim_dt, plant_p, pay_tab, dist_tab, traj_tab,
                  max_angle, max_rate, ctrl, work, iae, diverged, obs)


@njit(cache=True)
def observe_arms(X, K, sim_dt, traj_tab, obs) -> None:
    for i in range(X.shape[0]):
        observe(X[i], K[i] * sim_dt, traj_tab, obs[i])


# ---------------------------------------------------------------------------------------------
# Whole closed-loop runs (the batched evaluator). Results go into a row of OUT_FIELDS.

OUT_FIELDS = ("iae1", "iae2", "peak_tau1", "peak_tau2", "diverged", "t_end", "stopped_early",
              "effort", "torque_variation")
CONTINUOUS, SAMPLED = 0, 1


@njit(cache=True)
def _record(series_e, series_tau, k, stride, e1, e2, u1, u2) -> None:
    if series_e.shape[0] > 0 and k % stride == 0:
        j = k // stride
        if j < series_e.shape[0]:
            series_e[j, 0] = e1
            series_e[j, 1] = e2
            series_tau[j, 0] = u1
            series_tau[j, 1] = u2


# Inlined into run_batch's prange body (Numba IR inlining): measured ~20 % faster than a call,
# which LLVM leaves un-inlined.
@njit(cache=True, inline="always")
def run_continuous(kind, ctrl, n_states, x0, n_steps, sim_dt, plant_p, pay_tab, dist_tab,
                   traj_tab, max_angle, max_rate, series_e, series_tau, stride, w1, w2, bound,
                   out) -> None:
    """One run with the controller inside the ODE, evaluated at every RK4 stage.

    Early stopping: after each step's IAE update the partial COF ``iae1 * w1 + iae2 * w2`` is
    compared with ``bound``; the run stops once it is ``> bound`` (``bound = inf``: never), with
    ``out[6] = 1``. The comparison changes nothing else, so a run that is not stopped does the
    same operations in the same order as without it.
    """
    n = 4 + n_states
    x = np.zeros(n)
    x[:4] = x0
    xn = np.empty(n)
    work = np.empty((5, n))
    td = time_data(0.0, plant_p, pay_tab, dist_tab, traj_tab)
    ea1, ea2 = td[0] - x[0], td[1] - x[1]
    iae1 = iae2 = pk1 = pk2 = 0.0
    effort = tv = up1 = up2 = 0.0
    diverged = stopped = 0.0
    k = 0
    while k < n_steps:
        t = k * sim_dt
        td_half = time_data(t + 0.5 * sim_dt, plant_p, pay_tab, dist_tab, traj_tab)
        t_end = t + sim_dt
        td_end = time_data(t_end, plant_p, pay_tab, dist_tab, traj_tab)
        u1, u2 = rk4_step_td(x, sim_dt, 0.0, 0.0, plant_p, td, td_half, td_end, kind, ctrl,
                             work, xn)
        _record(series_e, series_tau, k, stride, ea1, ea2, u1, u2)
        pk1 = max(pk1, abs(u1))
        pk2 = max(pk2, abs(u2))
        effort += (u1 * u1 + u2 * u2) * sim_dt
        tv += abs(u1 - up1) + abs(u2 - up2)
        up1, up2 = u1, u2
        if is_diverged(xn, max_angle, max_rate) or not (np.isfinite(u1) and np.isfinite(u2)):
            diverged = 1.0
            break
        x[:] = xn
        k += 1
        td = next_time_data(k, sim_dt, t_end, td_end, plant_p, pay_tab, dist_tab, traj_tab)
        eb1, eb2 = td[0] - x[0], td[1] - x[1]
        iae1 += 0.5 * sim_dt * (abs(ea1) + abs(eb1))
        iae2 += 0.5 * sim_dt * (abs(ea2) + abs(eb2))
        ea1, ea2 = eb1, eb2
        if iae1 * w1 + iae2 * w2 > bound:
            stopped = 1.0
            break
    if diverged == 0.0 and stopped == 0.0:
        _record(series_e, series_tau, k, stride, ea1, ea2, u1, u2)
    out[0], out[1], out[2], out[3], out[4], out[5] = iae1, iae2, pk1, pk2, diverged, k * sim_dt
    out[6], out[7], out[8] = stopped, effort, tv


@njit(cache=True, inline="always")
def run_sampled(kind, ctrl, n_sos, x0, n_end, n_sub, sim_dt, plant_p, pay_tab, dist_tab,
                traj_tab, max_angle, max_rate, torque_limit, dep, noise, series_e, series_tau,
                stride, w1, w2, bound, out) -> None:
    """One run with the controller sampled every ``n_sub`` RK4 steps, torque held between.

    The controller sees what `measure` makes of the state and its torque goes through
    `actuate` (``dep``: the deployment array, ``noise``: (samples, 4) standard normals,
    or (0, 4) without noise); with ``dep[DEP_ACTIVE] == 0`` neither changes anything. The
    series and the IAE are of the true errors.

    Early stopping as in `run_continuous`, checked after each control step's IAE update.

    This is exactly what stepping ``TwoLinkArm-v0`` with a classical policy does, operation for
    operation, so both give the same IAE to rounding.
    """
    x = np.zeros(4)
    x[:] = x0
    z = np.zeros((max(n_sos, 1), 2))
    work = np.empty((WORK_ROWS, 4))
    obs = np.empty(OBS_DIM)
    iae_step = np.zeros(2)
    active = dep[DEP_ACTIVE] > 0.0
    hist = np.zeros((int(dep[DEP_DELAY]) + 1, 4))
    u_prev = np.zeros(2)
    ms = np.zeros(measure_state_size(int(dep[DEP_DELAY])))
    no_noise = np.zeros(4)
    iae1 = iae2 = pk1 = pk2 = 0.0
    effort = tv = 0.0
    diverged = stopped = 0.0
    k = 0
    j = 0
    while k < n_end:
        observe(x, k * sim_dt, traj_tab, obs)
        e1, e2 = obs[0], obs[1]
        if active:
            measure(obs, j, dep, noise[j] if noise.shape[0] > 0 else no_noise, hist, u_prev, ms)
        u1, u2 = sampled_torque(kind, obs, ctrl, z)
        if not (np.isfinite(u1) and np.isfinite(u2)):
            diverged = 1.0
            break
        p1, p2 = u_prev[0], u_prev[1]
        u1, u2 = actuate(u1, u2, torque_limit, dep, u_prev)
        tv += abs(u1 - p1) + abs(u2 - p2)
        j += 1
        _record(series_e, series_tau, k, stride, e1, e2, u1, u2)
        pk1 = max(pk1, abs(u1))
        pk2 = max(pk2, abs(u2))
        k0 = k
        k, div = advance_held(x, k, n_sub, n_end, u1, u2, sim_dt, plant_p, pay_tab, dist_tab,
                              traj_tab, max_angle, max_rate, ctrl, work, iae_step)
        effort += (u1 * u1 + u2 * u2) * ((k - k0) * sim_dt)
        iae1 += iae_step[0]
        iae2 += iae_step[1]
        if div:
            diverged = 1.0
            break
        if iae1 * w1 + iae2 * w2 > bound:
            stopped = 1.0
            break
    if diverged == 0.0 and stopped == 0.0:
        observe(x, k * sim_dt, traj_tab, obs)
        _record(series_e, series_tau, k, stride, obs[0], obs[1], u1, u2)
    out[0], out[1], out[2], out[3], out[4], out[5] = iae1, iae2, pk1, pk2, diverged, k * sim_dt
    out[6], out[7], out[8] = stopped, effort, tv


@njit(cache=True, parallel=True)
def run_batch(kind, P, SEC, SOS, rules7, rules3, n_states, n_sos, timing, x0, n_end, n_sub,
              sim_dt, plant_p, pay_tab, dist_tab, traj_tab, max_angle, max_rate, torque_limit,
              dep, noise, SERIES_E, SERIES_TAU, stride, w1, w2, BOUND, OUT) -> None:
    """Run every candidate (row of P, SEC, SOS), in parallel over candidates.

    Candidate ``i`` stops early once its partial COF exceeds ``BOUND[i]`` (``inf``: runs to the
    end); see `run_continuous`. ``dep`` and ``noise`` (the deployment conditions, shared
    by all candidates) apply in sampled timing; see `run_sampled`.
    """
    for i in prange(P.shape[0]):
        ctrl = (P[i], SEC[i], SOS[i], rules7, rules3)
        if timing == CONTINUOUS:
            run_continuous(kind, ctrl, n_states[i], x0, n_end, sim_dt, plant_p, pay_tab,
                           dist_tab, traj_tab, max_angle, max_rate, SERIES_E[i], SERIES_TAU[i],
                           stride, w1, w2, BOUND[i], OUT[i])
        else:
            run_sampled(kind, ctrl, n_sos[i], x0, n_end, n_sub, sim_dt, plant_p, pay_tab,
                        dist_tab, traj_tab, max_angle, max_rate, torque_limit, dep, noise,
                        SERIES_E[i], SERIES_TAU[i], stride, w1, w2, BOUND[i], OUT[i])
