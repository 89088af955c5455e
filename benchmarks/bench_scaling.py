"""Dask on a LocalCluster: overhead per tuner batch and the episode rate per worker.

Run::

    python benchmarks/bench_scaling.py [--reps 30] [--workers 1,2]

For each worker count N (the ``dask-local:N`` executor of ``fohflc tune``: a
``distributed.LocalCluster`` of single-threaded worker processes, one numba thread each):

- **overhead per batch**: the round trip of one batch of 25 x 18 points through
  :class:`tuners.executors.BatchRunner` (split into N chunks, submitted, gathered) with a
  trivial objective (the 18-D sphere), minus the same call in-process; median of ``--reps``;
- **episode rate**: batches of 25 FOHFLC candidates (Table 4 gains, 4 s nominal scenario,
  continuous timing) through the same runner, episodes/s from the median of 4 batches, against
  the in-process evaluator with numba limited to N threads in the same run.

``docs/scaling.md`` turns these into the throughput a cluster would reach. Results go to
``benchmarks/results/bench_scaling.json``.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numba
import numpy as np

from fohflc_gym.control import KINDS
from fohflc_gym.control.hybrid import FOHFLC_TABLE4
from fohflc_gym.objective import ControllerObjective
from fohflc_gym.provenance import provenance, write_json
from tuners.executors import BatchRunner, make_executor
from tuners.testfunctions import sphere

RESULTS = Path(__file__).resolve().parent / "results" / "bench_scaling.json"
N_BATCH = 25


def _median_time(fn, reps: int) -> float:
    times = []
    for _ in range(reps):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return float(np.median(times))


def measure(n_workers: int, reps: int) -> dict:
    rng = np.random.default_rng(0)
    X_cheap = rng.uniform(-5.0, 5.0, (N_BATCH, 18))
    X_arm = np.tile(KINDS["fohflc"].layout.to_vector(FOHFLC_TABLE4), (N_BATCH, 1))
    f_arm = ControllerObjective("fohflc", "nominal", torque_limit=np.inf)

    old_threads = numba.get_num_threads()
    numba.set_num_threads(min(n_workers, numba.config.NUMBA_NUM_THREADS))
    try:
        local = BatchRunner(None)
        local.map_chunks(f_arm, X_arm[:2])  # compiled before timing
        t_local_cheap = _median_time(lambda: local.map_chunks(sphere, X_cheap), reps)
        t_local_arm = _median_time(lambda: local.map_chunks(f_arm, X_arm), 4)
    finally:
        numba.set_num_threads(old_threads)

    client, close = make_executor(f"dask-local:{n_workers}")  # what `--executor` builds
    try:
        runner = BatchRunner(client)
        runner.map_chunks(f_arm, X_arm[:n_workers])  # each worker compiles (or loads the cache)
        runner.map_chunks(sphere, X_cheap)
        t_dask_cheap = _median_time(lambda: runner.map_chunks(sphere, X_cheap), reps)
        t_dask_arm = _median_time(lambda: runner.map_chunks(f_arm, X_arm), 4)
        worker_threads = client.run(numba.get_num_threads)
    finally:
        close()
    return {"workers": n_workers,
            "overhead_per_batch_s": t_dask_cheap - t_local_cheap,
            "batch_round_trip_trivial_s": t_dask_cheap,
            "in_process_trivial_s": t_local_cheap,
            "episodes_per_s_dask": N_BATCH / t_dask_arm,
            "episodes_per_s_in_process_same_threads": N_BATCH / t_local_arm,
            "batch_s_dask": t_dask_arm, "batch_s_in_process": t_local_arm,
            "numba_threads_per_worker": sorted(set(worker_threads.values()))}


def main() -> None:
    from tqdm.auto import tqdm

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=30, help="timed round trips per worker count")
    ap.add_argument("--workers", default="1,2", help="comma-separated worker counts")
    args = ap.parse_args()
    try:
        counts = [int(w) for w in args.workers.split(",")]
    except ValueError:
        ap.error(f"--workers must be comma-separated integers, got {args.workers!r}")
    if args.reps < 1 or any(n < 1 for n in counts):
        ap.error("--reps and every worker count must be >= 1")
    load0 = os.getloadavg()
    rows = [measure(n, args.reps) for n in tqdm(counts, desc="worker counts")]
    write_json(RESULTS, {"provenance": provenance(), "load_average_at_start": load0,
                         "load_average_at_end": os.getloadavg(), "batch": N_BATCH,
                         "rows": rows})
    print("| workers | overhead per batch [ms] | episodes/s, Dask | episodes/s, in-process "
          "(same threads) |")
    print("|---:|---:|---:|---:|")
    for r in rows:
        local = r["episodes_per_s_in_process_same_threads"]
        print(f"| {r['workers']} | {1e3 * r['overhead_per_batch_s']:.2f} | "
              f"{r['episodes_per_s_dask']:.1f} | {local:.1f} |")
    print(f"load average {load0[0]:.2f} at start; wrote benchmarks/results/{RESULTS.name}")


if __name__ == "__main__":
    main()
