"""The assumption study: which reading of the paper reproduces its Table 4?

The paper's own Table 4 gains (FOHFLC and IOHFLC) are run on the nominal scenario under the SPEC
defaults — the original design brief's first readings (eq. 1 as printed, ``pi_form="integral"``),
the study's baseline; the project's defaults it led to are in docs/design.md — and under every
alternative the paper leaves open:

- timing: ``continuous`` (default) or ``sampled`` at a ``control_dt``;
- payload profile: staircase (default), ramp, constant;
- coupling of the C-FOFLC: ``cross`` (default) or ``same``;
- realisation of the fractional integral: ``exact-dc`` (default) or ``plain``;
- gravity: ``vertical`` (eq. 1 as printed, default), ``horizontal``, ``joint1`` (g22 = 0);
- Oustaloup band and N;
- RK4 step (every reading is also run at half its step: the SPEC's 1 % rule);
- the form of the FOFLC's PI part (``pi_form``), a reading this study adds:

  ``"integral"`` (SPEC): ``tau = Ku y + Kd I^delta y``;
  ``"literal"``: eqs. 4-5 as printed, ``tau = Ku y + Kd I^delta (Delta y)`` with the incremental
  output ``Delta y = (1 - z^-1)/T y``, i.e. the derivative of ``y``, so
  ``tau = Ku y + Kd D^(1-delta) y``; for IOHFLC (delta = 1) that is ``(Ku + Kd) y``. The
  evaluator builds either form from ``OperatorOptions.pi_form``
  (`fohflc_gym.control.base.ControllerKind.pack`, which `pack_reading` calls): under ``literal``
  the Oustaloup ``s^(1-delta)`` (exactly ``s`` times the exact-dc ``I^delta``) acts on the
  fuzzy output, and for delta = 1 no operator at all. The ``integral`` option has no effect
  under this form.

Layout: `run_readings` and `run_study` (numerics, return rows), the analyses
`link2_analysis`, `loop_analysis` and `table5_check` (numbers, no I/O),
table formatting (``format_*``, on the studies' shared `fohflc.studies._report`), one
plotting function (`plot_link2`) and `run`, the only place that writes files:
``fohflc study assumptions --out docs/results`` or ``python -m fohflc.studies.assumptions --out
docs/results`` (`main`). It refuses to replace its files without ``--overwrite``, before any work
starts, and its JSON carries the run's provenance (`fohflc_gym.provenance`).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple, get_args

import numpy as np

from fohflc.studies._report import markdown_table, number
from fohflc_gym.control import get_kind
from fohflc_gym.control.hybrid import HYBRID_KINDS, IOHFLC_TABLE4, HybridParams
from fohflc_gym.control.kernels import Packed
from fohflc_gym.control.options import COUPLINGS, PI_FORMS, IntegralMode, OperatorOptions
from fohflc_gym.evaluate import BatchResult, run_packed
from fohflc_gym.fractional import FractionalOperator, sos_step
from fohflc_gym.fuzzy import CFOFLC_RULES, FOFLC_RULES, MamdaniFLC, centroid_range
from fohflc_gym.paper_data import lookup, paper_iae
from fohflc_gym.payload import PAYLOAD_KINDS, PayloadSchedule
from fohflc_gym.plant import GRAVITY_MODES, PlantParams, coriolis, friction, gravity, mass_matrix
from fohflc_gym.provenance import json_safe, prepare_out
from fohflc_gym.scenarios import SCENARIOS, Scenario

# The study's subjects are the two controllers with Table 4 gains in the paper (PID has none),
# `HYBRID_KINDS`; their gains are their kinds' (`paper_gains`). The paper's IAE per link [rad s]
# (one source: fohflc_gym/data/paper_iae.csv): Table 4 nominal and Table 5's twelve variations,
# keyed by the project's scenario names.
PAPER_IAE: dict[str, tuple[float, float]] = {
    k: (lookup("nominal", k).iae1, lookup("nominal", k).iae2) for k in HYBRID_KINDS}
PAPER_TABLE5: dict[str, dict[str, tuple[float, float]]] = {
    r.scenario: {k: (lookup(r.scenario, k).iae1, lookup(r.scenario, k).iae2)
                 for k in HYBRID_KINDS}
    for r in paper_iae() if r.table == "Table 5" and r.controller == HYBRID_KINDS[0]}
# Classical RK4 is stable for a real eigenvalue -p when p dt < 2.785 (its real-axis limit).
RK4_REAL_LIMIT = 2.785293563405282
DT_TOLERANCE = 0.01          # SPEC: results move by at most 1 % at half the step
TRACK_LIMIT = 0.1            # rad: a link whose error ever exceeds this does not hold the load
SERIES_DT = 1e-3             # s: sampling of the recorded error series (peak |e|, figure)


# ---------------------------------------------------------------------------------------------
# Readings


@dataclass(frozen=True)
class Reading:
    """One combination of the open assumptions (the defaults are SPEC's)."""

    timing: str = "continuous"
    control_dt: float | None = None
    payload: str = "staircase"
    coupling: str = "cross"
    integral: IntegralMode = "exact-dc"
    gravity: str = "vertical"
    wb: float = 1e-3
    wh: float = 1e3
    n: int = 5
    sim_dt: float = 1e-4
    pi_form: str = "integral"

    def __post_init__(self) -> None:
        if self.pi_form not in PI_FORMS:
            raise ValueError(f"pi_form must be one of {PI_FORMS}, got {self.pi_form!r}")
        if self.payload not in PAYLOAD_KINDS:
            raise ValueError(f"payload must be one of {PAYLOAD_KINDS}, got {self.payload!r}")
        if self.timing == "sampled" and self.control_dt is None:
            object.__setattr__(self, "control_dt", self.sim_dt)
        self.options()  # validates band, n, integral, coupling

    def options(self) -> OperatorOptions:
        return OperatorOptions(wb=self.wb, wh=self.wh, n=self.n, integral=self.integral,
                               coupling=self.coupling, pi_form=self.pi_form)

    def scenario(self, base: Scenario | None = None, sim_dt: float | None = None) -> Scenario:
        """``base`` (nominal by default) with this reading's plant, payload and step."""
        base = SCENARIOS["nominal"] if base is None else base
        return base.replace(plant=dataclasses.replace(base.plant, gravity=self.gravity),
                            payload=PayloadSchedule.from_name(self.payload, base.duration),
                            sim_dt=self.sim_dt if sim_dt is None else sim_dt)

    def replace(self, **changes) -> Reading:
        return dataclasses.replace(self, **changes)

    def changes(self) -> dict:
        """Fields that differ from the SPEC defaults."""
        d = DEFAULT_READING
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)
                if getattr(self, f.name) != getattr(d, f.name)}

    def label(self) -> str:
        ch = self.changes()
        if not ch:
            return "SPEC defaults"
        parts = []
        if "timing" in ch or "control_dt" in ch:
            parts.append(f"sampled @ {self.control_dt:g} s" if self.timing == "sampled"
                         else "continuous")
        if "wb" in ch or "wh" in ch:
            parts.append(f"band [{self.wb:g}, {self.wh:g}]")
        for k in ("payload", "coupling", "integral", "gravity", "n", "sim_dt", "pi_form"):
            if k in ch:
                parts.append(f"N = {self.n}" if k == "n" else
                             f"sim_dt {self.sim_dt:g}" if k == "sim_dt" else f"{k} {ch[k]}")
        return ", ".join(parts)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


