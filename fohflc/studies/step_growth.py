"""The step-growth study: how far the RK4 step can grow before the results move or blow up.

For FOHFLC, IOHFLC (Table 4 gains) and the default PID on the nominal scenario in continuous
timing: the IAE per link at every ``sim_dt`` of `STEP_GRID` (and `STEP_BEYOND`)
against ``sim_dt = 2.5e-5``, the largest step keeping every IAE within 1 %, the first step where
runs diverge, and the RK4 stability limit predicted from the closed-loop Jacobian along the
nominal trajectory (against the fastest operator pole, which alone would allow a step of
2.785/p).

Run it as ``fohflc study step-growth`` or ``python -m fohflc.studies.step_growth``; it prints
Markdown tables and, with ``--out FILE``, writes the results as JSON with their provenance
(``--overwrite`` to replace an existing file). ``benchmarks/bench_controllers.py`` runs it as its
third part.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from numba import njit

from fohflc.studies._report import markdown_table
from fohflc_gym.control import ControllerKind, get_kind
from fohflc_gym.control.hybrid import FOHFLC_TABLE4, IOHFLC_TABLE4
from fohflc_gym.control.kernels import H_NSEC
from fohflc_gym.control.pid import PID_DEFAULT
from fohflc_gym.engine import rk4_step, system_deriv
from fohflc_gym.scenarios import get_scenario
from fohflc_gym.validation import DEFAULT_TORQUE_LIMIT

SIM_DT = 1e-4  # s: the step of the Jacobian sampling (the project's default sim_dt)
STEP_GRID = (2.5e-5, 5e-5, 1e-4, 2e-4, 4e-4, 5e-4, 8e-4, 1e-3)
STEP_BEYOND = (1.25e-3, 1.6e-3, 2e-3, 2.5e-3, 3.2e-3, 4e-3, 5e-3, 8e-3, 1e-2)
RK4_REAL_LIMIT = 2.785  # RK4 stability interval on the negative real axis, h |lambda| < 2.785
#: The file ``--out`` names holds this study's results (``"study"`` key).
STUDY = "step-growth"


class Subject(NamedTuple):
    """One controller of the study: its kind and its parameters."""

    kind: ControllerKind
    params: Any


def subjects() -> tuple[Subject, ...]:
    """The study's subjects, fixed (not the registry of kinds): the paper's two controllers with
    Table 4 gains and the default PID, the three benchmarks/README.md records."""
    return (Subject(get_kind("fohflc"), FOHFLC_TABLE4), Subject(get_kind("iohflc"), IOHFLC_TABLE4),
            Subject(get_kind("pid"), PID_DEFAULT))


@dataclass(frozen=True)
class StepGrowthConfig:
    """What one run of the study does.

    Parameters
    ----------
    with_beyond : bool
        Also the steps of `STEP_BEYOND` (past 1e-3 s).
    jac_every : int
        RK4 steps (of `SIM_DT`) between two Jacobians along the nominal trajectory, >= 1.
    """

    with_beyond: bool = True
    jac_every: int = 20

    def __post_init__(self) -> None:
        if isinstance(self.jac_every, bool) or not isinstance(self.jac_every, int) or \
                self.jac_every < 1:
            raise ValueError(f"--jac-every must be a whole number >= 1, got {self.jac_every}")

    @property
    def grid(self) -> tuple[float, ...]:
        """The RK4 steps run [s], the reference (2.5e-5 s) first."""
        return STEP_GRID + (STEP_BEYOND if self.with_beyond else ())

    def conditions(self) -> dict:
        """The run's conditions, for its provenance."""
        return {"scenario": "nominal", "timing": "continuous", "torque_limit":
                DEFAULT_TORQUE_LIMIT, "sim_dt_grid": list(self.grid),
                "reference_sim_dt": STEP_GRID[0], "jacobian_sim_dt": SIM_DT,
                "jac_every": self.jac_every, "subjects": [s.kind.name for s in subjects()]}


@dataclass(frozen=True)
class StepRun:
    """The run of one controller at one RK4 step ``sim_dt`` [s]: its IAE per link [rad s],
    their change relative to the reference step, whether it diverged and when it ended [s]."""

    sim_dt: float
    iae: tuple[float, float]
    diverged: bool
    t_end: float
    rel_change: tuple[float, float]
    within_1pct: bool


@dataclass(frozen=True)
class OperatorPoles:
    """The fastest poles [rad/s] of a controller's operators, per operator and overall, its
    number of continuous states, and the RK4 step that pole alone would allow [s]."""

    per_operator: dict[str, float | None]
    fastest: float
    n_states: int
    rk4_limit_dt: float


