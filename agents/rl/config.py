r"""Hyperparameters as RL Baselines3 Zoo files: one YAML file per algorithm, read by both tools.

``agents/hyperparams/<algo>.yml`` runs unchanged in the Zoo
(``python -m rl_zoo3.train --algo sac --env fohflc_gym/TwoLinkArm-v0 --gym-packages fohflc_gym
--conf-file agents/hyperparams/sac.yml``) and in ``fohflc train-rl --algo sac``. A file holds
a section per env id::

    fohflc_gym/TwoLinkArm-v0: &direct
      n_timesteps: !!float 2e5
      policy: MlpPolicy
      n_envs: 1
      normalize: false
      env_kwargs: {scenario: nominal, control_dt: 0.01, torque_limit: 20.0}
      vec_env_wrapper:
        - agents.rl.vec_env.RewardScale: {scale: 100.0}
      policy_kwargs: >-
        dict(net_arch=[64, 64],
        features_extractor_class=get_class_by_name("agents.rl.features.AsinhObs"),
        features_extractor_kwargs=dict(scale=[0.01, 0.01, 0.1, 0.1, 1.0, ...]))
      learning_rate: !!float 7.3e-4
      ...

    fohflc_agents/ResidualTwoLinkArm-v0:   # residual RL: the section above, merged by YAML,
      <<: *direct                          # with the residual env's arguments
      env_kwargs: {scenario: nominal, control_dt: 0.01, torque_limit: 20.0, base: fohflc,
                   residual_scale: 5.0}

The settings fohflc-gym adds to SB3 take the Zoo's own forms:

- **Training reward scale** [-]: ``vec_env_wrapper: [{agents.rl.vec_env.RewardScale: {scale:
  100.0}}]``. The env's reward is ``-∫|e| dt`` over one step (about 1e-4 rad s for a good
  controller at 10 ms), far below the entropy bonus of SAC's initial temperature; a constant
  factor does not change the optimal policy. The wrapper sits outside the monitor, so episode
  returns (``EvalCallback``, ``fohflc evaluate``, the Zoo's ``evaluations.npz``) stay ``-COF``.
- **Observation map**: the asinh map is the policy's features extractor
  (`agents.rl.features.AsinhObs`), given in ``policy_kwargs`` as the Zoo's Python string with
  one scale per observation entry (e [rad], de [rad/s], q, dq, q_ref, dq_ref, ddq_ref, t; the
  same within a group). The agent sees ``asinh(obs / scale)``; see
  `agents.rl.vec_env.AsinhObservation` for why running normalisation alone fails here. The
  map cannot be combined with ``normalize.norm_obs`` (reward normalisation is fine).
- **Residual RL**: the env id ``fohflc_agents/ResidualTwoLinkArm-v0``
  (`agents.rl.zoo.ResidualTwoLinkArmEnv`, registered by ``--gym-packages agents.rl.zoo``) with
  ``env_kwargs`` ``base`` (the controller kind), ``base_gains`` (``"tuned"``, ``"paper"`` or a
  gains file; default ``"tuned"``) and ``residual_scale`` (the correction bound [N m]).
  ``fohflc train-rl --residual KIND`` reads this section; its ``--residual KIND`` replaces
  ``base``, and ``--residual-gains`` (when given) ``base_gains``.
- **Action noise** (TD3): the Zoo's ``noise_type`` (``normal``, ``ornstein-uhlenbeck``) and
  ``noise_std``, the noise's standard deviation in SB3's normalised action units: SB3 adds the
  noise to the action scaled to [-1, 1], then clips, so the torque noise is ``noise_std`` times
  the action's bound (`Hyperparams.action_bound`; 0.1 is 2 N m of the 20 N m clip, 0.5 N m of
  the 5 N m residual), the Zoo's meaning. A ``noise_std`` of 1 or more saturates most
  exploratory actions.

**No Python is evaluated.** The Zoo ``eval``\ s ``policy_kwargs`` (and a string
``normalize``); this loader parses those strings with `ast` and accepts only data: numbers,
strings, lists, ``dict(key=value, ...)``, ``nn.ReLU`` and the other activations of
`ACTIVATIONS` (``nn.Tanh``, ``nn.ELU``, ``nn.LeakyReLU``, ``nn.GELU``), and
``get_class_by_name("...")`` of a name in `ZOO_CLASSES`. Anything else (a call, an import, an
attribute outside that list) is a ``ValueError`` naming it, before anything runs. The Zoo keys
that would import other code (``env_wrapper``, ``callback``, a ``vec_env_wrapper`` other than
``RewardScale``, a dotted ``policy``) are refused likewise.

**Earlier project files** still load: ``policy_kwargs`` as a YAML mapping (``activation_fn`` by
name), and the project-only keys ``reward_scale``, ``obs_asinh_scale`` (``{group: scale}``),
``residual_scale`` and a ``fohflc_gym/TwoLinkArm-v0/residual`` section merged over the main
one; the Zoo refuses those files (it passes unknown keys to the algorithm). A run's
``config.yml`` and every zip's record keep that form.
"""

