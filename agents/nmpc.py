"""Nonlinear model predictive control (NMPC): an optimisation-based baseline for the arm.

At every control sample ``t`` (period ``control_dt``) the policy measures the state
``x = (theta1, theta2, dtheta1, dtheta2)`` from the observation and solves

    min   sum_{k=0}^{N-1} [ e_k^T Q e_k + de_k^T Qd de_k + tau_k^T R tau_k ]
          + w_N [ e_N^T Q e_N + de_N^T Qd de_N ]
    s.t.  x_0 = x,   x_{k+1} = F(x_k, tau_k, m_o(t_k)),   |tau_{k,i}| <= torque_limit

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

Defaults and units
------------------
``horizon = 10`` intervals of ``prediction_dt = control_dt``; ``Q = (1e4, 1e4)`` [1/rad^2],
``Qd = (1, 1)`` [s^2/rad^2], ``R = (1e-4, 1e-4)`` [1/(N m)^2] (the cost is dimensionless);
terminal weight ``w_N = 10``; ``torque_limit = DEFAULT_TORQUE_LIMIT`` (20 N m, the env's action
bound; ``inf`` drops the bounds); the designer's model is ``DEFAULT_MODEL`` (Table 1, g22 = 0,
a constant 0.354365 kg payload: the designer does not know the payload). ``DesignerModel.exact
(scenario)`` is the oracle, a label for what the model knows, not a controller one can build.

The NLP
-------
Direct multiple shooting: the decision variables are the states at the N + 1 nodes and the N
torques; the shooting gaps are equality constraints, the torque limit box bounds on the torque
variables. It is built once, symbolically, in `NMPC`'s constructor (CasADi ``SX``); its
numeric parameters are the measured state (4), the reference positions and rates at the N + 1
nodes (4 (N + 1)) and the payload of each interval (N) [kg].

Why CasADi: its wheels ship IPOPT (with MUMPS) and exact derivatives by algorithmic
differentiation, so an interior-point NMPC needs no compiler and no licence. ``solver="ipopt"``
(default) is that interior-point method; ``solver="sqpmethod"`` is CasADi's own SQP with its
``qrqp`` QP solver, an active-set alternative with no third-party code. Both are warm-started
from the previous solution shifted by one interval (the primal variables; the first node is the
new measurement), which is what makes a per-sample NMPC cheap.

Failed solves
-------------
A solve fails if the solver raises, reports failure (``stats()["success"]`` False, e.g.
``max_iter`` reached or an infeasible restoration), or returns a non-finite torque. The policy
then applies the previous torque of that row (zeros at the start of an episode) and counts the
failure in ``stats["failures"]`` (``stats["statuses"]`` counts the solver's return statuses of
the failures). It is never silent and never raises mid-episode.

Solve times
-----------
``stats["solve_times"]`` holds the wall time (``time.perf_counter``) of every solve [s]: the
parameters' evaluation (reference, payload) and the solver call, i.e. the time from the
observation to the torque. `NMPC.solve_time_summary` reports the median, the 99th
percentile and the maximum, the number of solves and failures, and ``real_time_feasible``:
whether the p99 is below ``control_dt``, the budget a real-time loop would have. The times are
of this Python process on this machine, not of an embedded target.

Timing
------
NMPC is a sampled controller only (``NMPC.timing = "sampled"``): it acts at the env's samples
and holds its torque in between. The ``continuous`` timing of `fohflc_gym.evaluate
.evaluate` (the controller inside the ODE, at every RK4 stage) has no samples to solve at and
is refused (`check_timing`). `evaluate_nmpc` runs one episode through
``TwoLinkArm-v0``.
"""

from __future__ import annotations

import time
from collections import Counter
from numbers import Integral
from typing import Any, ClassVar

import casadi as ca
import numpy as np

from agents.base import ClassicalPolicy
from fohflc_gym import validation as check
from fohflc_gym.control.model_based import DEFAULT_MODEL, EXACT, DesignerModel
from fohflc_gym.deployment import Deployment
from fohflc_gym.engine import OBS_SLICES, OBS_T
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
from fohflc_gym.scenarios import Scenario, get_scenario
from fohflc_gym.trajectory import Trajectory
from fohflc_gym.validation import DEFAULT_TORQUE_LIMIT