@dataclass(frozen=True)
class BindingMode:
    """The closed-loop mode that binds the RK4 step: its step limit [s], when [s], the
    eigenvalue (real, imaginary part, modulus) [1/s]."""

    dt_limit: float
    at_t: float
    mode_re: float
    mode_im: float
    mode_abs: float


@dataclass(frozen=True)
class JacobianLimit:
    """The RK4 stability limit of the linearised closed loop along the nominal trajectory
    (`jacobian_limit`)."""

    whole_run: BindingMode
    after_start: BindingMode
    skip_s: float
    max_abs_eigenvalue: float
    samples: int
    sample_every_s: float
    share_of_run_unstable: dict[str, float]


@dataclass(frozen=True)
class StepGrowth:
    """One controller's result: every run, the largest step with every IAE within 1 % of the
    reference's, the first diverging step, its operators' poles and its Jacobian limit."""

    kind: str
    runs: tuple[StepRun, ...]
    largest_dt_within_1pct: float | None
    first_diverging_dt: float | None
    fastest_operator_pole: OperatorPoles | None
    jacobian: JacobianLimit


def to_json(steps: Sequence[StepGrowth]) -> dict[str, dict]:
    """``{kind: result}`` as JSON-ready dicts (the shape the study has always written)."""
    out = {}
    for s in steps:
        d = dataclasses.asdict(s)
        del d["kind"]
        out[s.kind] = d
    return out


def fastest_operator_pole(kind: ControllerKind, params) -> OperatorPoles | None:
    """Fastest pole p [rad/s] of the operators as the evaluator builds them (the sections of
    ``FractionalOperator.continuous_sections()``, packed with the default options)."""
    if not hasattr(params, "gamma1"):
        return None
    pk = kind.pack(params, sampled=False)
    p_arr, sec = pk.ctrl[0], pk.ctrl[1]
    poles, s = {}, 0
    for j, name in enumerate(("D^gamma1 e1", "D^gamma2 e2", "output op. y1", "output op. y2")):
        m = int(p_arr[H_NSEC + j])
        poles[name] = float(sec[s:s + m, 2].max()) if m else None
        s += m
    p = max((v for v in poles.values() if v is not None), default=0.0)
    return OperatorPoles(poles, p, pk.n_states, RK4_REAL_LIMIT / p if p > 0 else float("inf"))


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


def jacobian_limit(kind: ControllerKind, params, every: int = 20,
                   skip_s: float = 0.01) -> JacobianLimit:
    """RK4 stability limit of the linearised closed loop along the nominal trajectory (sampled
    every ``every`` steps): the smallest local limit over the run, the same from ``skip_s`` on
    (at t = 0 the state sits on the kinks of the fuzzy surfaces, where a forward difference
    takes one side's slope), and the share of the run where each grid step exceeds it."""
    sc = get_scenario("nominal")
    pk = kind.pack(params, sampled=False)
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

    def worst(mask) -> BindingMode:
        j = int(np.argmin(np.where(mask, h, np.inf)))
        return BindingMode(float(h[j]), float(t[j]), float(mode[j].real), float(mode[j].imag),
                           float(abs(mode[j])))

    grid = STEP_GRID + STEP_BEYOND
    return JacobianLimit(
        whole_run=worst(np.ones_like(h, dtype=bool)), after_start=worst(t >= skip_s),
        skip_s=skip_s, max_abs_eigenvalue=float(np.abs(ev).max()), samples=int(ev.shape[0]),
        sample_every_s=every * SIM_DT,
        share_of_run_unstable={f"{dt:g}": float(np.mean(h < dt)) for dt in grid})


def step_study(config: StepGrowthConfig | None = None) -> list[StepGrowth]:
    """Run the study: every subject at every step of ``config.grid`` (nominal, continuous
    timing, the 20 N m default torque limit), its operators' poles and its Jacobian limit."""
    from agents import POLICIES
    from fohflc_gym.evaluate import evaluate

    config = StepGrowthConfig() if config is None else config
    out = []
    for kind, params in subjects():
        ctrl = POLICIES[kind.name](params)  # the parameters as they are: no vector round trip
        runs, ref = [], None
        for dt in config.grid:
            r = evaluate(ctrl, sim_dt=dt)
            iae = np.asarray(r.iae, dtype=np.float64)
            ref = iae if ref is None else ref
            rel = (iae - ref) / ref
            runs.append(StepRun(dt, (float(iae[0]), float(iae[1])), bool(r.diverged),
                                float(r.t_end), (float(rel[0]), float(rel[1])),
                                not r.diverged and bool(np.all(np.abs(rel) < 0.01))))
        ok_dt, broke = None, False
        for run in runs:
            if run.within_1pct and not broke:
                ok_dt = run.sim_dt
            broke = broke or not run.within_1pct
        out.append(StepGrowth(
            kind=kind.name, runs=tuple(runs), largest_dt_within_1pct=ok_dt,
            first_diverging_dt=next((r.sim_dt for r in runs if r.diverged), None),
            fastest_operator_pole=fastest_operator_pole(kind, params),
            jacobian=jacobian_limit(kind, params, config.jac_every)))
    return out