from __future__ import annotations

import ast
import copy
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, cast

from fohflc_gym.control import KINDS

ENV_ID = "fohflc_gym/TwoLinkArm-v0"
#: The residual agents' env id (registered by `agents.rl.zoo`) and so their section's name.
RESIDUAL_ENV_ID = "fohflc_agents/ResidualTwoLinkArm-v0"
#: The project-only residual section of earlier files, merged over the main section.
RESIDUAL_SUFFIX = "/residual"
ALGOS = ("sac", "td3", "ppo")
#: Base controllers of residual agents: every registered controller kind (a live view).
RESIDUAL_BASES = KINDS.keys()
HYPERPARAMS_DIR = Path(__file__).resolve().parent.parent / "hyperparams"

# Keys of a section that are not keyword arguments of the SB3 algorithm.
SPECIAL_KEYS = ("n_timesteps", "policy", "n_envs", "normalize", "env_kwargs", "policy_kwargs",
                "vec_env_wrapper", "reward_scale", "residual_scale", "noise_type", "noise_std",
                "obs_asinh_scale")
ACTIVATIONS = ("relu", "tanh", "elu", "leaky_relu", "gelu")
#: The Zoo's names of the activations (``nn`` is ``torch.nn`` in the Zoo's ``eval``).
ZOO_ACTIVATIONS = {"nn.ReLU": "relu", "nn.Tanh": "tanh", "nn.ELU": "elu",
                   "nn.LeakyReLU": "leaky_relu", "nn.GELU": "gelu"}
#: The classes a file may name with ``get_class_by_name("...")`` (in ``policy_kwargs``).
ASINH_EXTRACTOR = "agents.rl.features.AsinhObs"
ZOO_CLASSES = (ASINH_EXTRACTOR,)
#: The one ``vec_env_wrapper`` fohflc train-rl understands: the training reward scale.
REWARD_SCALE_WRAPPER = "agents.rl.vec_env.RewardScale"
#: Arguments of the residual env (``fohflc_agents/ResidualTwoLinkArm-v0``) beside the arm's.
RESIDUAL_ENV_KEYS = ("base", "base_gains", "residual_scale")
#: Zoo keys that import code of their own; fohflc train-rl builds its own env stack.
UNSUPPORTED_ZOO_KEYS = ("env_wrapper", "callback", "frame_stack", "monitor_kwargs")
DEFAULT_RESIDUAL_SCALE = 5.0