__all__ = ["NMPC", "SOLVERS", "check_timing", "dynamics", "evaluate_nmpc"]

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
    """``"sampled"``, the one timing NMPC runs in; ValueError for anything else."""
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

    Raises
    ------
    ValueError
        A setting outside the ranges above, a negative weight, ``Q`` and ``Qd`` all zero
        (the cost would not depend on the tracking error) or ``terminal_weight`` 0 with
        ``horizon`` 1 (likewise).

    Attributes
    ----------
    stats : dict
        ``solves`` (int), ``failures`` (int), ``solve_times`` (list of wall seconds per solve)
        and ``statuses`` (solver return status -> count, of the failed solves).
    """

    timing: ClassVar[str] = "sampled"

    def __init__(self, control_dt: float, horizon: int = 10, prediction_dt: float | None = None,
                 Q=(1e4, 1e4), Qd=(1.0, 1.0), R=(1e-4, 1e-4), terminal_weight: float = 10.0,
                 torque_limit: float = DEFAULT_TORQUE_LIMIT,
                 model: DesignerModel = DEFAULT_MODEL, trajectory: Trajectory = DEFAULT_TRAJECTORY,
                 solver: str = "ipopt", max_iter: int = 50, integrator_steps: int = 1) -> None:
        self.control_dt = check.real("control_dt", control_dt, low=0.0, unit="s")
        self.horizon = _count("horizon", horizon)
        self.prediction_dt = (self.control_dt if prediction_dt is None else
                              check.real("prediction_dt", prediction_dt, low=0.0, unit="s"))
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
        self._offsets = self.prediction_dt * np.arange(self.horizon + 1)
        self._build()
        self.reset_stats()
        self.reset()

    # -- the NLP (built once) -------------------------------------------------------------------

    def _build(self) -> None:
        n, ns, nu = self.horizon, N_STATES, N_TORQUES
        f = dynamics(self.model)
        h = self.prediction_dt / self.integrator_steps
        x = ca.SX.sym("x", ns)
        u = ca.SX.sym("u", nu)
        mo = ca.SX.sym("mo")
        xe = x
        for _ in range(self.integrator_steps):
            k1 = f(xe, u, mo)
            k2 = f(xe + 0.5 * h * k1, u, mo)
            k3 = f(xe + 0.5 * h * k2, u, mo)
            k4 = f(xe + h * k3, u, mo)
            xe = xe + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        step = ca.Function("rk4", [x, u, mo], [xe])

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
            gaps.append(X[:, k + 1] - step(X[:, k], U[:, k], pay[k]))
        cost += self.terminal_weight * error_cost(n)
        w = ca.vertcat(ca.vec(X), ca.vec(U))
        nlp = {"x": w, "f": cost, "g": ca.vertcat(*gaps),
               "p": ca.vertcat(x0, ca.vec(ref), pay)}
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
        self._zeros_g = np.zeros(ns * (n + 1))

    # -- state ----------------------------------------------------------------------------------

    def reset(self) -> None:
        """Forget the warm starts and the previous torques of every row (not the stats)."""
        self._warm: list[np.ndarray | None] = []
        # No rows yet: the first predict sizes them (one per observation row).
        self._prev: np.ndarray = np.zeros((0, N_TORQUES))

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

    # -- the law --------------------------------------------------------------------------------

    def _act(self, obs: np.ndarray) -> np.ndarray:
        n_rows = obs.shape[0]
        if self._prev.shape[0] != n_rows:
            self._warm = [None] * n_rows
            self._prev = np.zeros((n_rows, N_TORQUES))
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
        q_ref, dq_ref, _ = self.trajectory(t + self._offsets)
        # A preview of another reference than the env's would be optimised silently and
        # track the wrong path: refuse it at the first node, where both are known.
        if np.any(np.abs(q_ref[0] - row[OBS_SLICES["q_ref"]]) > 1e-9):
            raise ValueError(f"the observation's reference {row[OBS_SLICES['q_ref']]} at "
                             f"t = {t:g} s differs from NMPC.trajectory's {q_ref[0]}: build NMPC "
                             f"with trajectory=<the scenario's trajectory>")
        pay = np.array([payload_at(tk, self._pay_tab) for tk in t + self._offsets[:n]])
        ref = np.concatenate([q_ref, dq_ref], axis=1).reshape(-1)  # column-major (4, N+1)
        p = np.concatenate([x0, ref, pay])
        w0 = self._guess(i, x0)
        status, w = "", None
        try:
            sol = self._solver(x0=w0, p=p, lbx=self._lbw, ubx=self._ubw, lbg=self._zeros_g,
                               ubg=self._zeros_g)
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
        self.stats["solves"] += 1
        self.stats["solve_times"].append(time.perf_counter() - start)
        return act

    def _guess(self, i: int, x0: np.ndarray) -> np.ndarray:
        n, ns, nu = self.horizon, N_STATES, N_TORQUES
        w = self._warm[i]
        if w is None:
            # No solution yet: hold the measured state and the previous torque.
            return np.concatenate([np.tile(x0, n + 1), np.tile(self._prev[i], n)])
        xs = w[:self._n_x].reshape(n + 1, ns)
        us = w[self._n_x:].reshape(n, nu)
        xs = np.vstack([xs[1:], xs[-1:]])
        xs[0] = x0
        us = np.vstack([us[1:], us[-1:]])
        return np.concatenate([xs.reshape(-1), us.reshape(-1)])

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
        return (f"NMPC(control_dt={self.control_dt}, horizon={self.horizon}, "
                f"prediction_dt={self.prediction_dt}, Q={tuple(self.Q)}, Qd={tuple(self.Qd)}, "
                f"R={tuple(self.R)}, terminal_weight={self.terminal_weight}, "
                f"torque_limit={self.torque_limit}, model={self.model.label()}, "
                f"solver={self.solver!r}, max_iter={self.max_iter}, "
                f"integrator_steps={self.integrator_steps})")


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
