"""Every tuner on a suite of controller-tuning problems: fixed-target ERT and anytime ECDFs.

Each registered tuner (``tuners.available()``: the built-in ones, the
library tuners whose package is installed, plugins, ``rl`` included) runs with the same budget
and seeds (common random numbers: `tuners.compare.run_one`) on each problem of `PROBLEMS`:

- ``fohflc-nominal``: FOHFLC, nominal scenario, continuous-time control, 20 N m;
- ``pid-nominal``: PID, the same;
- ``fohflc-industrial-1e-3``: FOHFLC sampled at 1e-3 s under the ``industrial`` deployment
  profile (noise seed 0);
- ``ctc-nominal``: computed torque, continuous, 20 N m.

Metrics, COCO style (Hansen et al., "COCO: a platform for comparing continuous optimizers in a
black-box setting", 2021): for a ladder of targets per problem (`targets`, log-spaced from
the median of all runs' first-batch values down to the best value any run found), the
**expected running time** `ert` (evaluations of all runs until they hit the target, or
their whole budget if they did not, divided by the number of runs that hit it: the mean
runtime of independent restarts) with the 10th-90th percentiles of `simulated_runtimes`
(COCO's simulated restarts), an aggregated ranking by ERT, and the **anytime ECDF**
(fraction of (problem, run, target) triples hit against evaluations / budget), beside the
A12, Holm and Friedman tables of `tuners.compare`.

    fohflc study tuner-suite --out runs/tuner-suite --budget 1000 --seeds 15

Every run is checkpointed by its tuner (``tuning/``) and every finished run saved (``runs/``:
its record and the trace of its history, `save_trace`; its checkpoint is then removed), so an
interrupted study continues with ``--resume`` and a finished run is never run again. Runs are
independent files: processes given disjoint ``--problems`` or ``--tuners`` may fill one folder
side by side, and a last ``--resume`` over all of them writes the report. A run under way holds a
lock file (``tuning/<problem>/<run>.lock``: process id and host; `tuners.checkpoint.RunLock`)
from before its record is looked for again until it is written, so a second process that reaches
the same run stops with an error instead of computing it twice; a lock left by a process that is
gone from this host is taken over.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fohflc.studies._report import number
from fohflc.studies.toolkit import StudyFolder, config_differences, parse_budget
from fohflc_gym.validation import DEFAULT_TORQUE_LIMIT
from tuners.checkpoint import RunLock, RunLocked

#: name -> (controller kind, timing, control period [s], deployment profile or None)
PROBLEMS: dict[str, tuple[str, str, float | None, str | None]] = {
    "fohflc-nominal": ("fohflc", "continuous", None, None),
    "pid-nominal": ("pid", "continuous", None, None),
    "fohflc-industrial-1e-3": ("fohflc", "sampled", 1e-3, "industrial"),
    "ctc-nominal": ("ctc", "continuous", None, None),
}
N_TARGETS = 7
#: Settings other than a tuner's defaults, where a default cannot work at the suite's budgets:
#: scipy's DE population at d = 18 is 15 d = 270, under four generations in 1,000 evaluations,
#: so it runs with 5 d = 90 (11 generations; the leaderboard's setting). Every other tuner
#: runs with its defaults.
SETTINGS: dict[str, dict] = {"de": {"popsize": 5}}
#: Simulated restarts per (tuner, target) for the ERT's dispersion (10th-90th percentile).
N_RESTARTS = 1000
DEFAULT_BUDGET = 1000
DEFAULT_SEEDS = 15
OUT_FILES = ("study.json", "report.md", "ert.csv", "ecdf.png")
#: Fields of the configuration a resumed study may change: processes that fill one folder side
#: by side run disjoint problems, tuners or seeds.
EXTENDABLE = ("seeds", "tuners", "problems", "left_out", "problem_specs")
WRITES = ("into --out: study.json, report.md, ert.csv, ecdf.png, convergence-<problem>.png, "
          "and the checkpoints runs/ (every finished run) and tuning/ (the run under way), for "
          "--resume")


# -- problems --------------------------------------------------------------------------------

def objective(problem: str, duration: float | None = None):
    """The `fohflc_gym.objective.ControllerObjective` of ``problem``."""
    from fohflc_gym.deployment import Deployment
    from fohflc_gym.objective import ControllerObjective
    from fohflc_gym.scenarios import get_scenario

    kind, timing, dt, profile = PROBLEMS[problem]
    sc = get_scenario("nominal")
    if duration is not None:
        sc = sc.replace(duration=duration)
    dep = None if profile is None else Deployment.from_profile(profile, dt, 0)
    return ControllerObjective(kind, sc, timing, dt, torque_limit=DEFAULT_TORQUE_LIMIT,
                               deployment=dep)


def default_tuners() -> list[str]:
    """Every available tuner. ``rl`` is in: it led the 500-evaluation leaderboard, and its own
    cost (about 5 s per 1,000 evaluations for the PPO updates) is below optuna-tpe's."""
    import tuners

    return list(tuners.available())