@dataclass
class Hyperparams:
    """One algorithm's settings for ``TwoLinkArm-v0``, as read from its YAML file.

    Attributes
    ----------
    algo : str
        ``"sac"``, ``"td3"`` or ``"ppo"``.
    n_timesteps : int
        Default training length [env steps].
    policy : str
        SB3 policy name (``"MlpPolicy"``).
    n_envs : int
        Parallel training envs.
    normalize : dict of str to Any or None
        ``VecNormalize`` keyword arguments, or None for none.
    env_kwargs : dict of str to Any
        Keyword arguments of ``gym.make(ENV_ID)`` (``control_dt`` [s], ``torque_limit``
        [N m], ...); the residual env's own arguments are taken out into the fields below.
    policy_kwargs : dict of str to Any
        SB3 ``policy_kwargs`` (``activation_fn`` as a name; the features extractor is
        ``obs_asinh_scale``).
    reward_scale : float
        Factor on training rewards [-].
    residual_scale : float
        Bound of the residual correction [N m].
    noise_type : str or None
        Action noise for off-policy algorithms: None, ``"normal"`` or
        ``"ornstein-uhlenbeck"``.
    noise_std : float
        Its standard deviation in normalised action units [-] (SB3's and the Zoo's meaning:
        the torque noise is ``noise_std * action_bound`` N m, before the clip to the bound).
    obs_asinh_scale : dict of str to float or None
        ``{group: scale}`` of the asinh observation map, or None.
    algo_kwargs : dict of str to Any
        Every other key, passed to the SB3 algorithm.
    source : str
        The file (and section) it came from.
    residual_base : str or None
        The residual env's ``base`` (a controller kind), None if the section has none;
        ``fohflc train-rl --residual KIND`` replaces it.
    residual_gains : str or None
        The residual env's ``base_gains`` (``"tuned"``, ``"paper"`` or a gains file), None if
        the section has none (then ``"tuned"``).
    """

    algo: str
    n_timesteps: int
    policy: str = "MlpPolicy"
    n_envs: int = 1
    normalize: dict[str, Any] | None = None
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    policy_kwargs: dict[str, Any] = field(default_factory=dict)
    reward_scale: float = 1.0
    residual_scale: float = DEFAULT_RESIDUAL_SCALE
    noise_type: str | None = None
    noise_std: float = 0.1
    obs_asinh_scale: dict[str, float] | None = None
    algo_kwargs: dict[str, Any] = field(default_factory=dict)
    source: str = ""
    residual_base: str | None = None
    residual_gains: str | None = None

    @property
    def action_bound(self) -> float:
        """Return the bound of the agent's action [N m]: the residual's, else the torque clip."""
        if self.residual_base is not None:
            return float(self.residual_scale)
        from fohflc_gym.validation import DEFAULT_TORQUE_LIMIT

        return float(self.env_kwargs.get("torque_limit", DEFAULT_TORQUE_LIMIT))

    def to_dict(self) -> dict[str, Any]:
        """Return the section in the project's own form.

        It is what a run's ``config.yml`` and every zip's record hold; `parse_section` reads
        it back.

        Returns
        -------
        dict
            The YAML mapping, with ``reward_scale``, ``obs_asinh_scale`` and
            ``residual_scale`` as plain keys.
        """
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
        """``policy_kwargs`` for the SB3 algorithm.

        Returns
        -------
        dict
            ``policy_kwargs`` with ``activation_fn`` turned into the torch class and, with
            ``obs_asinh_scale``, the asinh map as the policy's features extractor
            (`agents.rl.features.AsinhObs`, one scale per observation entry), so that a saved
            model is self-contained -- the same object the Zoo builds from the file's string.
        """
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
    """Return the torch activation class of a name in `ACTIVATIONS`.

    Parameters
    ----------
    name : str
        ``"relu"``, ``"tanh"``, ``"elu"``, ``"leaky_relu"`` or ``"gelu"``.

    Returns
    -------
    type
        The ``torch.nn`` module class.

    Raises
    ------
    ValueError
        For a name not in `ACTIVATIONS`.
    """
    import torch.nn as nn

    classes = {"relu": nn.ReLU, "tanh": nn.Tanh, "elu": nn.ELU, "leaky_relu": nn.LeakyReLU,
               "gelu": nn.GELU}
    if name not in classes:
        raise ValueError(f"activation_fn must be one of {ACTIVATIONS}, got {name!r}")
    return classes[name]


