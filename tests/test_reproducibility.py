"""The engine's numbers are bit-identical whichever SIMD/BLAS code paths the CPU offers.

A fresh AVX2 machine used to tune other gains than the committed AVX-512 run: numpy's
AVX-512 ``power`` differed from the AVX2 one in the last bit of the Oustaloup corners, and the
tuner's comparisons amplified that into another optimum (docs/reproducibility.md). These tests
run the same probe in two subprocesses — one on the machine's own code paths, one forced onto
AVX2 numpy kernels and OpenBLAS's Haswell kernels — and require identical bits. On an AVX2
machine the forcing is a no-op for numpy and the test still checks the BLAS path.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
from _helpers import numpy_cpu_features

PROBE = r"""
import hashlib, json
import numpy as np
import gymnasium as gym
import fohflc_gym
from fohflc_gym.control import get_kind
from fohflc_gym.control.options import DEFAULT_OPTIONS
from fohflc_gym.evaluate import evaluate_batch
from fohflc_gym.scenarios import get_scenario

def h(a):
    return hashlib.sha256(np.ascontiguousarray(a, dtype=np.float64).tobytes()).hexdigest()

rng = np.random.default_rng(7)
out = {}
sc = get_scenario("dist-both").replace(duration=0.3)
for kind in ("fohflc", "iohflc", "pid"):
    spec = get_kind(kind)
    lay = spec.layout
    lo, hi = lay.bounds[:, 0], lay.bounds[:, 1]
    u = rng.random((3, len(lo)))
    X = lo + (hi - lo) * (u * u * u)  # not u ** 3: numpy's array pow is ISA-dependent
    for timing, cdt in (("continuous", None), ("sampled", 1e-3)):
        pk = spec.pack(lay.to_params(X[0]), DEFAULT_OPTIONS, cdt or 1e-4, 20.0,
                  sampled=timing == "sampled")
        arrays = [c for c in pk.ctrl if isinstance(c, np.ndarray)]
        r = evaluate_batch(kind, X, sc, timing=timing, control_dt=cdt, torque_limit=20.0)
        out[f"{kind}/{timing}"] = {"pack": [h(a) for a in arrays],
                                   "cof": [float(v).hex() for v in r.cof],
                                   "iae": h(r.iae)}
env = gym.make("fohflc_gym/TwoLinkArm-v0", scenario="dist-both", control_dt=1e-3)
obs, _ = env.reset(seed=3)
env.action_space.seed(3)
acc = [obs]
for _ in range(200):
    obs, rew, term, trunc, _ = env.step(env.action_space.sample())
    acc.append(np.append(obs, rew))
out["env"] = h(np.concatenate(acc))
print(json.dumps(out, sort_keys=True))
"""


def _run(extra_env: dict[str, str]) -> dict:
    env = {k: v for k, v in os.environ.items()
           if k not in ("NPY_DISABLE_CPU_FEATURES", "OPENBLAS_CORETYPE")}
    env.update(extra_env)
    p = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True,
                       env=env, timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    return json.loads(p.stdout.strip().splitlines()[-1])


@pytest.mark.slow
def test_engine_bit_identical_across_simd_and_blas_code_paths():
    native = _run({})
    forced = {"OPENBLAS_CORETYPE": "Haswell"}
    feats = numpy_cpu_features()
    if feats.get("AVX512F") and feats.get("AVX512_SKX"):
        # numpy 2.x names its AVX-512 (Skylake-X) dispatch level X86_V4.
        forced["NPY_DISABLE_CPU_FEATURES"] = "X86_V4"
    other = _run(forced)
    assert other == native


def test_oustaloup_corners_are_scalar_libm_values():
    """Eqs. 8-10 evaluated by scalar libm ``pow``, bit for bit (the portable reference)."""
    import math

    from fohflc_gym import fractional

    n, c, wb, wh = 5, 0.37, 1e-3, 1e3
    zeros, poles, gain = fractional.oustaloup(c, wb, wh, n)
    for i, k in enumerate(range(-n, n + 1)):
        assert -zeros[i] == wb * math.pow(wh / wb, (k + n + 0.5 - c / 2) / (2 * n + 1))
        assert -poles[i] == wb * math.pow(wh / wb, (k + n + 0.5 + c / 2) / (2 * n + 1))
    assert gain == math.pow(wh, c)
