"""Nonlinear model predictive control (NMPC): an optimisation-based baseline for the arm.

At every control sample ``t`` (period ``control_dt``) the policy measures the state
``x = (theta1, theta2, dtheta1, dtheta2)`` from the observation and solves

    min   sum_{k=0}^{N-1} [ e_k^T Q e_k + de_k^T Qd de_k + tau_k^T R tau_k ]
          + w_N [ e_N^T Q e_N + de_N^T Qd de_N ]
    s.t.  x_0 = x,   x_{k+1} = F(x_k, tau_k, m_o(t_k)),   |tau_{k,i}| <= torque_limit
          |tau_k - tau_{k-1}| <= R_slew dt_k   (only with a finite ``torque_rate_limit``)

over ``N = horizon`` intervals of ``prediction_dt`` (default ``control_dt``), with
``t_k = t + k prediction_dt``, ``e_k = theta_ref(t_k) - theta_k`` [rad] and
``de_k = dtheta_ref(t_k) - dtheta_k`` [rad/s]. ``F`` is RK4 with ``integrator_steps`` sub-steps
on eq. 1 of the *designer's model* (`fohflc_gym.control.model_based.DesignerModel`:
its plant, gravity mode included, and its payload schedule evaluated at ``t_k``, held over the
interval), under a torque held over each interval (zero-order hold, as the env applies it).
The reference over the horizon is the known reference ``trajectory`` (a preview: the scenario's
via-points are known in advance). The law is

    tau(t) = clip(tau_0*, -torque_limit, torque_limit)

with ``tau_0*`` the first torque of the solution; the rest is discarded (receding horizon).

Horizon. By default the horizon is ``horizon`` intervals of the control period, so it shrinks
with the period (10 ms at 1 kHz). ``horizon_time`` [s] fixes it in seconds instead,
``prediction_dt = horizon_time / horizon``: the same NLP at every ``control_dt``, the shooting
interval coarser than the control period where the period is short. ``first_interval``
(``"period"`` or seconds) makes the first interval that long and the other ``horizon - 1``
share the rest.

`FAIR_SETTINGS`, the setting of the deployment comparison, is 15 intervals of 20 ms (a 0.3 s
horizon) with RK4 of 4 sub-steps (5 ms) per interval, solved by ``sqpmethod``. Why: the
reference's time scale is its 2 s cubic segments, whose one sharp feature is the step in
acceleration at the 2 s via-point, and the closed loops the deployment allows are slow beside
the arm's torque authority (inertias 0.01-0.06 kg m^2, so 20 N m is 300-2000 rad/s^2): a
one-period delay and the hold bound the loop to some tens of rad/s at 10 ms (a time constant
near 50 ms). 0.3 s covers about six such time constants, previews the 2 s step, and one period
of the 25 rad/s disturbance; 0.2 s and 0.3 s gave the same COF to four digits (nominal, 4 s,
``industrial``, 10 ms), so the horizon does not bind. The 20 ms interval: at 10 ms the
intervals of one control period gave a chattering loop (COF 0.146, torque variation 700 N m/s)
where 20 ms gave 0.048 at 5.5 N m/s with the default weights. 4 sub-steps: over 20 ms from
random states (rates up to 3 rad/s, torques up to 20 N m) two RK4 steps are off the env's
1e-4 s RK4 by up to 4.4 rad/s (median 0.04), four steps of 5 ms by up to 0.10 (median 4e-4).
``first_interval="period"`` (the first torque held for the one period it is in fact held)
tracks better at 1 ms (COF 0.015 against 0.025 over 2 s) at 17x the torque variation; it is an
option, not the setting.

Slew limit and delay compensation. ``torque_rate_limit`` (R_slew) is the actuator's slew limit:
a constraint of the NLP between consecutive planned torques, ``|tau_k - tau_(k-1)| <= R_slew
dt_k`` with ``tau_(-1)`` the torque the actuator holds now, and the policy's model of its
actuator: after each solve it computes what the actuator applies (the engine's
`fohflc_gym.engine.actuate`: clip, then move at most ``R_slew control_dt`` from the held
torque).

With ``delay_compensation`` and a deployment delay of ``delay_periods`` = d periods the
measurement at sample j is of sample ``max(j - d, 0)``; NMPC replays the ``min(j, d)`` torques
the actuator applied since on its designer's model (no disturbance, which it does not know),
with the engine's own RK4 (`fohflc_gym.engine.advance_held`, steps of ``predictor_dt``), and
solves from the state it predicts for now. With the plant equal to the model and exact sensing
the prediction is the true state bit for bit. `NMPC.for_deployment` reads the slew and the
delay from a `fohflc_gym.deployment.Deployment` (a policy does not see the env's).

Tuning. `NMPCObjective` maps log10 cost weights (Qd, R, terminal; Q fixed as the cost's unit) to the
COF of one episode under the deployment, the batched objective of the project's tuners:
``tuners.get("cuckoo")().minimize(f, f.bounds, budget, seed)``.

Defaults and units. ``horizon = 10`` intervals of ``prediction_dt = control_dt``; ``Q = (1e4,
1e4)`` [1/rad^2], ``Qd = (1, 1)`` [s^2/rad^2], ``R = (1e-4, 1e-4)`` [1/(N m)^2] (the cost is
dimensionless); terminal weight ``w_N = 10``; ``torque_limit = DEFAULT_TORQUE_LIMIT`` (20 N m,
the env's action bound; ``inf`` drops the bounds); the designer's model is ``DEFAULT_MODEL``
(Table 1, g22 = 0, a constant 0.354365 kg payload: the designer does not know the payload).
``DesignerModel.exact (scenario)`` is the oracle, a label for what the model knows, not a
controller one can build.

The NLP. Direct multiple shooting: the decision variables are the states at the N + 1 nodes and
the N torques; the shooting gaps are equality constraints, the torque limit box bounds on the
torque variables. It is built once, symbolically, in `NMPC`'s constructor (CasADi ``SX``); its
numeric parameters are the measured state (4), the reference positions and rates at the N + 1
nodes (4 (N + 1)), the payload of each interval (N) [kg] and, with a slew limit, the torque
the actuator holds (2) [N m], from which the 2 N slew constraints start.

Why CasADi: its wheels ship IPOPT (with MUMPS) and exact derivatives by algorithmic
differentiation, so an interior-point NMPC needs no compiler and no licence. ``solver="ipopt"``
(default) is that interior-point method; ``solver="sqpmethod"`` is CasADi's own SQP with its
``qrqp`` QP solver, an active-set alternative with no third-party code. Both are warm-started
from the previous solution shifted by one interval (the primal variables; the first node is the
new measurement), which is what makes a per-sample NMPC cheap; with intervals other than the
control period, by one control period (states interpolated between the nodes).

Failed solves. A solve fails if the solver raises, reports failure (``stats()["success"]``
False, e.g. ``max_iter`` reached or an infeasible restoration), or returns a non-finite torque.
The policy then applies the previous torque of that row (zeros at the start of an episode) and
counts the failure in ``stats["failures"]`` (``stats["statuses"]`` counts the solver's return
statuses of the failures). It is never silent and never raises mid-episode.

Solve times. ``stats["solve_times"]`` holds the wall time (``time.perf_counter``) of every solve
[s]: the parameters' evaluation (reference, payload) and the solver call, i.e. the time from the
observation to the torque. `NMPC.solve_time_summary` reports the median, the 99th percentile and
the maximum, the number of solves and failures, and ``real_time_feasible``: whether the p99 is
below ``control_dt``, the budget a real-time loop would have. The times are of this Python
process on this machine, not of an embedded target.

Timing. NMPC is a sampled controller only (``NMPC.timing = "sampled"``): it acts at the env's
samples and holds its torque in between. The ``continuous`` timing of
`fohflc_gym.evaluate.evaluate` (the controller inside the ODE, at every RK4 stage) has no samples
to solve at and is refused (`check_timing`). `evaluate_nmpc` runs one episode through
``TwoLinkArm-v0``.
"""

