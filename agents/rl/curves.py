"""Learning curves, performance profiles and the equal-steps read-off, training seeds as units.

A training run's ``eval/evaluations.npz`` (SB3's ``EvalCallback`` log, as ``fohflc train-rl``
writes it) holds, per evaluation, the returns of its episodes, ``-COF`` each (evaluation returns
are never scaled, `agents.rl.config`). Across the runs of one entry (its training seeds):

- `learning_curves` reads them into ``(n_runs, n_evals, n_episodes)`` COFs;
- `curve_band` gives per evaluation the IQM over the runs with a 95 % interval that resamples
  runs as units (`fohflc_gym.stats.unit_bootstrap_ci`: a run's episodes of one evaluation stay
  together; they share its weights, so they are not independent draws);
- `equal_steps` reads the curves at a budget of environment steps, by default the classical
  tuning budget `CLASSICAL_BUDGET_STEPS`, never past it;
- `performance_profile` is rliable's score distribution (Agarwal et al. 2021, fig. 4) for a cost:
  the fraction of a unit's episodes with COF at or below tau, averaged over the units, with a
  band that resamples units (tuning or training seeds) whole.

``python -m agents.rl.curves NAME=GLOB ... --out DIR`` draws the curves of each entry's runs
(``GLOB`` matches run folders or their ``evaluations.npz``) and writes ``curves.json``,
``curves.md`` and ``curves.png``. The intervals are `fohflc_gym.stats`'s; rliable itself only
checks them (``tests/test_stats.py``).
"""

from __future__ import annotations

import argparse
import glob
import json
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from fohflc_gym import stats

#: Evaluations of one classical tune at the ``paper`` budget: cuckoo search with 25 nests and
#: 100 iterations, 25 x (1 + 2 x 100) = 5,025 (`tuners.cuckoo.CuckooSearch.budget_for`;
#: ``docs/design.md``, "cuckoo search"), as every classical kind of the deployment and RL
#: comparisons is tuned (``fohflc study deployment --budget paper``), each evaluation one
#: episode of the nominal scenario.
CLASSICAL_BUDGET_EVALUATIONS = 5025
#: Control steps of one tuning evaluation: a 4 s episode at the learned policies' 10 ms period.
EPISODE_STEPS = 400
#: The classical tuning budget in environment steps, 5,025 x 400 = 2,010,000: what a classical
#: controller has seen of the plant when it is tuned, the budget at which a learned entry's
#: curve is read for the comparison at equal environment steps (`equal_steps`).
CLASSICAL_BUDGET_STEPS = CLASSICAL_BUDGET_EVALUATIONS * EPISODE_STEPS


def _npz_of(path: str | Path) -> Path:
    """Return a run folder's ``eval/evaluations.npz``, or the file itself."""
    p = Path(path)
    if p.is_dir():
        p = p / "eval" / "evaluations.npz"
    if not p.is_file():
        raise ValueError(f"runs: {path} is neither an evaluations.npz nor a run folder with "
                         "eval/evaluations.npz")
    return p


