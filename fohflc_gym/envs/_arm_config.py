"""Validated settings and kernel tables shared by the single and the vector arm env."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from gymnasium import spaces

from fohflc_gym.scenarios import Scenario, get_scenario
from fohflc_gym.simulator import DEFAULT_MAX_ANGLE, DEFAULT_MAX_RATE, N_PLANT_STATES, OBS_DIM

DEFAULT_CONTROL_DT = 1e-3
DEFAULT_TORQUE_LIMIT = 20.0
__all__ = ["DEFAULT_CONTROL_DT", "DEFAULT_MAX_ANGLE", "DEFAULT_MAX_RATE", "DEFAULT_TORQUE_LIMIT",
           "ArmConfig"]


def _positive(name: str, v) -> float:
    try:
        v = float(v)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a positive number, got {v!r}") from None
    if not (np.isfinite(v) and v > 0):
        raise ValueError(f"{name} must be a finite number > 0, got {v!r}")
    return v


def _with_gravity(sc: Scenario, gravity: str | None) -> Scenario:
    if gravity is None:
        return sc
    return sc.replace(plant=dataclasses.replace(sc.plant, gravity=gravity))


@dataclass(frozen=True)
class ArmConfig:
    """Everything an arm env needs, checked once.

    :param scenario: a name from ``SCENARIOS`` or a :class:`Scenario`
    :param control_dt: one env step [s], a whole multiple of ``sim_dt``
    :param sim_dt: RK4 step [s]; ``None`` takes the scenario's (1e-4 s)
    :param torque_limit: actions are clipped to +-torque_limit [N m]; ``inf`` for none
    :param weights: (w1, w2) of the COF, eq. 13
    :param max_angle: |theta| beyond this [rad] counts as divergence
    :param max_rate: |dtheta| beyond this [rad/s] counts as divergence
    :param reset_noise_scale: half-width of the uniform noise added to the initial state
    :param gravity: ``None`` keeps the scenario's plant (g22 = 0 for the paper's scenarios);
        ``"vertical"`` is eq. 1 as printed, ``"horizontal"`` drops gravity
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

    @classmethod
    def build(cls, scenario="nominal", control_dt=DEFAULT_CONTROL_DT, sim_dt=None,
              torque_limit=DEFAULT_TORQUE_LIMIT, weights=(1.0, 1.0), max_angle=DEFAULT_MAX_ANGLE,
              max_rate=DEFAULT_MAX_RATE, reset_noise_scale=0.0, gravity=None) -> ArmConfig:
        sc = _with_gravity(get_scenario(scenario), gravity)
        if sim_dt is not None:
            sim_dt = _positive("sim_dt", sim_dt)
            n = sc.duration / sim_dt
            if abs(n - round(n)) > 1e-9 * n:
                raise ValueError(f"sim_dt ({sim_dt}) must divide the episode duration "
                                 f"({sc.duration} s) into whole steps")
            sc = sc.replace(sim_dt=sim_dt)
        control_dt = _positive("control_dt", control_dt)
        ratio = control_dt / sc.sim_dt
        n_sub = int(round(ratio))
        if n_sub < 1 or abs(ratio - n_sub) > 1e-9 * max(ratio, 1.0):
            raise ValueError(f"control_dt ({control_dt} s) must be a whole multiple (>= 1) of "
                             f"sim_dt ({sc.sim_dt} s)")
        try:
            torque_limit = float(torque_limit)
        except (TypeError, ValueError):
            raise ValueError(
                f"torque_limit must be a number > 0 or inf, got {torque_limit!r}") from None
        if not torque_limit > 0:
            raise ValueError(f"torque_limit must be > 0 N m (or inf), got {torque_limit!r}")
        w = tuple(float(x) for x in np.asarray(weights, dtype=float).reshape(-1))
        if len(w) != 2 or not all(np.isfinite(x) and x >= 0 for x in w):
            raise ValueError(f"weights must be two finite numbers >= 0, got {weights!r}")
        noise = float(reset_noise_scale)
        if not (np.isfinite(noise) and noise >= 0):
            raise ValueError(f"reset_noise_scale must be finite and >= 0, got {noise!r}")
        return cls(sc, control_dt, n_sub, torque_limit, w, _positive("max_angle", max_angle),
                   _positive("max_rate", max_rate), noise, gravity)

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

    def initial_state(self, options: dict | None, rng: np.random.Generator) -> np.ndarray:
        """Initial plant state from ``reset(options=...)`` plus the configured noise."""
        x = np.zeros(N_PLANT_STATES)
        if options and options.get("state") is not None:
            s = np.asarray(options["state"], dtype=np.float64)
            if s.shape != (N_PLANT_STATES,) or not np.all(np.isfinite(s)):
                raise ValueError("options['state'] must be 4 finite numbers "
                                 f"(theta1, theta2, dtheta1, dtheta2), got {options['state']!r}")
            x[:] = s
        if self.reset_noise_scale > 0:
            x += rng.uniform(-self.reset_noise_scale, self.reset_noise_scale, N_PLANT_STATES)
        return x

    def with_options(self, options: dict | None) -> ArmConfig:
        """The config to use for an episode whose reset options may name another scenario."""
        if not options or options.get("scenario") is None:
            return self
        # Keep the env's integration step: control_dt was validated against it.
        sc = get_scenario(options["scenario"]).replace(sim_dt=self.sim_dt)
        return dataclasses.replace(self, scenario=_with_gravity(sc, self.gravity))

    def clip_action(self, action, shape: tuple) -> tuple[np.ndarray, np.ndarray]:
        """Validate an action array and clip it; returns (torque, saturated mask)."""
        a = np.asarray(action, dtype=np.float64)
        if a.shape != shape:
            raise ValueError(f"action must have shape {shape} (joint torques in N m), "
                             f"got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action must be finite (joint torques in N m), got {action!r}")
        tau = np.clip(a, -self.torque_limit, self.torque_limit)
        return tau, tau != a