from __future__ import annotations

import math
import time
from collections import Counter, deque
from numbers import Integral
from typing import Any, ClassVar

import casadi as ca
import numpy as np

from agents.base import ClassicalPolicy
from fohflc_gym import validation as check
from fohflc_gym.control.kernels import no_controller
from fohflc_gym.control.model_based import DEFAULT_MODEL, EXACT, DesignerModel
from fohflc_gym.deployment import Deployment
from fohflc_gym.disturbance import Disturbance
from fohflc_gym.engine import OBS_SLICES, OBS_T, WORK_ROWS, advance_held
from fohflc_gym.payload import payload_at
from fohflc_gym.plant import (
    B11,
    B21,
    GON1,
    GON2,
    I11,
    I22,
    L1,
    L2,
    LC1,
    LC2,
    M1,
    M2,
    G,
)
from fohflc_gym.scenarios import DEFAULT_SIM_DT, Scenario, get_scenario
from fohflc_gym.trajectory import Trajectory
from fohflc_gym.validation import DEFAULT_TORQUE_LIMIT

__all__ = ["FAIR_SETTINGS", "NMPC", "NMPCObjective", "SOLVERS", "WEIGHT_BOUNDS", "WEIGHT_NAMES",
           "check_timing", "dynamics", "evaluate_nmpc"]

#: The NLP solvers NMPC accepts (CasADi ``nlpsol`` plugins).
SOLVERS = ("ipopt", "sqpmethod")
#: The scenarios' reference (the paper's via-points), NMPC's default preview.
DEFAULT_TRAJECTORY = Trajectory()
N_STATES = 4
N_TORQUES = 2


def dynamics(model: DesignerModel = DEFAULT_MODEL) -> ca.Function:
    """Eq. 1 of ``model``'s plant as a CasADi function ``f(x, tau, mo) -> dx/dt``.

    The same formulas as `fohflc_gym.plant.accel_coefs` (mass matrix, Coriolis,
    friction, gravity switched by the plant's gravity mode, Cramer's rule), written once more
    symbolically so that the solver gets exact derivatives.

    Parameters
    ----------
    model : DesignerModel
        Only its plant is used; the payload is the third input.

    Returns
    -------
    casadi.Function
        ``x`` (4,) = (theta1, theta2, dtheta1, dtheta2) [rad, rad/s], ``tau`` (2,) [N m],
        ``mo`` the payload [kg] -> ``dx/dt`` (4,) [rad/s, rad/s^2].
    """
    p = model.plant.as_array()
    x = ca.SX.sym("x", N_STATES)
    tau = ca.SX.sym("tau", N_TORQUES)
    mo = ca.SX.sym("mo")
    q1, q2, qd1, qd2 = x[0], x[1], x[2], x[3]
    z22 = p[I22] + p[M2] * p[LC2] ** 2 + mo * p[L2] ** 2
    hc = p[M2] * p[L1] * p[LC2] + mo * p[L1] * p[L2]
    z11_0 = p[I11] + p[M1] * p[LC1] ** 2 + (p[M2] + mo) * p[L1] ** 2
    ga = (p[M2] * p[LC2] + mo * p[L2]) * p[G]
    gb = (p[M1] * p[LC1] + (p[M2] + mo) * p[L1]) * p[G]
    z12 = z22 + hc * ca.cos(q2)
    z11 = z11_0 + 2.0 * z12 - z22
    h = hc * ca.sin(q2)
    c1 = -h * (2.0 * qd1 + qd2) * qd2
    c2 = h * qd1 * qd1
    a2 = ga * ca.cos(q1 + q2)
    g1 = p[GON1] * (gb * ca.cos(q1) + a2)
    g2 = p[GON2] * a2
    r1 = tau[0] - c1 - p[B11] * qd1 - g1
    r2 = tau[1] - c2 - p[B21] * qd2 - g2
    det = z11 * z22 - z12 * z12
    qdd1 = (z22 * r1 - z12 * r2) / det
    qdd2 = (z11 * r2 - z12 * r1) / det
    return ca.Function("arm_dynamics", [x, tau, mo], [ca.vertcat(qd1, qd2, qdd1, qdd2)],
                       ["x", "tau", "mo"], ["xdot"])


def check_timing(timing) -> str:
    """Check that ``timing`` is ``"sampled"``, the one timing NMPC runs in.

    Parameters
    ----------
    timing : str
        The timing asked for.

    Returns
    -------
    str
        ``"sampled"``.

    Raises
    ------
    ValueError
        For any other timing (continuous timing has no samples to solve at).
    """
    timing = check.timing(timing)
    if timing != NMPC.timing:
        raise ValueError("NMPC runs sampled only: it solves an optimisation at each control "
                         "sample and holds the torque in between; continuous timing has no "
                         "samples to solve at (use timing='sampled')")
    return timing


