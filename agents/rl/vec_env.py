"""Provide stable-baselines3 ``VecEnv`` views of the arm envs: the native one, residual control.

`ArmVecEnv` adapts `fohflc_gym.envs.TwoLinkArmVectorEnv` (all copies stepped in one
compiled call, ``autoreset_mode="same_step"``) to SB3's ``VecEnv`` contract: ``dones`` =
terminated or truncated, the reset observation returned on the done step, the last observation in
``infos[i]["terminal_observation"]`` and ``infos[i]["TimeLimit.truncated"]`` set when the episode
was cut by the 4 s limit rather than by divergence (so off-policy algorithms bootstrap from it).

`ResidualVecEnv` wraps any arm ``VecEnv`` (this adapter or SB3's ``DummyVecEnv``): the
agent's action is a correction added to a classical controller's torque.

`RewardScale` multiplies training rewards by a constant (see `agents.rl.config`).

`make_vec_env` is the documented route to train any SB3 algorithm on the arm: an SB3
``VecEnv`` that ``PPO``/``SAC``/``TD3`` accept directly. (``gym.make_vec(...,
vectorization_mode="vector_entry_point")`` gives a *Gymnasium* ``VectorEnv``, which SB3 refuses:
"The environment is of type ... TwoLinkArmVectorEnv, not a Gymnasium environment".)::

    from stable_baselines3 import PPO
    from agents.rl import asinh_policy_kwargs, make_vec_env

    venv = make_vec_env(8, control_dt=0.01, seed=0)          # rewards x100 (reward_scale)
    # or under deployment conditions and a scenario distribution:
    # make_vec_env(8, control_dt=0.01, seed=0, deployment="industrial", scenarios="all",
    #              randomize={"payload": (0.5, 1.5)})
    model = PPO("MlpPolicy", venv, policy_kwargs=asinh_policy_kwargs(), gamma=0.98)
    model.learn(200_000)
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any, cast

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
from stable_baselines3.common.vec_env.base_vec_env import (
    VecEnvIndices,
    VecEnvObs,
    VecEnvStepReturn,
)

from agents.base import ClassicalPolicy
from fohflc_gym.engine import OBS_DIM, OBS_SLICES
from fohflc_gym.envs import TwoLinkArmVectorEnv

_FINAL_KEYS = ("t", "iae", "cof", "diverged")


def _box_obs(obs: VecEnvObs) -> np.ndarray:
    # the arm's observation space is a Box, so SB3's VecEnvObs (array, dict or tuple of arrays)
    # is an array here
    return cast(np.ndarray, obs)
#: The factor on training rewards of the shipped hyperparameters (``reward_scale`` in
#: ``agents/hyperparams/*.yml``) and the default of `make_vec_env`: a step's reward
#: -int|e| dt is ~1e-4 for a good controller at 10 ms.
REWARD_SCALE = 100.0
#: The asinh observation map of the shipped hyperparameters (``obs_asinh_scale``), per
#: observation group of ``OBS_SLICES``: errors 0.01 rad, their rates 0.1 rad/s, the rest 1.
OBS_ASINH_SCALE = {"e": 0.01, "de": 0.1, "q": 1.0, "dq": 1.0, "q_ref": 1.0, "dq_ref": 1.0,
                   "ddq_ref": 1.0, "t": 1.0}


class ArmVecEnv(VecEnv):
    """SB3 ``VecEnv`` over the native `fohflc_gym.envs.TwoLinkArmVectorEnv`.

    Seeding: ``seed(s)`` seeds the arms at the next ``reset()`` from one
    ``np.random.SeedSequence(s)``, a child per arm (the native env's ``reset(seed=s)``), so runs
    with seeds 0 and 1 share no noise stream (SB3's ``s + i`` would give run 0's arm 1 the
    stream of run 1's arm 0). Without reset or sensor noise the arms draw nothing, and the
    episodes are those of ``DummyVecEnv`` of single ``TwoLinkArm-v0`` envs for the same actions.

    Parameters
    ----------
    num_envs : int, default 1
        Number of arms.
    **env_kwargs
        Keyword arguments of the native vector env (``scenario``, ``control_dt``,
        the deployment conditions, ``scenarios``, ``randomize``, ...); an
        ``autoreset_mode`` is dropped (the adapter needs ``"same_step"``).
    """

    def __init__(self, num_envs: int = 1, **env_kwargs: Any) -> None:
        env_kwargs.pop("autoreset_mode", None)
        self.venv = TwoLinkArmVectorEnv(num_envs, autoreset_mode="same_step", **env_kwargs)
        self.render_mode = None
        super().__init__(num_envs, self.venv.single_observation_space,
                         self.venv.single_action_space)
        self._actions: np.ndarray | None = None
        self._seed: int | None = None

    # -- the VecEnv contract ---------------------------------------------------------------

    def seed(self, seed: int | None = None) -> list[int | None]:
        """Seed every arm from ``np.random.SeedSequence(seed)`` at the next ``reset()``.

        Parameters
        ----------
        seed : int, optional
            The seed; None: a random one, as SB3 draws one.

        Returns
        -------
        list of int
            The seed, once per arm.
        """
        if seed is None:
            seed = int(np.random.randint(0, 2**32 - 1, dtype=np.int64))
        self._seed = int(seed)
        return [self._seed] * self.num_envs

    def reset(self) -> np.ndarray:
        """Reset every arm (seeded by `seed` or SB3's per-env seeds, all or none).

        Returns
        -------
        ndarray, shape (num_envs, OBS_DIM)
            The first observations.

        Raises
        ------
        ValueError
            If SB3's per-env seeds are set for some envs but not all.
        """
        seeds = None if all(s is None for s in self._seeds) else list(self._seeds)
        if seeds is not None and any(s is None for s in seeds):
            raise ValueError("ArmVecEnv seeds all envs together: seed() all of them or none")
        seed: int | list[int | None] | None = seeds if self._seed is None else self._seed
        options = self._options[0] or None
        obs, infos = self.venv.reset(seed=seed, options=options)
        self._seed = None
        self.reset_infos = self._split(infos, np.zeros(self.num_envs, bool))
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        """Store the torques for the next `step_wait`.

        Parameters
        ----------
        actions : ndarray, shape (num_envs, 2)
            Joint torques [N m].
        """
        self._actions = np.asarray(actions)

    def step_wait(self) -> VecEnvStepReturn:
        """Step every arm one control period with the stored torques.

        Returns
        -------
        obs : ndarray, shape (num_envs, OBS_DIM)
            The next observations (a reset one where an episode ended).
        rewards : ndarray of float32, shape (num_envs,)
            The rewards.
        dones : ndarray of bool, shape (num_envs,)
            Terminated or truncated.
        infos : list of dict
            One per arm; where done, with the episode's final entries,
            ``terminal_observation`` and ``TimeLimit.truncated``.

        Raises
        ------
        RuntimeError
            If called without `step_async` first.
        """
        if self._actions is None:
            raise RuntimeError("step_wait() without step_async()")
        obs, rewards, terminated, truncated, infos = self.venv.step(self._actions)
        self._actions = None
        dones = terminated | truncated
        info_list = self._split(infos, dones)
        if dones.any():
            final = infos["final_info"]
            for i in np.flatnonzero(dones):
                d = info_list[i]
                for k in _FINAL_KEYS:
                    d[k] = final[k][i]
                if "scenario" in final:
                    d["scenario"] = final["scenario"][i]
                    d["factors"] = {k: float(v[i]) for k, v in final["factors"].items()}
                d["terminal_observation"] = infos["final_obs"][i]
                d["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
        return obs, rewards.astype(np.float32), dones, info_list

    def _split(self, infos: dict[str, Any], dones: np.ndarray) -> list[dict[str, Any]]:
        out = []
        for i in range(self.num_envs):
            d: dict[str, Any] = {k: infos[k][i] for k in ("t", "iae", "cof", "torque", "saturated",
                                                          "diverged", "scenario") if k in infos}
            if "factors" in infos:
                d["factors"] = {k: float(v[i]) for k, v in infos["factors"].items()}
            if not dones[i]:
                d["TimeLimit.truncated"] = False
            out.append(d)
        return out

    def close(self) -> None:
        """Close the native vector env."""
        self.venv.close()

    # -- attributes (the arms are one object: every index sees the same) ----------------------

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """Return an attribute of the native vector env, once per index.

        Parameters
        ----------
        attr_name : str
            The attribute (``render_mode`` is None).
        indices : None, int or iterable of int, optional
            The envs asked for; None: all.

        Returns
        -------
        list
            The value, once per index.
        """
        if attr_name == "render_mode":
            return [None for _ in self._get_indices(indices)]
        value = getattr(self.venv, attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set an attribute of the native vector env (for every arm: they are one object).

        Parameters
        ----------
        attr_name : str
            The attribute.
        value : object
            Its new value.
        indices : None, int or iterable of int, optional
            Ignored: every arm sees the value.
        """
        setattr(self.venv, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None,
                   **method_kwargs) -> list[Any]:
        """Call a method of the native vector env once.

        Parameters
        ----------
        method_name : str
            The method.
        *method_args
            Its positional arguments.
        indices : None, int or iterable of int, optional
            The envs asked for; None: all.
        **method_kwargs
            Its keyword arguments.

        Returns
        -------
        list
            The result, once per index.
        """
        result = getattr(self.venv, method_name)(*method_args, **method_kwargs)
        return [result for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper],
                       indices: VecEnvIndices = None) -> list[bool]:
        """Say whether the envs are wrapped in ``wrapper_class``: never.

        Parameters
        ----------
        wrapper_class : type of gymnasium.Wrapper
            The wrapper asked about.
        indices : None, int or iterable of int, optional
            The envs asked for; None: all.

        Returns
        -------
        list of bool
            False, once per index.
        """
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        """Return no images: the arms do not render.

        Returns
        -------
        list of None
            None, once per arm.
        """
        return [None for _ in range(self.num_envs)]


class ResidualVecEnv(VecEnvWrapper):
    """Residual control: the applied torque is ``base(obs) + action``.

    ``base`` is a classical policy of `agents` (FOHFLC, IOHFLC, PID) discretised for the
    env's ``control_dt``; it sees every observation of every env once, in order, and resets its
    state for an env whose observation time is 0 (a new episode, including SB3's autoresets).
    The agent's action space is ``Box(-residual_scale, residual_scale, (2,))`` in N m; the env
    clips the sum to its torque limit as usual.

    Parameters
    ----------
    venv : VecEnv
        An arm ``VecEnv`` (``ArmVecEnv`` or ``DummyVecEnv`` of ``TwoLinkArm-v0``).
    base : ClassicalPolicy
        The base controller (SB3-style ``predict``).
    residual_scale : float
        Bound of the correction [N m].
    """

    def __init__(self, venv: VecEnv, base: ClassicalPolicy, residual_scale: float) -> None:
        if not residual_scale > 0:
            raise ValueError(f"residual_scale must be > 0 N m, got {residual_scale!r}")
        self.base = base
        self.residual_scale = float(residual_scale)
        act = spaces.Box(-self.residual_scale, self.residual_scale, (2,), dtype=np.float32)
        super().__init__(venv, action_space=act)
        self._obs: np.ndarray | None = None
        self.last_base_torque: np.ndarray | None = None

    def reset(self) -> np.ndarray:
        """Reset the envs and the base controller.

        Returns
        -------
        ndarray
            The first observations.
        """
        obs = _box_obs(self.venv.reset())
        self.base.reset()
        self._obs = np.asarray(obs, dtype=np.float64)
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        """Send the base torque plus the clipped correction to the envs.

        Parameters
        ----------
        actions : ndarray, shape (num_envs, 2)
            The corrections [N m], clipped to ``[-residual_scale, residual_scale]``.

        Raises
        ------
        RuntimeError
            If called before `reset`.
        """
        if self._obs is None:
            raise RuntimeError("step before reset()")
        base, _ = self.base.predict(self._obs)
        self.last_base_torque = np.asarray(base, dtype=np.float64)
        residual = np.clip(np.asarray(actions, dtype=np.float64), -self.residual_scale,
                           self.residual_scale)
        self.venv.step_async(self.last_base_torque + residual)

    def step_wait(self) -> VecEnvStepReturn:
        """Wait for the envs' step, keeping the observations for the base controller.

        Returns
        -------
        tuple
            ``(obs, rewards, dones, infos)`` of the wrapped env.
        """
        obs, rewards, dones, infos = self.venv.step_wait()
        self._obs = np.asarray(obs, dtype=np.float64)
        return obs, rewards, dones, infos


class RewardScale(VecEnvWrapper):
    """Multiply rewards by ``scale`` (training only; infos keep the env's IAE and COF).

    Parameters
    ----------
    venv : VecEnv
        The env.
    scale : float
        Factor > 0.
    """

    def __init__(self, venv: VecEnv, scale: float) -> None:
        super().__init__(venv)
        self.scale = float(scale)

    def reset(self) -> np.ndarray:
        """Reset the wrapped env.

        Returns
        -------
        ndarray
            The first observations.
        """
        return _box_obs(self.venv.reset())

    def step_wait(self) -> VecEnvStepReturn:
        """Wait for the wrapped env's step and scale its rewards.

        Returns
        -------
        tuple
            ``(obs, rewards * scale, dones, infos)``.
        """
        obs, rewards, dones, infos = self.venv.step_wait()
        return obs, rewards * self.scale, dones, infos


class EnvTimer(VecEnvWrapper):
    """Accumulate the wall time spent inside the wrapped env's ``reset``/``step`` [s].

    Parameters
    ----------
    venv : VecEnv
        The env to time.
    """

    def __init__(self, venv: VecEnv) -> None:
        super().__init__(venv)
        self.env_time = 0.0
        self.env_steps = 0

    def reset(self) -> np.ndarray:
        """Reset the wrapped env, timing it.

        Returns
        -------
        ndarray
            The first observations.
        """
        t0 = time.perf_counter()
        obs = _box_obs(self.venv.reset())
        self.env_time += time.perf_counter() - t0
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        """Start the clock and pass the actions on.

        Parameters
        ----------
        actions : ndarray
            The actions of the wrapped env.
        """
        self._t0 = time.perf_counter()
        self.venv.step_async(actions)

    def step_wait(self) -> VecEnvStepReturn:
        """Wait for the wrapped env's step and add its time and steps.

        Returns
        -------
        tuple
            ``(obs, rewards, dones, infos)`` of the wrapped env.
        """
        out = self.venv.step_wait()
        self.env_time += time.perf_counter() - self._t0
        self.env_steps += self.num_envs
        return out


#: Observation groups of TwoLinkArm-v0 (see its docstring) -> entries.
OBS_GROUPS = {name: tuple(range(OBS_DIM)[sl]) for name, sl in OBS_SLICES.items()}


def asinh_scales(groups: dict[str, float]) -> np.ndarray:
    """Expand ``{group: scale}`` into per-entry scales.

    Parameters
    ----------
    groups : dict of str to float
        One scale > 0 per observation group of `OBS_GROUPS`, every group.

    Returns
    -------
    ndarray, shape (15,)
        The scale of each observation entry.

    Raises
    ------
    ValueError
        If a group is missing or unknown, or a scale is not finite and > 0.
    """
    missing = set(OBS_GROUPS) - set(groups)
    unknown = set(groups) - set(OBS_GROUPS)
    if missing or unknown:
        raise ValueError(f"obs_asinh_scale needs exactly the groups {list(OBS_GROUPS)}; "
                         f"missing {sorted(missing)}, unknown {sorted(unknown)}")
    scale = np.empty(sum(len(v) for v in OBS_GROUPS.values()))
    for name, idx in OBS_GROUPS.items():
        v = float(groups[name])
        if not (np.isfinite(v) and v > 0):
            raise ValueError(f"obs_asinh_scale[{name!r}] must be > 0, got {groups[name]!r}")
        scale[list(idx)] = v
    return scale


def asinh_transform(obs: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """Compute ``asinh(obs / scale)``: linear (slope 1/scale) for small values, log for large.

    Parameters
    ----------
    obs : ndarray
        Observations, the last axis the entries.
    scale : ndarray
        The scale of each entry.

    Returns
    -------
    ndarray
        The mapped observations, float64.
    """
    return np.arcsinh(np.asarray(obs, dtype=np.float64) / scale)


class AsinhObservation(VecEnvWrapper):
    """Observations mapped entry-wise by ``asinh(x / scale)`` (fohflc-gym ``obs_asinh_scale``).

    A tracking controller must resolve errors of 1e-3 rad while random exploration produces
    errors of several rad. Running mean/std normalisation (``VecNormalize``) is dominated by the
    early large errors (measured: std of e1 = 3.95 rad after 35k SAC steps), so a 0.01 rad error
    becomes 0.0025 in the network's input. ``asinh(e / 0.01 rad)`` keeps 0.01 rad at 0.88 and
    still represents 4 rad (6.7) without clipping. The transform is fixed (no statistics), and a
    model's record stores the scales, so evaluation applies exactly the same map.

    Parameters
    ----------
    venv : VecEnv
        The env.
    scale : ndarray
        (15,) per-entry scales.
    """

    def __init__(self, venv: VecEnv, scale: np.ndarray) -> None:
        self.scale = np.asarray(scale, dtype=np.float64)
        low = np.full(self.scale.shape, -np.inf)
        super().__init__(venv, observation_space=spaces.Box(low, -low, dtype=np.float64))

    def reset(self) -> np.ndarray:
        """Reset the wrapped env and map its observations.

        Returns
        -------
        ndarray
            The mapped first observations.
        """
        return asinh_transform(_box_obs(self.venv.reset()), self.scale)

    def step_wait(self) -> VecEnvStepReturn:
        """Wait for the wrapped env's step and map its observations.

        Returns
        -------
        tuple
            ``(obs, rewards, dones, infos)``, the observations and each
            ``terminal_observation`` mapped.
        """
        obs, rewards, dones, infos = self.venv.step_wait()
        for i in np.flatnonzero(dones):
            term = infos[i].get("terminal_observation")
            if term is not None:
                infos[i]["terminal_observation"] = asinh_transform(term, self.scale)
        return asinh_transform(_box_obs(obs), self.scale), rewards, dones, infos


def make_vec_env(n_envs: int = 1, *, control_dt: float, reward_scale: float | None = None,
                 seed: int | None = None, monitor: bool = True, **env_kwargs: Any) -> VecEnv:
    """Make ``n_envs`` arms of ``TwoLinkArm-v0`` an SB3 ``VecEnv`` that SB3's algorithms accept.

    The stack, inside out: `ArmVecEnv` (every arm in one compiled call, SB3's autoreset
    and ``terminal_observation``/``TimeLimit.truncated`` infos), ``VecMonitor`` (so SB3's
    ``ep_rew_mean`` is the unscaled episode return, -COF), `RewardScale`. The
    observation map belongs in the policy (`agents.rl.features.asinh_policy_kwargs`), so
    that a saved model sees raw observations wherever it is evaluated.

    Parameters
    ----------
    n_envs : int, default 1
        Number of arms, >= 1.
    control_dt : float
        The env step [s], required: the policy acts through a zero-order hold
        at this period and is only valid at it (``fohflc train-rl`` and the shipped models use
        0.01 s; ``TwoLinkArm-v0`` alone defaults to 1e-3 s). Record it beside the model: a zip
        saved by SB3 does not, and ``fohflc evaluate`` then needs ``--control-dt``.
    reward_scale : float, optional
        Factor on the training rewards, > 0; default
        `REWARD_SCALE` = 100, the shipped hyperparameters' (the reward,
        -int|e| dt per step, is ~1e-4 for a good controller at 10 ms: too small for SB3's
        default learning rates and entropy bonus). 1 trains on the env's own reward.
    seed : int, optional
        The arms' generators are children of ``np.random.SeedSequence(seed)`` at the
        first reset, one per arm (None: unseeded); runs of seeds 0 and 1 share no stream.
    monitor : bool, default True
        Wrap in ``VecMonitor`` (episode returns and lengths in the infos).
    **env_kwargs
        Further arguments of the native vector env: those of ``TwoLinkArm-v0``
        (``scenario``, ``torque_limit``, ``weights``, ``gravity``, the deployment conditions
        ``torque_rate_limit``, ``encoder_resolution``, ``sensor_noise``, ``delay``) and
        ``deployment`` (a profile name, a dict or a ``Deployment``), ``scenarios`` (one drawn
        per episode per arm) and ``randomize`` (``{key: (low, high)}`` factors drawn per
        episode: domain randomisation); see
        `fohflc_gym.envs.two_link_arm_vector.TwoLinkArmVectorEnv`.

    Returns
    -------
    VecEnv
        The stack (``VecMonitor`` and `RewardScale` only where asked for).

    Raises
    ------
    ValueError
        ``n_envs``, ``control_dt``, ``reward_scale`` or ``seed`` out of range,
        or an env argument the vector env does not take, before anything is built.
    """
    import inspect

    from stable_baselines3.common.vec_env import VecMonitor

    from fohflc_gym import validation as check

    if isinstance(n_envs, (bool, np.bool_)) or not isinstance(n_envs, (int, np.integer)) \
            or n_envs < 1:
        raise ValueError(f"n_envs must be an integer >= 1, got {n_envs!r}")
    check.real("control_dt", control_dt, low=0.0, unit="s")
    scale = REWARD_SCALE if reward_scale is None else check.real("reward_scale", reward_scale,
                                                                  low=0.0)
    if seed is not None and (isinstance(seed, (bool, np.bool_))
                             or not isinstance(seed, (int, np.integer)) or seed < 0):
        raise ValueError(f"seed must be None or an integer >= 0, got {seed!r}")
    allowed = [k for k in inspect.signature(TwoLinkArmVectorEnv.__init__).parameters
               if k not in ("self", "num_envs", "autoreset_mode", "render_mode")]
    unknown = sorted(set(env_kwargs) - set(allowed))
    if unknown:
        raise ValueError(f"make_vec_env: the vector env does not take {unknown}; its arguments "
                         f"are {allowed}")
    venv: VecEnv = ArmVecEnv(int(n_envs), control_dt=control_dt, **env_kwargs)
    if seed is not None:
        venv.seed(int(seed))
    if monitor:
        venv = VecMonitor(venv)
    if scale != 1.0:
        venv = RewardScale(venv, scale)
    return venv
