"""Reference trajectory: cubic segments between via-points with zero velocity at each (eqs. 15-17).

Each joint follows, on segment ``[t_k, t_{k+1}]`` of length ``h``, the cubic

    theta(t) = p_k + (p_{k+1} - p_k) (3 s^2 - 2 s^3),   s = (t - t_k) / h            (eq. 15)

which is the unique cubic of eq. 15 meeting the via-points with zero end velocities (eq. 16).
Before the first via time the reference holds the first point, after the last it holds the last.
The paper's default: theta1 0 -> 1 rad (0-2 s) -> 0.5 rad (2-4 s), theta2 0 -> 2 rad -> 4 rad.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numba import njit

from fohflc_gym import validation as check

#: Segment shapes: the paper's cubic (eq. 15, zero velocity at the via-points) and, as an
#: alternative reading of the reference, the quintic with zero velocity and acceleration there,
#: ``s^3 (10 - 15 s + 6 s^2)``.
TRAJECTORY_KINDS = ("cubic", "quintic")


@dataclass(frozen=True)
class Trajectory:
    """Via-points of the reference.

    Attributes
    ----------
    times : tuple of float
        Via times [s], strictly increasing, shape (K,), K >= 2.
    positions : tuple[tuple[float, float], ...]
        Joint angles at the via times [rad], shape (K, 2).
    kind : str
        Segment shape, one of `TRAJECTORY_KINDS`: ``"cubic"`` (eq. 15, the default) or
        ``"quintic"``.

    Raises
    ------
    ValueError
        If the times or positions are not finite or not of these shapes, the times are not
        strictly increasing, or ``kind`` is unknown.
    """

    times: tuple[float, ...] = (0.0, 2.0, 4.0)
    positions: tuple[tuple[float, float], ...] = ((0.0, 0.0), (1.0, 2.0), (0.5, 4.0))
    kind: str = field(default="cubic", repr=False)

    def __post_init__(self) -> None:
        """Check the via-points and store them as tuples of floats."""
        t = check.array("Trajectory.times", self.times, finite=False, what="finite numbers [s]")
        p = check.array("Trajectory.positions", self.positions, finite=False,
                        what="finite numbers [rad]")
        if t.ndim != 1 or t.size < 2:
            raise ValueError(f"Trajectory.times must be 1-D with >= 2 entries, got {self.times!r}")
        if p.shape != (t.size, 2):
            raise ValueError(
                f"Trajectory.positions must have shape ({t.size}, 2), got {p.shape}")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(p))):
            raise ValueError("Trajectory.times and positions must be finite")
        if np.any(np.diff(t) <= 0):
            raise ValueError(f"Trajectory.times must be strictly increasing, got {self.times!r}")
        if self.kind not in TRAJECTORY_KINDS:
            raise ValueError(f"Trajectory.kind must be one of {TRAJECTORY_KINDS}, got "
                             f"{self.kind!r}")
        object.__setattr__(self, "times", tuple(float(x) for x in t))
        object.__setattr__(self, "positions", tuple((float(a), float(b)) for a, b in p))

    def as_array(self) -> np.ndarray:
        """Return the flat table the kernels read.

        Returns
        -------
        ndarray, shape (3 K + 2,)
            ``[K, t_0..t_{K-1}, p1_0..p1_{K-1}, p2_0..p2_{K-1}, shape]`` (``shape``: 0 cubic,
            1 quintic).
        """
        p = np.asarray(self.positions)
        return np.concatenate([[len(self.times)], self.times, p[:, 0], p[:, 1],
                               [float(TRAJECTORY_KINDS.index(self.kind))]]).astype(np.float64)

    def __call__(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return the reference position, velocity and acceleration at times ``t``.

        Parameters
        ----------
        t : array_like
            Times [s].

        Returns
        -------
        position : ndarray, shape (..., 2)
            Joint angles [rad].
        velocity : ndarray, shape (..., 2)
            Joint rates [rad/s].
        acceleration : ndarray, shape (..., 2)
            Joint accelerations [rad/s^2].
        """
        t = np.asarray(t, dtype=np.float64)
        flat = np.ascontiguousarray(t.reshape(-1))
        out = np.empty((flat.size, 6))
        _reference_loop(flat, self.as_array(), out)
        out = out.reshape(t.shape + (6,))
        return out[..., 0:2], out[..., 2:4], out[..., 4:6]

    def to_dict(self) -> dict:
        """Return the via-points as a dict.

        Returns
        -------
        dict
            ``{"kind", "times", "positions"}``, the tuples as lists.
        """
        return {"kind": self.kind, "times": list(self.times),
                "positions": [list(p) for p in self.positions]}


@njit(cache=True)
def reference(t: float, tab: np.ndarray) -> tuple[float, float, float, float, float, float]:
    """Compute the reference at time ``t`` from a table made by `Trajectory.as_array`.

    Before the first via time and after the last the reference holds its end position, at
    rest.

    Parameters
    ----------
    t : float
        Time [s].
    tab : ndarray
        `Trajectory.as_array`.

    Returns
    -------
    tuple of float
        ``(theta1, theta2, dtheta1, dtheta2, ddtheta1, ddtheta2)`` [rad, rad/s, rad/s^2].
    """
    k = int(tab[0])
    times = tab[1:1 + k]
    if t <= times[0]:
        return tab[1 + k], tab[1 + 2 * k], 0.0, 0.0, 0.0, 0.0
    if t >= times[k - 1]:
        return tab[k + k], tab[k + 2 * k], 0.0, 0.0, 0.0, 0.0
    i = 0
    while t >= times[i + 1]:
        i += 1
    h = times[i + 1] - times[i]
    s = (t - times[i]) / h
    if tab[1 + 3 * k] == 0.0:
        shape = s * s * (3.0 - 2.0 * s)           # eq. 15 normalised
        dshape = 6.0 * s * (1.0 - s) / h           # eq. 16
        ddshape = (6.0 - 12.0 * s) / (h * h)       # eq. 17
    else:
        shape = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)
        dshape = 30.0 * s * s * (1.0 - s) * (1.0 - s) / h
        ddshape = 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s) / (h * h)
    d1 = tab[1 + k + i + 1] - tab[1 + k + i]
    d2 = tab[1 + 2 * k + i + 1] - tab[1 + 2 * k + i]
    return (tab[1 + k + i] + d1 * shape, tab[1 + 2 * k + i] + d2 * shape,
            d1 * dshape, d2 * dshape, d1 * ddshape, d2 * ddshape)


@njit(cache=True)
def _reference_loop(t: np.ndarray, tab: np.ndarray, out: np.ndarray) -> None:
    for i in range(t.shape[0]):
        r = reference(t[i], tab)
        for j in range(6):
            out[i, j] = r[j]