def _pole_cell(fp: OperatorPoles | None) -> str:
    if fp is None:
        return "no operators"
    if fp.fastest == 0.0:
        return "none (integer orders: no sections)"
    return f"{fp.fastest:.1f} -> {fp.rk4_limit_dt:.3g}"


def _mode_cell(w: BindingMode) -> str:
    return f"{w.mode_re:.0f}{w.mode_im:+.0f}j at t={w.at_t:.3f} s -> {w.dt_limit:.3g}"


def print_steps(steps: Sequence[StepGrowth]) -> None:
    """Print the study's Markdown tables."""
    print("## Step growth: IAE vs sim_dt (nominal, continuous; reference sim_dt = 2.5e-5)\n")
    for d in steps:
        rows = [[f"{r.sim_dt:g}" + ("" if r.sim_dt in STEP_GRID else " (beyond)"),
                 f"{r.iae[0]:.6e}", f"{r.rel_change[0]:+.2e}", f"{r.iae[1]:.6e}",
                 f"{r.rel_change[1]:+.2e}", "yes" if r.within_1pct else "no",
                 f"yes at {r.t_end:.3g} s" if r.diverged else "no"] for r in d.runs]
        print(f"### {d.kind}\n")
        print(markdown_table(["sim_dt [s]", "IAE1", "rel. change", "IAE2", "rel. change",
                              "within 1 %", "diverged"], rows, right_from=1))
        print()
    rows = [[d.kind, f"{d.largest_dt_within_1pct:g}",
             f"{d.first_diverging_dt:g}" if d.first_diverging_dt else "none",
             _pole_cell(d.fastest_operator_pole), _mode_cell(d.jacobian.whole_run),
             _mode_cell(d.jacobian.after_start)] for d in steps]
    print(markdown_table(["kind", "largest dt within 1 %", "first diverging dt",
                          "fastest operator pole p [rad/s] -> 2.785/p [s]",
                          "binding Jacobian mode -> RK4 limit [s], whole run",
                          "same, t >= 0.01 s"], rows, right_from=1))
    print()
    rows = [[d.kind] + [f"{d.jacobian.share_of_run_unstable[f'{dt:g}']:.1%}"
                        for dt in (8e-4, 1e-3, 1.25e-3, 1.6e-3, 2e-3)] for d in steps]
    print(markdown_table(["share of the run where RK4 is locally unstable at sim_dt =", "8e-4",
                          "1e-3", "1.25e-3", "1.6e-3", "2e-3"], rows, right_from=1))
    print()


# ---------------------------------------------------------------------------------------------
# Command line


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The study's options, shared by ``fohflc study step-growth`` and ``python -m``."""
    p.add_argument("--quick", action="store_true",
                   help="no steps beyond 1e-3 s (a smoke run)")
    p.add_argument("--jac-every", type=int, default=20,
                   help="RK4 steps between two Jacobians along the nominal trajectory")
    from fohflc._options import add_output_arguments

    add_output_arguments(p, None, type=Path, overwrite="replace --out if it exists",
                         out_help="write the study's results with their provenance to this "
                                  "JSON file (default: %(default)s = print only)")


def run(args: argparse.Namespace) -> int:
    """Run the study with parsed options; print its tables, write ``--out`` if given."""
    from fohflc_gym.provenance import prepare_out, provenance, write_json

    config = StepGrowthConfig(with_beyond=not args.quick, jac_every=args.jac_every)
    if args.out is not None:  # refused before any work: an existing file without --overwrite
        prepare_out(args.out.parent, [args.out.name], overwrite=args.overwrite)
    t0 = time.perf_counter()
    steps = step_study(config)
    print_steps(steps)
    if args.out is not None:
        write_json(args.out, {"study": STUDY, "config": dataclasses.asdict(config),
                              "step_growth": to_json(steps),
                              "runtime_s": time.perf_counter() - t0,
                              "provenance": provenance(config.conditions())})
        print(f"wrote {args.out}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m fohflc.studies.step_growth [--quick] [--out FILE]``."""
    from fohflc.studies._cli import standalone

    return standalone("step_growth", __doc__, add_arguments, run, argv)


if __name__ == "__main__":
    raise SystemExit(main())
