"""Figures (matplotlib, Agg backend, PNG). Plotting stays out of the numerics."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _figure(nrows: int, ncols: int, size: tuple[float, float]):
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    return fig, fig.subplots(nrows, ncols, squeeze=False)


def plot_episodes(episodes: dict, path: str | Path, params=None, title: str = "") -> Path:
    """A figure like the paper's Fig. 8: tracking, torques, end-effector path and errors.

    :param episodes: label -> :class:`~fohflc_gym.rollout.Episode`
    :param path: PNG file to write
    :param params: :class:`~fohflc_gym.plant.PlantParams` for the end-effector path
    """
    from fohflc_gym.plant import PlantParams, end_effector

    params = params or PlantParams()
    fig, ax = _figure(2, 3, (15, 8))
    first = next(iter(episodes.values()))
    for j in range(2):
        ax[0, 0].plot(first.t, first.q_ref[:, j], "k--", lw=1.5, label=f"theta{j+1} ref")
    ref_path = end_effector(first.q_ref, params)
    ax[0, 2].plot(ref_path[:, 0], ref_path[:, 1], "k--", lw=1.5, label="reference")
    for label, ep in episodes.items():
        for j in range(2):
            ax[0, 0].plot(ep.t, ep.q[:, j], lw=1, label=f"theta{j+1} {label}")
            ax[0, 1].plot(ep.t, ep.tau[:, j], lw=1, label=f"tau{j+1} {label}")
            ax[1, j].plot(ep.t, ep.e[:, j], lw=1, label=label)
        p = end_effector(ep.q, params)
        ax[0, 2].plot(p[:, 0], p[:, 1], lw=1, label=label)
        ax[1, 2].semilogy(ep.t, np.abs(ep.e).sum(axis=1) + 1e-12, lw=1, label=label)
    labels = [("(a) trajectory tracking", "t [s]", "angle [rad]"),
              ("(b) controller output", "t [s]", "torque [N m]"),
              ("(c) end-effector path", "x [m]", "y [m]"),
              ("(d) position error, link 1", "t [s]", "e1 [rad]"),
              ("(e) position error, link 2", "t [s]", "e2 [rad]"),
              ("(f) |e1| + |e2|", "t [s]", "[rad]")]
    for a, (t_, x_, y_) in zip(ax.flat, labels, strict=True):
        a.set_title(t_)
        a.set_xlabel(x_)
        a.set_ylabel(y_)
        a.grid(True, alpha=0.3)
        a.legend(fontsize=7)
    ax[0, 2].set_aspect("equal", adjustable="datalim")
    if title:
        fig.suptitle(title)
    path = Path(path)
    fig.savefig(path, dpi=110)
    return path