def _count(name: str, value, low: int = 1) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, Integral) or value < low:
        raise ValueError(f"NMPC {name} must be an integer >= {low}, got {value!r}")
    return int(value)


def _weights(name: str, value) -> np.ndarray:
    what = "two finite numbers >= 0"
    w = check.array(name, value, what=what)
    if w.shape != (2,) or np.any(w < 0):
        raise ValueError(f"{name} must be {what}, got {value!r}")
    return w


def _check_tracking(Q: np.ndarray, Qd: np.ndarray, terminal_weight: float,
                    horizon: int) -> None:
    """Refuse weights whose cost does not depend on the tracking error the torques cause.

    With ``Q`` and ``Qd`` all zero (all weights zero among them) the cost is identically zero or
    the torque penalty alone: every torque is optimal, or zero torque is, whatever the error,
    and the run would report a controller that never looked at the reference. With one
    prediction interval the only error the torques move is the terminal node's, so a zero
    ``terminal_weight`` does the same.
    """
    if not (np.any(Q > 0) or np.any(Qd > 0)):
        raise ValueError(f"NMPC Q and Qd must not all be zero (the cost would not depend on the "
                         f"tracking error, so the solution ignores the reference): got "
                         f"Q={tuple(Q.tolist())}, Qd={tuple(Qd.tolist())}")
    if horizon == 1 and terminal_weight == 0.0:
        raise ValueError("NMPC terminal_weight must be > 0 with horizon 1 (the terminal node is "
                         "the only one the torques move, so the cost would not depend on the "
                         "tracking error): got terminal_weight=0.0")


