"""What an exported controller costs on a target, and what float precision does to it (issue 19).

Run from the repository root (niced: the machine is shared)::

    nice -n 10 python benchmarks/export_timing.py [--out docs/results/export] [--quick]

1. Time per ``step``: every sampled kind (FOHFLC with Tustin-Oustaloup and with
   Grunwald-Letnikov operators, IOHFLC, PID, CTC, PD-gravity) exported at 1e-4, 1e-3 and
   1e-2 s in double and float, compiled with the flags of the export
   (``-std=c99 -O2 -ffp-contract=off``) together with a small C harness that replays the
   observations of a nominal 4 s episode (recorded from the engine at that period) and times
   every ``step`` call with ``clock_gettime(CLOCK_MONOTONIC)``. The first pass warms the
   caches and is dropped; the timer's own cost (the median of empty timer pairs, measured in
   the same run) is subtracted. Median and 99th percentile per step; the real-time margin is
   the control period over the 99th percentile.
2. Code and data size: ``size -A`` of the module compiled alone to an object file (``.text``;
   ``.rodata``, the constant tables; ``.data`` + ``.bss``, which must be 0) and the state struct
   (RAM per controlled arm).
3. Float against double: the nominal 4 s episode in ``TwoLinkArm-v0`` with the C module in
   double and in float (``agents.exported.CPolicy``), per kind and period; gains: the shipped
   ones tuned at 10 ms at 1e-2 s, else the paper's (Table 4) for FOHFLC/IOHFLC and the
   hand-set defaults for PID/CTC/PD-gravity. The double C run is checked against the engine's
   own policy (COF equal to the last bit). A third run feeds the double module observations
   rounded to float (``RoundedInputs``): what float *inputs* alone change, apart from float
   arithmetic. A kind is flagged when its float version diverges or loses more than 1 % of its
   COF.

Writes ``timing.json``, ``float_vs_double.json`` and ``tables.md`` into ``--out``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import fohflc_gym  # noqa: F401
from agents.exported import CPolicy, export_controller, read_manifest
from agents.gains import policy_from_gains
from fohflc_gym.control.options import OperatorOptions
from fohflc_gym.export import CFLAGS, compile_object, compiler_version, find_compiler
from fohflc_gym.export.toolchain import object_sizes
from fohflc_gym.provenance import cpu_info, provenance, write_json

PERIODS = (1e-4, 1e-3, 1e-2)
PRECISIONS = ("double", "float")
#: (label, kind, fo_discretisation)
VARIANTS = (("fohflc (Tustin-Oustaloup)", "fohflc", "tustin-oustaloup"),
            ("fohflc (Grunwald-Letnikov)", "fohflc", "grunwald-letnikov"),
            ("iohflc", "iohflc", None), ("pid", "pid", None), ("ctc", "ctc", None),
            ("pd-gravity", "pd-gravity", None))
COF_LOSS_FLAG = 0.01

HARNESS = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "@HEADER@"

typedef fohflc_@NAME@_real real;

static double now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e9 + (double)ts.tv_nsec;
}

int main(int argc, char **argv)
{
    long n, passes, p, i, n_over = 20000;
    double *raw, *ns, *over;
    real *obs;
    volatile real sink = 0;
    fohflc_@NAME@_state s;
    FILE *f;
    if (argc != 5) return 2;
    n = atol(argv[2]);
    passes = atol(argv[3]);
    raw = malloc((size_t)n * 15 * sizeof(double));
    obs = malloc((size_t)n * 15 * sizeof(real));
    ns = malloc((size_t)n * (size_t)passes * sizeof(double));
    over = malloc((size_t)n_over * sizeof(double));
    f = fopen(argv[1], "rb");
    if (!f || fread(raw, sizeof(double), (size_t)n * 15, f) != (size_t)n * 15) return 3;
    fclose(f);
    for (i = 0; i < n * 15; ++i) obs[i] = (real)raw[i];
    for (i = 0; i < n_over; ++i) {
        double t0 = now_ns();
        double t1 = now_ns();
        over[i] = t1 - t0;
    }
    fohflc_@NAME@_init(&s);
    for (p = 0; p < passes; ++p) {
        fohflc_@NAME@_reset(&s);
        for (i = 0; i < n; ++i) {
            const real *o = obs + 15 * i;
            real tau[2];
            double t0 = now_ns(), t1;
            fohflc_@NAME@_step(&s, o + 4, o + 6, o + 8, o + 10, o + 12, o[14], tau);
            t1 = now_ns();
            ns[p * n + i] = t1 - t0;
            sink += tau[0] + tau[1];
        }
    }
    f = fopen(argv[4], "wb");
    if (!f) return 4;
    fwrite(over, sizeof(double), (size_t)n_over, f);
    fwrite(ns, sizeof(double), (size_t)(n * passes), f);
    fclose(f);
    printf("%g\n", (double)sink);
    return 0;
}
"""


