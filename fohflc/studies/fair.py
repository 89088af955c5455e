"""Which controller tracks best at each period and torque activity, every kind designed alike?

The deployment study (``fohflc study deployment``) tunes every kind on COF alone in boxes
whose faces set many of its optima, and judges one noise draw per seed with a bootstrap that
splits a seed's results apart. This study asks the question a drive designer asks: for a
given **torque activity** (the applied torque's total variation per second over both links,
``torque_variation / duration`` [N m/s]: what the drive and gearbox must follow, and a number
that does not grow with the sample rate for a smooth torque), which controller tracks best?

- **Design.** Per (kind, period, pipeline, tuning seed) pymoo's NSGA-II
  (`tuners.library.pymoo_nsga2`) tunes the trade-off between COF and activity on the nominal
  scenario, in the kind's registered design space (`fohflc_gym.control.base.DesignSpace`:
  wide log boxes whose faces are named physical limits, or marked arbitrary); the front's
  best design under each of the three `ACTIVITY_BUDGETS` is that kind's entry at that budget.
  Every design records which parameters ended within 1 % of a face
  (`tuners.space.near_faces`), and the report counts them.
- **Pipelines.** The measurement path is a dimension of the design: ``--pipelines`` names
  sets of `fohflc_gym.deployment.Deployment` / `fohflc_gym.control.options.OperatorOptions`
  fields (``plain``: the profile as it is). With more than one, each kind is screened per
  pipeline at ``--screen-budget`` on the first ``--screen-seeds`` seeds and its best pipeline
  per period (lowest median tuning COF at the middle budget) tuned at ``--budget``.
- **Judgement.** Every design on every scenario with ``--noise-draws`` evaluation noise
  realisations (seeds other than the tuning one), its conditioning (last-bit moves of its
  gains) on each of them. Statistics take the tuning seed as the unit
  (`fohflc_gym.stats.unit_bootstrap_ci`: a seed's scenarios and draws resampled together);
  the scenario families (`FAMILIES`) are reported apart and the overall score weighs the two
  equally (`fohflc_gym.stats.group_balanced_mean`); learned entries (10 ms) are candidates
  like any other when their activity is within the budget.
- **NMPC** (at 1e-3 and 1e-2 s among ``--periods``; ``--no-nmpc`` leaves it out): the NLP of
  `agents.nmpc.FAIR_SETTINGS` (a 0.3 s horizon, the slew limit a constraint, its own delay
  compensation); per tuning seed its log10 cost weights tuned by the cuckoo search on
  `agents.nmpc.NMPCObjective` (nominal COF, the seed's tuning noise) at ``--nmpc-budget``
  evaluations, on the first 2.5 s of nominal at 1e-3 s (`NMPC_DESIGN_DURATION`); one design
  per seed, judged like any other, a candidate at each budget its judged nominal activity
  meets (`run_nmpc_cell`).
- **Where.** ``--executor`` spreads whole cells (screening, tuned, NMPC) over workers
  (`fohflc.studies.toolkit.run_cells`); a cell's record depends only on its arguments.

    fohflc study fair --budget paper --seeds 5 --out docs/results/deployment/fair

Every tune is checkpointed (``tuning/``) and every finished cell saved (``cells/``), so an
interrupted run continues with ``--resume``; a saved cell is re-checked (one judged
evaluation recomputed bit for bit) before it is used.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import time
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

from fohflc.studies._report import markdown_table, number, with_interval
from fohflc.studies.toolkit import (
    CONTROLLERS,
    EVAL_NOISE_OFFSET,
    LEARNED,
    LEARNED_DT,
    StudyFolder,
    learned_cell,
    parse_budget,
    period_label,
    resolve_scenarios,
)
from fohflc.studies.toolkit import study_scenario as _scenario
from fohflc_gym.deployment import PROFILES, Deployment
from fohflc_gym.validation import DEFAULT_TORQUE_LIMIT

PERIODS = (1e-4, 1e-3, 1e-2)
#: The three activity budgets [N m/s] of the verdict, named by what they are physically. The
#: torque that tracks the reference exactly on the designer's model (the feedforward,
#: `feedforward_activity`) moves 1.84 N m/s; both drives of the ``industrial`` profile can
#: slew 2 x 1e4 N m/s. ``quiet``: about 11x the feedforward's activity, a drive that does little
#: more than what the motion itself asks; ``moderate``: 1 % of the two drives' slew capacity;
#: ``brisk``: 10 % of it (the committed tuned controllers at 1e-4 s use 12-50 %).
ACTIVITY_BUDGETS = {"quiet": 20.0, "moderate": 200.0, "brisk": 2000.0}
#: Scenario families, reported apart and weighed equally in the overall verdict: the
#: undisturbed runs (nominal, the 0 % variation, and the +-5 % parameter variations) and the
#: disturbance runs; without the split the 13 near-copies of nominal outvote the 3 disturbances.
FAMILIES = {"parameter variations": lambda n: not n.startswith("dist-"),
            "disturbances": lambda n: n.startswith("dist-")}
#: Evaluation noise seed of tuning seed s, draw r: ``EVAL_NOISE_OFFSET + 100 s + r`` (never a
#: tuning seed, never another seed's draw for up to 100 draws).
DRAW_STRIDE = 100
NOISE_DRAWS = 5
POP_SIZE = 50
SCREEN_BUDGET = 500
SCREEN_SEEDS = 2
COND_PERTURBATIONS = 8
#: NMPC's periods [s] (`agents.nmpc.FAIR_SETTINGS`: a 0.3 s horizon of 15 x 20 ms, the slew
#: limit a constraint, its own delay compensation): one design per tuning seed, its log10 cost
#: weights tuned by the project's cuckoo search (`NMPC_NESTS` nests, bit-reproducible on any
#: machine) on `agents.nmpc.NMPCObjective` (the nominal COF under the profile, the seed's
#: tuning noise) at ``--nmpc-budget`` evaluations.
NMPC_PERIODS = (1e-3, 1e-2)
NMPC_BUDGET = 20
NMPC_NESTS = 5
#: NMPC's design episode per period [s] (None: the scenario's whole 4 s). At 1e-3 s one
#: episode solves the NLP 10x as often as at 1e-2 s; its tune runs the nominal scenario's first
#: 2.5 s, which hold the start-up transient and the reference's one sharp feature (the step in
#: acceleration at the 2 s via-point) and half a second of tracking after it.
NMPC_DESIGN_DURATION: dict[float, float | None] = {1e-3: 2.5, 1e-2: None}
#: Pipelines of the default run: the profile's measurement path as it is.
DEFAULT_PIPELINES: dict[str, dict] = {"plain": {}}
#: Deployment fields the study sets itself (not a pipeline's to change).
FIXED_FIELDS = ("noise_seed", "profile", "profile_control_dt")
OUT_FILES = ("study.json", "report.md", "fronts.png", "errors.png", "cells.csv")
#: ``nmpc``, ``nmpc_budget`` and ``nmpc_periods`` change NMPC's cells only (each checks its own
#: configuration), so a run recorded before NMPC joined the study resumes with it;
#: ``learned_models`` may gain entries on a resume (better-trained policies join without a
#: re-run of the tunes), never change or lose one (`check_learned_extension`).
EXTENDABLE = ("reps", "nmpc", "nmpc_budget", "nmpc_periods", "learned_models")
WRITES = ("into --out: study.json, report.md, fronts.png (COF against activity per period), "
          "errors.png (e1, e2 over time of each period's winner and FOHFLC), cells.csv, and "
          "the checkpoints cells/ (every finished cell) and tuning/ (every tune), for --resume")


# -- activity -----------------------------------------------------------------------------------

def activity(torque_variation, duration: float) -> np.ndarray:
    """Torque activity [N m/s]: the applied torque's total variation over both links
    (`fohflc_gym.evaluate.BatchResult.torque_variation` [N m]) per second of the run.

    For a smooth torque the total variation converges to ``int |dtau/dt| dt`` as the sample
    period shrinks, so the activity does not grow with the sample rate; chatter (a torque
    that jumps every sample) does.

    Parameters
    ----------
    torque_variation : array_like
        Total variations [N m].
    duration : float
        The run's length [s], > 0.

    Returns
    -------
    ndarray
        Activities [N m/s].

    Raises
    ------
    ValueError
        For a duration that is not a finite number > 0.
    """
    if not (isinstance(duration, (int, float)) and math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be a finite number of seconds > 0, got {duration!r}")
    return np.asarray(torque_variation, dtype=np.float64) / float(duration)


def feedforward_activity(duration: float | None = None, dt: float = 1e-4) -> float:
    """The activity [N m/s] of the torque that tracks the nominal reference exactly on the
    designer's model (`fohflc_gym.control.model_based.DEFAULT_MODEL`: Table 1, a constant
    payload of 0.354 kg): ``M^ dd theta_r + c^ + b^ d theta_r + g^``, from 0 at the start, as
    the engine counts it, sampled every ``dt`` [s]."""
    from fohflc_gym.control.model_based import DEFAULT_MODEL as M
    from fohflc_gym.plant import coriolis, friction, gravity, mass_matrix

    sc = _scenario("nominal", duration)
    t = np.arange(0.0, sc.duration + dt / 2, dt)
    q, qd, qdd = sc.trajectory(t)
    pay = float(M.schedule.values[0])
    tau = (np.einsum("tij,tj->ti", mass_matrix(q, M.plant, pay), qdd)
           + coriolis(q, qd, M.plant, pay) + friction(qd, M.plant) + gravity(q, M.plant, pay))
    return float(np.abs(np.diff(np.vstack([[0.0, 0.0], tau]), axis=0)).sum() / sc.duration)


def families(scenarios: list[str]) -> dict[str, list[int]]:
    """Family name -> the columns of ``scenarios`` in it (families with none left out)."""
    out = {f: [i for i, n in enumerate(scenarios) if test(n)] for f, test in FAMILIES.items()}
    return {f: idx for f, idx in out.items() if idx}


# -- pipelines ----------------------------------------------------------------------------------

def parse_pipelines(value) -> dict[str, dict]:
    """``--pipelines``: a JSON object (or a path to a JSON file) of name -> fields of
    `fohflc_gym.deployment.Deployment` or `fohflc_gym.control.options.OperatorOptions`;
    it must hold ``plain`` (``{}``), the continuous reference's.

    Raises
    ------
    ValueError
        Not a JSON object of objects, no ``plain``, or a field neither class has (or one the
        study sets itself), naming the allowed fields.
    """
    from fohflc_gym.control.options import OperatorOptions

    if value is None:
        return {k: dict(v) for k, v in DEFAULT_PIPELINES.items()}
    text = value
    if isinstance(value, str) and not value.lstrip().startswith("{") and Path(value).is_file():
        text = Path(value).read_text()
    try:
        d = json.loads(text) if isinstance(text, str) else dict(text)
    except (ValueError, TypeError):
        d = None
    if not isinstance(d, dict) or not all(isinstance(v, dict) for v in d.values()) or not d:
        raise ValueError(f"--pipelines must be a JSON object of name -> object of fields, e.g. "
                         f"'{{\"plain\": {{}}}}', got {value!r}")
    if d.get("plain") != {}:
        raise ValueError("--pipelines must hold \"plain\": {} (the profile as it is, the "
                         "continuous reference's pipeline)")
    dep_fields = {f.name for f in dataclasses.fields(Deployment)} - set(FIXED_FIELDS)
    opt_fields = {f.name for f in dataclasses.fields(OperatorOptions)}
    for name, fields in d.items():
        if not name or " " in name or "/" in name:
            raise ValueError(f"--pipelines: a name must be a word, got {name!r}")
        bad = sorted(set(fields) - dep_fields - opt_fields)
        if bad:
            raise ValueError(f"--pipelines {name}: unknown fields {bad}; allowed: "
                             f"{sorted(dep_fields | opt_fields)}")
    return d


def pipeline_parts(fields: dict) -> tuple[dict, dict]:
    """A pipeline's fields split into (Deployment fields, OperatorOptions fields)."""
    from fohflc_gym.control.options import OperatorOptions

    opt = {f.name for f in dataclasses.fields(OperatorOptions)}
    return ({k: v for k, v in fields.items() if k not in opt},
            {k: v for k, v in fields.items() if k in opt})