class NMPC(ClassicalPolicy):
    """Nonlinear MPC of the arm on the designer's model (module docstring: law, cost, solver).

    Parameters
    ----------
    control_dt : float
        Sample period [s], the env's ``control_dt``; finite > 0.
    horizon : int
        Number N of prediction intervals, >= 1 (default 10).
    prediction_dt : float or None
        Length of one prediction interval [s], finite > 0; ``None``: ``control_dt``.
    Q : (float, float)
        Weights of the squared angle errors [1/rad^2], >= 0 (default (1e4, 1e4)).
    Qd : (float, float)
        Weights of the squared rate errors [s^2/rad^2], >= 0 (default (1, 1)).
    R : (float, float)
        Weights of the squared torques [1/(N m)^2], >= 0 (default (1e-4, 1e-4)).
    terminal_weight : float
        Factor on the error cost at the last node, >= 0 (default 10); > 0 with ``horizon`` 1.
    torque_limit : float
        Bound on each torque [N m], > 0, ``inf`` for none (default 20 N m, the env's).
    model : DesignerModel
        The model predictions are made on (default: Table 1, constant 0.354365 kg payload).
        For the oracle pass ``DesignerModel.exact(scenario)``.
    trajectory : Trajectory
        The reference previewed over the horizon; the scenario's (default: the paper's).
    solver : str
        ``"ipopt"`` (interior point) or ``"sqpmethod"`` (CasADi's SQP with ``qrqp``).
    max_iter : int
        Iteration limit of one solve, >= 1 (default 50); reaching it is a failed solve.
    integrator_steps : int
        RK4 sub-steps per prediction interval, >= 1 (default 1).
    horizon_time : float or None
        The horizon in seconds, finite > 0: ``prediction_dt = horizon_time / horizon``, the same
        NLP at every ``control_dt`` (module docstring, "Horizon"). ``None`` (default): the
        horizon is ``horizon * prediction_dt``. Not with ``prediction_dt``.
    torque_rate_limit : float
        The actuator's slew limit R [N m/s], > 0, ``inf`` for none (default). Finite, it is a
        constraint of the NLP, ``|tau_k - tau_(k-1)| <= R prediction_dt`` with ``tau_(-1)`` the
        torque the actuator holds now, and the policy's model of its actuator (the
        deployment's slew: `fohflc_gym.deployment`), which the delay compensation replays.
    delay_compensation : bool
        Advance the delayed measurement by ``delay_periods`` control periods on ``model`` with
        the torques the actuator applied over them (module docstring, "Delay compensation").
        Default False.
    delay_periods : int
        The deployment's measurement delay d in control periods, >= 0 (default 0); > 0 only
        with ``delay_compensation`` (nothing else reads it). A policy does not see the env's
        configuration, so it is told here (`for_deployment` reads it from a Deployment).
    predictor_dt : float
        RK4 step of the delay compensation [s] (default the scenarios' ``sim_dt``, 1e-4 s);
        ``control_dt`` must be a whole multiple of it (checked when the compensation is on).
    first_interval : float, str or None
        Length of the first prediction interval: ``"period"`` (one control period, the time
        the first torque is in fact held) or seconds; the other ``horizon - 1`` intervals share
        the rest of the horizon. ``None`` (default): all intervals equal.

    Attributes
    ----------
    stats : dict
        ``solves`` (int), ``failures`` (int), ``solve_times`` (list of wall seconds per solve)
        and ``statuses`` (solver return status -> count, of the failed solves).

    Raises
    ------
    ValueError
        A setting outside the ranges above, a negative weight, ``Q`` and ``Qd`` all zero
        (the cost would not depend on the tracking error) or ``terminal_weight`` 0 with
        ``horizon`` 1 (likewise), ``horizon_time`` with ``prediction_dt``, ``delay_periods``
        without ``delay_compensation``.
    """

    timing: ClassVar[str] = "sampled"

    def __init__(self, control_dt: float, horizon: int = 10, prediction_dt: float | None = None,
                 Q=(1e4, 1e4), Qd=(1.0, 1.0), R=(1e-4, 1e-4), terminal_weight: float = 10.0,
                 torque_limit: float = DEFAULT_TORQUE_LIMIT,
                 model: DesignerModel = DEFAULT_MODEL, trajectory: Trajectory = DEFAULT_TRAJECTORY,
                 solver: str = "ipopt", max_iter: int = 50, integrator_steps: int = 1,
                 horizon_time: float | None = None, torque_rate_limit: float = math.inf,
                 delay_compensation: bool = False, delay_periods: int = 0,
                 predictor_dt: float = DEFAULT_SIM_DT,
                 first_interval: float | str | None = None) -> None:
        self.control_dt = check.real("control_dt", control_dt, low=0.0, unit="s")
        self.horizon = _count("horizon", horizon)
        if horizon_time is not None:
            if prediction_dt is not None:
                raise ValueError("NMPC takes horizon_time or prediction_dt, not both "
                                 "(prediction_dt = horizon_time / horizon)")
            self.horizon_time: float | None = check.real("horizon_time", horizon_time,
                                                         low=0.0, unit="s")
        else:
            self.horizon_time = None
        if first_interval is None:
            self.first_interval: float | None = None
        elif isinstance(first_interval, str) and first_interval == "period":
            self.first_interval = self.control_dt
        else:
            self.first_interval = check.real("first_interval", first_interval, low=0.0,
                                             unit="s")
        if self.first_interval is not None:
            if self.horizon_time is None:
                raise ValueError("NMPC first_interval needs horizon_time (the other intervals "
                                 "share what is left of the horizon)")
            if self.horizon < 2 or not self.first_interval < self.horizon_time:
                raise ValueError(f"NMPC first_interval ({self.first_interval} s) needs horizon "
                                 f">= 2 and must be shorter than horizon_time "
                                 f"({self.horizon_time} s), got horizon={self.horizon}")
            self.prediction_dt = ((self.horizon_time - self.first_interval)
                                  / (self.horizon - 1))
        elif self.horizon_time is not None:
            self.prediction_dt = self.horizon_time / self.horizon
        else:
            self.prediction_dt = (self.control_dt if prediction_dt is None else
                                  check.real("prediction_dt", prediction_dt, low=0.0, unit="s"))
        self.torque_rate_limit = check.real("torque_rate_limit", torque_rate_limit, low=0.0,
                                            allow_inf=True, unit="N m/s")
        if not isinstance(delay_compensation, (bool, np.bool_)):
            raise ValueError(f"NMPC delay_compensation must be True or False, got "
                             f"{delay_compensation!r}")
        self.delay_compensation = bool(delay_compensation)
        self.delay_periods = _count("delay_periods", delay_periods, low=0)
        if self.delay_periods and not self.delay_compensation:
            raise ValueError(f"NMPC delay_periods ({self.delay_periods}) is read only by the "
                             f"delay compensation: pass delay_compensation=True, or leave "
                             f"delay_periods at 0")
        self.predictor_dt = check.real("predictor_dt", predictor_dt, low=0.0, unit="s")
        self._pred_sub = 1
        if self.delay_compensation and self.delay_periods:
            # the predictor replays whole control periods of RK4 steps, as the env does
            _, self._pred_sub = check.control_dt(self.control_dt, self.predictor_dt)
        self.Q = _weights("Q", Q)
        self.Qd = _weights("Qd", Qd)
        self.R = _weights("R", R)
        self.terminal_weight = check.real("terminal_weight", terminal_weight, low=0.0,
                                          strict_low=False)
        _check_tracking(self.Q, self.Qd, self.terminal_weight, self.horizon)
        self.torque_limit = check.torque_limit(torque_limit)
        if isinstance(model, str) and model == EXACT:
            raise ValueError("model='exact' is resolved per scenario by the evaluator, but NMPC "
                             "predicts with the model itself: pass DesignerModel.exact(scenario)")
        if not isinstance(model, DesignerModel):
            raise ValueError(f"model must be a DesignerModel, got {type(model).__name__}")
        self.model = model
        if not isinstance(trajectory, Trajectory):
            raise ValueError(f"trajectory must be a Trajectory, got {type(trajectory).__name__}")
        self.trajectory = trajectory
        if not isinstance(solver, str) or solver not in SOLVERS:
            raise ValueError(f"solver must be one of {SOLVERS}, got {solver!r}")
        self.solver = solver
        self.max_iter = _count("max_iter", max_iter)
        self.integrator_steps = _count("integrator_steps", integrator_steps)
        self._pay_tab = model.schedule.as_array()
        if self.first_interval is None:
            self._dts = np.full(self.horizon, self.prediction_dt)
            self._offsets = self.prediction_dt * np.arange(self.horizon + 1)
        else:
            self._dts = np.r_[self.first_interval, np.full(self.horizon - 1, self.prediction_dt)]
            self._offsets = np.r_[0.0, self.first_interval + self.prediction_dt
                                  * np.arange(self.horizon)]
        # the actuator's step per control period, as the engine computes it (deployment.py)
        self._rate_step = self.torque_rate_limit * self.control_dt
        self._slew = math.isfinite(self.torque_rate_limit)
        # the predictor's tables: the designer's plant and payload; no disturbance (unknown)
        self._pred_tabs = (model.plant.as_array(), self._pay_tab, Disturbance().as_array(),
                           trajectory.as_array())
        self._pred_ctrl = no_controller()
        self._pred_work = np.empty((WORK_ROWS, N_STATES))
        self._pred_iae = np.zeros(2)
        self._build()
        self.reset_stats()
        self.reset()

    # -- the NLP (built once) -------------------------------------------------------------------

    def _build(self) -> None:
        n, ns, nu = self.horizon, N_STATES, N_TORQUES
        f = dynamics(self.model)
        x = ca.SX.sym("x", ns)
        u = ca.SX.sym("u", nu)
        mo = ca.SX.sym("mo")

        def rk4(length: float) -> ca.Function:
            h = length / self.integrator_steps
            xe = x
            for _ in range(self.integrator_steps):
                k1 = f(xe, u, mo)
                k2 = f(xe + 0.5 * h * k1, u, mo)
                k3 = f(xe + 0.5 * h * k2, u, mo)
                k4 = f(xe + h * k3, u, mo)
                xe = xe + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
            return ca.Function("rk4", [x, u, mo], [xe])

        step = rk4(self.prediction_dt)
        first = step if self.first_interval is None else rk4(self.first_interval)

        X = ca.SX.sym("X", ns, n + 1)
        U = ca.SX.sym("U", nu, n)
        x0 = ca.SX.sym("x0", ns)
        ref = ca.SX.sym("ref", ns, n + 1)   # (theta_ref, dtheta_ref) at each node
        pay = ca.SX.sym("pay", n)
        Q, Qd, R = (ca.DM(w) for w in (self.Q, self.Qd, self.R))

        def error_cost(k):
            d = ref[:, k] - X[:, k]
            return ca.dot(Q * d[0:2], d[0:2]) + ca.dot(Qd * d[2:4], d[2:4])

        cost = 0
        gaps = [X[:, 0] - x0]
        for k in range(n):
            cost += error_cost(k) + ca.dot(R * U[:, k], U[:, k])
            gaps.append(X[:, k + 1] - (first if k == 0 else step)(X[:, k], U[:, k], pay[k]))
        cost += self.terminal_weight * error_cost(n)
        w = ca.vertcat(ca.vec(X), ca.vec(U))
        params = [x0, ca.vec(ref), pay]
        n_gaps = ns * (n + 1)
        if self._slew:
            # the slew limit on the planned torques, from the torque the actuator holds now
            u_held = ca.SX.sym("u_held", nu)
            params.append(u_held)
            gaps.append(U[:, 0] - u_held)
            gaps.extend(U[:, k] - U[:, k - 1] for k in range(1, n))
        nlp = {"x": w, "f": cost, "g": ca.vertcat(*gaps), "p": ca.vertcat(*params)}
        if self.solver == "ipopt":
            opts: dict[str, Any] = {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes",
                    "ipopt.max_iter": self.max_iter}
        else:
            opts = {"print_time": False, "print_header": False, "print_iteration": False,
                    "print_status": False, "max_iter": self.max_iter, "error_on_fail": False,
                    "qpsol": "qrqp",
                    "qpsol_options": {"print_iter": False, "print_header": False,
                                      "error_on_fail": False}}
        self._solver = ca.nlpsol("nmpc", self.solver, nlp, opts)
        self._n_x = ns * (n + 1)
        lim = self.torque_limit
        self._lbw = np.concatenate([np.full(self._n_x, -np.inf), np.full(nu * n, -lim)])
        self._ubw = -self._lbw.copy()
        self._ubw[:self._n_x] = np.inf
        self._zeros_g = np.zeros(n_gaps)
        if self._slew:
            steps = np.repeat(self.torque_rate_limit * self._dts, nu)
            self._ubg = np.concatenate([self._zeros_g, steps])
            self._lbg = -self._ubg
        else:
            self._lbg = self._ubg = self._zeros_g

    # -- state ----------------------------------------------------------------------------------

    @classmethod
    def for_deployment(cls, control_dt: float, deployment, delay_compensation: bool = True,
                       **kwargs) -> NMPC:
        """Build an NMPC told the deployment's slew limit and delay (a policy does not see them).

        Parameters
        ----------
        control_dt : float
            Sample period [s].
        deployment : Deployment, dict or None
            The conditions (`fohflc_gym.deployment.Deployment.coerce`); its delay must be a
            whole number of control periods.
        delay_compensation : bool
            Compensate the delay (default True); False passes the slew limit alone.
        **kwargs
            The other settings of `NMPC`.

        Returns
        -------
        NMPC
            The policy, with the deployment's ``torque_rate_limit`` and ``delay_periods``.

        Raises
        ------
        ValueError
            Bad conditions or settings (`Deployment.delay_samples`, `NMPC`).
        """
        dep = Deployment.coerce(deployment)
        d = dep.delay_samples(check.real("control_dt", control_dt, low=0.0, unit="s"))
        return cls(control_dt, torque_rate_limit=dep.torque_rate_limit,
                   delay_compensation=delay_compensation,
                   delay_periods=d if delay_compensation else 0, **kwargs)

    def reset(self) -> None:
        """Forget the warm starts and the previous torques of every row (not the stats)."""
        self._warm: list[np.ndarray | None] = []
        # No rows yet: the first predict sizes them (one per observation row).
        self._prev: np.ndarray = np.zeros((0, N_TORQUES))
        self._resize(0)

    def _resize(self, n_rows: int) -> None:
        self._warm = [None] * n_rows
        self._prev = np.zeros((n_rows, N_TORQUES))
        # per row: the torque the actuator holds (the policy's model of it: clip, then slew),
        # the applied torques of the last delay_periods samples, the last solve's first node
        self._applied = np.zeros((n_rows, N_TORQUES))
        self._history: list[deque] = [deque(maxlen=max(self.delay_periods, 1))
                                      for _ in range(n_rows)]
        self._x0 = np.full((n_rows, N_STATES), np.nan)

    def reset_stats(self) -> None:
        """Zero the solve counters and times."""
        self.stats: dict[str, Any] = {"solves": 0, "failures": 0, "solve_times": [],
                                      "statuses": Counter()}

    def _reset_rows(self, rows: np.ndarray) -> None:
        if rows.shape[0] == self._prev.shape[0]:
            for i in np.flatnonzero(rows):
                self._reset_row(i)
        else:
            self.reset()

    def _reset_row(self, i: int | np.integer) -> None:
        self._warm[i] = None
        self._prev[i] = 0.0
        self._applied[i] = 0.0
        self._history[i].clear()

    # -- the law --------------------------------------------------------------------------------

    def _act(self, obs: np.ndarray) -> np.ndarray:
        n_rows = obs.shape[0]
        if self._prev.shape[0] != n_rows:
            self._resize(n_rows)
        out = np.empty((n_rows, N_TORQUES))
        for i in range(n_rows):
            # t == 0 is a new episode (this covers Gymnasium's autoreset of vector envs).
            if obs[i, OBS_T] == 0.0:
                self._reset_row(i)
            out[i] = self._solve_row(i, obs[i])
        return out

    def _solve_row(self, i: int, row: np.ndarray) -> np.ndarray:
        n, nu = self.horizon, N_TORQUES
        start = time.perf_counter()
        t = float(row[OBS_T])
        x0 = np.concatenate([row[OBS_SLICES["q"]], row[OBS_SLICES["dq"]]])
        if self.delay_compensation and self._history[i]:
            x0 = self._predict_state(i, x0, t)
        self._x0[i] = x0
        q_ref, dq_ref, _ = self.trajectory(t + self._offsets)
        # A preview of another reference than the env's would be optimised silently and
        # track the wrong path: refuse it at the first node, where both are known.
        if np.any(np.abs(q_ref[0] - row[OBS_SLICES["q_ref"]]) > 1e-9):
            raise ValueError(f"the observation's reference {row[OBS_SLICES['q_ref']]} at "
                             f"t = {t:g} s differs from NMPC.trajectory's {q_ref[0]}: build NMPC "
                             f"with trajectory=<the scenario's trajectory>")
        pay = np.array([payload_at(tk, self._pay_tab) for tk in t + self._offsets[:n]])
        ref = np.concatenate([q_ref, dq_ref], axis=1).reshape(-1)  # column-major (4, N+1)
        p = np.concatenate([x0, ref, pay, self._applied[i]] if self._slew else [x0, ref, pay])
        w0 = self._guess(i, x0)
        status, w = "", None
        try:
            sol = self._solver(x0=w0, p=p, lbx=self._lbw, ubx=self._ubw, lbg=self._lbg,
                               ubg=self._ubg)
            stats = self._solver.stats()
            status = str(stats.get("return_status", ""))
            w = np.asarray(sol["x"], dtype=np.float64).reshape(-1)
            ok = bool(stats.get("success", False))
        except RuntimeError as exc:  # CasADi raises RuntimeError on evaluation errors
            status, ok = f"RuntimeError: {exc}".splitlines()[0][:200], False
        finite = w is not None and bool(np.all(np.isfinite(w)))
        # An unconverged but finite iterate is a better guess for the next sample than the last
        # converged one (the iterations continue from it); a non-finite one is no guess at all.
        self._warm[i] = w if finite else None
        if ok and finite and w is not None:
            act = np.clip(w[self._n_x:self._n_x + nu], -self.torque_limit, self.torque_limit)
            self._prev[i] = act
        else:
            act = self._prev[i].copy()
            self.stats["failures"] += 1
            self.stats["statuses"][status or "non-finite solution"] += 1
        self._actuate(i, act)
        self.stats["solves"] += 1
        self.stats["solve_times"].append(time.perf_counter() - start)
        return act

    def _actuate(self, i: int, command: np.ndarray) -> None:
        """Apply the actuator model to ``command`` and remember the result.

        The engine's `actuate`: clip, then slew from the held torque; kept for the slew
        constraint and the delay compensation.
        """
        lim, step = self.torque_limit, self._rate_step
        held = self._applied[i]
        for k in range(N_TORQUES):
            u = min(max(float(command[k]), -lim), lim)
            if step < np.inf:
                u = held[k] + min(max(u - held[k], -step), step)
            held[k] = u
        self._history[i].append(held.copy())

    def _predict_state(self, i: int, x_meas: np.ndarray, t: float) -> np.ndarray:
        """Predict the state at ``t`` from the measurement of ``len(history)`` periods ago.

        The measurement at sample j is of sample ``max(j - d, 0)`` (`fohflc_gym.deployment`),
        so the history holds the ``min(j, d)`` torques applied since; they are replayed on the
        designer's model with the engine's own RK4 (`fohflc_gym.engine.advance_held`: the same
        steps and time points as the env, so the prediction is exact when the model is the
        plant, there is no disturbance and the measurement is exact).
        """
        applied = self._history[i]
        n_sub = self._pred_sub
        k = int(round(t / self.predictor_dt)) - len(applied) * n_sub
        x = x_meas.copy()
        plant_p, pay_tab, dist_tab, traj_tab = self._pred_tabs
        for tau in applied:
            k, _ = advance_held(x, k, n_sub, k + n_sub, float(tau[0]), float(tau[1]),
                                self.predictor_dt, plant_p, pay_tab, dist_tab, traj_tab,
                                math.inf, math.inf, self._pred_ctrl, self._pred_work,
                                self._pred_iae)
        return x

    def _guess(self, i: int, x0: np.ndarray) -> np.ndarray:
        n, ns, nu = self.horizon, N_STATES, N_TORQUES
        w = self._warm[i]
        if w is None:
            # No solution yet: hold the measured state and the previous torque.
            return np.concatenate([np.tile(x0, n + 1), np.tile(self._prev[i], n)])
        xs = w[:self._n_x].reshape(n + 1, ns)
        us = w[self._n_x:].reshape(n, nu)
        if self.first_interval is None and self.prediction_dt == self.control_dt:
            xs = np.vstack([xs[1:], xs[-1:]])
            us = np.vstack([us[1:], us[-1:]])
        else:
            # the last plan one control period later: states interpolated between its nodes,
            # torques of the interval each new node falls in (both held past the end)
            s = self._offsets + self.control_dt
            xs = np.column_stack([np.interp(s, self._offsets, xs[:, c]) for c in range(ns)])
            k = np.searchsorted(self._offsets, s[:n], side="right") - 1
            us = us[np.minimum(k, n - 1)]
        xs[0] = x0
        return np.concatenate([xs.reshape(-1), us.reshape(-1)])

    # -- the last solution ----------------------------------------------------------------------

    def _row(self, row: int) -> int:
        if isinstance(row, (bool, np.bool_)) or not isinstance(row, Integral) \
                or not 0 <= row < len(self._warm):
            raise ValueError(f"row must be an integer in [0, {len(self._warm)}) (the rows of the "
                             f"last observation), got {row!r}")
        return int(row)

    def planned_torques(self, row: int = 0) -> np.ndarray:
        """Return the torques the last solve of ``row`` planned.

        The solver's iterate (that of a failed solve too, if finite); the first is the command
        the policy returned after a successful solve.

        Parameters
        ----------
        row : int
            The row of the last observation batch (0 for a single observation).

        Returns
        -------
        numpy.ndarray
            Shape (horizon, 2) [N m].

        Raises
        ------
        ValueError
            No row ``row``, or it has no finite solution yet (none since its episode began).
        """
        w = self._warm[self._row(row)]
        if w is None:
            raise ValueError(f"row {row} has no solution yet (no solve since its episode began, "
                             f"or the last one was not finite)")
        return w[self._n_x:].reshape(self.horizon, N_TORQUES).copy()

    def initial_state(self, row: int = 0) -> np.ndarray:
        """Return the first node of the last solve of ``row``.

        Parameters
        ----------
        row : int
            The row of the last observation batch (0 for a single observation).

        Returns
        -------
        numpy.ndarray
            The measured state, advanced over the delay when the compensation is on, shape
            (4,) [rad, rad/s] (NaN before any solve).
        """
        return self._x0[self._row(row)].copy()

    def applied_torque(self, row: int = 0) -> np.ndarray:
        """Return the torque the policy's model of its actuator holds now in ``row``.

        Parameters
        ----------
        row : int
            The row of the last observation batch (0 for a single observation).

        Returns
        -------
        numpy.ndarray
            Shape (2,) [N m] (clip and slew applied): the slew constraint's ``tau_(-1)`` of
            the next solve.
        """
        return self._applied[self._row(row)].copy()

    # -- reporting ------------------------------------------------------------------------------

    def solve_time_summary(self) -> dict:
        """Wall times of the solves so far.

        Returns
        -------
        dict
            ``median``, ``p99``, ``max`` [s] (NaN before the first solve), ``n`` solves,
            ``failures``, ``failure_rate`` (failures / n, NaN if n == 0) and
            ``real_time_feasible``: p99 < ``control_dt`` (False before the first solve).
        """
        ts = np.asarray(self.stats["solve_times"], dtype=np.float64)
        n = int(ts.size)
        fails = int(self.stats["failures"])
        if n == 0:
            return {"median": float("nan"), "p99": float("nan"), "max": float("nan"), "n": 0,
                    "failures": fails, "failure_rate": float("nan"),
                    "real_time_feasible": False}
        p99 = float(np.percentile(ts, 99))
        return {"median": float(np.median(ts)), "p99": p99, "max": float(ts.max()), "n": n,
                "failures": fails, "failure_rate": fails / n,
                "real_time_feasible": bool(p99 < self.control_dt)}

    def __repr__(self) -> str:
        """Return the settings the policy was built with."""
        return (f"NMPC(control_dt={self.control_dt}, horizon={self.horizon}, "
                f"prediction_dt={self.prediction_dt}, Q={tuple(self.Q)}, Qd={tuple(self.Qd)}, "
                f"R={tuple(self.R)}, terminal_weight={self.terminal_weight}, "
                f"torque_limit={self.torque_limit}, model={self.model.label()}, "
                f"solver={self.solver!r}, max_iter={self.max_iter}, "
                f"integrator_steps={self.integrator_steps}, horizon_time={self.horizon_time}, "
                f"torque_rate_limit={self.torque_rate_limit}, "
                f"delay_compensation={self.delay_compensation}, "
                f"delay_periods={self.delay_periods}, first_interval={self.first_interval})")


