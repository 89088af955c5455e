"""Policies for the comparison: classical controllers, trained SB3 models, residual hybrids.

Every policy here has SB3's ``predict(obs, state, episode_start, deterministic)`` and a
``control_dt``, so one evaluation loop serves them all.

**Model files run code when loaded.** An SB3 ``.zip`` holds pickled Python objects (spaces,
schedules, the policy class); loading one from a source you do not trust can execute arbitrary
code. This module therefore

- resolves a bare name (``sac``, ``ppo``, ``residual-sac``) only to the models shipped in the
  package folder ``agents/models/``, never to a file in the current directory;
- loads any other model only from a path the user gave explicitly (``--policy PATH.zip``);
- reads the JSON parts of a zip first (the ``fohflc_gym.json`` record written by
  ``fohflc train-rl``, SB3's ``data`` entry with the spaces' shapes and the algorithm's module)
  and rejects a model trained for another observation or action space, or of an unknown
  algorithm, *before* unpickling anything.
"""

from __future__ import annotations

import json
import warnings
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from agents import POLICIES
from agents.rl.config import ALGOS, ENV_ID
from fohflc_gym.envs._arm_config import DEFAULT_TORQUE_LIMIT
from fohflc_gym.params import DEFAULT_OPTIONS, OperatorOptions
from fohflc_gym.simulator import OBS_DIM

MODELS_DIR = Path(__file__).resolve().parent.parent / "models"
META_NAME = "fohflc_gym.json"  # the zip member holding a model's fohflc-gym record
META_FORMAT = 1
DEFAULT_AGENT_CONTROL_DT = 0.01

#: Trained policies shipped with the package: name -> file in ``agents/models/``.
SHIPPED = {"sac": "sac.zip", "ppo": "ppo.zip", "residual-sac": "residual_sac.zip"}
#: Classical gains tuned at the agents' control_dt: kind -> file in ``agents/models/``.
TUNED_GAINS = {kind: f"{kind}_tuned_dt{DEFAULT_AGENT_CONTROL_DT:g}.json" for kind in POLICIES}


def tuned_gains_path(kind: str, control_dt: float) -> Path:
    """The shipped gains file of ``kind`` tuned at ``control_dt``; ValueError if there is none."""
    path = MODELS_DIR / f"{kind}_tuned_dt{control_dt:g}.json"
    if not path.is_file():
        raise ValueError(f"no {kind} gains tuned at control_dt = {control_dt:g} s ship with the "
                         f"package (looked for {path.name} in {MODELS_DIR}); tune them with "
                         f"`python -m agents.rl.tuning --kind {kind} --control-dt {control_dt:g} "
                         f"--out FILE` and pass --gains-file FILE, or use --gains paper")
    return path


