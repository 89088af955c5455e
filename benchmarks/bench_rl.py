"""RL speed: SAC training steps/s on TwoLinkArm-v0 against the same SAC on Pendulum-v1, the
share of training time spent inside our env, the VecEnv backends, and the shipped policies' COF.

Run: ``python benchmarks/bench_rl.py [--steps 3000] [--seconds 2]``. Prints a summary and writes
``benchmarks/results/bench_rl.json``. Every figure comes from this run, on this machine:

1. ``vec_env``: env steps/s (random actions, autoreset) of the project's native vector env
   behind :class:`agents.rl.vec_env.ArmVecEnv` and of SB3's ``DummyVecEnv`` of single envs, for
   several ``n_envs`` (measured alternately, best of 3), and PPO training steps/s with 8 envs on
   either backend; this is what ``fohflc train-rl --vec-env auto`` chose from.
2. ``sac``: SAC with the hyperparameters of ``agents/hyperparams/sac.yml`` (the same network,
   batch, buffer, one gradient step per env step) trained for ``--steps`` steps after its
   ``learning_starts`` on ``TwoLinkArm-v0`` (10 ms steps) and on Gymnasium's ``Pendulum-v1``, in
   the same run; steps/s and the share of the wall time spent inside the env (target < 10 %).
3. ``policies``: COF on the nominal scenario of the shipped SAC and residual SAC next to FOHFLC
   (tuned at 10 ms, sampled; and Table 4 gains, continuous).
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

import fohflc_gym  # noqa: F401
from fohflc_gym.provenance import provenance

OUT = Path(__file__).resolve().parent / "results" / "bench_rl.json"


def _env_rate(venv, n: int, acts: np.ndarray, seconds: float) -> float:
    steps, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for k in range(50):
            venv.step(acts[k % 64])
        steps += 50 * n
    return steps / (time.perf_counter() - t0)


def vec_env_rates(n_envs_list: list[int], seconds: float, repeats: int = 3) -> list[dict]:
    """Env steps/s of both backends; the two are measured alternately, best of ``repeats``."""
    from agents.rl.train import make_arm_vec_env

    rows = []
    kw = {"control_dt": 0.01}
    for n in n_envs_list:
        envs = {}
        for backend in ("native", "dummy"):
            venv = make_arm_vec_env(n, kw, backend)
            venv.seed(0)
            venv.reset()
            envs[backend] = venv
        acts = np.random.default_rng(0).uniform(-20, 20, (64, n, 2)).astype(np.float32)
        best = {"native": 0.0, "dummy": 0.0}
        for _ in range(repeats):
            for backend, venv in envs.items():
                best[backend] = max(best[backend], _env_rate(venv, n, acts, seconds))
        row = {"n_envs": n, **{k: round(v, 1) for k, v in best.items()}}
        row["native_over_dummy"] = round(best["native"] / best["dummy"], 2)
        rows.append(row)
        for venv in envs.values():
            venv.close()
    return rows


def ppo_rates(steps: int, repeats: int = 2) -> dict:
    """PPO training steps/s (ppo.yml, 8 envs) with either backend, best of ``repeats``."""
    from stable_baselines3 import PPO

    from agents.rl.config import load_hyperparams
    from agents.rl.train import build_env

    hp = load_hyperparams("ppo")
    best = {"native": 0.0, "dummy": 0.0}
    for _ in range(repeats):
        for backend in best:
            venv, _, _ = build_env(hp, hp.n_envs, 0, backend, None, "tuned", True)
            model = PPO(hp.policy, venv, seed=0, device="cpu",
                        policy_kwargs=hp.sb3_policy_kwargs(), **hp.algo_kwargs)
            t0 = time.perf_counter()
            model.learn(steps)
            best[backend] = max(best[backend], model.num_timesteps / (time.perf_counter() - t0))
            venv.close()
    return {"n_envs": hp.n_envs, "steps": steps, **{k: round(v, 1) for k, v in best.items()},
            "native_over_dummy": round(best["native"] / best["dummy"], 2)}


def sac_rate(env_id: str, steps: int, seed: int = 0) -> dict:
    """SAC steps/s and env share for ``steps`` steps after learning_starts."""
    from stable_baselines3 import SAC
    from stable_baselines3.common.vec_env import DummyVecEnv

    from agents.rl.config import load_hyperparams
    from agents.rl.vec_env import EnvTimer

    hp = load_hyperparams("sac")
    kw = dict(hp.algo_kwargs)
    if env_id == "fohflc_gym/TwoLinkArm-v0":
        from agents.rl.train import build_env

        venv, timer, _ = build_env(hp, 1, seed, "auto", None, "tuned", True)
    else:
        venv = timer = EnvTimer(DummyVecEnv([lambda: gym.make(env_id)]))
    model = SAC(hp.policy, venv, seed=seed, device="cpu", policy_kwargs=hp.sb3_policy_kwargs(),
                **kw)
    model.learn(hp.algo_kwargs.get("learning_starts", 100) + 200)  # warm-up, buffer filled
    timer.env_time = 0.0
    t0 = time.perf_counter()
    model.learn(steps, reset_num_timesteps=False)
    wall = time.perf_counter() - t0
    return {"env": env_id, "steps": steps, "wall_s": round(wall, 2),
            "steps_per_s": round(steps / wall, 1), "env_time_s": round(timer.env_time, 3),
            "env_share": round(timer.env_time / wall, 4)}


def policy_cofs() -> dict:
    from agents.evaluation import Entry, run_entry
    from agents.rl.policies import SHIPPED, classical_policy, load_learned

    out = {}
    for name in SHIPPED:
        try:
            p = load_learned(name)
        except ValueError as exc:
            out[name] = str(exc)
            continue
        row, _ = run_entry(Entry(name, p, "sampled"), "nominal", p.control_dt, 20.0)
        out[name] = row["cof"]
    ctrl = classical_policy("fohflc", 0.01, "tuned")
    out["fohflc (tuned at 10 ms, sampled)"] = run_entry(
        Entry("fohflc", ctrl, "sampled"), "nominal", 0.01, 20.0)[0]["cof"]
    ref = classical_policy("fohflc", None, "paper")
    out["fohflc (Table 4, continuous)"] = run_entry(
        Entry("fohflc", ref, "continuous"), "nominal", 0.01, 20.0)[0]["cof"]
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=3000, help="timed SAC steps per env")
    ap.add_argument("--seconds", type=float, default=2.0, help="per VecEnv measurement")
    ap.add_argument("--ppo-steps", type=int, default=16384, help="PPO steps per backend")
    args = ap.parse_args()
    torch.set_num_threads(1)
    print("VecEnv backends (env steps/s, random actions, control_dt = 10 ms):")
    vec = vec_env_rates([1, 4, 8, 16], args.seconds)
    for r in vec:
        print(f"  n_envs = {r['n_envs']:2d}: native {r['native']:9.0f}  dummy {r['dummy']:9.0f}"
              f"  ratio {r['native_over_dummy']:.2f}")
    ppo = ppo_rates(args.ppo_steps)
    print(f"PPO training (ppo.yml, {ppo['n_envs']} envs, {ppo['steps']} steps): native "
          f"{ppo['native']:.0f}, dummy {ppo['dummy']:.0f} steps/s, ratio "
          f"{ppo['native_over_dummy']:.2f}")
    print(f"SAC training, {args.steps} steps after learning_starts (sac.yml settings):")
    ours = sac_rate("fohflc_gym/TwoLinkArm-v0", args.steps)
    pend = sac_rate("Pendulum-v1", args.steps)
    for r in (ours, pend):
        print(f"  {r['env']:28s} {r['steps_per_s']:7.1f} steps/s, "
              f"{100 * r['env_share']:.1f} % of the time in the env")
    ratio = round(ours["steps_per_s"] / pend["steps_per_s"], 3)
    print(f"  TwoLinkArm-v0 / Pendulum-v1 = {ratio}")
    cofs = policy_cofs()
    print("COF on the nominal scenario:")
    for k, v in cofs.items():
        print(f"  {k:36s} {v if isinstance(v, str) else f'{v:.5g}'}")
    result = {
        "vec_env": vec,
        "ppo_training_by_vec_env": ppo,
        "sac": {"twolinkarm": ours, "pendulum": pend, "twolinkarm_over_pendulum": ratio,
                "env_share_target": 0.10,
                "env_share_met": bool(ours["env_share"] < 0.10)},
        "policies_cof_nominal": cofs,
        "config": {"steps": args.steps, "seconds": args.seconds, "ppo_steps": args.ppo_steps,
                   "repeats": "vec_env best of 3, PPO best of 2", "torch_threads": 1,
                   "control_dt": 0.01},
        "machine": {**provenance({"control_dt": 0.01, "torch_threads": 1}),
                    "load_avg_1min_at_end": round(os.getloadavg()[0], 2)},
        "date": time.strftime("%Y-%m-%dT%H:%M:%S"),
    }
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