def load_run(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Read one run's evaluation log.

    Parameters
    ----------
    path : str or Path
        A run folder (``fohflc train-rl --out``) or its ``eval/evaluations.npz``.

    Returns
    -------
    timesteps : ndarray of int, shape (n_evals,)
        Environment steps at each evaluation.
    cof : ndarray, shape (n_evals, n_episodes)
        COF of each evaluation episode (minus the logged return).

    Raises
    ------
    ValueError
        No such file, keys missing, shapes that disagree, or steps not increasing.
    """
    p = _npz_of(path)
    with np.load(p) as d:
        if "timesteps" not in d.files or "results" not in d.files:
            raise ValueError(f"runs: {p} has no 'timesteps' and 'results' (not an EvalCallback "
                             "log)")
        t = np.asarray(d["timesteps"], dtype=np.int64)
        r = np.asarray(d["results"], dtype=np.float64)
    if r.ndim == 1:
        r = r[:, None]
    if t.ndim != 1 or r.ndim != 2 or len(t) != len(r) or len(t) == 0:
        raise ValueError(f"runs: {p}: timesteps {t.shape} and results {r.shape} disagree")
    if np.any(np.diff(t) <= 0):
        raise ValueError(f"runs: {p}: timesteps are not increasing")
    return t, -r


def evaluation_set(path: str | Path) -> str:
    """Name the episodes a run was evaluated on, from its ``train.json``.

    Parameters
    ----------
    path : str or Path
        A run folder or its ``eval/evaluations.npz``.

    Returns
    -------
    str
        ``heldout-noise`` or ``family-noise`` (``fohflc train-rl --validation``), ``nominal``
        (the single noisy nominal episode of the earlier runs), or ``unknown`` (no
        ``train.json`` beside the log).
    """
    p = Path(path)
    folder = p if p.is_dir() else p.parent.parent
    tj = folder / "train.json"
    if not tj.is_file():
        return "unknown"
    v = json.loads(tj.read_text()).get("validation")
    return "nominal" if not v else str(v.get("set", "unknown"))


def learning_curves(runs: Sequence[str | Path]) -> tuple[np.ndarray, np.ndarray]:
    """Read the evaluation logs of an entry's runs, one per training seed.

    Parameters
    ----------
    runs : sequence of str or Path
        Run folders or ``evaluations.npz`` files, one per seed, evaluated on one schedule.

    Returns
    -------
    timesteps : ndarray of int, shape (n_evals,)
        The common evaluation steps.
    cof : ndarray, shape (n_runs, n_evals, n_episodes)
        COF of every run's evaluation episodes.

    Raises
    ------
    ValueError
        No runs, or runs evaluated at other steps or with other episode counts.
    """
    if len(runs) == 0:
        raise ValueError("runs: give at least one run")
    logs = [load_run(r) for r in runs]
    t0, c0 = logs[0]
    for r, (t, c) in zip(runs, logs, strict=True):
        if not np.array_equal(t, t0) or c.shape != c0.shape:
            raise ValueError(f"runs: {r} is evaluated at other steps or with other episode "
                             f"counts than {runs[0]} ({len(t)} x {c.shape[1]} against "
                             f"{len(t0)} x {c0.shape[1]}): seeds of one entry share a schedule")
    return t0, np.stack([c for _, c in logs])


def curve_band(cof, statistic: str = "iqm", reps: int = stats.REPS,
               confidence: float = stats.CONFIDENCE, seed: int = 0) -> dict[str, np.ndarray]:
    """Per evaluation, the aggregate over runs and its interval, runs resampled as units.

    Parameters
    ----------
    cof : array_like, shape (n_runs, n_evals[, n_episodes])
        `learning_curves`' COFs; a run's score at an evaluation is the mean over its episodes.
    statistic : {"iqm", "mean", "median"}
        The aggregate over runs.
    reps : int
        Bootstrap replicates, >= 100.
    confidence : float
        Coverage of the interval, in (0, 1).
    seed : int
        Seed of the bootstrap's generator (the same at every evaluation).

    Returns
    -------
    dict of str to ndarray
        ``point``, ``low`` and ``high``, each of shape (n_evals,).

    Raises
    ------
    ValueError
        A shape of fewer than two axes, or as `fohflc_gym.stats.unit_bootstrap_ci`.
    """
    a = np.asarray(cof, dtype=np.float64)
    if a.ndim == 2:
        a = a[:, :, None]
    if a.ndim != 3:
        raise ValueError(f"cof must have shape (n_runs, n_evals[, n_episodes]), got {a.shape}")
    out = np.array([stats.unit_bootstrap_ci(a[:, k, :], statistic=statistic, reps=reps,
                                            confidence=confidence, seed=seed)
                    for k in range(a.shape[1])])
    return {"point": out[:, 0], "low": out[:, 1], "high": out[:, 2]}


def read_index(timesteps, steps: int) -> int:
    """Return the index of the last evaluation at or before ``steps``.

    Parameters
    ----------
    timesteps : array_like of int
        Increasing evaluation steps.
    steps : int
        The budget [environment steps], > 0.

    Returns
    -------
    int
        The evaluation whose policy had seen no more than ``steps`` steps.

    Raises
    ------
    ValueError
        A budget that is not a positive integer, or below the first evaluation.
    """
    t = np.asarray(timesteps)
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps <= 0:
        raise ValueError(f"steps must be a positive integer, got {steps!r}")
    k = int(np.searchsorted(t, steps, side="right")) - 1
    if k < 0:
        raise ValueError(f"steps={steps}: the first evaluation is at {int(t[0])} steps; no "
                         "policy of the curve had seen that few")
    return k


def equal_steps(timesteps, cof, steps: int = CLASSICAL_BUDGET_STEPS, statistic: str = "iqm",
                reps: int = stats.REPS, confidence: float = stats.CONFIDENCE,
                seed: int = 0) -> dict[str, Any]:
    """Read an entry's COF off its learning curves at a budget of environment steps.

    Each run is read at its last evaluation at or before ``steps`` (`read_index`): the policy
    it had after that many steps, with no credit for steps past the budget and no training
    beyond the runs. A curve that ends before the budget is read at its end and marked
    ``reached: False`` (the entry had fewer steps than the budget, not more).

    Parameters
    ----------
    timesteps : array_like of int, shape (n_evals,)
        The evaluation steps (`learning_curves`).
    cof : array_like, shape (n_runs, n_evals[, n_episodes])
        The runs' COFs.
    steps : int, default `CLASSICAL_BUDGET_STEPS`
        The budget [environment steps].
    statistic : {"iqm", "mean", "median"}
        The aggregate over runs.
    reps : int
        Bootstrap replicates, >= 100.
    confidence : float
        Coverage of the interval, in (0, 1).
    seed : int
        Seed of the bootstrap's generator.

    Returns
    -------
    dict
        ``budget``, ``step`` (the evaluation read), ``reached``, ``per_run`` (each run's mean
        COF there) and ``point``, ``low``, ``high`` (runs resampled as units).

    Raises
    ------
    ValueError
        As `read_index` or `curve_band`.
    """
    t = np.asarray(timesteps)
    a = np.asarray(cof, dtype=np.float64)
    if a.ndim == 2:
        a = a[:, :, None]
    if a.ndim != 3 or a.shape[1] != len(t):
        raise ValueError(f"cof must have shape (n_runs, {len(t)}[, n_episodes]), got "
                         f"{np.shape(cof)}")
    k = read_index(t, steps)
    point, lo, hi = stats.unit_bootstrap_ci(a[:, k, :], statistic=statistic, reps=reps,
                                            confidence=confidence, seed=seed)
    return {"budget": int(steps), "step": int(t[k]), "reached": bool(t[-1] >= steps),
            "per_run": a[:, k, :].mean(axis=1).tolist(), "point": point, "low": lo, "high": hi}


def profile_taus(*scores, n: int = 61) -> np.ndarray:
    """Log-spaced thresholds spanning the finite positive COFs of ``scores``.

    Parameters
    ----------
    *scores : array_like
        COFs of the entries to be drawn on one axis.
    n : int
        Number of thresholds, >= 2.

    Returns
    -------
    ndarray, shape (n,)
        From a little below the smallest COF to a little above the largest.

    Raises
    ------
    ValueError
        No positive COF, or ``n`` < 2.
    """
    if n < 2:
        raise ValueError(f"n must be >= 2, got {n}")
    v = np.concatenate([np.ravel(np.asarray(s, dtype=np.float64)) for s in scores])
    v = v[np.isfinite(v) & (v > 0)]
    if v.size == 0:
        raise ValueError("scores hold no positive COF to span")
    return np.geomspace(v.min() / 1.2, v.max() * 1.2, n)


def performance_profile(scores, taus, reps: int = stats.REPS,
                        confidence: float = stats.CONFIDENCE,
                        seed: int = 0) -> dict[str, np.ndarray]:
    """Compute a cost's score distribution: fraction of episodes with COF <= tau, units resampled.

    rliable's performance profile (a higher-is-better score above tau) read for a cost. A
    unit's fraction is over all its entries (scenarios, noise draws); the profile is the mean
    of the units' fractions, and its band resamples the units whole (the same replicates at
    every tau, so the band's ends are monotone in tau like the profile).

    Parameters
    ----------
    scores : array_like, shape (n_units, ...)
        One row per training or tuning seed.
    taus : array_like, shape (n_taus,)
        The thresholds [COF].
    reps : int
        Bootstrap replicates, >= 100.
    confidence : float
        Coverage of the band, in (0, 1).
    seed : int
        Seed of the bootstrap's generator.

    Returns
    -------
    dict of str to ndarray
        ``tau``, ``point``, ``low``, ``high``, each of shape (n_taus,).

    Raises
    ------
    ValueError
        As `fohflc_gym.stats.unit_bootstrap_ci`, or no thresholds.
    """
    tau = np.ravel(np.asarray(taus, dtype=np.float64))
    if tau.size == 0:
        raise ValueError("taus must hold at least one threshold")
    a = np.asarray(scores, dtype=np.float64)
    out = []
    for x in tau:
        def below(u: np.ndarray, x: float = x) -> np.ndarray:
            return (u.reshape(u.shape[0], -1) <= x).mean(axis=1)
        out.append(stats.unit_bootstrap_ci(a, reduce=below, statistic="mean", reps=reps,
                                           confidence=confidence, seed=seed))
    o = np.array(out)
    return {"tau": tau, "point": o[:, 0], "low": o[:, 1], "high": o[:, 2]}


# -- figures ------------------------------------------------------------------------------------

def entry_styles(labels: Sequence[str]) -> dict[str, tuple[str, str]]:
    """Give one colour per controller (the registry's) and a line style per entry sharing it.

    The colours are `fohflc_gym.plots.controller_colors`'.

    An entry named after a kind with a suffix (``ppo-industrial``) takes the kind's colour.

    Parameters
    ----------
    labels : sequence of str
        The entries.

    Returns
    -------
    dict of str to tuple of (str, str)
        Label -> (colour, line style).
    """
    from fohflc_gym.plots import controller_color_table, controller_colors

    fixed = controller_color_table()

    def base(lab: str) -> str:
        parts = str(lab).split()[0].split("-")
        for k in range(len(parts), 0, -1):
            key = "-".join(parts[:k])
            if key.upper().replace("_", "-") in fixed:
                return key
        return str(lab)

    colors = controller_colors([base(lab) for lab in labels])
    styles = ("-", "--", ":", "-.")
    used: dict[str, int] = {}
    out = {}
    for lab in labels:
        c = colors[base(lab)]
        out[lab] = (c, styles[used.get(c, 0) % len(styles)])
        used[c] = used.get(c, 0) + 1
    return out


def plot_curves(curves: Mapping[str, Mapping[str, Any]], path: str | Path,
                budget: int | None = CLASSICAL_BUDGET_STEPS,
                references: Mapping[str, tuple[float, float, float]] | None = None) -> None:
    """Draw learning curves with their bands, the budget line and classical references.

    Parameters
    ----------
    curves : mapping of str to mapping
        Entry -> ``{"timesteps", "point", "low", "high"}`` (`curve_band` with its steps).
    path : str or Path
        The PNG to write.
    budget : int or None
        Environment steps of the vertical line (default: the classical tuning budget).
    references : mapping of str to tuple of float, optional
        Entry -> (point, low, high) COF drawn as a horizontal line and band.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    refs = dict(references or {})
    st = entry_styles(list(curves) + list(refs))
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    for lab, c in curves.items():
        col, ls = st[lab]
        ax.plot(c["timesteps"], c["point"], color=col, ls=ls, label=lab)
        ax.fill_between(c["timesteps"], c["low"], c["high"], color=col, alpha=0.2, lw=0)
    for lab, (p, lo, hi) in refs.items():
        col, _ = st[lab]
        ax.axhline(p, color=col, ls="--", lw=1, label=f"{lab} (tuned)")
        ax.axhspan(lo, hi, color=col, alpha=0.1, lw=0)
    if budget is not None:
        ax.axvline(budget, color="0.3", ls=":", lw=1)
        ax.annotate(f"classical tuning budget\n{budget:,} steps", (budget, 1), fontsize=7,
                    xycoords=("data", "axes fraction"), ha="right", va="top")
    ax.set_yscale("log")
    ax.set_xlabel("environment steps")
    ax.set_ylabel("COF at evaluation (IQM over seeds, 95 % CI)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_profiles(panels: Mapping[str, Mapping[str, Mapping[str, Any]]],
                  path: str | Path) -> None:
    """Draw performance profiles, one panel per test set, one line and band per entry.

    Parameters
    ----------
    panels : mapping of str to mapping
        Panel title -> entry -> `performance_profile`'s result.
    path : str or Path
        The PNG to write.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels: list[str] = []
    for pr in panels.values():
        labels += [lab for lab in pr if lab not in labels]
    st = entry_styles(labels)
    fig, axes = plt.subplots(1, len(panels), figsize=(5.5 * len(panels), 4.2), squeeze=False,
                             sharey=True)
    for ax, (title, pr) in zip(axes[0], panels.items(), strict=True):
        for lab, p in pr.items():
            col, ls = st[lab]
            ax.step(p["tau"], p["point"], where="post", color=col, ls=ls, label=lab)
            ax.fill_between(p["tau"], p["low"], p["high"], step="post", color=col, alpha=0.15,
                            lw=0)
        ax.set_xscale("log")
        ax.set_xlabel("tau (COF)")
        ax.set_title(title, fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
    axes[0][0].set_ylabel("fraction of episodes with COF <= tau\n(seeds resampled, 95 % CI)")
    axes[0][-1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


# -- command line -------------------------------------------------------------------------------

#: What ``python -m agents.rl.curves`` writes into ``--out``.
OUT_FILES = ("curves.json", "curves.md", "curves.png")


def parse_runs(specs: Sequence[str], find: Callable[[str], list[str]] = glob.glob
               ) -> dict[str, list[str]]:
    """``NAME=GLOB`` entries -> each entry's runs, sorted.

    Parameters
    ----------
    specs : sequence of str
        ``NAME=GLOB``; ``GLOB`` matches run folders or ``evaluations.npz`` files.
    find : callable
        The glob (tests pass their own).

    Returns
    -------
    dict of str to list of str
        Entry -> its runs.

    Raises
    ------
    ValueError
        A malformed entry, a name given twice, or a glob that matches nothing.
    """
    out: dict[str, list[str]] = {}
    for spec in specs:
        name, sep, pattern = str(spec).partition("=")
        name, pattern = name.strip(), pattern.strip()
        if not sep or not name or not pattern:
            raise ValueError(f"runs take NAME=GLOB (e.g. ppo='runs/ppo-seed*'), got {spec!r}")
        if name in out:
            raise ValueError(f"runs: the name {name!r} is given twice")
        paths = sorted(find(pattern))
        if not paths:
            raise ValueError(f"runs {name}: nothing matches {pattern!r}")
        out[name] = paths
    return out


def curves_report(runs: Mapping[str, Sequence[str]], budget: int = CLASSICAL_BUDGET_STEPS,
                  reps: int = stats.REPS, seed: int = 0) -> dict[str, Any]:
    """Curves, their bands and the equal-steps read-off of every entry.

    Parameters
    ----------
    runs : mapping of str to sequence of str
        Entry -> its runs (`parse_runs`).
    budget : int
        Environment steps of the read-off.
    reps : int
        Bootstrap replicates, >= 100.
    seed : int
        Seed of the bootstrap's generator.

    Returns
    -------
    dict
        Entry -> ``runs``, ``timesteps``, ``point``/``low``/``high`` (lists), ``final`` (the
        last evaluation, `equal_steps` at the curve's end) and ``at_budget``.
    """
    from fohflc_gym.provenance import display_path

    out: dict[str, Any] = {}
    for name, paths in runs.items():
        t, c = learning_curves(paths)
        sets = sorted({evaluation_set(p) for p in paths})
        if len(sets) > 1:
            raise ValueError(f"runs: the runs of {name} were evaluated on different sets "
                             f"({', '.join(sets)}): seeds of one entry share their episodes")
        band = curve_band(c, reps=reps, seed=seed)
        out[name] = {"runs": [display_path(p) for p in paths], "n_runs": len(paths),
                     "episodes_per_evaluation": int(c.shape[2]), "evaluation_set": sets[0],
                     "timesteps": t.tolist(), **{k: v.tolist() for k, v in band.items()},
                     "final": equal_steps(t, c, int(t[-1]), reps=reps, seed=seed),
                     "at_budget": equal_steps(t, c, budget, reps=reps, seed=seed)}
    return out


def classical_references(study: str | Path, period: float = 0.01, reps: int = stats.REPS,
                         seed: int = 0) -> dict[str, dict[str, Any]]:
    """Return a deployment study's tuned kinds at ``period``: nominal COF over tuning seeds.

    What a curve is compared with at equal steps: each kind was tuned with
    `CLASSICAL_BUDGET_EVALUATIONS` episodes of the nominal scenario (at the ``paper`` budget)
    and judged on it under the study's evaluation noise.

    Parameters
    ----------
    study : str or Path
        A deployment study's folder (its ``study.json``; only read).
    period : float
        The control period [s] of the cells.
    reps : int
        Bootstrap replicates, >= 100.
    seed : int
        Seed of the bootstrap's generator.

    Returns
    -------
    dict of str to dict
        Kind -> ``per_seed`` (nominal COF of each tuning seed), ``budget`` (its tune's
        evaluations) and ``point``, ``low``, ``high`` (IQM, seeds resampled as units).

    Raises
    ------
    ValueError
        No ``study.json``, or no tuned cell at ``period``.
    """
    path = Path(study) / "study.json"
    if not path.is_file():
        raise ValueError(f"--reference-study {study}: no study.json there")
    st = json.loads(path.read_text())
    out = {}
    for key, recs in st.get("cells", {}).items():
        kind, lab = key.rsplit("-", 1)
        if lab == "continuous" or "tune" not in recs[0] or \
                abs(float(recs[0]["config"]["period"]) - period) > 1e-12 * period:
            continue
        cof = [next(r["cof"] for r in rec["rows"] if r["scenario"] == "nominal")
               for rec in recs]
        p, lo, hi = stats.unit_bootstrap_ci(cof, reps=reps, seed=seed)
        out[kind] = {"per_seed": cof, "budget": recs[0]["config"].get("budget"), "point": p,
                     "low": lo, "high": hi}
    if not out:
        raise ValueError(f"--reference-study {study}: no tuned cell at {period:g} s")
    return out


def curves_markdown(rep: Mapping[str, Any], budget: int,
                    references: Mapping[str, Mapping[str, Any]] | None = None) -> str:
    """Write the read-off table of `curves_report` as markdown.

    Parameters
    ----------
    rep : mapping
        `curves_report`'s result.
    budget : int
        Its budget [environment steps].
    references : mapping of str to mapping, optional
        `classical_references`, listed under the table.

    Returns
    -------
    str
        Markdown.
    """
    lines = ["# Learning curves, training seeds as units", "",
             f"IQM over runs of the COF at evaluation, 95 % interval resampling runs whole "
             f"(`fohflc_gym.stats.unit_bootstrap_ci`). Read at {budget:,} environment steps "
             "(the last evaluation at or before it; the classical tuning budget is "
             f"{CLASSICAL_BUDGET_STEPS:,} = {CLASSICAL_BUDGET_EVALUATIONS:,} evaluations x "
             f"{EPISODE_STEPS} steps) and at the end of the runs.", "",
             "Evaluation sets: `heldout-noise`, the nominal scenario under validation noise "
             "seeds; `family-noise`, the 16 scenarios in turn, one validation seed each; "
             "`nominal`, the nominal scenario under the run's evaluation noise (the earlier "
             "runs). Curves on different sets are not on one scale.", "",
             "| entry | runs | evaluation set | episodes per evaluation | at the budget: step "
             "read | COF there | at the end: step | COF there |",
             "|---|---|---|---|---|---|---|---|"]
    for name, e in rep.items():
        b, f = e["at_budget"], e["final"]
        note = "" if b["reached"] else " (runs end before the budget)"
        lines.append(f"| {name} | {e['n_runs']} | {e['evaluation_set']} | "
                     f"{e['episodes_per_evaluation']} | "
                     f"{b['step']:,}{note} | {b['point']:.4g} [{b['low']:.4g}, {b['high']:.4g}]"
                     f" | {f['step']:,} | {f['point']:.4g} [{f['low']:.4g}, {f['high']:.4g}] |")
    if references:
        lines += ["", "Beside them, the tuned controllers' nominal COF (IQM over tuning seeds, "
                  "seeds resampled as units), each tuned with the budget below in episodes of "
                  f"{EPISODE_STEPS} steps. The curves' COF is the runs' own evaluation episodes "
                  "(their evaluation set), not the judged ones.", "",
                  "| tuned kind | seeds | tuning budget [episodes] | nominal COF |",
                  "|---|---|---|---|"]
        for k, r in references.items():
            lines.append(f"| {k} | {len(r['per_seed'])} | {r['budget']} | {r['point']:.4g} "
                         f"[{r['low']:.4g}, {r['high']:.4g}] |")
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m agents.rl.curves NAME=GLOB ... --out DIR``.

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments (default: the command line's).

    Returns
    -------
    int
        0.
    """
    from fohflc_gym.provenance import provenance, write_json

    ap = argparse.ArgumentParser(prog="python -m agents.rl.curves",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", metavar="NAME=GLOB",
                    help="an entry's runs: folders of fohflc train-rl or evaluations.npz files")
    ap.add_argument("--budget", type=int, default=CLASSICAL_BUDGET_STEPS,
                    help="environment steps of the read-off (default: the classical tuning "
                         "budget)")
    ap.add_argument("--reps", type=int, default=stats.REPS, help="bootstrap replicates")
    ap.add_argument("--reference-study", default=None, metavar="DIR",
                    help="a deployment study whose tuned kinds' nominal COF is drawn beside "
                         "the curves (e.g. docs/results/deployment/paper-industrial)")
    ap.add_argument("--reference-period", type=float, default=0.01, metavar="S",
                    help="the control period of those cells [s]")
    ap.add_argument("--out", required=True, help="output folder")
    ap.add_argument("--overwrite", action="store_true", help="replace curves.* in --out")
    a = ap.parse_args(argv)
    runs = parse_runs(a.runs)
    if a.budget <= 0 or a.reps < 100:
        raise ValueError(f"--budget must be > 0 and --reps >= 100, got {a.budget}, {a.reps}")
    out = Path(a.out)
    there = [f for f in OUT_FILES if (out / f).exists()]
    if there and not a.overwrite:
        raise ValueError(f"--out {out} holds {there}: pass --overwrite to replace them")
    refs = None if a.reference_study is None else \
        classical_references(a.reference_study, a.reference_period, a.reps)
    rep = curves_report(runs, a.budget, a.reps)
    out.mkdir(parents=True, exist_ok=True)
    plot_curves({n: {k: e[k] for k in ("timesteps", "point", "low", "high")}
                 for n, e in rep.items()}, out / "curves.png", a.budget,
                None if refs is None else {k: (r["point"], r["low"], r["high"])
                                           for k, r in refs.items()})
    (out / "curves.md").write_text(curves_markdown(rep, a.budget, refs))
    write_json(out / "curves.json", {"budget": a.budget, "reps": a.reps, "entries": rep,
                                     "references": refs,
                                     "provenance": provenance({"runs": {n: e["runs"] for n, e in
                                                                        rep.items()}})})
    print(json.dumps({n: e["at_budget"]["point"] for n, e in rep.items()}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
