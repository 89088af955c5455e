"""Train SAC, TD3 or PPO (stable-baselines3) on ``fohflc_gym/TwoLinkArm-v0``, optionally residual.

``train("sac", timesteps=100_000, seed=0, out="runs/sac")`` writes into ``out``:

| file | what |
|---|---|
| ``<algo>.zip`` | the final model |
| ``best_model.zip`` | the best model of the ``EvalCallback`` (highest eval return = lowest COF;
  ``validation=``: mean over a validation set of noisy episodes none of which is judged) |
| ``checkpoints/<algo>_<n>_steps.zip`` | ``CheckpointCallback`` snapshots |
| ``eval/evaluations.npz`` | the ``EvalCallback`` log |
| ``tb/`` | TensorBoard logs (if ``tensorboard`` is installed; a warning otherwise) |
| ``config.yml`` | the hyperparameters used (Zoo style) and the run's arguments |
| ``train.json`` | seed, timesteps, wall time, env time share, best eval COF, versions |

Every saved zip carries a ``fohflc_gym.json`` record (algorithm, ``env_kwargs`` incl.
``control_dt``, the policy's architecture as data, the residual base controller and its gains,
the observation-normalisation statistics as numbers) so that
`agents.rl.policies.load_learned` can evaluate it without unpickling anything and without
a separate ``VecNormalize`` pickle.

The env stack, inside out: the arms (``ArmVecEnv`` over the native vector env, or SB3's
``DummyVecEnv`` of single envs) -> ``VecMonitor`` (episode return = -COF) ->
``ResidualVecEnv`` (``--residual``) -> ``RewardScale`` -> ``VecNormalize``. The asinh
observation map (``obs_asinh_scale``) is the policy's features extractor
(`agents.rl.features.AsinhObs`), so a saved direct agent evaluates through plain SB3.

Training runs whole rollouts: PPO ``n_steps * n_envs`` env steps at a time, off-policy algorithms
``n_envs``. A ``timesteps`` that is not a multiple is rounded up by SB3 (with a warning here),
and the records report the steps actually trained (``model.num_timesteps``).
"""

from __future__ import annotations

import importlib.util
import inspect
import platform
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback, EvalCallback

from agents.rl.config import (  # noqa: F401  (algo_class: importable from here as before)
    ENV_ID,
    RESIDUAL_BASES,
    Hyperparams,
    algo_class,
    check_algo,
    load_hyperparams,
)
from agents.rl.policies import (
    DEFAULT_AGENT_CONTROL_DT,
    classical_policy,
    policy_record,
    write_meta,
)
from fohflc_gym.provenance import command_line, prepare_out, provenance, write_json
from fohflc_gym.validation import DEFAULT_TORQUE_LIMIT

VEC_ENVS = ("auto", "native", "dummy")
# Measured in benchmarks/bench_rl.py (see docs/rl.md): the native vector env is faster than
# DummyVecEnv at every n_envs tried, so "auto" picks it.
AUTO_VEC_ENV = "native"


@dataclass
class TrainResult:
    """What `train` produced.

    Attributes
    ----------
    out : Path
        The run folder.
    model_path : Path
        The final model zip.
    best_model_path : Path
        The ``EvalCallback``'s best model zip.
    wall_time : float
        Training wall time [s] (``learn`` only).
    env_time : float
        Of which inside the env [s].
    best_cof : float
        The best eval COF (nominal scenario, deterministic policy).
    record : dict of str to Any
        Everything written to ``train.json``.
    """

    out: Path
    model_path: Path
    best_model_path: Path
    wall_time: float
    env_time: float
    best_cof: float
    record: dict[str, Any]


def _check_int(name: str, v: Any, minimum: int) -> int:
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {v!r}")
    return int(v)


def env_kwargs_of(hp: Hyperparams) -> dict[str, Any]:
    """Return the ``TwoLinkArm-v0`` arguments of a run.

    Parameters
    ----------
    hp : Hyperparams
        The run's hyperparameters.

    Returns
    -------
    dict of str to Any
        The YAML's ``env_kwargs`` over the agents' defaults (the nominal scenario,
        ``control_dt`` 0.01 s, ``torque_limit`` ``DEFAULT_TORQUE_LIMIT`` [N m]).
    """
    kw = {"scenario": "nominal", "control_dt": DEFAULT_AGENT_CONTROL_DT,
          "torque_limit": DEFAULT_TORQUE_LIMIT}
    kw.update(hp.env_kwargs)
    return kw