# -- metrics ---------------------------------------------------------------------------------

def hitting_times(histories, target: float) -> tuple[np.ndarray, np.ndarray]:
    """Per run: evaluations until the best-so-far true value is ``<= target`` (1-based; the
    run's length if never) and whether it got there. Bound values never count."""
    n = np.empty(len(histories), dtype=np.int64)
    hit = np.zeros(len(histories), dtype=bool)
    for i, h in enumerate(histories):
        idx = np.flatnonzero(h.best_so_far() <= target)
        hit[i] = idx.size > 0
        n[i] = idx[0] + 1 if hit[i] else len(h)
    return n, hit


def ert(histories, target: float) -> float:
    """COCO's expected running time to ``target``: the evaluations spent by all runs until they
    hit it (a run that never does counts its whole length), over the number of runs that hit
    it; ``inf`` if none does."""
    return _ert(*hitting_times(histories, target))


def _ert(n: np.ndarray, hit: np.ndarray) -> float:
    return float(n.sum() / hit.sum()) if hit.any() else float("inf")


def simulated_runtimes(histories, target: float, n: int = N_RESTARTS,
                       seed: int = 0) -> np.ndarray:
    """COCO's simulated restarts: ``n`` runtimes to ``target``, each made by drawing runs
    uniformly with replacement until one hits it and summing the evaluations spent (an
    unsuccessful run's whole length, then the successful one's hitting time). Their mean
    estimates `ert`; their spread is the dispersion COCO reports beside it. All ``inf`` if no
    run hits the target."""
    return _simulated(*hitting_times(histories, target), n, seed)


def _simulated(steps: np.ndarray, hit: np.ndarray, n: int, seed: int) -> np.ndarray:
    if not hit.any():
        return np.full(n, np.inf)
    rng = np.random.default_rng(seed)
    total = np.zeros(n, dtype=np.int64)
    todo = np.arange(n)
    while todo.size:
        pick = rng.integers(0, len(steps), size=todo.size)
        total[todo] += steps[pick]
        todo = todo[~hit[pick]]
    return total.astype(float)


def targets(histories, n_targets: int = N_TARGETS) -> np.ndarray:
    """A ladder of ``n_targets`` targets for a problem, easiest first: from the median of every
    run's first-batch true values down to the best value any run found, log-spaced (linearly
    if a value is <= 0)."""
    firsts = np.concatenate([h.true_fun()[h.batch == 0] for h in histories])
    firsts = firsts[np.isfinite(firsts)]
    best = min(float(np.min(h.best_so_far())) for h in histories)
    if not np.isfinite(best):
        raise ValueError("no run of the problem found a finite value")
    hi = max(float(np.median(firsts)), best) if firsts.size else best
    if best > 0:
        return np.geomspace(hi, best, n_targets)
    return np.linspace(hi, best, n_targets)


def ert_table(runs: dict[str, list], ladder: np.ndarray) -> dict[str, list[dict]]:
    """tuner -> per target ``{"target", "ert", "ert_p10", "ert_p90", "hits", "runs"}``
    (``ert_p10``, ``ert_p90``: percentiles of the `simulated_runtimes`)."""
    out = {}
    for t, hs in runs.items():
        rows = []
        for tg in ladder:
            n, hit = hitting_times(hs, tg)
            p10, p90 = (np.percentile(_simulated(n, hit, N_RESTARTS, 0), [10, 90])
                        if hit.any() else (np.inf, np.inf))
            rows.append({"target": float(tg), "ert": _ert(n, hit), "ert_p10": float(p10),
                         "ert_p90": float(p90), "hits": int(hit.sum()), "runs": len(hs)})
        out[t] = rows
    return out


