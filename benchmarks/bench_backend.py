"""The lane backend against the numba engine: episode rates, the paper-budget tune, a profile.

Run::

    python benchmarks/bench_backend.py [--reps 5] [--budget 5025] [--tune-reps 2]
        [--skip-episodes] [--skip-profile] [--skip-tune]

1. **Episodes.** Batches of 25 and 400 candidates (the kind's Table 4 gains, PID's default
   gains, each perturbed by up to 1 %, seeded) of FOHFLC, IOHFLC and PID on the 4 s nominal
   scenario at ``sim_dt`` = 1e-4 s: continuous timing, and sampled at 1e-3 s under the
   ``industrial`` deployment profile; all cores. ``evaluate_batch(..., backend="numba")``
   and ``backend="c"`` interleaved ``--reps`` times; reported: episodes/s of each (median),
   the median of the per-pair ratios, and whether every number of the two results is the
   same bit for bit.
2. **Tune.** The paper-budget cuckoo tune of ``fohflc tune --controller fohflc --seed 0``
   (nominal, continuous, 20 N m, early stopping) with each backend, ``--tune-reps`` interleaved
   pairs: wall times, and whether ``x``, ``fun`` and the whole history agree bit for bit.
3. **Profile.** Where the lane backend's time goes, by ablation: the FOHFLC continuous batch of
   25 on one thread with the trigonometric calls replaced by a multiply (``PROF_NOTRIG``), the
   fuzzy inferences by a linear stand-in (``PROF_NOFUZZY``), and both; the difference to the
   full build is each part's share. The scalar libm calls (16 per candidate and RK4 step) are
   the floor no vectorisation removes; their cost per call is timed too. The profile times
   are CPU times (one thread), which load from other processes inflates less than wall time.

Results go to ``benchmarks/results/bench_backend.json`` (``--out``; machine, ISA, versions,
commit and load average included) and a table on stdout; ``benchmarks/README.md`` records them.
"""

from __future__ import annotations

import argparse
import ctypes
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numba
import numpy as np

from fohflc_gym import backend as lanes
from fohflc_gym.control import get_kind
from fohflc_gym.deployment import Deployment
from fohflc_gym.evaluate import evaluate_batch
from fohflc_gym.objective import ControllerObjective
from fohflc_gym.provenance import provenance, write_json

RESULTS = Path(__file__).resolve().parent / "results" / "bench_backend.json"
FIELDS = ("iae", "cof", "t_end", "peak_torque", "diverged", "stopped_early", "effort",
          "torque_variation")


def _batch(kind: str, n: int) -> np.ndarray:
    spec = get_kind(kind)
    x = spec.layout.to_vector(spec.paper_params or spec.default_params)
    lo, hi = spec.layout.bounds.T
    u = np.random.default_rng(0).uniform(0.99, 1.01, (n, x.size))
    return np.clip(x * u, lo, hi)


def _same(a, b) -> bool:
    return all(np.array_equal(getattr(a, f), getattr(b, f), equal_nan=True) for f in FIELDS)