def activation_name(cls) -> str:
    """Return the name (`ACTIVATIONS`) of a torch activation class.

    Parameters
    ----------
    cls : type
        A ``torch.nn`` module class.

    Returns
    -------
    str
        Its name in `ACTIVATIONS`.

    Raises
    ------
    ValueError
        For a class of no name in `ACTIVATIONS`.
    """
    for name in ACTIVATIONS:
        if activation_class(name) is cls:
            return name
    raise ValueError(f"activation {cls!r} is not one of {ACTIVATIONS}")


def check_algo(algo: str) -> str:
    """Validate an algorithm name.

    Parameters
    ----------
    algo : str
        The name.

    Returns
    -------
    str
        ``algo``, one of `ALGOS`.

    Raises
    ------
    ValueError
        Listing the known ones, for another name.
    """
    if algo not in ALGOS:
        raise ValueError(f"unknown algorithm {algo!r}; choose one of {', '.join(ALGOS)}")
    return algo


def algo_class(algo: str):
    """Return the stable-baselines3 class of ``algo``.

    Parameters
    ----------
    algo : str
        ``"sac"``, ``"td3"`` or ``"ppo"``.

    Returns
    -------
    type
        ``SAC``, ``TD3`` or ``PPO``.

    Raises
    ------
    ValueError
        For another name.
    """
    from stable_baselines3 import PPO, SAC, TD3

    return {"sac": SAC, "td3": TD3, "ppo": PPO}[check_algo(algo)]


# -- the Zoo's Python strings, read as data ------------------------------------------------------

@dataclass(frozen=True)
class ZooName:
    """A name a Zoo string refers to, not imported.

    An activation (``nn.ReLU``) or a class of `ZOO_CLASSES`
    (``get_class_by_name("agents.rl.features.AsinhObs")``).

    Attributes
    ----------
    name : str
        The dotted name as written.
    """

    name: str


_ALLOWED = ("numbers, strings, True/False/None, lists, {...}, dict(key=value, ...), "
            f"{', '.join(ZOO_ACTIVATIONS)} and get_class_by_name(NAME) with NAME one of "
            f"{list(ZOO_CLASSES)}")


def _dotted(node: ast.AST) -> str | None:
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.Attribute):
        head = _dotted(node.value)
        return None if head is None else f"{head}.{node.attr}"
    return None


def _data(node: ast.AST, where: str) -> Any:
    if isinstance(node, ast.Constant) and (node.value is None or
                                           isinstance(node.value, (bool, int, float, str))):
        return node.value
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)) \
            and isinstance(node.operand, ast.Constant) \
            and type(node.operand.value) in (int, float):
        v = cast(float, node.operand.value)  # an int or a float: its type is checked above
        return -v if isinstance(node.op, ast.USub) else v
    if isinstance(node, (ast.List, ast.Tuple)):
        return [_data(e, where) for e in node.elts]
    if isinstance(node, ast.Dict) and all(isinstance(k, ast.Constant) and
                                          isinstance(k.value, str) for k in node.keys):
        keys = cast(list[ast.Constant], node.keys)  # str constants, checked above (no ``**``)
        return {k.value: _data(v, where) for k, v in zip(keys, node.values, strict=True)}
    if isinstance(node, ast.Call):
        func = _dotted(node.func)
        if func == "dict" and not node.args and all(k.arg is not None for k in node.keywords):
            return {k.arg: _data(k.value, where) for k in node.keywords}
        if func == "get_class_by_name" and len(node.args) == 1 and not node.keywords \
                and isinstance(node.args[0], ast.Constant) \
                and node.args[0].value in ZOO_CLASSES:
            return ZooName(node.args[0].value)
    elif (name := _dotted(node)) in ZOO_ACTIVATIONS:
        return ZooName(name)
    raise ValueError(f"{where}: {ast.unparse(node)!r} is not allowed; fohflc-gym reads the "
                     f"Zoo's Python strings as data without evaluating them and accepts "
                     f"{_ALLOWED}")


