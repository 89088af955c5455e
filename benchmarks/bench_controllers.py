"""Controllers benchmark (issue 3): every speed ratio in one run, plus the step-growth study.

Run from the repository root::

    python benchmarks/bench_controllers.py [--reps 5] [--fuzzy-seconds 0.5] [--quick]

1. Fuzzy inference: ``MamdaniFLC`` against scikit-fuzzy's ``ControlSystemSimulation.compute()``
   on the same inputs (single calls, batches of 1, 25, 1024), and the raw njit kernel from an
   njit loop; best of ``--reps`` (at most 3) rounds.
2. Closed loop: FOHFLC (Table 4) episodes per second on the 4 s nominal scenario at
   ``sim_dt = 1e-4`` (40,000 RK4 steps), ``continuous`` and ``sampled`` timing, one episode and
   25 candidates (copies of Table 4, so every episode does the same work) on all cores and on one
   thread; end to end through ``evaluate_batch`` and kernel only (``run_packed`` on pre-packed
   controllers). Against the plain numba loop of ``plain_loop.py`` (continuous timing), whose IAE
   is checked against ours first. All cases are timed interleaved, round after round; a round
   counts as clean when other processes used < 10 % of the machine's CPUs during it (from
   /proc/stat minus our own CPU time), and rounds go on until ``--reps`` are clean or
   ``--max-rounds`` have run. Best and median over the clean rounds (all rounds, flagged, if
   none was clean) are kept; ratios use the best. CPU time per RK4 step is reported too.
3. Step growth: the study of :mod:`fohflc.studies.step_growth` (also ``fohflc study
   step-growth``), run here so its numbers land in the same record: IAE per link of FOHFLC,
   IOHFLC (Table 4) and the default PID against ``sim_dt = 2.5e-5``, the largest step keeping
   every IAE within 1 %, where runs diverge, and the RK4 stability limit predicted from the
   closed-loop Jacobian along the nominal trajectory.

Prints markdown tables and writes ``benchmarks/results/bench_controllers.json``. Nothing is
asserted; the numbers are for the record, with the machine load they were measured under.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
import warnings
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numba
import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import plain_loop  # noqa: E402

from fohflc.studies.step_growth import (  # noqa: E402
    StepGrowthConfig,
    print_steps,
    step_study,
    to_json,
)
from fohflc_gym.control import KINDS  # noqa: E402
from fohflc_gym.control.hybrid import FOHFLC_KIND, FOHFLC_TABLE4, IOHFLC_TABLE4  # noqa: E402
from fohflc_gym.control.options import DEFAULT_OPTIONS  # noqa: E402
from fohflc_gym.evaluate import evaluate_batch, run_packed  # noqa: E402
from fohflc_gym.fuzzy import FOFLC_RULES, MamdaniFLC, mamdani_centroid  # noqa: E402
from fohflc_gym.plant import PlantParams  # noqa: E402
from fohflc_gym.scenarios import get_scenario  # noqa: E402

SIM_DT = 1e-4
N_BATCH = 25
CUCKOO_EPISODES = 5000


# ---------------------------------------------------------------------------------------------
# Machine state


def _cpu_times() -> tuple[int, int]:
    with open("/proc/stat") as f:
        v = [int(x) for x in f.readline().split()[1:]]
    return v[3] + v[4], sum(v)  # idle + iowait, total


def _others_probe():
    """Start a probe; calling the result returns the share of all CPUs that *other* processes
    used since (machine busy time minus this process's CPU time), or None if unknown."""
    try:
        i0, t0 = _cpu_times()
    except OSError:
        return lambda: None
    c0, w0 = time.process_time(), time.perf_counter()
    hz = os.sysconf("SC_CLK_TCK")

    def done():
        i1, t1 = _cpu_times()
        wall = time.perf_counter() - w0
        busy = ((t1 - t0) - (i1 - i0)) / hz
        ours = time.process_time() - c0
        return max(0.0, (busy - ours) / (wall * (os.cpu_count() or 1)))
    return done


def machine_load(window: float = 1.0) -> dict:
    """Load averages, ``uptime`` and the busy fraction of all CPUs over ``window`` seconds."""
    out = {"loadavg": list(os.getloadavg())}
    try:
        i0, t0 = _cpu_times()
        time.sleep(window)
        i1, t1 = _cpu_times()
        out["cpu_busy_fraction"] = 1.0 - (i1 - i0) / max(t1 - t0, 1)
    except OSError:
        out["cpu_busy_fraction"] = None
    try:
        out["uptime"] = subprocess.run(["uptime"], capture_output=True, text=True,
                                       timeout=5).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        out["uptime"] = None
    return out


def machine_info() -> dict:
    from fohflc_gym.provenance import provenance

    return {**provenance(), "platform": platform.platform(),
            "numba_threads": numba.config.NUMBA_NUM_THREADS}


def _stats(times: list[float]) -> dict:
    return {"best_s": min(times), "median_s": float(np.median(times)), "all_s": times}


def _md(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |",
             "|" + "|".join("---" if i == 0 else "---:" for i in range(len(header))) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------
# 1. Fuzzy inference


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


def fuzzy_bench(seconds: float, rounds: int, seed: int = 0) -> dict:
    warnings.filterwarnings("ignore", category=DeprecationWarning)  # skfuzzy vs numpy 2.x
    rng = np.random.default_rng(seed)
    pool = 1 << 16
    x1 = rng.uniform(-1.2, 1.2, pool)
    x2 = rng.uniform(-1.2, 1.2, pool)
    flc = MamdaniFLC(FOFLC_RULES)
    skf = MamdaniFLC(FOFLC_RULES, backend="skfuzzy", n_points=2401)
    flc(x1[:4], x2[:4])
    flc(0.1, 0.2)

    cases = []
    sim = skf.skfuzzy_simulation()

    def sk_single(k: int) -> int:
        sim.input["x1"] = float(x1[k % pool])
        sim.input["x2"] = float(x2[k % pool])
        sim.compute()
        _ = sim.output["y"]
        return 1

    def ex_single(k: int) -> int:
        flc(float(x1[k % pool]), float(x2[k % pool]))
        return 1

    sk_single(0)
    cases.append(("single scalar call", 1, ex_single, sk_single))
    max_gap = 0.0
    for batch in (1, 25, 1024):
        starts = np.arange(pool // batch) * batch
        sim_b = skf.skfuzzy_simulation()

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
        sim_b.input["x1"] = x1[:batch]
        sim_b.input["x2"] = x2[:batch]
        sim_b.compute()
        y_sk = np.asarray(sim_b.output["y"])
        max_gap = max(max_gap, float(np.abs(flc(x1[:batch], x2[:batch]) - y_sk).max()))
        cases.append((f"batch of {batch}", batch, ex_batch, sk_batch))

    rates: dict[str, dict[str, list[float]]] = {c[0]: {"exact": [], "skfuzzy": []}
                                                for c in cases}
    for _ in range(rounds):
        for mode, _b, ex, sk in cases:
            rates[mode]["exact"].append(_rate(ex, seconds))
            rates[mode]["skfuzzy"].append(_rate(sk, seconds))
    rows = []
    for mode, batch, _ex, _sk in cases:
        ex, sk = max(rates[mode]["exact"]), max(rates[mode]["skfuzzy"])
        rows.append({"mode": mode, "batch": batch, "exact_inf_per_s": ex,
                     "skfuzzy_inf_per_s": sk, "ratio": ex / sk,
                     "exact_all": rates[mode]["exact"], "skfuzzy_all": rates[mode]["skfuzzy"]})

    rules, n_sets = flc.kernel_args
    reps = 20
    _kernel_loop(x1[:8], x2[:8], rules, n_sets, 1)
    _empty_loop(x1[:8], x2[:8], 1)
    kern, kern_cpu, base = [], [], []
    for _ in range(max(rounds, 3)):
        c0 = time.process_time()
        t0 = time.perf_counter()
        _kernel_loop(x1, x2, rules, n_sets, reps)
        kern.append((time.perf_counter() - t0) / (reps * pool))
        kern_cpu.append((time.process_time() - c0) / (reps * pool))
        t0 = time.perf_counter()
        _empty_loop(x1, x2, reps)
        base.append((time.perf_counter() - t0) / (reps * pool))
    k_rate = 1.0 / min(kern)
    return {"rows": rows, "max_abs_difference": max_gap, "seconds_per_rate": seconds,
            "kernel_vs_skfuzzy_single": k_rate / rows[0]["skfuzzy_inf_per_s"],
            "kernel_vs_skfuzzy_batch1024": k_rate / rows[-1]["skfuzzy_inf_per_s"],
            "rounds": rounds, "kernel_ns_per_call": min(kern) * 1e9,
            "kernel_cpu_ns_per_call": min(kern_cpu) * 1e9,
            "empty_loop_ns": min(base) * 1e9}


def print_fuzzy(f: dict) -> None:
    print("## Fuzzy inference: MamdaniFLC(FOFLC_RULES) vs scikit-fuzzy compute() "
          f"(best of {f['rounds']} x {f['seconds_per_rate']} s)\n")
    rows = [[r["mode"], f"{r['exact_inf_per_s']:,.0f}", f"{r['skfuzzy_inf_per_s']:,.1f}",
             f"{r['ratio']:,.0f}x"] for r in f["rows"]]
    print(_md(["mode", "MamdaniFLC [inf/s]", "skfuzzy [inf/s]", "ratio"], rows))
    print(f"\nmax |exact - skfuzzy| on these inputs: {f['max_abs_difference']:.3g}; "
          f"njit kernel from an njit loop: {f['kernel_ns_per_call']:.1f} ns/call wall, "
          f"{f['kernel_cpu_ns_per_call']:.1f} ns CPU "
          f"(empty loop {f['empty_loop_ns']:.1f} ns); that kernel against skfuzzy: "
          f"{f['kernel_vs_skfuzzy_single']:,.0f}x single compute(), "
          f"{f['kernel_vs_skfuzzy_batch1024']:,.0f}x batch of 1024\n")


# ---------------------------------------------------------------------------------------------
# 2. Closed loop: ours vs the plain loop


def _plain_case(params_list: list, dt: float = SIM_DT):
    """The plain loop on the project's default model (literal PI form, g22 = 0)."""
    n_steps = int(round(plain_loop.DURATION / dt))
    r7, r3 = plain_loop.RULES7, plain_loop.RULES3
    if len(params_list) == 1:
        args = plain_loop.build(params_list[0])
        out = np.zeros(4)
        return lambda: plain_loop.run_one(*args, n_steps, dt, 0.0, r7, r3, out)
    args = plain_loop.stack([plain_loop.build(p) for p in params_list])
    out = np.zeros((len(params_list), 4))
    return lambda: plain_loop.run_many(*args, n_steps, dt, 0.0, r7, r3, out)


def _with_threads(fn, n: int):
    def run():
        old = numba.get_num_threads()
        numba.set_num_threads(n)
        try:
            fn()
        finally:
            numba.set_num_threads(old)
    return run


def iae_check() -> list[dict]:
    """Our evaluator against the plain loop, same controller, same step, same model reading:
    the project's defaults (literal PI form, g22 = 0) and the original design brief's first
    reading (integral PI form, eq. 1 with g22)."""
    nominal = get_scenario("nominal")
    readings = {
        "default (literal, g22=0)": (DEFAULT_OPTIONS, nominal, "literal", False),
        "first (integral, g22)": (replace(DEFAULT_OPTIONS, pi_form="integral"),
                                  nominal.replace(plant=PlantParams(gravity="vertical")),
                                  "integral", True),
    }
    rows = []
    for reading, (opts, sc, pi_form, g22) in readings.items():
        for kind, params in (("fohflc", FOHFLC_TABLE4), ("iohflc", IOHFLC_TABLE4)):
            x = KINDS[kind].layout.to_vector(params)
            for dt in (SIM_DT, 1e-3):
                ours = evaluate_batch(kind, x[None], sc, options=opts, sim_dt=dt)
                plain = plain_loop.simulate(params, dt, pi_form, g22)
                rel = (plain[:2] - ours.iae[0]) / ours.iae[0]
                rows.append({"reading": reading, "kind": kind, "sim_dt": dt,
                             "iae_ours": ours.iae[0].tolist(), "iae_plain": plain[:2].tolist(),
                             "rel_diff": rel.tolist(),
                             "diverged": [bool(ours.diverged[0]), bool(plain[2])]})
    return rows


def closed_loop_bench(rounds: int, max_rounds: int, clean_share: float = 0.10) -> dict:
    """Time every case once per round, interleaved. Rounds in which other processes used less
    than ``clean_share`` of the machine count as clean; stop after ``rounds`` clean rounds or
    ``max_rounds`` rounds (at least ``rounds``). Statistics use the clean rounds if any."""
    x = KINDS["fohflc"].layout.to_vector(FOHFLC_TABLE4)
    X1, XB = x[None, :], np.tile(x, (N_BATCH, 1))
    n_thr = numba.get_num_threads()
    cases: dict[str, tuple] = {}  # name -> (callable, episodes, threads, group)
    for timing in ("continuous", "sampled"):
        cdt = SIM_DT if timing == "sampled" else None
        samp = timing == "sampled"
        pk1 = [FOHFLC_KIND.pack(FOHFLC_TABLE4, control_dt=SIM_DT, sampled=samp)]
        pkb = pk1 * N_BATCH

        def e2e(X, timing=timing, cdt=cdt):
            return lambda: evaluate_batch("fohflc", X, timing=timing, control_dt=cdt)

        def kern(pk, timing=timing, cdt=cdt):
            return lambda: run_packed(pk, "nominal", timing, cdt)

        cases[f"ours {timing} evaluate_batch, 1 episode"] = (e2e(X1), 1, 1, timing)
        cases[f"ours {timing} evaluate_batch, {N_BATCH} candidates"] = (e2e(XB), N_BATCH,
                                                                          n_thr, timing)
        cases[f"ours {timing} kernel (pre-packed), 1 episode"] = (kern(pk1), 1, 1, timing)
        cases[f"ours {timing} kernel (pre-packed), {N_BATCH} candidates"] = (
            kern(pkb), N_BATCH, n_thr, timing)
        cases[f"ours {timing} kernel (pre-packed), {N_BATCH} candidates, 1 thread"] = (
            _with_threads(kern(pkb), 1), N_BATCH, 1, timing)
    cases["plain loop, 1 episode"] = (_plain_case([FOHFLC_TABLE4]), 1, 1, "plain")
    cases[f"plain loop, {N_BATCH} candidates (prange)"] = (
        _plain_case([FOHFLC_TABLE4] * N_BATCH), N_BATCH, n_thr, "plain")
    cases[f"plain loop, {N_BATCH} candidates (prange), 1 thread"] = (
        _with_threads(_plain_case([FOHFLC_TABLE4] * N_BATCH), 1), N_BATCH, 1, "plain")

    for fn, *_ in cases.values():  # compile / load caches, warm the thread pool
        fn()
    sampled_run = evaluate_batch("fohflc", X1, timing="sampled", control_dt=SIM_DT)

    times: dict[str, list[float]] = {k: [] for k in cases}
    cpu: dict[str, list[float]] = {k: [] for k in cases}
    load_rounds, others_rounds = [], []
    n_clean = 0
    while len(others_rounds) < max(rounds, max_rounds) and (
            n_clean < rounds or len(others_rounds) < rounds):
        load_rounds.append(os.getloadavg()[0])
        probe = _others_probe()
        for name, (fn, *_rest) in cases.items():
            c0 = time.process_time()
            t0 = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - t0)
            cpu[name].append(time.process_time() - c0)
        share = probe()
        others_rounds.append(share)
        n_clean += share is not None and share < clean_share
    clean = [i for i, v in enumerate(others_rounds) if v is not None and v < clean_share]
    use = clean if clean else list(range(len(others_rounds)))
    n_steps = int(round(4.0 / SIM_DT))
    rows = []
    for name, (_fn, n_ep, thr, group) in cases.items():
        s = _stats([times[name][i] for i in use])
        c_best = min(cpu[name][i] for i in use)
        rows.append({"case": name, "group": group, "episodes": n_ep, "threads": thr, **s,
                     "all_rounds_s": times[name],
                     "episodes_per_s": n_ep / s["best_s"],
                     "episodes_per_s_median": n_ep / s["median_s"],
                     "core_us_per_rk4_step": s["best_s"] * thr / (n_ep * n_steps) * 1e6,
                     "cpu_s_best": c_best, "cpu_s_all_rounds": cpu[name],
                     "cpu_us_per_rk4_step": c_best / (n_ep * n_steps) * 1e6})
    by = {r["case"]: r for r in rows}

    def eps(name):
        return by[name]["episodes_per_s"]

    b = f"{N_BATCH} candidates"
    ratios = {
        "continuous single, kernel / plain": eps("ours continuous kernel (pre-packed), 1 episode")
        / eps("plain loop, 1 episode"),
        "continuous single, evaluate_batch / plain":
            eps("ours continuous evaluate_batch, 1 episode") / eps("plain loop, 1 episode"),
        f"continuous {b}, kernel / plain": eps(f"ours continuous kernel (pre-packed), {b}")
        / eps(f"plain loop, {b} (prange)"),
        f"continuous {b}, evaluate_batch / plain":
            eps(f"ours continuous evaluate_batch, {b}") / eps(f"plain loop, {b} (prange)"),
        f"continuous {b} 1 thread, kernel / plain":
            eps(f"ours continuous kernel (pre-packed), {b}, 1 thread")
            / eps(f"plain loop, {b} (prange), 1 thread"),
        f"sampled / continuous, evaluate_batch {b}": eps(f"ours sampled evaluate_batch, {b}")
        / eps(f"ours continuous evaluate_batch, {b}"),
    }
    def cpu_step(name):
        return by[name]["cpu_us_per_rk4_step"]

    # One-thread batches only: CPU time is robust to other jobs on the machine, but a single
    # episode through our prange loop also bills the idle OpenMP worker's spin-wait.
    ratios_cpu = {
        f"continuous {b} 1 thread, kernel / plain":
            cpu_step(f"plain loop, {b} (prange), 1 thread")
            / cpu_step(f"ours continuous kernel (pre-packed), {b}, 1 thread"),
    }
    scaling = {
        "ours continuous kernel": eps(f"ours continuous kernel (pre-packed), {b}")
        / eps(f"ours continuous kernel (pre-packed), {b}, 1 thread"),
        "ours sampled kernel": eps(f"ours sampled kernel (pre-packed), {b}")
        / eps(f"ours sampled kernel (pre-packed), {b}, 1 thread"),
        "plain loop": eps(f"plain loop, {b} (prange)")
        / eps(f"plain loop, {b} (prange), 1 thread"),
    }
    pack_overhead = {
        t: by[f"ours {t} evaluate_batch, {b}"]["best_s"]
        - by[f"ours {t} kernel (pre-packed), {b}"]["best_s"] for t in ("continuous", "sampled")}
    best_cont = eps(f"ours continuous evaluate_batch, {b}")
    return {"rows": rows, "rounds_total": len(others_rounds), "clean_rounds": clean,
            "clean_share_threshold": clean_share, "contended": not clean,
            "ratios_ours_over_plain": ratios,
            "ratios_ours_over_plain_cpu_time": ratios_cpu, "parallel_speedup": scaling,
            "pack_overhead_s_per_batch": pack_overhead, "threads": n_thr, "rounds": rounds,
            "loadavg_1min_per_round": load_rounds,
            "others_cpu_share_per_round": others_rounds,
            "sampled_episode": {"diverged": bool(sampled_run.diverged[0]),
                                "t_end": float(sampled_run.t_end[0]),
                                "iae": sampled_run.iae[0].tolist()},
            "cuckoo_search": {"episodes": CUCKOO_EPISODES,
                              "continuous_eps_per_s": best_cont,
                              "minutes": CUCKOO_EPISODES / best_cont / 60.0,
                              "target_eps_per_s": 25.0, "target_minutes": 4.0}}


def print_closed_loop(c: dict, check: list[dict]) -> None:
    print("## Plain loop vs evaluate_batch: IAE (nominal, continuous)\n")
    rows = [[r["reading"], r["kind"], f"{r['sim_dt']:g}", f"{r['iae_ours'][0]:.10e}",
             f"{r['iae_plain'][0]:.10e}", f"{r['rel_diff'][0]:+.1e}",
             f"{r['iae_ours'][1]:.10e}", f"{r['iae_plain'][1]:.10e}",
             f"{r['rel_diff'][1]:+.1e}"] for r in check]
    print(_md(["model reading", "kind", "sim_dt", "IAE1 ours", "IAE1 plain", "rel",
               "IAE2 ours", "IAE2 plain", "rel"], rows))
    print(f"\n## Closed-loop episodes per second: FOHFLC Table 4, nominal 4 s, sim_dt = {SIM_DT:g}"
          f" (40,000 RK4 steps), {c['threads']} threads; best (median) of the rounds used\n")
    oth = ", ".join("?" if v is None else f"{v:.0%}" for v in c["others_cpu_share_per_round"])
    used = ("all rounds: NO CLEAN ROUND, the figures below are contended" if c["contended"]
            else f"the {len(c['clean_rounds'])} clean rounds "
                 f"(others < {c['clean_share_threshold']:.0%})")
    print(f"{c['rounds_total']} rounds; share of the machine's CPUs used by other processes per "
          f"round: {oth}; 1-min load {min(c['loadavg_1min_per_round']):.2f}.."
          f"{max(c['loadavg_1min_per_round']):.2f}. Statistics over {used}.\n")
    rows = [[r["case"], str(r["threads"]), f"{r['best_s'] * 1e3:,.1f} ({r['median_s'] * 1e3:,.1f})",
             f"{r['episodes_per_s']:.1f} ({r['episodes_per_s_median']:.1f})",
             f"{r['core_us_per_rk4_step']:.2f}", f"{r['cpu_us_per_rk4_step']:.2f}"]
            for r in c["rows"]]
    print(_md(["case", "threads", "wall ms", "episodes/s", "wall x threads µs/RK4 step",
               "CPU µs/RK4 step"], rows))
    s = c["sampled_episode"]
    print(f"\n(sampled at control_dt = sim_dt = {SIM_DT:g}: diverged={s['diverged']}, "
          f"t_end={s['t_end']:g} s, IAE = {s['iae'][0]:.4g}, {s['iae'][1]:.4g}: full episodes)\n")
    print(_md(["ratio of episodes/s (best wall time unless noted)", "value"],
              [[k, f"{v:.3f}"] for k, v in c["ratios_ours_over_plain"].items()]
              + [[f"{k} (CPU time)", f"{v:.3f}"]
                 for k, v in c["ratios_ours_over_plain_cpu_time"].items()]))
    print()
    print(_md([f"parallel speed-up, {N_BATCH} candidates, {c['threads']} threads vs 1",
               "value"], [[k, f"{v:.2f}x"] for k, v in c["parallel_speedup"].items()]))
    po = c["pack_overhead_s_per_batch"]
    kb = {t: next(r["best_s"] for r in c["rows"]
                  if r["case"] == f"ours {t} kernel (pre-packed), {N_BATCH} candidates")
          for t in po}
    cs = c["cuckoo_search"]
    print(f"\npacking overhead of evaluate_batch per {N_BATCH} candidates (evaluate_batch minus "
          f"pre-packed kernel, best times): continuous {po['continuous'] * 1e3:.1f} ms "
          f"({po['continuous'] / kb['continuous']:+.1%}), sampled {po['sampled'] * 1e3:.1f} ms "
          f"({po['sampled'] / kb['sampled']:+.1%}, the Tustin designs)")
    print(f"cuckoo search, {cs['episodes']} continuous episodes at "
          f"{cs['continuous_eps_per_s']:.1f} episodes/s: {cs['minutes']:.2f} min "
          f"(target >= 25 episodes/s, < 4 min)\n")


# ---------------------------------------------------------------------------------------------


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=5,
                    help="clean timing rounds wanted for the closed loop (default 5)")
    ap.add_argument("--max-rounds", type=int, default=10,
                    help="give up waiting for clean rounds after this many (default 10)")
    ap.add_argument("--fuzzy-seconds", type=float, default=0.5,
                    help="minimum wall time per fuzzy rate (default 0.5)")
    ap.add_argument("--quick", action="store_true",
                    help="1 round, short fuzzy rates, no steps beyond 1e-3 (smoke test)")
    ap.add_argument("--out", type=Path, default=HERE / "results" / "bench_controllers.json")
    args = ap.parse_args()
    reps = 1 if args.quick else args.reps
    t_start = time.perf_counter()

    load_before = machine_load()
    info = machine_info()
    print(f"# Controllers benchmark — {time.strftime('%Y-%m-%d %H:%M:%S')}\n")
    print(f"{info['platform']}; {info['cpu']}; {info['cpu_count']} CPUs, numba "
          f"{info['numba']} ({info['numba_threads']} threads), numpy {info['numpy']}, "
          f"python {info['python']}")
    print(f"load before: {load_before['uptime']}; CPU busy over 1 s: "
          f"{load_before['cpu_busy_fraction']:.0%}\n")

    fz = fuzzy_bench(0.1 if args.quick else args.fuzzy_seconds, min(reps, 3))
    print_fuzzy(fz)
    check = iae_check()
    cl = closed_loop_bench(reps, 1 if args.quick else args.max_rounds)
    print_closed_loop(cl, check)
    step_ns = 1e3 * next(r["cpu_us_per_rk4_step"] for r in cl["rows"]
                         if r["case"] == "ours continuous kernel (pre-packed), 1 episode")
    fuzzy_share = 16 * fz["kernel_cpu_ns_per_call"] / step_ns
    print(f"rough budget (CPU time): 16 Mamdani inferences per RK4 step (4 controllers x 4 "
          f"stages) at {fz['kernel_cpu_ns_per_call']:.1f} ns (random inputs, so mispredicted "
          f"branches: an upper bound) = {fuzzy_share:.0%} of our {step_ns:.0f} ns per step\n")
    steps = step_study(StepGrowthConfig(with_beyond=not args.quick))
    print_steps(steps)

    load_after = machine_load()
    info["numba_threading_layer"] = numba.threading_layer()
    print(f"numba threading layer: {info['numba_threading_layer']}")
    print(f"load after: {load_after['uptime']}; CPU busy over 1 s: "
          f"{load_after['cpu_busy_fraction']:.0%}; total runtime "
          f"{time.perf_counter() - t_start:.0f} s")
    result = {"date": time.strftime("%Y-%m-%dT%H:%M:%S"), "machine": info,
              "load_before": load_before, "load_after": load_after,
              "config": {"reps": reps, "sim_dt": SIM_DT, "n_batch": N_BATCH,
                         "scenario": "nominal", "controller": "FOHFLC Table 4",
                         "quick": args.quick},
              "fuzzy": fz, "iae_check_plain_vs_ours": check, "closed_loop": cl,
              "fuzzy_share_of_rk4_step_estimate": fuzzy_share,
              "step_growth": to_json(steps), "runtime_s": time.perf_counter() - t_start}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