def make_arm_vec_env(n_envs: int, env_kwargs: dict[str, Any], backend: str = "native",
                     conditions: dict[str, Any] | None = None,
                     episodes: list[tuple[str, int]] | None = None,
                     wrappers: list | None = None):
    """Make ``n_envs`` arms an SB3 ``VecEnv``, native or ``DummyVecEnv``.

    Parameters
    ----------
    n_envs : int
        Number of arms.
    env_kwargs : dict of str to Any
        Arguments of ``TwoLinkArm-v0`` (`env_kwargs_of`).
    backend : str, default "native"
        ``"native"`` (`agents.rl.vec_env.ArmVecEnv`), ``"dummy"`` (``DummyVecEnv`` of
        ``gym.make(ENV_ID)``) or ``"auto"`` (`AUTO_VEC_ENV`).
    conditions : dict of str to Any, optional
        The training conditions of `training_conditions` (the native env
        takes all of them; ``DummyVecEnv`` the deployment alone).
    episodes : list of tuple of (str, int), optional
        ``"dummy"`` only: every reset of each arm runs the next of these (scenario, noise seed)
        episodes (`ValidationEpisodes`).
    wrappers : list, optional
        With ``episodes``: the `ValidationEpisodes` made are appended to it.

    Returns
    -------
    VecEnv
        The arms.

    Raises
    ------
    ValueError
        For another ``backend``, or scenarios or randomisation on ``"dummy"``.
    """
    import gymnasium as gym
    from stable_baselines3.common.vec_env import DummyVecEnv

    import fohflc_gym  # noqa: F401  (registers the env)
    from agents.rl.vec_env import ArmVecEnv

    cond = dict(conditions or {})
    if backend == "auto":
        backend = AUTO_VEC_ENV
    if episodes is not None and backend != "dummy":
        raise ValueError("episodes= needs the dummy vector env (one scenario per reset)")
    if backend == "native":
        if cond.get("scenarios") is not None:  # the YAML's scenario is the eval env's
            env_kwargs = {k: v for k, v in env_kwargs.items() if k != "scenario"}
        return ArmVecEnv(n_envs, **env_kwargs, **cond)
    if backend == "dummy":
        if cond.get("scenarios") is not None or cond.get("randomize") is not None:
            raise ValueError("scenarios and randomize need the native vector env (vec_env="
                             "'native'; --vec-env native): TwoLinkArm-v0 has one scenario")
        dep = cond.get("deployment")
        kw = {**env_kwargs, **(dep.env_kwargs() if dep is not None else {})}
        if episodes is None:
            return DummyVecEnv([lambda: gym.make(ENV_ID, **kw) for _ in range(n_envs)])
        made = wrappers if wrappers is not None else []

        def make():
            env = ValidationEpisodes(gym.make(ENV_ID, **kw), episodes)
            made.append(env)
            return env

        return DummyVecEnv([make for _ in range(n_envs)])
    raise ValueError(f"vec_env must be one of {VEC_ENVS}, got {backend!r}")


def training_conditions(control_dt: float, deployment: Any = None, scenarios: Any = None,
                        randomize: dict[str, Any] | None = None) -> dict[str, Any]:
    """Check the conditions a run trains under and return them as native vector env arguments.

    Parameters
    ----------
    control_dt : float
        The env step [s] (a profile's delay is counted in it).
    deployment : Any, optional
        Sensor and actuator conditions: a profile name, a dict with an optional
        ``"profile"`` and fields replacing its values, or a
        `fohflc_gym.deployment.Deployment` (None: ideal).
    scenarios : Any, optional
        ``"all"`` or scenario names, one drawn per episode per arm (None: the
        YAML's ``scenario``).
    randomize : dict of str to Any, optional
        ``{key: (low, high)}`` factors drawn per episode (domain randomisation;
        keys of `fohflc_gym.envs.two_link_arm_vector.RANDOMIZE_KEYS`).

    Returns
    -------
    dict[str, Any]
        ``{"deployment": Deployment or None, "scenarios": list or None, "randomize": dict
        or None}``.

    Raises
    ------
    ValueError
        An unknown profile, scenario or key, a value out of range, naming it.
    """
    from fohflc_gym.deployment import Deployment
    from fohflc_gym.envs import TwoLinkArmVectorEnv

    dep = None if deployment is None else Deployment.resolve(deployment, control_dt)
    if scenarios is not None and not isinstance(scenarios, str):
        scenarios = list(scenarios)
    rnd = None if randomize is None else {k: tuple(v) for k, v in dict(randomize).items()}
    # the vector env checks the rest (names, ranges, the delay against control_dt)
    TwoLinkArmVectorEnv(1, control_dt=control_dt, deployment=dep, scenarios=scenarios,
                        randomize=rnd)
    return {"deployment": dep, "scenarios": scenarios, "randomize": rnd}