def episodes(kinds, batches, reps: int) -> list[dict]:
    rows = []
    for kind in kinds:
        for timing in ("continuous", "sampled"):
            kw: dict = {"timing": timing}
            if timing == "sampled":
                kw["control_dt"] = 1e-3
                kw["deployment"] = Deployment.from_profile("industrial", 1e-3)
            for n in batches:
                X = _batch(kind, n)
                evaluate_batch(kind, X[:2], backend="numba", **kw)  # compiled before timing
                evaluate_batch(kind, X[:2], backend="c", **kw)
                t_n, t_c, cpu_n, cpu_c, same = [], [], [], [], True
                for _ in range(reps):
                    t, c = time.perf_counter(), time.process_time()
                    a = evaluate_batch(kind, X, backend="numba", **kw)
                    t_n.append(time.perf_counter() - t)
                    cpu_n.append(time.process_time() - c)
                    t, c = time.perf_counter(), time.process_time()
                    b = evaluate_batch(kind, X, backend="c", **kw)
                    t_c.append(time.perf_counter() - t)
                    cpu_c.append(time.process_time() - c)
                    same &= _same(a, b) and b.config["backend"] == "c"
                ratios = sorted(x / y for x, y in zip(t_n, t_c, strict=True))
                cpu = float(np.median([x / y for x, y in zip(cpu_n, cpu_c, strict=True)]))
                row = {"kind": kind, "timing": timing, "batch": n,
                       "episodes_per_s_numba": n / float(np.median(t_n)),
                       "episodes_per_s_c": n / float(np.median(t_c)),
                       "ratio_median": float(np.median(ratios)),
                       "ratio_range": [ratios[0], ratios[-1]], "cpu_time_ratio_median": cpu,
                       "bit_identical": bool(same), "times_numba_s": t_n, "times_c_s": t_c,
                       "cpu_numba_s": cpu_n, "cpu_c_s": cpu_c}
                rows.append(row)
                print(f"{kind:7s} {timing:10s} {n:4d}  numba {row['episodes_per_s_numba']:8.1f}"
                      f"  c {row['episodes_per_s_c']:8.1f} ep/s  ratio {row['ratio_median']:.2f}"
                      f" [{ratios[0]:.2f}, {ratios[-1]:.2f}] (CPU {cpu:.2f})  same bits: {same}",
                      flush=True)
    return rows


def tune(budget: int, reps: int) -> dict:
    import tuners

    walls: dict = {"numba": [], "c": []}
    cpus: dict = {"numba": [], "c": []}
    results = {}
    for _ in range(reps):  # interleaved, so that load which comes and goes hits both
        for backend in ("numba", "c"):
            f = ControllerObjective("fohflc", "nominal", backend=backend)
            t, c = time.perf_counter(), time.process_time()
            res = tuners.get("cuckoo")().minimize(f, f.bounds, budget=budget, seed=0,
                                                  scale=f.scale)
            walls[backend].append(time.perf_counter() - t)
            cpus[backend].append(time.process_time() - c)
            results[backend] = res
            print(f"tune ({backend}): {walls[backend][-1]:.1f} s, fun {res.fun!r}", flush=True)
    rn, rc = results["numba"], results["c"]
    same = (np.array_equal(rn.x, rc.x) and rn.fun == rc.fun
            and np.array_equal(rn.history.x, rc.history.x)
            and np.array_equal(rn.history.fun, rc.history.fun)
            and np.array_equal(rn.history.is_bound, rc.history.is_bound))
    ratios = [c / n for c, n in zip(walls["c"], walls["numba"], strict=True)]
    each = ", ".join(f"{r:.3f}" for r in ratios)
    print(f"tune: c / numba wall time {np.median(ratios):.3f} ({each}), same result bit for "
          f"bit: {same}")
    return {"budget": budget, "nfev": int(rc.nfev), "wall_s_numba": walls["numba"],
            "wall_s_c": walls["c"], "wall_ratio_c_over_numba": ratios,
            "wall_ratio_median": float(np.median(ratios)), "cpu_s_numba": cpus["numba"],
            "cpu_s_c": cpus["c"], "fun": float(rc.fun), "bit_identical": bool(same)}


@numba.njit(cache=True)
def _libm_loop(q: np.ndarray) -> float:
    s = 0.0
    for i in range(q.shape[0]):
        s += np.cos(q[i]) + np.sin(q[i] + 0.5)
    return s


def libm_ns_per_call() -> float:
    """What one scalar libm call costs here [ns]: numba's np.cos/np.sin, the calls both
    backends make, on angles of the arm's range (two calls an iteration)."""
    q = np.random.default_rng(0).uniform(-2.0, 2.0, 1_000_000)
    _libm_loop(q[:10])
    best = np.inf
    for _ in range(5):
        t = time.process_time()
        _libm_loop(q)
        best = min(best, time.process_time() - t)
    return best / (2 * q.size) * 1e9


