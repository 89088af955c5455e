"""Sinusoidal torque disturbance added to the controller output (paper section 5.2, Table 6).

``d_i(t) = amplitude * sin(omega * t + phase)`` on each link in ``links``; the paper uses
1.0 sin(25 t) N m on link 1, link 2 or both.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from fohflc_gym import validation as check


@dataclass(frozen=True)
class Disturbance:
    """A sinusoidal torque ``amplitude * sin(omega * t + phase)`` on each link in ``links``.

    Attributes
    ----------
    amplitude : float
        Amplitude [N m] (0: no disturbance).
    omega : float
        Angular frequency [rad/s].
    links : tuple of int
        The links it acts on, a subset of (1, 2).
    phase : float
        Phase [rad].

    Raises
    ------
    ValueError
        If a number is not a finite real, or ``links`` is not a subset of (1, 2).
    """

    amplitude: float = 0.0
    omega: float = 25.0
    links: tuple[int, ...] = ()
    phase: float = 0.0

    def __post_init__(self) -> None:
        """Check the fields; store the numbers as floats and ``links`` sorted, each once."""
        for name in ("amplitude", "omega", "phase"):
            # a finite real number (str, bool, complex refused by name), stored as a float
            object.__setattr__(self, name, check.real(f"Disturbance.{name}", getattr(self, name)))
        links = tuple(sorted(set(int(i) for i in self.links)))
        if any(i not in (1, 2) for i in links):
            raise ValueError(f"Disturbance.links must be a subset of (1, 2), got {self.links!r}")
        object.__setattr__(self, "links", links)

    def as_array(self) -> np.ndarray:
        """Return the flat table the kernels read.

        Returns
        -------
        ndarray, shape (5,)
            ``[amplitude, omega, phase, on_link1, on_link2]``, the last two 1 or 0.
        """
        return np.array([self.amplitude, self.omega, self.phase,
                         1.0 if 1 in self.links else 0.0, 1.0 if 2 in self.links else 0.0])

    def __call__(self, t) -> np.ndarray:
        """Return the disturbance torques [N m] at times ``t``, shape (..., 2)."""
        t = np.asarray(t, dtype=np.float64)
        s = self.amplitude * np.sin(self.omega * t + self.phase)
        a = self.as_array()
        return np.stack([s * a[3], s * a[4]], axis=-1)

    def to_dict(self) -> dict:
        """Return the fields as a dict (``links`` as a list).

        Returns
        -------
        dict
            ``{"amplitude", "omega", "links", "phase"}``.
        """
        return {"amplitude": self.amplitude, "omega": self.omega, "links": list(self.links),
                "phase": self.phase}


@njit(cache=True, inline="always")
def disturbance_at(t: float, tab: np.ndarray) -> tuple[float, float]:
    """Compute the disturbance torques at time ``t`` from a table of `Disturbance.as_array`.

    Parameters
    ----------
    t : float
        Time [s].
    tab : ndarray, shape (5,)
        `Disturbance.as_array`.

    Returns
    -------
    tuple of float
        The torques on links 1 and 2 [N m].
    """
    if tab[0] == 0.0:
        # 12 of the 16 scenarios: skips a sine per time point. Adding the +-0 it would give
        # changes no nonzero torque.
        return 0.0, 0.0
    s = tab[0] * np.sin(tab[1] * t + tab[2])
    return s * tab[3], s * tab[4]
