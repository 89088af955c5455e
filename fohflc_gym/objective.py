"""The controller-tuning objective: a batch of parameter vectors -> their COF (paper eq. 13).

This is the only module of `tuners` that knows about manipulators; the tuners themselves
see a box and a batched function.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from fohflc_gym import validation as check
from fohflc_gym.backend import resolve as resolve_backend
from fohflc_gym.control import ControllerKind, get_kind
from fohflc_gym.control.options import DEFAULT_OPTIONS, OperatorOptions
from fohflc_gym.deployment import Deployment
from fohflc_gym.evaluate import check_conditions, evaluate_batch
from fohflc_gym.scenarios import Scenario, get_scenario
from fohflc_gym.validation import DEFAULT_TORQUE_LIMIT, TIMINGS  # 20 N m, the env's

EFFORT_MEASURES = ("squared", "variation")
AGGREGATES = ("mean", "max")
#: The objectives of ``fohflc tune --objective`` -> the aggregate over the design set
#: (``None``: the COF of one scenario).
OBJECTIVES = {"nominal": None, "scenarios-mean": "mean", "scenarios-worst": "max"}


class ControllerObjective:
    """``f(X) = COF`` of each row of ``X``, a parameter vector of one controller kind.

    A picklable callable (process pools, Dask workers). Diverging candidates get the finite
    penalty of `fohflc_gym.metrics.divergence_penalty`, so values are never NaN.

    It supports early stopping (``supports_bound = True``, see `tuners.base`):
    ``f(X, bound=b)`` stops candidate ``i`` once its partial COF is ``> b[i]`` and returns
    ``(cof, stopped_early)``; a stopped candidate's COF is its partial COF, a lower bound of the
    full one. ``f(X)`` runs every candidate to the end and returns the COF alone.

    Parameters
    ----------
    kind
        a registered controller kind: ``"fohflc"`` (18 parameters), ``"iohflc"`` (14),
        ``"pid"`` (6), ... (`fohflc_gym.control.KINDS`), or the `ControllerKind` itself;
        resolved once, here (``spec``), and passed on to the evaluator as the kind
    scenario
        a scenario name or `fohflc_gym.scenarios.Scenario`
    timing
        ``"continuous"`` (default) or ``"sampled"``
    control_dt
        sample period for ``"sampled"`` [s]; ``None`` (default: ``sim_dt``). Given with
        ``"continuous"``, which would ignore it, it raises ``ValueError``
    options
        operator options (Oustaloup band and order, integral form, coupling)
    weights
        COF weights (w1, w2)
    torque_limit
        actuator saturation [N m], ``> 0``; default 20 N m (the env's);
        ``math.inf`` is the paper's unlimited world. Always passed explicitly to
        `fohflc_gym.evaluate.evaluate_batch`, so the objective never depends on that
        function's default.
    deployment
        sensor and actuator conditions of the sampled controller (slew limit,
        encoder, noise, delay, noise seed; `fohflc_gym.deployment.Deployment` or a
        dict), ``None`` for ideal; ``timing="sampled"`` only. Every candidate sees the same
        noise.
    effort_weight
        ``rho >= 0``: the value is ``COF + rho * effort`` (a diverged run
        still scores the divergence penalty alone); early stopping is off when ``rho > 0``
    effort_measure
        ``"squared"`` (``int tau1^2 + tau2^2 dt`` [N^2 m^2 s]) or
        ``"variation"`` (total variation of the applied torque [N m], which penalises chatter)
    backend
        the engine (`fohflc_gym.backend`: ``"numba"``, ``"c"``/``"simd"``, ``"auto"``);
        ``None`` (default): ``FOHFLC_BACKEND`` where the batch runs, else ``"auto"``. Every
        backend gives the same values bit for bit, so it is not part of `describe`
    """

    def __init__(self, kind: str | ControllerKind = "fohflc",
                 scenario: str | Scenario = "nominal",
                 timing: str = "continuous", control_dt: float | None = None,
                 options: OperatorOptions = DEFAULT_OPTIONS,
                 weights: tuple[float, float] = (1.0, 1.0),
                 torque_limit: float = DEFAULT_TORQUE_LIMIT, deployment=None,
                 effort_weight: float = 0.0, effort_measure: str = "squared",
                 backend: str | None = None) -> None:
        if backend is not None:
            resolve_backend(backend)
        self.backend = backend
        self.spec = get_kind(kind)
        self.kind = self.spec.name
        self.layout = self.spec.layout
        self.scenario = get_scenario(scenario)
        self.timing = timing
        self.control_dt = control_dt
        if not isinstance(options, OperatorOptions):
            raise ValueError(f"options must be an OperatorOptions, got {type(options).__name__}")
        self.options = options
        w = check.array("weights", weights, finite=False, what="two finite numbers >= 0")
        if w.shape != (2,) or not np.all(np.isfinite(w)) or np.any(w < 0):
            raise ValueError(f"weights must be two finite numbers >= 0, got {weights!r}")
        self.weights = (float(w[0]), float(w[1]))
        if timing not in TIMINGS:
            raise ValueError(f"timing must be one of {list(TIMINGS)}, got {timing!r}")
        check.control_dt_for_timing(timing, control_dt)  # ignored in continuous: an error
        if control_dt is not None and not (check.is_real(control_dt) and np.isfinite(control_dt)
                                           and control_dt > 0):
            raise ValueError(f"control_dt must be None or > 0 s, got {control_dt!r}")
        tl = float(torque_limit) if check.is_real(torque_limit) else math.nan  # not "20", True
        if not tl > 0:
            raise ValueError(f"torque_limit must be > 0 N m (or inf), got {torque_limit!r}")
        self.torque_limit = tl
        self.deployment = Deployment.coerce(deployment)
        if not self.deployment.ideal:
            if timing != "sampled" or control_dt is None:
                raise ValueError("deployment conditions need timing='sampled' and a control_dt")
            self.deployment.delay_samples(control_dt)  # whole control periods, or ValueError
        if effort_measure not in EFFORT_MEASURES:
            raise ValueError(f"effort_measure must be one of {list(EFFORT_MEASURES)}, got "
                             f"{effort_measure!r}")
        self.effort_measure = effort_measure
        # the evaluator's own rules of a run (whole RK4 steps, the delay within the episode,
        # a profile's period), checked here once so a tuner never starts on a bad setting
        check_conditions(self.scenario, timing, control_dt, torque_limit=tl,
                         weights=self.weights, deployment=self.deployment)
        self.effort_weight = check.real("effort_weight", effort_weight, low=0.0,
                                        strict_low=False)
        # The engine's early stop compares the partial IAE-COF with the bound; with an effort
        # term that is no longer the value, so bounds are not taken.
        self.supports_bound = self.effort_weight == 0.0
        self.reset_step_counts()

    def reset_step_counts(self) -> None:
        """Zero the RK4-step counters of `step_counts`."""
        self._steps = [0, 0, 0]  # simulated, of the full-length runs, cut by early stopping

    def step_counts(self) -> dict[str, int | float]:
        """RK4 steps this object simulated in this process since it was made (or reset).

        ``simulated``: steps actually run; ``full``: what every run would have taken to the end
        of the scenario; ``cut_by_early_stop``: the steps early stopping skipped (from each
        stopped run's end to the scenario's; an upper bound of the saving, since a stopped run
        might have diverged later); ``saved_fraction``: ``1 - simulated / full`` (divergence
        included). Runs on other processes (process pools, Dask workers) count on their copies,
        so with an executor these stay at zero here.
        """
        run, full, cut = self._steps
        return {"simulated": run, "full": full, "cut_by_early_stop": cut,
                "saved_fraction": (1.0 - run / full) if full else 0.0}

    def _count(self, r) -> None:
        steps = np.rint(r.t_end / self.scenario.sim_dt).astype(np.int64)
        n = self.scenario.n_steps
        self._steps[0] += int(steps.sum())
        self._steps[1] += n * len(steps)
        self._steps[2] += int((n - steps[r.stopped_early]).sum())

    @property
    def bounds(self) -> np.ndarray:
        """(d, 2) the layout's bounds (gains in [1e-4, 300], orders in [1e-4, 0.9999])."""
        return self.layout.bounds.copy()

    @property
    def scale(self) -> list[str]:
        """Per-dimension scale: ``"log"`` for gains, ``"linear"`` for fractional orders."""
        return ["log" if v else "linear" for v in self.layout.log_scale]

    @property
    def names(self) -> tuple[str, ...]:
        return self.layout.names

    supports_bound = True

    def __call__(self, X, bound=None):
        if bound is not None and not self.supports_bound:
            raise ValueError("this objective has an effort term and takes no bound")
        r = self.run(X, bound)
        return self.value(r) if bound is None else (r.cof, r.stopped_early)

    def value(self, r) -> np.ndarray:
        """The objective's values of a result: the COF, plus the weighted effort if any."""
        if self.effort_weight == 0.0:
            return r.cof
        e = r.effort if self.effort_measure == "squared" else r.torque_variation
        return np.where(r.diverged, r.cof, r.cof + self.effort_weight * e)

    def run(self, X, bound=None):
        """The full `fohflc_gym.evaluate.BatchResult` of ``X`` (``t_end`` included),
        counted in `step_counts`."""
        r = evaluate_batch(self.spec, X, self.scenario, self.timing, self.control_dt,
                           self.options, weights=self.weights, torque_limit=self.torque_limit,
                           stop_above=bound, deployment=self.deployment,
                           backend=getattr(self, "backend", None))
        self._count(r)
        return r

    def evaluate(self, x):
        """Full result (IAE per link, peak torque, ...) of one vector ``x``."""
        return evaluate_batch(self.spec, np.asarray(x)[None, :], self.scenario, self.timing,
                              self.control_dt, self.options, weights=self.weights,
                              torque_limit=self.torque_limit, deployment=self.deployment,
                              backend=getattr(self, "backend", None))[0]

    def params(self, x) -> dict[str, float]:
        """``{name: value}`` of a parameter vector (the layout's names only)."""
        x = self.layout.check(x)
        return dict(zip(self.names, (float(v) for v in x), strict=True))

    def describe(self) -> dict:
        d = {"kind": self.kind, "scenario": self.scenario.to_dict(), "timing": self.timing,
             "control_dt": self.control_dt, "options": self.options.to_dict(),
             "weights": list(self.weights), "torque_limit": self.torque_limit}
        # Only what differs from the defaults, so older checkpoints still match their runs.
        if not self.deployment.ideal:
            d["deployment"] = self.deployment.to_dict()
        if self.effort_weight:
            d["effort"] = {"weight": self.effort_weight, "measure": self.effort_measure}
        from fohflc_gym.control import code_identity

        code = code_identity(self.spec)  # a kind of the user's: a resume with other code fails
        if code is not None:
            d["kind_code"] = code
        return d

    def __repr__(self) -> str:
        return (f"ControllerObjective(kind={self.kind!r}, scenario={self.scenario.name!r}, "
                f"timing={self.timing!r}, torque_limit={self.torque_limit!r})")


class ScenarioSetObjective:
    """A robust objective: one controller's value over several scenarios and noise seeds.

    ``f(X)`` is the mean (or the worst case, ``aggregate="max"``) over every (scenario, noise
    seed) pair of the `ControllerObjective` value, which takes every other keyword of
    that class (``timing``, ``control_dt``, ``deployment``, ``effort_weight``, ...). Noise seeds
    replace the deployment's ``noise_seed``; without sensor noise give one seed. No early
    stopping (a mean of partial runs bounds nothing per run). Picklable.

    Parameters
    ----------
    kind
        controller kind (a name or the `ControllerKind`), resolved once for every part
    scenarios
        scenario names or objects (``"all"``: the paper's 16)
    aggregate
        ``"mean"`` or ``"max"``
    noise_seeds
        seeds of the sensor noise, one objective each
    """

    supports_bound = False

    def __init__(self, kind: str | ControllerKind = "fohflc", scenarios="all",
                 aggregate: str = "mean",
                 noise_seeds=(0,), **kwargs) -> None:
        from dataclasses import replace

        from fohflc_gym.scenarios import SCENARIOS

        if aggregate not in AGGREGATES:
            raise ValueError(f"aggregate must be one of {list(AGGREGATES)}, got {aggregate!r}")
        names = list(SCENARIOS) if scenarios == "all" else list(scenarios)
        if not names:
            raise ValueError("scenarios must name at least one scenario (or be 'all')")
        seeds = list(noise_seeds)
        if not seeds or any(isinstance(v, bool) or not isinstance(v, (int, np.integer))
                            or v < 0 for v in seeds):
            raise ValueError(f"noise_seeds must be integers >= 0, at least one, got "
                             f"{noise_seeds!r}")
        dep = Deployment.coerce(kwargs.pop("deployment", None))
        self.spec = get_kind(kind)
        self.kind, self.aggregate, self.noise_seeds = (self.spec.name, aggregate,
                                                       [int(v) for v in seeds])
        self.parts = [ControllerObjective(self.spec, sc, deployment=replace(dep, noise_seed=s),
                                          **kwargs) for sc in names for s in self.noise_seeds]
        first = self.parts[0]
        self.layout, self.options, self.timing = first.layout, first.options, first.timing
        self.control_dt, self.torque_limit, self.weights = (first.control_dt, first.torque_limit,
                                                            first.weights)
        self.scenario = first.scenario

    bounds = ControllerObjective.bounds
    scale = ControllerObjective.scale
    names = ControllerObjective.names
    params = ControllerObjective.params

    def __call__(self, X) -> np.ndarray:
        V = np.stack([f(X) for f in self.parts])
        return V.mean(axis=0) if self.aggregate == "mean" else V.max(axis=0)

    def describe(self) -> dict:
        return {"kind": self.kind, "aggregate": self.aggregate, "noise_seeds": self.noise_seeds,
                "parts": [f.describe() for f in self.parts[::len(self.noise_seeds)]]}

    def __repr__(self) -> str:
        return (f"ScenarioSetObjective(kind={self.kind!r}, {len(self.parts)} runs, "
                f"aggregate={self.aggregate!r})")


def tuning_objective(controller: str = "fohflc", *, timing: str = "continuous",
                     objective: str = "nominal", scenario="nominal", design_scenarios=None,
                     noise_seeds: Sequence[int] | None = None, **kwargs):
    """The objective ``fohflc tune --controller ... --timing ... --objective ...`` minimises.

    Parameters
    ----------
    controller : str
        A registered controller kind (``fohflc``, ``iohflc``, ``pid``, ...).
    timing : str
        ``"continuous"`` or ``"sampled"``.
    objective : str
        One of ``OBJECTIVES``: ``"nominal"`` (the COF of ``scenario``), ``"scenarios-mean"``
        or ``"scenarios-worst"`` (over ``design_scenarios`` x ``noise_seeds``).
    scenario : str or Scenario
        The scenario of the nominal objective.
    design_scenarios : sequence of str or Scenario, optional
        The design set of a robust objective (default: the 16 scenarios).
    noise_seeds : sequence of int, optional
        Sensor-noise seeds of a robust objective (default: the deployment's own).
    **kwargs
        The conditions of ``ControllerObjective``: ``control_dt``
        [s], ``torque_limit`` [N m], ``deployment``, ``effort_weight``, ``effort_measure``,
        ``options``, ``weights``.

    Returns
    -------
    ControllerObjective or ScenarioSetObjective
    """
    if objective not in OBJECTIVES:
        raise ValueError(f"objective must be one of {list(OBJECTIVES)}, got {objective!r}")
    aggregate = OBJECTIVES[objective]
    if aggregate is None:
        for name, v in (("design_scenarios", design_scenarios), ("noise_seeds", noise_seeds)):
            if v is not None:
                raise ValueError(f"{name} belongs to objective 'scenarios-mean' or "
                                 "'scenarios-worst' (the nominal objective is the COF of "
                                 "scenario)")
        return ControllerObjective(controller, scenario, timing=timing, **kwargs)
    if scenario != "nominal":
        raise ValueError(f"scenario belongs to the nominal objective; with {objective!r} the "
                         "scenarios are design_scenarios")
    if noise_seeds is None:
        noise_seeds = (Deployment.coerce(kwargs.get("deployment")).noise_seed,)
    return ScenarioSetObjective(controller, scenarios="all" if design_scenarios is None
                                else design_scenarios, aggregate=aggregate,
                                noise_seeds=noise_seeds, timing=timing, **kwargs)