def gains_for(kind: str, period: float) -> str:
    if period == 1e-2:
        return "tuned"
    return "paper" if kind in ("fohflc", "iohflc") else "default"


def gains_label(kind: str, period: float) -> str:
    g = gains_for(kind, period)
    return {"tuned": "tuned at 10 ms (agents/models)", "paper": "paper (Table 4)",
            "default": "hand-set default"}[g]


def episode(policy, period: float, seed: int = 0):
    env = gym.make("fohflc_gym/TwoLinkArm-v0", control_dt=period)
    obs, _ = env.reset(seed=seed)
    policy.reset()
    rows, done = [], False
    while not done:
        a, _ = policy.predict(obs)
        rows.append(obs.copy())
        obs, _r, term, trunc, info = env.step(a)
        done = term or trunc
    env.close()
    return np.array(rows), info


class RoundedInputs:
    """A policy fed observations rounded to float32 (and back): the double module's answer to
    float inputs, which separates what float *inputs* cost from what float *arithmetic* does."""

    def __init__(self, policy) -> None:
        self.policy = policy

    def reset(self) -> None:
        self.policy.reset()

    def predict(self, obs):
        rounded = np.asarray(obs, dtype=np.float32).astype(np.float64)
        rounded[14] = obs[14]  # keep the time exact (the period check reads it)
        return self.policy.predict(rounded)


def export(root: Path, kind: str, disc, period: float, precision: str) -> Path:
    out = root / f"{kind}-{disc}-{period:g}-{precision}"
    if not out.exists():
        export_controller(kind, gains_for(kind, period), control_dt=period, out=out,
                          precision=precision, fo_discretization=disc)
    return out


