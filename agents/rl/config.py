"""Hyperparameters in the style of RL Baselines3 Zoo: one YAML file per algorithm.

``agents/hyperparams/<algo>.yml`` holds a section per env id, Zoo style::

    fohflc_gym/TwoLinkArm-v0:
      n_timesteps: !!float 1e5
      policy: MlpPolicy
      n_envs: 1
      normalize: {norm_obs: true, norm_reward: false}
      env_kwargs: {control_dt: 0.01, torque_limit: 20.0}
      policy_kwargs: {net_arch: [256, 256]}
      learning_rate: !!float 7.3e-4
      ...

    fohflc_gym/TwoLinkArm-v0/residual:     # merged over the section above with --residual
      residual_scale: 5.0

Differences from the Zoo, on purpose:

- ``policy_kwargs`` and ``normalize`` are YAML mappings, never Python strings (the Zoo ``eval``\\ s
  them; a hyperparameter file should not run code). ``activation_fn`` is a name
  (``relu``, ``tanh``, ``elu``, ``leaky_relu``, ``gelu``); ``normalize: true`` means
  ``{norm_obs: true, norm_reward: true}`` as in the Zoo.
- ``reward_scale`` (fohflc-gym): training rewards are multiplied by it. The env's reward is
  ``-∫|e| dt`` over one step (about 1e-4 for a good controller at 10 ms), far below the
  entropy bonus of SAC's initial temperature; a constant factor does not change the optimal
  policy. Evaluation (``EvalCallback``, ``fohflc evaluate``) always reports the unscaled return,
  i.e. ``-COF``.
- ``residual_scale`` (fohflc-gym, residual agents only): the agent's action is a correction in
  ``[-residual_scale, residual_scale]`` N m added to the base controller's torque.
- ``obs_asinh_scale`` (fohflc-gym): ``{e: 0.01, de: 0.1, q: 1, ...}``, one scale per observation
  group; the agent sees ``asinh(obs / scale)`` (see `agents.rl.vec_env.AsinhObservation`
  for why running normalisation alone fails on this task). The map is the policy's features
  extractor (`agents.rl.features.AsinhObs`), so a saved model is self-contained; it
  cannot be combined with ``normalize.norm_obs`` (reward normalisation is fine).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fohflc_gym.control import KINDS

ENV_ID = "fohflc_gym/TwoLinkArm-v0"
RESIDUAL_SUFFIX = "/residual"
ALGOS = ("sac", "td3", "ppo")
#: Base controllers of residual agents: every registered controller kind (a live view).
RESIDUAL_BASES = KINDS.keys()
HYPERPARAMS_DIR = Path(__file__).resolve().parent.parent / "hyperparams"

# Keys of a section that are not keyword arguments of the SB3 algorithm.
SPECIAL_KEYS = ("n_timesteps", "policy", "n_envs", "normalize", "env_kwargs", "policy_kwargs",
                "reward_scale", "residual_scale", "noise_type", "noise_std", "obs_asinh_scale")
ACTIVATIONS = ("relu", "tanh", "elu", "leaky_relu", "gelu")


@dataclass
class Hyperparams:
    """One algorithm's settings for ``TwoLinkArm-v0``, as read from its YAML file.

    Parameters
    ----------
    algo
        ``"sac"``, ``"td3"`` or ``"ppo"``
    n_timesteps
        default training length
    policy
        SB3 policy name (``"MlpPolicy"``)
    n_envs
        parallel training envs
    normalize
        ``VecNormalize`` keyword arguments, or None for none
    env_kwargs
        keyword arguments of ``gym.make`` (``control_dt``, ``torque_limit``, ...)
    policy_kwargs
        SB3 ``policy_kwargs`` (``activation_fn`` as a name)
    reward_scale
        factor on training rewards
    residual_scale
        bound of the residual correction [N m]
    noise_type
        action noise for off-policy algorithms: None, ``"normal"`` or
        ``"ornstein-uhlenbeck"``
    noise_std
        its standard deviation, as a fraction of the action bound
    obs_asinh_scale
        ``{group: scale}`` of the asinh observation map, or None
    algo_kwargs
        every other key, passed to the SB3 algorithm
    source
        the file (and section) it came from
    """

    algo: str
    n_timesteps: int
    policy: str = "MlpPolicy"
    n_envs: int = 1
    normalize: dict[str, Any] | None = None
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    policy_kwargs: dict[str, Any] = field(default_factory=dict)
    reward_scale: float = 1.0
    residual_scale: float = 5.0
    noise_type: str | None = None
    noise_std: float = 0.1
    obs_asinh_scale: dict[str, float] | None = None
    algo_kwargs: dict[str, Any] = field(default_factory=dict)
    source: str = ""

    def to_dict(self) -> dict[str, Any]:
        """The section in YAML form (what ``config.yml`` of a run records)."""
        d: dict[str, Any] = {"n_timesteps": self.n_timesteps, "policy": self.policy,
                             "n_envs": self.n_envs,
                             "normalize": copy.deepcopy(self.normalize) or False,
                             "env_kwargs": copy.deepcopy(self.env_kwargs),
                             "policy_kwargs": copy.deepcopy(self.policy_kwargs),
                             "reward_scale": self.reward_scale}
        if self.obs_asinh_scale is not None:
            d["obs_asinh_scale"] = dict(self.obs_asinh_scale)
        if self.noise_type is not None:
            d.update(noise_type=self.noise_type, noise_std=self.noise_std)
        d["residual_scale"] = self.residual_scale
        d.update(copy.deepcopy(self.algo_kwargs))
        return d

    def sb3_policy_kwargs(self) -> dict[str, Any]:
        """``policy_kwargs`` with ``activation_fn`` turned into the torch class and, with
        ``obs_asinh_scale``, the asinh map as the policy's features extractor
        (`agents.rl.features.AsinhObs`), so that a saved model is self-contained."""
        kw = copy.deepcopy(self.policy_kwargs)
        name = kw.get("activation_fn")
        if name is not None:
            kw["activation_fn"] = activation_class(name)
        if self.obs_asinh_scale is not None:
            from agents.rl.features import AsinhObs
            from agents.rl.vec_env import asinh_scales

            kw["features_extractor_class"] = AsinhObs
            kw["features_extractor_kwargs"] = {
                "scale": asinh_scales(self.obs_asinh_scale).tolist()}
        return kw


def activation_class(name: str):
    """The torch activation class of a name in `ACTIVATIONS`."""
    import torch.nn as nn

    classes = {"relu": nn.ReLU, "tanh": nn.Tanh, "elu": nn.ELU, "leaky_relu": nn.LeakyReLU,
               "gelu": nn.GELU}
    if name not in classes:
        raise ValueError(f"activation_fn must be one of {ACTIVATIONS}, got {name!r}")
    return classes[name]


def activation_name(cls) -> str:
    """The name (`ACTIVATIONS`) of a torch activation class; ValueError for others."""
    for name in ACTIVATIONS:
        if activation_class(name) is cls:
            return name
    raise ValueError(f"activation {cls!r} is not one of {ACTIVATIONS}")


def check_algo(algo: str) -> str:
    """Validate an algorithm name; ValueError listing the known ones."""
    if algo not in ALGOS:
        raise ValueError(f"unknown algorithm {algo!r}; choose one of {', '.join(ALGOS)}")
    return algo


def algo_class(algo: str):
    """The stable-baselines3 class of ``algo``."""
    from stable_baselines3 import PPO, SAC, TD3

    return {"sac": SAC, "td3": TD3, "ppo": PPO}[check_algo(algo)]


def _normalize(value: Any, where: str) -> dict[str, Any] | None:
    if value in (None, False):
        return None
    if value is True:
        return {"norm_obs": True, "norm_reward": True}
    if isinstance(value, dict):
        allowed = {"norm_obs", "norm_reward", "clip_obs", "clip_reward", "gamma", "epsilon"}
        unknown = set(value) - allowed
        if unknown:
            raise ValueError(f"{where}: normalize has unknown keys {sorted(unknown)}; allowed: "
                             f"{sorted(allowed)}")
        return dict(value)
    raise ValueError(f"{where}: normalize must be true, false or a mapping of VecNormalize "
                     f"arguments, got {value!r}")


def parse_section(algo: str, section: dict[str, Any], source: str = "") -> Hyperparams:
    """Build `Hyperparams` from one YAML section, checking every special key.

    Parameters
    ----------
    algo
        algorithm name
    section
        the mapping under the env id
    source
        where it came from, for error messages
    """
    check_algo(algo)
    if not isinstance(section, dict):
        raise ValueError(f"{source}: the {ENV_ID} section must be a mapping")
    s = copy.deepcopy(section)
    try:
        n_timesteps = int(float(s.pop("n_timesteps")))
    except KeyError:
        raise ValueError(f"{source}: n_timesteps is required") from None
    n_envs = int(s.pop("n_envs", 1))
    if n_envs < 1:
        raise ValueError(f"{source}: n_envs must be >= 1, got {n_envs}")
    env_kwargs = s.pop("env_kwargs", None) or {}
    policy_kwargs = s.pop("policy_kwargs", None) or {}
    for name, v in (("env_kwargs", env_kwargs), ("policy_kwargs", policy_kwargs)):
        if not isinstance(v, dict):
            raise ValueError(f"{source}: {name} must be a YAML mapping (not a Python string), "
                             f"got {v!r}")
    act = policy_kwargs.get("activation_fn")
    if act is not None and act not in ACTIVATIONS:
        raise ValueError(f"{source}: policy_kwargs.activation_fn must be one of {ACTIVATIONS}, "
                         f"got {act!r}")
    noise_type = s.pop("noise_type", None)
    if noise_type not in (None, "normal", "ornstein-uhlenbeck"):
        raise ValueError(f"{source}: noise_type must be normal or ornstein-uhlenbeck, got "
                         f"{noise_type!r}")
    asinh = s.pop("obs_asinh_scale", None)
    if asinh is not None:
        from agents.rl.vec_env import asinh_scales

        if not isinstance(asinh, dict):
            raise ValueError(f"{source}: obs_asinh_scale must be a mapping of observation "
                             f"groups to scales, got {asinh!r}")
        try:
            asinh_scales(asinh)
        except ValueError as exc:
            raise ValueError(f"{source}: {exc}") from None
        norm = _normalize(s.get("normalize"), source)
        if norm and norm.get("norm_obs", True):
            raise ValueError(f"{source}: obs_asinh_scale and normalize.norm_obs cannot be "
                             "combined: the asinh map is part of the policy (its features "
                             "extractor) and would see normalised observations; use one of them")
    hp = Hyperparams(
        algo=algo, n_timesteps=n_timesteps, policy=str(s.pop("policy", "MlpPolicy")),
        n_envs=n_envs, normalize=_normalize(s.pop("normalize", None), source),
        env_kwargs=dict(env_kwargs), policy_kwargs=dict(policy_kwargs),
        reward_scale=float(s.pop("reward_scale", 1.0)),
        residual_scale=float(s.pop("residual_scale", 5.0)),
        noise_type=noise_type, noise_std=float(s.pop("noise_std", 0.1)),
        obs_asinh_scale=None if asinh is None else {k: float(v) for k, v in asinh.items()},
        algo_kwargs=s, source=source)
    if not hp.reward_scale > 0:
        raise ValueError(f"{source}: reward_scale must be > 0, got {hp.reward_scale}")
    if not hp.residual_scale > 0:
        raise ValueError(f"{source}: residual_scale must be > 0 N m, got {hp.residual_scale}")
    return hp


def load_hyperparams(algo: str, path: str | Path | None = None,
                     residual: bool = False) -> Hyperparams:
    """Read the hyperparameters of ``algo`` for ``TwoLinkArm-v0``.

    Parameters
    ----------
    algo
        ``"sac"``, ``"td3"`` or ``"ppo"``
    path
        a YAML file; default ``agents/hyperparams/<algo>.yml``
    residual
        merge the ``fohflc_gym/TwoLinkArm-v0/residual`` section over the main one
    """
    import yaml

    check_algo(algo)
    path = Path(path) if path is not None else HYPERPARAMS_DIR / f"{algo}.yml"
    if not path.is_file():
        raise ValueError(f"hyperparameter file {path} does not exist")
    with open(path) as fh:
        data = yaml.safe_load(fh) or {}
    if ENV_ID not in data:
        raise ValueError(f"{path} has no {ENV_ID!r} section (found: {sorted(data)})")
    section = dict(data[ENV_ID])
    source = f"{path}[{ENV_ID}]"
    if residual and ENV_ID + RESIDUAL_SUFFIX in data:
        section.update(data[ENV_ID + RESIDUAL_SUFFIX] or {})
        source = f"{path}[{ENV_ID}{RESIDUAL_SUFFIX}]"
    return parse_section(algo, section, source)
