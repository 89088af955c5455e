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

    Parameters
    ----------
    times
        breakpoints [s], strictly increasing
    values
        payload masses [kg] at the breakpoints, >= 0
    mode
        ``"step"`` or ``"linear"``
    kind
        the name it was built from (``staircase``, ``ramp``, ``constant`` or ``custom``)
    """

    times: tuple[float, ...]
    values: tuple[float, ...]
    mode: str = "step"
    kind: str = "custom"

    def __post_init__(self) -> None:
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
        """Equal-length steps through ``levels`` over ``duration`` (the default, Fig. 2)."""
        n = len(levels)
        return cls(tuple(duration * i / n for i in range(n)), tuple(levels), "step", "staircase")

    @classmethod
    def ramp(cls, start: float = STAIRCASE_LEVELS[0], end: float = STAIRCASE_LEVELS[-1],
             duration: float = 4.0) -> PayloadSchedule:
        """Linear ramp from ``start`` to ``end`` over ``duration``."""
        return cls((0.0, duration), (start, end), "linear", "ramp")

    @classmethod
    def constant(cls, value: float = STAIRCASE_LEVELS[0]) -> PayloadSchedule:
        return cls((0.0,), (value,), "step", "constant")

    @classmethod
    def from_name(cls, name: str, duration: float = 4.0) -> PayloadSchedule:
        if name == "staircase":
            return cls.staircase(duration=duration)
        if name == "ramp":
            return cls.ramp(duration=duration)
        if name == "constant":
            return cls.constant()
        raise ValueError(f"payload must be one of {PAYLOAD_KINDS}, got {name!r}")

    def as_array(self) -> np.ndarray:
        """Flat table ``[linear?, K, t_0..t_{K-1}, v_0..v_{K-1}]`` for the kernels."""
        lin = 1.0 if self.mode == "linear" else 0.0
        return np.concatenate([[lin, len(self.times)], self.times, self.values]).astype(np.float64)

    def __call__(self, t) -> np.ndarray:
        """Payload mass [kg] at times ``t``."""
        t = np.asarray(t, dtype=np.float64)
        flat = t.reshape(-1)
        tab = self.as_array()
        return np.array([payload_at(float(x), tab) for x in flat]).reshape(t.shape)

    def to_dict(self) -> dict:
        return {"kind": self.kind, "mode": self.mode, "times": list(self.times),
                "values": list(self.values)}


@njit(cache=True)
def payload_at(t: float, tab: np.ndarray) -> float:
    """Payload mass [kg] at time t from a table made by `PayloadSchedule.as_array`."""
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
