"""The step-growth study: how far the RK4 step can grow before the results move or blow up.

For FOHFLC, IOHFLC (Table 4 gains) and the default PID on the nominal scenario in continuous
timing: the IAE per link at every ``sim_dt`` of `STEP_GRID` (and `STEP_BEYOND`)
against ``sim_dt = 2.5e-5``, the largest step keeping every IAE within 1 %, the first step where
runs diverge, and the RK4 stability limit predicted from the closed-loop Jacobian along the
nominal trajectory (against the fastest operator pole, which alone would allow a step of
2.785/p).

Run it as ``fohflc study step-growth`` or ``python -m fohflc.studies.step_growth``; it prints
Markdown tables and, with ``--out``, writes the rows as JSON. ``benchmarks/bench_controllers.py``
runs it as its third part.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from numba import njit

from agents import PID_DEFAULT
from fohflc_gym.controllers import H_NSEC, pack
from fohflc_gym.engine import rk4_step, system_deriv
from fohflc_gym.evaluate import evaluate_batch
from fohflc_gym.params import FOHFLC_TABLE4, IOHFLC_TABLE4, LAYOUTS
from fohflc_gym.provenance import json_safe
from fohflc_gym.scenarios import get_scenario

SIM_DT = 1e-4  # s: the step of the Jacobian sampling (the project's default sim_dt)
STEP_GRID = (2.5e-5, 5e-5, 1e-4, 2e-4, 4e-4, 5e-4, 8e-4, 1e-3)
STEP_BEYOND = (1.25e-3, 1.6e-3, 2e-3, 2.5e-3, 3.2e-3, 4e-3, 5e-3, 8e-3, 1e-2)
RK4_REAL_LIMIT = 2.785  # RK4 stability interval on the negative real axis, h |lambda| < 2.785


def _md(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |",
             "|" + "|".join("---" if i == 0 else "---:" for i in range(len(header))) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def _vectors() -> dict[str, tuple]:
    """The study's subjects, fixed (not the registry of kinds): the paper's two controllers with
    Table 4 gains and the default PID, the three benchmarks/README.md records."""
    return {"fohflc": (LAYOUTS["fohflc"].to_vector(FOHFLC_TABLE4), FOHFLC_TABLE4),
            "iohflc": (LAYOUTS["iohflc"].to_vector(IOHFLC_TABLE4), IOHFLC_TABLE4),
            "pid": (LAYOUTS["pid"].to_vector(PID_DEFAULT), PID_DEFAULT)}


def fastest_operator_pole(params) -> dict | None:
    """Fastest pole p [rad/s] of the operators as the evaluator builds them (the sections of
    ``FractionalOperator.continuous_sections()``, packed with the default options)."""
    if not hasattr(params, "gamma1"):
        return None
    pk = pack(params, sampled=False)
    p_arr, sec = pk.ctrl[0], pk.ctrl[1]
    poles, s = {}, 0
    for j, name in enumerate(("D^gamma1 e1", "D^gamma2 e2", "output op. y1", "output op. y2")):
        m = int(p_arr[H_NSEC + j])
        poles[name] = float(sec[s:s + m, 2].max()) if m else None
        s += m
    p = max((v for v in poles.values() if v is not None), default=0.0)
    return {"per_operator": poles, "fastest": p, "n_states": pk.n_states,
            "rk4_limit_dt": RK4_REAL_LIMIT / p if p > 0 else float("inf")}


@njit(cache=True)
def _trajectory_jacobians(kind, ctrl, n, n_steps, dt, every, plant_p, pay, dist, traj, J):
    """Closed-loop Jacobians d(dx/dt)/dx (forward differences) every ``every`` RK4 steps along
    the nominal trajectory, written to J (n_samples, n, n)."""
    x = np.zeros(n)
    xn = np.empty(n)
    xp = np.empty(n)
    work = np.empty((5, n))
    f0 = np.empty(n)
    f1 = np.empty(n)
    j = 0
    for k in range(n_steps):
        if k % every == 0 and j < J.shape[0]:
            t = k * dt
            system_deriv(t, x, 0.0, 0.0, plant_p, pay, dist, traj, kind, ctrl, f0)
            for i in range(n):
                xp[:] = x
                h = 1e-7 * max(1.0, abs(x[i]))
                xp[i] += h
                system_deriv(t, xp, 0.0, 0.0, plant_p, pay, dist, traj, kind, ctrl, f1)
                for r in range(n):
                    J[j, r, i] = (f1[r] - f0[r]) / h
            j += 1
        rk4_step(k * dt, x, dt, 0.0, 0.0, plant_p, pay, dist, traj, kind, ctrl, work, xn)
        x[:] = xn


def _rk4_limit(lams: np.ndarray) -> np.ndarray:
    """Largest step h before RK4 amplifies mode lambda more than the exact flow does
    (|R(h lambda)| > max(1, |exp(h lambda)|)), per eigenvalue; inf if none below 0.1 s."""
    hs = np.geomspace(1e-5, 1e-1, 1500)[:, None]
    z = hs * lams[None, :]
    r = np.abs(1 + z + z * z / 2 + z ** 3 / 6 + z ** 4 / 24)
    bad = r > np.maximum(1.0, np.abs(np.exp(z))) + 1e-12
    first = np.where(bad.any(axis=0), bad.argmax(axis=0), -1)
    return np.where(first >= 0, hs[np.maximum(first, 0), 0], np.inf)


def jacobian_limit(params, every: int = 20, skip_s: float = 0.01) -> dict:
    """RK4 stability limit of the linearised closed loop along the nominal trajectory (sampled
    every ``every`` steps): the smallest local limit over the run, the same from ``skip_s`` on
    (at t = 0 the state sits on the kinks of the fuzzy surfaces, where a forward difference
    takes one side's slope), and the share of the run where each grid step exceeds it."""
    sc = get_scenario("nominal")
    pk = pack(params, sampled=False)
    n = 4 + pk.n_states
    n_steps = int(round(sc.duration / SIM_DT))
    J = np.zeros((n_steps // every, n, n))
    _trajectory_jacobians(pk.kind, pk.ctrl, n, n_steps, SIM_DT, every,
                          sc.plant_params().as_array(), sc.payload.as_array(),
                          sc.disturbance.as_array(), sc.trajectory.as_array(), J)
    ev = np.linalg.eigvals(J)  # (samples, n)
    t = np.arange(ev.shape[0]) * every * SIM_DT
    h = np.full(ev.shape[0], np.inf)
    mode = np.zeros(ev.shape[0], dtype=complex)
    for j in range(ev.shape[0]):
        lam = ev[j][np.abs(ev[j]) > 100.0]  # slower modes cannot bind below 0.028 s
        if lam.size:
            hj = _rk4_limit(lam)
            i = int(np.argmin(hj))
            h[j], mode[j] = hj[i], lam[i]

    def worst(mask):
        j = int(np.argmin(np.where(mask, h, np.inf)))
        return {"dt_limit": float(h[j]), "at_t": float(t[j]), "mode_re": mode[j].real,
                "mode_im": mode[j].imag, "mode_abs": float(abs(mode[j]))}

    grid = STEP_GRID + STEP_BEYOND
    return {"whole_run": worst(np.ones_like(h, dtype=bool)), "after_start": worst(t >= skip_s),
            "skip_s": skip_s, "max_abs_eigenvalue": float(np.abs(ev).max()),
            "samples": int(ev.shape[0]), "sample_every_s": every * SIM_DT,
            "share_of_run_unstable": {f"{dt:g}": float(np.mean(h < dt)) for dt in grid}}


def step_study(with_beyond: bool = True, jac_every: int = 20) -> dict:
    out = {}
    grid = STEP_GRID + (STEP_BEYOND if with_beyond else ())
    for kind, (vec, params) in _vectors().items():
        runs = []
        for dt in grid:
            r = evaluate_batch(kind, vec[None], sim_dt=dt)
            runs.append({"sim_dt": dt, "iae": r.iae[0].tolist(), "diverged": bool(r.diverged[0]),
                         "t_end": float(r.t_end[0])})
        ref = np.array(runs[0]["iae"])
        ok_dt, broke = None, False
        for run in runs:
            rel = (np.array(run["iae"]) - ref) / ref
            run["rel_change"] = rel.tolist()
            ok = not run["diverged"] and bool(np.all(np.abs(rel) < 0.01))
            run["within_1pct"] = ok
            if ok and not broke:
                ok_dt = run["sim_dt"]
            broke = broke or not ok
        first_div = next((r["sim_dt"] for r in runs if r["diverged"]), None)
        out[kind] = {"runs": runs, "largest_dt_within_1pct": ok_dt,
                     "first_diverging_dt": first_div,
                     "fastest_operator_pole": fastest_operator_pole(params),
                     "jacobian": jacobian_limit(params, jac_every)}
    return out


def _pole_cell(fp: dict | None) -> str:
    if fp is None:
        return "no operators"
    if fp["fastest"] == 0.0:
        return "none (integer orders: no sections)"
    return f"{fp['fastest']:.1f} -> {fp['rk4_limit_dt']:.3g}"


def print_steps(s: dict) -> None:
    print("## Step growth: IAE vs sim_dt (nominal, continuous; reference sim_dt = 2.5e-5)\n")
    for kind, d in s.items():
        rows = []
        for r in d["runs"]:
            mark = "" if r["sim_dt"] in STEP_GRID else " (beyond)"
            rows.append([f"{r['sim_dt']:g}{mark}", f"{r['iae'][0]:.6e}",
                         f"{r['rel_change'][0]:+.2e}", f"{r['iae'][1]:.6e}",
                         f"{r['rel_change'][1]:+.2e}",
                         "yes" if r["within_1pct"] else "no",
                         f"yes at {r['t_end']:.3g} s" if r["diverged"] else "no"])
        print(f"### {kind}\n")
        print(_md(["sim_dt [s]", "IAE1", "rel. change", "IAE2", "rel. change", "within 1 %",
                   "diverged"], rows))
        print()
    rows = []
    for kind, d in s.items():
        fp = d["fastest_operator_pole"]
        jac = d["jacobian"]

        def cell(w):
            return (f"{w['mode_re']:.0f}{w['mode_im']:+.0f}j at t={w['at_t']:.3f} s "
                    f"-> {w['dt_limit']:.3g}")

        rows.append([kind, f"{d['largest_dt_within_1pct']:g}",
                     f"{d['first_diverging_dt']:g}" if d["first_diverging_dt"] else "none",
                     _pole_cell(fp), cell(jac["whole_run"]), cell(jac["after_start"])])
    print(_md(["kind", "largest dt within 1 %", "first diverging dt",
               "fastest operator pole p [rad/s] -> 2.785/p [s]",
               "binding Jacobian mode -> RK4 limit [s], whole run",
               "same, t >= 0.01 s"], rows))
    print()
    rows = [[kind] + [f"{d['jacobian']['share_of_run_unstable'][f'{dt:g}']:.1%}"
                      for dt in (8e-4, 1e-3, 1.25e-3, 1.6e-3, 2e-3)] for kind, d in s.items()]
    print(_md(["share of the run where RK4 is locally unstable at sim_dt =", "8e-4", "1e-3",
               "1.25e-3", "1.6e-3", "2e-3"], rows))
    print()


# ---------------------------------------------------------------------------------------------
# Command line


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The study's options, shared by ``fohflc study step-growth`` and ``python -m``."""
    p.add_argument("--quick", action="store_true",
                   help="no steps beyond 1e-3 s (a smoke run)")
    p.add_argument("--jac-every", type=int, default=20,
                   help="RK4 steps between two Jacobians along the nominal trajectory")
    p.add_argument("--out", type=Path, default=None,
                   help="write the study's rows to this JSON file (default: %(default)s = "
                        "print only)")


def run(args: argparse.Namespace) -> int:
    """Run the study with parsed options; print its tables, write ``--out`` if given."""
    if args.jac_every < 1:
        raise ValueError(f"--jac-every must be a whole number >= 1, got {args.jac_every}")
    t0 = time.perf_counter()
    steps = step_study(with_beyond=not args.quick, jac_every=args.jac_every)
    print_steps(steps)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(json_safe({"step_growth": steps,
                                                  "runtime_s": time.perf_counter() - t0}),
                                       indent=2) + "\n")
        print(f"wrote {args.out}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m fohflc.studies.step_growth [--quick] [--out FILE]``."""
    from fohflc.studies._cli import standalone

    return standalone("step_growth", __doc__, add_arguments, run, argv)


if __name__ == "__main__":
    raise SystemExit(main())