DEFAULT_READING = Reading()


def one_at_a_time() -> list[Reading]:
    """Each alternative alone, on top of the SPEC defaults (the default itself first)."""
    d = DEFAULT_READING
    return [
        d,
        d.replace(timing="sampled", control_dt=1e-4),
        d.replace(timing="sampled", control_dt=1e-3),
        d.replace(timing="sampled", control_dt=5e-5, sim_dt=5e-5),
        d.replace(payload="ramp"),
        d.replace(payload="constant"),
        d.replace(coupling="same"),
        d.replace(integral="plain"),
        d.replace(gravity="horizontal"),
        d.replace(gravity="joint1"),
        d.replace(wb=1e-2, wh=1e2),
        d.replace(wb=1e-4, wh=1e4),
        d.replace(n=3),
        d.replace(n=7),
        d.replace(n=7, wb=1e-4, wh=1e4),
        d.replace(wb=1e-5, wh=1e5),   # probe of the RK4 limit: fastest pole ~1e5 rad/s
        d.replace(pi_form="literal"),
    ]


def factorial() -> list[Reading]:
    """gravity x pi_form x coupling x integral x payload (72 readings), SPEC's numerics."""
    out = []
    for g in GRAVITY_MODES:
        for form in PI_FORMS:
            for c in COUPLINGS:
                for i in get_args(IntegralMode):  # INTEGRAL_MODES, typed
                    for p in PAYLOAD_KINDS:
                        out.append(Reading(gravity=g, pi_form=form, coupling=c, integral=i,
                                           payload=p))
    return out


def around(best: Reading) -> list[Reading]:
    """Numerical variations of a reading (timing, band, N) to see whether it is robust."""
    return [best.replace(timing="sampled", control_dt=1e-4),
            best.replace(timing="sampled", control_dt=5e-5, sim_dt=5e-5),
            best.replace(wb=1e-2, wh=1e2), best.replace(wb=1e-4, wh=1e4),
            best.replace(n=3), best.replace(n=7)]


# ---------------------------------------------------------------------------------------------
# Running readings


def literal_operator(delta: float, options: OperatorOptions) -> FractionalOperator | None:
    """``I^delta`` applied to ``dy/dt``: Oustaloup ``s^(1-delta)`` (None: identity, delta = 1)."""
    c = 1.0 - delta
    if c <= 0.0:
        return None
    return FractionalOperator("derivative", c, wb=options.wb, wh=options.wh, n=options.n)


def paper_gains(kind: str) -> HybridParams:
    """The paper's Table 4 gains of ``kind`` (its kind's `paper_params`)."""
    return get_kind(kind).paper()


def pack_reading(kind: str, reading: Reading, params: HybridParams | None = None) -> Packed:
    """The packed controller of ``kind`` (Table 4 gains unless ``params``) under ``reading``."""
    spec = get_kind(kind)
    params = spec.paper() if params is None else params
    # a sampled reading always has its period (__post_init__ fills it in)
    cdt = reading.control_dt if reading.timing == "sampled" else None
    cdt = reading.sim_dt if cdt is None else cdt
    return spec.pack(params, reading.options(), cdt, torque_limit=np.inf)


def operators_of(kind: str, reading: Reading) -> list[tuple[str, FractionalOperator | None]]:
    """The four operators (D^g1, D^g2, and the two in the integral slots) of a reading."""
    P = paper_gains(kind)
    o = reading.options()
    ops: list[tuple[str, FractionalOperator | None]] = [
        ("D^gamma1", FractionalOperator("derivative", P.gamma1, wb=o.wb, wh=o.wh, n=o.n)),
        ("D^gamma2", FractionalOperator("derivative", P.gamma2, wb=o.wb, wh=o.wh, n=o.n))]
    for name, d in (("1", P.delta1), ("2", P.delta2)):
        if reading.pi_form == "literal":
            ops.append((f"D^(1-delta{name})", literal_operator(d, o)))
        else:
            ops.append((f"I^delta{name}",
                        FractionalOperator("integral", d, wb=o.wb, wh=o.wh, n=o.n,
                                           integral=o.integral)))
    return ops


def max_pole_dt(kind: str, reading: Reading, sim_dt: float | None = None) -> float:
    """Fastest operator pole times the RK4 step (continuous timing; stable below 2.785)."""
    dt = reading.sim_dt if sim_dt is None else sim_dt
    pmax = 0.0
    for _, op in operators_of(kind, reading):
        if op is None or op.is_exact_derivative:
            continue
        pmax = max(pmax, float(np.max(op.continuous_sections()[0][:, 2])))
    return pmax * dt


class _Run(NamedTuple):
    """One run of `run_readings`: a kind under a reading at an RK4 step, with its series?"""

    kind: str
    reading: Reading
    sim_dt: float
    series: bool


class _Batch(NamedTuple):
    """What runs share to run as one batch: one kind, one scenario, one timing, one step."""

    kind: str
    gravity: str
    payload: str
    timing: str
    control_dt: float | None
    sim_dt: float
    series: bool

    @classmethod
    def of(cls, run: _Run) -> _Batch:
        r = run.reading
        return cls(run.kind, r.gravity, r.payload, r.timing, r.control_dt, run.sim_dt,
                   run.series)