def conditions(cfg: dict, pipeline: str, period: float | None, noise_seed: int):
    """``(deployment, options)`` of ``pipeline`` at ``period`` [s] (None: continuous, ideal
    sensing and the default options with the pipeline's operator fields)."""
    from fohflc_gym.control.options import DEFAULT_OPTIONS

    dep_f, opt_f = pipeline_parts(cfg["pipelines"][pipeline])
    options = dataclasses.replace(DEFAULT_OPTIONS, **opt_f) if opt_f else DEFAULT_OPTIONS
    if period is None:
        return None, options
    dep = Deployment.from_profile(cfg["profile"], period, noise_seed)
    return (dataclasses.replace(dep, **dep_f) if dep_f else dep), options


def applicable(kind: str, pipelines: dict[str, dict]) -> list[str]:
    """The pipelines that can change ``kind``: all but those whose only fields are operator
    options, for a kind that takes none (they would repeat ``plain``)."""
    from fohflc_gym.control import get_kind

    takes = get_kind(kind).takes_options
    return [n for n, f in pipelines.items() if takes or pipeline_parts(f)[0] or n == "plain"]


def draw_seed(seed: int, r: int) -> int:
    """The evaluation noise seed of tuning seed ``seed``'s draw ``r``."""
    return EVAL_NOISE_OFFSET + DRAW_STRIDE * seed + r


def n_draws(cfg: dict, period: float | None) -> int:
    """Noise draws judged at ``period``: one in continuous time (no noise there)."""
    return 1 if period is None else cfg["noise_draws"]


# -- one cell: the front of a (kind, period, pipeline, seed) and its designs judged -------------

class ActivityObjective:
    """``f(X) -> (n, 2)``: the COF and the torque activity [N m/s] of each parameter vector on
    the nominal scenario (a diverged run: its COF penalty and an activity of 1e12, so that it
    is on no front).

    Parameters
    ----------
    kind : str
        A registered controller kind.
    period : float or None
        Control period [s] (None: continuous timing).
    deployment, options
        The measurement path (`conditions`).
    duration : float or None
        Scenario duration [s] (None: its own).
    """

    def __init__(self, kind: str, period: float | None, deployment, options,
                 duration: float | None) -> None:
        from fohflc_gym.objective import ControllerObjective

        sc = _scenario("nominal", duration)
        self.duration = sc.duration
        if period is None:
            self.f = ControllerObjective(kind, sc, "continuous", None, options=options,
                                         torque_limit=DEFAULT_TORQUE_LIMIT)
        else:
            self.f = ControllerObjective(kind, sc, "sampled", period, options=options,
                                         torque_limit=DEFAULT_TORQUE_LIMIT,
                                         deployment=deployment)

    def __call__(self, X) -> np.ndarray:
        r = self.f.run(X)
        a = activity(r.torque_variation, self.duration)
        a = np.where(r.diverged | ~np.isfinite(a), 1e12, a)
        return np.column_stack([r.cof, a])


def cell_key(kind: str, period: float | None, pipeline: str, seed: int, budget: int) -> str:
    return f"{kind}-{period_label(period)}-{pipeline}-b{budget}-seed{seed}"


def cell_config(kind: str, period: float | None, pipeline: str, seed: int, budget: int,
                cfg: dict) -> dict:
    """The configuration a cell's record holds (what `run_cell` compares with a saved cell,
    and the robustness study with the cells it sweeps), before `json_safe`."""
    return _cell_config(kind, period, pipeline, seed, budget, cfg)


def _cell_config(kind: str, period: float | None, pipeline: str, seed: int, budget: int,
                 cfg: dict) -> dict:
    dep, opt = conditions(cfg, pipeline, period, seed)
    space = _space(kind)
    from fohflc_gym.control import get_kind

    return {"controller": kind, "period": period, "pipeline": pipeline,
            "pipeline_fields": cfg["pipelines"][pipeline], "seed": seed, "budget": budget,
            "tuner": {"name": "pymoo-nsga2", "pop_size": cfg["pop_size"]},
            "duration": cfg["duration"], "scenarios": cfg["scenarios"],
            "noise_draws": n_draws(cfg, period), "activity_budgets": cfg["activity_budgets"],
            "profile": cfg["profile"] if period is not None else None,
            "deployment": None if dep is None else dep.to_dict(), "options": opt.to_dict(),
            "torque_limit": DEFAULT_TORQUE_LIMIT,
            "design_space": space.to_dict(get_kind(kind).layout.names)}


def _space(kind: str):
    from fohflc_gym.control import get_kind

    return get_kind(kind).search_space()


def select(front_f: np.ndarray, budget: float) -> int | None:
    """The index (into the front) of its lowest-COF design with activity <= ``budget``
    [N m/s], or None if no design of the front meets it."""
    ok = np.flatnonzero(front_f[:, 1] <= budget)
    return None if not ok.size else int(ok[np.argmin(front_f[ok, 0])])


def judge(kind: str, X: np.ndarray, period: float | None, pipeline: str, seed: int, cfg: dict,
          scenarios: list, template=None) -> list[list[list[dict]]]:
    """Rows (`fohflc_gym.evaluate.EvalResult.row`) of each design of ``X`` on each scenario
    and evaluation noise draw: ``[design][scenario][draw]``; each row adds ``activity``.

    ``scenarios`` are names (shortened to ``cfg["duration"]``) or
    `fohflc_gym.scenarios.Scenario` objects (the robustness study's perturbed ones, run as
    given); ``template`` is `fohflc_gym.evaluate.evaluate_batch`'s (CTC's oracle model)."""
    from fohflc_gym.evaluate import evaluate_batch

    out: list[list[list[dict]]] = [[[] for _ in scenarios] for _ in X]
    for j, given in enumerate(scenarios):
        sc = _scenario(given, cfg["duration"]) if isinstance(given, str) else given
        name = sc.name if not isinstance(given, str) else given
        for r in range(n_draws(cfg, period)):
            dep, opt = conditions(cfg, pipeline, period, draw_seed(seed, r))
            kw: dict[str, Any] = ({"timing": "continuous"} if period is None else
                                  {"timing": "sampled", "control_dt": period, "deployment": dep})
            res = evaluate_batch(kind, X, sc, options=opt, torque_limit=DEFAULT_TORQUE_LIMIT,
                                 template=template, **kw)
            for i in range(len(X)):
                row = res[i].row(name)
                row["activity"] = float(activity(row["torque_variation"], sc.duration))
                out[i][j].append(row)
    return out


