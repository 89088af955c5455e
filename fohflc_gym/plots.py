"""Figures (matplotlib, Agg backend, PNG). Plotting stays out of the numerics.

One colour per controller in every panel (`controller_colors`), one line style per link
(solid: link 1, dashed: link 2), and scales on which every controller stays visible: errors as
log magnitudes, torques on a symmetric-log axis, so a PID error of 1e-2 rad does not flatten a
fuzzy controller's 1e-6 rad to a line at zero.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

#: Fixed colours of the project's entries that are not controller kinds (the learned
#: policies, NMPC); a kind's colour is its own (`fohflc_gym.control.base.ControllerKind.color`).
ENTRY_COLORS = {"SAC": "tab:red", "PPO": "tab:purple", "TD3": "tab:brown",
                "RESIDUAL-SAC": "tab:pink", "NMPC": "tab:gray"}
_SPARE = ["black", "gold", "navy", "maroon", "lime", "teal"]
LINK_STYLES = ("-", "--")


def controller_colors(labels) -> dict[str, str]:
    """Give each label a colour: the fixed one of a known controller kind, else a spare one.

    A kind is matched on the label's first word, case-insensitive (e.g.
    ``"fohflc (paper gains)"``); the fixed colours are `controller_color_table`'s.

    Parameters
    ----------
    labels : iterable of str
        The labels, e.g. a figure's controllers.

    Returns
    -------
    dict of str to str
        Label -> matplotlib colour.
    """
    fixed = controller_color_table()
    out, spare = {}, iter(_SPARE * 4)
    for lab in labels:
        key = str(lab).split()[0].upper().replace("_", "-")
        out[lab] = fixed.get(key) or next(spare)
    return out


def controller_color_table() -> dict[str, str]:
    """Return the fixed colours of the controllers.

    Each registered kind's (`fohflc_gym.control.KINDS`, by its name upper-cased) and the other
    entries' (`ENTRY_COLORS`).

    Returns
    -------
    dict of str to str
        Upper-case entry name -> matplotlib colour.
    """
    from fohflc_gym.control import KINDS

    table = {k.name.upper(): k.color for k in KINDS.values() if k.color}
    return {**table, **ENTRY_COLORS}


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


def plot_fronts(curves: dict, path: str | Path, budgets: dict | None = None,
                points: dict | None = None, colors: dict | None = None,
                labels: Mapping | None = None) -> Path:
    """COF against torque activity, one panel per period, one colour per controller.

    Parameters
    ----------
    curves : dict
        Panel title (a period) -> controller -> ``{"activity", "median", "low", "high"}``:
        the best COF within each activity [N m/s] (median over seeds) and its interval; NaN
        where there is none.
    path : path
        PNG file to write.
    budgets : dict, optional
        Name -> activity [N m/s], drawn as vertical lines.
    points : dict, optional
        Panel title -> label -> ``(activity, COF)``: entries without a front (learned
        policies, NMPC), drawn as markers; numbers, or equal-length sequences for a marker
        per unit (e.g. per tuning seed).
    colors : dict, optional
        Label -> colour (default `controller_colors`).
    labels : dict, optional
        Key -> legend text (default: the key).

    Returns
    -------
    Path
        The PNG written.
    """
    points = points or {}
    keys = list(dict.fromkeys([k for c in curves.values() for k in c]
                              + [k for p in points.values() for k in p]))
    colors = {**controller_colors(keys), **(colors or {})}
    labels = labels or {}
    n = max(len(curves), 1)
    fig, ax = _figure(1, n, (4.2 * n, 4.0))
    for a, (title, per) in zip(ax[0], curves.items(), strict=False):
        for k, c in per.items():
            x = np.asarray(c["activity"], dtype=float)
            m = np.asarray(c["median"], dtype=float)
            lo = np.asarray(c["low"], dtype=float)
            hi = np.asarray(c["high"], dtype=float)
            ok = np.isfinite(m)
            if not ok.any():
                continue
            a.plot(x[ok], m[ok], color=colors[k], lw=1.5, label=labels.get(k, k),
                   drawstyle="steps-post")
            a.fill_between(x[ok], lo[ok], hi[ok], color=colors[k], alpha=0.2, step="post")
        for k, (xa, yc) in points.get(title, {}).items():
            a.plot(np.atleast_1d(xa), np.atleast_1d(yc), "s", color=colors[k],
                   label=labels.get(k, k))
        for name, b in (budgets or {}).items():
            a.axvline(b, color="k", lw=0.7, ls=":")
            a.text(b, 1.0, f" {name}", transform=a.get_xaxis_transform(), fontsize=7,
                   va="top", rotation=90)
        a.set_xscale("log")
        a.set_yscale("log")
        a.set_title(f"{title}" + (" s" if title != "continuous" else ""))
        a.set_xlabel("torque activity [N m/s]")
        a.set_ylabel("best COF within it (median over seeds, 95 % CI)")
        a.grid(True, which="both", alpha=0.3)
        a.legend(fontsize=7)
    path = Path(path)
    fig.savefig(path, dpi=110)
    return path


def plot_error_series(series: dict, path: str | Path, title: str = "",
                      labels: Mapping | None = None) -> Path:
    """Tracking errors |e1|, |e2| over time (the paper's Fig. 8 (d)-(e)), one row per panel.

    Parameters
    ----------
    series : dict
        Row title (a period) -> label -> ``(t, e)``: times [s], shape (T,), and errors
        [rad], shape (T, 2).
    path : path
        PNG file to write.
    title : str
        The figure's title (none if empty).
    labels : dict, optional
        Key -> legend text (default: the key).

    Returns
    -------
    Path
        The PNG written.
    """
    labels = labels or {}
    keys = list(dict.fromkeys(k for s in series.values() for k in s))
    colors = controller_colors(keys)
    n = max(len(series), 1)
    fig, ax = _figure(n, 2, (11, 2.6 * n))
    for i, (row, per) in enumerate(series.items()):
        floors = []
        for k, (t, e) in per.items():
            e = np.abs(np.asarray(e, dtype=float))
            for j in range(2):
                ax[i, j].semilogy(t, e[:, j] + 1e-14, color=colors[k], lw=1,
                                  label=labels.get(k, k))
                if np.any(e[:, j] > 0):
                    floors.append(np.percentile(e[:, j][e[:, j] > 0], 1))
        for j in range(2):
            if floors:  # the error starts at 0: keep the t = 0 sample from stretching the axis
                ax[i, j].set_ylim(bottom=max(min(floors) / 3.0, 1e-14))
            ax[i, j].set_title(f"{row}: |e{j + 1}|, link {j + 1}")
            ax[i, j].set_xlabel("t [s]")
            ax[i, j].set_ylabel(f"|e{j + 1}| [rad]")
            ax[i, j].grid(True, alpha=0.3)
            if per:
                ax[i, j].legend(fontsize=7)
    if title:
        fig.suptitle(title)
    path = Path(path)
    fig.savefig(path, dpi=110)
    return path