def zoo_expression(text: str, where: str = "") -> Any:
    """Parse a Zoo hyperparameter string as data; nothing is evaluated or imported.

    A string such as ``"dict(net_arch=[64, 64], ...)"``.

    Parameters
    ----------
    text : str
        The string, as the Zoo would ``eval`` it.
    where : str, default ""
        The file and key, for error messages.

    Returns
    -------
    Any
        Numbers, strings, lists and dicts as Python data; activations and the classes of
        `ZOO_CLASSES` as `ZooName`.

    Raises
    ------
    ValueError
        A syntax error, or anything but the data listed in the module docstring (named).
    """
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        raise ValueError(f"{where}: not a Python expression the Zoo could read ({exc.msg}): "
                         f"{text!r}") from None
    return _data(tree.body, where)


def _asinh_groups(scale: Any, where: str) -> dict[str, float]:
    """``AsinhObs``'s per-entry scales -> ``{group: scale}`` (one value per group)."""
    from agents.rl.vec_env import OBS_GROUPS, asinh_scales

    n = sum(len(v) for v in OBS_GROUPS.values())
    if not isinstance(scale, list) or len(scale) != n or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in scale):
        raise ValueError(f"{where}: features_extractor_kwargs.scale must be a list of {n} "
                         f"numbers, one per observation entry, got {scale!r}")
    groups: dict[str, float] = {}
    for name, idx in OBS_GROUPS.items():
        values = {float(scale[i]) for i in idx}
        if len(values) != 1:
            raise ValueError(f"{where}: features_extractor_kwargs.scale must be the same for "
                             f"the entries {list(idx)} of observation group {name!r}, got "
                             f"{[scale[i] for i in idx]}")
        groups[name] = values.pop()
    try:
        asinh_scales(groups)
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from None
    return groups


def _policy_kwargs(value: Any, where: str) -> tuple[dict[str, Any], dict[str, float] | None]:
    """``policy_kwargs`` (a mapping or the Zoo's string) -> (plain kwargs, asinh groups)."""
    if isinstance(value, str):
        value = zoo_expression(value, f"{where}: policy_kwargs")
    if not isinstance(value, dict):
        raise ValueError(f"{where}: policy_kwargs must be a YAML mapping or the Zoo's string "
                         f"\"dict(...)\", got {value!r}")
    kw = dict(value)
    act = kw.get("activation_fn")
    if isinstance(act, ZooName):
        if act.name not in ZOO_ACTIVATIONS:
            raise ValueError(f"{where}: policy_kwargs.activation_fn must be one of "
                             f"{list(ZOO_ACTIVATIONS)}, got {act.name}")
        kw["activation_fn"] = ZOO_ACTIVATIONS[act.name]
    elif act is not None and act not in ACTIVATIONS:
        raise ValueError(f"{where}: policy_kwargs.activation_fn must be one of {ACTIVATIONS}, "
                         f"got {act!r}")
    fe = kw.pop("features_extractor_class", None)
    fe_kw = kw.pop("features_extractor_kwargs", None)
    for k, v in kw.items():
        if isinstance(v, ZooName):
            raise ValueError(f"{where}: policy_kwargs.{k} = {v.name} is not supported; names "
                             "are allowed in activation_fn and features_extractor_class only")
    if fe is None:
        if fe_kw is not None:
            raise ValueError(f"{where}: policy_kwargs.features_extractor_kwargs without "
                             "features_extractor_class")
        return kw, None
    if not (isinstance(fe, ZooName) and fe.name == ASINH_EXTRACTOR):
        raise ValueError(f"{where}: policy_kwargs.features_extractor_class must be "
                         f"get_class_by_name(\"{ASINH_EXTRACTOR}\"), got {fe!r}")
    if not isinstance(fe_kw, dict) or set(fe_kw) != {"scale"}:
        raise ValueError(f"{where}: features_extractor_kwargs of {ASINH_EXTRACTOR} must be "
                         f"dict(scale=[...]), got {fe_kw!r}")
    return kw, _asinh_groups(fe_kw["scale"], where)


