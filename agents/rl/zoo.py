r"""RL Baselines3 Zoo support: the residual env id, and Zoo runs made evaluable without pickles.

The shipped hyperparameter files are Zoo files (`agents.rl.config`). Direct agents train on
``fohflc_gym/TwoLinkArm-v0``, which ``--gym-packages fohflc_gym`` registers. Residual agents
need the classical base controller and its gains, which live in this layer, so their env id
``fohflc_agents/ResidualTwoLinkArm-v0`` (`ResidualTwoLinkArmEnv`) is registered by importing
this module -- ``--gym-packages agents.rl.zoo``, which registers ``TwoLinkArm-v0`` too::

    python -m rl_zoo3.train --algo sac --env fohflc_agents/ResidualTwoLinkArm-v0 \
        --gym-packages agents.rl.zoo --conf-file agents/hyperparams/sac.yml

`record_zoo_model` (``python -m agents.rl.zoo RUN_DIR --out model.zip``) turns a Zoo run into a
zip with a fohflc-gym record (``control_dt``, the residual base and its gains, the architecture
as data), so that ``fohflc evaluate model.zip`` scores it without ``--trust-pickle`` or
``--control-dt``, residual agents included. Reading the Zoo's zip for that unpickles it once:
the command asks for ``--trust-pickle``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.envs.registration import register, registry

import fohflc_gym  # noqa: F401  (registers TwoLinkArm-v0: --gym-packages agents.rl.zoo is enough)
from agents.rl.config import (
    DEFAULT_RESIDUAL_SCALE,
    ENV_ID,
    RESIDUAL_BASES,
    RESIDUAL_ENV_ID,
    SAFE_YAML,
    check_algo,
    parse_section,
    read_yaml,
)


class ResidualTwoLinkArmEnv(gym.Wrapper):
    """``TwoLinkArm-v0`` whose action is a correction added to a classical controller's torque.

    The Zoo's view of `agents.rl.vec_env.ResidualVecEnv`, one env at a time: the applied torque
    is ``base(obs) + clip(action, -residual_scale, residual_scale)`` [N m], which the arm clips
    to its torque limit as usual; the base sees every observation once, in order, and is reset
    with the env. Registered as ``fohflc_agents/ResidualTwoLinkArm-v0``.

    Parameters
    ----------
    base : str, default "fohflc"
        The base controller: a registered controller kind (``"fohflc"``, ``"iohflc"``,
        ``"pid"``, ...).
    base_gains : str, default "tuned"
        Its gains: ``"tuned"`` (shipped, tuned at the env's ``control_dt``), ``"paper"`` or a
        gains JSON file.
    residual_scale : float, default DEFAULT_RESIDUAL_SCALE
        Bound of the correction [N m], > 0.
    **arm_kwargs
        Arguments of ``TwoLinkArm-v0`` (``scenario``, ``control_dt`` [s], ``torque_limit``
        [N m], ...); ``control_dt`` defaults to 0.01 s here, the period the shipped gains were
        tuned at (``TwoLinkArm-v0``'s own default is 1e-3 s).

    Raises
    ------
    ValueError
        An unknown base, a non-positive ``residual_scale``, gains that do not exist for the
        ``control_dt``, or a bad arm argument (named).
    """

    def __init__(self, base: str = "fohflc", base_gains: str = "tuned",
                 residual_scale: float = DEFAULT_RESIDUAL_SCALE, **arm_kwargs: Any) -> None:
        from agents.rl.policies import DEFAULT_AGENT_CONTROL_DT, classical_policy
        from fohflc_gym.envs import TwoLinkArmEnv

        if base not in RESIDUAL_BASES:
            raise ValueError(f"base must be a controller kind, one of {list(RESIDUAL_BASES)}, "
                             f"got {base!r}")
        scale = float(residual_scale)
        if isinstance(residual_scale, bool) or not (np.isfinite(scale) and scale > 0):
            raise ValueError(f"residual_scale must be a finite number > 0 N m, got "
                             f"{residual_scale!r}")
        arm_kwargs.setdefault("control_dt", DEFAULT_AGENT_CONTROL_DT)
        arm = TwoLinkArmEnv(**arm_kwargs)
        super().__init__(arm)
        cfg = arm.config
        self.base = classical_policy(base, cfg.control_dt, base_gains, cfg.torque_limit)
        self.residual_scale = scale
        self.action_space = spaces.Box(-scale, scale, (2,), dtype=np.float32)
        self._obs: np.ndarray | None = None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Reset the arm and the base controller.

        Parameters
        ----------
        seed : int, optional
            The arm's seed.
        options : dict, optional
            The arm's reset options.

        Returns
        -------
        obs : ndarray
            The first observation.
        info : dict
            The arm's reset info.
        """
        obs, info = self.env.reset(seed=seed, options=options)
        self.base.reset()
        self._obs = np.asarray(obs, dtype=np.float64)
        return obs, info

    def step(self, action):
        """Apply the base torque plus the clipped correction for one control period.

        Parameters
        ----------
        action : array_like, shape (2,)
            The correction [N m], clipped to ``[-residual_scale, residual_scale]``.

        Returns
        -------
        obs : ndarray
            The next observation.
        reward : float
            The arm's reward.
        terminated : bool
            Whether the episode ended.
        truncated : bool
            Whether it was cut short.
        info : dict
            The arm's info, with ``"base_torque"``, the base controller's torque [N m].

        Raises
        ------
        RuntimeError
            If called before `reset`.
        """
        if self._obs is None:
            raise RuntimeError("step before reset()")
        # one row, as ResidualVecEnv feeds the base: the same torques bit for bit
        base, _ = self.base.predict(self._obs[None])
        residual = np.clip(np.asarray(action, dtype=np.float64), -self.residual_scale,
                           self.residual_scale)
        obs, reward, terminated, truncated, info = self.env.step(base[0] + residual)
        self._obs = np.asarray(obs, dtype=np.float64)
        info["base_torque"] = base[0]
        return obs, reward, terminated, truncated, info


if RESIDUAL_ENV_ID not in registry:
    register(id=RESIDUAL_ENV_ID, entry_point="agents.rl.zoo:ResidualTwoLinkArmEnv")


# -- Zoo runs -> recorded zips ---------------------------------------------------------------

def _env_section(conf_file: str | Path, env_id: str) -> dict[str, Any]:
    """Read the ``env_kwargs`` of ``env_id``'s section of a hyperparameter file ({} if none)."""
    data = read_yaml(conf_file)
    section = data.get(env_id) if isinstance(data, dict) else None
    if not isinstance(section, dict):
        raise ValueError(f"{conf_file} has no section {env_id!r} (sections: "
                         f"{list(data) if isinstance(data, dict) else []})")
    return dict(section.get("env_kwargs") or {})


def parse_env_kwargs(items: list[str]) -> dict[str, Any]:
    """Read the Zoo's ``--env-kwargs KEY:VALUE ...`` words as data.

    The Zoo evaluates each value as Python; here it must be a literal, nothing runs.

    Parameters
    ----------
    items : list of str
        The ``KEY:VALUE`` words.

    Returns
    -------
    dict
        The keyword arguments.

    Raises
    ------
    ValueError
        A word without ``:`` or a value that is not a Python literal.
    """
    import ast

    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition(":")
        if not sep or not key:
            raise ValueError(f"--env-kwargs takes KEY:VALUE words, got {item!r}")
        try:
            out[key] = ast.literal_eval(value)
        except (ValueError, SyntaxError):
            raise ValueError(f"--env-kwargs {item!r}: {value!r} is not a Python literal "
                             "(quote strings: scenario:\"'nominal'\")") from None
    return out


def merged_env_kwargs(conf_file: str | Path, env_id: str,
                      given: dict[str, Any]) -> dict[str, Any]:
    """Merge the command line's env keyword arguments over the file's ``env_kwargs``.

    rl_zoo3 2.9 replaces the file's ``env_kwargs`` by ``--env-kwargs`` whole, so a command line
    that spells out conditions alone drops ``control_dt`` (and the scenario, the torque limit,
    a residual base) and trains at ``TwoLinkArm-v0``'s default 1e-3 s, where a delay of
    0.01 s is ten periods. Give the Zoo this full set (`env_kwargs_words`).

    Parameters
    ----------
    conf_file : str or Path
        The hyperparameter file (``--conf-file``).
    env_id : str
        Its section (``--env``).
    given : dict
        The command line's ``--env-kwargs`` (`parse_env_kwargs`).

    Returns
    -------
    dict
        The merged keyword arguments.

    Raises
    ------
    ValueError
        The file has no section ``env_id``.
    """
    return {**_env_section(conf_file, env_id), **given}


def env_kwargs_words(kwargs: dict[str, Any]) -> list[str]:
    """Write keyword arguments as the Zoo's ``--env-kwargs`` words (``KEY:repr(VALUE)``).

    Parameters
    ----------
    kwargs : dict
        The keyword arguments (literals).

    Returns
    -------
    list of str
        One ``KEY:VALUE`` word each, which `parse_env_kwargs` and the Zoo read back.
    """
    return [f"{k}:{v!r}" for k, v in kwargs.items()]


def _option_values(argv: list[str], *names: str) -> list[str] | None:
    """Return the words after the last of ``names`` in ``argv`` up to the next option."""
    found = None
    for i, word in enumerate(argv):
        if word in names:
            found = []
            for nxt in argv[i + 1:]:
                if nxt.startswith("-") and not nxt[1:2].isdigit():
                    break
                found.append(nxt)
    return found


def check_zoo_command(argv: list[str]) -> None:
    """Refuse a Zoo command whose ``--env-kwargs`` would drop some of the file's ``env_kwargs``.

    Checked when ``rl_zoo3.train`` imports this module (``--gym-packages agents.rl.zoo``): the
    Zoo gives its gym packages no other hook before it builds the envs.

    Parameters
    ----------
    argv : list of str
        The command line after the program name.

    Raises
    ------
    ValueError
        ``--env-kwargs`` with ``--conf-file`` leaves out keys of the file's section; the
        message names them and gives the full ``--env-kwargs`` to use.
    """
    given = _option_values(argv, "--env-kwargs")
    conf = _option_values(argv, "--conf-file", "-conf", "--conf")
    env = _option_values(argv, "--env")
    if not given or not conf or not env:
        return
    file_kw = _env_section(conf[0], env[0])
    dropped = [k for k in file_kw if k not in parse_env_kwargs(given)]
    if dropped:
        full = merged_env_kwargs(conf[0], env[0], parse_env_kwargs(given))
        raise ValueError(
            f"--env-kwargs replaces the env_kwargs of {conf[0]}'s {env[0]} section in rl_zoo3, "
            f"so {', '.join(dropped)} would be dropped (control_dt would be TwoLinkArm-v0's "
            f"default 1e-3 s); give them all: --env-kwargs "
            + " ".join(f'"{w}"' for w in env_kwargs_words(full)))


def _is_zoo_train(argv: list[str]) -> bool:
    """Whether this process is ``python -m rl_zoo3.train``."""
    p = Path(argv[0]) if argv else Path()
    return p.name == "train.py" and p.parent.name == "rl_zoo3"


if _is_zoo_train(sys.argv):  # imported by the Zoo as a gym package: before it builds the envs
    try:
        check_zoo_command(sys.argv[1:])
    except ValueError as _exc:
        raise SystemExit(f"agents.rl.zoo: error: {_exc}") from None


def zoo_run_files(run_dir: str | Path) -> tuple[Path, Path, str]:
    """Find the model zip and saved config of a Zoo run folder.

    Parameters
    ----------
    run_dir : str or Path
        ``<log folder>/<algo>/<env>_<n>``, as ``rl_zoo3.train`` writes it (the env id with
        ``/`` as ``-``).

    Returns
    -------
    tuple[Path, Path, str]
        ``(<run_dir>/<env>.zip, <run_dir>/<env>/config.yml, env id)``.

    Raises
    ------
    ValueError
        Not a Zoo run of ``TwoLinkArm-v0`` or its residual variant.
    """
    run_dir = Path(run_dir)
    for env_id in (ENV_ID, RESIDUAL_ENV_ID):
        name = env_id.replace("/", "-")
        model, config = run_dir / f"{name}.zip", run_dir / name / "config.yml"
        if model.is_file() and config.is_file():
            return model, config, env_id
    raise ValueError(f"{run_dir} is not a Zoo run folder of {ENV_ID} or {RESIDUAL_ENV_ID} "
                     f"(expected <env>.zip and <env>/config.yml, the env id's '/' as '-')")


def read_zoo_config(path: str | Path) -> dict[str, Any]:
    """Read a Zoo run's saved hyperparameters (``<run>/<env>/config.yml``) as a plain mapping.

    The Zoo dumps an ``OrderedDict`` with PyYAML's Python tag; this reads that one tag as a
    mapping with a safe loader, so no other Python object can be built.

    Parameters
    ----------
    path : str or Path
        The ``config.yml``.

    Returns
    -------
    dict
        The section, in the Zoo's form (`agents.rl.config.parse_section` reads it).

    Raises
    ------
    ValueError
        Not a mapping of hyperparameters, not YAML, or a tag other than the Zoo's
        ``OrderedDict`` (one line naming the file).
    """
    import yaml

    class _Loader(yaml.SafeLoader):
        pass

    def ordered(loader, node):
        pairs = loader.construct_sequence(node.value[0], deep=True) if node.value else []
        return {k: v for k, v in pairs}

    _Loader.add_constructor("tag:yaml.org,2002:python/object/apply:collections.OrderedDict",
                            ordered)
    data = read_yaml(path, "Zoo config", _Loader,
                     SAFE_YAML + ", and the Zoo's !!python/object/apply:collections.OrderedDict")
    if not isinstance(data, dict):
        raise ValueError(f"{path}: not a Zoo config.yml (a mapping of hyperparameters)")
    return data


def record_zoo_model(run_dir: str | Path, out: str | Path, algo: str | None = None,
                     trust_pickle: bool = False, overwrite: bool = False) -> Path:
    """Copy a Zoo run's final model to ``out`` with a fohflc-gym record.

    The record holds what `agents.rl.policies.load_learned` needs to evaluate the model
    without unpickling it again: the algorithm, ``env_kwargs`` (``control_dt`` [s],
    ``torque_limit`` [N m], ...), the residual base with its gains and correction bound [N m],
    the architecture as data, and the Zoo's hyperparameters in the project's form.

    Parameters
    ----------
    run_dir : str or Path
        The Zoo run folder (`zoo_run_files`).
    out : str or Path
        The zip to write.
    algo : str, optional
        ``"sac"``, ``"td3"`` or ``"ppo"``; default: the run folder's parent's name.
    trust_pickle : bool, default False
        Required: reading the Zoo's zip unpickles it, which runs any code it contains.
    overwrite : bool, default False
        Replace an existing ``out``.

    Returns
    -------
    Path
        ``out``.

    Raises
    ------
    ValueError
        No ``trust_pickle``, not a Zoo run, an unknown algorithm, an existing ``out``
        without ``overwrite``, or a config the project's loader refuses (named).
    """
    import shutil

    from agents.rl.policies import (
        DEFAULT_AGENT_CONTROL_DT,
        classical_policy,
        policy_record,
        write_meta,
    )
    from fohflc_gym.scenarios import get_scenario
    from fohflc_gym.validation import DEFAULT_TORQUE_LIMIT

    model_path, config_path, env_id = zoo_run_files(run_dir)
    algo = check_algo(algo or Path(run_dir).resolve().parent.name)
    out = Path(out)
    if out.exists() and not overwrite:
        raise ValueError(f"{out} exists; pass overwrite=True (--overwrite) to replace it")
    if not trust_pickle:
        raise ValueError(f"reading {model_path} unpickles it, which runs any code the file "
                         "contains: pass trust_pickle=True (--trust-pickle) only if you trust it")
    saved = read_zoo_config(config_path)
    hp = parse_section(algo, saved, str(config_path))
    env_kwargs = {"scenario": "nominal", "control_dt": DEFAULT_AGENT_CONTROL_DT,
                  "torque_limit": DEFAULT_TORQUE_LIMIT, **hp.env_kwargs}
    from agents.rl.config import algo_class

    model = algo_class(algo).load(model_path, device="cpu")
    residual = None
    if env_id == RESIDUAL_ENV_ID:
        base = classical_policy(hp.residual_base or "fohflc", env_kwargs["control_dt"],
                                hp.residual_gains or "tuned", env_kwargs["torque_limit"])
        residual = {"base": hp.residual_base or "fohflc", "params": base.params.to_dict(),
                    "options": base.options.to_dict(), "residual_scale": hp.residual_scale}
    meta = {"algo": algo, "env_id": ENV_ID, "env_kwargs": env_kwargs,
            "plant_gravity": get_scenario(env_kwargs["scenario"]).plant.gravity,
            "residual": residual, "obs_asinh_scale": None, "obs_asinh_in_policy":
            hp.obs_asinh_scale is not None, "normalize": None,
            "policy": policy_record(model, algo), "hyperparams": hp.to_dict(),
            "train": {"num_timesteps": int(model.num_timesteps), "source": "rl_zoo3",
                      "zoo_env_id": env_id}}
    if hp.normalize and hp.normalize.get("norm_obs", True):
        meta["normalize"] = _vecnormalize_stats(config_path.parent / "vecnormalize.pkl")
    out.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(model_path, out)
    write_meta(out, meta)
    return out


def _vecnormalize_stats(path: Path) -> dict[str, Any]:
    """Read a Zoo run's observation statistics as numbers (what the record stores)."""
    import pickle

    if not path.is_file():
        raise ValueError(f"{path} is missing: the run normalised observations")
    with open(path, "rb") as fh:
        vn = pickle.load(fh)
    return {"mean": vn.obs_rms.mean.tolist(), "var": vn.obs_rms.var.tolist(),
            "clip_obs": float(vn.clip_obs), "epsilon": float(vn.epsilon)}


def main(argv: list[str] | None = None) -> int:
    """Run ``python -m agents.rl.zoo RUN_DIR --out FILE.zip --trust-pickle`` (`record_zoo_model`).

    Parameters
    ----------
    argv : list of str, optional
        The arguments; None: ``sys.argv[1:]``.

    Returns
    -------
    int
        The exit status: 0, or 2 after an error (printed as one line).
    """
    p = argparse.ArgumentParser(
        prog="python -m agents.rl.zoo",
        description="Copy an RL Baselines3 Zoo run's final model (RUN_DIR/<env>.zip) to --out "
                    "with a fohflc-gym record, so that `fohflc evaluate` scores it without "
                    "--trust-pickle or --control-dt (residual agents included). Writes only "
                    "--out.")
    p.add_argument("run_dir", help="the Zoo run folder, <log folder>/<algo>/<env>_<n>")
    p.add_argument("--out", required=True, help="the zip to write")
    p.add_argument("--algo", default=None, help="sac, td3 or ppo (default: the run folder's "
                                                "parent's name)")
    p.add_argument("--trust-pickle", action="store_true",
                   help="required: reading the Zoo's zip unpickles it (runs its code)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out")
    args = p.parse_args(argv)
    try:
        out = record_zoo_model(args.run_dir, args.out, args.algo, args.trust_pickle,
                               args.overwrite)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {out}")
    return 0


__all__ = ["ResidualTwoLinkArmEnv", "check_zoo_command", "env_kwargs_words", "merged_env_kwargs",
           "parse_env_kwargs", "read_zoo_config", "record_zoo_model", "zoo_run_files"]

if __name__ == "__main__":
    raise SystemExit(main())
