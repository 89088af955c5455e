"""Matplotlib drawing of the arm for ``render_mode="rgb_array"`` (Agg, no pyplot, no screen)."""

from __future__ import annotations

import numpy as np

from fohflc_gym.plant import PlantParams, end_effector


class ArmRenderer:
    """Draws the arm, its payload and the reference pose into an RGB array.

    Parameters
    ----------
    params
        plant parameters (link lengths)
    size
        image side [px]
    """

    def __init__(self, params: PlantParams, size: int = 400) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        self.params = params
        self.fig = Figure(figsize=(size / 100, size / 100), dpi=100)
        self.canvas = FigureCanvasAgg(self.fig)
        self.ax = self.fig.add_axes((0, 0, 1, 1))
        reach = 1.1 * (params.l1 + params.l2)
        self.ax.set_xlim(-reach, reach)
        self.ax.set_ylim(-reach, reach)
        self.ax.set_aspect("equal")
        self.ax.axis("off")
        (self.ref_line,) = self.ax.plot([], [], "--", color="0.6", lw=2, label="reference")
        (self.arm_line,) = self.ax.plot([], [], "-o", color="tab:blue", lw=4, ms=6, label="arm")
        self.load = self.ax.scatter([0.0], [0.0], s=[1.0], color="tab:red", zorder=3)
        self.text = self.ax.text(-0.95 * reach, 0.9 * reach, "", fontsize=9)
        self.ax.axhline(0.0, color="0.85", lw=1, zorder=0)

    def _points(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        elbow = self.params.l1 * np.array([np.cos(q[0]), np.sin(q[0])])
        tip = end_effector(q, self.params)
        return np.array([0.0, elbow[0], tip[0]]), np.array([0.0, elbow[1], tip[1]])

    def draw(self, q, q_ref, payload: float, t: float) -> np.ndarray:
        """RGB image (H, W, 3) uint8 of pose ``q`` [rad] over the reference pose ``q_ref``."""
        self.ref_line.set_data(*self._points(np.asarray(q_ref, dtype=float)))
        xs, ys = self._points(np.asarray(q, dtype=float))
        self.arm_line.set_data(xs, ys)
        self.load.set_offsets([[xs[-1], ys[-1]]])
        self.load.set_sizes([40.0 + 400.0 * payload])
        self.text.set_text(f"t = {t:.3f} s   payload = {payload:.3f} kg")
        self.canvas.draw()
        return np.asarray(self.canvas.buffer_rgba())[..., :3].copy()