def _reward_scale(value: Any, where: str) -> float:
    """Return the ``scale`` of a ``vec_env_wrapper`` that is exactly the `REWARD_SCALE_WRAPPER`."""
    items = value if isinstance(value, list) else [value]
    if len(items) != 1:
        raise ValueError(f"{where}: vec_env_wrapper must be the one wrapper "
                         f"{REWARD_SCALE_WRAPPER} (fohflc train-rl builds the rest of its env "
                         f"stack itself), got {value!r}")
    item = items[0]
    name, kwargs = (item, {}) if isinstance(item, str) else \
        next(iter(item.items())) if isinstance(item, dict) and len(item) == 1 else (None, None)
    if name != REWARD_SCALE_WRAPPER or not isinstance(kwargs, dict) or set(kwargs) != {"scale"}:
        raise ValueError(f"{where}: vec_env_wrapper must be [{{{REWARD_SCALE_WRAPPER}: "
                         f"{{scale: FACTOR}}}}] (the training reward scale), got {value!r}")
    return _positive(kwargs["scale"], "vec_env_wrapper scale", where)


def _positive(value: Any, name: str, where: str, unit: str = "") -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = math.nan
    if isinstance(value, bool) or not (math.isfinite(v) and v > 0):
        raise ValueError(f"{where}: {name} must be a finite number > 0{unit}, got {value!r}")
    return v


def _normalize(value: Any, where: str) -> dict[str, Any] | None:
    if isinstance(value, str):
        value = zoo_expression(value, f"{where}: normalize")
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


def _one_of(section: dict[str, Any], zoo_key: str, own_key: str, where: str) -> None:
    if zoo_key in section and own_key in section:
        raise ValueError(f"{where}: give {own_key} once: either as {zoo_key} (the Zoo's form) "
                         f"or as {own_key} (fohflc-gym's earlier form), not both")