def check_training_conditions(hp: Hyperparams, vec_env: str, deployment: Any = None,
                              scenarios: Any = None, randomize: Any = None) -> dict[str, Any]:
    """Check the training conditions at the run's control period (`training_conditions`).

    They are refused on ``DummyVecEnv`` when they need the native env (scenarios,
    randomisation); ``fohflc train-rl`` calls it before it touches ``--out``.

    Parameters
    ----------
    hp : Hyperparams
        The run's hyperparameters (its ``env_kwargs`` give ``control_dt``).
    vec_env : str
        ``"auto"``, ``"native"`` or ``"dummy"``.
    deployment : Any, optional
        As `training_conditions`.
    scenarios : Any, optional
        As `training_conditions`.
    randomize : Any, optional
        As `training_conditions`.

    Returns
    -------
    dict of str to Any
        What `training_conditions` returns.

    Raises
    ------
    ValueError
        As `training_conditions`, or a distribution on ``"dummy"``.
    """
    cond = training_conditions(env_kwargs_of(hp)["control_dt"], deployment, scenarios,
                               randomize)
    backend = AUTO_VEC_ENV if vec_env == "auto" else vec_env
    if backend == "dummy" and (cond["scenarios"] is not None or cond["randomize"] is not None):
        raise ValueError("scenarios and randomize need the native vector env (vec_env='native'; "
                         "--vec-env native): TwoLinkArm-v0 has one scenario")
    return cond


def conditions_record(cond: dict[str, Any], profile: str | None = None) -> dict[str, Any] | None:
    """Record the training conditions as JSON data.

    Parameters
    ----------
    cond : dict of str to Any
        What `training_conditions` returns.
    profile : str, optional
        The deployment profile's name, recorded beside its values.

    Returns
    -------
    dict of str to Any or None
        The deployment (without its noise seed), profile, scenario names and randomisation
        ranges; None for ideal conditions on the YAML's one scenario.
    """
    dep, sc, rnd = cond.get("deployment"), cond.get("scenarios"), cond.get("randomize")
    if (dep is None or dep.ideal) and sc is None and rnd is None:
        return None
    from fohflc_gym.scenarios import SCENARIOS

    names = None if sc is None else (list(SCENARIOS) if sc == "all" else
                                     [getattr(s, "name", s) for s in sc])
    from fohflc_gym.provenance import json_safe

    # strict JSON (an inf slew limit as "inf"): it goes into the zip's record too
    return json_safe({
        "deployment": None if dep is None else {k: v for k, v in dep.to_dict().items()
                                                if k != "noise_seed"},
        "profile": profile, "scenarios": names,
        "randomize": None if rnd is None else {k: list(v) for k, v in rnd.items()}})


def describe_conditions(rec: dict) -> str:
    """Describe a run's ``trained_under`` record (`conditions_record`) in one line.

    Parameters
    ----------
    rec : dict
        The record.

    Returns
    -------
    str
        The line (empty for a record of nothing).
    """
    parts = []
    if rec.get("deployment"):
        d = rec["deployment"]
        parts.append((f"profile {rec['profile']}: " if rec.get("profile") else "") +
                     f"encoder {d['encoder_resolution']:.3g} rad, noise {d['sensor_noise']}, "
                     f"delay {d['delay']:g} s, slew {d['torque_rate_limit']} N m/s")
    if rec.get("scenarios"):
        sc = rec["scenarios"]
        parts.append(f"scenarios {', '.join(sc) if len(sc) < 16 else 'all 16'}")
    if rec.get("randomize"):
        parts.append("randomize " + ", ".join(f"{k} x[{lo:g}, {hi:g}]"
                                             for k, (lo, hi) in rec["randomize"].items()))
    return "; ".join(parts)


def build_env(hp: Hyperparams, n_envs: int, seed: int, backend: str, residual: str | None,
              residual_gains: Any, training: bool, conditions: dict[str, Any] | None = None,
              episodes: list[tuple[str, int]] | None = None, wrappers: list | None = None):
    """Build the wrapped env stack of a run (see the module docstring).

    Parameters
    ----------
    hp : Hyperparams
        Hyperparameters.
    n_envs : int
        Arms.
    seed : int
        Seed of the first arm.
    backend : str
        ``"native"``, ``"dummy"`` or ``"auto"``.
    residual : str or None
        Base controller kind, or None.
    residual_gains : Any
        Its gains (``"tuned"``, ``"paper"``, a file or a mapping).
    training : bool
        A training env (reward scale, normalisation statistics updated) or an eval
        env (unscaled rewards, frozen statistics).
    conditions : dict of str to Any, optional
        Deployment conditions and scenario distribution
        (`training_conditions`).
    episodes : list of tuple of (str, int), optional
        As `make_arm_vec_env` (an eval env on a validation set).
    wrappers : list, optional
        As `make_arm_vec_env`.

    Returns
    -------
    object
        (venv, timer, base controller or None).
    """
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from agents.rl.vec_env import EnvTimer, ResidualVecEnv, RewardScale

    kw = env_kwargs_of(hp)
    venv = make_arm_vec_env(n_envs, kw, backend, conditions, episodes, wrappers)
    venv.seed(seed)
    venv = timer = EnvTimer(venv)
    venv = VecMonitor(venv)
    base = None
    if residual is not None:
        base = classical_policy(residual, kw["control_dt"], residual_gains, kw["torque_limit"])
        venv = ResidualVecEnv(venv, base, hp.residual_scale)
    # Always present (factor 1 in an eval env) so that train and eval stacks have the same
    # wrappers, which SB3's sync_envs_normalization walks in lockstep.
    venv = RewardScale(venv, hp.reward_scale if training else 1.0)
    if hp.normalize:
        norm = dict(hp.normalize)
        norm.setdefault("gamma", hp.algo_kwargs.get("gamma", 0.99))
        if not training:
            norm.update(norm_reward=False, training=False)
        venv = VecNormalize(venv, **norm)
    return venv, timer, base