def design_conditioning(kind: str, x: np.ndarray, period: float | None, pipeline: str,
                        seed: int, cfg: dict) -> dict | None:
    """The nominal COF of ``x`` moved by 0..`COND_PERTURBATIONS`-1 ulp
    (`fohflc.studies.deployment.ulp_perturbed`) on every evaluation noise draw: per draw the
    spread (max - min) / median; ``spread`` is the largest. None in continuous time (no hold,
    no chaos from it)."""
    from fohflc.studies.deployment import ulp_perturbed
    from fohflc_gym.evaluate import evaluate_batch

    if period is None:
        return None
    X = np.array([ulp_perturbed(x, k) for k in range(COND_PERTURBATIONS)])
    sc = _scenario("nominal", cfg["duration"])
    cofs, spreads = [], []
    for r in range(n_draws(cfg, period)):
        dep, opt = conditions(cfg, pipeline, period, draw_seed(seed, r))
        c = evaluate_batch(kind, X, sc, "sampled", period, opt, deployment=dep,
                           torque_limit=DEFAULT_TORQUE_LIMIT).cof
        med = float(np.median(c))
        cofs.append(c.tolist())
        spreads.append(float((c.max() - c.min()) / med) if med > 0 else 0.0)
    return {"cofs": cofs, "spread_per_draw": spreads, "spread": max(spreads)}


def run_cell(kind: str, period: float | None, pipeline: str, seed: int, budget: int,
             cfg: dict, out: Path, progress=None, judged: bool = True) -> dict:
    """Tune (NSGA-II, checkpointed), select a design per activity budget, judge and record one
    cell; a saved cell is reused after its first judged evaluation is recomputed bit for bit.

    Parameters
    ----------
    kind, period, pipeline, seed, budget
        The cell: a controller kind, a control period [s] (None: continuous), a pipeline of
        ``cfg["pipelines"]``, a tuning seed and the tune's evaluations.
    cfg : dict
        The study's configuration (`check_args`).
    out : Path
        The study's folder.
    progress : callable, optional
        ``progress(p)`` during the tune, ``p.n_evals`` the evaluations so far (as
        `fohflc.studies.toolkit.run_cells` passes it).
    judged : bool
        Judge and condition the designs (False: a screening cell, its tuning values only).

    Returns
    -------
    dict
        The cell's record.

    Raises
    ------
    ValueError
        A saved cell of another configuration, or one its re-evaluation does not match.
    """
    from fohflc_gym.control import get_kind
    from fohflc_gym.provenance import json_safe, write_json
    from tuners.library.pymoo_nsga2 import PymooNSGA2
    from tuners.space import Space, near_faces

    key = cell_key(kind, period, pipeline, seed, budget) + ("" if judged else "-screen")
    path = out / "cells" / f"{key}.json"
    config = _cell_config(kind, period, pipeline, seed, budget, cfg)
    if not judged:
        config["screening"] = True
    if path.exists():
        rec = json.loads(path.read_text())
        if rec.get("config") != json_safe(config):
            raise ValueError(f"{path} is from another configuration of the study; pass "
                             "--overwrite to start afresh")
        first = next((d for d in rec["designs"].values() if d is not None), None)
        if first is not None and judged:
            again = judge(kind, np.array([first["x"]]), period, pipeline, seed, cfg,
                          [cfg["scenarios"][0]])[0][0][0]
            if again["cof"] != first["rows"][0][0]["cof"]:
                raise ValueError(f"{path} does not match a re-evaluation of its gains (COF "
                                 f"{again['cof']!r} against {first['rows'][0][0]['cof']!r}): "
                                 "it was edited, or the engine changed; pass --overwrite")
        return rec
    spec = get_kind(kind)
    space = spec.search_space()
    dep, opt = conditions(cfg, pipeline, period, seed)
    f = ActivityObjective(kind, period, dep, opt, cfg["duration"])
    res = PymooNSGA2(pop_size=cfg["pop_size"]).minimize(
        f, space.bounds, budget, n_obj=2, seed=seed, scale=space.scale,
        checkpoint=out / "tuning" / key, resume=True,
        callback=None if progress is None else
        (lambda n: progress(SimpleNamespace(n_evals=n))))
    fx, ff = res.X[res.front], res.F[res.front]
    picks = {name: select(ff, b) for name, b in cfg["activity_budgets"].items()}
    chosen = sorted({i for i in picks.values() if i is not None})
    rows = judge(kind, fx[chosen], period, pipeline, seed, cfg, cfg["scenarios"]) \
        if chosen and judged else []
    box = Space(space.bounds, space.scale)
    designs: dict[str, Any] = {}
    for name, i in picks.items():
        if i is None:
            designs[name] = None
            continue
        faces = near_faces(box, fx[i], spec.layout.names)
        for fc in faces:
            fc["physical"] = space.face_meaning(fc["index"], fc["face"])
        designs[name] = {"front_index": i, "x": fx[i].tolist(),
                         "params": dict(zip(spec.layout.names, fx[i].tolist(), strict=True)),
                         "tuning": {"cof": float(ff[i, 0]), "activity": float(ff[i, 1])},
                         "faces": faces, "rows": rows[chosen.index(i)] if judged else None,
                         "conditioning": design_conditioning(kind, fx[i], period, pipeline,
                                                             seed, cfg) if judged else None}
    rec = {"config": config,
           "tune": {"nfev": res.nfev, "wall_s": res.wall_time, "front_size": len(res.front)},
           "front": {"x": fx.tolist(), "cof": ff[:, 0].tolist(), "activity": ff[:, 1].tolist()},
           "designs": designs}
    write_json(path, rec)
    return rec


# -- learned entries ----------------------------------------------------------------------------

def run_learned(name: str, unit: int, cfg: dict, out: Path, model: str | None = None) -> dict:
    """A learned policy at 10 ms on every scenario and noise draw under the profile (the
    shipped ``name``, or the zip ``model``: one training seed of the entry, the unit)."""
    from agents.rl.policies import load_learned
    from fohflc_gym.evaluate import evaluate
    from fohflc_gym.provenance import write_json

    path = out / "cells" / f"{name}-{period_label(LEARNED_DT)}-unit{unit}.json"
    config, rec = learned_cell(path, {
        "policy": name, "unit": unit, "period": LEARNED_DT, "profile": cfg["profile"],
        "duration": cfg["duration"], "scenarios": cfg["scenarios"],
        "noise_draws": cfg["noise_draws"], "torque_limit": DEFAULT_TORQUE_LIMIT}, model)
    if rec is not None:
        return rec
    pol = load_learned(name if model is None else model)
    rows = []
    for sc_name in cfg["scenarios"]:
        sc = _scenario(sc_name, cfg["duration"])
        per = []
        for r in range(cfg["noise_draws"]):
            dep = Deployment.from_profile(cfg["profile"], LEARNED_DT, draw_seed(unit, r))
            row = evaluate(pol, sc, timing="sampled", control_dt=LEARNED_DT,
                           torque_limit=DEFAULT_TORQUE_LIMIT, deployment=dep).row(sc_name)
            row["activity"] = float(activity(row["torque_variation"], sc.duration))
            per.append(row)
        rows.append(per)
    rec = {"config": config, "rows": rows}
    write_json(path, rec)
    return rec


# -- NMPC: one tuned design per seed ------------------------------------------------------------

def nmpc_design_duration(period: float, cfg: dict) -> float | None:
    """The length [s] of NMPC's design episode at ``period`` (`NMPC_DESIGN_DURATION`, never
    longer than ``cfg["duration"]``; None: the scenario's own)."""
    d = NMPC_DESIGN_DURATION.get(period)
    if cfg["duration"] is None:
        return d
    return cfg["duration"] if d is None else min(d, cfg["duration"])


def nmpc_key(period: float, seed: int, budget: int) -> str:
    return f"nmpc-{period_label(period)}-plain-b{budget}-seed{seed}"


def _nmpc_config(period: float, seed: int, budget: int, cfg: dict) -> dict:
    from agents.nmpc import FAIR_SETTINGS, WEIGHT_BOUNDS, WEIGHT_NAMES

    dep = Deployment.from_profile(cfg["profile"], period, seed)
    return {"controller": "nmpc", "period": period, "pipeline": "plain",
            "delay_compensation": "NMPC's own (agents.nmpc.NMPC.for_deployment)",
            "seed": seed, "budget": budget,
            "tuner": {"name": "cuckoo", "n_nests": NMPC_NESTS},
            "design_duration": nmpc_design_duration(period, cfg),
            "duration": cfg["duration"], "scenarios": cfg["scenarios"],
            "noise_draws": n_draws(cfg, period), "activity_budgets": cfg["activity_budgets"],
            "profile": cfg["profile"], "deployment": dep.to_dict(), "settings": FAIR_SETTINGS,
            "weights": list(WEIGHT_NAMES), "weight_bounds": [list(b) for b in WEIGHT_BOUNDS],
            "Q": 1e4, "torque_limit": DEFAULT_TORQUE_LIMIT}