def parse_section(algo: str, section: dict[str, Any], source: str = "") -> Hyperparams:
    """Build `Hyperparams` from one YAML section, checking every special key.

    Parameters
    ----------
    algo : str
        Algorithm name.
    section : dict of str to Any
        The mapping under the env id, in the Zoo's form or the project's earlier one (see the
        module docstring).
    source : str, default ""
        Where it came from, for error messages.

    Returns
    -------
    Hyperparams
        The settings, the Zoo's forms translated (``vec_env_wrapper`` -> ``reward_scale``,
        the features extractor -> ``obs_asinh_scale``, the residual env's ``env_kwargs`` ->
        ``residual_scale``, ``residual_base``, ``residual_gains``).

    Raises
    ------
    ValueError
        A missing ``n_timesteps``, a value out of range, a Zoo string that is not plain data,
        a Zoo key fohflc train-rl does not support, a setting given in both forms (all named).
    """
    check_algo(algo)
    if not isinstance(section, dict):
        raise ValueError(f"{source}: the {ENV_ID} section must be a mapping")
    s = copy.deepcopy(section)
    for key in UNSUPPORTED_ZOO_KEYS:
        if key in s:
            raise ValueError(f"{source}: {key} is a Zoo key that fohflc train-rl does not "
                             "support (it builds its own env stack and callbacks)")
    try:
        n_timesteps = int(float(s.pop("n_timesteps")))
    except KeyError:
        raise ValueError(f"{source}: n_timesteps is required") from None
    n_envs = int(s.pop("n_envs", 1))
    if n_envs < 1:
        raise ValueError(f"{source}: n_envs must be >= 1, got {n_envs}")
    policy = str(s.pop("policy", "MlpPolicy"))
    if "." in policy:
        raise ValueError(f"{source}: policy must be an SB3 policy name such as MlpPolicy, got "
                         f"{policy!r} (fohflc train-rl imports no policy class from a file)")
    env_kwargs = s.pop("env_kwargs", None) or {}
    if not isinstance(env_kwargs, dict):
        raise ValueError(f"{source}: env_kwargs must be a YAML mapping, got {env_kwargs!r}")
    env_kwargs = dict(env_kwargs)
    policy_kwargs, fe_asinh = _policy_kwargs(s.pop("policy_kwargs", None) or {}, source)

    _one_of(s, "vec_env_wrapper", "reward_scale", source)
    reward_scale = _reward_scale(s.pop("vec_env_wrapper"), source) if "vec_env_wrapper" in s \
        else _positive(s.pop("reward_scale", 1.0), "reward_scale", source)

    if "residual_scale" in s and "residual_scale" in env_kwargs:
        raise ValueError(f"{source}: give residual_scale once: in env_kwargs (the residual "
                         "env's argument) or as a key of its own (fohflc-gym's earlier form)")
    residual_scale = _positive(env_kwargs.pop("residual_scale", s.pop(
        "residual_scale", DEFAULT_RESIDUAL_SCALE)), "residual_scale", source, " N m")
    base = env_kwargs.pop("base", None)
    if base is not None and base not in RESIDUAL_BASES:
        raise ValueError(f"{source}: env_kwargs.base must be a controller kind, one of "
                         f"{list(RESIDUAL_BASES)}, got {base!r}")
    gains = env_kwargs.pop("base_gains", None)
    if gains is not None and not isinstance(gains, str):
        raise ValueError(f"{source}: env_kwargs.base_gains must be 'tuned', 'paper' or a "
                         f"gains file, got {gains!r}")

    noise_type = s.pop("noise_type", None)
    if noise_type not in (None, "normal", "ornstein-uhlenbeck"):
        raise ValueError(f"{source}: noise_type must be normal or ornstein-uhlenbeck, got "
                         f"{noise_type!r}")
    if noise_type is not None and "noise_std" not in s:
        raise ValueError(f"{source}: noise_type needs noise_std, the noise's standard "
                         "deviation in normalised action units (as in the Zoo: 0.1 is a "
                         "tenth of the action's bound)")
    noise_std = _positive(s.pop("noise_std", 0.1), "noise_std", source, "")

    if "obs_asinh_scale" in s and fe_asinh is not None:
        raise ValueError(f"{source}: give the asinh map once: as policy_kwargs' "
                         "features_extractor_class (the Zoo's form) or as obs_asinh_scale "
                         "(fohflc-gym's earlier form), not both")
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
        asinh = {k: float(v) for k, v in asinh.items()}
    else:
        asinh = fe_asinh
    normalize = _normalize(s.pop("normalize", None), source)
    if asinh is not None and normalize and normalize.get("norm_obs", True):
        raise ValueError(f"{source}: the asinh observation map and normalize.norm_obs cannot "
                         "be combined: the map is part of the policy (its features extractor) "
                         "and would see normalised observations; use one of them")
    return Hyperparams(
        algo=algo, n_timesteps=n_timesteps, policy=policy, n_envs=n_envs, normalize=normalize,
        env_kwargs=env_kwargs, policy_kwargs=policy_kwargs, reward_scale=reward_scale,
        residual_scale=residual_scale, noise_type=noise_type, noise_std=noise_std,
        obs_asinh_scale=asinh, algo_kwargs=s, source=source, residual_base=base,
        residual_gains=gains)


#: What YAML's safe loader builds, for the messages that refuse anything else.
SAFE_YAML = ("plain data only: mappings, lists, strings, numbers, booleans, null, with YAML's "
             "!!str/!!int/!!float/!!bool tags, anchors and << merges")


def _tag_name(tag: str) -> str:
    """``tag:yaml.org,2002:python/object:os.system`` as written in a file: ``!!python/...``."""
    return "!!" + tag[len("tag:yaml.org,2002:"):] if tag.startswith("tag:yaml.org,2002:") \
        else tag