def profile(reps: int) -> dict:
    """Ablation builds of lanes.cpp, one thread, FOHFLC continuous batch of 25."""
    X = _batch("fohflc", 25)
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    cxx = lanes._compiler()
    variants = {"full": "", "no_trig": "-DPROF_NOTRIG", "no_fuzzy": "-DPROF_NOFUZZY",
                "neither": "-DPROF_NOTRIG -DPROF_NOFUZZY"}
    saved = lanes._load()
    out: dict = {"threads": 1, "batch": 25}
    try:
        with tempfile.TemporaryDirectory() as tmp:
            libs = {}
            for name, defs in variants.items():
                so = os.path.join(tmp, f"{name}.so")
                subprocess.run([cxx, *lanes.FLAGS, *defs.split(), "-o", so,
                                str(lanes._SOURCE), "-lm"], check=True)
                lib = ctypes.CDLL(so)
                lib.fohflc_lanes_run.argtypes = [ctypes.POINTER(lanes._Args), ctypes.c_void_p]
                libs[name] = lib
            times: dict = {name: [] for name in ["numba", *variants]}
            for _ in range(reps):
                t = time.process_time()
                evaluate_batch("fohflc", X, backend="numba")
                times["numba"].append(time.process_time() - t)
                for name, lib in libs.items():
                    lanes._lib = lib
                    t = time.process_time()
                    evaluate_batch("fohflc", X, backend="c")
                    times[name].append(time.process_time() - t)
    finally:
        lanes._lib = saved
        numba.set_num_threads(threads)
    med = {k: float(np.median(v)) for k, v in times.items()}
    full = med["full"]
    ns = libm_ns_per_call()
    # 4 stages x (cos theta2, sin theta2, cos theta1 + theta2, cos theta1) per RK4 step
    steps = 25 * int(round(4.0 / 1e-4))
    out["libm_ns_per_call"] = ns
    out["libm_floor_s"] = 16 * steps * ns * 1e-9
    out["ratio_bound_by_libm_floor"] = med["numba"] / out["libm_floor_s"]
    out.update({"median_s": med,
                "share_trig": (full - med["no_trig"]) / full,
                "share_fuzzy": (full - med["no_fuzzy"]) / full,
                "share_rest": med["neither"] / full,
                "ratio_numba_over_full": med["numba"] / full,
                "ratio_numba_over_no_trig": med["numba"] / med["no_trig"]})
    print(f"profile (1 thread, FOHFLC continuous, 25): numba {med['numba']:.3f} s, lanes "
          f"{full:.3f} s ({med['numba'] / full:.2f}x); trig {out['share_trig']:.0%}, fuzzy "
          f"{out['share_fuzzy']:.0%}, rest {out['share_rest']:.0%}; without the trig calls "
          f"{med['numba'] / med['no_trig']:.2f}x; libm {ns:.1f} ns a call, floor "
          f"{out['libm_floor_s']:.3f} s ({out['ratio_bound_by_libm_floor']:.1f}x at most)")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=5, help="interleaved timings per row")
    ap.add_argument("--budget", type=int, default=5025, help="evaluations of the tune")
    ap.add_argument("--kinds", default="fohflc,iohflc,pid")
    ap.add_argument("--batches", default="25,400")
    ap.add_argument("--tune-reps", type=int, default=2, help="interleaved pairs of tunes")
    ap.add_argument("--skip-tune", action="store_true")
    ap.add_argument("--skip-profile", action="store_true")
    ap.add_argument("--skip-episodes", action="store_true")
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args()
    if not lanes.available():
        sys.exit(f"lane backend unavailable: {lanes.status()['error']}")
    load0 = os.getloadavg()
    res: dict = {}
    if not args.skip_episodes:
        res["episodes"] = episodes(args.kinds.split(","),
                                   [int(b) for b in args.batches.split(",")], args.reps)
    if not args.skip_profile:
        res["profile"] = profile(args.reps)
    if not args.skip_tune:
        res["tune"] = tune(args.budget, args.tune_reps)
    res["load_average_before_after"] = [load0, os.getloadavg()]
    res["threads"] = numba.get_num_threads()
    res["lane_backend"] = lanes.status()
    res["provenance"] = provenance({"reps": args.reps, "budget": args.budget})
    write_json(args.out, res)
    print(f"written {args.out}")


if __name__ == "__main__":
    main()
