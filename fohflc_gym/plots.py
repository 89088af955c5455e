"""Figures (matplotlib, Agg backend, PNG). Plotting stays out of the numerics.

One colour per controller in every panel (`controller_colors`), one line style per link
(solid: link 1, dashed: link 2), and scales on which every controller stays visible: errors as
log magnitudes, torques on a symmetric-log axis, so a PID error of 1e-2 rad does not flatten a
fuzzy controller's 1e-6 rad to a line at zero.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

#: Fixed colours of the project's controllers, the same in every figure.
CONTROLLER_COLORS = {"FOHFLC": "tab:blue", "IOHFLC": "tab:orange", "PID": "tab:green",
                     "SAC": "tab:red", "PPO": "tab:purple", "TD3": "tab:brown",
                     "RESIDUAL-SAC": "tab:pink", "CTC": "tab:olive", "PD-GRAVITY": "tab:cyan",
                     "NMPC": "tab:gray"}
_SPARE = ["black", "gold", "navy", "maroon", "lime", "teal"]
LINK_STYLES = ("-", "--")


def controller_colors(labels) -> dict[str, str]:
    """Give each label a colour: the fixed one of a known controller kind, else a spare one.

    A kind is matched on the label's first word, case-insensitive (e.g.
    ``"fohflc (paper gains)"``).

    Parameters
    ----------
    labels : iterable of str
        The labels, e.g. a figure's controllers.

    Returns
    -------
    dict of str to str
        Label -> matplotlib colour.
    """
    out, spare = {}, iter(_SPARE * 4)
    for lab in labels:
        key = str(lab).split()[0].upper().replace("_", "-")
        out[lab] = CONTROLLER_COLORS.get(key) or next(spare)
    return out


def _figure(nrows: int, ncols: int, size: tuple[float, float]):
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    return fig, fig.subplots(nrows, ncols, squeeze=False)


def plot_episodes(episodes: dict, path: str | Path, params=None, title: str = "",
                  torque_limit: float | None = None, limit_label: str | None = None) -> Path:
    """Draw a figure like the paper's Fig. 8: tracking, torques, end-effector path and errors.

    Parameters
    ----------
    episodes : dict
        Label -> `fohflc_gym.episode.Episode`.
    path : path
        PNG file to write.
    params : PlantParams, optional
        For the end-effector path (default: eq. 1's Table 1 values).
    title : str, default ""
        The figure's title.
    torque_limit : float, optional
        Actuator limit [N m] drawn on the torque panel (None or inf: none drawn).
    limit_label : str, optional
        Legend text of that line (default ``"torque limit ±L N m"``).

    Returns
    -------
    Path
        The PNG written.
    """
    from fohflc_gym.plant import PlantParams, end_effector

    params = params or PlantParams()
    colors = controller_colors(episodes)
    fig, ax = _figure(2, 3, (15, 8))
    first = next(iter(episodes.values()))
    for j in range(2):
        ax[0, 0].plot(first.t, first.q_ref[:, j], color="k", ls=":", lw=1.5,
                      label=f"theta{j+1} ref")
    ref_path = end_effector(first.q_ref, params)
    ax[0, 2].plot(ref_path[:, 0], ref_path[:, 1], "k:", lw=1.5, label="reference")
    peak = 0.0
    for label, ep in episodes.items():
        c = colors[label]
        for j in range(2):
            ls = LINK_STYLES[j]
            ax[0, 0].plot(ep.t, ep.q[:, j], color=c, ls=ls, lw=1, label=f"theta{j+1} {label}")
            ax[0, 1].plot(ep.t, ep.tau[:, j], color=c, ls=ls, lw=1, label=f"tau{j+1} {label}")
            ax[1, j].semilogy(ep.t, np.abs(ep.e[:, j]) + 1e-14, color=c, lw=1, label=label)
        if len(ep.tau):
            peak = max(peak, float(np.nanmax(np.abs(ep.tau))))
        p = end_effector(ep.q, params)
        ax[0, 2].plot(p[:, 0], p[:, 1], color=c, lw=1, label=label)
        ax[1, 2].semilogy(ep.t, np.abs(ep.e).sum(axis=1) + 1e-14, color=c, lw=1, label=label)
    # The error starts at exactly 0: bound the log axes by the errors' own low percentile so the
    # t = 0 sample does not stretch them to the floor.
    floors = [np.percentile(a[a > 0], 1) for ep in episodes.values()
              for a in (np.abs(ep.e[:, 0]), np.abs(ep.e[:, 1]), np.abs(ep.e).sum(axis=1))
              if np.any(a > 0)]
    if floors:
        for a in (ax[1, 0], ax[1, 1], ax[1, 2]):
            a.set_ylim(bottom=max(min(floors) / 3.0, 1e-14))
    # Torques span 1e-2 to 1e2 N m between controllers: linear near zero, log beyond 1 N m.
    ax[0, 1].set_yscale("symlog", linthresh=1.0)
    if torque_limit is not None and np.isfinite(torque_limit):
        lab = limit_label or f"torque limit ±{torque_limit:g} N m"
        for s in (1, -1):
            ax[0, 1].axhline(s * torque_limit, color="k", lw=0.8, ls="-.",
                             label=lab if s > 0 else None)
    labels = [("(a) trajectory tracking", "t [s]", "angle [rad]"),
              (f"(b) controller output (peak {peak:.3g} N m)", "t [s]",
               "torque [N m] (symlog)"),
              ("(c) end-effector path", "x [m]", "y [m]"),
              ("(d) position error, link 1", "t [s]", "|e1| [rad]"),
              ("(e) position error, link 2", "t [s]", "|e2| [rad]"),
              ("(f) |e1| + |e2|", "t [s]", "[rad]")]
    for a, (t_, x_, y_) in zip(ax.flat, labels, strict=True):
        a.set_title(t_)
        a.set_xlabel(x_)
        a.set_ylabel(y_)
        a.grid(True, alpha=0.3)
        a.legend(fontsize=7)
    ax[0, 2].set_aspect("equal", adjustable="datalim")
    if title:
        fig.suptitle(title + "   (solid: link 1, dashed: link 2)")
    path = Path(path)
    fig.savefig(path, dpi=110)
    return path
