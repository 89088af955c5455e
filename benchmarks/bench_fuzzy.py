"""Benchmark: exact compiled Mamdani inference vs scikit-fuzzy, measured in the same run.

Run from the repository root::

    python benchmarks/bench_fuzzy.py [--seconds 1.0] [--seed 0]

Prints inferences per second of ``MamdaniFLC(FOFLC_RULES)`` (7 sets, 49 rules, exact centroid)
and of scikit-fuzzy's ``ControlSystemSimulation.compute()`` for the same controller (2401-point
universe, default simulation settings) on the same random inputs: single scalar calls, and
batches of 1, 25 and 1024 (skfuzzy through its array inputs, one ``compute()`` per batch). Then
times the raw ``numba.njit`` kernel called from inside an ``njit`` loop (ns per call), as a
closed-loop simulator would call it. Nothing is asserted; the numbers are for the record.
"""

from __future__ import annotations

import argparse
import platform
import time
import warnings
from collections.abc import Callable

import numba
import numpy as np

from fohflc_gym.fuzzy import FOFLC_RULES, MamdaniFLC, mamdani_centroid, mamdani_centroid_batch


def _rate(fn: Callable[[int], int], seconds: float) -> float:
    """Inferences per second: call ``fn(k)`` (k = call index, returns #inferences) repeatedly
    until ``seconds`` have passed (at least once)."""
    count = 0
    k = 0
    t0 = time.perf_counter()
    while True:
        count += fn(k)
        k += 1
        dt = time.perf_counter() - t0
        if dt >= seconds:
            return count / dt


@numba.njit(cache=True)
def _kernel_loop(x1, x2, rules, n_sets, reps):
    acc = 0.0  # accumulated so the calls cannot be optimised away
    for _ in range(reps):
        for k in range(x1.shape[0]):
            acc += mamdani_centroid(x1[k], x2[k], rules, n_sets)
    return acc


@numba.njit(cache=True)
def _empty_loop(x1, x2, reps):
    acc = 0.0
    for _ in range(reps):
        for k in range(x1.shape[0]):
            acc += x1[k] * x2[k]
    return acc


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=1.0,
                        help="minimum wall time per measurement (default 1.0)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    warnings.filterwarnings("ignore", category=DeprecationWarning)  # skfuzzy vs numpy 2.4
    rng = np.random.default_rng(args.seed)
    pool = 1 << 16
    x1 = rng.uniform(-1.2, 1.2, pool)  # a little beyond [-1, 1] so saturation is exercised
    x2 = rng.uniform(-1.2, 1.2, pool)

    flc = MamdaniFLC(FOFLC_RULES)
    skf = MamdaniFLC(FOFLC_RULES, backend="skfuzzy", n_points=2401)
    flc(x1[:4], x2[:4])  # compile (or load from cache) outside the timings
    flc(0.1, 0.2)

    sim = skf.skfuzzy_simulation()  # default settings: cache=True, clip_to_bounds=True

    def sk_single(k: int) -> int:
        sim.input["x1"] = float(x1[k % pool])
        sim.input["x2"] = float(x2[k % pool])
        sim.compute()
        _ = sim.output["y"]
        return 1

    def ex_single(k: int) -> int:
        flc(float(x1[k % pool]), float(x2[k % pool]))
        return 1

    rows = []
    sk_single(0)
    rows.append(("single scalar call", "-", _rate(ex_single, args.seconds),
                 _rate(sk_single, args.seconds)))

    max_gap = 0.0
    for batch in (1, 25, 1024):
        starts = np.arange(pool // batch) * batch
        sim_b = skf.skfuzzy_simulation()  # one per batch size: skfuzzy wants a fixed shape

        def sk_batch(k: int, batch=batch, starts=starts, sim_b=sim_b) -> int:
            s = starts[k % starts.size]
            sim_b.input["x1"] = x1[s:s + batch]
            sim_b.input["x2"] = x2[s:s + batch]
            sim_b.compute()
            _ = sim_b.output["y"]
            return batch

        def ex_batch(k: int, batch=batch, starts=starts) -> int:
            s = starts[k % starts.size]
            flc(x1[s:s + batch], x2[s:s + batch])
            return batch

        sk_batch(0)
        rows.append((f"batch of {batch}", str(batch), _rate(ex_batch, args.seconds),
                     _rate(sk_batch, args.seconds)))
        # Agreement on the same inputs (off the universe grid, so ~1e-6 is expected).
        sim_b.input["x1"] = x1[:batch]
        sim_b.input["x2"] = x2[:batch]
        sim_b.compute()
        y_sk = np.asarray(sim_b.output["y"])
        max_gap = max(max_gap, float(np.abs(flc(x1[:batch], x2[:batch]) - y_sk).max()))

    print(f"fuzzy inference benchmark — FOFLC 7x7 rules; numpy {np.__version__}, "
          f"numba {numba.__version__}, python {platform.python_version()}, "
          f"{platform.machine()}")
    print(f"exact - skfuzzy max |difference| on the benchmark inputs: {max_gap:.3g}")
    print()
    header = f"{'mode':<20} {'exact [inf/s]':>15} {'skfuzzy [inf/s]':>16} {'ratio':>10}"
    print(header)
    print("-" * len(header))
    for mode, _batch, ex, sk in rows:
        print(f"{mode:<20} {ex:>15,.0f} {sk:>16,.1f} {ex / sk:>9,.0f}x")
    print()

    rules, n_sets = flc.kernel_args
    reps = 20
    _kernel_loop(x1[:8], x2[:8], rules, n_sets, 1)
    _empty_loop(x1[:8], x2[:8], 1)
    best = np.inf
    for _ in range(5):
        t0 = time.perf_counter()
        _kernel_loop(x1, x2, rules, n_sets, reps)
        best = min(best, (time.perf_counter() - t0) / (reps * pool))
    base = np.inf
    for _ in range(5):
        t0 = time.perf_counter()
        _empty_loop(x1, x2, reps)
        base = min(base, (time.perf_counter() - t0) / (reps * pool))
    out = np.empty(pool)
    mamdani_centroid_batch(x1, x2, rules, n_sets, out)
    bt = np.inf
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(reps):
            mamdani_centroid_batch(x1, x2, rules, n_sets, out)
        bt = min(bt, (time.perf_counter() - t0) / (reps * pool))
    print(f"njit kernel mamdani_centroid from an njit loop: {best * 1e9:6.1f} ns/call "
          f"(loop alone {base * 1e9:.1f} ns; best of 5 x {reps * pool:,} calls, random inputs)")
    print(f"njit batch  mamdani_centroid_batch (N={pool}):  {bt * 1e9:6.1f} ns/element")
    print(f"skfuzzy single compute(): {1e3 / rows[0][3]:.2f} ms/call;"
          f" exact single call from Python: {1e9 / rows[0][2]:.0f} ns/call")


if __name__ == "__main__":
    main()