def judge_nmpc(x, period: float, seed: int, cfg: dict, scenarios: list[str]
               ) -> tuple[list[list[dict]], list[dict]]:
    """Rows of NMPC's weights ``x`` (log10, `agents.nmpc.WEIGHT_NAMES`) on each scenario and
    evaluation noise draw (``[scenario][draw]``, each row with ``activity``), a fresh policy
    per run; and the solve times per (scenario, draw)."""
    from agents.nmpc import FAIR_SETTINGS, NMPC, NMPCObjective, evaluate_nmpc
    from fohflc_gym.evaluate import result_row

    weights = NMPCObjective(period, Deployment.from_profile(cfg["profile"], period, seed),
                            _scenario("nominal", cfg["duration"]), settings=FAIR_SETTINGS,
                            torque_limit=DEFAULT_TORQUE_LIMIT).params(x)
    rows: list[list[dict]] = []
    solve = []
    for name in scenarios:
        sc = _scenario(name, cfg["duration"])
        per = []
        for r in range(n_draws(cfg, period)):
            dep = Deployment.from_profile(cfg["profile"], period, draw_seed(seed, r))
            pol = NMPC.for_deployment(period, dep, torque_limit=DEFAULT_TORQUE_LIMIT,
                                      trajectory=sc.trajectory, **weights, **FAIR_SETTINGS)
            res = evaluate_nmpc(pol, sc, deployment=dep, seed=dep.noise_seed)
            row = result_row(name, res["iae"], res["cof"], res["peak_torque"], res["effort"],
                             res["torque_variation"], res["diverged"])
            row["activity"] = float(activity(row["torque_variation"], sc.duration))
            row["failures"] = res["failures"]
            per.append(row)
            solve.append({"scenario": name, "draw": r, **res["solve_time"]})
        rows.append(per)
    return rows, solve


def run_nmpc_cell(period: float, seed: int, budget: int, cfg: dict, out: Path,
                  progress=None) -> dict:
    """Tune NMPC's cost weights (cuckoo search, checkpointed) for one seed, judge the design
    and record it as a cell; a saved cell is reused after its first judged run is recomputed
    bit for bit.

    The design enters each activity budget of ``cfg`` whose judged nominal activity (the mean
    over the noise draws) it meets (``designs[budget]``; None where it does not): NMPC has one
    design, not a front.

    Parameters
    ----------
    period : float
        Control period [s], one of `NMPC_PERIODS`.
    seed : int
        The tuning seed (the tune's noise and its search's stream).
    budget : int
        The tune's evaluations.
    cfg : dict
        The study's configuration (`check_args`).
    out : Path
        The study's folder.
    progress : callable, optional
        ``progress(tuners.Progress)`` after every batch of the tune.

    Returns
    -------
    dict
        The cell's record.

    Raises
    ------
    ValueError
        A saved cell of another configuration, or one its re-evaluation does not match.
    """
    from agents.nmpc import FAIR_SETTINGS, NMPCObjective
    from fohflc_gym.provenance import json_safe, write_json
    from tuners.cuckoo import CuckooSearch
    from tuners.space import Space, near_faces

    key = nmpc_key(period, seed, budget)
    path = out / "cells" / f"{key}.json"
    config = _nmpc_config(period, seed, budget, cfg)
    if path.exists():
        rec = json.loads(path.read_text())
        if rec.get("config") != json_safe(config):
            raise ValueError(f"{path} is from another configuration of the study; pass "
                             "--overwrite to start afresh")
        first = rec["design"]
        again = judge_nmpc(first["x"], period, seed, {**cfg, "noise_draws": 1},
                           [cfg["scenarios"][0]])[0][0][0]
        if again["cof"] != first["rows"][0][0]["cof"]:
            raise ValueError(f"{path} does not match a re-evaluation of its weights (COF "
                             f"{again['cof']!r} against {first['rows'][0][0]['cof']!r}): "
                             "it was edited, or the engine changed; pass --overwrite")
        return rec
    dep = Deployment.from_profile(cfg["profile"], period, seed)
    f = NMPCObjective(period, dep, _scenario("nominal", nmpc_design_duration(period, cfg)),
                      settings=FAIR_SETTINGS, torque_limit=DEFAULT_TORQUE_LIMIT)
    res = CuckooSearch(n_nests=NMPC_NESTS).minimize(
        f, f.bounds, budget, seed=seed, scale=f.scale, checkpoint=out / "tuning" / key,
        resume=True, callback=progress)
    x = np.asarray(res.x, dtype=np.float64)
    rows, solve = judge_nmpc(x, period, seed, cfg, cfg["scenarios"])
    nom = cfg["scenarios"].index("nominal")
    act = float(np.mean([r["activity"] for r in rows[nom]]))
    faces = near_faces(Space(f.bounds, f.scale), x, list(f.names))
    for fc in faces:
        fc["physical"] = None  # the weights' box is a search limit, not a physical one
    design = {"x": x.tolist(), "params": dict(zip(f.names, x.tolist(), strict=True)),
              "weights": json_safe(f.params(x)),
              "tuning": {"cof": float(res.fun), "episode_s": f.scenario.duration},
              "judged_nominal_activity": act, "faces": faces, "rows": rows,
              "conditioning": None}
    rec = {"config": config,
           "tune": {"nfev": res.nfev, "wall_s": res.wall_time},
           "design": design,
           "designs": {b: (design if act <= v else None)
                       for b, v in cfg["activity_budgets"].items()},
           "front": {"x": [x.tolist()], "cof": [float(res.fun)], "activity": [act]},
           "solve_time": solve}
    write_json(path, rec)
    return rec


# -- the verdict --------------------------------------------------------------------------------

def _cof(rows: list[list[dict]]) -> np.ndarray:
    return np.array([[r["cof"] for r in per] for per in rows])


def entry_scores(cells: dict, learned: dict, period: float | None, budget: str,
                 chosen: dict, value: float = math.inf
                 ) -> tuple[dict[str, np.ndarray], dict[str, dict]]:
    """Entry -> COFs (units, scenarios, draws) at ``period`` and activity ``budget``, for the
    entries every unit of which met the budget; and entry -> notes (units short of it, the
    conditioning per unit, the judged nominal activity). A tuned kind meets it in design (its
    front's design within the budget); a learned entry, which has no front, when its judged
    nominal activity is within ``value`` [N m/s]."""
    scores, notes = {}, {}
    for (kind, p), recs in cells.items():
        if p != period:
            continue
        designs = [r["designs"][budget] for r in recs]
        missing = sum(d is None for d in designs)
        info: dict[str, Any] = {"pipeline": chosen.get((kind, p)), "units": len(recs),
                                "short_of_budget": missing}
        if not missing:
            scores[kind] = np.array([_cof(d["rows"]) for d in designs])
            info["conditioning_per_unit"] = [
                (d["conditioning"] or {}).get("spread", 0.0) for d in designs]
            info["activity"] = [float(np.mean([r["activity"] for r in d["rows"][0]]))
                                for d in designs]
        notes[kind] = info
    if period == LEARNED_DT:
        for name, recs in learned.items():
            acts = [float(np.mean([r["activity"] for r in rec["rows"][0]])) for rec in recs]
            short = sum(a > value for a in acts)
            notes[name] = {"pipeline": "plain", "units": len(recs), "activity": acts,
                           "conditioning_per_unit": [0.0] * len(recs),
                           "short_of_budget": short, "learned": True}
            if not short:
                scores[name] = np.array([_cof(rec["rows"]) for rec in recs])
    return scores, notes


def _family(idx: list[int]):
    """A unit's score on one family: the mean over its scenarios (columns) and draws."""
    return lambda a: a[:, idx].reshape(len(a), -1).mean(axis=1)


def _balanced(groups):
    from fohflc_gym import stats

    return lambda a: stats.group_balanced_mean(a, groups)


def _reducers(groups: dict[str, list]) -> dict:
    """A unit's score per family and ``overall`` (the families weighed equally)."""
    reducers = {f: _family(idx) for f, idx in groups.items()}
    reducers["overall"] = _balanced(list(groups.values()))
    return reducers


