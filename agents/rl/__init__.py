"""RL baselines on ``fohflc_gym/TwoLinkArm-v0``: SAC, TD3 and PPO from stable-baselines3.

::

    from agents.rl import train, load_learned, evaluate_policies

    res = train("sac", timesteps=80_000, seed=0, out="runs/sac")            # or residual="fohflc"
    policy = load_learned("runs/sac/best_model.zip")                        # or "sac" (shipped)
    report = evaluate_policies(["sac", "residual-sac", "fohflc", "pid"], "all", "runs/cmp")

Modules: `agents.rl.config` (the hyperparameters, RL Baselines3 Zoo files), `agents.rl.zoo`
(the residual env id for the Zoo, Zoo runs turned into recorded zips), `agents.rl.vec_env`
(the SB3 ``VecEnv`` adapter over the native vector env, residual control, reward scale;
`agents.rl.vec_env.make_vec_env`, the env any SB3 algorithm trains on, with
`agents.rl.features.asinh_policy_kwargs`, the observation map inside the policy),
`agents.rl.train`, `agents.rl.policies` (loading models safely, classical policies
with tuned gains), `agents.evaluation` (tables, comparison, plots; classical policies need
no RL library there),
`agents.rl.tuning` (classical gains at the agents' ``control_dt``); the commands
``fohflc train-rl`` and ``fohflc evaluate`` are in the front end, `fohflc.rl`. Needs the
``rl`` extra (stable-baselines3, torch, pyyaml, rl_zoo3; tensorboard optional). Zips written by
``train`` load without unpickling; learned policies evaluate in float64 by default
(`agents.rl.mlp`): see `agents.rl.policies`.
"""

from __future__ import annotations

from typing import Any

_EXPORTS = {
    "train": "agents.rl.train",
    "TrainResult": "agents.rl.train",
    "load_hyperparams": "agents.rl.config",
    "Hyperparams": "agents.rl.config",
    "ArmVecEnv": "agents.rl.vec_env",
    "make_vec_env": "agents.rl.vec_env",
    "asinh_policy_kwargs": "agents.rl.features",
    "ResidualVecEnv": "agents.rl.vec_env",
    "load_learned": "agents.rl.policies",
    "LearnedPolicy": "agents.rl.policies",
    "classical_policy": "agents.gains",
    "evaluate_policies": "agents.evaluation",
    "tune_classical": "agents.rl.tuning",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:  # lazy: importing agents.rl does not import torch
    if name in _EXPORTS:
        import importlib

        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'agents.rl' has no attribute {name!r}")
