"""Does FOHFLC's advantage survive a digital controller with real sensors and actuators?

The paper's world is continuous-time control with perfect sensing and no actuator limit. This
study tunes FOHFLC, IOHFLC, PID and the model-based baselines (computed torque ``ctc`` and PD
with gravity compensation ``pd-gravity``, on a designer's model that does not know the payload)
again at several control periods under the conditions of a
real arm (20 N m torque limit, a slew-limited actuator, an encoder, sensor noise and a
one-sample delay: `PROFILES`), over several tuning seeds, evaluates every tuned controller
on the paper's 16 scenarios under the same conditions (with evaluation noise other than the
tuning noise), and reports per period the ranking with its uncertainty across seeds
(`fohflc_gym.stats`), analogues of the paper's Tables 4-6, effort and chatter, and the COF
against the control period. The continuous-time controller (ideal sensing, 20 N m) is the
reference; the shipped learned policies are evaluated at their 10 ms period, and nonlinear MPC
(`agents.nmpc.NMPC`, not tuned, on the same designer's model) at the periods of
`NMPC_PERIODS` it is run at, with its solve times and failed solves recorded. FOHFLC's
tuned gains are also run with the Grunwald-Letnikov realisation of its operators.

    fohflc study deployment --budget quick --out docs/results/deployment

Two variants. ``--objective scenarios-mean`` tunes the sampled controllers robustly, on the
mean COF over a design set (`DESIGN_SET`: the heaviest and the lightest constant payload and
``dist-both``, or ``--design-scenarios``), and judges them on the scenarios outside it.
``--learned-models NAME=GLOB`` adds learned entries trained elsewhere (e.g. under the same
profile), one model zip per training seed, beside the shipped ones.

Every tune is checkpointed (``tuning/``) and every finished cell saved (``cells/``), so an
interrupted run continues with ``--resume``; a saved cell is re-checked (its nominal
evaluation is recomputed and must match bit for bit) before it is used.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from dataclasses import field as dataclass_field
from pathlib import Path
from typing import Any, TypedDict

import numpy as np

from fohflc.studies._report import with_interval
from fohflc.studies.toolkit import (
    CONTROLLERS,
    EVAL_NOISE_OFFSET,
    LEARNED,
    LEARNED_DT,
    StudyFolder,
    baselines,
    config_differences,
    learned_cell,
    parse_budget,
    period_label,
    resolve_kinds,
    resolve_scenarios,
)
from fohflc.studies.toolkit import study_scenario as _scenario
from fohflc_gym.deployment import PROFILES as _PROFILES
from fohflc_gym.deployment import Deployment
from fohflc_gym.validation import DEFAULT_TORQUE_LIMIT

PERIODS = (1e-4, 1e-3, 1e-2)
#: Conditioning of a cell: its tuned gains moved by 0..N-1 ulp (every entry, alternating
#: direction) and run again on the nominal scenario; the COF's spread over them, relative to
#: their median, is how far the last bit moves the answer (a chaotic loop: tens of per cent).
COND_PERTURBATIONS = 8
#: NMPC runs at these periods (where they are among the study's): at 1e-4 s a solve takes ~10x
#: the period on this machine (agents/nmpc.py), and 40,000 solves per episode.
NMPC_PERIODS = (1e-3, 1e-2)
class NMPCSettings(TypedDict):
    """The `agents.nmpc.NMPC` arguments the study sets (typed for ``**``)."""

    horizon: int
    solver: str


#: NMPC settings of the study: the policy's defaults but CasADi's own SQP, which solves the
#: same NLP ~3x faster than IPOPT here (same torques to ~1e-8).
NMPC_SETTINGS: NMPCSettings = {"horizon": 10, "solver": "sqpmethod"}
GL_MEMORY = 0.5
#: The robust variant (``--objective scenarios-mean``): the design set a controller is tuned
#: on (the mean COF over it), at least the heaviest and the lightest payload and a disturbance;
#: it is judged on the other scenarios. The two payload scenarios are the nominal one with the
#: payload held at the heaviest and the lightest level of Fig. 2 for the whole run.
DESIGN_SET = ("payload-heaviest", "payload-lightest", "dist-both")
OBJECTIVES = ("nominal", "scenarios-mean")
#: Sensor and actuator conditions (their owner is `fohflc_gym.deployment`; re-exported
#: here, where the study's records and reports name them).
PROFILES = _PROFILES


def study_periods(cfg: dict) -> list[float | None]:
    """The periods a run tunes and reports: ``None`` (continuous) and ``cfg["periods"]``; a
    robust run only the sampled ones (the paper's world has no sensors to be robust to, and
    its continuous reference is the nominal run's)."""
    sampled: list[float | None] = list(cfg["periods"])
    return sampled if cfg.get("objective", "nominal") != "nominal" else [None, *sampled]


def study_kinds(cfg: Mapping) -> tuple[str, ...]:
    """The kinds a run tunes: its recorded ``kinds``, else the documented `CONTROLLERS` (a
    configuration records ``kinds`` only when they differ from those)."""
    return tuple(cfg.get("kinds", CONTROLLERS))


def deployment_for(profile: str, period: float, noise_seed: int):
    """The `fohflc_gym.deployment.Deployment` of ``profile`` at ``period`` [s]
    (`fohflc_gym.deployment.Deployment.from_profile`)."""
    return Deployment.from_profile(profile, period, noise_seed)


# -- one cell: tune a controller at a period with a seed, then evaluate it ---------------------

def _objective(kind: str, period: float | None, seed: int, cfg: dict):
    from fohflc_gym.objective import ControllerObjective, tuning_objective

    sc = _scenario("nominal", cfg["duration"])
    if cfg.get("objective", "nominal") != "nominal":
        if period is None:
            raise ValueError("the robust variant tunes sampled controllers only")
        return tuning_objective(kind, timing="sampled", objective=cfg["objective"],
                                design_scenarios=[_scenario(n, cfg["duration"])
                                                  for n in cfg["design_scenarios"]],
                                noise_seeds=(seed,), control_dt=period,
                                torque_limit=DEFAULT_TORQUE_LIMIT,
                                deployment=deployment_for(cfg["profile"], period, seed))
    if period is None:
        return ControllerObjective(kind, sc, "continuous", None, torque_limit=DEFAULT_TORQUE_LIMIT)
    return ControllerObjective(kind, sc, "sampled", period, torque_limit=DEFAULT_TORQUE_LIMIT,
                               deployment=deployment_for(cfg["profile"], period, seed))


#: The design spaces a cell can be tuned in: the kind's layout box (the paper's: gains in
#: [1e-4, 300]) or its registered `design_space` (the fair study's, faces named).
DESIGN_SPACES = ("paper", "fair")


def tuning_space(kind: str, f, design_space: str = "paper") -> tuple[np.ndarray, list[str]]:
    """The bounds and per-dimension scales a cell's tuner searches.

    Parameters
    ----------
    kind : str
        The controller kind.
    f : ControllerObjective
        The cell's objective (its layout box is the paper's space).
    design_space : str
        ``"paper"`` (the layout's box) or ``"fair"`` (the kind's registered
        `fohflc_gym.control.base.DesignSpace`).

    Returns
    -------
    tuple
        ``(bounds, scale)``: (d, 2) bounds and ``"log"``/``"linear"`` per dimension.
    """
    if design_space == "paper":
        return f.bounds, f.scale
    if design_space != "fair":
        raise ValueError(f"design_space must be one of {list(DESIGN_SPACES)}, got "
                         f"{design_space!r}")
    from fohflc_gym.control import get_kind

    space = get_kind(kind).search_space()
    return (np.array(space.bounds, dtype=np.float64),
            ["log" if v else "linear" for v in space.log_scale])


def evaluate_gains(kind: str, x: np.ndarray, period: float | None, noise_seed: int, cfg: dict,
                   scenarios: list[str], options=None) -> list[dict]:
    """Rows (IAE, COF, peak torque, effort, torque variation, diverged) on ``scenarios``."""
    from fohflc_gym.control.options import DEFAULT_OPTIONS
    from fohflc_gym.evaluate import evaluate_batch

    rows = []
    for name in scenarios:
        sc = _scenario(name, cfg["duration"])
        if period is None:
            r = evaluate_batch(kind, x[None, :], sc, "continuous", None,
                               options or DEFAULT_OPTIONS, torque_limit=DEFAULT_TORQUE_LIMIT)[0]
        else:
            r = evaluate_batch(kind, x[None, :], sc, "sampled", period,
                               options or DEFAULT_OPTIONS, torque_limit=DEFAULT_TORQUE_LIMIT,
                               deployment=deployment_for(cfg["profile"], period, noise_seed))[0]
        rows.append(r.row(name))
    return rows


def _cell_config(kind: str, period: float | None, seed: int, cfg: dict) -> dict:
    from fohflc_gym.control import code_identity

    dep = None if period is None else deployment_for(cfg["profile"], period, seed).to_dict()
    return {"controller": kind, "period": period, "seed": seed, "budget": cfg["budget"],
            "tuner": "cuckoo", "duration": cfg["duration"], "scenarios": cfg["scenarios"],
            "profile": cfg["profile"] if period is not None else None, "deployment": dep,
            "torque_limit": DEFAULT_TORQUE_LIMIT, "gl_memory": GL_MEMORY,
            # only a robust run names its objective, so the nominal runs' cells stay valid
            **({} if cfg.get("objective", "nominal") == "nominal" else
               {"objective": cfg["objective"], "design_scenarios": cfg["design_scenarios"]}),
            # likewise the design space: named only when it is not the paper's box
            **({} if cfg.get("design_space", "paper") == "paper" else
               {"design_space": cfg["design_space"]}),
            # a kind of the user's: its file's SHA-256, so a cell of other code is not reused
            **({} if (code := code_identity(kind)) is None else {"kind_code": code})}


def run_cell(kind: str, period: float | None, seed: int, cfg: dict, out: Path,
             progress=None) -> dict:
    """Tune (checkpointed, resumable) and evaluate one (controller, period, seed) cell; the
    cell's record is saved to ``out/cells`` and reused, after a check, on the next run."""
    from fohflc_gym.control.options import OperatorOptions
    from fohflc_gym.provenance import json_safe, write_json
    from tuners.cuckoo import CuckooSearch

    key = f"{kind}-{period_label(period)}-seed{seed}"
    path = out / "cells" / f"{key}.json"
    config = _cell_config(kind, period, seed, cfg)
    if path.exists():
        rec = json.loads(path.read_text())
        if rec.get("config") != json_safe(config):
            old = rec.get("config") or {}
            diff = config_differences(json_safe(config), old, dict.fromkeys([*config, *old]))
            raise ValueError(f"{path} is from another configuration of the study ("
                             f"{'; '.join(diff)}); pass the same options (a --kind-module "
                             "unchanged), or --overwrite to start afresh")
        x = np.array(rec["tune"]["x"])
        again = evaluate_gains(kind, x, period, EVAL_NOISE_OFFSET + seed, cfg,
                               [rec["rows"][0]["scenario"]])[0]
        if again["cof"] != rec["rows"][0]["cof"]:
            raise ValueError(f"{path} does not match a re-evaluation of its gains (COF "
                             f"{again['cof']!r} against {rec['rows'][0]['cof']!r}): it was "
                             "edited, or the engine changed; pass --overwrite")
        return rec
    f = _objective(kind, period, seed, cfg)
    bounds, scale = tuning_space(kind, f, cfg.get("design_space", "paper"))
    res = CuckooSearch().minimize(f, bounds, budget=cfg["budget"], seed=seed, scale=scale,
                                  checkpoint=out / "tuning" / key, resume=True,
                                  callback=progress)
    rows = evaluate_gains(kind, res.x, period, EVAL_NOISE_OFFSET + seed, cfg, cfg["scenarios"])
    rec = {"config": config,
           "tune": {"x": res.x.tolist(), "params": f.params(res.x), "fun": res.fun,
                    "nfev": res.nfev, "wall_s": res.wall_time},
           "rows": rows}
    if kind == "fohflc" and period is not None:
        gl = OperatorOptions(fo_discretization="grunwald-letnikov", gl_memory=GL_MEMORY)
        rec["rows_gl"] = evaluate_gains(kind, res.x, period, EVAL_NOISE_OFFSET + seed, cfg,
                                        cfg["scenarios"], options=gl)
    write_json(path, rec)
    return rec


def run_learned(name: str, seed: int, cfg: dict, out: Path, model: str | None = None) -> dict:
    """A learned policy at its 10 ms period under the profile's conditions: a shipped one
    (``name``) with evaluation noise seed ``EVAL_NOISE_OFFSET + seed``, or the model zip
    ``model`` (one training seed of the entry ``name``; its SHA-256 is part of the cell's
    configuration, so another model is never mistaken for it)."""
    from agents.rl.policies import load_learned
    from fohflc_gym.provenance import write_json

    path = out / "cells" / f"{name}-{period_label(LEARNED_DT)}-noise{seed}.json"
    dep = deployment_for(cfg["profile"], LEARNED_DT, EVAL_NOISE_OFFSET + seed)
    config, rec = learned_cell(path, {
        "policy": name, "period": LEARNED_DT, "noise_seed": dep.noise_seed,
        "profile": cfg["profile"], "deployment": dep.to_dict(), "duration": cfg["duration"],
        "scenarios": cfg["scenarios"]}, model)
    if rec is not None:
        return rec  # float64 policies: checked by the tests of agents.rl, not re-run here
    pol = load_learned(name if model is None else model)
    rec = {"config": config, "rows": _learned_rows(pol, dep, cfg, cfg["scenarios"])}
    write_json(path, rec)
    return rec


def _learned_rows(pol, dep, cfg: dict, scenarios: list[str]) -> list[dict]:
    from fohflc_gym.evaluate import evaluate

    # one env episode per scenario, reset with the deployment's noise seed (`evaluate`)
    return [evaluate(pol, _scenario(sc_name, cfg["duration"]), timing="sampled",
                     control_dt=LEARNED_DT, torque_limit=DEFAULT_TORQUE_LIMIT,
                     deployment=dep).row(sc_name)
            for sc_name in scenarios]


def learned_conditioning(rec: dict, cfg: dict, out: Path, model: str | None = None) -> dict:
    """The conditioning of a learned entry's cell: its network's float64 weights and biases
    moved by 0..`COND_PERTURBATIONS`-1 ulp (`ulp_perturbed`, every entry) and run again on
    the nominal scenario; saved beside the cell (``.cond.json``) and reused when its
    configuration matches. A residual agent's base gains are left as they are. ``model``:
    the zip of an entry trained elsewhere (`run_learned`), None for a shipped one."""
    import copy

    from agents.rl.policies import load_learned
    from fohflc_gym.provenance import json_safe

    c = rec["config"]
    path = out / "cells" / f"{c['policy']}-{period_label(LEARNED_DT)}-noise" \
        f"{c['noise_seed'] - EVAL_NOISE_OFFSET}.cond.json"
    config = json_safe({"cell": c, "perturbations": COND_PERTURBATIONS, "scenario": "nominal",
                        "perturbed": "network weights and biases"})
    if (old := _cached_conditioning(path, config)) is not None:
        return old
    pol = load_learned(c["policy"] if model is None else model)
    if pol.f64 is None:
        raise ValueError(f"{c['policy']}: conditioning needs the float64 policy")
    dep = deployment_for(cfg["profile"], LEARNED_DT, c["noise_seed"])
    cofs = []
    for k in range(COND_PERTURBATIONS):
        p = copy.copy(pol)
        p.f64 = copy.deepcopy(pol.f64)
        for la in p.f64.layers:
            la.weight = ulp_perturbed(la.weight.ravel(), k).reshape(la.weight.shape)
            la.bias = ulp_perturbed(la.bias, k)
        cofs.append(_learned_rows(p, dep, cfg, ["nominal"])[0]["cof"])
    return _save_conditioning(path, config, cofs)


def ulp_perturbed(x: np.ndarray, k: int) -> np.ndarray:
    """``x`` moved by ``k`` ulp per entry, up for even entries and down for odd ones."""
    up = np.where(np.arange(x.size) % 2 == 0, np.inf, -np.inf)
    for _ in range(k):
        x = np.nextafter(x, up)
    return x


def _cached_conditioning(path: Path, config: dict) -> dict | None:
    """A saved conditioning record at ``path`` if it was measured for ``config``, else None."""
    if path.exists():
        old = json.loads(path.read_text())
        if old.get("config") == config:
            return old
    return None


def _save_conditioning(path: Path, config: dict, cofs: list[float]) -> dict:
    """The conditioning record of ``cofs`` (their spread relative to their median), saved."""
    from fohflc_gym.provenance import write_json

    med = float(np.median(cofs))
    cond = {"config": config, "cofs": cofs,
            "spread": float((max(cofs) - min(cofs)) / med) if med > 0 else 0.0}
    write_json(path, cond)
    return cond


def conditioning(rec: dict, cfg: dict, out: Path) -> dict:
    """The conditioning of a tuned cell (`COND_PERTURBATIONS`), saved beside the cell in
    ``cells/<key>.cond.json`` and reused when its configuration and gains match."""
    from fohflc_gym.provenance import json_safe

    c = rec["config"]
    kind, period, seed = c["controller"], c["period"], c["seed"]
    path = out / "cells" / f"{kind}-{period_label(period)}-seed{seed}.cond.json"
    config = json_safe({"cell": c, "x": rec["tune"]["x"], "perturbations": COND_PERTURBATIONS,
                        "scenario": "nominal", "noise_seed": EVAL_NOISE_OFFSET + seed})
    if (old := _cached_conditioning(path, config)) is not None:
        return old
    x = np.array(rec["tune"]["x"])
    cofs = [evaluate_gains(kind, ulp_perturbed(x, k), period, EVAL_NOISE_OFFSET + seed, cfg,
                           ["nominal"])[0]["cof"] for k in range(COND_PERTURBATIONS)]
    return _save_conditioning(path, config, cofs)


def run_nmpc(period: float, seed: int, cfg: dict, out: Path) -> dict:
    """NMPC at ``period`` under the profile's conditions (evaluation noise of ``seed``)."""
    from agents.nmpc import NMPC, evaluate_nmpc
    from fohflc_gym.evaluate import result_row
    from fohflc_gym.provenance import json_safe, write_json

    path = out / "cells" / f"nmpc-{period_label(period)}-noise{seed}.json"
    dep = deployment_for(cfg["profile"], period, EVAL_NOISE_OFFSET + seed)
    config = {"policy": "nmpc", "period": period, "seed": seed, "noise_seed": dep.noise_seed,
              "profile": cfg["profile"], "deployment": dep.to_dict(), "settings": NMPC_SETTINGS,
              "duration": cfg["duration"], "scenarios": cfg["scenarios"],
              "torque_limit": DEFAULT_TORQUE_LIMIT}
    if path.exists():
        rec = json.loads(path.read_text())
        if rec.get("config") != json_safe(config):
            raise ValueError(f"{path} is from another configuration of the study; pass "
                             "--overwrite to start afresh")
        return rec  # solve times are of the machine that ran it: not re-run to be checked
    pol = NMPC(control_dt=period, torque_limit=DEFAULT_TORQUE_LIMIT, **NMPC_SETTINGS)
    rows, solve = [], []
    for sc_name in cfg["scenarios"]:
        r = evaluate_nmpc(pol, _scenario(sc_name, cfg["duration"]), deployment=dep,
                          seed=dep.noise_seed)
        rows.append(result_row(sc_name, r["iae"], r["cof"], r["peak_torque"], r["effort"],
                               r["torque_variation"], r["diverged"]))
        solve.append({"scenario": sc_name, **r["solve_time"]})
    rec = {"config": config, "rows": rows, "solve_time": solve}
    write_json(path, rec)
    return rec


def nmpc_conditioning(rec: dict, cfg: dict, out: Path) -> dict:
    """The conditioning of an NMPC cell: its cost weights (``Q``, ``Qd``, ``R`` and the terminal
    weight, the numbers one would tune) moved by 0..`COND_PERTURBATIONS`-1 ulp
    (`ulp_perturbed`) and run again on the nominal scenario; saved beside the cell
    (``.cond.json``) and reused when its configuration matches. Opt-in
    (``--nmpc-conditioning``): eight NMPC episodes a seed, about 70 s at 1e-3 s here."""
    from agents.nmpc import NMPC, evaluate_nmpc
    from fohflc_gym.provenance import json_safe

    c = rec["config"]
    path = out / "cells" / f"nmpc-{period_label(c['period'])}-noise{c['seed']}.cond.json"
    config = json_safe({"cell": c, "perturbations": COND_PERTURBATIONS, "scenario": "nominal",
                        "perturbed": "Q, Qd, R, terminal_weight"})
    if (old := _cached_conditioning(path, config)) is not None:
        return old
    ref = NMPC(control_dt=c["period"], torque_limit=DEFAULT_TORQUE_LIMIT, **NMPC_SETTINGS)
    w = np.array([*ref.Q, *ref.Qd, *ref.R, ref.terminal_weight], dtype=float)
    dep = deployment_for(cfg["profile"], c["period"], c["noise_seed"])
    cofs = []
    for k in range(COND_PERTURBATIONS):
        v = ulp_perturbed(w, k)
        pol = NMPC(control_dt=c["period"], torque_limit=DEFAULT_TORQUE_LIMIT, Q=v[0:2],
                   Qd=v[2:4], R=v[4:6], terminal_weight=float(v[6]), **NMPC_SETTINGS)
        r = evaluate_nmpc(pol, _scenario("nominal", cfg["duration"]), deployment=dep,
                          seed=dep.noise_seed)
        cofs.append(float(r["cof"]))
    return _save_conditioning(path, config, cofs)


# -- the whole study ------------------------------------------------------------------------------

OUT_FILES = ("study.json", "report.md", "cof_vs_period.png", "cof.csv")
#: Fields of the configuration only some runs have (compared on ``--resume`` even if absent).
OPTIONAL_FIELDS = ("learned_models", "objective", "design_scenarios", "kinds")
#: Fields a resumed study may change (more seeds, another bootstrap).
EXTENDABLE = ("seeds", "reps")


@dataclass(frozen=True)
class DeploymentConfig:
    """The configuration of a deployment study run, as `check_args` builds it.

    What ``--resume`` compares, and the head of the ``config`` a ``study.json`` records (the
    study adds the conditions it fixes, such as the torque limit). Its checks are
    `check_args`'s, which name the flags.

    Parameters
    ----------
    budget : int
        Evaluations per tune (`fohflc.studies.toolkit.parse_budget`).
    profile : str
        The deployment profile, a key of `PROFILES`.
    periods : tuple of float
        Control periods [s], sorted, without repeats.
    seeds : tuple of int
        Tuning seeds.
    scenarios : tuple of str
        Evaluation scenarios (outside the design set for ``scenarios-mean``).
    duration : float or None
        Scenario duration [s] (None: the scenarios' own).
    reps : int
        Bootstrap replicates.
    learned_models : Mapping of str to tuple of str
        More learned entries: name to one model path per training seed (empty: none).
    objective : str
        One of `OBJECTIVES`.
    design_scenarios : tuple of str or None
        The design set of ``scenarios-mean`` (None for ``nominal``).
    kinds : tuple of str
        The controller kinds tuned (`study_kinds`; default: `CONTROLLERS`).
    """

    budget: int
    profile: str
    periods: tuple[float, ...]
    seeds: tuple[int, ...]
    scenarios: tuple[str, ...]
    duration: float | None
    reps: int
    learned_models: Mapping[str, tuple[str, ...]] = dataclass_field(default_factory=dict)
    objective: str = "nominal"
    design_scenarios: tuple[str, ...] | None = None
    kinds: tuple[str, ...] = CONTROLLERS

    def to_dict(self) -> dict[str, Any]:
        """The configuration as recorded: JSON-ready, optional fields only when used.

        Returns
        -------
        dict
            ``budget``, ``profile``, ``periods``, ``seeds``, ``scenarios``, ``duration``,
            ``reps``, then ``learned_models`` if there are any, then ``objective`` and
            ``design_scenarios`` unless the objective is ``nominal``, then ``kinds`` unless
            they are the documented `CONTROLLERS` (so the committed folders resume); sequences
            as lists.
        """
        d: dict[str, Any] = {
            "budget": self.budget, "profile": self.profile, "periods": list(self.periods),
            "seeds": list(self.seeds), "scenarios": list(self.scenarios),
            "duration": self.duration, "reps": self.reps}
        if self.learned_models:
            d["learned_models"] = {n: list(ms) for n, ms in self.learned_models.items()}
        if self.objective != "nominal":
            d["objective"] = self.objective
            d["design_scenarios"] = (None if self.design_scenarios is None else
                                     list(self.design_scenarios))
        if tuple(self.kinds) != CONTROLLERS:
            d["kinds"] = list(self.kinds)
        return d


def _rows_by_entry(cells: dict, learned: dict, period: float | None,
                   kinds: Sequence[str] = CONTROLLERS,
                   newcomers: Mapping[str, Mapping] | None = None) -> dict[str, list]:
    """Entry label -> one list of scenario rows per seed, for the competitors at ``period``
    (``newcomers``: entry -> period -> its records, the scorecard's, `fohflc.studies.score`)."""
    rows = {k: [rec["rows"] for rec in cells[(k, period)]] for k in kinds}
    if ("nmpc", period) in cells:
        rows["nmpc"] = [rec["rows"] for rec in cells[("nmpc", period)]]
    if period is not None:
        rows["fohflc (GL)"] = [rec["rows_gl"] for rec in cells[("fohflc", period)]]
    if period == LEARNED_DT:
        rows.update({n: [rec["rows"] for rec in recs] for n, recs in learned.items()})
    for n, by_period in (newcomers or {}).items():
        if period in by_period:
            rows[n] = [rec["rows"] for rec in by_period[period]]
    return rows


def _stressed(cofs: np.ndarray, entry: dict, sign: float) -> np.ndarray:
    """COFs (seeds, scenarios) scaled per seed by ``1 + sign * spread`` (no conditioning
    measured: unchanged), never below 0."""
    per = entry.get("conditioning_per_seed")
    if per is None:
        return cofs
    return cofs * np.maximum(1.0 + sign * np.asarray(per, dtype=float), 0.0)[:, None]


def conditioning_spreads(recs: list[dict]) -> list[float] | None:
    """Each record's measured conditioning spread, or None unless every record has one."""
    sp = [rec.get("conditioning", {}).get("spread") for rec in recs]
    return None if not sp or None in sp else [float(v) for v in sp]


def pick_winner(comp: dict[str, np.ndarray], info: dict[str, dict], poi: dict[str, tuple],
                candidates: list[str], reps: int) -> dict:
    """The winner among ``candidates`` and how sure it is.

    The winner has the largest smallest probability of improvement over the others (with few
    seeds an IQM is a plain mean, which one bad seed moves, while the probability counts every
    seed-by-seed, scenario-by-scenario comparison); "sure" when each of its 95 % intervals lies
    above 1/2 and stays there with the conditioning folded in.

    Parameters
    ----------
    comp
        entry -> COFs, shape (seeds, scenarios)
    info
        entry -> its summary (``conditioning_per_seed``: the last-bit spread of each seed's
        cell, or None)
    poi
        ``"a < b"`` -> (point, low, high) of `fohflc_gym.stats.poi_ci` for every pair
    candidates
        the entries the winner is chosen among
    reps
        bootstrap replicates

    Returns
    -------
    dict
        ``winner``, ``winner_sure``, ``winner_within_conditioning`` (the entries it beats
        only inside the conditioning), ``winner_poi_low`` and ``winner_poi_low_conditioned``
    """
    from fohflc_gym import stats

    worst = {k: min(poi[f"{k} < {o}"][0] for o in candidates if o != k) for k in candidates}
    best = max(candidates, key=worst.__getitem__)
    lows = {k: poi[f"{best} < {k}"][1] for k in candidates if k != best}
    # Never a winner on a difference inside the conditioning: the probability again with
    # every seed's COFs moved against the winner by that cell's last-bit spread (the
    # winner's up by its spread, the other's down by theirs) must still be above 1/2.
    stressed = {k: stats.poi_ci(_stressed(comp[best], info[best], 1.0),
                                _stressed(comp[k], info[k], -1.0), reps=reps)[1] for k in lows}
    within = [k for k, v in stressed.items() if not v > 0.5 and lows[k] > 0.5]
    return {"winner": best,
            "winner_sure": bool(all(v > 0.5 for v in lows.values()) and not within),
            "winner_within_conditioning": within, "winner_poi_low": lows,
            "winner_poi_low_conditioned": stressed}


def summarise(cells: dict, learned: dict, cfg: dict,
              newcomers: Mapping[str, Mapping] | None = None) -> dict:
    """Per period: IQM and CIs per controller, pairwise probabilities of improvement, winner.

    ``newcomers`` (entry -> period -> records, `fohflc.studies.score`) enter every table at
    the periods they act at, and compete for the winner beside the tuned kinds and NMPC.
    """
    from fohflc_gym import stats

    names = cfg["scenarios"]
    reps = cfg["reps"]
    out: dict[str, Any] = {}
    for period in study_periods(cfg):
        lab = period_label(period)
        by = _rows_by_entry(cells, learned, period, study_kinds(cfg), newcomers)
        comp = {k: np.array([[r["cof"] for r in rows] for rows in seeds_])
                for k, seeds_ in by.items()}
        entry: dict[str, Any] = {"controllers": {}, "poi": {}}
        for k, c in comp.items():
            nom = c[:, names.index("nominal")] if "nominal" in names else c[:, 0]
            recs = cells.get((k, period)) or (learned.get(k, []) if period == LEARNED_DT
                                              else [])
            if newcomers and k in newcomers:
                recs = list(newcomers[k][period])
            spreads = conditioning_spreads(recs)
            entry["controllers"][k] = {
                "conditioning": max(spreads) if spreads else None,
                "conditioning_per_seed": spreads,
                "nominal_iqm": stats.stratified_bootstrap_ci(nom, "iqm", reps),
                "mean16_iqm": stats.stratified_bootstrap_ci(c.mean(axis=1), "iqm", reps),
                "nominal_values": nom.tolist(),
                "diverged_runs": int(sum(r["diverged"] for rows in by[k] for r in rows)),
            }
        keys = list(comp)
        for a in keys:
            for b in keys:
                if a != b:
                    entry["poi"][f"{a} < {b}"] = stats.poi_ci(comp[a], comp[b], reps=reps)
        classical = [k for k in (*study_kinds(cfg), "nmpc", *(newcomers or {})) if k in comp]
        entry.update(pick_winner(comp, entry["controllers"], entry["poi"], classical, reps))
        # FOHFLC against the best of the baselines present: the one FOHFLC is least likely
        # to beat (the same probability the winner is chosen by).
        vs = {k: entry["poi"][f"fohflc < {k}"] for k in baselines() if k in comp}
        top = min(vs, key=lambda k: vs[k][0])
        # ... and with every seed moved in FOHFLC's favour by its cell's last-bit spread.
        cond = stats.poi_ci(_stressed(comp["fohflc"], entry["controllers"]["fohflc"], -1.0),
                            _stressed(comp[top], entry["controllers"][top], 1.0), reps=reps)
        entry["fohflc_vs_best_baseline"] = {"baseline": top, "poi": vs[top], "all": vs,
                                            "poi_conditioned": cond}
        out[lab] = entry
    return out


def report_markdown(cells: dict, learned: dict, summary: dict, cfg: dict,
                    newcomers: Mapping[str, Mapping] | None = None) -> str:
    """The study's ``report.md`` from its records and `summarise`'s summary (``newcomers``:
    the scorecard's entries, `fohflc.studies.score`, in every table at their periods)."""
    kinds = study_kinds(cfg)
    new = dict(newcomers or {})
    names = cfg["scenarios"]
    seeds = cfg["seeds"]
    prof = PROFILES[cfg["profile"]]
    bits = prof["encoder_bits"]
    enc = ("no encoder quantisation" if bits is None else
           f"{bits}-bit encoder ({2 * math.pi / 2 ** bits:.3g} rad)")
    # the documented kinds keep the committed title; other kinds are named (a user's included)
    from fohflc._labels import LABELS

    title = ("FOHFLC, IOHFLC, PID and the model-based baselines" if kinds == CONTROLLERS
             else ", ".join(LABELS[k] for k in kinds))
    lines = [f"# Deployment study: {title} at digital control periods", "",
             f"Budget {cfg['budget']} cuckoo-search evaluations per tune, tuning seeds "
             f"{seeds}, {DEFAULT_TORQUE_LIMIT:g} N m torque limit, profile `{cfg['profile']}`: "
             f"{enc}, sensor noise std {prof['sensor_noise'][0]:g} rad / "
             f"{prof['sensor_noise'][1]:g} rad/s, slew limit {prof['torque_rate_limit']:g} "
             f"N m/s, delay {prof['delay_samples']} control period. "
             + ("Tuned on the nominal scenario" if cfg.get("objective", "nominal") == "nominal"
                else "Tuned robustly: the mean COF over the design set "
                + ", ".join(f"`{n}`" for n in cfg["design_scenarios"]))
             + " (noise seed = tuning seed), evaluated on "
             f"{len(names)} scenarios with noise seed {EVAL_NOISE_OFFSET} + tuning seed"
             + ("" if cfg.get("objective", "nominal") == "nominal"
                else " (those outside the design set)") + ". "
             + ("`continuous`: the controller in continuous time with ideal sensing (the "
                f"paper's world, but with the {DEFAULT_TORQUE_LIMIT:g} N m limit). "
                if None in study_periods(cfg) else "") + "Intervals: 95 %, "
             f"stratified bootstrap over seeds ({cfg['reps']} replicates).", ""]
    lines += ["## Who wins at each period", "",
              "| period [s] | winner (largest worst-case P(better) over the others) | sure? "
              "| P(winner better) lower 95 % bounds |", "|---|---|---|---|"]
    for lab, e in summary.items():
        lows = ", ".join(f"vs {k}: {v:.2f}" for k, v in e["winner_poi_low"].items())
        sure = "yes" if e["winner_sure"] else "no"
        if e.get("winner_within_conditioning"):
            sure += " (within the conditioning against " + ", ".join(
                e["winner_within_conditioning"]) + ")"
        lines.append(f"| {lab} | {e['winner']} | {sure} | {lows} |")
    lines += ["", "## FOHFLC against the best baseline", "",
              "P(FOHFLC better) over seed x scenario pairs against each of `ctc`, `pd-gravity` "
              "and `nmpc` (where run), 95 % CI (above 1/2: FOHFLC better; below: the "
              "baseline); the best baseline is the one FOHFLC is least likely to beat.", "",
              "| period [s] | best baseline | P(FOHFLC better than it) | the same with the "
              "conditioning in FOHFLC's favour | against each |", "|---|---|---|---|---|"]
    for lab, e in summary.items():
        fb = e["fohflc_vs_best_baseline"]
        each = ", ".join(f"{k}: {with_interval(v)}" for k, v in fb["all"].items())
        lines.append(f"| {lab} | {fb['baseline']} | {with_interval(fb['poi'])} | "
                     f"{with_interval(fb['poi_conditioned'])} | {each} |")
    nm = {p: recs for (k, p), recs in cells.items() if k == "nmpc"}
    if nm:
        lines += ["", "## NMPC solve times (per control step, this machine)", "",
                  "| period [s] | median [ms] | p99 [ms] | max [ms] | solves | failed solves "
                  "| real-time feasible (p99 < period) |", "|---|---|---|---|---|---|---|"]
        for p, recs in nm.items():
            st = [s_ for rec in recs for s_ in rec["solve_time"]]
            med = np.median([s_["median"] for s_ in st])
            p99 = max(s_["p99"] for s_ in st)
            mx = max(s_["max"] for s_ in st)
            n = sum(s_["n"] for s_ in st)
            fails = sum(s_["failures"] for s_ in st)
            lines.append(f"| {period_label(p)} | {1e3 * med:.3g} | {1e3 * p99:.3g} | "
                         f"{1e3 * mx:.3g} | {n} | {fails} | {'yes' if p99 < p else 'no'} |")
        lines += ["", "Median: the median of the per-episode medians; p99 and max: the worst "
                  "episode's. A failed solve applies the previous torque (counted here)."]
    lines += ["", "## COF per period (IQM over seeds [95 % CI])", "",
              "| period [s] | controller | nominal COF | mean COF over scenarios | nominal "
              "COF per seed | conditioning per seed | diverged runs |",
              "|---|---|---|---|---|---|---|"]
    for lab, e in summary.items():
        for k, c in e["controllers"].items():
            per = ", ".join(f"{v:.3g}" for v in c["nominal_values"])
            cond = ("–" if c.get("conditioning_per_seed") is None else
                    ", ".join(f"{100 * v:.2g} %" for v in c["conditioning_per_seed"]))
            lines.append(f"| {lab} | {k} | {with_interval(c['nominal_iqm'])} | "
                         f"{with_interval(c['mean16_iqm'])} | {per} | {cond} | "
                         f"{c['diverged_runs']} |")
    measured = {k for e in summary.values() for k, c in e["controllers"].items()
                if c.get("conditioning_per_seed") is not None}
    # what the column holds differs between runs (learned and NMPC conditioning came later,
    # NMPC's is opt-in), so the note says what this run measured
    learned_note = ("the learned policies' over their float64 network weights moved the same "
                    "way" if measured & set(learned) else "the learned policies' is not measured")
    nmpc_note = ("NMPC's over its cost weights moved the same way" if "nmpc" in measured
                 else "NMPC's is not measured (`--nmpc-conditioning`)")
    lines += ["", f"Conditioning: the spread (max − min) / median of a cell's nominal COF over its "
              f"tuned gains moved by 0–{COND_PERTURBATIONS - 1} ulp; continuous cells are "
              f"not measured (no hold, no chaos from it); {learned_note}; {nmpc_note}. "
              "A winner is called sure only if its probabilities of improvement are above 1/2 "
              "*and* stay so with every seed's COFs moved against it by that cell's spread "
              "(the winner's up, the other's down): a difference a last-bit change of the "
              "gains could undo is no win."]
    lines += ["", "## Probability of improvement (row better than column), 95 % CI", ""]
    for lab, e in summary.items():
        keys = list(e["controllers"])
        lines += [f"### {lab}", "", "| | " + " | ".join(keys) + " |",
                  "|---|" + "---|" * len(keys)]
        for a in keys:
            cells_ = [("–" if a == b else with_interval(e["poi"][f"{a} < {b}"])) for b in keys]
            lines.append(f"| {a} | " + " | ".join(cells_) + " |")
        lines.append("")
    lines += ["## Tuned gains (Table 4 analogue: the seed with the lowest tuning COF)", ""]
    for kind in kinds:
        recs = {p: min(cells[(kind, p)], key=lambda r: r["tune"]["fun"])
                for p in study_periods(cfg)}
        pnames = list(next(iter(recs.values()))["tune"]["params"])
        lines += [f"### {kind}", "", "| period [s] | tuning COF | " + " | ".join(pnames) + " |",
                  "|---|---|" + "---|" * len(pnames)]
        for p, r in recs.items():
            lines.append(f"| {period_label(p)} | {r['tune']['fun']:.4g} | " + " | ".join(
                f"{r['tune']['params'][n]:.4g}" for n in pnames) + " |")
        lines.append("")
    for name, by_period in new.items():  # a newcomer's gains: given, not tuned
        recs = next(iter(by_period.values()))
        if "gains" not in recs[0]:
            continue
        pnames = list(recs[0]["gains"]["params"])
        lines += [f"### {name} (newcomer: its gains files, not tuned)", "",
                  "| seed | gains file | " + " | ".join(pnames) + " |",
                  "|---|---|" + "---|" * len(pnames)]
        for r in recs:
            lines.append(f"| {r['config']['seed']} | `{r['config']['source']}` | " + " | ".join(
                f"{r['gains']['params'][n]:.4g}" for n in pnames) + " |")
        lines.append("")
    lines += ["## IAE per scenario (Tables 5-6 analogue: median over seeds, rad s)", ""]
    for p in study_periods(cfg):
        groups = {**{k: cells[(k, p)] for k in kinds},
                  **{n: by_period[p] for n, by_period in new.items() if p in by_period}}
        lines += [f"### {period_label(p)}", "",
                  "| scenario | " + " | ".join(f"{k} IAE1 | {k} IAE2" for k in groups)
                  + " |", "|---|" + "---|---|" * len(groups)]
        for j, sc in enumerate(names):
            vals = []
            for recs in groups.values():
                vals += [f"{np.median([r['rows'][j]['iae1'] for r in recs]):.3g}",
                         f"{np.median([r['rows'][j]['iae2'] for r in recs]):.3g}"]
            lines.append(f"| {sc} | " + " | ".join(vals) + " |")
        lines.append("")
    lines += ["## Effort and chatter on the nominal scenario (median over seeds)", "",
              "| period [s] | controller | effort int tau^2 dt [N^2 m^2 s] | torque total "
              "variation [N m] | peak tau1, tau2 [N m] |", "|---|---|---|---|---|"]
    j = names.index("nominal") if "nominal" in names else 0
    for p in study_periods(cfg):
        groups = {k: cells[(k, p)] for k in kinds}
        if ("nmpc", p) in cells:
            groups["nmpc"] = cells[("nmpc", p)]
        if p == LEARNED_DT:
            groups.update(learned)
        groups.update({n: by_period[p] for n, by_period in new.items() if p in by_period})
        for k, recs in groups.items():
            rows = [r["rows"][j] for r in recs]
            lines.append(f"| {period_label(p)} | {k} | "
                         f"{np.median([r['effort'] for r in rows]):.4g} | "
                         f"{np.median([r['torque_variation'] for r in rows]):.4g} | "
                         f"{np.median([r['peak_torque1'] for r in rows]):.3g}, "
                         f"{np.median([r['peak_torque2'] for r in rows]):.3g} |")
    lines += ["", "Learned policies (shipped, trained at 10 ms without these conditions) are "
              "evaluated at 10 ms only, with the evaluation noise seeds; their spread is over "
              "noise seeds, not training seeds. `fohflc (GL)`: the FOHFLC gains tuned with "
              f"Tustin-Oustaloup, run with Grunwald-Letnikov operators ({GL_MEMORY:g} s memory).",
              "", "![COF against control period](cof_vs_period.png)", ""]
    return "\n".join(lines) + "\n"


def cof_csv(cells: dict, newcomers: Mapping[str, Mapping] | None = None) -> str:
    """``cof.csv``: one line per (tuned cell, scenario) of ``cells`` ((kind, period) -> its
    records), then per (newcomer record, scenario) of ``newcomers`` (entry -> period -> its
    records), every number as Python's shortest exact repr."""
    lines = ["period,controller,seed,scenario,iae1,iae2,cof,effort,torque_variation,diverged"]
    every = [*cells.items(), *(((n, p), recs) for n, by_period in (newcomers or {}).items()
                               for p, recs in by_period.items())]
    for (k, p), recs in every:
        for rec in recs:
            for r in rec["rows"]:
                lines.append(f"{period_label(p)},{k},{rec['config']['seed']},{r['scenario']},"
                             f"{r['iae1']!r},{r['iae2']!r},{r['cof']!r},{r['effort']!r},"
                             f"{r['torque_variation']!r},{int(r['diverged'])}")
    return "\n".join(lines) + "\n"


def plot_cof_vs_period(summary: dict, cfg: dict, path: Path,
                       newcomers: Sequence[str] = ()) -> Path:
    """Nominal and mean-over-scenarios COF against the control period, one colour per
    controller; the continuous reference as a dashed line; learned policies at 10 ms;
    ``newcomers`` (the scorecard's entries) as diamonds on a solid line."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    from fohflc_gym.plots import controller_colors

    kinds = study_kinds(cfg)
    keys = [*kinds, "nmpc", "fohflc (GL)", *LEARNED, *newcomers]
    colors = controller_colors(keys)
    colors["fohflc (GL)"] = "navy"  # FOHFLC's gains with other operators: a colour of its own
    fig = Figure(figsize=(11, 4.2), layout="constrained")
    axes = fig.subplots(1, 2)
    periods = cfg["periods"]
    for ax, field, title in ((axes[0], "nominal_iqm", "nominal scenario"),
                             (axes[1], "mean16_iqm", "mean over the scenarios")):
        for k in keys:
            pts = [(p, summary[period_label(p)]["controllers"][k][field]) for p in periods
                   if k in summary[period_label(p)]["controllers"]]
            if not pts:
                continue
            x = np.array([p for p, _ in pts])
            y = np.array([v[0] for _, v in pts])
            lo = np.array([v[1] for _, v in pts])
            hi = np.array([v[2] for _, v in pts])
            style = dict(color=colors[k], marker="D" if k in newcomers else
                         "o" if k in kinds else "s", ls="-" if k in kinds or k in newcomers
                         else ":")
            ax.errorbar(x, y, yerr=[y - lo, hi - y], capsize=3, label=k, **style)
            if k in kinds and "continuous" in summary:
                ref = summary["continuous"]["controllers"][k][field][0]
                ax.axhline(ref, color=colors[k], ls="--", lw=0.8)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("control period [s]")
        ax.set_ylabel("COF (IQM over seeds, 95 % CI)")
        ax.set_title(f"{title}; dashed: continuous time" if "continuous" in summary else title)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.savefig(path, dpi=120)
    return path


def learned_models(specs: list[str], no_rl: bool = False) -> dict[str, list[str]]:
    """``--learned-models NAME=GLOB ...``: entry name -> its model zips (sorted; one per
    training seed), each loaded once here, so a wrong file fails before any work."""
    import glob

    from agents.rl.policies import load_learned

    if specs and no_rl:
        raise ValueError("--learned-models needs the learned policies' period: drop --no-rl")
    from fohflc_gym.control import KINDS

    taken = {*KINDS, *LEARNED, *baselines(), "fohflc (GL)"}
    out: dict[str, list[str]] = {}
    for spec in specs:
        name, sep, pattern = str(spec).partition("=")
        if not sep or not name or not pattern:
            raise ValueError(f"--learned-models takes NAME=GLOB (e.g. "
                             f"ppo-industrial='runs/ppo-s*/best_model.zip'), got {spec!r}")
        if name in taken or name in out or " " in name:
            raise ValueError(f"--learned-models: the name {name!r} is taken or has a space; "
                             f"names in use: {sorted(taken | set(out))}")
        paths = sorted(p for p in glob.glob(pattern) if p.endswith(".zip"))
        if not paths:
            raise ValueError(f"--learned-models {name}: no .zip file matches {pattern!r}")
        for p in paths:
            pol = load_learned(p)
            if pol.control_dt != LEARNED_DT:
                raise ValueError(f"--learned-models {name}: {p} acts at {pol.control_dt:g} s; "
                                 f"the study evaluates learned policies at {LEARNED_DT:g} s")
        out[name] = paths
    return out


def check_args(args: argparse.Namespace) -> tuple[dict, dict[str, list[str]]]:
    """The study's configuration and its learned models (`learned_models`) from the command
    line; ValueError naming the flag for bad input, before any work.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of `add_arguments`.

    Returns
    -------
    config : dict
        `DeploymentConfig.to_dict` of the run's configuration.
    models : dict of str to list of str
        The ``--learned-models`` entries: name to one model path per training seed.

    Raises
    ------
    ValueError
        For a bad option, naming its flag.
    """
    from fohflc_gym.provenance import display_path
    from fohflc_gym.scenarios import SCENARIOS

    budget = parse_budget(args.budget)
    if args.profile not in PROFILES:
        raise ValueError(f"--profile must be one of {list(PROFILES)}, got {args.profile!r}")
    periods = sorted(set(args.periods))
    if any(not (p > 0 and math.isfinite(p)) for p in periods):
        raise ValueError(f"--periods must be periods > 0 s, got {args.periods}")
    if LEARNED_DT not in periods and not args.no_rl:
        raise ValueError(f"the learned policies act at {LEARNED_DT:g} s: include it in "
                         "--periods or pass --no-rl")
    scenarios = resolve_scenarios(args.scenarios)
    if args.seeds < 1:
        raise ValueError(f"--seeds must be >= 1, got {args.seeds}")
    kinds = resolve_kinds(getattr(args, "kinds", None))
    if "fohflc" not in kinds or not set(kinds) & set(baselines()):
        raise ValueError(f"--kinds must take fohflc and a model-based baseline (of "
                         f"{[b for b in baselines() if b != 'nmpc']}): the study compares them, "
                         f"got {kinds}")
    models = learned_models(getattr(args, "learned_models", None) or [], args.no_rl)
    objective = getattr(args, "objective", "nominal")
    design = getattr(args, "design_scenarios", None)
    if objective not in OBJECTIVES:
        raise ValueError(f"--objective must be one of {list(OBJECTIVES)}, got {objective!r}")
    if objective == "nominal" and design is not None:
        raise ValueError("--design-scenarios belongs to --objective scenarios-mean")
    if objective != "nominal":
        design = list(DESIGN_SET if design is None else design)
        allowed = [*SCENARIOS, "payload-heaviest", "payload-lightest"]
        bad = [n for n in design if n not in allowed]
        if bad or len(set(design)) != len(design):
            raise ValueError(f"--design-scenarios takes distinct names among {allowed}, got "
                             f"{design}")
        # judged on the scenarios it was not designed on
        scenarios = [s for s in scenarios if s not in design]
        if not scenarios:
            raise ValueError("--scenarios leaves nothing to judge on outside the design set")
    from fohflc_gym import validation as check

    sim_dt = _scenario("nominal", args.duration).sim_dt
    for p in periods:  # periods of whole RK4 steps and delays of whole periods, before any work
        check.control_dt(p, sim_dt)
        deployment_for(args.profile, p, 0).delay_samples(p)
    config = DeploymentConfig(
        budget=budget, profile=args.profile, periods=tuple(periods),
        seeds=tuple(range(args.seeds)), scenarios=tuple(scenarios), duration=args.duration,
        reps=args.reps,
        learned_models={n: tuple(display_path(m) for m in ms) for n, ms in models.items()},
        objective=objective, design_scenarios=None if design is None else tuple(design),
        kinds=tuple(kinds))
    return config.to_dict(), models


def run(args: argparse.Namespace) -> int:
    """``fohflc study deployment``: check the options and the folder, then run the study."""
    cfg, models = check_args(args)
    with StudyFolder(args.out, "deployment", OUT_FILES, ("cells", "tuning"),
                     resume=args.resume, overwrite=args.overwrite, config=cfg,
                     keys=[*cfg, *OPTIONAL_FIELDS], extendable=EXTENDABLE,
                     create=("cells",)) as out:
        return _run(args, cfg, models, out)


def _run(args: argparse.Namespace, cfg: dict, models: dict[str, list[str]], out: Path) -> int:
    from tqdm.auto import tqdm

    from fohflc_gym.provenance import display_path, provenance, write_json

    budget = cfg["budget"]
    t0 = time.perf_counter()
    # a robust run tunes the sampled controllers only: the continuous reference is the
    # nominal run's (the paper's world has no sensors to be robust to)
    jobs = [(k, p, s) for p in study_periods(cfg) for k in study_kinds(cfg)
            for s in cfg["seeds"]]
    cells: dict = {}
    bar = tqdm(total=len(jobs) * budget, unit="eval", desc="deployment study",
               disable=args.quiet)
    from fohflc.studies.toolkit import run_cells

    done = run_cells(run_cell, {j: (*j, cfg, out) for j in jobs}, budget, bar,
                     getattr(args, "executor", None),
                     label=lambda j: f"{j[0]} {period_label(j[1])} seed {j[2]}")
    for (k, p, _s), rec in done.items():
        cells.setdefault((k, p), []).append(rec)
    bar.close()
    for (k, p), recs in cells.items():
        if p is not None:  # continuous cells: no samples, no chaos from the hold (tested)
            for rec in tqdm(recs, desc=f"conditioning {k} {period_label(p)}",
                            disable=args.quiet, leave=False):
                rec["conditioning"] = conditioning(rec, cfg, out)
    if not args.no_nmpc:
        for p in [p for p in cfg["periods"] if p in NMPC_PERIODS]:
            cells[("nmpc", p)] = [run_nmpc(p, s, cfg, out)
                                  for s in tqdm(cfg["seeds"], desc=f"nmpc {p:g} s",
                                                disable=args.quiet)]
            if getattr(args, "nmpc_conditioning", False):
                for rec in tqdm(cells[("nmpc", p)], desc=f"conditioning nmpc {p:g} s",
                                disable=args.quiet, leave=False):
                    rec["conditioning"] = nmpc_conditioning(rec, cfg, out)
    learned = {}
    if not args.no_rl:
        for name in LEARNED:
            learned[name] = [run_learned(name, s, cfg, out) for s in cfg["seeds"]]
        for name, paths in models.items():  # one model per training seed
            learned[name] = [run_learned(name, i, cfg, out, model=m)
                             for i, m in enumerate(tqdm(paths, desc=name, disable=args.quiet))]
    for name, recs in learned.items():
        model_of: Sequence[str | None] = models.get(name, [None] * len(recs))
        for rec, m in tqdm(list(zip(recs, model_of, strict=True)), desc=f"conditioning {name}",
                           disable=args.quiet, leave=False):
            rec["conditioning"] = learned_conditioning(rec, cfg, out, m)
    summary = summarise(cells, learned, cfg)
    wall = time.perf_counter() - t0
    (out / "report.md").write_text(report_markdown(cells, learned, summary, cfg))
    plot_cof_vs_period(summary, cfg, out / "cof_vs_period.png")
    (out / "cof.csv").write_text(cof_csv(cells))
    conditions = {**cfg, "torque_limit": DEFAULT_TORQUE_LIMIT, "tuner": "cuckoo",
                  "profile_values": PROFILES[args.profile], "eval_noise_offset":
                  EVAL_NOISE_OFFSET, "gl_memory": GL_MEMORY, "learned_dt": LEARNED_DT,
                  "nmpc": None if args.no_nmpc else {**NMPC_SETTINGS,
                                                     "periods": list(NMPC_PERIODS)},
                  "designer_model": "Table 1, g22 = 0, constant payload 0.354365 kg"}
    write_json(out / "study.json", {
        "study": "deployment", "config": conditions, "summary": summary,
        "cells": {f"{k}-{period_label(p)}": recs for (k, p), recs in cells.items()},
        "learned": learned, "wall_time_s": round(wall, 1),
        "provenance": provenance(conditions)})
    print((out / "report.md").read_text().split("## COF per period")[0])
    print(f"wrote {display_path(out / 'report.md')}, study.json, cof.csv, cof_vs_period.png "
          f"in {wall:.0f} s")
    return 0


def add_arguments(p: argparse.ArgumentParser) -> None:
    from fohflc._options import add_budget, add_executor

    add_budget(p, "quick")
    add_executor(p, "each (controller, period, seed) cell: its tune and judgement")
    p.add_argument("--seeds", type=int, default=3, help="tuning seeds 0..N-1")
    p.add_argument("--kinds", nargs="+", default=list(CONTROLLERS), metavar="KIND",
                   help="controller kinds to tune ('all': every registered kind, "
                        "--kind-module's included)")
    from fohflc._options import add_kind_module

    add_kind_module(p)
    p.add_argument("--profile", default="industrial", choices=list(PROFILES),
                   help="sensor and actuator conditions")
    p.add_argument("--periods", type=float, nargs="+", default=list(PERIODS),
                   help="control periods [s] (besides the continuous reference)")
    p.add_argument("--scenarios", nargs="+", default=["all"],
                   help="evaluation scenarios ('all': the 16)")
    p.add_argument("--learned-models", nargs="+", metavar="NAME=GLOB", default=None,
                   help="more learned entries, one model zip per training seed (e.g. "
                        "ppo-industrial='runs/rl-industrial/ppo-seed*/best_model.zip'), "
                        "evaluated at 10 ms beside the shipped ones")
    p.add_argument("--objective", default="nominal", choices=list(OBJECTIVES),
                   help="nominal: tune on the nominal scenario; scenarios-mean: tune the sampled "
                        "controllers on the mean COF over --design-scenarios and judge them on "
                        "the others (no continuous cells)")
    p.add_argument("--design-scenarios", nargs="+", default=None,
                   help=f"the robust design set (default: {' '.join(DESIGN_SET)}; "
                        "payload-heaviest/-lightest: nominal with a constant payload at Fig. 2's "
                        "first/last level)")
    p.add_argument("--nmpc-conditioning", action="store_true",
                   help="measure NMPC's conditioning too (its cost weights moved by 0-7 ulp; "
                        "eight NMPC episodes a seed and period, ~70 s a seed at 1e-3 s here)")
    from fohflc.studies._cli import add_run_arguments

    add_run_arguments(p, "runs/deployment",
                      "leave out NMPC (run at the periods 1e-3 and 1e-2 s where present)")


def main(argv: list[str] | None = None) -> int:
    from fohflc.studies._cli import standalone

    return standalone("deployment", __doc__, add_arguments, run, argv)


if __name__ == "__main__":
    raise SystemExit(main())

