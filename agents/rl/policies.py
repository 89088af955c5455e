"""Policies for the comparison: classical controllers, trained SB3 models, residual hybrids.

Every policy here has SB3's ``predict(obs, state, episode_start, deterministic)`` and a
``control_dt``, so one evaluation loop serves them all.

**Loading never runs code unless the user opts in.** An SB3 ``.zip`` holds pickled Python
objects (spaces, schedules, the policy class) in its ``data`` entry; ``SAC.load`` unpickles them,
and a crafted zip executes arbitrary code that way. This module therefore

- resolves a bare name (``sac``, ``ppo``, ``residual-sac``) only to the models shipped in the
  package folder ``agents/models/``, never to a file in the current directory;
- loads a zip written by ``fohflc train-rl`` (it carries a ``fohflc_gym.json`` record) without
  unpickling anything: the architecture (policy class, ``net_arch``, activation, features
  extractor, action bounds) comes from the JSON record and the weights from ``policy.pth``
  through ``torch.load(..., weights_only=True)``;
- loads any other SB3 zip (SAC, TD3 or PPO, no record) only with ``trust_pickle=True``
  (``--trust-pickle``), after its JSON parts were checked: a model trained for another
  observation or action space, or of another algorithm, is rejected before anything is
  unpickled.

**Two evaluation precisions.** ``precision="float64"`` (the default) runs the policy's
deterministic action in float64 with a fixed order of operations (`agents.rl.mlp`): the
same COF on every x86-64 CPU. ``precision="torch"`` runs the SB3 policy's own float32
``predict``, whose COF differs between CPUs and BLAS settings by the spread measured in
``benchmarks/results/policy_spread.json`` (the closed loop amplifies float32 rounding).
"""

from __future__ import annotations

import io
import json
import warnings
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from agents import POLICIES
from agents.gains import (  # noqa: F401  (read_gains ... stay importable from here)
    DEFAULT_AGENT_CONTROL_DT,
    MODELS_DIR,
    classical_policy,
    policy_from_gains,
    read_gains,
    read_options,
    tuned_gains_path,
)
from agents.rl.config import ALGOS, ENV_ID, algo_class
from agents.rl.record import (  # noqa: F401  (their owner; importable from here too)
    META_FORMAT,
    META_NAME,
    verify_model,
    write_meta,
)
from fohflc_gym import validation as check
from fohflc_gym.engine import OBS_DIM
from fohflc_gym.validation import DEFAULT_TORQUE_LIMIT

if TYPE_CHECKING:
    from agents.rl.mlp import Float64Policy

#: Trained policies shipped with the package: name -> file in ``agents/models/``.
SHIPPED = {"sac": "sac.zip", "ppo": "ppo.zip", "residual-sac": "residual_sac.zip"}
#: Classical gains tuned at the agents' control_dt: kind -> file in ``agents/models/``.
TUNED_GAINS = {kind: f"{kind}_tuned_dt{DEFAULT_AGENT_CONTROL_DT:g}.json" for kind in POLICIES}


# -- model files -------------------------------------------------------------------------------

PRECISIONS = ("float64", "torch")
#: SB3 policy class of each algorithm: (module, class name).
POLICY_CLASSES = {"sac": ("stable_baselines3.sac.policies", "SACPolicy"),
                  "td3": ("stable_baselines3.td3.policies", "TD3Policy"),
                  "ppo": ("stable_baselines3.common.policies", "ActorCriticPolicy")}
FEATURES_EXTRACTORS = {"AsinhObs": "agents.rl.features"}


@dataclass
class ModelInfo:
    """What the JSON parts of a model zip say, read without unpickling anything.

    Attributes
    ----------
    path : Path
        The zip.
    algo : str
        ``"sac"``, ``"td3"`` or ``"ppo"``.
    obs_shape : tuple of int
        Observation shape it was trained on.
    action_shape : tuple of int
        Action shape.
    action_low : ndarray or None
        Action lower bound (per entry), if readable.
    action_high : ndarray or None
        Action upper bound.
    meta : dict of str to Any or None
        The fohflc-gym record (``fohflc_gym.json``), or None for a plain SB3 zip.
    data : dict of str to Any or None
        SB3's ``data`` entry (JSON; pickled values stay base64 text).
    """

    path: Path
    algo: str
    obs_shape: tuple[int, ...]
    action_shape: tuple[int, ...]
    action_low: np.ndarray | None
    action_high: np.ndarray | None
    meta: dict[str, Any] | None
    data: dict[str, Any] | None = None