def ert_ranking(tables: dict[str, dict[str, list[dict]]]) -> list[dict]:
    """Mean rank by ERT over every (problem, target) pair (1 = best, ties share; a target no
    run hit ranks all tuners equal), best first, with the targets each tuner reached."""
    from scipy.stats import rankdata

    names = list(next(iter(tables.values())))
    ranks: dict[str, list[float]] = {t: [] for t in names}
    reached = {t: 0 for t in names}
    pairs = 0
    for tab in tables.values():
        for j in range(len(tab[names[0]])):
            v = np.array([tab[t][j]["ert"] for t in names])
            for t, r in zip(names, rankdata(np.where(np.isfinite(v), v, np.inf)), strict=True):
                ranks[t].append(float(r))
            for t in names:
                reached[t] += int(tab[t][j]["hits"] > 0)
            pairs += 1
    rows = [{"tuner": t, "mean_rank": float(np.mean(ranks[t])), "targets_reached": reached[t],
             "targets": pairs} for t in names]
    return sorted(rows, key=lambda r: (r["mean_rank"], r["tuner"]))


def anytime_ecdf(runs_by_problem: dict[str, dict[str, list]],
                 ladders: dict[str, np.ndarray], budget: int) -> dict[str, np.ndarray]:
    """tuner -> (budget,) fraction of (problem, run, target) triples hit within 1, 2, ...
    evaluations (`tuners.plots.runtime_ecdf` per problem, averaged with the weight of
    its runs x targets)."""
    from tuners.plots import runtime_ecdf

    out: dict[str, np.ndarray] = {}
    weight: dict[str, float] = {}
    for p, runs in runs_by_problem.items():
        for t, hs in runs.items():
            w = len(hs) * len(ladders[p])
            out[t] = out.get(t, 0.0) + w * runtime_ecdf(hs, ladders[p], budget)
            weight[t] = weight.get(t, 0.0) + w
    return {t: out[t] / weight[t] for t in out}


