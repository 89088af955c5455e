"""Tuner benchmarks: the paper's cuckoo search on the real objective, and cuckoo search libraries.

Run::

    python benchmarks/bench_tuners.py paper [--controllers fohflc,iohflc,pid]
    python benchmarks/bench_tuners.py libraries [--seeds 5]

``paper`` runs the paper's full cuckoo search (25 nests x 100 iterations = 5,025 evaluations)
for each controller on the default ``nominal`` scenario and timing, checkpointed under
``runs/bench_tuners/`` so a killed run resumes (its wall time then adds up the sessions; replay
is not counted). ``libraries`` compares our ``cuckoo`` with niapy's ``CuckooSearch`` and
mealpy's ``OriginalCSA`` (where they import) at the same budget on 18-D Sphere and Rastrigin:
median best value over seeds and the time per evaluation spent in the tuner itself (wall time
minus time in the objective). Results merge into ``benchmarks/results/bench_tuners.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

import tuners
from tuners.cuckoo import CuckooSearch
from tuners.testfunctions import rastrigin, sphere

RESULTS = Path(__file__).resolve().parent / "results" / "bench_tuners.json"
CKPT = Path(__file__).resolve().parents[1] / "runs" / "bench_tuners"
DIM = 18
N_NESTS, N_ITER = 25, 100
BUDGET = CuckooSearch.budget_for(N_ITER, N_NESTS)  # 5025
BOUNDS = 5.12  # the usual box of Sphere and Rastrigin, [-5.12, 5.12]^d


def _git() -> dict:
    """Commit of the checkout and whether the model's sources differ from it (read-only git)."""
    import subprocess

    root = Path(__file__).resolve().parents[1]
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True,
                              text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "fohflc_gym", "tuners"],
                               cwd=root, capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return {"commit": None}
    return {"commit": head, "uncommitted_changes": sorted(
        line[3:] for line in dirty.splitlines() if line.strip())}


def machine() -> dict:
    import numba

    from fohflc_gym.provenance import provenance

    load = os.getloadavg() if hasattr(os, "getloadavg") else None
    return {**provenance(), "numba_threads": numba.get_num_threads(),
            "load_average_at_start": load}


def merge(section: str, data: dict) -> None:
    out = json.loads(RESULTS.read_text()) if RESULTS.exists() else {}
    out[section] = data
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(out, indent=2) + "\n")


def paper(controllers: list[str], seed: int) -> None:
    from tqdm.auto import tqdm

    from fohflc_gym.control.hybrid import FOHFLC_TABLE4, IOHFLC_TABLE4
    from fohflc_gym.objective import ControllerObjective

    table4 = {"fohflc": FOHFLC_TABLE4, "iohflc": IOHFLC_TABLE4}
    out = json.loads(RESULTS.read_text()).get("paper_cuckoo", {}) if RESULTS.exists() else {}
    for kind in controllers:
        # The paper's world (no actuator saturation): the numbers are compared with Table 4.
        f = ControllerObjective(kind, "nominal", torque_limit=np.inf)
        f(f.bounds[:, :1].T)  # compile (or load the numba cache) before the clock starts
        bar = tqdm(total=BUDGET, unit="eval", desc=f"cuckoo 25x100 {kind}")

        def cb(p, bar=bar) -> None:
            bar.update(p.n_evals - bar.n)
            bar.set_postfix_str(f"best COF {p.best_fun:.5g}")

        ckpt = CKPT / f"paper-{kind}"
        resumed = (ckpt / "checkpoint.json").exists()
        # The machine may be shared: CPU time of this process (all threads) is recorded beside
        # the wall time, as the figure that contention does not inflate.
        cpu0, wall0, load0 = time.process_time(), time.perf_counter(), os.getloadavg()
        res = CuckooSearch(n_nests=N_NESTS, n_iterations=N_ITER).minimize(
            f, f.bounds, seed=seed, scale=f.scale, callback=cb, checkpoint=ckpt, resume=True)
        cpu, wall = time.process_time() - cpu0, time.perf_counter() - wall0
        bar.close()
        best = f.evaluate(res.x)
        h = res.history
        out[kind] = {
            "tuner": "cuckoo", "settings": res.settings, "seed": seed, "scenario": "nominal",
            "timing": "continuous", "sim_dt": f.scenario.sim_dt, "torque_limit": "inf",
            "gravity": f.scenario.plant.gravity, "budget": res.budget,
            "nfev": res.nfev, "wall_time_s": round(res.wall_time, 2),
            "eval_time_s": round(res.eval_time, 2),
            "evaluations_per_s": round(res.nfev / res.wall_time, 1),
            "best_cof": res.fun, "best_iae": [float(v) for v in best.iae],
            "best_params": f.params(res.x),
            "best_cof_after": {str(n): float(h.best_so_far()[n - 1])
                               for n in (25, 525, 1025, 2525, BUDGET)},
            "diverged_fraction": float(np.mean(h.fun >= 1e4)),
            "paper_table4_cof": (float(f([f.layout.to_vector(table4[kind])])[0])
                                 if kind in table4 else None),
            "objective": f.describe()["options"],
            "resumed_from_checkpoint": resumed,
            "this_session": {"wall_time_s": round(wall, 2), "cpu_time_s": round(cpu, 2),
                             "load_average_at_start": list(load0),
                             "load_average_at_end": list(os.getloadavg())},
            "machine": machine(),
        }
        print(json.dumps(out[kind], indent=1))
        merge("paper_cuckoo", out)