def _bound(text: Any) -> np.ndarray | None:
    if not isinstance(text, str):
        return None
    try:
        return np.array(text.strip("[]").split(), dtype=np.float64)
    except ValueError:
        return None


def algo_of(data: dict[str, Any]) -> str | None:
    """Tell the SB3 algorithm of a zip's ``data`` JSON.

    SAC and TD3 by their policy module, PPO by ``ActorCriticPolicy`` plus PPO-only keys
    (``clip_range``, ``n_epochs``; A2C has neither).

    Parameters
    ----------
    data : dict of str to Any
        The zip's ``data`` member, parsed.

    Returns
    -------
    str or None
        ``"sac"``, ``"td3"`` or ``"ppo"``; None for anything else.
    """
    pc = data.get("policy_class")
    module = str(pc.get("__module__", "")) if isinstance(pc, dict) else ""
    for a in ("sac", "td3"):
        if module.startswith(f"stable_baselines3.{a}."):
            return a
    if module.startswith("stable_baselines3.common.") and "n_epochs" in data \
            and "clip_range" in data:
        return "ppo"
    return None


def inspect_model(path: str | Path) -> ModelInfo:
    """Read a model zip's algorithm, spaces and fohflc-gym record without unpickling.

    Parameters
    ----------
    path : str or Path
        The model zip.

    Returns
    -------
    ModelInfo
        What the zip holds.

    Raises
    ------
    ValueError
        Missing, a folder (not a file), not an SB3 zip, or an algorithm other than SAC, TD3, PPO.
    """
    path = check.existing_file("policy file", path)  # a folder, or nothing there: ValueError
    try:
        with zipfile.ZipFile(path) as z:
            names = z.namelist()
            data = json.loads(z.read("data"))
            meta = json.loads(z.read(META_NAME)) if META_NAME in names else None
    except (zipfile.BadZipFile, KeyError, json.JSONDecodeError, OSError, UnicodeDecodeError) \
            as exc:
        raise ValueError(f"{path} is not a stable-baselines3 model zip: {exc}") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path} is not a stable-baselines3 model zip: malformed data entry")
    if meta is not None and not isinstance(meta, dict):
        raise ValueError(f"{path}: its fohflc-gym record is malformed: it must be a JSON "
                         f"object, got {type(meta).__name__}")
    algo = algo_of(data)
    if meta is not None and meta.get("algo") in ALGOS:
        algo = meta["algo"]
    if algo is None:
        pc = data.get("policy_class")
        module = pc.get("__module__", "") if isinstance(pc, dict) else ""
        raise ValueError(f"{path}: unknown algorithm (policy class module {module!r}); "
                         f"fohflc-gym loads {', '.join(a.upper() for a in ALGOS)} models")
    obs, act = data.get("observation_space", {}), data.get("action_space", {})
    if not isinstance(obs, dict) or not isinstance(act, dict) or "_shape" not in obs \
            or "_shape" not in act:
        raise ValueError(f"{path}: the model's observation or action space is not a Box "
                         "(TwoLinkArm-v0 has Box observations and actions)")
    return ModelInfo(path=path, algo=algo, obs_shape=tuple(obs["_shape"]),
                     action_shape=tuple(act["_shape"]), action_low=_bound(act.get("low")),
                     action_high=_bound(act.get("high")), meta=meta, data=data)


def policy_record(model, algo: str) -> dict[str, Any]:
    """Record what `build_policy` needs to rebuild ``model.policy`` without unpickling.

    Parameters
    ----------
    model : stable_baselines3.common.base_class.BaseAlgorithm
        The SB3 model.
    algo : str
        Its algorithm, ``"sac"``, ``"td3"`` or ``"ppo"``.

    Returns
    -------
    dict of str to Any
        The policy class, the observation shape, the action bounds and ``policy_kwargs`` with
        classes as names (JSON data).

    Raises
    ------
    ValueError
        A policy keyword that is not plain data (a custom class) -- such a
        model can only be loaded through SB3's pickles.
    """
    from agents.rl.config import activation_name

    kw: dict[str, Any] = {}
    for k, v in dict(model.policy_kwargs or {}).items():
        if k == "activation_fn":
            v = activation_name(v)
        elif k == "features_extractor_class":
            if v.__name__ not in FEATURES_EXTRACTORS or \
                    v.__module__ != FEATURES_EXTRACTORS[v.__name__]:
                raise ValueError(f"features extractor {v.__module__}.{v.__name__} cannot be "
                                 "recorded as data")
            v = v.__name__
        try:
            json.dumps(v)
        except TypeError:
            raise ValueError(f"policy_kwargs[{k!r}] = {v!r} is not plain data") from None
        kw[k] = v
    if algo == "ppo":  # PPO passes use_sde to its policy outside policy_kwargs
        kw.setdefault("use_sde", bool(model.use_sde))
    policy = model.policy
    return {"class": POLICY_CLASSES[algo][1],
            "observation_shape": list(policy.observation_space.shape),
            "action_low": [float(x) for x in policy.action_space.low],
            "action_high": [float(x) for x in policy.action_space.high],
            "policy_kwargs": kw}