def time_steps(folder: Path, obs: np.ndarray, min_steps: int, work: Path) -> dict:
    m = read_manifest(folder)
    name = m["name"]
    harness = work / f"harness_{name}.c"
    harness.write_text(HARNESS.replace("@HEADER@", m["header"]).replace("@NAME@", name))
    exe = work / f"bench_{folder.name}"
    cc = find_compiler()
    subprocess.run([cc, *CFLAGS, "-I", str(folder), str(harness), str(folder / m["source"]),
                    "-o", str(exe), "-lm"], check=True, capture_output=True)
    data = work / "obs.bin"
    np.ascontiguousarray(obs, dtype=np.float64).tofile(data)
    n = obs.shape[0]
    passes = 1 + max(2, -(-min_steps // n))
    res = work / "times.bin"
    subprocess.run([str(exe), str(data), str(n), str(passes), str(res)], check=True,
                   capture_output=True)
    raw = np.fromfile(res, dtype=np.float64)
    over, ns = raw[:20000], raw[20000:].reshape(passes, n)[1:].reshape(-1)
    o = float(np.median(over))
    t = np.maximum(ns - o, 0.0)
    obj = compile_object(folder / m["source"], work / f"{folder.name}.o")
    return {"median_ns": float(np.median(t)), "p99_ns": float(np.percentile(t, 99)),
            "max_ns": float(t.max()), "mean_ns": float(t.mean()), "timer_overhead_ns": o,
            "steps_timed": int(t.size), "sizes": object_sizes(obj),
            "state_bytes": m["state_len"] * (8 if m["precision"] == "double" else 4)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/results/export")
    ap.add_argument("--min-steps", type=int, default=40000,
                    help="timed steps per case (after the warm-up pass)")
    ap.add_argument("--quick", action="store_true", help="1e-3 s only, fewer steps")
    args = ap.parse_args(argv)
    if find_compiler() is None:
        print("no C compiler found", file=sys.stderr)
        return 1
    periods = (1e-3,) if args.quick else PERIODS
    min_steps = 4000 if args.quick else args.min_steps
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    load0 = os.getloadavg()
    t_start = time.time()
    timing, floats = [], []
    with tempfile.TemporaryDirectory(prefix="fohflc_export_bench_") as tmp:
        root, work = Path(tmp) / "exports", Path(tmp) / "work"
        root.mkdir()
        work.mkdir()
        for label, kind, disc in VARIANTS:
            for period in periods:
                opts = None if disc is None else OperatorOptions(fo_discretization=disc)
                engine = policy_from_gains(kind, gains_for(kind, period), control_dt=period,
                                           options=opts)
                obs, info_engine = episode(engine, period)
                runs = {}
                for precision in PRECISIONS:
                    folder = export(root, kind, disc, period, precision)
                    tm = time_steps(folder, obs, min_steps, work)
                    timing.append({"variant": label, "kind": kind, "fo_discretisation": disc,
                                   "period": period, "precision": precision, **tm})
                    _, info = episode(CPolicy(folder), period)
                    runs[precision] = info
                    if precision == "double":
                        _, runs["rounded"] = episode(RoundedInputs(CPolicy(folder)), period)
                    print(f"{label:28s} {period:g} {precision:6s} median {tm['median_ns']:9.1f}"
                          f" ns  p99 {tm['p99_ns']:9.1f} ns  COF {info['cof']:.6g}", flush=True)
                d, f = runs["double"], runs["float"]
                loss = f["cof"] / d["cof"] - 1.0
                floats.append({
                    "variant": label, "kind": kind, "fo_discretisation": disc, "period": period,
                    "gains": gains_label(kind, period),
                    "engine_cof": info_engine["cof"],
                    "c_double_equals_engine": bool(d["cof"] == info_engine["cof"]
                                                   and np.array_equal(d["iae"],
                                                                      info_engine["iae"])),
                    "double": {"iae": list(d["iae"]), "cof": d["cof"],
                               "diverged": d["diverged"]},
                    "float": {"iae": list(f["iae"]), "cof": f["cof"], "diverged": f["diverged"]},
                    "double_on_float_inputs": {"iae": list(runs["rounded"]["iae"]),
                                               "cof": runs["rounded"]["cof"],
                                               "diverged": runs["rounded"]["diverged"]},
                    "cof_change_float_inputs_only": runs["rounded"]["cof"] / d["cof"] - 1.0,
                    "iae_change": [f["iae"][i] / d["iae"][i] - 1.0 for i in range(2)],
                    "cof_change": loss,
                    "flagged": bool(f["diverged"] or loss > COF_LOSS_FLAG),
                })
    meta = {"cpu": cpu_info(), "compiler": compiler_version(), "cflags": list(CFLAGS),
            "loadavg_start": load0, "loadavg_end": os.getloadavg(),
            "wall_time_s": time.time() - t_start,
            "date": time.strftime("%Y-%m-%d %H:%M:%S %z")}
    prov = provenance({"periods": list(periods), "min_steps": min_steps})
    write_json(out / "timing.json", {"meta": meta, "timing": timing, "provenance": prov})
    write_json(out / "float_vs_double.json", {"meta": meta, "runs": floats, "provenance": prov})
    (out / "tables.md").write_text(tables(timing, floats, meta))
    print(tables(timing, floats, meta))
    return 0


def _us(ns: float) -> str:
    return f"{ns / 1000:.3f}"


def tables(timing, floats, meta) -> str:
    lines = [f"Machine: {meta['cpu']['model']} ({meta['cpu']['logical_cores']} logical CPUs), "
             f"{meta['compiler']}, `{' '.join(meta['cflags'])}`, {meta['date']}; load average "
             f"{meta['loadavg_start'][0]:.1f} at the start, {meta['loadavg_end'][0]:.1f} at the "
             "end (other jobs shared the machine).", ""]
    lines += ["### Time per step [µs]", "",
              "| controller | period [s] | double median | double p99 | float median | "
              "float p99 |", "|---|---|---|---|---|---|"]
    by = {(r["variant"], r["period"], r["precision"]): r for r in timing}
    variants = list(dict.fromkeys(r["variant"] for r in timing))
    periods = sorted({r["period"] for r in timing})
    for v in variants:
        for p in periods:
            d, f = by[(v, p, "double")], by[(v, p, "float")]
            lines.append(f"| {v} | {p:g} | {_us(d['median_ns'])} | {_us(d['p99_ns'])} | "
                         f"{_us(f['median_ns'])} | {_us(f['p99_ns'])} |")
    lines += ["", "### Code and data size [bytes]", "",
              "| controller | period [s] | precision | .text (code) | .rodata (constants) | "
              ".data + .bss | state (RAM per arm) |", "|---|---|---|---|---|---|---|"]
    for v in variants:
        for p in periods:
            for prec in ("double", "float"):
                r = by[(v, p, prec)]
                s = r["sizes"] or {}
                lines.append(f"| {v} | {p:g} | {prec} | {s.get('text', '?')} | "
                             f"{s.get('rodata', '?')} | "
                             f"{s.get('data', 0) + s.get('bss', 0) if s else '?'} | "
                             f"{r['state_bytes']} |")
    lines += ["", "### Real-time margin (control period / p99 step time; utilisation = p99 / "
              "period)", "",
              "| controller | precision | 1e-4 s | 1e-3 s | 1e-2 s |", "|---|---|---|---|---|"]
    for v in variants:
        for prec in ("double", "float"):
            cells = []
            for p in PERIODS:
                r = by.get((v, p, prec))
                if r is None:
                    cells.append("–")
                    continue
                m = p / (r["p99_ns"] * 1e-9)
                cells.append(f"{m:,.0f}× ({100 / m:.3g} %)")
            lines.append(f"| {v} | {prec} | " + " | ".join(cells) + " |")
    lines += ["", "### Float against double (nominal 4 s episode in TwoLinkArm-v0)", "",
              "| controller | period [s] | gains | IAE1 double | IAE2 double | COF double | "
              "COF float | ΔIAE1 | ΔIAE2 | ΔCOF | ΔCOF, float inputs only | C double = engine | "
              "flag |", "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in floats:
        flag = ("**diverged**" if r["float"]["diverged"] else
                ("**> 1 % COF lost**" if r["flagged"] else ""))
        lines.append(
            f"| {r['variant']} | {r['period']:g} | {r['gains']} | "
            f"{r['double']['iae'][0]:.4g} | {r['double']['iae'][1]:.4g} | "
            f"{r['double']['cof']:.5g} | {r['float']['cof']:.5g} | "
            f"{100 * r['iae_change'][0]:+.3g} % | {100 * r['iae_change'][1]:+.3g} % | "
            f"{100 * r['cof_change']:+.3g} % | {100 * r['cof_change_float_inputs_only']:+.3g} % "
            f"| {'yes' if r['c_double_equals_engine'] else 'NO'}"
            f" | {flag} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.exit(main())