def read_yaml(path: str | Path, what: str = "hyperparameter file", loader=None,
              allowed: str = SAFE_YAML) -> Any:
    """Read a YAML file's data with a safe loader: nothing in the file runs code.

    A Python tag (``!!python/object:...``, ``!!python/name:...``) would make PyYAML's full
    loader build objects, and call functions, named by the file; the safe loader refuses it,
    and this turns its multi-line error, and a syntax error, into one line naming the file, the
    line and what is allowed.

    Parameters
    ----------
    path : str or Path
        The file.
    what : str, default "hyperparameter file"
        What the file is, for the messages.
    loader : type, optional
        A ``yaml.SafeLoader`` subclass (default ``yaml.SafeLoader``); it may accept more tags
        (`agents.rl.zoo.read_zoo_config` accepts the Zoo's ``OrderedDict``).
    allowed : str, default SAFE_YAML
        What the loader accepts, for the messages.

    Returns
    -------
    Any
        The file's data.

    Raises
    ------
    ValueError
        The file cannot be read, is not YAML, or holds a tag the loader does not build.
    """
    import yaml

    loader = loader or yaml.SafeLoader
    try:
        with open(path) as fh:
            return yaml.load(fh, Loader=loader)  # noqa: S506  (a SafeLoader or a subclass)
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"{what} {path} cannot be read: {exc}") from None
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        at = f", line {mark.line + 1}" if mark is not None else ""
        problem = " ".join(str(exc.problem or exc.context or "").split())
        tag = re.search(r"for the tag '([^']+)'", problem)
        if isinstance(exc, yaml.constructor.ConstructorError) and tag:
            raise ValueError(f"{what} {path}{at}: the YAML tag {_tag_name(tag.group(1))} is "
                             f"not allowed: the file is read with a safe loader, which never "
                             f"runs code; write {allowed}") from None
        raise ValueError(f"{what} {path}{at}: not valid YAML ({problem})") from None
    except yaml.YAMLError as exc:
        raise ValueError(f"{what} {path}: not valid YAML "
                         f"({' '.join(str(exc).split())})") from None


def load_hyperparams(algo: str, path: str | Path | None = None,
                     residual: bool = False) -> Hyperparams:
    """Read the hyperparameters of ``algo`` for ``TwoLinkArm-v0`` or its residual variant.

    Parameters
    ----------
    algo : str
        ``"sac"``, ``"td3"`` or ``"ppo"``.
    path : str or Path, optional
        A YAML file; default ``agents/hyperparams/<algo>.yml``.
    residual : bool, default False
        Read the residual agents' section: ``fohflc_agents/ResidualTwoLinkArm-v0`` (complete
        in itself; the shipped files merge the main one in with YAML's ``<<``), else an
        earlier file's ``fohflc_gym/TwoLinkArm-v0/residual`` merged over the main section, else
        the main section alone.

    Returns
    -------
    Hyperparams
        The section's settings (`parse_section`).

    Raises
    ------
    ValueError
        Unknown algorithm, a missing file or section, a file that is not YAML or holds a tag
        the safe loader does not build (``!!python/object``, ...), or a bad section (named).
    """
    check_algo(algo)
    path = Path(path) if path is not None else HYPERPARAMS_DIR / f"{algo}.yml"
    if not path.is_file():
        raise ValueError(f"hyperparameter file {path} does not exist")
    data = read_yaml(path) or {}
    if not isinstance(data, dict) or ENV_ID not in data:
        found = sorted(data) if isinstance(data, dict) else type(data).__name__
        raise ValueError(f"{path} has no {ENV_ID!r} section (found: {found})")
    # the source goes into records (train.json): never an absolute path of this machine
    from fohflc_gym.provenance import display_path

    shown = (f"agents/hyperparams/{path.name}"
             if path.resolve().parent == HYPERPARAMS_DIR.resolve() else display_path(path))
    if residual and RESIDUAL_ENV_ID in data:
        return parse_section(algo, data[RESIDUAL_ENV_ID], f"{shown}[{RESIDUAL_ENV_ID}]")
    section = data[ENV_ID]
    source = f"{shown}[{ENV_ID}]"
    if residual and ENV_ID + RESIDUAL_SUFFIX in data:
        section = {**section, **(data[ENV_ID + RESIDUAL_SUFFIX] or {})}
        source = f"{shown}[{ENV_ID}{RESIDUAL_SUFFIX}]"
    return parse_section(algo, section, source)
