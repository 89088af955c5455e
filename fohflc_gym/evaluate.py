"""Closed-loop evaluation of classical controllers: one at a time or whole populations.

``evaluate(controller, scenario)`` and ``evaluate_batch(kind, X, scenario)`` run the same compiled
loop (`fohflc_gym.engine.run_batch`, parallel over candidates). Two timings (docs/design.md):

``continuous`` (default)
    The closed loop is one ODE — plant, operator sections, integrators — integrated by RK4 at
    ``sim_dt`` with the controller evaluated at every RK4 stage.
``sampled``
    Zero-order hold at ``control_dt``; operators discretised by Tustin. Identical, operation for
    operation, to stepping ``TwoLinkArm-v0`` with the policy at the same ``control_dt``, with
    the same deployment conditions (``deployment=``: slew limit, encoder, sensor noise, delay;
    `fohflc_gym.deployment`).

Controller outputs are clipped to +-``torque_limit``, by default
`fohflc_gym.validation.DEFAULT_TORQUE_LIMIT` (20 N m), the env's action bound, so a
policy scores the same here as stepped through ``TwoLinkArm-v0``; pass ``torque_limit=np.inf``
for the unlimited actuator of the paper's world. ``limit_reached`` says whether a run hit it.

Every argument is checked (`fohflc_gym.validation`) before any work starts.

A diverging candidate is a result: ``diverged`` is set, ``t_end`` says when, and ``cof`` is the
finite `fohflc_gym.metrics.divergence_penalty`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, cast

import numba
import numpy as np

from fohflc_gym import backend as lanes
from fohflc_gym import validation as check
from fohflc_gym.control import ControllerKind, get_kind
from fohflc_gym.control.kernels import Packed, stack
from fohflc_gym.control.options import DEFAULT_OPTIONS, OperatorOptions
from fohflc_gym.deployment import Deployment
from fohflc_gym.engine import (
    CONTINUOUS,
    DEFAULT_MAX_ANGLE,
    DEFAULT_MAX_RATE,
    N_PLANT_STATES,
    OUT_FIELDS,
    SAMPLED,
    run_batch,
)
from fohflc_gym.metrics import DIVERGENCE_PENALTY, divergence_penalty
from fohflc_gym.policy import Policy
from fohflc_gym.scenarios import Scenario, get_scenario
from fohflc_gym.validation import DEFAULT_TORQUE_LIMIT

#: ``limit_reached`` is set when a peak torque is within this relative distance of the limit.
LIMIT_RTOL = 1e-12


@dataclass
class BatchResult:
    """Per-candidate results, arrays of length n.

    Parameters
    ----------
    iae
        (n, 2) IAE per link [rad s] (up to divergence for a diverged candidate)
    cof
        (n,) weighted COF (eq. 13), or the divergence penalty
    diverged
        (n,) bool
    t_end
        (n,) time the run ended [s] (the duration unless diverged)
    peak_torque
        (n, 2) peak absolute controller torque per link [N m]
    limit_reached
        (n,) bool, a link's peak torque reached the torque limit
        (``peak >= limit * (1 - 1e-12)``, so the clip was active); never with ``inf``
    stopped_early
        (n,) bool, the run was stopped because its partial COF exceeded its
        ``stop_above`` bound; its ``cof`` is then only a lower bound of the full run's (and
        ``iae``, ``peak_torque``, ``t_end`` are those of the partial run)
    effort
        (n,) control effort ``int (tau1^2 + tau2^2) dt`` [N^2 m^2 s] of the applied
        torque (rectangle rule: per RK4 step in continuous timing, per held sample in sampled)
    torque_variation
        (n,) total variation ``sum |tau_k - tau_{k-1}|`` over both links
        [N m], from 0 at the start: large when the torque chatters
    t
        (T,) sample times of the series, if requested
    e
        (n, T, 2) tracking errors [rad], if requested
    tau
        (n, T, 2) controller torques [N m], if requested
    config
        what produced it (scenario, timing, sim_dt, control_dt, torque_limit,
        weights, ...)
    """

    iae: np.ndarray
    cof: np.ndarray
    diverged: np.ndarray
    t_end: np.ndarray
    peak_torque: np.ndarray
    limit_reached: np.ndarray
    t: np.ndarray | None = None
    e: np.ndarray | None = None
    tau: np.ndarray | None = None
    config: dict = field(default_factory=dict)
    # None means all False / NaN: __post_init__ always replaces it with an array, so these
    # fields are typed as what they hold after construction
    stopped_early: np.ndarray = cast(np.ndarray, None)
    effort: np.ndarray = cast(np.ndarray, None)
    torque_variation: np.ndarray = cast(np.ndarray, None)

    def __post_init__(self) -> None:
        if self.stopped_early is None:
            self.stopped_early = np.zeros(len(self.cof), dtype=bool)
        for name in ("effort", "torque_variation"):
            if getattr(self, name) is None:
                setattr(self, name, np.full(len(self.cof), np.nan))

    def __len__(self) -> int:
        return len(self.cof)

    def __getitem__(self, i: int) -> EvalResult:
        return EvalResult(
            iae=self.iae[i], cof=float(self.cof[i]), diverged=bool(self.diverged[i]),
            t_end=float(self.t_end[i]), peak_torque=self.peak_torque[i],
            limit_reached=bool(self.limit_reached[i]), t=self.t,
            e=None if self.e is None else self.e[i],
            tau=None if self.tau is None else self.tau[i], config=self.config,
            effort=float(self.effort[i]), torque_variation=float(self.torque_variation[i]))


@dataclass
class EvalResult:
    """Results of one run (fields as in `BatchResult`, without the candidate axis)."""

    iae: np.ndarray
    cof: float
    diverged: bool
    t_end: float
    peak_torque: np.ndarray
    limit_reached: bool = False
    t: np.ndarray | None = None
    e: np.ndarray | None = None
    tau: np.ndarray | None = None
    config: dict = field(default_factory=dict)
    effort: float = float("nan")
    torque_variation: float = float("nan")
    #: the env episode itself (`fohflc_gym.episode.Episode`), for a ``predict`` policy run
    #: with ``return_series``; None for a compiled kind
    episode: Any = None

    def to_dict(self) -> dict:
        """The scalar results as a JSON-ready dict (no series, no config)."""
        return {"iae": [float(v) for v in self.iae], "cof": self.cof, "diverged": self.diverged,
                "t_end": self.t_end, "peak_torque": [float(v) for v in self.peak_torque],
                "limit_reached": self.limit_reached, "effort": self.effort,
                "torque_variation": self.torque_variation}

    def row(self, scenario: str) -> dict:
        """The one result row of an episode, as every table and study records it.

        Parameters
        ----------
        scenario : str
            the scenario's name (the row's first column)

        Returns
        -------
        dict
            the fields of `ROW_FIELDS`: ``scenario``, ``iae1``, ``iae2`` [rad s], ``cof``,
            ``peak_torque1``, ``peak_torque2`` [N m], ``effort`` [N^2 m^2 s],
            ``torque_variation`` [N m] and ``diverged``, as Python floats and a bool
        """
        return result_row(scenario, self.iae, self.cof, self.peak_torque, self.effort,
                          self.torque_variation, self.diverged)


#: The columns of a result row (`result_row`, `EvalResult.row`), in order.
ROW_FIELDS = ("scenario", "iae1", "iae2", "cof", "peak_torque1", "peak_torque2", "effort",
              "torque_variation", "diverged")


def result_row(scenario: str, iae, cof: float, peak_torque, effort: float = float("nan"),
               torque_variation: float = float("nan"), diverged: bool = False) -> dict:
    """The one result row of an episode (`ROW_FIELDS`), whoever ran it.

    Parameters
    ----------
    scenario : str
        the scenario's name
    iae : (2,) array_like
        IAE per link [rad s]
    cof : float
        the COF (eq. 13) or the divergence penalty
    peak_torque : (2,) array_like
        peak absolute torque per link [N m]
    effort : float
        ``int (tau1^2 + tau2^2) dt`` [N^2 m^2 s] (NaN: not measured)
    torque_variation : float
        total variation of the torque over both links [N m] (NaN: not measured)
    diverged : bool
        the run diverged

    Returns
    -------
    dict
        the fields of `ROW_FIELDS`, as Python floats and a bool
    """
    return {"scenario": scenario, "iae1": float(iae[0]), "iae2": float(iae[1]),
            "cof": float(cof), "peak_torque1": float(peak_torque[0]),
            "peak_torque2": float(peak_torque[1]), "effort": float(effort),
            "torque_variation": float(torque_variation), "diverged": bool(diverged)}


@dataclass(frozen=True)
class _Conditions:
    """Checked run settings (what `_conditions` returns)."""

    sc: Scenario
    timing: str
    code: int
    control_dt: float
    n_sub: int
    torque_limit: float
    weights: tuple[float, float]
    x0: np.ndarray
    return_series: bool
    stride: int
    max_angle: float
    max_rate: float
    deployment: Deployment
    dep: np.ndarray


def _conditions(scenario, timing, control_dt, sim_dt, torque_limit, weights, x0, return_series,
                series_dt, max_angle, max_rate, deployment=None) -> _Conditions:
    """Check every run setting, before any work starts."""
    sc = get_scenario(scenario)
    timing = check.timing(timing)
    check.control_dt_for_timing(timing, control_dt)  # would be ignored: an error, not a warning
    if sim_dt is not None:
        sc = sc.replace(sim_dt=check.sim_dt(sim_dt, sc.duration))
    if timing == "continuous":
        code, cdt, n_sub = CONTINUOUS, sc.sim_dt, 1
    else:
        code = SAMPLED
        cdt, n_sub = check.control_dt(sc.sim_dt if control_dt is None else control_dt,
                                      sc.sim_dt)
    x0 = (np.zeros(N_PLANT_STATES) if x0 is None else
          check.array("x0", x0, shape=(N_PLANT_STATES,),
                      what="4 finite numbers (theta1, theta2, dtheta1, dtheta2)"))
    if not isinstance(return_series, (bool, np.bool_)):
        raise ValueError(f"return_series must be True or False, got {return_series!r}")
    stride = n_sub
    if series_dt is not None:
        stride = n_sub * check.multiple_of("series_dt", series_dt, cdt, "the control step")
    dep = Deployment.coerce(deployment)
    if code == CONTINUOUS and not dep.ideal:
        raise ValueError("deployment conditions (torque_rate_limit, encoder_resolution, "
                         "sensor_noise, delay) need timing='sampled' with a control_dt: in "
                         "continuous timing the controller has no samples to apply them to")
    if code == SAMPLED:
        dep.check_period(cdt)
        check.delay_within_episode(dep.delay_samples(cdt), -(-sc.n_steps // n_sub), cdt)
    return _Conditions(
        sc, timing, code, cdt, n_sub, check.torque_limit(torque_limit), check.weights(weights),
        x0, bool(return_series), stride,
        check.real("max_angle", max_angle, low=0.0, unit="rad"),
        check.real("max_rate", max_rate, low=0.0, unit="rad/s"), dep,
        dep.as_array(cdt, sc.sim_dt))


def check_conditions(scenario="nominal", timing: str = "continuous",
                     control_dt: float | None = None, *, sim_dt: float | None = None,
                     torque_limit: float = DEFAULT_TORQUE_LIMIT, weights=(1.0, 1.0),
                     deployment=None) -> None:
    """Check the settings of a run as `evaluate_batch` would, without running anything.

    The one set of rules for a run (timing, a control period of whole RK4 steps, the torque
    limit, the weights, deployment conditions that need samples, a delay of whole periods
    shorter than the episode, a profile made at the run's period), for callers that set up
    runs ahead of time (`fohflc_gym.objective.ControllerObjective`).

    Parameters
    ----------
    scenario, timing, control_dt, sim_dt, torque_limit, weights, deployment
        As in `evaluate_batch`.

    Raises
    ------
    ValueError
        The first setting that is out of range, named.
    """
    _conditions(scenario, timing, control_dt, sim_dt, torque_limit, weights, None, False, None,
                DEFAULT_MAX_ANGLE, DEFAULT_MAX_RATE, deployment)


def _stop_bounds(stop_above, n: int) -> np.ndarray:
    """The engine's per-candidate bounds: ``inf`` (never stop) unless a bound is useful.

    A bound at or above the divergence penalty is dropped (``inf``): a run that diverges later
    scores the penalty, which could then be below a partial COF, so stopping would not be exact.
    Below it, a stopped run's full COF is > the bound either way (it grows with time; a later
    divergence scores >= the penalty).
    """
    if stop_above is None:
        return np.full(n, np.inf)
    b = np.array(stop_above, dtype=np.float64, copy=True).reshape(-1)
    if b.shape != (n,) or np.isnan(b).any():
        raise ValueError(f"stop_above must be {n} numbers (one per candidate, no NaN; inf for "
                         f"no bound), got shape {np.shape(stop_above)}")
    b[~(b < DIVERGENCE_PENALTY)] = np.inf
    return b


def _run(packed: list[Packed], c: _Conditions, config: dict | None,
         stop_above=None, backend: str | None = None) -> BatchResult:
    sc = c.sc
    kind, P, SEC, SOS = stack(packed)
    n = len(packed)
    n_states = np.array([pk.n_states for pk in packed], dtype=np.int64)
    n_sos = np.array([pk.n_sos for pk in packed], dtype=np.int64)
    n_t = sc.n_steps // c.stride + 1 if c.return_series else 0
    series_e = np.full((n, n_t, 2), np.nan)
    series_tau = np.full((n, n_t, 2), np.nan)
    out = np.zeros((n, len(OUT_FIELDS)))
    bound = _stop_bounds(stop_above, n)
    plant_p = sc.plant_params().as_array()
    w1, w2 = c.weights
    n_samples = -(-sc.n_steps // c.n_sub)
    noise = c.deployment.noise_table(n_samples) if c.code == SAMPLED else np.zeros((0, 4))
    # One candidate per chunk: runs differ in length (divergence, early stopping), and with
    # numba's default equal split a thread left with the long ones holds up the batch.
    ran, why = lanes.resolve(backend), None
    if ran == "c":
        why = lanes.coverage(kind, c.code, SOS, c.dep)
        if why is None and not lanes.run_batch_lanes(
                kind, P, SEC, SOS, packed[0].ctrl[3], packed[0].ctrl[4], n_states, n_sos,
                c.code, c.x0, sc.n_steps, c.n_sub, sc.sim_dt, plant_p, sc.payload.as_array(),
                sc.disturbance.as_array(), sc.trajectory.as_array(), c.max_angle, c.max_rate,
                c.torque_limit, c.dep, noise, series_e, series_tau, c.stride, w1, w2, bound,
                out):
            why = "lane backend unavailable"
        ran = "numba" if why else "c"
    if ran == "numba":
        with numba.parallel_chunksize(1):
            run_batch(kind, P, SEC, SOS, packed[0].ctrl[3], packed[0].ctrl[4], n_states, n_sos,
                      c.code, c.x0, sc.n_steps, c.n_sub, sc.sim_dt, plant_p,
                      sc.payload.as_array(), sc.disturbance.as_array(),
                      sc.trajectory.as_array(), c.max_angle, c.max_rate, c.torque_limit, c.dep,
                      noise, series_e, series_tau, c.stride, w1, w2, bound, out)
    iae = out[:, 0:2].copy()
    diverged = out[:, 4] > 0
    # Elementwise, not ``iae @ w``: BLAS kernels differ across CPUs, and these numbers are to
    # be bit-identical on every x86-64 machine.
    cof = iae[:, 0] * w1 + iae[:, 1] * w2
    cof[diverged] = divergence_penalty(out[diverged, 5], sc.duration)
    stopped = out[:, 6] > 0
    # A stopped run's partial COF (> its bound, < the penalty): a lower bound of the full one.
    cof[stopped] = np.minimum(cof[stopped], DIVERGENCE_PENALTY)
    peak = out[:, 2:4].copy()
    limit_reached = np.any(peak >= c.torque_limit * (1.0 - LIMIT_RTOL), axis=1)
    cfg = dict(config or {})
    cfg.update({"scenario": sc.name, "timing": c.timing, "sim_dt": sc.sim_dt,
                "control_dt": c.control_dt if c.code == SAMPLED else None,
                "torque_limit": c.torque_limit, "weights": [w1, w2]})
    if not c.deployment.ideal:
        cfg["deployment"] = c.deployment.to_dict()
    cfg["backend"] = ran if why is None else f"numba ({why})"
    return BatchResult(
        iae=iae, cof=cof, diverged=diverged, t_end=out[:, 5].copy(), peak_torque=peak,
        limit_reached=limit_reached,
        t=np.arange(n_t) * c.stride * sc.sim_dt if c.return_series else None,
        e=series_e if c.return_series else None, tau=series_tau if c.return_series else None,
        config=cfg, stopped_early=stopped, effort=out[:, 7].copy(),
        torque_variation=out[:, 8].copy())


def run_packed(packed: list[Packed], scenario="nominal", timing: str = "continuous",
               control_dt: float | None = None, sim_dt: float | None = None,
               torque_limit: float = DEFAULT_TORQUE_LIMIT, weights=(1.0, 1.0), x0=None,
               return_series: bool = False, series_dt: float | None = None,
               max_angle: float = DEFAULT_MAX_ANGLE, max_rate: float = DEFAULT_MAX_RATE,
               config: dict | None = None, stop_above=None, deployment=None,
               backend: str | None = None) -> BatchResult:
    """Run already packed controllers of one kind (the engine under both public functions).

    Parameters
    ----------
    packed : list of Packed
        Controllers of one kind from `fohflc_gym.control.base.ControllerKind.pack`,
        packed for this timing and ``control_dt``. The packed output clip is the controller's
        own; in ``sampled`` timing the loop also clips to ``torque_limit``.
    scenario, timing, control_dt
        As in `evaluate_batch`.
    sim_dt : float, optional
        RK4 step [s] (default: the scenario's); must divide the duration into whole steps.
    torque_limit : float
        Clip of the controller output [N m], default ``DEFAULT_TORQUE_LIMIT`` (20 N m);
        ``np.inf`` for none. Recorded in ``config``; sets ``limit_reached``.
    weights : (float, float)
        COF weights (eq. 13): finite, >= 0, not both 0.
    x0 : array_like, optional
        Initial plant state (theta1, theta2, dtheta1, dtheta2), default 0.
    return_series : bool
        Record ``t``, ``e`` and ``tau``.
    series_dt : float, optional
        Sample period of the series [s], a whole multiple of the control step (``sim_dt`` in
        ``continuous`` timing, ``control_dt`` in ``sampled``) to 1e-9 relative; default: the
        control step.
    max_angle, max_rate : float
        Finite bounds > 0 on |theta| [rad] and |dtheta| [rad/s]; beyond them a run diverged.
    config : dict, optional
        Extra entries for the result's ``config``.
    stop_above : array_like, shape (n,), optional
        Early stopping: candidate ``i`` stops once its partial COF is ``> stop_above[i]``
        (``inf``: never); ``stopped_early`` says which did, and their ``cof`` is the partial
        COF, a lower bound of the full run's. Bounds at or above the divergence penalty are
        ignored. A run that is not stopped is bit-identical to one without a bound.
    deployment : Deployment or dict, optional
        Sensor and actuator conditions of the sampled controller (slew limit, encoder, noise,
        delay; `fohflc_gym.deployment`), the same for every candidate; ``None``: ideal.
        Sampled timing only. The IAE and the series are of the true errors.
    backend : {"numba", "c", "simd", "auto"}, optional
        The engine that runs the batch (`fohflc_gym.backend`): the numba engine, or the lane
        backend where it covers the run (bit for bit the same numbers); default: the
        environment variable ``FOHFLC_BACKEND``, else ``"auto"``. ``config["backend"]`` says
        which ran.

    Returns
    -------
    BatchResult
    """
    lanes.resolve(backend)
    c = _conditions(scenario, timing, control_dt, sim_dt, torque_limit, weights, x0,
                    return_series, series_dt, max_angle, max_rate, deployment)
    if not isinstance(packed, (list, tuple)) or len(packed) < 1 or not all(
            isinstance(pk, Packed) for pk in packed):
        raise ValueError(f"packed must be a non-empty list of Packed controllers, got "
                         f"{type(packed).__name__}")
    return _run(list(packed), c, config, stop_above, backend)


def evaluate_batch(kind: str | ControllerKind, X, scenario="nominal", timing: str = "continuous",
                   control_dt: float | None = None, options: OperatorOptions = DEFAULT_OPTIONS,
                   *, sim_dt: float | None = None, torque_limit: float = DEFAULT_TORQUE_LIMIT,
                   weights=(1.0, 1.0), x0=None, return_series: bool = False,
                   series_dt: float | None = None, max_angle: float = DEFAULT_MAX_ANGLE,
                   max_rate: float = DEFAULT_MAX_RATE, stop_above=None,
                   deployment=None, template=None, backend: str | None = None) -> BatchResult:
    """Evaluate a population of parameter vectors of one controller kind.

    Parameters
    ----------
    kind : str or ControllerKind
        A registered controller kind (``"fohflc"``, ``"iohflc"``, ``"pid"``, ``"ctc"``,
        ``"pd-gravity"``, ...) or the kind itself; fixes the vector layout.
    X : array_like, shape (n, d)
        Parameter vectors (d = 18, 14, 6, 6, 4) of finite real numbers.
    scenario : str or Scenario
        One of the 16 names or a `fohflc_gym.scenarios.Scenario`.
    timing : {"continuous", "sampled"}
    control_dt : float, optional
        Sample period for ``sampled`` timing [s], a whole multiple of ``sim_dt`` (default:
        ``sim_dt``). Given with ``continuous`` timing, which has no control period and would
        ignore it, it raises ``ValueError`` (`fohflc_gym.validation.control_dt_for_timing`).
    options : OperatorOptions
        Oustaloup band and order, integral realisation, coupling.
    sim_dt, weights, x0, return_series, series_dt, max_angle, max_rate, stop_above
        See `run_packed`.
    deployment, backend
        See `run_packed`.
    torque_limit : float
        Clip of the controller output [N m]; default ``DEFAULT_TORQUE_LIMIT`` (20 N m, the
        env's action bound); ``np.inf`` for an unlimited actuator.
    template : parameters of ``kind``, optional
        Supplies the fields that are not in the vector (the designer's model of ``ctc`` and
        ``pd-gravity``; ``model="exact"`` is resolved per scenario, the oracle); default: the
        kind's ``default_params``.

    Returns
    -------
    BatchResult
    """
    lanes.resolve(backend)
    spec = get_kind(kind)
    layout = spec.layout
    X = layout.check(check.array("X", X, finite=False), "X")
    if X.ndim == 1:
        X = X[None, :]
    if X.shape[0] < 1:
        raise ValueError("X must hold at least one parameter vector")
    template = spec.default_params if template is None else template
    spec.check(template)
    params = [layout.to_params(x, template) for x in X]
    return _evaluate_params(spec, params, scenario, timing, control_dt, options, sim_dt,
                            torque_limit, weights, x0, return_series, series_dt, max_angle,
                            max_rate, stop_above, deployment, backend)


#: Keywords `evaluate` takes for a policy that is not a compiled kind.
POLICY_KEYWORDS = ("torque_limit", "deployment", "weights", "sim_dt", "return_series", "x0")


def _evaluate_policy(policy: Policy, scenario, timing, control_dt, kwargs) -> EvalResult:
    """One env episode of a ``predict`` policy, as an `EvalResult` (sampled timing)."""
    from fohflc_gym.envs.two_link_arm import TwoLinkArmEnv
    from fohflc_gym.episode import rollout

    if timing != "sampled":
        raise ValueError(f"{type(policy).__name__} has no compiled control law to run inside "
                         f"the ODE: evaluate it with timing='sampled' (got timing={timing!r})")
    unknown = set(kwargs) - set(POLICY_KEYWORDS)
    if unknown:
        raise ValueError(f"evaluate of a {type(policy).__name__} takes {list(POLICY_KEYWORDS)},"
                         f" got {sorted(unknown)}")
    cdt = _policy_period(policy, control_dt)
    if cdt is None:
        raise ValueError(f"control_dt is needed: {type(policy).__name__} records none")
    limit = kwargs.get("torque_limit", getattr(policy, "torque_limit", DEFAULT_TORQUE_LIMIT))
    c = _conditions(scenario, "sampled", cdt, kwargs.get("sim_dt"), limit,
                    kwargs.get("weights", (1.0, 1.0)), None, kwargs.get("return_series", False),
                    None, DEFAULT_MAX_ANGLE, DEFAULT_MAX_RATE, kwargs.get("deployment"))
    dep = c.deployment
    env = TwoLinkArmEnv(c.sc, control_dt=c.control_dt, torque_limit=c.torque_limit,
                        weights=c.weights, **dep.env_kwargs())
    # a start state off the reference goes in through the env's reset, as for the compiled laws
    x0 = kwargs.get("x0")
    options = None if x0 is None else {"state": [float(v) for v in np.ravel(x0)]}
    try:
        ep = rollout(policy, env, seed=dep.noise_seed, options=options)
    finally:
        env.close()
    tau = ep.tau[:-1]  # the last row repeats the last torque
    peak = np.abs(tau).max(axis=0)
    cfg = {"policy": type(policy).__name__, "scenario": c.sc.name, "timing": "sampled",
           "sim_dt": c.sc.sim_dt, "control_dt": c.control_dt, "torque_limit": c.torque_limit,
           "weights": list(c.weights)}
    if not dep.ideal:
        cfg["deployment"] = dep.to_dict()
    return EvalResult(
        iae=np.asarray(ep.info["iae"], dtype=np.float64), cof=float(ep.info["cof"]),
        diverged=ep.diverged, t_end=float(ep.t[-1]), peak_torque=peak,
        limit_reached=bool(np.any(peak >= c.torque_limit * (1.0 - LIMIT_RTOL))),
        t=ep.t if c.return_series else None, e=ep.e if c.return_series else None,
        tau=ep.tau if c.return_series else None, config=cfg,
        effort=float(ep.info["effort"]), torque_variation=float(ep.info["torque_variation"]),
        episode=ep if c.return_series else None)


def _policy_period(policy, control_dt: float | None) -> float | None:
    """The period a policy runs at: its own ``control_dt``; one given beside it must agree.

    A policy is designed (discretised, trained) for its own period, so running it at another
    would be a silent re-discretisation; ``None`` for a policy that records none and no
    ``control_dt`` given.
    """
    own = getattr(policy, "control_dt", None)
    if control_dt is None:
        return own
    cdt = check.real("control_dt", control_dt, low=0.0, unit="s")
    if own is not None and abs(cdt - own) > 1e-9 * own:
        raise ValueError(f"control_dt={cdt:g} s differs from the {type(policy).__name__}'s own "
                         f"control_dt={own:g} s: build the policy for that period (or leave "
                         "control_dt out to run it at its own)")
    return cdt


def _pack_all(spec, params: list, options: OperatorOptions, c: _Conditions) -> list[Packed]:
    return [spec.pack(p, options, c.control_dt, c.torque_limit, sampled=c.code == SAMPLED)
            for p in params]


def _evaluate_params(spec: ControllerKind, params, scenario, timing, control_dt, options,
                     sim_dt, torque_limit, weights, x0, return_series, series_dt, max_angle,
                     max_rate, stop_above, deployment, backend=None) -> BatchResult:
    """Check the run settings, resolve each parameter set for the scenario, pack and run."""
    if not isinstance(options, OperatorOptions):
        raise ValueError(f"options must be an OperatorOptions, got {type(options).__name__}")
    c = _conditions(scenario, timing, control_dt, sim_dt, torque_limit, weights, x0,
                    return_series, series_dt, max_angle, max_rate, deployment)
    if options.fo_discretization != "tustin-oustaloup" and c.code == CONTINUOUS:
        raise ValueError(f"fo_discretization={options.fo_discretization!r} is a sampled "
                         "realisation: use timing='sampled' with a control_dt (continuous "
                         "timing integrates the Oustaloup sections)")
    params = [spec.resolve(p, c.sc) for p in params]
    packed = _pack_all(spec, params, options, c)
    config = {"kind": spec.name, "options": options.to_dict()}
    model = getattr(params[0], "model", None)
    if model is not None and hasattr(model, "label"):
        config["model"] = model.label()
    return _run(packed, c, config, stop_above, backend)


def evaluate(controller: Policy, scenario="nominal", timing: str = "continuous",
             control_dt: float | None = None, **kwargs) -> EvalResult:
    """Evaluate one classical controller (an ``agents`` policy of any registered kind).

    Takes the same keywords as `evaluate_batch` (but ``template``); the controller's own
    parameters (all of them: a model-based controller's designer's model too) and operator
    options are used, and its torque limit unless ``torque_limit`` is given. In ``sampled``
    timing it runs at its own ``control_dt`` (the period its operators were discretised for);
    a ``control_dt`` given beside it must equal that one, and a ``deployment`` made from a
    profile must have been made at that period (`Deployment.check_period`): either mismatch
    is a ``ValueError``, not a silent re-discretisation. A policy's limit
    defaults to ``DEFAULT_TORQUE_LIMIT`` (20 N m, the env's action bound), so a policy scores
    the same here (``timing="sampled"``) as stepped through ``TwoLinkArm-v0``; build it with
    ``torque_limit=np.inf``, or pass that here, for the unlimited actuator.

    Any other policy with SB3's ``predict`` (NMPC, a learned policy) has no compiled law to put
    inside the ODE: it is run sampled only, one episode of ``TwoLinkArm-v0`` at ``control_dt``
    (default: the policy's own ``control_dt``), with ``torque_limit`` (default: the policy's,
    else 20 N m), ``deployment`` (its ``noise_seed`` seeds the env, as in the sampled engine),
    ``weights``, ``sim_dt``, ``return_series`` and ``x0`` (the start state, through the env's
    ``reset(options={"state": x0})``); ``timing="continuous"`` is refused.
    """
    # spelled out, not all(...) over the names, so the type checker sees the attributes
    if not (hasattr(controller, "kind") and hasattr(controller, "params")
            and hasattr(controller, "options")):
        if hasattr(controller, "predict"):
            return _evaluate_policy(controller, scenario, timing, control_dt, kwargs)
        raise ValueError("controller must be a classical agents policy (FOHFLC, IOHFLC, "
                         "PID, CTC, PDGravity, ...: with .kind, .params, .options) or any "
                         "policy with SB3's predict (sampled timing), got "
                         f"{type(controller).__name__}")
    spec = get_kind(controller.kind)
    spec.check(controller.params)
    if check.timing(timing) == "sampled":
        control_dt = _policy_period(controller, control_dt)
    kw = {"sim_dt": None, "torque_limit": getattr(controller, "torque_limit",
                                                  DEFAULT_TORQUE_LIMIT),
          "weights": (1.0, 1.0), "x0": None, "return_series": False, "series_dt": None,
          "max_angle": DEFAULT_MAX_ANGLE, "max_rate": DEFAULT_MAX_RATE, "stop_above": None,
          "deployment": None}
    unknown = set(kwargs) - set(kw)
    if unknown:
        raise ValueError(f"evaluate got unknown keywords {sorted(unknown)}; allowed: "
                         f"{sorted(kw)}")
    kw.update(kwargs)
    return _evaluate_params(spec, [controller.params], scenario, timing, control_dt,
                            controller.options, **kw)[0]