class _Timed:
    """A row-wise objective that adds up the time spent inside it."""

    def __init__(self, f) -> None:
        self.f, self.time, self.calls = f, 0.0, 0

    def __call__(self, x):
        t = time.perf_counter()
        v = float(self.f(np.asarray(x, dtype=np.float64)[None, :])[0])
        self.time += time.perf_counter() - t
        self.calls += 1
        return v


def ours(f, seed: int, checkpoint: Path | None = None) -> tuple[float, float, int]:
    b = np.tile([-BOUNDS, BOUNDS], (DIM, 1))
    t = time.perf_counter()
    res = tuners.get("cuckoo")(n_nests=N_NESTS).minimize(f, b, budget=BUDGET, seed=seed,
                                                          checkpoint=checkpoint)
    wall = time.perf_counter() - t
    return res.fun, wall - res.eval_time, res.nfev


def niapy_cs(f, seed: int) -> tuple[float, float, int]:
    from niapy.algorithms.basic import CuckooSearch as NiaCS
    from niapy.problems import Problem
    from niapy.task import Task

    g = _Timed(f)

    class P(Problem):
        def __init__(self) -> None:
            super().__init__(DIM, -BOUNDS, BOUNDS)

        def _evaluate(self, x):
            return g(x)

    task = Task(problem=P(), max_evals=BUDGET)
    algo = NiaCS(population_size=N_NESTS, pa=0.25, seed=seed)
    t = time.perf_counter()
    _, fit = algo.run(task)
    wall = time.perf_counter() - t
    return float(fit), wall - g.time, g.calls


def mealpy_cs(f, seed: int) -> tuple[float, float, int]:
    from mealpy import CSA, FloatVar

    g = _Timed(f)
    problem = {"obj_func": g, "bounds": FloatVar(lb=[-BOUNDS] * DIM, ub=[BOUNDS] * DIM),
               "minmax": "min", "log_to": None}
    model = CSA.OriginalCSA(epoch=10 * N_ITER, pop_size=N_NESTS, p_a=0.25)
    t = time.perf_counter()
    best = model.solve(problem, termination={"max_fe": BUDGET}, seed=seed)
    wall = time.perf_counter() - t
    return float(best.target.fitness), wall - g.time, g.calls


def libraries(n_seeds: int) -> None:
    import tempfile

    impls = {"fohflc-gym cuckoo": ours, "niapy CuckooSearch": niapy_cs,
             "mealpy OriginalCSA": mealpy_cs}
    versions = {"fohflc-gym cuckoo": None}
    for key, mod in (("niapy CuckooSearch", "niapy"), ("mealpy OriginalCSA", "mealpy")):
        try:
            versions[key] = __import__(mod).__version__
        except Exception as exc:  # noqa: BLE001 - "where they install"
            print(f"{key}: not available ({exc})")
            impls.pop(key)
    rows: dict = {}
    for fname, f in (("sphere", sphere), ("rastrigin", rastrigin)):
        for name, run in impls.items():
            vals, overhead, nfev = [], [], []
            for s in range(n_seeds):
                v, o, n = run(f, s)
                vals.append(v)
                overhead.append(o / n)
                nfev.append(n)
            rows.setdefault(fname, {})[name] = {
                "median_best": float(np.median(vals)), "best_values": vals,
                "evaluations": sorted(set(nfev)),
                "tuner_time_per_eval_us": round(float(np.median(overhead)) * 1e6, 2),
                "version": versions.get(name)}
            print(fname, name, rows[fname][name])
        with tempfile.TemporaryDirectory() as d:
            over = []
            for s in range(n_seeds):
                _, o, n = ours(f, s, checkpoint=Path(d) / f"s{s}")
                over.append(o / n)
        rows[fname]["fohflc-gym cuckoo"]["tuner_time_per_eval_us_with_checkpoint_per_batch"] = \
            round(float(np.median(over)) * 1e6, 2)
    merge("libraries", {"dim": DIM, "bounds": [-BOUNDS, BOUNDS], "budget": BUDGET,
                        "n_nests": N_NESTS, "pa": 0.25, "seeds": list(range(n_seeds)),
                        "results": rows, "machine": machine(),
                        "note": "median over seeds of the best value; tuner time = wall time "
                                "minus time inside the objective, per evaluation"})


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("part", choices=("paper", "libraries", "all"))
    ap.add_argument("--controllers", default="fohflc,iohflc,pid")
    ap.add_argument("--seed", type=int, default=0, help="seed of the paper runs")
    ap.add_argument("--seeds", type=int, default=5, help="seeds of the library comparison")
    args = ap.parse_args()
    if args.part in ("libraries", "all"):
        libraries(args.seeds)
    if args.part in ("paper", "all"):
        paper([c for c in args.controllers.split(",") if c], args.seed)


if __name__ == "__main__":
    main()
