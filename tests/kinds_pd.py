"""A third controller kind, to show what adding one takes: a plain PD per link.

    tau_i = Kp_i e_i + Kd_i de_i

This module and ``register(PD_KIND)`` are the whole of it: the evaluator, the tuning objective,
``GainTuning-v0``, ``agents.POLICIES`` and ``fohflc tune --controller pd`` then know it. It needs
no engine change because it packs onto the compiled PID kernel with Ki = 0 (the kernel's two
integrators then run but are multiplied by 0, so the torque is exactly Kp e + Kd de).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from fohflc_gym.control.base import ControllerKind, Layout, check_gains
from fohflc_gym.control.kernels import PID
from fohflc_gym.control.pid import pack_gains

PD_GAINS = ("Kp1", "Kd1", "Kp2", "Kd2")


@dataclass(frozen=True)
class PDParams:
    """Independent PD per link: [N m/rad] Kp, [N m s/rad] Kd."""

    Kp1: float
    Kd1: float
    Kp2: float
    Kd2: float

    def __post_init__(self) -> None:
        check_gains(self, PD_GAINS)

    def to_dict(self) -> dict[str, float]:
        return dataclasses.asdict(self)


def pack_pd(params: PDParams, options, control_dt, torque_limit, sampled):
    return pack_gains([params.Kp1, 0.0, params.Kd1, params.Kp2, 0.0, params.Kd2],
                      control_dt, torque_limit)


PD_KIND = ControllerKind(
    name="pd", label="PD", params_class=PDParams,
    layout=Layout.of("pd", PD_GAINS, PDParams), kernel=PID, packer=pack_pd,
    default_params=PDParams(Kp1=300.0, Kd1=6.0, Kp2=150.0, Kd2=3.0),
    summary="Independent PD per link (4 gains).")