class _Result(NamedTuple):
    """Where a run's numbers are: its batch's result and its row in it."""

    out: BatchResult
    row: int


def run_readings(readings: Sequence[Reading], kinds: Sequence[str] = HYBRID_KINDS,
                 base: Scenario | None = None, dt_check: bool = True,
                 series_dt: float = SERIES_DT, progress: Callable | None = None,
                 keep_series: bool = False) -> list[dict]:
    """Run every (reading, kind) with the Table 4 gains; one row per pair.

    Readings sharing a scenario and timing run as one batch (parallel over cores). With
    ``dt_check`` each is also run at half its RK4 step (control period unchanged).

    Parameters
    ----------
    progress
        called with the number of runs just finished (e.g. ``tqdm.update``)
    keep_series
        keep ``t``, ``e``, ``tau`` arrays in the rows (not JSON-ready)

    Returns
    -------
    list[dict]
        rows, dicts with ``reading`` (dict), ``label``, ``kind``, ``iae``, ``paper_iae``,
        ``ratio``, ``peak_torque``, ``peak_error``, ``diverged``, ``t_end``, ``stable``,
        ``holds``, ``pmax_dt`` and, with ``dt_check``, ``iae_half_dt``, ``dt_change``, ``dt_ok``
    """
    readings = list(dict.fromkeys(readings))
    runs: list[_Run] = []
    for r in readings:
        for k in kinds:
            runs.append(_Run(k, r, r.sim_dt, True))
            if dt_check:
                runs.append(_Run(k, r, r.sim_dt / 2, False))
    batches: dict[_Batch, list[_Run]] = {}
    for run in runs:
        batches.setdefault(_Batch.of(run), []).append(run)
    res: dict[tuple[str, Reading, float], _Result] = {}
    for batch, members in batches.items():
        r0 = members[0].reading
        sc = r0.scenario(base, sim_dt=batch.sim_dt)
        packed = [pack_reading(batch.kind, m.reading.replace(sim_dt=batch.sim_dt))
                  for m in members]
        # The paper's world: an unlimited actuator (run_packed's default clips at 20 N m).
        out = run_packed(packed, sc, r0.timing, r0.control_dt, torque_limit=np.inf,
                         return_series=batch.series,
                         series_dt=series_dt if batch.series else None)
        for i, m in enumerate(members):
            res[(m.kind, m.reading, m.sim_dt)] = _Result(out, i)
        if progress is not None:
            progress(len(members))
    rows = []
    for r in readings:
        for k in kinds:
            out, i = res[(k, r, r.sim_dt)]
            assert out.e is not None and out.tau is not None  # its batch asked for series
            iae = out.iae[i]
            paper = np.array(PAPER_IAE[k])
            peak_e = np.nanmax(np.abs(out.e[i]), axis=0)
            row = {
                "reading": r.to_dict(), "label": r.label(), "kind": k,
                "iae": iae.tolist(), "paper_iae": paper.tolist(),
                "ratio": (iae / paper).tolist(),
                "peak_torque": out.peak_torque[i].tolist(), "peak_error": peak_e.tolist(),
                "diverged": bool(out.diverged[i]), "t_end": float(out.t_end[i]),
                "pmax_dt": max_pole_dt(k, r) if r.timing == "continuous" else None,
            }
            row["stable"] = not row["diverged"]
            row["holds"] = bool(row["stable"] and np.all(peak_e < TRACK_LIMIT))
            if dt_check:
                o2, j = res[(k, r, r.sim_dt / 2)]
                half = o2.iae[j]
                row["iae_half_dt"] = half.tolist()
                both_ok = not (o2.diverged[j] or out.diverged[i])
                change = np.abs(half - iae) / np.abs(iae) if both_ok else np.full(2, np.inf)
                row["dt_change"] = change.tolist()
                row["dt_ok"] = bool(np.all(change <= DT_TOLERANCE))
            if keep_series:
                row["series"] = {"t": out.t, "e": out.e[i], "tau": out.tau[i]}
            rows.append(row)
    return rows


def score(rows: Iterable[dict]) -> float:
    """Worst |log10(IAE / paper)| over the rows' links (inf if any row is unstable)."""
    worst = 0.0
    for row in rows:
        if not row["stable"]:
            return math.inf
        worst = max(worst, max(abs(math.log10(x)) for x in row["ratio"]))
    return worst


def by_reading(rows: Iterable[dict]) -> dict[Reading, dict[str, dict]]:
    out: dict = {}
    for row in rows:
        out.setdefault(Reading(**row["reading"]), {})[row["kind"]] = row
    return out


def rms_log_ratio(rows: Iterable[dict]) -> float:
    v = [math.log10(x) for row in rows for x in row["ratio"]]
    return math.sqrt(sum(t * t for t in v) / len(v)) if v else math.inf


def best_reading(rows: Sequence[dict], tolerance: float = 0.02) -> Reading:
    """The reading whose worst link (over both controllers) is closest to Table 4.

    Readings whose worst |log10 ratio| is within ``tolerance`` (0.02: about 5 %) of the best
    count as equally good; among them the one with the fewest changes from the SPEC defaults
    wins, then the smallest RMS log ratio, then the earliest.
    """
    table = by_reading(rows)
    best = min(score(k.values()) for k in table.values())
    cands = [(len(r.changes()), rms_log_ratio(k.values()), i, r)
             for i, (r, k) in enumerate(table.items())
             if score(k.values()) <= best + tolerance]
    return min(cands)[3]


def key_readings(best: Reading) -> list[Reading]:
    """The combinations the report discusses (all from the factorial), best first."""
    d = DEFAULT_READING
    j1, lit = d.replace(gravity="joint1"), d.replace(pi_form="literal")
    jl = j1.replace(pi_form="literal")
    out = [best, d, j1, lit, jl, d.replace(gravity="horizontal", pi_form="literal"),
           j1.replace(coupling="same"), j1.replace(integral="plain"),
           jl.replace(coupling="same"), jl.replace(integral="plain"),
           jl.replace(payload="ramp"), jl.replace(payload="constant"),
           lit.replace(payload="ramp"), lit.replace(payload="constant")]
    return list(dict.fromkeys(out))