def verdict(scores: dict[str, np.ndarray], notes: dict[str, dict], groups: dict[str, list],
            budget: float, reps: int) -> dict:
    """Per score (each family, and ``overall``: the families weighed equally) every entry's
    IQM over units with its seed-unit interval, the winner (lowest IQM among the candidates:
    entries within the activity budget) and whether it is sure (every difference to another
    candidate below 0 at 95 %, also with each unit's COFs moved against the winner by its
    conditioning spread, and every candidate of two units or more: one unit, such as a
    shipped learned model, has no interval over seeds).

    Parameters
    ----------
    scores : dict
        Entry -> COFs, shape (units, scenarios, draws).
    notes : dict
        Entry -> `entry_scores`'s notes (``activity``, ``conditioning_per_unit``,
        ``learned``).
    groups : dict
        Family -> its scenario columns.
    budget : float
        The activity budget [N m/s] (recorded; `entry_scores` applied it).
    reps : int
        Bootstrap replicates.

    Returns
    -------
    dict
        ``candidates`` and, per family and ``overall``: ``iqm`` per entry, ``winner``,
        ``difference`` and ``difference_conditioned`` (winner minus each other candidate),
        ``single_unit`` and ``sure``; ``learned_vs_designed``: each learned candidate minus
        each designed one (`stats.versus_each`), with the intersection-union verdicts
        ``worse_than_every`` and ``better_than_every``.
    """
    from fohflc_gym import stats

    cands = list(scores)  # entry_scores keeps only the entries within the budget
    reducers = _reducers(groups)
    out: dict[str, Any] = {"candidates": cands, "budget": budget}
    for label, red in reducers.items():
        est = {k: stats.unit_bootstrap_ci(v, red, "iqm", reps) for k, v in scores.items()}
        res: dict[str, Any] = {"iqm": est}
        if cands:
            best = min(cands, key=lambda k: est[k][0])
            diffs, stressed = {}, {}
            for k in cands:
                if k == best:
                    continue
                diffs[k] = stats.unit_difference_ci(scores[best], scores[k], red, "iqm", reps)
                up = np.asarray(notes[best]["conditioning_per_unit"])[:, None, None]
                dn = np.asarray(notes[k]["conditioning_per_unit"])[:, None, None]
                stressed[k] = stats.unit_difference_ci(scores[best] * (1 + up),
                                                       scores[k] * np.maximum(1 - dn, 0.0),
                                                       red, "iqm", reps)
            # one unit (a shipped learned model) has no interval over seeds: never sure
            few = [k for k in cands if len(scores[k]) < 2]
            res.update(winner=best, difference=diffs, difference_conditioned=stressed,
                       single_unit=few,
                       sure=bool(not few and all(v[2] < 0 for v in diffs.values())
                                 and all(v[2] < 0 for v in stressed.values())))
            designed = [k for k in cands if not notes[k].get("learned")]
            if designed:
                res["learned_vs_designed"] = {
                    k: stats.versus_each(scores[k], {t: scores[t] for t in designed}, red,
                                         "iqm", reps)
                    for k in cands if notes[k].get("learned")}
        out[label] = res
    return out


def face_counts(cells: dict) -> dict:
    """Per (period, kind, budget): designs, parameters near a face, of them on a physical
    face, and the names of those on an arbitrary one."""
    out: dict[str, Any] = {}
    for (kind, p), recs in cells.items():
        for rec in recs:
            for b, d in rec["designs"].items():
                if d is None:
                    continue
                e = out.setdefault(period_label(p), {}).setdefault(kind, {}).setdefault(
                    b, {"designs": 0, "near_face": 0, "physical": 0, "arbitrary": [],
                        "physical_faces": []})
                e["designs"] += 1
                e["near_face"] += len(d["faces"])
                e["physical"] += sum(fc["physical"] is not None for fc in d["faces"])
                e["arbitrary"] += [f"{fc['name']} ({fc['face']})" for fc in d["faces"]
                                   if fc["physical"] is None]
                e["physical_faces"] += [f"{fc['name']} ({fc['face']})" for fc in d["faces"]
                                        if fc["physical"] is not None]
    return out


def front_curves(recs: list[dict], grid: np.ndarray, reps: int) -> dict:
    """Per activity of ``grid`` [N m/s], each seed's best tuning COF within it (its front's
    attainment curve) and their median over seeds with a seed-unit interval (NaN where a seed
    has no design)."""
    from fohflc_gym import stats

    per = []
    for rec in recs:
        a, c = np.array(rec["front"]["activity"]), np.array(rec["front"]["cof"])
        per.append([float(c[a <= g].min()) if np.any(a <= g) else math.nan for g in grid])
    arr = np.array(per)
    med, lo, hi = [], [], []
    for j in range(len(grid)):
        col = arr[:, j]
        if np.any(np.isnan(col)):
            med.append(math.nan)
            lo.append(math.nan)
            hi.append(math.nan)
            continue
        m, lw, h = stats.unit_bootstrap_ci(col, None, "median", max(100, min(reps, 2000)))
        med.append(m)
        lo.append(lw)
        hi.append(h)
    return {"activity": grid.tolist(), "median": med, "low": lo, "high": hi}


def summarise(cells: dict, learned: dict, cfg: dict, chosen: dict) -> dict:
    """Per period: per activity budget the verdict (`verdict`), the entries' notes; the face
    counts; the chosen pipeline per kind; the learned entries no budget admits, scored
    without one (`over_every_budget`)."""
    groups = families(cfg["scenarios"])
    out: dict[str, Any] = {}
    for period in study_periods(cfg):
        lab = period_label(period)
        e: dict[str, Any] = {"budgets": {}}
        for b, val in cfg["activity_budgets"].items():
            scores, notes = entry_scores(cells, learned, period, b, chosen, val)
            e["budgets"][b] = {"notes": notes,
                               **verdict(scores, notes, groups, val, cfg["reps"])}
        e["pipelines"] = {k: chosen.get((k, period)) for k in cfg["kinds"]}
        over = over_every_budget(cells, learned, period, cfg, chosen, e["budgets"])
        if over:
            e["over_every_budget"] = over
        out[lab] = e
    return out


def over_every_budget(cells: dict, learned: dict, period: float | None, cfg: dict,
                      chosen: dict, budgets: dict) -> dict:
    """The learned entries that are no candidate at any budget, scored without one.

    Parameters
    ----------
    cells, learned, period, cfg, chosen
        As `summarise`.
    budgets : dict
        Budget -> its verdict with ``notes`` (`summarise`'s ``budgets`` of ``period``).

    Returns
    -------
    dict
        Entry -> ``iqm`` per family and ``overall`` (seed-unit intervals, as `verdict`),
        ``units`` and the judged nominal ``activity`` [N m/s] per unit; empty where every
        learned entry is a candidate somewhere.
    """
    from fohflc_gym import stats

    names = [n for n in learned
             if all(v["notes"].get(n, {}).get("short_of_budget") for v in budgets.values())]
    if not names:
        return {}
    scores, notes = entry_scores(cells, learned, period, next(iter(budgets)), chosen)
    reducers = _reducers(families(cfg["scenarios"]))
    return {n: {"units": len(scores[n]), "activity": notes[n]["activity"],
                "iqm": {f: stats.unit_bootstrap_ci(scores[n], red, "iqm", cfg["reps"])
                        for f, red in reducers.items()}} for n in names}


def study_periods(cfg: dict) -> list[float | None]:
    """The continuous reference and ``cfg["periods"]``."""
    return [None, *cfg["periods"]]


# -- report -------------------------------------------------------------------------------------