def _sb3_kwargs(kw: dict[str, Any]) -> dict[str, Any]:
    """JSON ``policy_kwargs`` -> constructor arguments (names -> classes)."""
    import importlib

    from agents.rl.config import activation_class

    out = dict(kw)
    if out.get("activation_fn") is not None:
        out["activation_fn"] = activation_class(out["activation_fn"])
    fe = out.get("features_extractor_class")
    if fe is not None:
        if fe not in FEATURES_EXTRACTORS:
            raise ValueError(f"unknown features extractor {fe!r} in the record")
        out["features_extractor_class"] = getattr(
            importlib.import_module(FEATURES_EXTRACTORS[fe]), fe)
    return out


def _record_policy(info: ModelInfo) -> dict[str, Any]:
    """Return the record's ``policy`` entry.

    For records of format 1 (before it existed) it is derived from the recorded
    hyperparameters and the JSON parts of ``data``.
    """
    meta = info.meta or {}
    rec = meta.get("policy")
    if rec:
        return rec
    data = info.data or {}
    pk = data.get("policy_kwargs")
    if not isinstance(pk, dict) or ":serialized:" in pk:
        pk = dict((meta.get("hyperparams") or {}).get("policy_kwargs") or {})
    if info.action_low is None or info.action_high is None:
        raise ValueError(f"{info.path}: the action bounds are not readable")
    return {"class": POLICY_CLASSES[info.algo][1], "observation_shape": list(info.obs_shape),
            "action_low": info.action_low.tolist(), "action_high": info.action_high.tolist(),
            "policy_kwargs": pk}


def build_policy(info: ModelInfo):
    """Build the SB3 policy of a zip with a fohflc-gym record, unpickling nothing.

    The architecture comes from the record, the weights from ``policy.pth`` with
    ``torch.load(weights_only=True)``.

    Parameters
    ----------
    info : ModelInfo
        What `inspect_model` read from the zip.

    Returns
    -------
    stable_baselines3.common.policies.BasePolicy
        The policy, in evaluation mode.

    Raises
    ------
    ValueError
        If the record names another policy class, the weights cannot be read as plain tensors,
        or the record's ``policy_kwargs`` or the weights do not fit the architecture.
    """
    import importlib

    import torch
    from gymnasium import spaces

    rec = _record_policy(info)
    module, cls_name = POLICY_CLASSES[info.algo]
    if rec.get("class") != cls_name:
        raise ValueError(f"{info.path}: record names policy class {rec.get('class')!r}, "
                         f"expected {cls_name} for {info.algo.upper()}")
    cls = getattr(importlib.import_module(module), cls_name)
    shape = tuple(int(n) for n in rec["observation_shape"])
    obs_space = spaces.Box(-np.inf, np.inf, shape, dtype=np.float64)
    act_space = spaces.Box(np.asarray(rec["action_low"], np.float32),
                           np.asarray(rec["action_high"], np.float32), dtype=np.float32)
    try:
        with zipfile.ZipFile(info.path) as z:
            payload = z.read("policy.pth")
        state = torch.load(io.BytesIO(payload), map_location="cpu", weights_only=True)
    except (KeyError, zipfile.BadZipFile, RuntimeError, OSError) as exc:
        raise ValueError(f"{info.path}: cannot read the weights (policy.pth) as plain tensors: "
                         f"{exc}") from None
    with torch.random.fork_rng(devices=[]):  # the throw-away initial weights use no global RNG
        try:
            policy = cls(obs_space, act_space, lambda _: 0.0, **_sb3_kwargs(rec["policy_kwargs"]))
        except TypeError as exc:
            raise ValueError(f"{info.path}: the record's policy_kwargs do not fit {cls_name}: "
                             f"{exc}") from None
    try:
        policy.load_state_dict(state)
    except RuntimeError as exc:
        raise ValueError(f"{info.path}: the weights do not fit the recorded architecture: "
                         f"{str(exc).splitlines()[0]}") from None
    policy.set_training_mode(False)
    return policy