def run_study(base: Scenario | None = None, kinds: Sequence[str] = HYBRID_KINDS,
              stage1: Sequence[Reading] | None = None, dt_check: bool = True,
              progress: Callable | None = None) -> dict:
    """Stage 1: one-at-a-time and the factorial; stage 2: numerics around the best reading.

    Returns
    -------
    dict
        ``{"rows": [...], "groups": {label: [reading dicts]}, "best": reading dict}``
    """
    oat = one_at_a_time() if stage1 is None else list(stage1)
    fac = factorial() if stage1 is None else []
    rows = run_readings(oat + fac, kinds, base, dt_check, progress=progress)
    best = best_reading(rows)
    extra = [r for r in around(best) if r not in set(oat + fac)]
    rows += run_readings(extra, kinds, base, dt_check, progress=progress)
    return {"rows": rows, "best": best.to_dict(),
            "groups": {"one-at-a-time": [r.to_dict() for r in oat],
                       "factorial": [r.to_dict() for r in fac],
                       "around-best": [r.to_dict() for r in around(best)]}}


def n_runs(kinds: Sequence[str] = HYBRID_KINDS, dt_check: bool = True) -> int:
    """Number of runs of the full `run_study` (for a progress bar)."""
    n = len(dict.fromkeys(one_at_a_time() + factorial())) + len(around(DEFAULT_READING))
    return n * len(kinds) * (2 if dt_check else 1)


# ---------------------------------------------------------------------------------------------
# Link-2 analysis: what the gains can deliver against what the reference demands


def reference_demand(gravity_mode: str = "vertical", payload: str = "staircase",
                     dt: float = 1e-3, scenario: Scenario | None = None) -> dict:
    """Inverse dynamics along the reference: the torque eq. 1 needs for perfect tracking.

    Returns
    -------
    dict
        ``t`` and, each (T, 2) [N m], ``inertial`` (M qdd), ``coriolis``, ``friction``,
        ``gravity`` and ``total``
    """
    sc = Reading(gravity=gravity_mode, payload=payload).scenario(scenario)
    t = np.arange(0.0, sc.duration + dt / 2, dt)
    q, qd, qdd = sc.trajectory(t)
    mo = sc.payload(t)
    pp = sc.plant_params()
    inert = np.einsum("tij,tj->ti", mass_matrix(q, pp, mo), qdd)
    parts = {"inertial": inert, "coriolis": coriolis(q, qd, pp, mo),
             "friction": friction(qd, pp), "gravity": gravity(q, pp, mo)}
    parts["total"] = sum(parts.values())
    parts["t"] = t
    return parts


def _foflc_inverse():
    """Inverse of the FOFLC along x2 = 0: y -> x1 (odd, monotone on [0, ymax])."""
    x = np.linspace(0.0, 1.0, 20001)
    y = MamdaniFLC(FOFLC_RULES)(x, np.zeros_like(x))
    if np.any(np.diff(y) < 0):
        raise RuntimeError("FOFLC(x, 0) is not monotone; the quasi-static inverse is undefined")
    return lambda v: np.sign(v) * np.interp(np.abs(v), y, x)


def fuzzy_output_needed(tau: np.ndarray, Ku: float, Kd: float,
                        op: FractionalOperator | None, dt: float) -> np.ndarray:
    """The FOFLC output y(t) that makes ``Ku y + Kd op[y]`` equal ``tau`` (quasi-static).

    Solved sample by sample on the operator's Tustin realisation at ``dt``: the operator's
    output is ``h0 y_k + s_k`` (feed-through plus the response of its state), so
    ``y_k = (tau_k - Kd s_k) / (Ku + Kd h0)``. ``op=None`` is the identity.
    """
    if op is None:
        return tau / (Ku + Kd)
    sos = op.sos(dt)
    z = np.zeros((len(sos), 2))
    h0 = float(np.prod(sos[:, 0]))
    y = np.empty_like(tau)
    for k in range(len(tau)):
        s_k = sos_step(0.0, sos, z.copy())
        y[k] = (tau[k] - Kd * s_k) / (Ku + Kd * h0)
        sos_step(y[k], sos, z)
    return y


def _torque_path_op(kind: str, pi_form: str, options: OperatorOptions):
    P = paper_gains(kind)
    if pi_form == "literal":
        return literal_operator(P.delta2, options)
    return FractionalOperator("integral", P.delta2, wb=options.wb, wh=options.wh, n=options.n,
                              integral=options.integral)


def quasi_static_link2(kind: str, pi_form: str, gravity_mode: str, payload: str = "staircase",
                       dt: float = 1e-3, options: OperatorOptions | None = None,
                       return_series: bool = False) -> dict:
    """Link-2 error needed to produce the reference's torque demand through FOFLC2 alone.

    Neglects the C-FOFLC (it reads the tiny link-1 error) and the rate input of FOFLC2
    (``Kr4 D^gamma2 e2`` is small along a slow error), so ``tau2 = Ku4 y + Kd2 op[y]`` with
    ``y = F7(Kp4 e2, 0)``: ``e2 = F7^-1(y) / Kp4``, ``y`` clipped to the FOFLC's range.
    """
    options = options or OperatorOptions()
    P = paper_gains(kind)
    dem = reference_demand(gravity_mode, payload, dt)
    y = fuzzy_output_needed(dem["total"][:, 1], P.Ku4, P.Kd2,
                            _torque_path_op(kind, pi_form, options), dt)
    ymax = centroid_range(7)[1]
    e2 = _foflc_inverse()(np.clip(y, -ymax, ymax)) / P.Kp4
    return {"kind": kind, "pi_form": pi_form, "gravity": gravity_mode, "payload": payload,
            "max_abs_y_needed": float(np.max(np.abs(y))), "y_max": ymax,
            "saturated_fraction": float(np.mean(np.abs(y) > ymax)),
            "iae2_quasi_static": float(np.trapezoid(np.abs(e2), dem["t"])),
            "peak_e2_quasi_static": float(np.max(np.abs(e2))),
            **({"t": dem["t"], "e2": e2, "y": y} if return_series else {})}


