"""How far a learned policy's COF moves under float32 rounding differences, and the float64 path.

Each shipped policy (``sac``, ``ppo``, ``residual-sac``) is evaluated on the nominal scenario and
on all 16 scenarios (mean COF) under variants that change only the last bits of the network's
arithmetic. Every variant runs in a fresh subprocess, because the variables must be set before
torch (or numpy) is imported:

- ``torch`` (SB3's float32 predict): default; ``MKL_CBWR=COMPATIBLE|AVX2|AVX512`` (MKL's
  conditional numerical reproducibility: other GEMM kernels); ``ATEN_CPU_CAPABILITY=avx2|default``
  (torch's vectorised ``asinh``/``tanh`` kernels); ``torch.set_num_threads(1|2)``; observations
  perturbed by relative noise ``1e-12 * N(0, 1)`` (seeds 0-4);
- ``float64`` (:mod:`agents.rl.mlp`): default; ``NPY_DISABLE_CPU_FEATURES=X86_V4`` when numpy
  reports X86_V4 (an AVX2 machine's numpy dispatch); the same observation perturbations.

A perturbation of 1e-12 is far below float32 resolution (6e-8), so what it changes is only the
rounding inside the network; if the COF moves by percent, the closed loop amplifies rounding and
no float32 figure can hold across machines.

::

    python benchmarks/policy_spread.py                       # about 10 min on 2 busy cores
    python benchmarks/policy_spread.py --scenarios nominal   # nominal only, faster

Writes ``benchmarks/results/policy_spread.json`` (``--out``; refuses to overwrite without
``--overwrite``).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
POLICY_NAMES = ("sac", "ppo", "residual-sac")
CLEAR = ("MKL_CBWR", "ATEN_CPU_CAPABILITY", "NPY_DISABLE_CPU_FEATURES")
SEEDS = (0, 1, 2, 3, 4)
REL = 1e-12


def worker(precision: str, threads: int | None, seed: int | None, rel: float,
           scenarios: str) -> dict:
    import gymnasium as gym
    import numpy as np
    import torch

    import fohflc_gym  # noqa: F401
    from agents.rl.policies import load_learned
    from fohflc_gym.episode import rollout
    from fohflc_gym.scenarios import SCENARIOS

    if threads is not None:
        torch.set_num_threads(threads)
    names = list(SCENARIOS) if scenarios == "all" else ["nominal"]
    out = {"torch_threads": torch.get_num_threads(),
           "torch_cpu_capability": torch.backends.cpu.get_cpu_capability(), "policies": {}}
    for name in POLICY_NAMES:
        pol = load_learned(name, precision=precision)
        if seed is not None:
            rng = np.random.default_rng(seed)
            predict = pol.predict

            def noisy(obs, state=None, episode_start=None, deterministic=True, _p=predict,
                      _r=rng):
                obs = np.asarray(obs, dtype=np.float64)
                return _p(obs * (1.0 + rel * _r.standard_normal(obs.shape)), state,
                          episode_start, deterministic)

            pol.predict = noisy
        cofs = {}
        for sc in names:
            env = gym.make("fohflc_gym/TwoLinkArm-v0", scenario=sc, control_dt=pol.control_dt,
                           torque_limit=pol.torque_limit)
            ep = rollout(pol, env, seed=0)
            env.close()
            cofs[sc] = float(ep.info["cof"])
        out["policies"][name] = {"nominal": cofs["nominal"],
                                 "mean16": float(np.mean(list(cofs.values())))
                                 if len(cofs) > 1 else None}
    return out


def variants(x86_v4: bool) -> list[dict]:
    v: list[dict] = [{"name": "default", "precision": "torch"}]
    for cbwr in ("COMPATIBLE", "AVX2", "AVX512"):
        v.append({"name": f"MKL_CBWR={cbwr}", "precision": "torch", "threads": 1,
                  "env": {"MKL_CBWR": cbwr}})
    for cap in ("avx2", "default"):
        v.append({"name": f"ATEN_CPU_CAPABILITY={cap}", "precision": "torch", "threads": 1,
                  "env": {"ATEN_CPU_CAPABILITY": cap}})
    for n in (1, 2):
        v.append({"name": f"threads={n}", "precision": "torch", "threads": n})
    for s in SEEDS:
        v.append({"name": f"perturb seed {s}", "precision": "torch", "threads": 1, "seed": s})
    v.append({"name": "default", "precision": "float64"})
    if x86_v4:
        v.append({"name": "NPY_DISABLE_CPU_FEATURES=X86_V4", "precision": "float64",
                  "env": {"NPY_DISABLE_CPU_FEATURES": "X86_V4"}})
    for s in SEEDS:
        v.append({"name": f"perturb seed {s}", "precision": "float64", "seed": s})
    return v


def run_variant(v: dict, scenarios: str) -> dict:
    env = {k: val for k, val in os.environ.items() if k not in CLEAR}
    env.update(v.get("env", {}))
    cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", "--precision",
           v["precision"], "--scenarios", scenarios, "--rel", repr(REL)]
    if v.get("threads") is not None:
        cmd += ["--threads", str(v["threads"])]
    if v.get("seed") is not None:
        cmd += ["--seed", str(v["seed"])]
    t0 = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=ROOT, timeout=3600)
    if p.returncode != 0:
        raise RuntimeError(f"variant {v['name']} ({v['precision']}) failed:\n{p.stderr}")
    res = json.loads(p.stdout.strip().splitlines()[-1])
    return {**v, **res, "wall_s": round(time.perf_counter() - t0, 1)}


def summarise(rows: list[dict]) -> dict:
    import numpy as np

    out: dict = {}
    for name in POLICY_NAMES:
        d: dict = {}
        for prec in ("torch", "float64"):
            for key in ("nominal", "mean16"):
                groups = {"all": [r for r in rows if r["precision"] == prec],
                          "perturbed": [r for r in rows if r["precision"] == prec
                                        and r.get("seed") is not None],
                          "unperturbed": [r for r in rows if r["precision"] == prec
                                          and r.get("seed") is None]}
                for g, rs in groups.items():
                    vals = [r["policies"][name][key] for r in rs
                            if r["policies"][name][key] is not None]
                    if not vals:
                        continue
                    lo, hi = float(np.min(vals)), float(np.max(vals))
                    d[f"{prec}_{key}_{g}"] = {
                        "min": lo, "max": hi, "n": len(vals),
                        "distinct": len(set(vals)),
                        "rel_spread": (hi - lo) / float(np.median(vals))}
        out[name] = d
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--precision", choices=["torch", "float64"], default="torch")
    p.add_argument("--threads", type=int, default=None)
    p.add_argument("--seed", type=int, default=None)
    p.add_argument("--rel", type=float, default=REL)
    p.add_argument("--scenarios", choices=["nominal", "all"], default="all")
    p.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "policy_spread.json"))
    p.add_argument("--overwrite", action="store_true")
    a = p.parse_args(argv)
    if a.worker:
        print(json.dumps(worker(a.precision, a.threads, a.seed, a.rel, a.scenarios)))
        return 0
    sys.path.insert(0, str(ROOT))
    from fohflc_gym.provenance import cpu_info, prepare_out, provenance, write_json

    out = Path(a.out)
    prepare_out(out.parent, [out.name], a.overwrite)
    try:
        from numpy._core._multiarray_umath import __cpu_features__ as feats
    except ImportError:  # numpy < 2
        from numpy.core._multiarray_umath import __cpu_features__ as feats
    rows = []
    t0 = time.perf_counter()
    for v in variants(bool(feats.get("X86_V4"))):
        r = run_variant(v, a.scenarios)
        rows.append(r)
        print(f"{r['precision']:8s} {r['name']:34s} " + "  ".join(
            f"{n} {r['policies'][n]['nominal']:.6g}"
            + (f" / {r['policies'][n]['mean16']:.6g}" if r['policies'][n]['mean16'] else "")
            for n in POLICY_NAMES) + f"   ({r['wall_s']} s)", flush=True)
    record = {"what": "nominal COF and 16-scenario mean COF of each shipped policy under "
                      "float32 rounding variants (torch) and the float64 path",
              "relative_obs_noise": REL, "scenarios": a.scenarios, "variants": rows,
              "summary": summarise(rows), "cpu": cpu_info(),
              "wall_time_s": round(time.perf_counter() - t0, 1),
              "provenance": provenance({"control_dt": 0.01, "torque_limit": 20.0,
                                        "reset_seed": 0, "precision": "torch and float64",
                                        "perturbation_seeds": list(SEEDS)})}
    write_json(out, record)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
