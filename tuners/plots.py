"""Convergence plots (matplotlib, Agg backend, PNG)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from tuners.base import History


def best_curve(history: History, budget: int) -> np.ndarray:
    """Return the best value after 1, 2, ... evaluations (held after the run's last one).

    Parameters
    ----------
    history : tuners.base.History
        The run.
    budget : int
        Length of the curve (evaluations).

    Returns
    -------
    ndarray, shape (budget,)
        Best true value so far; NaN for an empty run.
    """
    b = history.best_so_far()
    out = np.full(budget, np.nan)
    out[:len(b)] = b[:budget]
    if 0 < len(b) < budget:
        out[len(b):] = b[-1]
    return out


def plot_convergence(runs: Mapping[str, Sequence[History]], budget: int, path: str | Path,
                     title: str = "", ylabel: str = "best value", log: bool = True,
                     points: bool = False) -> Path:
    """Plot best value against evaluations: the median over runs and its IQR band, per label.

    Parameters
    ----------
    runs : Mapping[str, Sequence[History]]
        Label -> histories (one per seed).
    budget : int
        The evaluations axis runs from 1 to ``budget``.
    path : str or pathlib.Path
        PNG file to write.
    title : str
        Title of the plot.
    ylabel : str
        Label of the value axis.
    log : bool
        Log-scaled value axis (needs positive values; falls back to linear).
    points : bool
        Also scatter every evaluation (useful for a single run): true values as
        filled dots, values that are only lower bounds (runs stopped early,
        ``History.is_bound``) as hollow circles, labelled in the legend. The best-so-far
        curves never use a bound value.

    Returns
    -------
    pathlib.Path
        The file written.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.2), dpi=120)
    n = np.arange(1, budget + 1)
    positive = True
    lows, tops = [], []
    for i, (label, hs) in enumerate(runs.items()):
        color = f"C{i}"
        curves = np.array([best_curve(h, budget) for h in hs])
        med = np.nanmedian(curves, axis=0)
        lows.append(np.nanmin(curves))
        # Zoom past the first few evaluations: a diverging first guess (COF 1e4) would
        # otherwise squash the decades where the tuners differ.
        tops.append(np.nanmax(curves[:, min(budget - 1, max(1, budget // 50))]))
        positive &= bool(np.nanmin(curves) > 0)
        if points:
            labelled = False
            for h in hs:
                fin = np.isfinite(h.fun) & ~h.is_bound
                ax.scatter(np.arange(1, len(h) + 1)[fin], h.fun[fin], s=6, color=color,
                           alpha=0.45, linewidths=0, label="_nolegend_")
                positive &= bool(np.all(h.fun[fin] > 0))
                bnd = np.isfinite(h.fun) & h.is_bound
                if bnd.any():
                    ax.scatter(np.arange(1, len(h) + 1)[bnd], h.fun[bnd], s=10,
                               facecolors="none", edgecolors=color, alpha=0.45, linewidths=0.6,
                               label="_nolegend_" if labelled else
                               f"{label}: stopped early (value a lower bound)")
                    labelled = True
                    positive &= bool(np.all(h.fun[bnd] > 0))
        lab = label if len(hs) == 1 else f"{label} (median of {len(hs)}, IQR)"
        ax.plot(n, med, color=color, lw=1.6, label=lab)
        if len(hs) > 1:
            q25, q75 = np.nanpercentile(curves, [25, 75], axis=0)
            ax.fill_between(n, q25, q75, color=color, alpha=0.2, linewidth=0)
    if log and positive:
        ax.set_yscale("log")
        lo, hi = min(lows), max(tops)
        if np.isfinite(lo) and np.isfinite(hi) and hi > lo > 0:
            ax.set_ylim(lo / 1.5, hi * 1.5)
    ax.set_xlabel("objective evaluations")
    ax.set_ylabel(ylabel)
    ax.set_xlim(1, budget)
    ax.grid(True, which="major", alpha=0.3)
    ax.legend(fontsize=8)
    if title:
        ax.set_title(title, fontsize=10)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path)
    plt.close(fig)
    return path


def ecdf_targets(runs: Mapping[str, Sequence[History]], n_targets: int = 31) -> np.ndarray:
    """Choose fixed targets for `runtime_ecdf`, hardest last.

    From the median first value of all runs down to the best value any run reached, evenly
    spaced in log (linearly if a value is <= 0): with no known optimum, the targets are set
    by what the compared tuners achieved, as COCO's "best 2009" reference targets are.

    Parameters
    ----------
    runs : mapping of str to sequence of History
        Label -> histories.
    n_targets : int
        Number of targets.

    Returns
    -------
    ndarray, shape (n_targets,)
        The targets, decreasing.
    """
    firsts = [h.true_fun()[0] for hs in runs.values() for h in hs if len(h)]
    finals = [float(np.min(h.best_so_far())) for hs in runs.values() for h in hs if len(h)]
    if not firsts or not np.all(np.isfinite(finals)):
        raise ValueError("every run needs at least one finite true value")
    lo = min(finals)
    fin = np.asarray(firsts)[np.isfinite(firsts)]
    hi = max(float(np.median(fin)), lo) if fin.size else lo
    if lo > 0:
        return np.geomspace(hi, lo, n_targets)
    return np.linspace(hi, lo, n_targets)


def runtime_ecdf(histories: Sequence[History], targets: np.ndarray,
                 budget: int) -> np.ndarray:
    """Compute the fraction of (run, target) pairs reached within 1, 2, ... evaluations.

    A pair is reached at the first evaluation whose best-so-far true value is <= the target
    (a value that is only a lower bound never counts). COCO's fixed-target view: the curve
    of a tuner that reaches more targets sooner lies above and to the left.

    Parameters
    ----------
    histories : sequence of History
        The runs of one tuner.
    targets : ndarray
        The targets (`ecdf_targets`).
    budget : int
        Length of the curve (evaluations).

    Returns
    -------
    ndarray, shape (budget,)
        The fraction reached, in [0, 1].
    """
    targets = np.asarray(targets, dtype=float)
    hits = np.zeros(budget + 1)
    for h in histories:
        b = h.best_so_far()[:budget]
        for t in targets:
            idx = np.flatnonzero(b <= t)
            if idx.size:
                hits[idx[0] + 1] += 1
    return np.cumsum(hits)[1:] / (len(histories) * len(targets))


def plot_ecdf(runs: Mapping[str, Sequence[History]], budget: int, path: str | Path,
              title: str = "", n_targets: int = 31) -> Path:
    """Plot the fixed-target ECDF per label (same colours as `plot_convergence`), log x axis.

    Parameters
    ----------
    runs : mapping of str to sequence of History
        Label -> histories (one per seed).
    budget : int
        The evaluations axis runs from 1 to ``budget``.
    path : str or pathlib.Path
        PNG file to write.
    title : str
        Title of the plot.
    n_targets : int
        Number of targets (`ecdf_targets`).

    Returns
    -------
    pathlib.Path
        The file written.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    targets = ecdf_targets(runs, n_targets)
    fig, ax = plt.subplots(figsize=(7, 4.2), dpi=120)
    n = np.arange(1, budget + 1)
    for i, (label, hs) in enumerate(runs.items()):
        ax.step(n, runtime_ecdf(hs, targets, budget), where="post", color=f"C{i}", lw=1.6,
                label=f"{label} ({len(hs)} runs)")
    ax.set_xscale("log")
    ax.set_xlim(1, budget)
    ax.set_ylim(0, 1.02)
    ax.set_xlabel("objective evaluations")
    ax.set_ylabel("fraction of (run, target) pairs reached")
    ax.grid(True, which="major", alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    ax.set_title(title or f"{len(targets)} targets, log-spaced from {targets[0]:.3g} to "
                 f"{targets[-1]:.3g}", fontsize=10)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path)
    plt.close(fig)
    return path