def report_markdown(summary: dict, faces: dict, screening: dict, cfg: dict, ff: float) -> str:
    from fohflc._labels import LABELS

    def lab(k):
        return LABELS.get(k, k)

    prof = PROFILES[cfg["profile"]]
    budgets = cfg["activity_budgets"]
    fams = list(families(cfg["scenarios"]))
    lines = ["# A fair fight: tracking against torque activity, every kind designed alike", "",
             f"Profile `{cfg['profile']}` (slew limit {prof['torque_rate_limit']:g} N m/s, "
             f"delay {prof['delay_samples']} period), {DEFAULT_TORQUE_LIMIT:g} N m limit; "
             f"each cell tuned by NSGA-II (pymoo, population {cfg['pop_size']}, budget "
             f"{cfg['budget']}) on the nominal scenario for COF and activity, tuning seeds "
             f"{cfg['seeds']}; its designs judged on {len(cfg['scenarios'])} scenarios with "
             f"{cfg['noise_draws']} noise draws each (one in continuous time). Activity: the "
             "applied torque's total variation over both links per second [N m/s]. "
             f"Budgets: " + ", ".join(f"`{k}` {v:g} N m/s" for k, v in budgets.items())
             + f" (the feedforward torque on the designer's model moves {ff:.3g} N m/s; both "
             f"drives can slew {2 * prof['torque_rate_limit']:g} N m/s). Intervals: 95 %, "
             f"bootstrap over tuning seeds resampled whole ({cfg['reps']} replicates). "
             "Overall: the scenario families weighed equally.", ""]
    if nmpc_periods(cfg):
        lines += [f"NMPC at {', '.join(f'{q:g}' for q in nmpc_periods(cfg))} s: the NLP of "
                  "`agents.nmpc.FAIR_SETTINGS` (a 0.3 s horizon of 15 x 20 ms, the slew limit "
                  "a constraint, its own delay compensation); per tuning seed its log10 cost "
                  f"weights tuned by the cuckoo search ({NMPC_NESTS} nests, "
                  f"{cfg['nmpc_budget']} evaluations) for the nominal COF alone (design "
                  "episode: " + ", ".join(
                      f"{q:g} s: {nmpc_design_duration(q, cfg) or 'whole'}"
                      + (" s" if nmpc_design_duration(q, cfg) else "")
                      for q in nmpc_periods(cfg)) + "). One design per seed, no front: it is "
                  "a candidate at a budget only if its judged nominal activity is within it "
                  "for every seed; its conditioning is not measured (counted as 0).", ""]
    rows = []
    for per, e in summary.items():
        for b, v in e["budgets"].items():
            o = v["overall"]
            w = o.get("winner")
            fam = "; ".join(f"{f}: {lab(v[f]['winner'])}" for f in fams
                            if v[f].get("winner"))
            rows.append([per, b, lab(w) if w else "-",
                         with_interval(o["iqm"][w]) if w else "-",
                         ("yes" if o.get("sure") else "no") if w else "-", fam or "-"])
    lines += ["## Winner per period and activity budget", "",
              markdown_table(["period [s]", "budget", "winner (overall)", "its score (IQM COF)",
                              "sure?", "per family"], rows), ""]
    lines += ["## Scores per entry (IQM over seeds [95 % CI]; COF)", ""]
    for per, e in summary.items():
        for b, v in e["budgets"].items():
            keys = list(v["notes"])
            head = ["entry", "pipeline", "overall", *fams, "judged activity [N m/s]",
                    "conditioning (max spread)", "short of budget"]
            body = []
            for k in keys:
                n = v["notes"][k]
                has = k in v["overall"]["iqm"]
                body.append([lab(k) + (" (1 unit)" if n["units"] < 2 else ""),
                             str(n.get("pipeline")),
                             with_interval(v["overall"]["iqm"][k]) if has else "-",
                             *[with_interval(v[f]["iqm"][k]) if has else "-" for f in fams],
                             number(np.median(n["activity"])) if n.get("activity") else "-",
                             number(max(n["conditioning_per_unit"]), 2)
                             if n.get("conditioning_per_unit") else "-",
                             f"{n['short_of_budget']}/{n['units']}"])
            lines += [f"### {per}, `{b}` ({budgets[b]:g} N m/s)", "",
                      markdown_table(head, body), ""]
    pair_rows = []
    for per, e in summary.items():
        for b, v in e["budgets"].items():
            for k, d in (v["overall"].get("learned_vs_designed") or {}).items():
                verdict = ("- (1 unit)" if d.get("single_unit") else
                           "worse than every one" if d["worse_than_every"] else
                           "better than every one" if d["better_than_every"] else "neither")
                pair_rows.append((per, b, k, d["vs"], verdict))
    if pair_rows:
        kinds = list(dict.fromkeys(t for r in pair_rows for t in r[3]))
        lines += ["## Learned entries against each designed kind (overall)", "",
                  "IQM difference (learned minus designed; above 0: the learned entry is "
                  "worse), 95 % intervals resampling both sides' units independently, at the "
                  "budgets where both are candidates. \"Worse (better) than every one\" is "
                  "an intersection-union test: it holds at 5 % when every interval of its row "
                  "lies above (below) 0; otherwise read the row's intervals one by one.", "",
                  markdown_table(["period [s]", "budget", "entry", *map(lab, kinds), "verdict"],
                                 [[per, b, lab(k), *[with_interval(
                                     (vs[t]["point"], vs[t]["low"], vs[t]["high"]))
                                     if t in vs else "-" for t in kinds], verdict]
                                  for per, b, k, vs, verdict in pair_rows]), ""]
    over_rows = [[per, lab(k) + (" (1 unit)" if o["units"] < 2 else ""),
                  with_interval(o["iqm"]["overall"]), *[with_interval(o["iqm"][f]) for f in fams],
                  number(np.median(o["activity"]))]
                 for per, e in summary.items() for k, o in e.get("over_every_budget", {}).items()]
    if over_rows:
        lines += ["## Learned entries over every budget, scored without one", "",
                  "No candidate anywhere, since some unit's judged nominal activity exceeds "
                  "even the largest budget; their COF on the same episodes (IQM over seeds "
                  "[95 % CI], families weighed equally), for reading, not ranking.", "",
                  markdown_table(["period [s]", "entry", "overall", *fams,
                                  "judged activity [N m/s]"], over_rows), ""]
    lines += ["## Parameters near a face (within 1 % of the range in the tuner's coordinates)",
              "", "Physical faces are the limits the kinds' design spaces name "
              "(`fohflc_gym.control.base.DesignSpace`); an arbitrary face is only a search "
              "limit: a parameter there was set by the box.", ""]
    frows = []
    for per, ks in faces.items():
        for k, bs in ks.items():
            for b in budgets:
                if b not in bs:
                    continue
                c = bs[b]
                frows.append([per, lab(k), b, str(c["designs"]), str(c["near_face"]),
                              f"{c['physical']}: " + (", ".join(c["physical_faces"]) or "-"),
                              ", ".join(c["arbitrary"]) or "-"])
    lines += [markdown_table(["period [s]", "kind", "budget", "designs", "near a face",
                              "on a physical face", "on an arbitrary face"], frows), ""]
    if screening:
        lines += ["## Pipeline screening (median tuning COF at the middle budget)", ""]
        srows = [[per, lab(k), p, number(v)] for (k, per), d in screening.items()
                 for p, v in d.items()]
        lines += [markdown_table(["period [s]", "kind", "pipeline", "median COF"], srows), ""]
    lines += ["![COF against activity](fronts.png)", "",
              "![tracking errors of the winner and FOHFLC](errors.png)", ""]
    return "\n".join(lines) + "\n"


def cells_csv(cells: dict) -> str:
    """One line per (cell, budget, scenario, draw), numbers as Python's shortest repr."""
    lines = ["period,controller,pipeline,seed,budget,scenario,draw,iae1,iae2,cof,activity,"
             "diverged"]
    for (k, p), recs in cells.items():
        for rec in recs:
            c = rec["config"]
            for b, d in rec["designs"].items():
                if d is None:
                    continue
                for per in d["rows"]:
                    for r_, row in enumerate(per):
                        lines.append(f"{period_label(p)},{k},{c['pipeline']},{c['seed']},{b},"
                                     f"{row['scenario']},{r_},{row['iae1']!r},{row['iae2']!r},"
                                     f"{row['cof']!r},{row['activity']!r},"
                                     f"{int(row['diverged'])}")
    return "\n".join(lines) + "\n"