def link2_capacity(kind: str, options: OperatorOptions | None = None,
                   hold_times: Sequence[float] = (0.1, 1.0, 2.0), dt: float = 1e-3) -> dict:
    """What FOFLC2 and C-FOFLC2 of the Table 4 gains can deliver on link 2 [N m].

    ``Ku4 ymax7`` and ``Ku3 ymax3`` bound the proportional paths; the integral path grows: its
    torque after the FOFLC output is held at ``ymax7`` for ``t`` seconds is
    ``Kd2 ymax7 (I^delta2 step)(t)``; the literal form's ``Kd2 ymax7 (D^(1-delta2) step)(t)``.
    """
    options = options or OperatorOptions()
    P = paper_gains(kind)
    y7, y3 = centroid_range(7)[1], centroid_range(3)[1]
    out = {"kind": kind, "Ku4": P.Ku4, "Kd2": P.Kd2, "Ku3": P.Ku3, "Kp4": P.Kp4, "Kr4": P.Kr4,
           "delta2": P.delta2, "y_max_foflc": y7, "y_max_cfoflc": y3,
           "foflc_proportional_max": P.Ku4 * y7, "cfoflc_max": P.Ku3 * y3,
           "error_to_saturate_foflc2": 1.0 / P.Kp4, "hold_times": list(hold_times)}
    n = int(round(max(hold_times) / dt)) + 1
    tt = np.arange(n) * dt
    for form in PI_FORMS:
        op = _torque_path_op(kind, form, options)
        step = np.ones(n) if op is None else op.simulate(np.ones(n), dt, "continuous")
        out[f"{form}_path_after_hold"] = [float(P.Kd2 * y7 * np.interp(h, tt, step))
                                          for h in hold_times]
        # Maximum rate of the integral path (integer integral): Kd2 ymax per second.
    out["integral_path_max_rate_integer"] = P.Kd2 * y7 if P.delta2 == 1.0 else None
    return out


def demand_summary(gravity_mode: str, payload: str = "staircase", dt: float = 1e-3) -> dict:
    """Peaks of the link-2 demand components and of its rate (outside the jumps)."""
    d = reference_demand(gravity_mode, payload, dt)
    rate = np.abs(np.diff(d["total"][:, 1])) / dt
    return {"gravity": gravity_mode, "payload": payload,
            **{f"peak_{k}": float(np.max(np.abs(d[k][:, 1])))
               for k in ("inertial", "coriolis", "friction", "gravity", "total")},
            "rate_median": float(np.median(rate)), "rate_p95": float(np.percentile(rate, 95)),
            "peak_total_link1": float(np.max(np.abs(d["total"][:, 0])))}


def link2_analysis(options: OperatorOptions | None = None) -> dict:
    """Torque budget and quasi-static error of link 2 for both controllers and readings."""
    qs = [quasi_static_link2(k, f, g, options=options)
          for k in HYBRID_KINDS for f in PI_FORMS for g in ("vertical", "joint1")]
    return {"capacity": [link2_capacity(k, options) for k in HYBRID_KINDS],
            "demand": [demand_summary(g) for g in ("vertical", "joint1")],
            "quasi_static": qs}


# ---------------------------------------------------------------------------------------------
# Linearised loops: why IOHFLC's link 2 oscillates and why sampled timing fails on link 1


def fuzzy_slopes() -> dict:
    """FOFLC(x, 0)/x at the origin and its secant over the mid range (both inputs alike)."""
    F = MamdaniFLC(FOFLC_RULES)
    C = MamdaniFLC(CFOFLC_RULES)
    xs = np.array([1e-4, 0.1, 0.3, 0.5])
    return {"x": xs.tolist(), "foflc": (F(xs, 0 * xs) / xs).tolist(),
            "cfoflc": (C(xs, 0 * xs) / xs).tolist()}


def _link_inertia(link: int, payload: float, free_other: bool, theta2: np.ndarray) -> np.ndarray:
    M = mass_matrix(np.stack([np.zeros_like(theta2), theta2], -1), PlantParams(), payload)
    if link == 2:
        return M[:, 1, 1]
    return M[:, 0, 0] - M[:, 0, 1] ** 2 / M[:, 1, 1] if free_other else M[:, 0, 0]


def loop_analysis(slopes: Sequence[float] = (1.5, 1.0)) -> dict:
    """Decoupled, linearised joint loops (fuzzy surface replaced by a slope k per input).

    Link 2 of IOHFLC, ``J s^2 + b s`` under ``tau = Ku y + Kd int y``, ``y = k (Kp e + Kr e')``,
    is the PID ``P = k (Ku Kp + Kd Kr)``, ``D = k Ku Kr``, ``I = k Kd Kp``: Routh asks
    ``(b + D) P > J I``. The literal form is the PD ``(Ku + Kd) k (Kp e + Kr e')``.
    Link 1 of FOHFLC (gamma1 = 1e-4, so ``D^gamma1 e ~ e``): a stiffness
    ``K = k Ku1 (Kp1 + Kr1)`` against friction b11 only; sampled timing (ZOH at T) is checked by
    the spectral radius of the discretised loop.
    """
    from scipy.signal import cont2discrete

    pp = PlantParams()
    th2 = np.linspace(0.0, 4.0, 401)
    out: dict[str, list[dict]] = {"link2_iohflc": [], "link1": []}
    P = IOHFLC_TABLE4
    for k in slopes:
        for mo in (0.56699, 0.14174):
            J = float(_link_inertia(2, mo, False, th2)[0])
            b = pp.b21
            Pg, D, Ig = k * (P.Ku4 * P.Kp4 + P.Kd2 * P.Kr4), k * P.Ku4 * P.Kr4, k * P.Kd2 * P.Kp4
            Kl, Dl = k * (P.Ku4 + P.Kd2) * P.Kp4, k * (P.Ku4 + P.Kd2) * P.Kr4
            out["link2_iohflc"].append({
                "slope": k, "payload": mo, "J": J, "b": b,
                "integral_form": {"P": Pg, "D": D, "I": Ig, "routh_lhs": (b + D) * Pg,
                                  "routh_rhs": J * Ig, "stable": (b + D) * Pg > J * Ig,
                                  "poles": [[float(z.real), float(z.imag)]
                                            for z in np.roots([J, b + D, Pg, Ig])]},
                "literal_form": {"P": Kl, "D": Dl, "omega_n": math.sqrt(Kl / J),
                                 "zeta": (b + Dl) / (2 * math.sqrt(Kl * J)), "stable": True}})
    for kind in HYBRID_KINDS:
        G = paper_gains(kind)
        for k in slopes:
            K = k * G.Ku1 * (G.Kp1 + (G.Kr1 if G.gamma1 < 0.5 else 0.0))
            Dd = k * G.Ku1 * G.Kr1 if G.gamma1 >= 0.5 else 0.0
            Js = _link_inertia(1, 0.56699, True, th2)
            J = float(np.min(Js))
            w = math.sqrt(K / J)
            zoh: dict[str, float] = {}
            row = {"kind": kind, "slope": k, "K": K, "D": Dd, "J_min": J,
                   "J_max": float(np.max(Js)), "omega_n": w,
                   "zeta": (pp.b11 + Dd) / (2 * math.sqrt(K * J)), "zoh": zoh}
            A = np.array([[0.0, 1.0], [0.0, -pp.b11 / J]])
            B = np.array([[0.0], [1.0 / J]])
            for T in (1e-3, 1e-4, 5e-5, 2e-5, 1e-5):
                Ad, Bd, *_ = cont2discrete((A, B, np.eye(2), np.zeros((2, 1))), T, "zoh")
                # Sampled timing feeds back the error and the measured rate at the sample.
                rho = float(np.max(np.abs(np.linalg.eigvals(Ad - Bd @ np.array([[K, Dd]])))))
                zoh[f"{T:g}"] = rho
            out["link1"].append(row)
    return out