class LearnedPolicy:
    """A trained SB3 policy as a policy on raw ``TwoLinkArm-v0`` observations.

    Applies what the record says lives outside the network (format-1 records: the asinh map;
    a ``VecNormalize``'s statistics, stored as numbers) and, for a residual agent, adds the base
    controller's torque to the network's correction.

    Parameters
    ----------
    model : stable_baselines3.common.policies.BasePolicy or BaseAlgorithm
        The SB3 policy object (``SACPolicy``, ``TD3Policy``, ``ActorCriticPolicy``) or
        a whole SB3 model (its ``.policy`` is used).
    meta : dict of str to Any
        Its fohflc-gym record.
    name : str
        Label in tables and plots.
    precision : str, default "float64"
        ``"float64"`` (bit-reproducible, `agents.rl.mlp`) or ``"torch"``
        (SB3's float32 ``predict``).

    Raises
    ------
    ValueError
        For another ``precision``, or a policy float64 evaluation cannot reproduce
        (`agents.rl.mlp.from_sb3_policy`).
    """

    def __init__(self, model, meta: dict[str, Any], name: str,
                 precision: str = "float64") -> None:
        if precision not in PRECISIONS:
            raise ValueError(f"precision must be one of {PRECISIONS}, got {precision!r}")
        self.model = getattr(model, "policy", model)
        self.meta = meta
        self.name = name
        self.precision = precision
        self.path: Path | None = None
        self.algo = meta.get("algo", "?")
        env_kwargs = meta.get("env_kwargs", {})
        self.control_dt = float(env_kwargs.get("control_dt", DEFAULT_AGENT_CONTROL_DT))
        self.torque_limit = float(env_kwargs.get("torque_limit", DEFAULT_TORQUE_LIMIT))
        asinh = meta.get("obs_asinh_scale")
        self._asinh = None
        if asinh is not None and not meta.get("obs_asinh_in_policy"):
            self._asinh = np.ascontiguousarray(asinh, dtype=np.float64)
        norm = meta.get("normalize")
        self._norm = None
        if norm:
            self._norm = (np.ascontiguousarray(norm["mean"], dtype=np.float64),
                          np.ascontiguousarray(norm["var"], dtype=np.float64),
                          float(norm["epsilon"]), float(norm["clip_obs"]))
        from agents.rl.mlp import from_sb3_policy

        self.f64 = from_sb3_policy(self.model) if precision == "float64" else None
        res = meta.get("residual")
        self.base = None
        self.residual_scale = None
        if res:
            gains = {**res["params"], "__options__": res.get("options")}
            self.base = classical_policy(res["base"], self.control_dt, gains, self.torque_limit)
            self.residual_scale = float(res["residual_scale"])

    @property
    def kind(self) -> str:
        """The policy's kind: the algorithm, ``"residual-"`` before it for a residual agent."""
        return f"residual-{self.algo}" if self.base is not None else self.algo

    def normalize_obs(self, obs: np.ndarray) -> np.ndarray:
        """Map raw observations to the SB3 policy's input, in float64.

        What the record says is applied outside the network: the format-1 asinh map, then
        the normalisation.

        Parameters
        ----------
        obs : ndarray, shape (OBS_DIM,) or (N, OBS_DIM)
            Raw observations.

        Returns
        -------
        ndarray
            The network's input, of the same shape.
        """
        from agents.rl.mlp import asinh_map, normalize_map

        x = np.ascontiguousarray(obs, dtype=np.float64)
        single = x.ndim == 1
        x = x.reshape(1, -1) if single else x
        if self._asinh is not None:
            x = asinh_map(x, self._asinh)
        if self._norm is not None:
            x = normalize_map(x, *self._norm)
        return x[0] if single else x

    def reset(self) -> None:
        """Reset the base controller of a residual agent (the network keeps no state)."""
        if self.base is not None:
            self.base.reset()

    def predict(self, observation, state=None, episode_start=None,
                deterministic: bool = True) -> tuple[np.ndarray, None]:
        """Return the joint torques for raw observations, as an SB3 model does.

        Parameters
        ----------
        observation : array_like, shape (OBS_DIM,) or (N, OBS_DIM)
            Raw observations of ``TwoLinkArm-v0``.
        state : object, optional
            Ignored; returned as None.
        episode_start : array_like of bool, shape (N,), optional
            Rows that start an episode (passed to a residual agent's base controller).
        deterministic : bool, default True
            The deterministic action; False samples one, with ``precision="torch"`` only.

        Returns
        -------
        action : ndarray, shape (2,) or (N, 2)
            Joint torques [N m] (a residual agent's: the base's plus the clipped correction).
        state : None
            Always None.

        Raises
        ------
        ValueError
            For an observation of another shape, or ``deterministic=False`` with
            ``precision="float64"``.
        """
        obs = np.asarray(observation, dtype=np.float64)
        if obs.shape[-1:] != (OBS_DIM,) or obs.ndim not in (1, 2):
            raise ValueError(f"observation must have shape ({OBS_DIM},) or (N, {OBS_DIM}), "
                             f"got {obs.shape}")
        x = self.normalize_obs(obs)
        if self.precision == "float64":
            if not deterministic:
                raise ValueError("precision='float64' computes the deterministic action; use "
                                 "precision='torch' for sampled actions")
            action = cast("Float64Policy", self.f64)(x)  # __init__ builds it for "float64"
        else:
            action, _ = self.model.predict(x.astype(np.float32), deterministic=deterministic)
            action = np.asarray(action, dtype=np.float64)
        if self.base is not None:
            base, _ = self.base.predict(obs, episode_start=episode_start)
            scale = cast(float, self.residual_scale)  # __init__ sets it with the base
            action = base + np.clip(action, -scale, scale)
        return action, None

    def __repr__(self) -> str:
        """Return the name, algorithm, control period and precision."""
        return (f"LearnedPolicy({self.name!r}, algo={self.algo}, control_dt={self.control_dt}, "
                f"precision={self.precision})")