def error_series(summary: dict, cells: dict, learned: dict, learned_models: dict, cfg: dict,
                 budget: str) -> dict:
    """Per period, label -> (t, e) on the nominal scenario (first draw) of the overall winner
    at ``budget`` and of FOHFLC (where tuned), each from its median-scoring seed."""
    from fohflc_gym.evaluate import evaluate, evaluate_batch

    groups = list(families(cfg["scenarios"]).values())
    red = _balanced(groups)
    out: dict[str, dict] = {}
    for period in study_periods(cfg):
        lab = period_label(period)
        v = summary[lab]["budgets"][budget]
        w = v["overall"].get("winner")
        series: dict[str, tuple] = {}
        for k in dict.fromkeys([w, "fohflc"]):
            if k is None:
                continue
            if (k, period) in cells:
                recs = cells[(k, period)]
                ds = [r["designs"][budget] for r in recs]
                if any(d is None for d in ds):
                    continue
                sc_ = np.array([red(np.array([_cof(d["rows"])]))[0] for d in ds])
                i = int(np.argsort(sc_)[len(sc_) // 2])
                c = recs[i]["config"]
                if k == "nmpc" and period is not None:
                    series[k] = _nmpc_series(ds[i]["x"], period, c["seed"], cfg)
                    continue
                dep, opt = conditions(cfg, c["pipeline"], period, draw_seed(c["seed"], 0))
                kw: dict[str, Any] = ({"timing": "continuous"} if period is None else
                                      {"timing": "sampled", "control_dt": period,
                                       "deployment": dep})
                r = evaluate_batch(k, np.array([ds[i]["x"]]), _scenario("nominal",
                                                                        cfg["duration"]),
                                   options=opt, torque_limit=DEFAULT_TORQUE_LIMIT,
                                   return_series=True, **kw)
                if r.e is not None and r.t is not None:
                    series[k] = (r.t, r.e[0])
            elif period == LEARNED_DT and k in learned:
                from agents.rl.policies import load_learned

                model = (learned_models.get(k) or [None])[0]
                pol = load_learned(k if model is None else model)
                dep = Deployment.from_profile(cfg["profile"], LEARNED_DT, draw_seed(0, 0))
                res = evaluate(pol, _scenario("nominal", cfg["duration"]), timing="sampled",
                               control_dt=LEARNED_DT, torque_limit=DEFAULT_TORQUE_LIMIT,
                               deployment=dep, return_series=True)
                if res.e is not None and res.t is not None:
                    series[k] = (res.t, res.e)
        out[lab] = series
    return out


def _nmpc_series(x, period: float, seed: int, cfg: dict) -> tuple:
    """(t, e) of NMPC's weights ``x`` on the nominal scenario, first evaluation noise draw."""
    from agents.nmpc import FAIR_SETTINGS, NMPCObjective
    from fohflc_gym.evaluate import evaluate

    dep = Deployment.from_profile(cfg["profile"], period, draw_seed(seed, 0))
    sc = _scenario("nominal", cfg["duration"])
    pol = NMPCObjective(period, dep, sc, settings=FAIR_SETTINGS,
                        torque_limit=DEFAULT_TORQUE_LIMIT).policy(x)
    r = evaluate(pol, sc, timing="sampled", torque_limit=DEFAULT_TORQUE_LIMIT, deployment=dep,
                 return_series=True)
    return r.t, r.e


# -- the command --------------------------------------------------------------------------------

def check_args(args: argparse.Namespace) -> tuple[dict, dict[str, list[str]]]:
    """The study's configuration and its learned models from the command line; ValueError
    naming the flag for bad input, before any work.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of `add_arguments`.

    Returns
    -------
    config : dict
    models : dict of str to list of str
        ``--learned-models``: name to one model path per training seed.

    Raises
    ------
    ValueError
        For a bad option, naming its flag.
    """
    from fohflc.studies.deployment import learned_models
    from fohflc_gym import validation as check
    from fohflc_gym.control import KINDS
    from fohflc_gym.provenance import display_path

    budget = parse_budget(args.budget, minimum=args.pop_size if isinstance(args.pop_size, int)
                          else 25, why="one generation of NSGA-II")
    if not isinstance(args.pop_size, int) or args.pop_size < 4:
        raise ValueError(f"--pop-size must be an integer >= 4, got {args.pop_size!r}")
    screen = parse_budget(args.screen_budget, minimum=args.pop_size,
                          why="one generation of NSGA-II", flag="--screen-budget")
    if args.profile not in PROFILES:
        raise ValueError(f"--profile must be one of {list(PROFILES)}, got {args.profile!r}")
    periods = sorted(set(args.periods))
    if any(not (p > 0 and math.isfinite(p)) for p in periods):
        raise ValueError(f"--periods must be periods > 0 s, got {args.periods}")
    if LEARNED_DT not in periods and not args.no_rl:
        raise ValueError(f"the learned policies act at {LEARNED_DT:g} s: include it in "
                         "--periods or pass --no-rl")
    scenarios = resolve_scenarios(args.scenarios)
    if "nominal" not in scenarios:
        raise ValueError("--scenarios must include nominal (the designs are tuned on it)")
    if args.seeds < 1:
        raise ValueError(f"--seeds must be >= 1, got {args.seeds}")
    if not 1 <= args.screen_seeds <= args.seeds:
        raise ValueError(f"--screen-seeds must be in [1, --seeds], got {args.screen_seeds}")
    if not isinstance(args.noise_draws, int) or not 1 <= args.noise_draws < DRAW_STRIDE:
        raise ValueError(f"--noise-draws must be an integer in [1, {DRAW_STRIDE}), got "
                         f"{args.noise_draws!r}")
    kinds = list(dict.fromkeys(args.kinds))
    bad = [k for k in kinds if k not in KINDS]
    if bad or not kinds:
        raise ValueError(f"--kinds takes registered kinds {sorted(KINDS)}, got {args.kinds}")
    ab = args.activity_budgets
    if ab is None:
        budgets = dict(ACTIVITY_BUDGETS)
    else:
        if len(ab) != 3 or any(not (math.isfinite(v) and v > 0) for v in ab) or \
                list(ab) != sorted(set(ab)):
            raise ValueError(f"--activity-budgets takes three increasing activities > 0 N m/s, "
                             f"got {ab}")
        budgets = dict(zip(ACTIVITY_BUDGETS, (float(v) for v in ab), strict=True))
    pipelines = parse_pipelines(args.pipelines)
    nmpc_budget = parse_budget(getattr(args, "nmpc_budget", NMPC_BUDGET), minimum=NMPC_NESTS,
                               why=f"one batch of the cuckoo search's {NMPC_NESTS} nests",
                               flag="--nmpc-budget")
    if not getattr(args, "no_nmpc", False) and [q for q in periods if q in NMPC_PERIODS]:
        import importlib.util

        if importlib.util.find_spec("casadi") is None:
            raise ValueError("NMPC needs casadi (pip install -e '.[mpc]'); or pass --no-nmpc")
    nmpc_at = getattr(args, "nmpc_periods", None)
    if nmpc_at is not None:
        bad = [q for q in nmpc_at if q not in NMPC_PERIODS or q not in periods]
        if bad or not nmpc_at:
            raise ValueError(f"--nmpc-periods takes periods among {list(NMPC_PERIODS)} that "
                             f"--periods holds, got {nmpc_at}")
        nmpc_at = sorted(set(nmpc_at))
    models = learned_models(getattr(args, "learned_models", None) or [], args.no_rl)
    sim_dt = _scenario("nominal", args.duration).sim_dt
    cfg = {"budget": budget, "screen_budget": screen, "screen_seeds": args.screen_seeds,
           "pop_size": args.pop_size, "profile": args.profile, "periods": periods,
           "seeds": list(range(args.seeds)), "scenarios": scenarios,
           "duration": args.duration, "reps": args.reps, "noise_draws": args.noise_draws,
           "kinds": kinds, "activity_budgets": budgets, "pipelines": pipelines,
           "learned": not args.no_rl, "nmpc": not getattr(args, "no_nmpc", False),
           "nmpc_budget": nmpc_budget,
           **({} if nmpc_at is None else {"nmpc_periods": nmpc_at}),
           "learned_models": {n: [display_path(m) for m in ms] for n, ms in models.items()}}
    for p in periods:  # whole RK4 steps, whole-period delays, every pipeline buildable
        check.control_dt(p, sim_dt)
        for name in pipelines:
            try:
                dep, _ = conditions(cfg, name, p, 0)
            except (TypeError, ValueError) as exc:
                raise ValueError(f"--pipelines {name}: {exc}") from None
            if dep is not None:
                dep.delay_samples(p)
    for name in pipelines:
        try:
            conditions(cfg, name, None, 0)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"--pipelines {name}: {exc}") from None
    return cfg, models


def check_learned_extension(recorded: dict, given: dict) -> None:
    """Refuse a resume whose ``--learned-models`` changes or drops an entry the study records.

    Parameters
    ----------
    recorded : dict
        The recorded configuration's ``learned_models`` (name -> model paths).
    given : dict
        This run's.

    Raises
    ------
    ValueError
        Naming the entries changed or missing.
    """
    bad = sorted(n for n, ms in recorded.items() if given.get(n) != ms)
    if bad:
        raise ValueError(f"--learned-models: a resumed study may add entries, not change or drop "
                         f"the recorded {bad}; pass them as recorded (study.json's "
                         "config.learned_models), or --overwrite to start afresh")


def run(args: argparse.Namespace) -> int:
    """``fohflc study fair``: check the options and the folder, then run the study."""
    cfg, models = check_args(args)
    record = Path(args.out) / "study.json"
    if args.resume and record.is_file():  # before the folder is touched
        try:
            old = json.loads(record.read_text()).get("config", {}).get("learned_models", {})
        except ValueError:
            old = {}  # StudyFolder names the unreadable record
        check_learned_extension(old or {}, cfg["learned_models"])
    with StudyFolder(args.out, "fair", OUT_FILES, ("cells", "tuning"), resume=args.resume,
                     overwrite=args.overwrite, config=cfg, extendable=EXTENDABLE,
                     create=("cells",)) as out:
        return _run(args, cfg, models, out)


def run_screen_cell(kind: str, period: float | None, pipeline: str, seed: int, budget: int,
                    cfg: dict, out: Path, progress=None) -> dict:
    """A screening cell (`run_cell` with ``judged=False``), in `run_cells`'s form."""
    return run_cell(kind, period, pipeline, seed, budget, cfg, out, progress, judged=False)


def _screen(cfg: dict, out: Path, bar, executor: str | None = None) -> tuple[dict, dict]:
    """The pipeline per (kind, period) and the screening's numbers (empty with one
    pipeline): each pipeline tuned at the screening budget on the first seeds; the chosen
    one has the lowest median tuning COF at the middle activity budget."""
    from fohflc.studies.toolkit import run_cells

    names = list(cfg["pipelines"])
    chosen: dict = {}
    numbers: dict = {}
    mid = list(cfg["activity_budgets"])[1]
    jobs: dict = {}
    for p in study_periods(cfg):
        for k in cfg["kinds"]:
            if p is None or len(names) == 1:
                chosen[(k, p)] = "plain" if p is None else names[0]
                continue
            for name in applicable(k, cfg["pipelines"]):
                for s in cfg["seeds"][:cfg["screen_seeds"]]:
                    jobs[(k, p, name, s)] = (k, p, name, s, cfg["screen_budget"], cfg, out)
    done = run_cells(run_screen_cell, jobs, cfg["screen_budget"], bar, executor,
                     label=lambda j: f"screening {j[0]} {period_label(j[1])} {j[2]} seed {j[3]}")
    cofs: dict = {}
    for (k, p, name, _s), rec in done.items():
        d = rec["designs"][mid]
        cofs.setdefault((k, p), {}).setdefault(name, []).append(
            math.inf if d is None else d["tuning"]["cof"])
    for (k, p), per in cofs.items():
        med = {name: float(np.median(v)) for name, v in per.items()}
        chosen[(k, p)] = min(med, key=med.__getitem__)
        numbers[(k, period_label(p))] = med
    return chosen, numbers


def nmpc_periods(cfg: dict) -> list[float]:
    """The periods of ``cfg`` at which NMPC runs (none with ``--no-nmpc``; ``--nmpc-periods``
    when given, else every one of `NMPC_PERIODS` among ``--periods``)."""
    if not cfg["nmpc"]:
        return []
    return [p for p in cfg["periods"] if p in cfg.get("nmpc_periods", NMPC_PERIODS)]


def _run(args: argparse.Namespace, cfg: dict, models: dict[str, list[str]], out: Path) -> int:
    from tqdm.auto import tqdm

    from fohflc._labels import LABELS
    from fohflc.studies.toolkit import run_cells
    from fohflc_gym.plots import controller_colors, plot_error_series, plot_fronts
    from fohflc_gym.provenance import display_path, provenance, write_json

    t0 = time.perf_counter()
    executor = getattr(args, "executor", None)
    n_pipe = len(cfg["pipelines"])
    screened = 0 if n_pipe == 1 else sum(
        len(applicable(k, cfg["pipelines"])) for k in cfg["kinds"]) * len(cfg["periods"]) * \
        cfg["screen_seeds"] * cfg["screen_budget"]
    jobs = [(k, p, s) for p in study_periods(cfg) for k in cfg["kinds"] for s in cfg["seeds"]]
    nmpc_jobs = [(p, s) for p in nmpc_periods(cfg) for s in cfg["seeds"]]
    bar = tqdm(total=screened + len(jobs) * cfg["budget"] + len(nmpc_jobs) * cfg["nmpc_budget"],
               unit="eval", desc="fair study", disable=args.quiet)
    chosen, screening = _screen(cfg, out, bar, executor)
    cells: dict = {}
    done = run_cells(run_cell, {(k, p, s): (k, p, chosen[(k, p)], s, cfg["budget"], cfg, out)
                                for k, p, s in jobs}, cfg["budget"], bar, executor,
                     label=lambda j: f"{j[0]} {period_label(j[1])} {chosen[(j[0], j[1])]} "
                                     f"seed {j[2]}")
    for (k, p, _s), rec in done.items():
        cells.setdefault((k, p), []).append(rec)
    done = run_cells(run_nmpc_cell, {(p, s): (p, s, cfg["nmpc_budget"], cfg, out)
                                     for p, s in nmpc_jobs}, cfg["nmpc_budget"], bar, executor,
                     label=lambda j: f"nmpc {period_label(j[0])} seed {j[1]}")
    for (p, _s), rec in done.items():
        cells.setdefault(("nmpc", p), []).append(rec)
        chosen[("nmpc", p)] = "plain"
    bar.close()
    learned: dict = {}
    if cfg["learned"]:
        for name in LEARNED:
            learned[name] = [run_learned(name, 0, cfg, out)]
        for name, paths in models.items():
            learned[name] = [run_learned(name, i, cfg, out, model=m)
                             for i, m in enumerate(paths)]
    summary = summarise(cells, learned, cfg, chosen)
    faces = face_counts(cells)
    ff = feedforward_activity(cfg["duration"])
    grid = np.geomspace(1.0, 1e5, 61)
    curves = {period_label(p): {k: front_curves(cells[(k, p)], grid, cfg["reps"])
                                for k in cfg["kinds"]} for p in study_periods(cfg)}
    points: dict[str, dict] = {}
    for p in nmpc_periods(cfg):  # one judged design per seed: a marker each
        recs = cells[("nmpc", p)]
        points.setdefault(period_label(p), {})["nmpc"] = (
            [r["design"]["judged_nominal_activity"] for r in recs],
            [float(np.mean([row["cof"] for row in
                            r["design"]["rows"][cfg["scenarios"].index("nominal")]]))
             for r in recs])
    if cfg["learned"]:
        points.setdefault(period_label(LEARNED_DT), {}).update({
            n: (float(np.median([np.mean([r["activity"] for r in rec["rows"][0]])
                                 for rec in recs])),
                float(np.median([np.mean([r["cof"] for r in rec["rows"][0]])
                                 for rec in recs])))
            for n, recs in learned.items()})
    colors = controller_colors([*cfg["kinds"], *(["nmpc"] if nmpc_jobs else []), *learned])
    plot_fronts(curves, out / "fronts.png", budgets=cfg["activity_budgets"], points=points,
                colors=colors, labels=LABELS)
    mid = list(cfg["activity_budgets"])[1]
    plot_error_series(error_series(summary, cells, learned, models, cfg, mid), out / "errors.png",
                      title=f"nominal scenario, winner at the `{mid}` budget and FOHFLC",
                      labels=LABELS)
    (out / "report.md").write_text(report_markdown(summary, faces, screening, cfg, ff))
    (out / "cells.csv").write_text(cells_csv(cells))
    wall = time.perf_counter() - t0
    conditions_ = {**cfg, "torque_limit": DEFAULT_TORQUE_LIMIT,
                   "profile_values": PROFILES[cfg["profile"]],
                   "eval_noise": f"{EVAL_NOISE_OFFSET} + {DRAW_STRIDE} seed + draw",
                   "feedforward_activity": ff, "families": families(cfg["scenarios"]),
                   "cond_perturbations": COND_PERTURBATIONS}
    write_json(out / "study.json", {
        "study": "fair", "config": cfg, "conditions": conditions_, "summary": summary,
        "faces": faces, "fronts": curves,
        "screening": {f"{k}-{p}": v for (k, p), v in screening.items()},
        "pipelines_chosen": {f"{k}-{period_label(p)}": v for (k, p), v in chosen.items()},
        "cells": {f"{k}-{period_label(p)}": recs for (k, p), recs in cells.items()},
        "learned": learned, "wall_time_s": round(wall, 1),
        "provenance": provenance(conditions_)})
    print((out / "report.md").read_text().split("## Scores per entry")[0])
    print(f"wrote {display_path(out / 'report.md')}, study.json, cells.csv, fronts.png, "
          f"errors.png in {wall:.0f} s")
    return 0


def add_arguments(p: argparse.ArgumentParser) -> None:
    from fohflc._options import add_budget
    from fohflc.studies._cli import add_study_output

    add_budget(p, "quick", minimum=4,
               what="evaluations per tune (NSGA-II: at least one generation, --pop-size)")
    p.add_argument("--screen-budget", default=SCREEN_BUDGET,
                   help="evaluations per screening tune (only with more than one pipeline)")
    p.add_argument("--screen-seeds", type=int, default=SCREEN_SEEDS,
                   help="tuning seeds 0..N-1 of the pipeline screening")
    p.add_argument("--seeds", type=int, default=5, help="tuning seeds 0..N-1")
    p.add_argument("--pop-size", type=int, default=POP_SIZE, help="NSGA-II population")
    p.add_argument("--profile", default="industrial", choices=list(PROFILES),
                   help="sensor and actuator conditions")
    p.add_argument("--periods", type=float, nargs="+", default=list(PERIODS),
                   help="control periods [s] (besides the continuous reference)")
    p.add_argument("--scenarios", nargs="+", default=["all"],
                   help="evaluation scenarios ('all': the 16; nominal among them)")
    p.add_argument("--kinds", nargs="+", default=list(CONTROLLERS),
                   help="controller kinds tuned")
    p.add_argument("--noise-draws", type=int, default=NOISE_DRAWS,
                   help="evaluation noise draws per (seed, scenario)")
    p.add_argument("--activity-budgets", type=float, nargs=3, default=None,
                   metavar=("QUIET", "MODERATE", "BRISK"),
                   help="the three activity budgets [N m/s] (default: "
                        + ", ".join(f"{k} {v:g}" for k, v in ACTIVITY_BUDGETS.items()) + ")")
    p.add_argument("--pipelines", default=None,
                   help="JSON object (or file) of pipeline name -> Deployment/OperatorOptions "
                        "fields; must hold \"plain\": {} (default: plain only)")
    p.add_argument("--learned-models", nargs="+", metavar="NAME=GLOB", default=None,
                   help="more learned entries, one model zip per training seed (a resumed run "
                        "may add entries: better-trained policies join without re-tuning)")
    p.add_argument("--duration", type=float, default=None,
                   help="shorten every scenario to this many seconds (smoke runs and tests)")
    p.add_argument("--reps", type=int, default=10_000, help="bootstrap replicates")
    p.add_argument("--no-rl", action="store_true",
                   help="leave out the learned policies (they act at 0.01 s)")
    p.add_argument("--nmpc-budget", default=NMPC_BUDGET,
                   help=f"evaluations of each NMPC weight tune (one per seed at "
                        f"{' and '.join(f'{q:g}' for q in NMPC_PERIODS)} s among --periods; "
                        f"at least {NMPC_NESTS}; default %(default)s)")
    p.add_argument("--nmpc-periods", type=float, nargs="+", default=None,
                   help="NMPC only at these of its periods (default: every one of "
                        f"{' and '.join(f'{q:g}' for q in NMPC_PERIODS)} s among --periods); "
                        "a resumed run may add the others")
    p.add_argument("--no-nmpc", action="store_true",
                   help="leave out NMPC (it runs at "
                        f"{' and '.join(f'{q:g}' for q in NMPC_PERIODS)} s)")
    from fohflc._options import add_executor

    add_executor(p, "each cell (a tune and its judgement; the screening's tunes too)")
    add_study_output(p, "runs/fair")
    from fohflc._options import add_progress

    add_progress(p)


def main(argv: list[str] | None = None) -> int:
    from fohflc.studies._cli import standalone

    return standalone("fair", __doc__, add_arguments, run, argv)


if __name__ == "__main__":
    raise SystemExit(main())