# ---------------------------------------------------------------------------------------------
# Paper Table 5 as a discriminating check


def table5_check(readings: Sequence[Reading], kinds: Sequence[str] = HYBRID_KINDS,
                 progress: Callable | None = None) -> list[dict]:
    """IAE change (%) from nominal for the 12 Table 5 scenarios, ours next to the paper's.

    Returns
    -------
    list[dict]
        one row per (reading, kind): ``changes`` {scenario: {"ours": [l1, l2],
        "paper": [l1, l2]}} and ``rms_difference`` (percentage points, over 12 x 2 values)
    """
    out = []
    names = list(PAPER_TABLE5)
    for r in readings:
        for kind in kinds:
            nom_sc = r.scenario()
            packed = [pack_reading(kind, r)]
            base = run_packed(packed, nom_sc, r.timing, r.control_dt,
                              torque_limit=np.inf).iae[0]
            ch, diffs = {}, []
            for name in names:
                sc = r.scenario(SCENARIOS[name])
                iae = run_packed(packed, sc, r.timing, r.control_dt, torque_limit=np.inf).iae[0]
                ours = 100.0 * (iae / base - 1.0)
                paper = 100.0 * (np.array(PAPER_TABLE5[name][kind]) / PAPER_IAE[kind] - 1.0)
                ch[name] = {"ours": ours.tolist(), "paper": paper.tolist()}
                diffs += list(ours - paper)
            if progress is not None:
                progress(len(names) + 1)
            out.append({"reading": r.to_dict(), "label": r.label(), "kind": kind,
                        "changes": ch, "rms_difference": float(np.sqrt(np.mean(np.square(diffs))))})
    return out


# ---------------------------------------------------------------------------------------------
# Formatting (markdown)


def format_table(rows: Sequence[dict], readings: Sequence[Reading] | None = None) -> str:
    """One line per reading, both controllers side by side (ratio = ours / paper Table 4)."""
    table = by_reading(rows)
    order = list(table) if readings is None else [r for r in readings if r in table]
    head = ["#", "reading", "FOHFLC IAE1 (x paper)", "FOHFLC IAE2 (x paper)",
            "F peak tau1, tau2 [N m]", "F peak e2 [rad]", "F ok", "IOHFLC IAE1 (x paper)",
            "IOHFLC IAE2 (x paper)", "I peak tau1, tau2 [N m]", "I peak e2 [rad]", "I ok",
            "max change at dt/2"]
    lines = []
    for i, r in enumerate(order, 1):
        cells = [str(i), r.label()]
        dts = []
        for k in HYBRID_KINDS:
            row = table[r].get(k)
            if row is None:
                cells += ["-"] * 5
                continue
            a, q = row["iae"], row["ratio"]
            cells += [f"{number(a[0])} ({number(q[0], 2)})", f"{number(a[1])} ({number(q[1], 2)})",
                      f"{number(row['peak_torque'][0])}, {number(row['peak_torque'][1])}",
                      number(row["peak_error"][1], 2), _ok(row)]
            if "dt_change" in row:
                dts.append(max(float(v) for v in row["dt_change"]))
        cells.append(f"{100 * max(dts):.2g} %" if dts else "-")
        lines.append(cells)
    return markdown_table(head, lines)


def _ok(row: dict) -> str:
    if not row["stable"]:
        why = ""
        if row.get("pmax_dt") is not None and row["pmax_dt"] > RK4_REAL_LIMIT:
            why = ", numerical"
        return f"diverged at {row['t_end']:.2g} s{why}"
    return "yes" if row["holds"] else "oscillates/drifts"


def format_table5(rows: Sequence[dict], scen: Sequence[str] = ("m1-5%", "m1+5%", "m2+5%",
                                                                 "b21-5%", "b21+5%")) -> str:
    head = ["reading", "kind", *(f"{s} link1 / link2" for s in scen), "RMS diff (all 12 x 2)"]
    lines = []
    paper_done = set()
    for row in rows:
        if row["kind"] not in paper_done:
            paper_done.add(row["kind"])
            cells = ["paper Table 5", row["kind"]]
            for s in scen:
                p = row["changes"][s]["paper"]
                cells.append(f"{p[0]:+.1f} / {p[1]:+.1f}")
            lines.append(cells + ["0"])
    for row in rows:
        cells = [row["label"], row["kind"]]
        for s in scen:
            o = row["changes"][s]["ours"]
            cells.append(f"{o[0]:+.1f} / {o[1]:+.1f}")
        cells.append(f"{row['rms_difference']:.2f}")
        lines.append(cells)
    return markdown_table(head, lines)