def check_model_spaces(info: ModelInfo, torque_limit: float = DEFAULT_TORQUE_LIMIT) -> None:
    """Check that the model was trained on ``TwoLinkArm-v0``'s observation and action spaces.

    Parameters
    ----------
    info : ModelInfo
        What `inspect_model` read from the zip.
    torque_limit : float, default DEFAULT_TORQUE_LIMIT
        The action bound [N m] expected when the record does not give one.

    Raises
    ------
    ValueError
        If the observation or action shape differs, or the action bound is not the recorded
        torque limit (a residual agent's: its correction bound) [N m].
    """
    if info.obs_shape != (OBS_DIM,):
        raise ValueError(f"{info.path} was trained for observations of shape {info.obs_shape}, "
                         f"but {ENV_ID} observations have shape ({OBS_DIM},)")
    if info.action_shape != (2,):
        raise ValueError(f"{info.path} was trained for actions of shape {info.action_shape}, "
                         f"but {ENV_ID} actions are 2 joint torques, shape (2,)")
    res = (info.meta or {}).get("residual")
    bound = float(res["residual_scale"]) if res else float(
        (info.meta or {}).get("env_kwargs", {}).get("torque_limit", torque_limit))
    if info.action_high is not None and not np.allclose(info.action_high, bound):
        what = "a residual correction bound" if res else "a torque limit"
        raise ValueError(f"{info.path} was trained for actions bounded by "
                         f"{info.action_high.tolist()}, not by {what} of {bound:g} N m")