def evaluate_nmpc(policy: NMPC, scenario: str | Scenario = "nominal", deployment=None,
                  seed: int = 0, timing: str = "sampled") -> dict:
    """One episode of ``policy`` through ``TwoLinkArm-v0`` at its ``control_dt``.

    The env is made with ``torque_limit=policy.torque_limit`` and the deployment conditions as
    its keywords. The policy's stats are reset first, so the solve times are this episode's.

    Parameters
    ----------
    policy : NMPC
        The controller; its ``trajectory`` must be the scenario's.
    scenario : str or Scenario
        One of `fohflc_gym.scenarios.SCENARIOS` or a Scenario (default ``"nominal"``).
    deployment : Deployment, dict or None
        Sensor and actuator conditions (`fohflc_gym.deployment.Deployment`); ``None``
        for the ideal ones. The env's noise comes from ``seed``, not ``noise_seed``.
    seed : int
        Seed of the env's reset.
    timing : str
        ``"sampled"``; ``"continuous"`` raises ValueError (`check_timing`).

    Returns
    -------
    dict
        ``iae`` per link [rad s], ``cof``, ``diverged``, ``peak_torque`` per link [N m] of
        the applied torque, ``effort`` (int tau^2 dt) [N^2 m^2 s], ``torque_variation``
        [N m], ``solve_time`` (`NMPC.solve_time_summary`) and ``failures``.
    """
    import dataclasses

    from fohflc_gym.evaluate import evaluate

    check_timing(timing)
    if not isinstance(policy, NMPC):
        raise ValueError(f"policy must be an NMPC, got {type(policy).__name__}")
    sc = get_scenario(scenario)
    if sc.trajectory != policy.trajectory:
        raise ValueError("policy.trajectory must be the scenario's trajectory (the NMPC "
                         "previews it), got a different one")
    # the one episode runner; the env's reset seed is ``seed`` (it draws the noise)
    dep = dataclasses.replace(Deployment.coerce(deployment), noise_seed=seed)
    policy.reset_stats()
    r = evaluate(policy, sc, timing="sampled", torque_limit=policy.torque_limit,
                 deployment=dep)
    return {"iae": [float(v) for v in r.iae], "cof": r.cof, "diverged": r.diverged,
            "peak_torque": r.peak_torque.tolist(), "effort": r.effort,
            "torque_variation": r.torque_variation,
            "solve_time": policy.solve_time_summary(),
            "failures": int(policy.stats["failures"])}