def _find_vecnormalize(venv):
    from stable_baselines3.common.vec_env import VecEnvWrapper, VecNormalize

    while isinstance(venv, VecEnvWrapper):
        if isinstance(venv, VecNormalize):
            return venv
        venv = venv.venv
    return None


def _meta(algo: str, hp: Hyperparams, residual: str | None, base, train_venv, model,
          extra: dict[str, Any]) -> dict[str, Any]:
    vn = _find_vecnormalize(train_venv)
    norm = None
    if vn is not None and vn.norm_obs:
        norm = {"mean": vn.obs_rms.mean.tolist(), "var": vn.obs_rms.var.tolist(),
                "clip_obs": float(vn.clip_obs), "epsilon": float(vn.epsilon)}
    res = None
    if residual is not None:
        res = {"base": residual, "params": base.params.to_dict(),
               "options": base.options.to_dict(), "residual_scale": hp.residual_scale}
    from fohflc_gym.scenarios import get_scenario

    gravity = get_scenario(env_kwargs_of(hp)["scenario"]).plant.gravity
    asinh = None
    if hp.obs_asinh_scale is not None:
        from agents.rl.vec_env import asinh_scales

        asinh = asinh_scales(hp.obs_asinh_scale).tolist()
    return {"algo": algo, "env_id": ENV_ID, "env_kwargs": env_kwargs_of(hp),
            "plant_gravity": gravity, "residual": res, "obs_asinh_scale": asinh,
            "obs_asinh_in_policy": asinh is not None, "normalize": norm,
            "policy": policy_record(model, algo), "hyperparams": hp.to_dict(), **extra}


