"""Validated settings and kernel tables shared by the single and the vector arm env."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from gymnasium import spaces

from fohflc_gym import validation as check
from fohflc_gym.deployment import IDEAL, Deployment
from fohflc_gym.engine import DEFAULT_MAX_ANGLE, DEFAULT_MAX_RATE, N_PLANT_STATES, OBS_DIM
from fohflc_gym.plant import GRAVITY_MODES
from fohflc_gym.scenarios import Scenario, get_scenario
from fohflc_gym.validation import DEFAULT_TORQUE_LIMIT

DEFAULT_CONTROL_DT = 1e-3
#: The keys ``reset(options=...)`` understands.
RESET_OPTIONS = ("scenario", "state")
__all__ = ["DEFAULT_CONTROL_DT", "RESET_OPTIONS", "ArmConfig", "check_delay"]


def _n_samples(sc: Scenario, n_sub: int) -> int:
    """The control samples of an episode of ``sc``: its RK4 steps in whole periods of
    ``n_sub`` (the last period may be cut short by the end of the episode)."""
    return -(-sc.n_steps // n_sub)


def check_delay(dep: Deployment, sc: Scenario, control_dt: float, n_sub: int) -> None:
    """``ValueError`` unless ``dep``'s delay is a whole number of control periods within the
    cap and shorter than an episode of ``sc`` (`fohflc_gym.validation.delay_within_episode`)."""
    check.delay_within_episode(dep.delay_samples(control_dt), _n_samples(sc, n_sub),
                               control_dt)


def _with_gravity(sc: Scenario, gravity: str | None) -> Scenario:
    if gravity is None:
        return sc
    return sc.replace(plant=dataclasses.replace(sc.plant, gravity=gravity))


@dataclass(frozen=True)
class ArmConfig:
    """Everything an arm env needs, checked once.

    Parameters
    ----------
    scenario
        a name from ``SCENARIOS`` or a `Scenario`
    control_dt
        one env step [s], a whole multiple of ``sim_dt``
    sim_dt
        RK4 step [s]; ``None`` takes the scenario's (1e-4 s)
    torque_limit
        actions are clipped to +-torque_limit [N m]; ``inf`` for none
    weights
        (w1, w2) of the COF, eq. 13
    max_angle
        |theta| beyond this [rad] counts as divergence
    max_rate
        |dtheta| beyond this [rad/s] counts as divergence
    reset_noise_scale
        half-width of the uniform noise added to the initial state
    gravity
        ``None`` keeps the scenario's plant (g22 = 0 for the paper's scenarios);
        ``"vertical"`` is eq. 1 as printed, ``"horizontal"`` drops gravity
    deployment
        sensor and actuator conditions (`fohflc_gym.deployment`); its
        ``delay`` is a whole number of ``control_dt``, shorter than the episode
    """

    scenario: Scenario
    control_dt: float
    n_sub: int
    torque_limit: float
    weights: tuple[float, float]
    max_angle: float
    max_rate: float
    reset_noise_scale: float
    gravity: str | None = None
    deployment: Deployment = IDEAL

    @classmethod
    def build(cls, scenario="nominal", control_dt=DEFAULT_CONTROL_DT, sim_dt=None,
              torque_limit=DEFAULT_TORQUE_LIMIT, weights=(1.0, 1.0), max_angle=DEFAULT_MAX_ANGLE,
              max_rate=DEFAULT_MAX_RATE, reset_noise_scale=0.0, gravity=None,
              deployment=None) -> ArmConfig:
        if gravity is not None and (not isinstance(gravity, str) or gravity not in GRAVITY_MODES):
            raise ValueError(f"gravity must be None or one of {GRAVITY_MODES}, got {gravity!r}")
        sc = _with_gravity(get_scenario(scenario), gravity)
        if sim_dt is not None:
            sc = sc.replace(sim_dt=check.sim_dt(sim_dt, sc.duration))
        control_dt, n_sub = check.control_dt(control_dt, sc.sim_dt)
        dep = Deployment.coerce(deployment)
        check_delay(dep, sc, control_dt, n_sub)  # whole control periods, within the episode
        return cls(sc, control_dt, n_sub, check.torque_limit(torque_limit),
                   check.weights(weights), check.real("max_angle", max_angle, low=0.0, unit="rad"),
                   check.real("max_rate", max_rate, low=0.0, unit="rad/s"),
                   check.real("reset_noise_scale", reset_noise_scale, low=0.0, strict_low=False),
                   gravity, dep)

    @property
    def sim_dt(self) -> float:
        return self.scenario.sim_dt

    @property
    def n_end(self) -> int:
        return self.scenario.n_steps

    def tables(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Kernel tables (plant, payload, disturbance, trajectory) of the scenario."""
        sc = self.scenario
        return (sc.plant_params().as_array(), sc.payload.as_array(), sc.disturbance.as_array(),
                sc.trajectory.as_array())

    def action_space(self) -> spaces.Box:
        lim = np.float32(self.torque_limit)
        return spaces.Box(-lim, lim, shape=(2,), dtype=np.float32)

    @staticmethod
    def observation_space() -> spaces.Box:
        # float64 like Gymnasium's MuJoCo envs: a classical policy reading it reproduces the
        # batched evaluator to rounding, which float32 (1e-7) could not.
        return spaces.Box(-np.inf, np.inf, shape=(OBS_DIM,), dtype=np.float64)

    def for_episode(self, options) -> tuple[ArmConfig, np.ndarray]:
        """Check ``reset(options=...)`` whole, changing nothing: (episode config, start state).

        Raises ``ValueError`` for options that are not a dict, unknown keys, an unknown
        scenario (or one whose episode is not longer than the delay) or a state that is not 4
        finite numbers; the caller commits only afterwards,
        so a failed reset leaves the env as it was.
        """
        if options is None:
            options = {}
        if not isinstance(options, dict):
            raise ValueError(f"options must be a dict with keys among {list(RESET_OPTIONS)} "
                             f"or None, got {type(options).__name__}")
        unknown = [k for k in options if k not in RESET_OPTIONS]
        if unknown:
            raise ValueError(f"options keys must be among {list(RESET_OPTIONS)}, got "
                             f"{unknown!r}")
        cfg = self
        if options.get("scenario") is not None:
            # Keep the env's integration step: control_dt was validated against it.
            sc = get_scenario(options["scenario"])
            sc = sc.replace(sim_dt=check.sim_dt(self.sim_dt, sc.duration))
            cfg = dataclasses.replace(self, scenario=_with_gravity(sc, self.gravity))
            check_delay(self.deployment, cfg.scenario, self.control_dt, self.n_sub)
        x = np.zeros(N_PLANT_STATES)
        if options.get("state") is not None:
            x = check.array("options['state']", options["state"], shape=(N_PLANT_STATES,),
                            what="4 finite numbers (theta1, theta2, dtheta1, dtheta2)")
        return cfg, x

    def initial_state(self, x: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Start state ``x`` (from `for_episode`) plus the configured noise."""
        x = np.array(x, dtype=np.float64)
        if self.reset_noise_scale > 0:
            x += rng.uniform(-self.reset_noise_scale, self.reset_noise_scale, N_PLANT_STATES)
        return x

    def clip_action(self, action, shape: tuple) -> tuple[np.ndarray, np.ndarray]:
        """Validate an action array and clip it; returns (torque, saturated mask).

        Raises ``ValueError`` naming ``action`` for entries that are not real numbers (``str``,
        ``bool``, ``complex``, ``None``: NumPy would cast a bool array to 0/1 torques and drop
        an imaginary part with only a warning), for another shape and for NaN or inf.
        """
        a = check.array("action", action, finite=False,
                        what="real numbers (joint torques in N m)")
        if a.shape != shape:
            raise ValueError(f"action must have shape {shape} (joint torques in N m), "
                             f"got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action must be finite (joint torques in N m), got {action!r}")
        tau = np.clip(a, -self.torque_limit, self.torque_limit)
        return tau, tau != a
