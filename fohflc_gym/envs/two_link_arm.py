from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from fohflc_gym.control.kernels import no_controller
from fohflc_gym.deployment import DEFAULT_VELOCITY_CUTOFF, DEP_DELAY, Deployment
from fohflc_gym.engine import (
    DEFAULT_MAX_ANGLE,
    DEFAULT_MAX_RATE,
    OBS_DIM,
    OBS_SLICES,
    WORK_ROWS,
    actuate_arm,
    measure_arm,
    measure_state_size,
    observe_arms,
    step_arms,
)
from fohflc_gym.envs._arm_config import DEFAULT_CONTROL_DT, ArmConfig
from fohflc_gym.metrics import divergence_penalty
from fohflc_gym.payload import payload_at
from fohflc_gym.validation import DEFAULT_TORQUE_LIMIT


class TwoLinkArmEnv(gym.Env):
    """
    ## Description

    A two-link rigid planar manipulator moving in a vertical plane with a point payload at its
    tip ("Optimum Design of Fractional-Order Hybrid Fuzzy Logic Controller for a Robotic
    Manipulator", eq. 1 and Table 1). The paper's scenarios use eq. 1 with gravity on joint 1
    only (g22 = 0), the reading that reproduces the paper's figures (docs/assumptions.md);
    ``gravity="vertical"`` gives eq. 1 as printed. The arm has to follow a cubic reference through
    theta1: 0 -> 1 -> 0.5 rad and theta2: 0 -> 2 -> 4 rad in 4 s while the payload drops from
    0.567 kg to 0.142 kg (Fig. 2); scenarios add +-5 % changes of the link masses and joint
    frictions (Table 5) or a 1.0 sin(25 t) N m torque disturbance (Table 6).

    The plant is integrated by fixed-step RK4 at ``sim_dt`` (1e-4 s) with the torque held over
    each env step of ``control_dt`` seconds (zero-order hold, as a digital controller would).

    ## Action Space

    ``Box(-torque_limit, torque_limit, (2,), float32)``: the joint torques in N m.

    | Num | Action          | Min           | Max          | Unit |
    |-----|-----------------|---------------|--------------|------|
    | 0   | torque, joint 1 | -torque_limit | torque_limit | N m  |
    | 1   | torque, joint 2 | -torque_limit | torque_limit | N m  |

    Torques outside the limit are clipped (the only silent coercion); ``info["saturated"]``
    reports which were. A non-finite action, or one of ``str``, ``bool`` or ``complex`` entries
    (which NumPy would cast silently), raises ``ValueError``. In disturbance scenarios
    the disturbance is added after the clip, to the controller output, as in the paper. With
    ``torque_rate_limit`` the applied torque then moves by at most ``torque_rate_limit *
    control_dt`` per step from the previous one (starting from 0); ``info["torque"]`` is what
    was applied.

    ## Observation Space

    ``Box(-inf, inf, (15,), float64)``; errors are ``e = theta_ref - theta``.

    | Num | Observation                     | Unit     |
    |-----|---------------------------------|----------|
    | 0   | e1, tracking error of joint 1   | rad      |
    | 1   | e2, tracking error of joint 2   | rad      |
    | 2   | de1, rate of e1                 | rad/s    |
    | 3   | de2, rate of e2                 | rad/s    |
    | 4   | theta1                          | rad      |
    | 5   | theta2 (relative to link 1)     | rad      |
    | 6   | dtheta1                         | rad/s    |
    | 7   | dtheta2                         | rad/s    |
    | 8   | theta1_ref                      | rad      |
    | 9   | theta2_ref                      | rad      |
    | 10  | dtheta1_ref                     | rad/s    |
    | 11  | dtheta2_ref                     | rad/s    |
    | 12  | ddtheta1_ref                    | rad/s^2  |
    | 13  | ddtheta2_ref                    | rad/s^2  |
    | 14  | t, time since reset             | s        |

    Entries 0-7 are *measured*: with ``encoder_resolution``, ``sensor_noise`` or ``delay`` the
    angles are quantised, angles and rates get Gaussian noise from the env's generator (four
    draws per step), and the measurement is ``delay / control_dt`` steps old; the errors are
    recomputed from the measured values (`fohflc_gym.deployment`). With ``velocity=
    "encoder-filter"`` the rates are a filtered difference of the measured angles, with
    ``predictor="model"`` the delayed measurement is advanced to the present on the designer's
    model under the torques the env applied: any policy (learned, NMPC) sees them through
    this observation. The reward is of the true errors.

    ## Rewards

    Minus the weighted absolute tracking error integrated over the step,
    ``r = -(w1 int|e1| dt + w2 int|e2| dt)``, by the trapezoidal rule on the ``sim_dt`` grid, so
    the undiscounted return of a whole episode is exactly ``-COF`` (eq. 13, weights (1, 1)).
    If the arm diverges, the final reward brings the return to ``-divergence_penalty(t)``
    (a finite value in [-2e4, -1e4] that is higher the longer the arm survived).

    ## Starting State

    theta = dtheta = 0, on the reference. ``reset(options={"state": [theta1, theta2, dtheta1,
    dtheta2]})`` sets another one; ``reset_noise_scale > 0`` adds uniform noise of that
    half-width drawn from the env's seeded generator.

    ## Episode End

    - Truncation: at the end of the scenario (4 s).
    - Termination: the state becomes non-finite, |theta| > ``max_angle`` or |dtheta| >
      ``max_rate``; then ``info["diverged"] = True`` and the observation is the last sane state.

    ## Arguments

    ```python
    import gymnasium as gym
    import fohflc_gym
    env = gym.make("fohflc_gym/TwoLinkArm-v0", scenario="nominal", control_dt=1e-3)
    ```

    | Parameter           | Type          | Default   | Description                              |
    |---------------------|---------------|-----------|------------------------------------------|
    | `scenario`          | str, Scenario | "nominal" | one of `fohflc_gym.scenarios.SCENARIOS`  |
    | `control_dt`        | float         | 1e-3      | env step [s], whole multiple of sim_dt   |
    | `sim_dt`            | float, None   | None      | RK4 step [s]; None: the scenario's 1e-4  |
    | `torque_limit`      | float         | 20.0      | action bound [N m]; `inf` for none       |
    | `weights`           | (float, float)| (1, 1)    | COF weights w1, w2 (eq. 13)              |
    | `max_angle`         | float         | 100.0     | divergence bound on abs(theta) [rad]     |
    | `max_rate`          | float         | 1e4       | divergence bound on abs(dtheta) [rad/s]  |
    | `reset_noise_scale` | float         | 0.0       | uniform initial-state noise half-width   |
    | `render_mode`       | str, None     | None      | "rgb_array"                              |
    | `gravity`           | str, None     | None      | override the plant's gravity: "vertical" |
    |                     |               |           | (eq. 1 as printed), "joint1" (g22 = 0,   |
    |                     |               |           | the scenarios' own), "horizontal"        |
    | `torque_rate_limit` | float         | inf       | actuator slew limit [N m/s]              |
    | `encoder_resolution`| float         | 0.0       | angle quantum [rad]; 0 for none          |
    | `sensor_noise`      | (float, float)| (0, 0)    | noise std of angle [rad], rate [rad/s]   |
    | `delay`             | float         | 0.0       | measurement delay [s], whole control_dts |
    |                     |               |           | (at most 100,000 of them), shorter than  |
    |                     |               |           | the episode                              |
    | `predictor`         | str           | "none"    | "model": the measurement advanced by the |
    |                     |               |           | delay on the designer's model            |
    | `velocity`          | str           | "sensor"  | "encoder-filter": rates from the encoder |
    | `velocity_cutoff`   | float         | 500.0     | that filter's cutoff [rad/s]             |
    | `deployment`        | Deployment,   | None      | the conditions at once (below)           |
    |                     | str, dict     |           |                                          |

    ``reset(options={"scenario": name})`` switches scenario for that episode and those after.
    ``options`` may hold only ``"scenario"`` and ``"state"``; every option is checked before
    anything changes, so a reset that raises ``ValueError`` leaves the env as it was. Numbers
    given as ``str``, ``complex``, ``None`` or ``bool`` raise ``ValueError`` naming the argument.
    The default ``torque_limit`` is `fohflc_gym.validation.DEFAULT_TORQUE_LIMIT`, also the
    default of ``evaluate`` and of the FOHFLC, IOHFLC and PID policies.
    ``info`` holds:

    | Key                | Unit          | Meaning                                                 |
    |--------------------|---------------|---------------------------------------------------------|
    | `t`                | s             | time since reset                                        |
    | `iae`              | rad s         | IAE per link, episode so far (eqs. 11-12)               |
    | `cof`              | rad s         | COF so far (eq. 13), the divergence penalty if diverged |
    | `torque`           | N m           | torque applied over the step (after clip and slew)      |
    | `saturated`        | -             | which actions the clip changed                          |
    | `diverged`         | -             | the step ended in divergence                            |
    | `payload`          | kg            | the payload mass at `t`                                 |
    | `effort`           | N^2 m^2 s     | episode so far: sum over steps of (tau1^2 + tau2^2) dt  |
    | `torque_variation` | N m           | episode so far: sum of abs(tau_k - tau_(k-1)), both     |
    |                    |               | links, from 0 at reset (large when the torque chatters) |

    ``effort`` and ``torque_variation`` are of the applied torque, ``dt`` the time each step
    actually simulated (``control_dt``; less for a step cut short by divergence), accumulated
    operation for operation as the sampled engine does (``evaluate(..., timing="sampled")``'s
    ``effort`` and ``torque_variation``), so that an episode's last ``info`` holds the same
    numbers as ``evaluate`` gives.

    ``deployment=`` gives the conditions at once, as the vector env takes it: a
    `fohflc_gym.deployment.Deployment`, a profile name (``"industrial"``, ``"hobby"``,
    ``"ideal"``, resolved at ``control_dt``) or a dict for ``Deployment.resolve`` (a profile
    and the fields it changes); it excludes the individual conditions.

    The native vector env (``gym.make_vec(..., vectorization_mode="vector_entry_point")``,
    `fohflc_gym.envs.two_link_arm_vector.TwoLinkArmVectorEnv`) takes these arguments
    and ``scenarios=`` (one drawn per episode per copy) and ``randomize=`` (domain
    randomisation); each copy is this env with its own generator.

    ## Version History

    * v0: initial version; the deployment conditions (``torque_rate_limit``,
      ``encoder_resolution``, ``sensor_noise``, ``delay``) were added with defaults that change
      nothing; ``info["effort"]`` and ``info["torque_variation"]`` (episode so far) were added
      later, the rest unchanged.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(self, scenario="nominal", control_dt: float = DEFAULT_CONTROL_DT,
                 sim_dt: float | None = None, torque_limit: float = DEFAULT_TORQUE_LIMIT,
                 weights=(1.0, 1.0), max_angle: float = DEFAULT_MAX_ANGLE,
                 max_rate: float = DEFAULT_MAX_RATE, reset_noise_scale: float = 0.0,
                 render_mode: str | None = None, gravity: str | None = None,
                 torque_rate_limit: float = np.inf, encoder_resolution: float = 0.0,
                 sensor_noise=(0.0, 0.0), delay: float = 0.0, predictor: str = "none",
                 velocity: str = "sensor",
                 velocity_cutoff: float = DEFAULT_VELOCITY_CUTOFF, deployment=None) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of "
                             f"{self.metadata['render_modes']}, got {render_mode!r}")
        dep = Deployment(torque_rate_limit=torque_rate_limit,
                         encoder_resolution=encoder_resolution, sensor_noise=sensor_noise,
                         delay=delay, predictor=predictor, velocity=velocity,
                         velocity_cutoff=velocity_cutoff)
        if deployment is not None:  # as the vector env takes it
            if dep != Deployment():
                raise ValueError("deployment= and the individual conditions (torque_rate_limit, "
                                 "encoder_resolution, sensor_noise, delay, predictor, velocity, "
                                 "velocity_cutoff) exclude each other: give the changed fields "
                                 "in a dict with the profile")
            period = ArmConfig.build(scenario, control_dt, sim_dt, torque_limit, weights,
                                     max_angle, max_rate, reset_noise_scale,
                                     gravity).control_dt
            dep = Deployment.resolve(deployment, period)
        self.config = ArmConfig.build(scenario, control_dt, sim_dt, torque_limit, weights,
                                      max_angle, max_rate, reset_noise_scale, gravity, dep)
        self._dep = dep.as_array(self.config.control_dt, self.config.sim_dt)
        # ring buffer of the last delay + 1 measurements (engine.measure)
        self._hist = np.zeros((int(self._dep[DEP_DELAY]) + 1, 4))
        # the velocity filter's and the predictor's state (engine.measure)
        self._ms = np.zeros(measure_state_size(int(self._dep[DEP_DELAY])))
        self._u_prev = np.zeros(2)
        self._j = 0
        self.render_mode = render_mode
        self.action_space = self.config.action_space()
        self.observation_space = self.config.observation_space()
        self._w = np.asarray(self.config.weights)
        self._x = np.zeros((1, 4))
        self._k = np.zeros(1, dtype=np.int64)
        self._ctrl = no_controller()
        self._work = np.empty((1, WORK_ROWS, 4))
        self._iae_step = np.zeros((1, 2))
        self._div = np.zeros(1, dtype=np.bool_)
        self._obs = np.zeros((1, OBS_DIM))
        self._tau = np.zeros((1, 2))
        self._episode = self.config
        self._tables = self.config.tables()
        self._iae = np.zeros(2)
        self._effort = 0.0      # episode so far: sum of (tau1^2 + tau2^2) dt [N^2 m^2 s]
        self._variation = 0.0   # episode so far: sum of |tau_k - tau_(k-1)| [N m]
        self._tau_prev = np.zeros(2)
        self._done = True
        self._renderer = None

    @property
    def scenario(self):
        """The scenario of the current episode."""
        return self._episode.scenario

    @property
    def state(self) -> np.ndarray:
        """Plant state (theta1, theta2, dtheta1, dtheta2) [rad, rad/s]."""
        return self._x[0].copy()

    @property
    def t(self) -> float:
        return float(self._k[0] * self._episode.sim_dt)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        # Check everything before touching the env (the seed too): a reset that raises leaves
        # the running episode, its physics and the generator exactly as they were.
        cfg, x = self.config.for_episode(options)
        tables = cfg.tables()
        super().reset(seed=seed)
        self.config = cfg
        self._episode = cfg
        self._tables = tables
        self._x[0] = cfg.initial_state(x, self.np_random)
        self._k[0] = 0
        self._iae[:] = 0.0
        self._effort = self._variation = 0.0
        self._tau_prev[:] = 0.0
        self._done = False
        self._u_prev[:] = 0.0
        self._ms[:] = 0.0
        self._j = 0
        observe_arms(self._x, self._k, cfg.sim_dt, self._tables[3], self._obs)
        self._measure()
        return self._obs[0].copy(), self._info(np.zeros(2), np.zeros(2, bool), False)

    def _measure(self) -> None:
        """What the controller sees of the state just observed (the deployment conditions)."""
        dep = self.config.deployment
        if dep.ideal:
            return
        noise = self.np_random.standard_normal(4) if dep.noisy else np.zeros(4)
        measure_arm(self._obs[0], self._j, self._dep, noise, self._hist, self._u_prev, self._ms)
        self._j += 1

    def step(self, action):
        if self._done:
            raise RuntimeError("step() called on an ended episode; call reset() first")
        cfg = self._episode
        tau, sat = cfg.clip_action(action, (2,))
        if not cfg.deployment.ideal:
            actuate_arm(tau, cfg.torque_limit, self._dep, self._u_prev)
        self._tau[0] = tau
        plant_p, pay, dist, traj = self._tables
        k0 = int(self._k[0])
        step_arms(self._x, self._k, self._tau, cfg.n_sub, cfg.n_end, cfg.sim_dt, plant_p, pay,
                  dist, traj, cfg.max_angle, cfg.max_rate, self._ctrl, self._work, self._iae_step,
                  self._div, self._obs)
        self._measure()
        self._add_effort(int(self._k[0]) - k0, cfg.sim_dt)
        diverged = bool(self._div[0])
        cost_before = self._cost(self._iae)
        self._iae += self._iae_step[0]
        if diverged:
            reward = -(float(divergence_penalty(self.t, cfg.scenario.duration)) - cost_before)
        else:
            reward = -self._cost(self._iae_step[0])
        truncated = (not diverged) and bool(self._k[0] >= cfg.n_end)
        self._done = diverged or truncated
        return self._obs[0].copy(), reward, diverged, truncated, self._info(tau, sat, diverged)

    def _add_effort(self, n_steps: int, sim_dt: float) -> None:
        # The sampled engine's operations in its order (engine.run_sampled), so the sums are
        # bit for bit those of evaluate(..., timing="sampled").
        u1, u2 = float(self._tau[0, 0]), float(self._tau[0, 1])
        p1, p2 = float(self._tau_prev[0]), float(self._tau_prev[1])
        self._variation += abs(u1 - p1) + abs(u2 - p2)
        self._effort += (u1 * u1 + u2 * u2) * (n_steps * sim_dt)
        self._tau_prev[:] = self._tau[0]

    def _cost(self, iae: np.ndarray) -> float:
        # Elementwise, not ``w @ iae``: BLAS dot kernels differ across CPUs, and the env's
        # numbers are to be bit-identical to evaluate's on every x86-64 machine.
        return float(iae[0] * self._w[0] + iae[1] * self._w[1])

    def _info(self, tau: np.ndarray, sat: np.ndarray, diverged: bool) -> dict[str, Any]:
        cfg = self._episode
        cof = (float(divergence_penalty(self.t, cfg.scenario.duration)) if diverged
               else self._cost(self._iae))
        return {"t": self.t, "iae": self._iae.copy(), "cof": cof, "torque": tau,
                "saturated": sat, "diverged": diverged,
                "payload": payload_at(self.t, self._tables[1]), "effort": self._effort,
                "torque_variation": self._variation}

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without render_mode; use render_mode='rgb_array'")
            return None
        from fohflc_gym.envs.rendering import ArmRenderer

        if self._renderer is None:
            self._renderer = ArmRenderer(self._episode.scenario.plant_params())
        q_ref = self._obs[0, OBS_SLICES["q_ref"]].astype(np.float64)
        return self._renderer.draw(self._x[0, :2], q_ref, payload_at(self.t, self._tables[1]),
                                   self.t)

    def close(self) -> None:
        self._renderer = None
