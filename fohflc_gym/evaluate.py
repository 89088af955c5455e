"""Closed-loop evaluation of classical controllers: one at a time or whole populations.

``evaluate(controller, scenario)`` and ``evaluate_batch(kind, X, scenario)`` run the same compiled
loop (:func:`fohflc_gym.simulator.run_batch`, parallel over candidates). Two timings (SPEC.md):

``continuous`` (default)
    The closed loop is one ODE — plant, operator sections, integrators — integrated by RK4 at
    ``sim_dt`` with the controller evaluated at every RK4 stage.
``sampled``
    Zero-order hold at ``control_dt``; operators discretised by Tustin. Identical, operation for
    operation, to stepping ``TwoLinkArm-v0`` with the policy at the same ``control_dt``.

A diverging candidate is a result: ``diverged`` is set, ``t_end`` says when, and ``cof`` is the
finite :func:`~fohflc_gym.metrics.divergence_penalty`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from fohflc_gym.controllers import TIMINGS, Packed, pack, stack
from fohflc_gym.metrics import divergence_penalty
from fohflc_gym.params import DEFAULT_OPTIONS, OperatorOptions, get_layout
from fohflc_gym.scenarios import Scenario, get_scenario
from fohflc_gym.simulator import (
    CONTINUOUS,
    DEFAULT_MAX_ANGLE,
    DEFAULT_MAX_RATE,
    SAMPLED,
    run_batch,
)


@dataclass
class BatchResult:
    """Per-candidate results, arrays of length n.

    :param iae: (n, 2) IAE per link [rad s] (up to divergence for a diverged candidate)
    :param cof: (n,) weighted COF (eq. 13), or the divergence penalty
    :param diverged: (n,) bool
    :param t_end: (n,) time the run ended [s] (the duration unless diverged)
    :param peak_torque: (n, 2) peak absolute controller torque per link [N m]
    :param t: (T,) sample times of the series, if requested
    :param e: (n, T, 2) tracking errors [rad], if requested
    :param tau: (n, T, 2) controller torques [N m], if requested
    :param config: what produced it
    """

    iae: np.ndarray
    cof: np.ndarray
    diverged: np.ndarray
    t_end: np.ndarray
    peak_torque: np.ndarray
    t: np.ndarray | None = None
    e: np.ndarray | None = None
    tau: np.ndarray | None = None
    config: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.cof)

    def __getitem__(self, i: int) -> EvalResult:
        return EvalResult(
            iae=self.iae[i], cof=float(self.cof[i]), diverged=bool(self.diverged[i]),
            t_end=float(self.t_end[i]), peak_torque=self.peak_torque[i], t=self.t,
            e=None if self.e is None else self.e[i],
            tau=None if self.tau is None else self.tau[i], config=self.config)


@dataclass
class EvalResult:
    """Results of one run (fields as in :class:`BatchResult`, without the candidate axis)."""

    iae: np.ndarray
    cof: float
    diverged: bool
    t_end: float
    peak_torque: np.ndarray
    t: np.ndarray | None = None
    e: np.ndarray | None = None
    tau: np.ndarray | None = None
    config: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"iae": [float(v) for v in self.iae], "cof": self.cof, "diverged": self.diverged,
                "t_end": self.t_end, "peak_torque": [float(v) for v in self.peak_torque]}


def _timing(timing: str, control_dt, sc: Scenario) -> tuple[int, float, int]:
    if timing not in TIMINGS:
        raise ValueError(f"timing must be one of {TIMINGS}, got {timing!r}")
    if timing == "continuous":
        return CONTINUOUS, sc.sim_dt, 1
    cdt = sc.sim_dt if control_dt is None else float(control_dt)
    ratio = cdt / sc.sim_dt
    n_sub = int(round(ratio))
    if not np.isfinite(cdt) or n_sub < 1 or abs(ratio - n_sub) > 1e-9 * max(ratio, 1.0):
        raise ValueError(f"control_dt ({control_dt}) must be a whole multiple (>= 1) of sim_dt "
                         f"({sc.sim_dt} s)")
    return SAMPLED, cdt, n_sub


def run_packed(packed: list[Packed], scenario="nominal", timing: str = "continuous",
               control_dt: float | None = None, sim_dt: float | None = None,
               torque_limit: float = np.inf, weights=(1.0, 1.0), x0=None,
               return_series: bool = False, series_dt: float | None = None,
               max_angle: float = DEFAULT_MAX_ANGLE, max_rate: float = DEFAULT_MAX_RATE,
               config: dict | None = None) -> BatchResult:
    """Run already packed controllers of one kind (the engine under both public functions)."""
    sc = get_scenario(scenario)
    if sim_dt is not None:
        if not (np.isfinite(sim_dt) and sim_dt > 0):
            raise ValueError(f"sim_dt must be > 0 s, got {sim_dt!r}")
        sc = sc.replace(sim_dt=float(sim_dt))
    code, cdt, n_sub = _timing(timing, control_dt, sc)
    if not torque_limit > 0:
        raise ValueError(f"torque_limit must be > 0 N m (or inf), got {torque_limit!r}")
    kind, P, SEC, SOS = stack(packed)
    n = len(packed)
    n_states = np.array([pk.n_states for pk in packed], dtype=np.int64)
    n_sos = np.array([pk.n_sos for pk in packed], dtype=np.int64)
    x0 = np.zeros(4) if x0 is None else np.asarray(x0, dtype=np.float64)
    if x0.shape != (4,) or not np.all(np.isfinite(x0)):
        raise ValueError(f"x0 must be 4 finite numbers (theta1, theta2, dtheta1, dtheta2), "
                         f"got {x0!r}")
    stride = n_sub
    if series_dt is not None:
        stride = int(round(series_dt / sc.sim_dt))
        if stride < 1 or stride % n_sub:
            raise ValueError(f"series_dt must be a whole multiple of the control step "
                             f"({cdt} s), got {series_dt!r}")
    n_t = sc.n_steps // stride + 1 if return_series else 0
    series_e = np.full((n, n_t, 2), np.nan)
    series_tau = np.full((n, n_t, 2), np.nan)
    out = np.zeros((n, 6))
    plant_p = sc.plant_params().as_array()
    run_batch(kind, P, SEC, SOS, packed[0].ctrl[3], packed[0].ctrl[4], n_states, n_sos, code,
              x0, sc.n_steps, n_sub, sc.sim_dt, plant_p, sc.payload.as_array(),
              sc.disturbance.as_array(), sc.trajectory.as_array(), float(max_angle),
              float(max_rate), float(torque_limit), series_e, series_tau, stride, out)
    w = np.asarray(weights, dtype=np.float64)
    iae = out[:, 0:2].copy()
    diverged = out[:, 4] > 0
    cof = iae @ w
    cof[diverged] = divergence_penalty(out[diverged, 5], sc.duration)
    cfg = dict(config or {})
    cfg.update({"scenario": sc.name, "timing": timing, "sim_dt": sc.sim_dt,
                "control_dt": cdt if code == SAMPLED else None,
                "torque_limit": float(torque_limit), "weights": w.tolist()})
    return BatchResult(
        iae=iae, cof=cof, diverged=diverged, t_end=out[:, 5].copy(),
        peak_torque=out[:, 2:4].copy(),
        t=np.arange(n_t) * stride * sc.sim_dt if return_series else None,
        e=series_e if return_series else None, tau=series_tau if return_series else None,
        config=cfg)


def evaluate_batch(kind: str, X, scenario="nominal", timing: str = "continuous",
                   control_dt: float | None = None, options: OperatorOptions = DEFAULT_OPTIONS,
                   **kwargs) -> BatchResult:
    """Evaluate a population of parameter vectors of one controller kind.

    Parameters
    ----------
    kind : {"fohflc", "iohflc", "pid"}
        Controller type; fixes the vector layout (``fohflc_gym.params.LAYOUTS``).
    X : array_like, shape (n, d)
        Parameter vectors (d = 18, 14, 6).
    scenario : str or Scenario
        One of the 16 names or a :class:`~fohflc_gym.scenarios.Scenario`.
    timing : {"continuous", "sampled"}
    control_dt : float, optional
        Sample period for ``sampled`` timing [s] (default: ``sim_dt``).
    options : OperatorOptions
        Oustaloup band and order, integral realisation, coupling.
    **kwargs
        ``sim_dt``, ``torque_limit``, ``weights``, ``x0``, ``return_series``, ``series_dt``,
        ``max_angle``, ``max_rate`` (see :func:`run_packed`).

    Returns
    -------
    BatchResult
    """
    layout = get_layout(kind)
    X = layout.check(X, "X")
    if X.ndim == 1:
        X = X[None, :]
    if X.shape[0] < 1:
        raise ValueError("X must hold at least one parameter vector")
    sc = get_scenario(scenario)
    if kwargs.get("sim_dt") is not None:
        sc = sc.replace(sim_dt=float(kwargs.pop("sim_dt")))
    _, cdt, _ = _timing(timing, control_dt, sc)
    packed = [pack(layout.to_params(x), options, cdt, kwargs.get("torque_limit", np.inf),
                   sampled=timing == "sampled") for x in X]
    return run_packed(packed, sc, timing, control_dt,
                      config={"kind": kind, "options": options.to_dict()}, **kwargs)


def evaluate(controller, scenario="nominal", timing: str = "continuous",
             control_dt: float | None = None, **kwargs) -> EvalResult:
    """Evaluate one classical controller (an ``agents`` policy: FOHFLC, IOHFLC or PID).

    Takes the same keywords as :func:`evaluate_batch`; the controller's own operator options
    and torque limit are used.
    """
    for attr in ("kind", "params", "options"):
        if not hasattr(controller, attr):
            raise ValueError("controller must be an agents.FOHFLC, IOHFLC or PID policy "
                             f"(with .kind, .params, .options), got {type(controller).__name__}")
    X = get_layout(controller.kind).to_vector(controller.params)[None, :]
    kwargs.setdefault("torque_limit", getattr(controller, "torque_limit", np.inf))
    return evaluate_batch(controller.kind, X, scenario, timing, control_dt,
                          controller.options, **kwargs)[0]
