"""An independent joint PD law: the simplest baseline and the demo of ``fohflc simulate``."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from agents.base import ClassicalPolicy


@dataclass(frozen=True)
class PDParams:
    """tau_i = Kp_i e_i + Kd_i de_i (e = theta_ref - theta).

    :param Kp1: [N m/rad]  :param Kd1: [N m s/rad]  (joint 1)
    :param Kp2: [N m/rad]  :param Kd2: [N m s/rad]  (joint 2)
    """

    # Picked by hand at control_dt = 1e-3 s on the nominal scenario (COF 0.056, peak 3.7 N m);
    # doubling them makes the sampled loop ring against the 20 N m torque limit.
    Kp1: float = 150.0
    Kd1: float = 4.0
    Kp2: float = 60.0
    Kd2: float = 1.5

    def __post_init__(self) -> None:
        for k, v in self.__dict__.items():
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"PDParams.{k} must be finite and >= 0, got {v!r}")


class PD(ClassicalPolicy):
    """Stateless joint-space PD policy.

    :param params: the four gains
    """

    def __init__(self, params: PDParams = PDParams()) -> None:
        self.params = params

    def _act(self, obs: np.ndarray) -> np.ndarray:
        p = self.params
        kp = np.array([p.Kp1, p.Kp2])
        kd = np.array([p.Kd1, p.Kd2])
        return kp * obs[:, 0:2] + kd * obs[:, 2:4]