def load_learned(spec: str | Path, name: str | None = None, control_dt: float | None = None,
                 precision: str = "float64", trust_pickle: bool = False,
                 trust_edited_record: bool = False) -> LearnedPolicy:
    """Load a trained policy: a shipped name (``sac``, ``ppo``, ``residual-sac``) or a zip path.

    A bare name is looked up only in the package's ``agents/models/`` folder. A zip with a
    fohflc-gym record (written by ``fohflc train-rl``, and every shipped model) is loaded
    without unpickling anything; any other SB3 SAC/TD3/PPO zip only with ``trust_pickle``.

    Parameters
    ----------
    spec : str or Path
        Shipped name or path to a ``.zip``.
    name : str, optional
        Label (default: the name or the file stem).
    control_dt : float, optional
        For a plain SB3 zip without a fohflc-gym record: the env step [s] it
        was trained at, required (nothing in such a zip records it); must match the record
        otherwise.
    precision : str, default "float64"
        ``"float64"`` (default; the same COF on every CPU) or ``"torch"`` (SB3's
        float32 predict).
    trust_pickle : bool, default False
        Allow unpickling a zip without a fohflc-gym record (runs any code the
        file contains).
    trust_edited_record : bool, default False
        Load a record that does not match its SHA-256 digest (edited after it was written), or
        a shipped model that does not match its ``shipped.json`` entry, with a warning instead
        of refusing it (`agents.rl.record.verify_model`).

    Returns
    -------
    LearnedPolicy
        The policy, its ``path`` set.

    Raises
    ------
    ValueError
        Missing file (or a folder), foreign spaces, unknown algorithm, control_dt mismatch,
        a zip without record and no ``trust_pickle`` or no ``control_dt``, a record of the
        wrong shape, or (without ``trust_edited_record``) an edited record or shipped model.
    """
    if precision not in PRECISIONS:
        raise ValueError(f"precision must be one of {PRECISIONS}, got {precision!r}")
    spec_s = str(spec)
    if spec_s in SHIPPED:
        path = MODELS_DIR / SHIPPED[spec_s]
        if not path.is_file():
            raise ValueError(f"the shipped model {spec_s!r} is missing from {MODELS_DIR}")
        label = name or spec_s
    elif spec_s.endswith(".zip") or Path(spec_s).suffix or "/" in spec_s:
        path = Path(spec_s)
        label = name or path.stem
    else:
        raise ValueError(f"unknown policy {spec_s!r}: use one of "
                         f"{', '.join(list(POLICIES) + list(SHIPPED))} or a path to a .zip "
                         "saved by `fohflc train-rl`")
    info = inspect_model(path)
    if info.meta is not None:  # its digest and shape, before anything reads it
        verify_model(path, info.meta, spec_s if spec_s in SHIPPED else None,
                     trust_edited_record)
    check_model_spaces(info)
    meta = dict(info.meta or {})
    if info.meta is None:  # a plain SB3 model: assume the direct agent at the given control_dt
        if not trust_pickle:
            raise ValueError(f"{path} has no fohflc-gym record (it was not written by `fohflc "
                             "train-rl`): loading it means unpickling its data, which runs any "
                             "code the file contains. Pass trust_pickle=True (CLI: "
                             "--trust-pickle) only if you trust the file")
        if control_dt is None:
            # Nothing records the period it was trained at, and a policy run at another one
            # sees another plant: no guess (TwoLinkArm-v0's default is 1e-3 s, the agents' 0.01)
            raise ValueError(f"{path} records no control period (it was not written by `fohflc "
                             "train-rl`): pass control_dt, the env step [s] it was trained at "
                             "(CLI: --control-dt); TwoLinkArm-v0's default is 1e-3 s, "
                             "fohflc train-rl's 0.01 s")
        meta = {"algo": info.algo, "env_kwargs": {
            "control_dt": float(control_dt),
            "torque_limit": float(info.action_high[0]) if info.action_high is not None
            else DEFAULT_TORQUE_LIMIT}}
    elif control_dt is not None:
        trained = float(meta.get("env_kwargs", {}).get("control_dt", DEFAULT_AGENT_CONTROL_DT))
        if not np.isclose(trained, control_dt):
            raise ValueError(f"{path} was trained at control_dt = {trained:g} s, not "
                             f"{control_dt:g} s")
    extra = set(meta.get("env_kwargs", {})) - {"scenario", "control_dt", "torque_limit"}
    if extra:
        raise ValueError(f"{path} was trained with env_kwargs {sorted(extra)} that the "
                         "comparison does not reproduce (it uses scenario, control_dt and "
                         "torque_limit only)")
    trained_g = meta.get("plant_gravity")
    if trained_g is not None:
        from fohflc_gym.scenarios import get_scenario

        now = get_scenario("nominal").plant.gravity
        if trained_g != now:
            warnings.warn(f"{path} was trained on a plant with gravity={trained_g!r}; the "
                          f"scenarios now use gravity={now!r}", stacklevel=2)
    if info.meta is not None:
        policy = build_policy(info)
    else:
        policy = algo_class(info.algo).load(path, device="cpu").policy
    pol = LearnedPolicy(policy, meta, label, precision)
    pol.path = path
    return pol


def is_model_spec(spec: str) -> bool:
    """Tell a learned model from a classical controller name.

    Parameters
    ----------
    spec : str
        A policy name or a path.

    Returns
    -------
    bool
        True for a shipped model name or a path, False for a classical controller name.
    """
    return spec not in POLICIES