def _callbacks(model_meta, out: Path, eval_env, hp: Hyperparams, n_envs: int, algo: str,
               eval_freq: int, n_eval_episodes: int, checkpoint_freq: int, progress_bar: bool,
               validation_envs: list | None = None, on_evaluation=None):
    class SaveMetaOnBest(BaseCallback):
        """Write the fohflc-gym record (with the current normalisation) into best_model.zip."""

        def _on_step(self) -> bool:
            meta = model_meta(self.model)
            write_meta(out / "best_model.zip", meta)
            return True

    class RecordingCheckpoint(CheckpointCallback):
        """SB3's CheckpointCallback that also writes the fohflc-gym record into each zip."""

        def _on_step(self) -> bool:
            if self.n_calls % self.save_freq == 0:
                path = Path(self._checkpoint_path(extension="zip"))
                self.model.save(path)
                write_meta(path, model_meta(self.model))
                if self.verbose >= 2:
                    print(f"Saving model checkpoint to {path}")
            return True

    class ValidationEval(EvalCallback):
        """EvalCallback whose every evaluation runs the validation episodes from the first."""

        def _on_step(self) -> bool:
            evaluating = self.eval_freq > 0 and self.n_calls % self.eval_freq == 0
            if evaluating:
                for env in validation_envs or ():
                    env.rewind()
            go_on = super()._on_step()
            if evaluating and on_evaluation is not None:
                # the score a search prunes on: the mean COF of this evaluation's episodes
                go_on = bool(on_evaluation(int(self.num_timesteps),
                                           float(-self.last_mean_reward))) and go_on
            return go_on

    cbs = [
        ValidationEval(eval_env, callback_on_new_best=SaveMetaOnBest(),
                     best_model_save_path=str(out), log_path=str(out / "eval"),
                     eval_freq=max(eval_freq // n_envs, 1), n_eval_episodes=n_eval_episodes,
                     deterministic=True, verbose=0),
        RecordingCheckpoint(save_freq=max(checkpoint_freq // n_envs, 1),
                   save_path=str(out / "checkpoints"), name_prefix=algo),
    ]
    use_sb3_bar = False
    if progress_bar:
        if importlib.util.find_spec("rich") is not None and importlib.util.find_spec("tqdm"):
            use_sb3_bar = True
        else:
            cbs.append(TqdmProgress())
    return cbs, use_sb3_bar


class ValidationEpisodes(gym.Wrapper):
    """Run a fixed list of (scenario, noise seed) episodes, one per reset, in turn.

    Every reset of the wrapped env, the vector env's own automatic ones included, runs the
    next pair: ``reset(seed=noise_seed, options={"scenario": name})``, whatever seed it was
    called with; `rewind` starts the list again (before each evaluation), so every checkpoint
    is judged on the same episodes. ``seen`` records every pair reset with.

    Parameters
    ----------
    env : gymnasium.Env
        A ``TwoLinkArm-v0``.
    episodes : list of tuple of (str, int)
        The episodes (`fohflc_gym.scenarios.validation_pairs`).

    Raises
    ------
    ValueError
        An empty list.
    """

    def __init__(self, env, episodes: list[tuple[str, int]]):
        super().__init__(env)
        if not episodes:
            raise ValueError("episodes must name at least one (scenario, noise seed) pair")
        self.episodes = [(str(n), int(s)) for n, s in episodes]
        self.seen: list[tuple[str, int]] = []
        self._i = 0

    def rewind(self) -> None:
        """Start the episodes again from the first."""
        self._i = 0

    def reset(self, *, seed=None, options=None):
        """Reset into the next episode of the list (``seed`` and ``options["scenario"]`` ignored).

        Parameters
        ----------
        seed : int, optional
            Ignored: the episode's noise seed is the list's.
        options : dict, optional
            Passed on, its ``"scenario"`` replaced by the list's.

        Returns
        -------
        tuple
            The wrapped env's ``(observation, info)``.
        """
        name, noise_seed = self.episodes[self._i % len(self.episodes)]
        self._i += 1
        self.seen.append((name, noise_seed))
        return self.env.reset(seed=noise_seed, options={**(options or {}), "scenario": name})


class TqdmProgress(BaseCallback):
    """Plain-tqdm progress bar, used when ``rich`` (for SB3's own bar) is not installed."""

    def _on_training_start(self) -> None:
        from tqdm.auto import tqdm

        self.pbar = tqdm(total=self.locals["total_timesteps"] - self.model.num_timesteps,
                         unit="step", desc="train-rl", mininterval=1.0)

    def _on_step(self) -> bool:
        self.pbar.update(self.training_env.num_envs)
        return True

    def _on_training_end(self) -> None:
        self.pbar.close()


def _action_noise(hp: Hyperparams, action_space):
    if hp.noise_type is None:
        return None
    from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise

    n = action_space.shape[0]
    # SB3 adds this to the action scaled to [-1, 1] (then clips): normalised units, as the
    # Zoo's files mean noise_std; noise_std * hp.action_bound is the torque noise [N m]
    sigma = hp.noise_std * np.ones(n)
    if hp.noise_type == "normal":
        return NormalActionNoise(np.zeros(n), sigma)
    return OrnsteinUhlenbeckActionNoise(np.zeros(n), sigma)


def versions() -> dict[str, str]:
    """Return the versions of what a training run depends on.

    Returns
    -------
    dict of str to str
        The versions of fohflc-gym, stable-baselines3, torch, Gymnasium, NumPy and Python, and the
        machine.
    """
    import gymnasium
    import stable_baselines3
    import torch

    import fohflc_gym

    return {"fohflc_gym": fohflc_gym.__version__,
            "stable_baselines3": stable_baselines3.__version__,
            "torch": torch.__version__, "gymnasium": gymnasium.__version__,
            "numpy": np.__version__, "python": platform.python_version(),
            "machine": platform.machine()}


def rollout_steps(algo: str, hp: Hyperparams, n_envs: int) -> int:
    """Return the env steps SB3 collects between two checks of ``total_timesteps``.

    Parameters
    ----------
    algo : str
        ``"sac"``, ``"td3"`` or ``"ppo"``.
    hp : Hyperparams
        The run's hyperparameters (PPO's ``n_steps``).
    n_envs : int
        Number of arms.

    Returns
    -------
    int
        ``n_steps * n_envs`` for PPO, ``n_envs`` for the off-policy algorithms.
    """
    if algo == "ppo":
        return int(hp.algo_kwargs.get("n_steps", 2048)) * n_envs
    return n_envs


def trained_steps(algo: str, hp: Hyperparams, n_envs: int, timesteps: int) -> int:
    """Return the steps SB3 will actually train for ``timesteps``: rounded up to whole rollouts.

    Parameters
    ----------
    algo : str
        ``"sac"``, ``"td3"`` or ``"ppo"``.
    hp : Hyperparams
        The run's hyperparameters.
    n_envs : int
        Number of arms.
    timesteps : int
        The env steps asked for.

    Returns
    -------
    int
        A multiple of `rollout_steps`, >= ``timesteps``.
    """
    r = rollout_steps(algo, hp, n_envs)
    return -(-timesteps // r) * r


def base_validation_cof(algo: str, residual: str, residual_gains: Any = None,
                        hyperparams: str | Path | Hyperparams | None = None,
                        deployment: Any = None, validation: str = "family-noise",
                        n_eval_episodes: int = 16) -> dict[str, Any]:
    """Score a residual run's base controller alone on the run's validation episodes.

    The bar a residual agent has to clear: its env stack with a zero correction, on the
    episodes its checkpoints are selected on (`fohflc_gym.scenarios.validation_pairs`), under
    the same conditions, so the number compares with ``train.json``'s ``best_eval_cof``.

    Parameters
    ----------
    algo : str
        The residual agent's algorithm (its YAML's residual section gives the env settings).
    residual : str
        The base controller kind.
    residual_gains : Any, optional
        Its gains (as `train`: default the YAML's ``base_gains``, else ``"tuned"``).
    hyperparams : str, Path or Hyperparams, optional
        As `train`.
    deployment : Any, optional
        Validation conditions (as `train`).
    validation : str, default "family-noise"
        The validation set.
    n_eval_episodes : int, default 16
        Validation episodes.

    Returns
    -------
    dict
        ``{"mean_cof": float, "cof": [per episode], "episodes": [[scenario, noise seed]]}``.
    """
    from fohflc_gym.scenarios import validation_pairs

    hp = hyperparams if isinstance(hyperparams, Hyperparams) else \
        load_hyperparams(algo, hyperparams, residual=True)
    if residual_gains is None:
        residual_gains = hp.residual_gains or "tuned"
    pairs = validation_pairs(validation, n_eval_episodes)
    cond = check_training_conditions(hp, "dummy", deployment, None, None)
    venv, _, _ = build_env(hp, 1, 10_000, "dummy", residual, residual_gains, False,
                           {"deployment": cond["deployment"]}, pairs, [])
    zero = np.zeros((1, *venv.action_space.shape), dtype=venv.action_space.dtype)
    cofs: list[float] = []
    venv.reset()
    ret = 0.0
    while len(cofs) < len(pairs):
        _, reward, done, _ = venv.step(zero)
        ret += float(reward[0])
        if done[0]:  # the vec env has reset itself into the next pair
            cofs.append(-ret)
            ret = 0.0
    venv.close()
    return {"mean_cof": float(np.mean(cofs)), "cof": cofs, "episodes": [list(p) for p in pairs]}


#: Files a run writes at the top of its folder (an existing one is refused without overwrite).
def run_files(algo: str) -> list[str]:
    """List the files a run writes at the top of its folder.

    Parameters
    ----------
    algo : str
        ``"sac"``, ``"td3"`` or ``"ppo"``.

    Returns
    -------
    list of str
        The final model, the best model, ``train.json`` and ``config.yml``.
    """
    return [f"{algo}.zip", "best_model.zip", "train.json", "config.yml"]


def train(algo: str, timesteps: int | None = None, seed: int = 0, out: str | Path = "runs/rl",
          residual: str | None = None, residual_gains: Any = None,
          hyperparams: str | Path | Hyperparams | None = None, vec_env: str = "auto",
          n_envs: int | None = None, eval_freq: int = 10_000, n_eval_episodes: int | None = None,
          checkpoint_freq: int = 50_000, tensorboard: bool = True, progress_bar: bool = True,
          n_threads: int | None = 1, device: str = "cpu", verbose: int = 0,
          command: str | None = None, overwrite: bool = False, deployment: Any = None,
          scenarios: Any = None, randomize: dict[str, Any] | None = None,
          validation: str | None = None, on_evaluation=None) -> TrainResult:
    """Train an SB3 agent on ``TwoLinkArm-v0`` (see the module docstring for what is written).

    Parameters
    ----------
    algo : str
        ``"sac"``, ``"td3"`` or ``"ppo"``.
    timesteps : int, optional
        Env steps asked for (default: the YAML's ``n_timesteps``); SB3 trains
        whole rollouts, so it may train more (warned; ``record["timesteps"]`` is what it did).
    seed : int, default 0
        Seed of the algorithm, the training envs (one child of
        ``np.random.SeedSequence(seed)`` per arm with the native env; ``seed + i`` with
        ``DummyVecEnv``, SB3's) and the eval env (``seed + 10_000``).
    out : str or Path, default "runs/rl"
        Run folder (created; one that holds a model is refused unless ``overwrite``).
    residual : str, optional
        ``"fohflc"``, ``"iohflc"`` or ``"pid"``: learn a correction on top of that
        controller's torque; None: learn the torques directly.
    residual_gains : Any, optional
        The base controller's gains: ``"tuned"`` (shipped, tuned at the env's
        ``control_dt``), ``"paper"`` or a gains JSON file; None: the residual section's
        ``env_kwargs.base_gains``, else ``"tuned"``.
    hyperparams : str, Path or Hyperparams, optional
        A YAML file or `agents.rl.config.Hyperparams` (default: the
        shipped ``agents/hyperparams/<algo>.yml``).
    vec_env : str, default "auto"
        ``"native"`` (the project's vector env through `ArmVecEnv`),
        ``"dummy"`` (SB3's ``DummyVecEnv``) or ``"auto"`` (the faster, measured: native).
    n_envs : int, optional
        Overrides the YAML's ``n_envs``.
    eval_freq : int, default 10000
        Env steps between evaluations (deterministic policy).
    n_eval_episodes : int, optional
        Episodes per evaluation. Without ``validation`` (default 1) the eval env runs the
        nominal scenario, its first reset seeded ``seed + 10_000`` and later ones continuing
        that generator; under a noisy deployment each evaluation is then one fresh noise draw,
        and ``best_model.zip`` the best of them. With ``validation`` (default 16, >= 10).
    checkpoint_freq : int, default 50000
        Env steps between checkpoints.
    tensorboard : bool, default True
        Write TensorBoard logs to ``out/tb`` (skipped with a warning if the
        ``tensorboard`` package is missing).
    progress_bar : bool, default True
        Show a progress bar (SB3's with ``rich``; plain tqdm otherwise).
    n_threads : int, default 1
        ``torch.set_num_threads`` (1 is fastest for these small nets on a
        shared CPU); None leaves torch's default.
    device : str, default "cpu"
        Torch device.
    verbose : int, default 0
        SB3 verbosity.
    command : str, optional
        The command line to record (default: ``sys.argv``, paths made relative).
    overwrite : bool, default False
        Replace the model, records and config of an earlier run in ``out``.
    deployment : Any, optional
        Train under these sensor and actuator conditions: a profile name
        (``"industrial"``, ``"hobby"``, ``"ideal"``), a dict with an optional ``"profile"``
        and fields replacing its values, or a `fohflc_gym.deployment.Deployment`; the
        noise of arm ``i`` comes from the training seed (the eval env: nominal, under the same
        conditions, seeded ``seed + 10_000``).
    scenarios : Any, optional
        ``"all"`` or scenario names: each arm draws one per episode (native
        vector env only).
    randomize : dict of str to Any, optional
        ``{key: (low, high)}``: each arm draws these factors per episode
        (domain randomisation: ``m1``, ``m2``, ``b11``, ``b21``, ``payload``,
        ``disturbance``; native vector env only).
    validation : str, optional
        Select ``best_model.zip`` on a validation set instead: ``"heldout-noise"`` (the nominal
        scenario under ``n_eval_episodes`` noise seeds) or ``"family-noise"`` (the 16
        scenarios in turn), from `fohflc_gym.scenarios.validation_pairs`, none of them a
        judged (scenario, noise seed) pair; every evaluation runs the same episodes and scores
        their mean COF. None (default): the nominal single-episode evaluation above, as the
        committed runs were trained. The final model ``<algo>.zip`` is written either way.
    on_evaluation : callable, optional
        ``on_evaluation(timesteps, cof) -> bool``, called after every evaluation with the env
        steps trained and the evaluation's mean COF; False stops the training there (the final
        model and the records are still written: a hyperparameter search prunes this way).

    Returns
    -------
    TrainResult
        The run folder, the models written, the times and the record.

    Raises
    ------
    ValueError
        Unknown algorithm or residual base, non-positive timesteps, bad YAML,
        an unusable ``out``, bad training conditions (named).
    """
    check_algo(algo)
    if residual is not None and residual not in RESIDUAL_BASES:
        raise ValueError(f"residual base must be one of {tuple(RESIDUAL_BASES)}, got "
                         f"{residual!r}")
    if vec_env not in VEC_ENVS:
        raise ValueError(f"vec_env must be one of {VEC_ENVS}, got {vec_env!r}")
    if isinstance(hyperparams, Hyperparams):
        hp = hyperparams
    else:
        hp = load_hyperparams(algo, hyperparams, residual=residual is not None)
    if residual_gains is None:
        residual_gains = hp.residual_gains or "tuned"
    timesteps = _check_int("timesteps", hp.n_timesteps if timesteps is None else timesteps, 1)
    seed = _check_int("seed", seed, 0)
    n_envs = _check_int("n_envs", hp.n_envs if n_envs is None else n_envs, 1)
    from fohflc_gym.scenarios import validation_pairs

    if n_eval_episodes is None:
        n_eval_episodes = 1 if validation is None else 16
    for name, v in (("eval_freq", eval_freq), ("n_eval_episodes", n_eval_episodes),
                    ("checkpoint_freq", checkpoint_freq)):
        _check_int(name, v, 1)
    val_pairs = None if validation is None else validation_pairs(validation, n_eval_episodes)
    backend = AUTO_VEC_ENV if vec_env == "auto" else vec_env
    cond = check_training_conditions(hp, backend, deployment, scenarios, randomize)
    profile = deployment.get("profile") if isinstance(deployment, dict) else \
        deployment if isinstance(deployment, str) else None
    trained_under = conditions_record(cond, profile)
    out = prepare_out(out, run_files(algo), overwrite)
    planned = trained_steps(algo, hp, n_envs, timesteps)
    if planned != timesteps:
        warnings.warn(f"{algo.upper()} trains whole rollouts of {rollout_steps(algo, hp, n_envs)} "
                      f"env steps ({n_envs} envs): {timesteps} steps asked, {planned} will be "
                      "trained", stacklevel=2)
    import torch

    if n_threads is not None:
        torch.set_num_threads(int(n_threads))

    venv, timer, base = build_env(hp, n_envs, seed, backend, residual, residual_gains, True,
                                  cond)
    # the eval env: the nominal scenario (the YAML's), under the training's deployment; with
    # validation, its episodes (never a judged one) instead
    val_envs: list = []
    eval_env, _, _ = build_env(hp, 1, seed + 10_000, "dummy", residual, residual_gains, False,
                               {"deployment": cond["deployment"]}, val_pairs, val_envs)

    tb_dir = None
    if tensorboard:
        if importlib.util.find_spec("tensorboard") is None:
            warnings.warn("tensorboard is not installed: training without TensorBoard logs "
                          "(pip install tensorboard, or fohflc-gym[rl])", stacklevel=2)
        else:
            tb_dir = str(out / "tb")
    cls = algo_class(algo)
    kwargs = dict(hp.algo_kwargs)
    accepted = set(inspect.signature(cls.__init__).parameters)
    unknown = sorted(set(kwargs) - accepted)
    if unknown:
        raise ValueError(f"{hp.source}: {unknown} are not arguments of {cls.__name__} "
                         f"(nor fohflc-gym keys)")
    noise = _action_noise(hp, venv.action_space)
    if noise is not None:
        kwargs["action_noise"] = noise
    model = cls(hp.policy, venv, seed=seed, device=device, verbose=verbose,
                tensorboard_log=tb_dir, policy_kwargs=hp.sb3_policy_kwargs(), **kwargs)
    command = command or command_line()
    kw = env_kwargs_of(hp)
    conditions = {"control_dt": kw["control_dt"], "torque_limit": kw["torque_limit"],
                  "scenario": kw["scenario"], "seed": seed, "eval_seed": seed + 10_000,
                  "n_envs": n_envs, "timesteps_requested": timesteps, "residual": residual,
                  "torch_threads": torch.get_num_threads(), "device": device,
                  "eval_precision": "torch (EvalCallback: SB3 float32 predict)",
                  "trained_under": trained_under}
    if val_pairs is not None:
        conditions["validation"] = {"set": validation, "episodes": [list(p) for p in val_pairs]}
    train_info = {"seed": seed, "timesteps_requested": timesteps, "n_envs": n_envs,
                  "vec_env": backend, "command": command}

    def model_meta(m) -> dict[str, Any]:
        # trained_under: beside env_kwargs, not in them -- an evaluation chooses its own
        # conditions; the record says which the model learned under
        return _meta(algo, hp, residual, base, venv, m,
                     {"train": {**train_info, "num_timesteps": int(m.num_timesteps)},
                      "trained_under": trained_under})

    callbacks, sb3_bar = _callbacks(model_meta, out, eval_env, hp, n_envs, algo, eval_freq,
                                    n_eval_episodes, checkpoint_freq, progress_bar, val_envs,
                                    on_evaluation)
    t0 = time.perf_counter()
    model.learn(total_timesteps=timesteps, callback=callbacks, progress_bar=sb3_bar,
                tb_log_name=algo)
    wall = time.perf_counter() - t0
    model_path = out / f"{algo}.zip"
    model.save(model_path)
    write_meta(model_path, model_meta(model))
    best_path = out / "best_model.zip"
    eval_cb = callbacks[0]
    if not np.isfinite(eval_cb.best_mean_reward):
        # no evaluation ran (timesteps < eval_freq): the final model is the best one
        model.save(best_path)
        write_meta(best_path, model_meta(model))
    best_cof = float(-eval_cb.best_mean_reward) if np.isfinite(eval_cb.best_mean_reward) \
        else float("nan")
    record = {
        "algo": algo, "residual": residual, **train_info,
        "timesteps": int(model.num_timesteps), "env_kwargs": kw,
        "trained_under": trained_under,
        "wall_time_s": round(wall, 2), "env_time_s": round(timer.env_time, 3),
        "env_time_share": round(timer.env_time / wall, 4) if wall > 0 else None,
        "steps_per_s": round(model.num_timesteps / wall, 1) if wall > 0 else None,
        "best_eval_cof": best_cof, "tensorboard": tb_dir is not None,
        **({} if val_pairs is None else {"validation": conditions["validation"]}),
        "hyperparams_source": hp.source, "versions": versions(),
        "date": time.strftime("%Y-%m-%dT%H:%M:%S"),
        "provenance": {**provenance(conditions), "command": command},
    }
    _write_config(out / "config.yml", hp, record)
    write_json(out / "train.json", record)
    venv.close()
    eval_env.close()
    return TrainResult(out=out, model_path=model_path, best_model_path=best_path,
                       wall_time=wall, env_time=timer.env_time, best_cof=best_cof, record=record)


def _write_config(path: Path, hp: Hyperparams, record: dict[str, Any]) -> None:
    import yaml

    doc = {ENV_ID: hp.to_dict(),
           "run": {k: record[k] for k in ("algo", "residual", "seed", "timesteps_requested",
                                          "timesteps", "n_envs", "vec_env", "command")}}
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
