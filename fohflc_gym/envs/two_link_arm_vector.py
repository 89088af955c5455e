from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from fohflc_gym.controllers import no_controller
from fohflc_gym.engine import OBS_DIM, WORK_ROWS, observe_arms, step_arms, step_arms_parallel
from fohflc_gym.envs._arm_config import (
    DEFAULT_CONTROL_DT,
    DEFAULT_MAX_ANGLE,
    DEFAULT_MAX_RATE,
    DEFAULT_TORQUE_LIMIT,
    ArmConfig,
)
from fohflc_gym.metrics import divergence_penalty

# Below this many arms one thread is faster than waking numba's pool (measured in
# benchmarks/bench_env.py on 2 cores).
PARALLEL_MIN_ENVS = 32


class TwoLinkArmVectorEnv(VectorEnv):
    """``num_envs`` copies of :class:`~fohflc_gym.envs.two_link_arm.TwoLinkArmEnv` stepped in one
    compiled call.

    Made by ``gym.make_vec("fohflc_gym/TwoLinkArm-v0", num_envs=N,
    vectorization_mode="vector_entry_point", **kwargs)`` with the single env's arguments (see its
    docstring for spaces, reward and episode end). All copies share one scenario; each has its
    own clock, so episodes end independently and are reset by Gymnasium's autoreset:
    ``autoreset_mode="next_step"`` (default, ``AutoresetMode.NEXT_STEP``): the step after an
    episode ends returns the reset observation, reward 0 and ``terminated = truncated = False``,
    and ignores that env's action; ``"same_step"`` (``AutoresetMode.SAME_STEP``, what
    stable-baselines3's VecEnv expects): the step that ends an episode already returns the reset
    observation, with the last one in ``infos["final_obs"]`` and that env's final ``iae``,
    ``cof``, ``diverged``, ``t`` in ``infos["final_info"]``. Seeding with an int
    ``s`` seeds env ``i`` with ``s + i``, as ``SyncVectorEnv`` does, so the vector env and N
    single envs give the same episodes.

    ``infos`` holds arrays ``t``, ``iae`` (N, 2), ``cof``, ``saturated`` (N, 2), ``diverged``.

    Version History: v0: initial version.
    """

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int = 1, scenario="nominal",
                 control_dt: float = DEFAULT_CONTROL_DT, sim_dt: float | None = None,
                 torque_limit: float = DEFAULT_TORQUE_LIMIT, weights=(1.0, 1.0),
                 max_angle: float = DEFAULT_MAX_ANGLE, max_rate: float = DEFAULT_MAX_RATE,
                 reset_noise_scale: float = 0.0, render_mode: str | None = None,
                 gravity: str | None = None,
                 autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP) -> None:
        modes = {"next_step": AutoresetMode.NEXT_STEP, "same_step": AutoresetMode.SAME_STEP}
        mode = modes.get(autoreset_mode, autoreset_mode)
        if mode not in modes.values():
            raise ValueError(f"autoreset_mode must be one of {list(modes)}, got "
                             f"{autoreset_mode!r}")
        self.metadata = {**self.metadata, "autoreset_mode": mode}
        if (isinstance(num_envs, (bool, np.bool_))
                or not (isinstance(num_envs, (int, np.integer)) and num_envs >= 1)):
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        if render_mode is not None:
            raise ValueError("render_mode is not supported by the vector env; render a single "
                             "TwoLinkArm-v0 instead")
        self.num_envs = int(num_envs)
        self.config = ArmConfig.build(scenario, control_dt, sim_dt, torque_limit, weights,
                                      max_angle, max_rate, reset_noise_scale, gravity)
        self.render_mode = None
        self.single_action_space = self.config.action_space()
        self.single_observation_space = self.config.observation_space()
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        n = self.num_envs
        self._w = np.asarray(self.config.weights)
        self._tables = self.config.tables()
        self._x = np.zeros((n, 4))
        self._k = np.zeros(n, dtype=np.int64)
        self._ctrl = no_controller()
        self._work = np.empty((n, WORK_ROWS, 4))
        self._iae_step = np.zeros((n, 2))
        self._iae = np.zeros((n, 2))
        self._div = np.zeros(n, dtype=np.bool_)
        self._obs = np.zeros((n, OBS_DIM))
        self._autoreset = np.zeros(n, dtype=np.bool_)
        self._rngs = [seeding.np_random()[0] for _ in range(n)]
        self._kernel = step_arms_parallel if n >= PARALLEL_MIN_ENVS else step_arms

    def reset(self, *, seed: int | list[int | None] | None = None,
              options: dict[str, Any] | None = None):
        # Check everything (options and seeds) before touching the envs: a reset that raises
        # leaves every copy, its physics and its generator exactly as they were.
        cfg, x = self.config.for_episode(options)
        tables = cfg.tables()
        if seed is None:
            seeds = [None] * self.num_envs
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, (bool, np.bool_)):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        elif isinstance(seed, (list, tuple)):
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"seed must be an int or a list of {self.num_envs} seeds, "
                                 f"got {len(seeds)}")
        else:
            raise ValueError(f"seed must be None, an int or a list of {self.num_envs} seeds, "
                             f"got {seed!r}")
        if seed is not None:
            rngs = [seeding.np_random(s)[0] for s in seeds]
            self._np_random, self._np_random_seed = seeding.np_random(seeds[0])
            self._rngs = rngs
        self.config = cfg
        self._tables = tables
        self._reset_envs(np.ones(self.num_envs, dtype=np.bool_), x)
        return self._obs.copy(), self._infos(np.zeros((self.num_envs, 2), bool))

    def _reset_envs(self, mask: np.ndarray, x: np.ndarray | None = None) -> None:
        x = np.zeros(4) if x is None else x
        for i in np.flatnonzero(mask):
            self._x[i] = self.config.initial_state(x, self._rngs[i])
        self._k[mask] = 0
        self._iae[mask] = 0.0
        self._autoreset[mask] = False
        observe_arms(self._x, self._k, self.config.sim_dt, self._tables[3], self._obs)

    def step(self, actions):
        cfg = self.config
        tau, sat = cfg.clip_action(actions, (self.num_envs, 2))
        resetting = self._autoreset.copy()
        # An env being reset does not move: hold it at its end index so the kernel does nothing.
        k_saved = self._k.copy()
        self._k[resetting] = cfg.n_end
        plant_p, pay, dist, traj = self._tables
        self._kernel(self._x, self._k, tau, cfg.n_sub, cfg.n_end, cfg.sim_dt, plant_p, pay, dist,
                     traj, cfg.max_angle, cfg.max_rate, self._ctrl, self._work, self._iae_step,
                     self._div, self._obs)
        self._k[resetting] = k_saved[resetting]
        cost_before = self._cost(self._iae)
        self._iae += self._iae_step
        rewards = -self._cost(self._iae_step)
        div = self._div.copy()
        if div.any():
            t_div = self._k[div] * cfg.sim_dt
            rewards[div] = -(divergence_penalty(t_div, cfg.scenario.duration) - cost_before[div])
        terminated = div & ~resetting
        truncated = (self._k >= cfg.n_end) & ~div & ~resetting
        if resetting.any():
            self._reset_envs(resetting)
            rewards[resetting] = 0.0
            sat[resetting] = False
        done = terminated | truncated
        infos = self._infos(sat)
        infos["diverged"] = terminated.copy()
        if terminated.any():
            infos["cof"][terminated] = divergence_penalty(self._k[terminated] * cfg.sim_dt,
                                                          cfg.scenario.duration)
        if self.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP:
            if done.any():
                final_obs = np.full(self.num_envs, None, dtype=object)
                for i in np.flatnonzero(done):
                    final_obs[i] = self._obs[i].copy()
                infos["final_obs"], infos["_final_obs"] = final_obs, done.copy()
                infos["final_info"] = {k: infos[k].copy() for k in ("t", "iae", "cof",
                                                                     "diverged")}
                infos["_final_info"] = done.copy()
                self._reset_envs(done)
        else:
            self._autoreset = done
        return self._obs.copy(), rewards, terminated, truncated, infos

    def _cost(self, iae: np.ndarray) -> np.ndarray:
        # Elementwise, not ``iae @ w``: BLAS kernels differ across CPUs (see TwoLinkArmEnv).
        return iae[:, 0] * self._w[0] + iae[:, 1] * self._w[1]

    def _infos(self, sat: np.ndarray) -> dict[str, Any]:
        cof = self._cost(self._iae)
        return {"t": self._k * self.config.sim_dt, "iae": self._iae.copy(), "cof": cof,
                "saturated": sat, "diverged": np.zeros(self.num_envs, dtype=np.bool_)}
