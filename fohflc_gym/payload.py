"""Payload schedules m_o(t) at the arm's tip (paper Fig. 2).

The paper varies the payload from 0.56699 kg to 0.14174 kg over the 4 s run (Fig. 2) without
giving its shape. The default reads Fig. 2 as a staircase of four levels changing at t = 1, 2,
3 s; a linear ramp and a constant payload are the alternatives (docs/design.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from fohflc_gym import validation as check

PAYLOAD_KINDS = ("staircase", "ramp", "constant")
STAIRCASE_LEVELS = (0.56699, 0.42524, 0.28349, 0.14174)


@dataclass(frozen=True)
class PayloadSchedule:
    """A piecewise payload table.

    ``mode="step"`` holds ``values[i]`` from ``times[i]`` until the next time; ``mode="linear"``
    interpolates between the points and holds the end values outside them.

    Attributes
    ----------
    times : tuple of float
        Breakpoints [s], strictly increasing.
    values : tuple of float
        Payload masses [kg] at the breakpoints, >= 0.
    mode : str
        ``"step"`` or ``"linear"``.
    kind : str
        The name it was built from (``staircase``, ``ramp``, ``constant`` or ``custom``).
    """

    times: tuple[float, ...]
    values: tuple[float, ...]
    mode: str = "step"
    kind: str = "custom"

    def __post_init__(self) -> None:
        """Check the table and store its numbers as tuples of floats.

        Raises
        ------
        ValueError
            If ``times`` and ``values`` are not finite 1-D sequences of equal, non-zero
            length, a payload is < 0 kg, the times are not strictly increasing, or ``mode``
            is neither ``"step"`` nor ``"linear"``.
        """
        # str, bool, complex and None entries are refused by name (float("0.5") and True
        # would pass, complex raised a TypeError naming nothing)
        t = check.array("PayloadSchedule.times", self.times, finite=False,
                        what="finite numbers [s]")
        v = check.array("PayloadSchedule.values", self.values, finite=False,
                        what="finite numbers [kg]")
        if t.ndim != 1 or t.size < 1 or v.shape != t.shape:
            raise ValueError("PayloadSchedule.times and values must be 1-D of equal, non-zero "
                             f"length, got {self.times!r} and {self.values!r}")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(v))):
            raise ValueError("PayloadSchedule.times and values must be finite")
        if np.any(v < 0):
            raise ValueError(f"PayloadSchedule.values (payload masses) must be >= 0 kg, got {v}")
        if np.any(np.diff(t) <= 0):
            raise ValueError(f"PayloadSchedule.times must be strictly increasing, got {t}")
        if self.mode not in ("step", "linear"):
            raise ValueError(f"PayloadSchedule.mode must be 'step' or 'linear', got {self.mode!r}")
        object.__setattr__(self, "times", tuple(float(x) for x in t))
        object.__setattr__(self, "values", tuple(float(x) for x in v))

    @classmethod
    def staircase(cls, levels=STAIRCASE_LEVELS, duration: float = 4.0) -> PayloadSchedule:
        """Build equal-length steps through ``levels`` over ``duration`` (the default, Fig. 2).

        Parameters
        ----------
        levels : sequence of float, default STAIRCASE_LEVELS
            Payload masses [kg], one per step.
        duration : float, default 4.0
            Time the steps span [s].

        Returns
        -------
        PayloadSchedule
            A ``"step"`` schedule of kind ``"staircase"``.
        """
        n = len(levels)
        return cls(tuple(duration * i / n for i in range(n)), tuple(levels), "step", "staircase")

    @classmethod
    def ramp(cls, start: float = STAIRCASE_LEVELS[0], end: float = STAIRCASE_LEVELS[-1],
             duration: float = 4.0) -> PayloadSchedule:
        """Build a linear ramp from ``start`` to ``end`` over ``duration``.

        Parameters
        ----------
        start : float, default STAIRCASE_LEVELS[0]
            Payload at time 0 [kg].
        end : float, default STAIRCASE_LEVELS[-1]
            Payload at ``duration`` and after [kg].
        duration : float, default 4.0
            Length of the ramp [s].

        Returns
        -------
        PayloadSchedule
            A ``"linear"`` schedule of kind ``"ramp"``.
        """
        return cls((0.0, duration), (start, end), "linear", "ramp")

    @classmethod
    def constant(cls, value: float = STAIRCASE_LEVELS[0]) -> PayloadSchedule:
        """Build a constant payload.

        Parameters
        ----------
        value : float, default STAIRCASE_LEVELS[0]
            The payload [kg].

        Returns
        -------
        PayloadSchedule
            A one-point schedule of kind ``"constant"``.
        """
        return cls((0.0,), (value,), "step", "constant")

    @classmethod
    def from_name(cls, name: str, duration: float = 4.0) -> PayloadSchedule:
        """Build the default schedule of a kind by name.

        Parameters
        ----------
        name : str
            ``"staircase"``, ``"ramp"`` or ``"constant"``.
        duration : float, default 4.0
            Time a staircase or ramp spans [s] (a constant ignores it).

        Returns
        -------
        PayloadSchedule
            The schedule, with the default levels.

        Raises
        ------
        ValueError
            For another name.
        """
        if name == "staircase":
            return cls.staircase(duration=duration)
        if name == "ramp":
            return cls.ramp(duration=duration)
        if name == "constant":
            return cls.constant()
        raise ValueError(f"payload must be one of {PAYLOAD_KINDS}, got {name!r}")

    def as_array(self) -> np.ndarray:
        """Return the flat table the kernels read.

        Returns
        -------
        ndarray, shape (2 + 2 K,)
            ``[linear?, K, t_0..t_{K-1}, v_0..v_{K-1}]`` (``linear?`` 1 or 0).
        """
        lin = 1.0 if self.mode == "linear" else 0.0
        return np.concatenate([[lin, len(self.times)], self.times, self.values]).astype(np.float64)

    def __call__(self, t) -> np.ndarray:
        """Return the payload mass [kg] at times ``t``, of the shape of ``t``."""
        t = np.asarray(t, dtype=np.float64)
        flat = t.reshape(-1)
        tab = self.as_array()
        return np.array([payload_at(float(x), tab) for x in flat]).reshape(t.shape)

    def to_dict(self) -> dict:
        """Return the schedule as a dict.

        Returns
        -------
        dict
            ``{"kind", "mode", "times", "values"}``, the tuples as lists.
        """
        return {"kind": self.kind, "mode": self.mode, "times": list(self.times),
                "values": list(self.values)}


@njit(cache=True)
def payload_at(t: float, tab: np.ndarray) -> float:
    """Compute the payload mass at time ``t`` from a table made by `PayloadSchedule.as_array`.

    Parameters
    ----------
    t : float
        Time [s].
    tab : ndarray
        `PayloadSchedule.as_array`.

    Returns
    -------
    float
        The payload [kg] (the end values held outside the breakpoints).
    """
    k = int(tab[1])
    times = tab[2:2 + k]
    values = tab[2 + k:2 + 2 * k]
    if t <= times[0] or k == 1:
        return values[0]
    if t >= times[k - 1]:
        return values[k - 1]
    i = 0
    while t >= times[i + 1]:
        i += 1
    if tab[0] == 0.0:
        return values[i]
    s = (t - times[i]) / (times[i + 1] - times[i])
    return values[i] + s * (values[i + 1] - values[i])