def read_gains(path: str | Path, kind: str | None = None) -> tuple[str, dict[str, float]]:
    """``(kind, params)`` of a gains JSON file ``{"kind": ..., "params": {...}}``.

    A file may also hold ``"options"`` (the :class:`~fohflc_gym.params.OperatorOptions` it was
    tuned with); :func:`read_options` reads them.
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"gains file {path} does not exist")
    try:
        data = json.loads(path.read_text())
        file_kind, params = data["kind"], dict(data["params"])
    except (json.JSONDecodeError, KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"gains file {path} must hold {{'kind': ..., 'params': {{...}}}}: "
                         f"{exc}") from None
    if file_kind not in POLICIES:
        raise ValueError(f"gains file {path}: unknown kind {file_kind!r}")
    if kind is not None and file_kind != kind:
        raise ValueError(f"gains file {path} holds {file_kind} gains, not {kind}")
    return file_kind, params


def read_options(gains) -> OperatorOptions:
    """The operator options recorded with gains (a file or a mapping), else the defaults."""
    if isinstance(gains, dict):
        opts = gains.get("__options__")
    else:
        try:
            opts = json.loads(Path(gains).read_text()).get("options")
        except (OSError, json.JSONDecodeError, AttributeError):
            opts = None
    if not opts:
        return DEFAULT_OPTIONS
    try:
        return OperatorOptions(**opts)
    except TypeError as exc:
        raise ValueError(f"gains carry unknown operator options {opts!r}: {exc}") from None


def classical_policy(kind: str, control_dt: float | None,
                     gains: str | Path | dict[str, float] = "tuned",
                     torque_limit: float = DEFAULT_TORQUE_LIMIT):
    """A classical policy of ``kind`` for the comparison.

    :param kind: ``"fohflc"``, ``"iohflc"`` or ``"pid"``
    :param control_dt: its sample period [s]; None for one meant for ``continuous`` timing
    :param gains: ``"tuned"`` (the shipped gains tuned at ``control_dt``), ``"paper"`` (Table 4;
        PID's hand-set default), a gains JSON file or a ``{name: value}`` mapping
    :param torque_limit: output clip [N m]
    """
    if kind not in POLICIES:
        raise ValueError(f"unknown classical controller {kind!r}; one of {list(POLICIES)}")
    cls = POLICIES[kind]
    kw: dict[str, Any] = {"torque_limit": torque_limit}
    if control_dt is not None:
        kw["control_dt"] = control_dt
    if gains == "paper":
        return cls(**kw) if kind == "pid" else cls.paper(**kw)
    if gains == "tuned":
        if control_dt is None:
            raise ValueError("tuned gains need a control_dt")
        gains = tuned_gains_path(kind, control_dt)
    params = dict(gains) if isinstance(gains, dict) else read_gains(gains, kind)[1]
    params.pop("__options__", None)
    if kind != "pid":
        kw["options"] = read_options(gains)
    names = cls.layout().names
    missing = set(names) - set(params)
    if missing:
        where = "gains" if isinstance(gains, dict) else f"gains file {gains}"
        raise ValueError(f"{where} lack {sorted(missing)}")
    return cls.from_vector([params[n] for n in names], **kw)


# -- model files -------------------------------------------------------------------------------

@dataclass
class ModelInfo:
    """What the JSON parts of a model zip say, read without unpickling anything.

    :param path: the zip
    :param algo: ``"sac"``, ``"td3"`` or ``"ppo"``
    :param obs_shape: observation shape it was trained on
    :param action_shape: action shape
    :param action_low: action lower bound (per entry), if readable
    :param action_high: action upper bound
    :param meta: the fohflc-gym record (``fohflc_gym.json``), or None for a plain SB3 zip
    """

    path: Path
    algo: str
    obs_shape: tuple[int, ...]
    action_shape: tuple[int, ...]
    action_low: np.ndarray | None
    action_high: np.ndarray | None
    meta: dict[str, Any] | None


def _bound(text: Any) -> np.ndarray | None:
    if not isinstance(text, str):
        return None
    try:
        return np.array(text.strip("[]").split(), dtype=np.float64)
    except ValueError:
        return None


def inspect_model(path: str | Path) -> ModelInfo:
    """Read a model zip's algorithm, spaces and fohflc-gym record without unpickling.

    :raises ValueError: not a file, not an SB3 zip, or an algorithm other than SAC, TD3, PPO
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"policy file {path} does not exist")
    try:
        with zipfile.ZipFile(path) as z:
            names = z.namelist()
            data = json.loads(z.read("data"))
            meta = json.loads(z.read(META_NAME)) if META_NAME in names else None
    except (zipfile.BadZipFile, KeyError, json.JSONDecodeError, OSError) as exc:
        raise ValueError(f"{path} is not a stable-baselines3 model zip: {exc}") from None
    module = str(data.get("policy_class", {}).get("__module__", ""))
    algo = next((a for a in ALGOS if module.startswith(f"stable_baselines3.{a}.")), None)
    if meta is not None and meta.get("algo") in ALGOS:
        algo = meta["algo"]
    if algo is None:
        raise ValueError(f"{path}: unknown algorithm (policy class module {module!r}); "
                         f"fohflc-gym loads {', '.join(a.upper() for a in ALGOS)} models")
    obs, act = data.get("observation_space", {}), data.get("action_space", {})
    if "_shape" not in obs or "_shape" not in act:
        raise ValueError(f"{path}: the model's observation or action space is not a Box "
                         "(TwoLinkArm-v0 has Box observations and actions)")
    return ModelInfo(path=path, algo=algo, obs_shape=tuple(obs["_shape"]),
                     action_shape=tuple(act["_shape"]), action_low=_bound(act.get("low")),
                     action_high=_bound(act.get("high")), meta=meta)


def write_meta(path: str | Path, meta: dict[str, Any]) -> None:
    """Add (or replace) the fohflc-gym record inside a model zip."""
    path = Path(path)
    with zipfile.ZipFile(path) as z:
        entries = [(i, z.read(i.filename)) for i in z.infolist() if i.filename != META_NAME]
    tmp = path.with_suffix(".tmp.zip")
    with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as z:
        for info, payload in entries:
            z.writestr(info, payload)
        z.writestr(META_NAME, json.dumps({"format": META_FORMAT, **meta}, indent=2))
    tmp.replace(path)