def plot_ecdf(curves: dict[str, np.ndarray], colours: dict[str, str], budget: int,
              path: Path, title: str) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.2), dpi=120)
    x = np.arange(1, budget + 1) / budget
    for t, c in curves.items():
        ax.step(x, c, where="post", color=colours[t], lw=1.6, label=t)
    ax.set_xscale("log")
    ax.set_xlim(1 / budget, 1)
    ax.set_ylim(0, 1.02)
    ax.set_xlabel("evaluations / budget")
    ax.set_ylabel("fraction of (problem, run, target) hit")
    ax.grid(True, which="major", alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


# -- runs ------------------------------------------------------------------------------------

def suite_tuner(name: str):
    """The tuner ``name`` as the suite runs it (its defaults but `SETTINGS`)."""
    import tuners

    return tuners.get(name)(**SETTINGS.get(name, {}))


def _run_config(problem: str, tuner: str, seed: int, cfg: dict) -> dict:
    from tuners.registry import code_identity

    t = suite_tuner(tuner)
    code = code_identity(type(t))  # a --tuner-module tuner: a run of other code is not reused
    return {"problem": problem, "spec": list(PROBLEMS[problem]), "tuner": tuner,
            "settings": t.settings(), "seed": seed, "budget": cfg["budget"],
            "duration": cfg["duration"], "torque_limit": DEFAULT_TORQUE_LIMIT,
            **({} if code is None else {"tuner_code": code})}


def _load_result(rec: dict, history_path: Path):
    from tuners.base import History, TuneResult

    r = rec["result"]
    return TuneResult(
        x=np.array(r["x"], dtype=float), fun=float(r["fun"]), nfev=int(r["nfev"]),
        nit=int(r["nit"]), history=History.load(history_path), message=r["message"],
        success=bool(r["success"]), tuner=r["tuner"], settings=r["settings"], seed=r["seed"],
        budget=int(r["budget"]), wall_time=float(r["wall_time_s"]),
        eval_time=float(r["eval_time_s"]), n_nan=int(r["n_nan"]), executor=r["executor"],
        early_stop=bool(r["early_stop"]))


def run_single(problem: str, tuner: str, seed: int, cfg: dict, out: Path, f, progress=None):
    """One (problem, tuner, seed) run: loaded from ``out/runs`` if finished (its configuration
    must match), else run (or continued) through its tuner's checkpoint in ``out/tuning``."""
    from fohflc_gym.provenance import json_safe, write_json
    from tuners.compare import run_one

    key = f"{tuner}-seed{seed}"
    rec_path = out / "runs" / problem / f"{key}.json"
    hist_path = out / "runs" / problem / f"{key}.npz"
    config = _run_config(problem, tuner, seed, cfg)

    def finished():
        if not (rec_path.exists() and hist_path.exists()):
            return None
        rec = json.loads(rec_path.read_text())
        if rec.get("config") != json_safe(config):
            old = rec.get("config") or {}
            diff = config_differences(json_safe(config), old, dict.fromkeys([*config, *old]))
            raise ValueError(f"{rec_path} is from another configuration of the study ("
                             f"{'; '.join(diff)}); pass the same options (a --tuner-module "
                             "unchanged), or --overwrite to start afresh")
        return _load_result(rec, hist_path)

    done = finished()
    if done is not None:
        return done
    ckpt = out / "tuning" / problem / key
    # held across the run and the writing of its record, so that a second process finds
    # either the lock or the record (the tuner's own lock, on the same file, is inside this)
    lock = RunLock(ckpt, f"{problem}/{key}")
    try:
        lock.acquire()
    except RunLocked as exc:
        raise ValueError(f"{exc}; give processes that share --out disjoint --problems or "
                         "--tuners, or delete the lock file if that process is gone") from None
    try:
        # another process may have finished the run between the check above and the lock
        done = finished()
        if done is not None:
            return done
        res = run_one(tuner, dict(SETTINGS.get(tuner, {})), f, f.bounds, f.scale,
                      cfg["budget"], seed, checkpoint=str(ckpt), resume=True, callback=progress)
        rec_path.parent.mkdir(parents=True, exist_ok=True)
        save_trace(res.history, hist_path)
        write_json(rec_path, {"config": config, "result": res.to_dict()})
        # the record supersedes the tuner's checkpoint (which holds every point: ~10x the size)
        shutil.rmtree(ckpt, ignore_errors=True)
    finally:
        lock.release()
    return res


def save_trace(h, path: Path) -> None:
    """What the suite's metrics read of a run's history, compressed: the values, batches,
    bound flags and times, not the evaluated points (18 floats each; the best point is in the
    run's record), so that a committed suite of 540 runs stays a few MB."""
    from tuners.base import History

    History(x=np.empty((len(h), 0)), fun=h.fun, batch=h.batch, time=h.time,
            is_bound=h.is_bound).save(path)


@dataclass(frozen=True)
class TunerSuiteConfig:
    """The configuration of a tuner-suite run, as `_check` builds it.

    What ``--resume`` compares, and the ``config`` a ``study.json`` records. Its checks are
    `_check`'s, which name the flags.

    Parameters
    ----------
    budget : int
        Evaluations per run.
    seeds : tuple of int
        The seeds every tuner runs with.
    tuners : tuple of str
        The tuners, names of ``tuners.available()``.
    problems : tuple of str
        The problems, keys of `PROBLEMS`.
    duration : float or None
        Scenario duration [s] (None: the scenarios' own).
    left_out : tuple of str
        The available tuners not run.
    """

    budget: int
    seeds: tuple[int, ...]
    tuners: tuple[str, ...]
    problems: tuple[str, ...]
    duration: float | None
    left_out: tuple[str, ...]

    def to_dict(self) -> dict[str, Any]:
        """The configuration as recorded, with what the suite fixes: `N_TARGETS`, the torque
        limit, and each problem's specification from `PROBLEMS`.

        Returns
        -------
        dict
            ``budget``, ``seeds``, ``tuners``, ``problems``, ``duration``, ``n_targets``,
            ``torque_limit``, ``problem_specs`` (problem -> ``kind``, ``timing``,
            ``control_dt``, ``profile``), ``left_out``; sequences as lists.
        """
        return {"budget": self.budget, "seeds": list(self.seeds), "tuners": list(self.tuners),
                "problems": list(self.problems), "duration": self.duration,
                "n_targets": N_TARGETS, "torque_limit": DEFAULT_TORQUE_LIMIT,
                "problem_specs": {p: dict(zip(("kind", "timing", "control_dt", "profile"),
                                              PROBLEMS[p], strict=True))
                                  for p in self.problems},
                "left_out": list(self.left_out)}


def _check(args: argparse.Namespace) -> dict:
    """The suite's configuration from the command line (`TunerSuiteConfig.to_dict`);
    ValueError naming the flag for bad input, before any work."""
    import tuners

    budget = parse_budget(args.budget, 1, why="evaluations per run")
    if args.seeds < 1:
        raise ValueError(f"--seeds must be >= 1, got {args.seeds}")
    if args.duration is not None and not (args.duration > 0 and np.isfinite(args.duration)):
        raise ValueError(f"--duration must be > 0 s, got {args.duration}")
    names = default_tuners() if not args.tuners else list(dict.fromkeys(args.tuners))
    for t in names:
        if t not in tuners.available():
            raise ValueError(f"--tuners: unknown or unavailable tuner {t!r}; available: "
                             f"{', '.join(tuners.available())}; a tuner of your own enters "
                             "with --tuner-module FILE.py|MOD[:CLASS] (or tuners.register in "
                             "your process)")
    problems = list(PROBLEMS) if not args.problems else list(dict.fromkeys(args.problems))
    for p in problems:
        if p not in PROBLEMS:
            raise ValueError(f"--problems: unknown problem {p!r}; one of {list(PROBLEMS)}")
    for p in problems:
        dim = len(objective(p, args.duration).bounds)
        for t in names:
            first = suite_tuner(t).min_budget(dim)
            if budget < first:
                raise ValueError(f"--budget {budget} is smaller than the first batch of tuner "
                                 f"{t!r} on problem {p!r} ({first} evaluations)")
    return TunerSuiteConfig(
        budget=budget, seeds=tuple(range(args.seeds)), tuners=tuple(names),
        problems=tuple(problems), duration=args.duration,
        left_out=tuple(t for t in tuners.available() if t not in names)).to_dict()


def report_markdown(cfg: dict, tables: dict, ladders: dict, ranking: list, cmps: dict,
                    ecdf_marks: dict, wall: float, runs_wall: float) -> str:
    dur = "full" if cfg["duration"] is None else f"{cfg['duration']:g} s"
    nt, np_ = len(cfg["tuners"]), len(cfg["problems"])
    lines = ["# Tuner suite", "",
             f"{nt} tuner{'s' * (nt > 1)} ({', '.join(cfg['tuners'])}) on {np_} "
             f"problem{'s' * (np_ > 1)}, budget {cfg['budget']} evaluations per run, seeds "
             f"0..{len(cfg['seeds']) - 1} (the same for every tuner), scenario duration "
             f"{dur}. The runs took {runs_wall:.0f} s (the sum of their wall times, over every "
             f"invocation that ran or continued them); this invocation {wall:.0f} s.", ""]
    changed = {t: v for t, v in SETTINGS.items() if t in cfg["tuners"]}
    if changed:
        lines += ["Every tuner with its defaults but " + "; ".join(
            f"{t}: " + ", ".join(f"{k} = {v}" for k, v in kv.items())
            for t, kv in changed.items()) + " (a default that cannot work at this budget; "
            "`SETTINGS` in fohflc/studies/tuner_suite.py says why).", ""]
    if cfg["left_out"]:
        lines += [f"Left out (not named in --tuners): "
                  f"{', '.join(cfg['left_out'])}.", ""]
    lines += ["ERT (COCO's expected running time) to a target: the evaluations all runs spent "
              "until they hit it (a run that never does counts its whole budget), over the "
              "runs that hit it; inf: no run did. Targets per problem: log-spaced from the "
              "median first-batch value of all runs to the best value any run found.", "",
              "## Aggregated ERT ranking", "",
              "Mean rank by ERT over every (problem, target) pair (1 = best):", "",
              "| tuner | mean rank | targets reached (by >= 1 run) |", "|---|---:|---:|"]
    lines += [f"| {r['tuner']} | {r['mean_rank']:.2f} | {r['targets_reached']} / "
              f"{r['targets']} |" for r in ranking]
    lines += ["", "## Anytime ECDF", "",
              "Fraction of (problem, run, target) triples hit after a fraction of the budget "
              "(ecdf.png):", "",
              "| tuner | " + " | ".join(ecdf_marks["labels"]) + " |",
              "|---|" + "---:|" * len(ecdf_marks["labels"])]
    lines += [f"| {t} | " + " | ".join(f"{v:.2f}" for v in vals) + " |"
              for t, vals in ecdf_marks["values"].items()]
    lines += ["", "![anytime ECDF](ecdf.png)", ""]
    for p in cfg["problems"]:
        lad = ladders[p]
        lines += [f"## {p}", "", "ERT per target, [10th, 90th percentile of the simulated "
                  "restarts' runtimes] (hits / runs):", "",
                  "| tuner | " + " | ".join(f"{t:.4g}" for t in lad) + " |",
                  "|---|" + "---:|" * len(lad)]
        for t, rows in tables[p].items():
            lines.append(f"| {t} | " + " | ".join(
                f"{number(r['ert'], 4)} [{number(r['ert_p10'], 3)}, {number(r['ert_p90'], 3)}]"
                f" ({r['hits']}/{r['runs']})" for r in rows) + " |")
        lines += ["", cmps[p].markdown("best COF"), f"![convergence](convergence-{p}.png)", ""]
    return "\n".join(lines) + "\n"


def summarise(results: dict[str, dict[str, list]], cfg: dict) -> dict[str, Any]:
    """What the suite reports of its finished runs, computed from them alone.

    Parameters
    ----------
    results
        problem -> tuner -> its `tuners.base.TuneResult` per seed
    cfg
        the suite's configuration (``problems``, ``seeds``, ``budget``)

    Returns
    -------
    dict[str, Any]
        ``histories`` (problem -> tuner -> histories), ``ladders`` (problem -> targets),
        ``tables`` (`ert_table` per problem), ``ranking`` (`ert_ranking`), ``curves``
        (`anytime_ecdf`), ``ecdf_marks`` (the ECDF at 1, 10, 50 and 100 % of the budget) and
        ``comparisons`` (problem -> `tuners.compare.Comparison`)
    """
    from tuners.compare import Comparison, summarize

    budget = cfg["budget"]
    hist = {p: {t: [r.history for r in rs] for t, rs in results[p].items()} for p in results}
    ladders = {p: targets([h for hs in hist[p].values() for h in hs], N_TARGETS)
               for p in cfg["problems"]}
    tables = {p: ert_table(hist[p], ladders[p]) for p in cfg["problems"]}
    ranking = ert_ranking(tables)
    curves = anytime_ecdf(hist, ladders, budget)
    fractions = (0.01, 0.1, 0.5, 1.0)
    # labelled by the fraction asked for, not the rounded one (50 of 5025 is "0.01")
    asked: dict[int, float] = {}
    for q in fractions:
        asked.setdefault(max(1, round(budget * q)), q)
    marks = sorted(asked)
    ecdf_marks = {"labels": [f"{asked[m]:g}" for m in marks],
                  "evaluations": marks,
                  "values": {t: [float(c[m - 1]) for m in marks] for t, c in curves.items()}}
    cmps = {}
    for p in cfg["problems"]:
        summary, p_values = summarize(results[p])
        cmps[p] = Comparison(results=results[p], seeds=cfg["seeds"], budget=budget,
                             summary=summary, p_values=p_values,
                             wall_time=sum(r.wall_time for rs in results[p].values()
                                           for r in rs))
    return {"histories": hist, "ladders": ladders, "tables": tables, "ranking": ranking,
            "curves": curves, "ecdf_marks": ecdf_marks, "comparisons": cmps}


def ert_csv(tables: dict[str, dict[str, list[dict]]]) -> str:
    """``ert.csv``: one line per (problem, tuner, target) of ``tables`` (`ert_table` per
    problem), numbers as Python's shortest exact repr."""
    lines = ["problem,tuner,target_index,target,ert,ert_p10,ert_p90,hits,runs"]
    for p, tab in tables.items():
        for t, rows in tab.items():
            for j, r in enumerate(rows):
                lines.append(f"{p},{t},{j},{r['target']!r},{r['ert']!r},{r['ert_p10']!r},"
                             f"{r['ert_p90']!r},{r['hits']},{r['runs']}")
    return "\n".join(lines) + "\n"


def run(args: argparse.Namespace) -> int:
    from tqdm.auto import tqdm

    from fohflc_gym.provenance import display_path, provenance, write_json
    from tuners.plots import plot_convergence

    cfg = _check(args)
    from fohflc.studies.tuner_benchmark import DESIGN_POINTS

    can = "random" in cfg["tuners"] and cfg["budget"] >= DESIGN_POINTS
    if args.report == "benchmark" and not can:
        raise ValueError(f"--report benchmark needs the tuner 'random' and --budget >= "
                         f"{DESIGN_POINTS} (its first {DESIGN_POINTS} evaluations set the easiest "
                         "target); pass --report legacy")
    report = args.report if args.report != "auto" else "benchmark" if can else "legacy"
    for r in args.reference:
        if not Path(r).is_dir():
            raise ValueError(f"--reference: {r!r} is not a folder")
    # processes given disjoint --problems, --tuners or --seeds may fill one folder (each run
    # is locked on its own, `run_single`), so those may differ from the recorded ones
    folder = StudyFolder(args.out, "tuner-suite", OUT_FILES, ("runs", "tuning"),
                         resume=args.resume, overwrite=args.overwrite, config=cfg,
                         extendable=EXTENDABLE, shared=True, create=())
    out = folder.open()
    t0 = time.perf_counter()
    budget = cfg["budget"]
    # seed-major, so that a study stopped part-way holds every tuner at the same seeds
    jobs = [(p, t, s) for p in cfg["problems"] for s in cfg["seeds"] for t in cfg["tuners"]]
    results: dict[str, dict[str, list]] = {p: {t: [] for t in cfg["tuners"]}
                                           for p in cfg["problems"]}
    bar = tqdm(total=len(jobs) * budget, unit="eval", desc="tuner suite", disable=args.quiet)
    fs = {p: objective(p, cfg["duration"]) for p in cfg["problems"]}
    from fohflc.studies.toolkit import run_cells

    # runs are independent: with --executor whole runs go to the workers, each locked and
    # checkpointed on its own (`run_single`), and come back in the seed-major order
    done = run_cells(run_single, {j: (*j, cfg, out, fs[j[0]]) for j in jobs}, budget, bar,
                     getattr(args, "executor", None), label=lambda j: f"{j[0]} {j[1]} seed {j[2]}")
    for (p, t, _s), res in done.items():
        results[p][t].append(res)
    bar.close()
    colours = {t: f"C{i % 10}" for i, t in enumerate(cfg["tuners"])}
    sm = summarise(results, cfg)
    hist, ladders, tables = sm["histories"], sm["ladders"], sm["tables"]
    ranking, curves, ecdf_marks, cmps = (sm["ranking"], sm["curves"], sm["ecdf_marks"],
                                         sm["comparisons"])
    for p in cfg["problems"]:
        # the tuners in the order of cfg, so the colours C0, C1, ... match ecdf.png
        plot_convergence(hist[p], budget, out / f"convergence-{p}.png", title=p,
                         ylabel="best COF")
    plot_ecdf(curves, colours, budget, out / "ecdf.png",
              f"{len(cfg['problems'])} problem{'s' * (len(cfg['problems']) > 1)} x "
              f"{N_TARGETS} targets x "
              f"{len(cfg['seeds'])} seeds")
    wall = time.perf_counter() - t0
    runs_wall = sum(c.wall_time for c in cmps.values())
    (out / "report.md").write_text(report_markdown(cfg, tables, ladders, ranking, cmps,
                                                   ecdf_marks, wall, runs_wall))
    (out / "ert.csv").write_text(ert_csv(tables))
    if report == "benchmark":
        from fohflc.studies import tuner_benchmark

        try:
            tuner_benchmark.write(results, cfg, out, [os.path.relpath(r, out) for r in
                                                      args.reference], objective, ranking)
        except ValueError as exc:
            # the runs are done and recorded: a target set the data cannot support (e.g. the
            # random design already at f_ref) is a result to report, not a crash; asked for
            # explicitly it is still an error, after report.md is written
            if args.report == "benchmark":
                raise
            print(f"benchmark.md not written: {exc} (report.md has the legacy tables)",
                  file=sys.stderr)
    conditions = {**cfg, "tuner_settings": {t: results[cfg["problems"][0]][t][0].settings
                                            for t in cfg["tuners"]}}
    if getattr(args, "tuner_module", None):  # where the user's tuners came from
        from fohflc.tune import _module_specs, _origins

        conditions["tuner_modules"] = _module_specs(args)
        conditions["tuner_origins"] = _origins(cfg["tuners"])
    import tuners

    write_json(out / "study.json", {
        "study": "tuner-suite", "config": conditions,
        "targets": {p: v.tolist() for p, v in ladders.items()}, "ert": tables,
        "ert_ranking": ranking, "ecdf": ecdf_marks,
        "comparisons": {p: {k: v for k, v in c.to_dict().items() if k != "runs"}
                        for p, c in cmps.items()},
        "tuner_origins": {t: tuners.origin(t) for t in cfg["tuners"]},
        "wall_time_s": round(wall, 1), "runs_wall_time_s": round(runs_wall, 1),
        "provenance": provenance(conditions)})
    if not args.quiet:
        print((out / "report.md").read_text().split("## Anytime ECDF")[0])
    print(f"wrote {display_path(out / 'report.md')}, study.json, ert.csv, ecdf.png in "
          f"{wall:.0f} s")
    return 0


def add_arguments(p: argparse.ArgumentParser) -> None:
    from fohflc._options import add_budget, add_executor

    add_budget(p, DEFAULT_BUDGET, 1, "objective evaluations per run, the same for every tuner")
    add_executor(p, "each (problem, tuner, seed) run (the workers find built-in and "
                    "entry-point tuners)")
    p.add_argument("--tuner-module", action="append", default=None, metavar="MOD[:CLASS]",
                   help="register the tuners of an importable module or a .py file (every "
                        "tuners.Tuner subclass it defines, or only CLASS) before the suite, as "
                        "fohflc tune does; they join the default --tuners; repeatable; recorded "
                        "with their version or SHA-256 in the provenance")
    p.add_argument("--seeds", type=int, default=DEFAULT_SEEDS, help="seeds 0..N-1 per tuner")
    p.add_argument("--tuners", nargs="+", default=None,
                   help="tuner names (default: %(default)s = every available tuner, "
                        "--tuner-module's included)")
    p.add_argument("--problems", nargs="+", default=None,
                   help=f"problems, of {', '.join(PROBLEMS)} (default: %(default)s = all)")
    p.add_argument("--duration", type=float, default=None,
                   help="shorten the scenario to this many seconds (smoke runs and tests)")
    from fohflc._options import add_progress
    from fohflc.studies._cli import add_study_output

    p.add_argument("--report", choices=("auto", "benchmark", "legacy"), default="auto",
                   help="benchmark: report.md and benchmark.md (reference-relative targets, "
                        "fohflc.studies.tuner_benchmark; needs the tuner random); legacy: "
                        "report.md only; auto: benchmark where it can")
    p.add_argument("--reference", nargs="+", default=[], metavar="FOLDER",
                   help="folders of further runs of the same problems (reference runs of "
                        "fohflc.studies.tuner_reference, another arm of the suite) whose best "
                        "values count for f_ref")
    add_study_output(p, "runs/tuner-suite")
    add_progress(p)


def main(argv: list[str] | None = None) -> int:
    from fohflc.studies._cli import standalone

    return standalone("tuner_suite", __doc__, add_arguments, run, argv)


if __name__ == "__main__":
    raise SystemExit(main())