def format_link2(an: dict, rows: Sequence[dict] | None = None) -> str:
    capacity = markdown_table(
        ["kind", "Ku4*ymax [N m]", "Ku3*ymax3 [N m]",
         "error e2 that saturates FOFLC2 (1/Kp4) [rad]",
         "integral path after 0.1 / 1 / 2 s at ymax [N m]",
         "literal path after 0.1 / 1 / 2 s [N m]"],
        [[c["kind"], number(c["foflc_proportional_max"]), number(c["cfoflc_max"]),
          number(c["error_to_saturate_foflc2"]),
          " / ".join(number(v) for v in c["integral_path_after_hold"]),
          " / ".join(number(v) for v in c["literal_path_after_hold"])] for c in an["capacity"]])
    demand = markdown_table(
        ["gravity", "peak inertial", "peak Coriolis", "peak friction", "peak gravity",
         "peak total", "median / 95th pct rate [N m/s]"],
        [[d["gravity"], number(d["peak_inertial"]), number(d["peak_coriolis"]),
          number(d["peak_friction"]), number(d["peak_gravity"]), number(d["peak_total"]),
          f"{number(d['rate_median'])} / {number(d['rate_p95'])}"] for d in an["demand"]])
    table = by_reading(rows) if rows is not None else {}
    qs = []
    for q in an["quasi_static"]:
        r = DEFAULT_READING.replace(gravity=q["gravity"], pi_form=q["pi_form"])
        sim = table.get(r, {}).get(q["kind"])
        qs.append([q["kind"], q["pi_form"], q["gravity"], number(q["max_abs_y_needed"]),
                   f"{100 * q['saturated_fraction']:.1f} %", number(q["iae2_quasi_static"]),
                   number(sim["iae"][1]) if sim else "-", number(PAPER_IAE[q["kind"]][1])])
    quasi = markdown_table(["kind", "PI form", "gravity", "max abs y needed (ymax 0.889)",
                            "time saturated", "quasi-static IAE2", "simulated IAE2",
                            "paper IAE2"], qs)
    return "\n\n".join([capacity, demand, quasi])


def format_loops(loops: dict) -> str:
    link2 = []
    for r in loops["link2_iohflc"]:
        f, lit = r["integral_form"], r["literal_form"]
        bad = [f"{re:.3g} +- {abs(im):.3g}j" for re, im in f["poles"] if re > 0 and im >= 0]
        link2.append([f"{r['slope']:g}", f"{r['payload']:g}", number(r["J"]),
                      f"{number(f['P'])}, {number(f['I'])}", f"{number(f['routh_lhs'])} vs "
                      f"{number(f['routh_rhs'])}", ", ".join(bad) or "none",
                      f"{number(lit['P'])}, {number(lit['omega_n'])}, {number(lit['zeta'], 2)}"])
    first = loops["link1"][0]
    Ts = list(first["zoh"])
    link1 = [[r["kind"], f"{r['slope']:g}", number(r["K"]), number(r["omega_n"]),
              number(r["zeta"], 2), *(f"{r['zoh'][T]:.6f}" for T in Ts)] for r in loops["link1"]]
    return "\n\n".join([
        markdown_table(["slope k", "payload [kg]", "J22 [kg m^2]",
                        "SPEC form: P, I [N m/rad, N m/(rad s)]", "Routh (b+D)P vs J I",
                        "unstable poles [1/s]", "literal form: P [N m/rad], omega_n [rad/s], "
                        "zeta"], link2),
        markdown_table(["kind", "slope k", "K [N m/rad]",
                        f"omega_n [rad/s] (J from {number(first['J_min'])} to "
                        f"{number(first['J_max'])})", "zeta",
                        *(f"ZOH spectral radius at T = {T} s" for T in Ts)], link1)])


def format_report(result: dict) -> str:
    """All tables of the report from `main`'s JSON (or its in-memory dict)."""
    rows = result["rows"]
    best = Reading(**result["best"])
    groups = {k: [Reading(**d) for d in v] for k, v in result["groups"].items()}
    parts = [
        "### One alternative at a time\n\n" + format_table(rows, groups["one-at-a-time"]),
        "### Key combinations\n\n" + format_table(rows, key_readings(best)),
        f"### Numerical variations around the best reading ({best.label()})\n\n"
        + format_table(rows, [best] + groups["around-best"]),
        "### Table 5 check: IAE change (%) from nominal\n\n" + format_table5(result["table5"]),
        "### Link 2 budget\n\n" + format_link2(result["link2"], rows),
        "### Linearised loops\n\n" + format_loops(result["loops"]),
        "### Full factorial\n\n" + format_table(rows, groups["factorial"]),
    ]
    return "\n\n".join(parts) + "\n"


# ---------------------------------------------------------------------------------------------
# Figure (kept apart from the numerics)


class Curve(NamedTuple):
    """A simulated link-2 run: times [s], error e2 [rad], torque tau2 [N m]."""

    t: np.ndarray
    e2: np.ndarray
    tau2: np.ndarray


class QuasiStaticCurve(NamedTuple):
    """The quasi-static link-2 error of `quasi_static_link2` (times [s], e2 [rad]) and the
    label of the simulated `Curve` to draw beside it."""

    t: np.ndarray
    e2: np.ndarray
    simulated: str


def plot_link2(curves: dict[str, Curve], demand: dict, quasi_static: dict[str, QuasiStaticCurve],
               path: str | Path) -> Path:
    """Link-2 errors and torques of chosen readings, the link-2 demand, and the quasi-static
    error next to the simulated one (one PNG).

    Parameters
    ----------
    curves
        label -> `Curve` from the simulation
    demand
        gravity mode -> `reference_demand` output
    quasi_static
        label -> `QuasiStaticCurve`
    """
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    fig = Figure(figsize=(13, 8), layout="constrained")
    ax = fig.subplots(2, 2)
    for label, (t, e2, tau2) in curves.items():
        ax[0, 0].semilogy(t, np.abs(e2) + 1e-12, lw=0.8, label=label)
        ax[0, 1].plot(t, tau2, lw=0.8, label=label)
    for g, d in demand.items():
        ax[0, 1].plot(d["t"], d["total"][:, 1], "k--" if g == "vertical" else "k:", lw=1.2,
                      label=f"demand ({g})")
    d = demand.get("vertical", next(iter(demand.values())))
    for part in ("inertial", "coriolis", "friction", "gravity"):
        ax[1, 0].plot(d["t"], d[part][:, 1], lw=1, label=part)
    ax[1, 0].plot(d["t"], d["total"][:, 1], "k--", lw=1, label="total (vertical)")
    if "joint1" in demand:
        ax[1, 0].plot(demand["joint1"]["t"], demand["joint1"]["total"][:, 1], "k:", lw=1,
                      label="total (joint1: g22 = 0)")
    for label, (t, e2, sim_label) in quasi_static.items():
        line = ax[1, 1].plot(t, e2, lw=2, alpha=0.5, label=f"quasi-static: {label}")[0]
        ts, es, _ = curves[sim_label]
        ax[1, 1].plot(ts, es, lw=0.8, color=line.get_color(), label=f"simulated: {sim_label}")
    ax[0, 0].set(title="|e2(t)| [rad]", xlabel="t [s]", ylim=(1e-7, 10))
    ax[0, 1].set(title="link-2 torque [N m]", xlabel="t [s]", ylim=(-2, 2))
    ax[1, 0].set(title="link-2 torque demand along the reference [N m]", xlabel="t [s]")
    ax[1, 1].set(title="e2(t) [rad]: F7^-1(y needed)/Kp4 vs simulation", xlabel="t [s]")
    for a in ax.flat:
        a.legend(fontsize=7)
        a.grid(alpha=0.3)
    path = Path(path)
    fig.savefig(path, dpi=110)
    return path