#: The discretisation of NMPC as a real opponent (module docstring, "Horizon"): 15 shooting
#: intervals of 20 ms, a 0.3 s horizon, RK4 of 4 sub-steps (5 ms) per interval, CasADi's SQP;
#: the same NLP at every control period. Pass it with `NMPC.for_deployment` (which adds the
#: slew limit and the delay compensation).
FAIR_SETTINGS: dict[str, Any] = {"horizon": 15, "horizon_time": 0.3, "integrator_steps": 4,
                                 "solver": "sqpmethod"}
#: The tuned cost weights of `NMPCObjective`, in log10 (``Q`` is the cost's unit, fixed).
WEIGHT_NAMES = ("log10_Qd", "log10_R", "log10_terminal")
#: Their default box [log10]: Qd in [1e-4, 1e4] s^2/rad^2, R in [1e-8, 1] 1/(N m)^2, the
#: terminal factor in [1e-2, 1e3] (with Q = 1e4 1/rad^2).
WEIGHT_BOUNDS = ((-4.0, 4.0), (-8.0, 0.0), (-2.0, 3.0))


class NMPCObjective:
    """``f(X)``: the COF of one NMPC episode per row of ``X``, a vector of log10 cost weights.

    The tuning objective of NMPC, on the footing of `fohflc_gym.objective.ControllerObjective`:
    a batched, picklable callable ``(n, 3) -> (n,)`` for ``tuner.minimize(f, f.bounds, budget,
    seed)``, the COF (eq. 13, the divergence penalty for a diverged run) of one sampled episode
    of ``scenario`` under ``deployment`` at ``control_dt``, the policy built by
    `NMPC.for_deployment` (slew limit, delay compensation) with ``settings``. Its noise is the
    deployment's ``noise_seed`` for every row (common random numbers). Deterministic: the same
    row gives the same value (the NLP solvers are).

    Row ``x = (log10 Qd, log10 R, log10 w_N)`` sets ``Qd = (10**x0,) * 2``, ``R = (10**x1,) *
    2`` and ``terminal_weight = 10**x2``; ``Q = (Q, Q)`` stays fixed, because scaling ``Q``,
    ``Qd`` and ``R`` together leaves the NLP's minimiser unchanged: a fourth coordinate would be
    a direction along which nothing changes, costing the tuner budget. The same weight on both
    links: the links differ in their model, which the NLP has.

    Parameters
    ----------
    control_dt : float
        Sample period [s].
    deployment : Deployment, dict or None
        The conditions (``None``: ideal); their delay a whole number of periods.
    scenario : str or Scenario
        The scenario of the episode (default ``"nominal"``).
    settings : dict
        The other `NMPC` settings (default `FAIR_SETTINGS`); not the weights.
    delay_compensation : bool
        Passed to `NMPC.for_deployment` (default True).
    Q : float
        The fixed angle-error weight [1/rad^2], > 0 (default 1e4).
    bounds : array_like, shape (3, 2)
        The box of the log10 weights (default `WEIGHT_BOUNDS`).
    torque_limit : float
        [N m], default 20 N m.

    Raises
    ------
    ValueError
        Bad conditions, settings (those `NMPC` refuses, or weights among them) or bounds;
        checked here, by building the policy at the box's centre, before any tuning.
    """

    def __init__(self, control_dt: float, deployment=None, scenario: str | Scenario = "nominal",
                 settings: dict | None = None, delay_compensation: bool = True,
                 Q: float = 1e4, bounds=WEIGHT_BOUNDS,
                 torque_limit: float = DEFAULT_TORQUE_LIMIT) -> None:
        self.control_dt = check.real("control_dt", control_dt, low=0.0, unit="s")
        self.deployment = Deployment.coerce(deployment)
        self.scenario = get_scenario(scenario)
        self.settings = dict(FAIR_SETTINGS if settings is None else settings)
        taken = sorted(set(self.settings) & {"Q", "Qd", "R", "terminal_weight", "control_dt",
                                             "torque_limit", "trajectory", "torque_rate_limit",
                                             "delay_compensation", "delay_periods"})
        if taken:
            raise ValueError(f"NMPCObjective settings must not hold {taken} (the objective sets "
                             f"them: the weights from X, the rest from its own arguments)")
        self.delay_compensation = delay_compensation
        self.Q = check.real("Q", Q, low=0.0, unit="1/rad^2")
        b = check.array("bounds", bounds, what="(3, 2) finite log10 weights, low < high")
        if b.shape != (len(WEIGHT_NAMES), 2) or np.any(b[:, 0] >= b[:, 1]):
            raise ValueError(f"bounds must be (3, 2) finite log10 weights, low < high (of "
                             f"{WEIGHT_NAMES}), got {bounds!r}")
        self._bounds = b
        self.torque_limit = check.torque_limit(torque_limit)
        self.policy(b.mean(axis=1))  # every setting checked once, before a tuner starts

    @property
    def bounds(self) -> np.ndarray:
        """(3, 2) the box of the log10 weights (`WEIGHT_NAMES`)."""
        return self._bounds.copy()

    @property
    def names(self) -> tuple[str, ...]:
        """The names of the log10 weights, in vector order (`WEIGHT_NAMES`)."""
        return WEIGHT_NAMES

    @property
    def scale(self) -> list[str]:
        """``"linear"`` in the log10 weights (a log scale of the weights themselves)."""
        return ["linear"] * len(WEIGHT_NAMES)

    def params(self, x) -> dict[str, Any]:
        """Map one row of log10 weights to the `NMPC` weights.

        Parameters
        ----------
        x : array_like
            The log10 weights (`WEIGHT_NAMES`), shape (3,).

        Returns
        -------
        dict
            ``Q``, ``Qd``, ``R`` (pairs, one per link) and ``terminal_weight``.
        """
        x = check.array("x", x, what=f"{len(WEIGHT_NAMES)} finite log10 weights")
        if x.shape != (len(WEIGHT_NAMES),):
            raise ValueError(f"x must be {len(WEIGHT_NAMES)} finite log10 weights "
                             f"{WEIGHT_NAMES}, got shape {x.shape}")
        qd, r, w = (float(10.0 ** v) for v in x)
        return {"Q": (self.Q, self.Q), "Qd": (qd, qd), "R": (r, r), "terminal_weight": w}

    def policy(self, x) -> NMPC:
        """Build the NMPC of one row (a fresh policy: no warm start carries over between rows).

        Parameters
        ----------
        x : array_like
            The log10 weights (`WEIGHT_NAMES`), shape (3,).

        Returns
        -------
        NMPC
            The policy under this objective's deployment, settings and scenario.
        """
        return NMPC.for_deployment(self.control_dt, self.deployment,
                                   delay_compensation=self.delay_compensation,
                                   torque_limit=self.torque_limit,
                                   trajectory=self.scenario.trajectory,
                                   **self.params(x), **self.settings)

    def evaluate(self, x) -> dict:
        """Run one episode of the NMPC of one row.

        Parameters
        ----------
        x : array_like
            The log10 weights (`WEIGHT_NAMES`), shape (3,).

        Returns
        -------
        dict
            `evaluate_nmpc`'s full result (solve times included).
        """
        return evaluate_nmpc(self.policy(x), self.scenario, deployment=self.deployment,
                             seed=self.deployment.noise_seed)

    def __call__(self, X) -> np.ndarray:
        """Return the COF of one episode per row of ``X`` (n, 3) of log10 weights."""
        X = np.asarray(X, dtype=np.float64)
        if X.ndim != 2 or X.shape[1] != len(WEIGHT_NAMES):
            raise ValueError(f"X must have shape (n, {len(WEIGHT_NAMES)}) (rows of log10 "
                             f"weights {WEIGHT_NAMES}), got {X.shape}")
        return np.array([self.evaluate(x)["cof"] for x in X], dtype=np.float64)

    def describe(self) -> dict:
        """Describe the objective for a tuner's checkpoint.

        Returns
        -------
        dict
            The period, deployment, scenario, settings and fixed weights.
        """
        return {"objective": "nmpc-cof", "control_dt": self.control_dt,
                "deployment": self.deployment.to_dict(), "scenario": self.scenario.to_dict(),
                "settings": self.settings, "delay_compensation": self.delay_compensation,
                "Q": self.Q, "names": list(WEIGHT_NAMES), "torque_limit": self.torque_limit}

    def __repr__(self) -> str:
        """Name the period, scenario and settings."""
        return (f"NMPCObjective(control_dt={self.control_dt}, scenario={self.scenario.name!r}, "
                f"settings={self.settings})")
