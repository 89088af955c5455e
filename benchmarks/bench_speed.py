"""Tuning speed: early stopping per tuner and the batched engine against the plain loop, one run.

Run::

    python benchmarks/bench_speed.py [--reps 5] [--budget 5025] [--tuners cuckoo,random]

1. **Engine.** Batched continuous FOHFLC episodes (25 candidates, Table 4 gains, the 4 s nominal
   scenario, ``sim_dt`` = 1e-4 s, unlimited torque, all cores) through ``evaluate_batch``
   against the independent plain numba loop of ``plain_loop.py`` on the same candidates,
   interleaved ``--reps`` times; the ratio of each interleaved pair is reported (median and
   range), so load that comes and goes hits both sides.
2. **Early stopping.** For each tuner, the FOHFLC tune of ``fohflc tune`` (nominal scenario,
   continuous timing, 20 N m limit, seed 0) at ``--budget`` evaluations, once with early
   stopping and once without, in-process. Reported: wall times, the RK4 steps actually
   simulated (``ControllerObjective.step_counts``, from every run's ``t_end``), the fraction of
   steps early stopping saved, the fraction of evaluations that are bounds, and whether ``x``,
   ``fun`` and the whole history of true values agree bit for bit. A tuner may carry settings,
   ``NAME:KEY=VALUE[:KEY=VALUE]`` (e.g. ``de:popsize=5``).

Results go to ``benchmarks/results/bench_speed.json`` (``--out`` for another file; with machine,
versions, commit, load) and a table on stdout; ``benchmarks/README.md`` records them.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numba
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import plain_loop  # noqa: E402

from fohflc_gym.control import KINDS  # noqa: E402
from fohflc_gym.control.hybrid import FOHFLC_TABLE4  # noqa: E402
from fohflc_gym.evaluate import evaluate_batch  # noqa: E402
from fohflc_gym.objective import ControllerObjective  # noqa: E402
from fohflc_gym.provenance import provenance, write_json  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results" / "bench_speed.json"
N_BATCH = 25
SIM_DT = 1e-4


def engine(reps: int) -> dict:
    x = KINDS["fohflc"].layout.to_vector(FOHFLC_TABLE4)
    X = np.tile(x, (N_BATCH, 1))
    n_steps = int(round(plain_loop.DURATION / SIM_DT))
    args = plain_loop.stack([plain_loop.build(FOHFLC_TABLE4)] * N_BATCH)
    out = np.zeros((N_BATCH, 4))

    def plain() -> None:
        plain_loop.run_many(*args, n_steps, SIM_DT, 0.0, plain_loop.RULES7, plain_loop.RULES3,
                            out)

    def ours():
        return evaluate_batch("fohflc", X, torque_limit=np.inf)

    plain()
    r = ours()  # compiled (or loaded from numba's cache) before timing
    rel = float(np.max(np.abs(out[:, :2] - r.iae) / r.iae))
    t_plain, t_ours = [], []
    for _ in range(reps):
        t = time.perf_counter()
        plain()
        t_plain.append(time.perf_counter() - t)
        t = time.perf_counter()
        ours()
        t_ours.append(time.perf_counter() - t)
    ratios = sorted(p / o for p, o in zip(t_plain, t_ours, strict=True))
    return {"candidates": N_BATCH, "threads": numba.get_num_threads(),
            "episodes_per_s_ours": N_BATCH / float(np.median(t_ours)),
            "episodes_per_s_plain": N_BATCH / float(np.median(t_plain)),
            "ratio_ours_over_plain_median": float(np.median(ratios)),
            "ratio_range": [ratios[0], ratios[-1]], "times_ours_s": t_ours,
            "times_plain_s": t_plain, "iae_max_rel_diff_vs_plain": rel}


def tune_once(tuner_name: str, budget: int, early_stop: bool, seed: int = 0) -> dict:
    import ast

    import tuners

    f = ControllerObjective("fohflc", "nominal")  # continuous, 20 N m: `fohflc tune`'s default
    name, *kv = tuner_name.split(":")
    tuner = tuners.get(name)(**{k: ast.literal_eval(v) for k, v in
                                (item.split("=", 1) for item in kv)})
    t = time.perf_counter()
    res = tuner.minimize(f, f.bounds, budget=budget, seed=seed, scale=f.scale,
                         early_stop=early_stop)
    wall = time.perf_counter() - t
    steps = f.step_counts()  # in-process, so every run was counted here
    return {"wall_s": wall, "steps": steps["simulated"], "full_steps": steps["full"], "x": res.x,
            "fun": float(res.fun), "true": res.history.fun.copy(), "points": res.history.x.copy(),
            "is_bound": res.history.is_bound.copy(), "nfev": res.nfev}


def early_stopping(tuner_names: list[str], budget: int) -> dict:
    from tqdm.auto import tqdm

    out = {}
    bar = tqdm(total=2 * len(tuner_names), desc="tunes", unit="tune")
    for name in tuner_names:
        runs = {}
        for es in (True, False):
            runs[es] = tune_once(name, budget, es)
            bar.update()
        on, off = runs[True], runs[False]
        # With early stopping, a bound's recorded value is a lower bound, not the true COF;
        # the decisions and every value that is not a bound must agree.
        exact = ~on["is_bound"]
        out[name] = {
            "budget": budget, "nfev": on["nfev"],
            "wall_s_early_stop": on["wall_s"], "wall_s_no_early_stop": off["wall_s"],
            "speedup": off["wall_s"] / on["wall_s"],
            "rk4_steps_early_stop": on["steps"], "rk4_steps_no_early_stop": off["steps"],
            "rk4_steps_saved_fraction": 1.0 - on["steps"] / off["steps"],
            "bound_fraction": float(on["is_bound"].mean()),
            "identical_x_and_fun": bool(np.array_equal(on["x"], off["x"])
                                        and on["fun"] == off["fun"]),
            "identical_evaluated_points": bool(np.array_equal(on["points"], off["points"])),
            "identical_non_bound_values": bool(np.array_equal(on["true"][exact],
                                                              off["true"][exact])),
            "bounds_below_true": bool(np.all(on["true"][~exact] <= off["true"][~exact])),
            "fun": on["fun"]}
    bar.close()
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=5, help="interleaved engine timings")
    ap.add_argument("--budget", type=int, default=5025, help="evaluations per tune")
    ap.add_argument("--tuners", default="cuckoo,random", help="comma-separated tuners")
    ap.add_argument("--skip-tunes", action="store_true", help="engine timing only")
    ap.add_argument("--out", type=Path, default=RESULTS, help="results JSON")
    args = ap.parse_args()
    if args.reps < 1 or args.budget < 1:
        ap.error("--reps and --budget must be >= 1")
    load0 = os.getloadavg()
    result = {"provenance": provenance(), "load_average_at_start": load0,
              "engine": engine(args.reps)}
    if not args.skip_tunes:
        result["early_stopping"] = early_stopping(args.tuners.split(","), args.budget)
    result["load_average_at_end"] = os.getloadavg()
    write_json(args.out, result)
    e = result["engine"]
    print(f"engine: ours {e['episodes_per_s_ours']:.1f} episodes/s, plain loop "
          f"{e['episodes_per_s_plain']:.1f}; ours/plain {e['ratio_ours_over_plain_median']:.3f} "
          f"(range {e['ratio_range'][0]:.3f}-{e['ratio_range'][1]:.3f}) over {args.reps} "
          f"interleaved pairs, {e['threads']} threads")
    for name, r in result.get("early_stopping", {}).items():
        print(f"{name}: {r['wall_s_no_early_stop']:.1f} s -> {r['wall_s_early_stop']:.1f} s "
              f"with early stopping ({r['speedup']:.2f}x); RK4 steps saved "
              f"{100 * r['rk4_steps_saved_fraction']:.1f} %; bounds "
              f"{100 * r['bound_fraction']:.1f} % of evaluations; identical x, fun: "
              f"{r['identical_x_and_fun']}; best COF {r['fun']:.6g}")
    print(f"load average {load0[0]:.2f} at start, {result['load_average_at_end'][0]:.2f} at end; "
          f"wrote {args.out.name}")


if __name__ == "__main__":
    main()