# ---------------------------------------------------------------------------------------------
# Command line


@dataclass(frozen=True)
class StudyConfig:
    """What one run of the study does and where it writes (from the command line).

    Parameters
    ----------
    out : Path
        The output folder (``assumptions.json``, ``assumptions_link2.png``).
    dt_check : bool
        Also run every reading at half its RK4 step.
    plot : bool
        Draw the link-2 figure.
    markdown : Path, optional
        Write the report's tables to this file (None: print them).
    overwrite : bool
        Replace files of an earlier run.
    """

    out: Path
    dt_check: bool = True
    plot: bool = True
    markdown: Path | None = None
    overwrite: bool = False

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> StudyConfig:
        return cls(Path(args.out), not args.no_dt_check, not args.no_plot,
                   None if args.markdown is None else Path(args.markdown), args.overwrite)

    def files(self) -> list[str]:
        """The files it writes into `out`."""
        return ["assumptions.json"] + (["assumptions_link2.png"] if self.plot else [])

    def prepare(self) -> None:
        """Refuse, before any work, files it would replace without `overwrite` or a folder of
        another study; make the folders (`fohflc.studies.toolkit.StudyFolder`)."""
        from fohflc.studies.toolkit import StudyFolder

        # no folder lock: its default --out is docs/results, which holds every other study
        StudyFolder(self.out, "assumptions", self.files(), overwrite=self.overwrite,
                    record="assumptions.json", shared=True, resumable=False).open()
        if self.markdown is not None:
            prepare_out(self.markdown.parent, [self.markdown.name], self.overwrite)

    def conditions(self) -> dict:
        """The run's conditions, for its provenance."""
        return {"torque_limit": math.inf, "base_scenario": SCENARIOS["nominal"].to_dict(),
                "default_reading": DEFAULT_READING.to_dict(), "kinds": list(HYBRID_KINDS),
                "dt_check": self.dt_check, "dt_tolerance": DT_TOLERANCE,
                "track_limit_rad": TRACK_LIMIT, "series_dt": SERIES_DT,
                "rk4_real_limit": RK4_REAL_LIMIT}


def add_arguments(ap: argparse.ArgumentParser) -> None:
    """The study's options, shared by ``fohflc study assumptions`` and ``python -m``."""
    from fohflc._options import add_output_arguments

    add_output_arguments(ap, "docs/results",
                         overwrite="replace the files of an earlier run in --out (and "
                                   "--markdown)")
    ap.add_argument("--no-plot", action="store_true", help="skip the PNG figure")
    ap.add_argument("--no-dt-check", action="store_true", help="skip the runs at dt/2")
    ap.add_argument("--markdown", default=None,
                    help="write the report's tables to this file (default: %(default)s = print "
                         "them)")


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m fohflc.studies.assumptions [--out DIR] ...``."""
    from fohflc.studies._cli import standalone

    return standalone("assumptions", __doc__, add_arguments, run, argv)


def run(args: argparse.Namespace) -> int:
    """Run the whole study with parsed options; write JSON (with its provenance), figure and
    report."""
    from tqdm.auto import tqdm

    from fohflc_gym.provenance import provenance, write_json

    cfg = StudyConfig.from_args(args)
    cfg.prepare()
    t0 = time.perf_counter()
    with tqdm(total=n_runs(dt_check=cfg.dt_check), desc="assumption study", unit="run") as bar:
        study = run_study(dt_check=cfg.dt_check, progress=bar.update)
        bar.total = bar.n  # stage 2 skips readings already run in stage 1
        bar.refresh()
    best = Reading(**study["best"])
    t_study = time.perf_counter() - t0
    d = DEFAULT_READING
    t5_readings = list(dict.fromkeys([d, d.replace(gravity="joint1"), d.replace(pi_form="literal"),
                                      d.replace(gravity="joint1", pi_form="literal"), best]))
    with tqdm(total=len(t5_readings) * len(HYBRID_KINDS) * 13, desc="Table 5 check",
              unit="run") as bar:
        t5 = table5_check(t5_readings, progress=bar.update)
    an = link2_analysis()
    loops = loop_analysis()
    slopes = fuzzy_slopes()
    elapsed = time.perf_counter() - t0
    cli = getattr(args, "cli_argv", None)
    result = {
        "meta": {"runtime_s": elapsed, "study_runtime_s": t_study, "paper_iae": PAPER_IAE},
        **study, "table5": t5, "link2": an, "loops": loops, "fuzzy_slopes": slopes,
        "provenance": provenance(cfg.conditions(), argv=["fohflc", *cli] if cli else None)}
    path = write_json(cfg.out / "assumptions.json", result, indent=1)
    if cfg.plot:
        picks = [d, d.replace(gravity="joint1"), d.replace(gravity="joint1", pi_form="literal")]
        rows = run_readings(list(dict.fromkeys(picks)), dt_check=False, keep_series=True)
        curves = {f"{row['kind']}: {row['label']}": Curve(
            row["series"]["t"], row["series"]["e"][:, 1], row["series"]["tau"][:, 1])
            for row in rows}
        jl = d.replace(gravity="joint1", pi_form="literal")
        qs = {}
        for k in HYBRID_KINDS:
            q = quasi_static_link2(k, "literal", "joint1", return_series=True)
            qs[f"{k}: {jl.label()}"] = QuasiStaticCurve(q["t"], q["e2"], f"{k}: {jl.label()}")
        plot_link2(curves, {g: reference_demand(g) for g in ("vertical", "joint1")}, qs,
                   cfg.out / "assumptions_link2.png")
    report = format_report(json_safe(result))
    if cfg.markdown is not None:
        cfg.markdown.write_text(report)
    else:
        print(report)
    print(f"\nwrote {path}; runtime {elapsed:.1f} s (study {t_study:.1f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
