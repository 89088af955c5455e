"""Write ``engine_golden.json``: the engine's results on a fixed set of closed loops.

Run once on the engine a speed change replaces (``python tests/data/make_engine_golden.py``);
``tests/test_engine_golden.py`` then holds every later engine to those results (1e-12
relative). The set covers every kernel (hybrid FOHFLC/IOHFLC, PID), both timings, scenarios with
payload steps, parameter changes and disturbances, diverging candidates, early-stop bounds and the
env's held-torque path, on cut scenarios so the test runs in seconds. The portable engine is
bit-identical across x86-64 CPUs (docs/reproducibility.md), so the file holds on any of them.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np

from fohflc_gym.control import KINDS
from fohflc_gym.control.hybrid import FOHFLC_TABLE4, IOHFLC_TABLE4
from fohflc_gym.evaluate import evaluate_batch
from fohflc_gym.scenarios import get_scenario

HERE = Path(__file__).resolve().parent
SCENARIOS = ("nominal", "m1m2+5%", "b11b21-5%", "dist-both")
DURATION = 1.2  # s: past the first payload step at t = 1 s
CASES = (("continuous", None), ("sampled", 1e-3), ("sampled", 1e-4))


def candidates(kind: str, n_random: int = 5, seed: int = 0) -> np.ndarray:
    """The paper's Table 4 gains (FOHFLC, IOHFLC), then log-uniform draws inside the bounds."""
    layout = KINDS[kind].layout
    lo, hi = layout.bounds[:, 0], layout.bounds[:, 1]
    rng = np.random.default_rng(seed)
    u = rng.random((n_random, lo.size))
    log = layout.log_scale
    X = np.where(log, lo ** (1 - u) * hi ** u, lo + u * (hi - lo))
    paper = {"fohflc": FOHFLC_TABLE4, "iohflc": IOHFLC_TABLE4}.get(kind)
    if paper is not None:
        X = np.vstack([layout.to_vector(paper), X])
    return X


def results(cands: dict) -> list[dict]:
    rows = []
    for kind, X in cands.items():
        for name in SCENARIOS:
            sc = get_scenario(name).replace(duration=DURATION)
            for timing, cdt in CASES:
                for limit in (20.0, float("inf")):
                    r = evaluate_batch(kind, X, sc, timing=timing, control_dt=cdt,
                                       torque_limit=limit)
                    rows.append({"kind": kind, "scenario": name, "timing": timing,
                                 "control_dt": cdt, "torque_limit": limit, "stop_above": None,
                                 "iae": r.iae.tolist(), "cof": r.cof.tolist(),
                                 "t_end": r.t_end.tolist(), "peak": r.peak_torque.tolist(),
                                 "diverged": r.diverged.tolist(),
                                 "stopped_early": r.stopped_early.tolist()})
                    # The same runs against bounds half their full COF: stopped part-way.
                    bound = np.where(r.cof < 1e4, 0.5 * r.cof, np.inf)
                    s = evaluate_batch(kind, X, sc, timing=timing, control_dt=cdt,
                                       torque_limit=limit, stop_above=bound)
                    rows.append({**rows[-1], "stop_above": bound.tolist(),
                                 "iae": s.iae.tolist(), "cof": s.cof.tolist(),
                                 "t_end": s.t_end.tolist(), "peak": s.peak_torque.tolist(),
                                 "diverged": s.diverged.tolist(),
                                 "stopped_early": s.stopped_early.tolist()})
    return rows


def env_rollout(seed: int = 0, n_steps: int = 300) -> dict:
    """A TwoLinkArm-v0 episode under a fixed pseudo-random torque sequence (held-torque path)."""
    import gymnasium as gym

    import fohflc_gym  # noqa: F401

    env = gym.make("fohflc_gym/TwoLinkArm-v0", scenario="dist-both", control_dt=1e-3)
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-3.0, 3.0, (n_steps, 2))
    observations, rewards = [obs.tolist()], []
    for a in actions:
        obs, r, term, trunc, _ = env.step(a)
        observations.append(obs.tolist())
        rewards.append(float(r))
        if term or trunc:
            break
    env.close()
    return {"seed": seed, "actions": actions.tolist(), "observations": observations,
            "rewards": rewards}


def main() -> None:
    commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True,
                            cwd=HERE).stdout.strip()
    cands = {kind: candidates(kind) for kind in ("fohflc", "iohflc", "pid")}
    data = {"made_by": "python tests/data/make_engine_golden.py", "engine_commit": commit,
            "duration": DURATION, "candidates": {k: X.tolist() for k, X in cands.items()},
            "closed_loop": results(cands), "env": env_rollout()}
    (HERE / "engine_golden.json").write_text(json.dumps(data) + "\n")


if __name__ == "__main__":
    main()
