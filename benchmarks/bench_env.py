"""Env speed: single-env and vector-env steps per second, against MuJoCo's Reacher-v5.

Run: ``python benchmarks/bench_env.py [--seconds 2]``. Prints a table and writes
``benchmarks/results/bench_env.json``. Ratios are against Reacher-v5 measured in the same run.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import fohflc_gym  # noqa: F401


def rate(step, seconds: float) -> float:
    """Calls of ``step`` per second over at least ``seconds`` (after a warm-up)."""
    for _ in range(50):
        step()
    n, t0 = 0, time.perf_counter()
    while True:
        for _ in range(100):
            step()
        n += 100
        dt = time.perf_counter() - t0
        if dt >= seconds:
            return n / dt


def single_env(control_dt: float, seconds: float) -> float:
    env = gym.make("fohflc_gym/TwoLinkArm-v0", control_dt=control_dt)
    env.reset(seed=0)
    a = np.array([1.0, 0.3], dtype=np.float32)

    def step():
        _, _, te, tr, _ = env.step(a)
        if te or tr:
            env.reset()

    return rate(step, seconds)


def vector_env(n: int, control_dt: float, seconds: float) -> float:
    env = gym.make_vec("fohflc_gym/TwoLinkArm-v0", num_envs=n,
                       vectorization_mode="vector_entry_point", control_dt=control_dt)
    env.reset(seed=0)
    a = np.tile(np.array([1.0, 0.3], dtype=np.float32), (n, 1))
    return n * rate(lambda: env.step(a), seconds)


def reacher(seconds: float) -> float | None:
    try:
        env = gym.make("Reacher-v5")
    except Exception as exc:  # mujoco missing
        print(f"Reacher-v5 unavailable: {exc}")
        return None
    env.reset(seed=0)
    a = np.zeros(env.action_space.shape, dtype=np.float32)

    def step():
        _, _, te, tr, _ = env.step(a)
        if te or tr:
            env.reset()

    return rate(step, seconds)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=2.0)
    args = ap.parse_args()
    s = args.seconds
    rows = []
    ref = reacher(s)
    if ref:
        rows.append(("Reacher-v5 (MuJoCo), single env", "-", 1, ref))
    for cdt in (1e-4, 1e-3):
        rows.append(("TwoLinkArm-v0, single env", cdt, 1, single_env(cdt, s)))
        for n in (1, 64, 1024):
            rows.append(("TwoLinkArm-v0, vector env", cdt, n, vector_env(n, cdt, s)))
    print(f"{'env':36s} {'control_dt':>10s} {'N':>5s} {'env-steps/s':>13s} "
          f"{'RK4 steps/s':>13s} {'vs Reacher':>10s}")
    out = []
    for name, cdt, n, r in rows:
        rk4 = r * round(cdt / 1e-4) if cdt != "-" else float("nan")
        ratio = r / ref if ref and cdt != "-" and n == 1 else float("nan")
        print(f"{name:36s} {cdt!s:>10s} {n:5d} {r:13,.0f} {rk4:13,.0f} {ratio:10.2f}")
        out.append({"env": name, "control_dt": cdt, "num_envs": n, "env_steps_per_s": r,
                    "rk4_steps_per_s": rk4, "ratio_vs_reacher": ratio})
    from fohflc_gym.provenance import provenance

    meta = {"provenance": provenance({"seconds_per_case": s}), "seconds_per_case": s,
            "date": time.strftime("%Y-%m-%d")}
    path = Path(__file__).parent / "results" / "bench_env.json"
    path.parent.mkdir(exist_ok=True)
    path.write_text(json.dumps({"meta": meta, "rows": out}, indent=2))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