class LearnedPolicy:
    """A trained SB3 model as a policy on raw ``TwoLinkArm-v0`` observations.

    Applies the observation normalisation it was trained with (stored as numbers in its record,
    not as a pickled ``VecNormalize``) and, for a residual agent, adds the base controller's
    torque to the model's correction.

    :param model: the SB3 model
    :param meta: its fohflc-gym record
    :param name: label in tables and plots
    """

    def __init__(self, model, meta: dict[str, Any], name: str) -> None:
        self.model = model
        self.meta = meta
        self.name = name
        self.algo = meta.get("algo", "?")
        env_kwargs = meta.get("env_kwargs", {})
        self.control_dt = float(env_kwargs.get("control_dt", DEFAULT_AGENT_CONTROL_DT))
        self.torque_limit = float(env_kwargs.get("torque_limit", DEFAULT_TORQUE_LIMIT))
        asinh = meta.get("obs_asinh_scale")
        self._asinh = None if asinh is None else np.asarray(asinh, dtype=np.float64)
        norm = meta.get("normalize")
        self._mean = self._var = None
        if norm:
            self._mean = np.asarray(norm["mean"], dtype=np.float64)
            self._var = np.asarray(norm["var"], dtype=np.float64)
            self._clip = float(norm["clip_obs"])
            self._eps = float(norm["epsilon"])
        res = meta.get("residual")
        self.base = None
        self.residual_scale = None
        if res:
            gains = {**res["params"], "__options__": res.get("options")}
            self.base = classical_policy(res["base"], self.control_dt, gains, self.torque_limit)
            self.residual_scale = float(res["residual_scale"])

    @property
    def kind(self) -> str:
        return f"residual-{self.algo}" if self.base is not None else self.algo

    def normalize_obs(self, obs: np.ndarray) -> np.ndarray:
        """The model's input for raw observations: the asinh map, then the normalisation."""
        if self._asinh is not None:
            obs = np.arcsinh(obs / self._asinh)
        if self._mean is None:
            return obs
        return np.clip((obs - self._mean) / np.sqrt(self._var + self._eps), -self._clip,
                       self._clip)

    def reset(self) -> None:
        if self.base is not None:
            self.base.reset()

    def predict(self, observation, state=None, episode_start=None,
                deterministic: bool = True) -> tuple[np.ndarray, None]:
        """SB3-compatible prediction on raw observations; returns joint torques [N m]."""
        obs = np.asarray(observation, dtype=np.float64)
        if obs.shape[-1:] != (OBS_DIM,) or obs.ndim not in (1, 2):
            raise ValueError(f"observation must have shape ({OBS_DIM},) or (N, {OBS_DIM}), "
                             f"got {obs.shape}")
        action, _ = self.model.predict(self.normalize_obs(obs).astype(np.float32),
                                       deterministic=deterministic)
        action = np.asarray(action, dtype=np.float64)
        if self.base is not None:
            base, _ = self.base.predict(obs, episode_start=episode_start)
            action = base + np.clip(action, -self.residual_scale, self.residual_scale)
        return action, None

    def __repr__(self) -> str:
        return f"LearnedPolicy({self.name!r}, algo={self.algo}, control_dt={self.control_dt})"


def check_model_spaces(info: ModelInfo, torque_limit: float = DEFAULT_TORQUE_LIMIT) -> None:
    """ValueError unless the model was trained on ``TwoLinkArm-v0``'s observation/action spaces."""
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


def load_learned(spec: str | Path, name: str | None = None,
                 control_dt: float | None = None) -> LearnedPolicy:
    """Load a trained policy: a shipped name (``sac``, ``ppo``, ``residual-sac``) or a zip path.

    A bare name is looked up only in the package's ``agents/models/`` folder. A path is loaded
    because the user asked for it; its JSON parts are checked before anything is unpickled.

    :param spec: shipped name or path to a ``.zip``
    :param name: label (default: the name or the file stem)
    :param control_dt: for a plain SB3 zip without a fohflc-gym record: the env step it was
        trained at (default 0.01 s); must match the record otherwise
    :raises ValueError: missing file, foreign spaces, unknown algorithm, control_dt mismatch
    """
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
    check_model_spaces(info)
    meta = dict(info.meta or {})
    if info.meta is None:  # a plain SB3 model: assume the direct agent at the given control_dt
        meta = {"algo": info.algo, "env_kwargs": {
            "control_dt": control_dt or DEFAULT_AGENT_CONTROL_DT,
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
    from agents.rl.train import algo_class

    model = algo_class(info.algo).load(path, device="cpu")
    return LearnedPolicy(model, meta, label)


def is_model_spec(spec: str) -> bool:
    """True for a shipped model name or a path, False for a classical controller name."""
    return spec not in POLICIES
