"""Independent PID per link: parameters, the hand-set default, packing, its kind.

    tau_i = Kp_i e_i + Ki_i int e_i + Kd_i de_i,   de_i = dtheta_ref,i - dtheta_i (measured rate)
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from fohflc_gym.control.base import (
    OFF,
    RELAY_QUANTUM,
    RELAY_RATE_NOISE,
    RELAY_STEP,
    ControllerKind,
    Layout,
    check_gains,
    design_space,
    relay_face,
)
from fohflc_gym.control.kernels import P_LEN, P_LIMIT, PID, RULES3, RULES7, Packed
from fohflc_gym.control.options import OperatorOptions
from fohflc_gym.fractional import FractionalOperator

PID_GAINS = ("Kp1", "Ki1", "Kd1", "Kp2", "Ki2", "Kd2")


@dataclass(frozen=True)
class PIDParams:
    """Independent PID per link: tau_i = Kp_i e_i + Ki_i int e_i + Kd_i de_i.

    Parameters
    ----------
    Kp1, Kp2
        [N m/rad]  :param Ki1, Ki2: [N m/(rad s)]  :param Kd1, Kd2: [N m s/rad]
    """

    Kp1: float
    Ki1: float
    Kd1: float
    Kp2: float
    Ki2: float
    Kd2: float

    def __post_init__(self) -> None:
        check_gains(self, PID_GAINS)

    def to_dict(self) -> dict[str, float]:
        return dataclasses.asdict(self)


# Hand-set on the nominal scenario (continuous timing: IAE 9.35e-3, 1.09e-2, peak 3.7 N m);
# the paper gives no PID gains (PID_KIND.no_paper).
PID_DEFAULT = PIDParams(Kp1=300.0, Ki1=300.0, Kd1=6.0, Kp2=150.0, Ki2=150.0, Kd2=3.0)


def pack_gains(gains, control_dt: float, torque_limit: float) -> Packed:
    """Six gains ``(Kp1, Ki1, Kd1, Kp2, Ki2, Kd2)`` on the ``PID`` kernel; its two integrators
    are one section each (``Ki = 0`` leaves them running but unused: a PD)."""
    p = np.zeros(P_LEN)
    p[P_LIMIT] = torque_limit
    p[1:7] = gains
    sec, sos = integrator_sections(control_dt)
    return Packed(PID, (p, sec, sos, RULES7, RULES3), 2, 2)


def integrator_sections(control_dt: float) -> tuple[np.ndarray, np.ndarray]:
    """``(sec, sos)`` of two exact integrators of the errors, one per link: plain states in
    continuous timing, one Tustin section each in sampled timing (the PID and MODEL kernels)."""
    integ = FractionalOperator("integral", 1.0)
    sos = np.ascontiguousarray(np.vstack([integ.sos(control_dt)] * 2))
    return np.array([[0.0, 1.0, 0.0], [0.0, 1.0, 0.0]]), sos


def pack_pid(params: PIDParams, options: OperatorOptions, control_dt: float,
             torque_limit: float, sampled: bool) -> Packed:
    """PID parameters on the ``PID`` kernel (``options`` and ``sampled`` do not change it)."""
    return pack_gains([params.Kp1, params.Ki1, params.Kd1, params.Kp2, params.Ki2, params.Kd2],
                      control_dt, torque_limit)


# The fair study's search box (fohflc_gym.control.base.DesignSpace): each gain from "off" up to
# ten times the gain at which the smallest signal its sensor resolves saturates the 20 N m
# drive by itself (one encoder count for Kp, one count integrated over one 1e-4 s step for
# Ki, one sigma of rate noise for Kd). Shared with PD+gravity, whose gains are PID's P and D.
KP_FACE = relay_face("one encoder count", RELAY_QUANTUM)
KI_FACE = relay_face("one encoder count held for one 1e-4 s step", RELAY_QUANTUM * RELAY_STEP)
KD_FACE = relay_face("one sigma of rate-sensor noise", RELAY_RATE_NOISE)
_ROW = {"Kp": (1e-4, KP_FACE[0], True, OFF, KP_FACE[1]),
        "Ki": (1e-4, KI_FACE[0], True, OFF, KI_FACE[1]),
        "Kd": (1e-4, KD_FACE[0], True, OFF, KD_FACE[1])}
PID_SPACE = design_space([_ROW[n[:-1]] for n in PID_GAINS])

PID_KIND = ControllerKind(
    name="pid", label="PID", params_class=PIDParams,
    layout=Layout.of("pid", PID_GAINS, PIDParams),
    kernel=PID, packer=pack_pid, default_params=PID_DEFAULT, paper_params=None,
    design_space=PID_SPACE, color="tab:green",
    summary="Independent PID per link (6 gains).",
    no_paper="the paper gives no PID gains, only their IAE (8.599e-3, 2.472e-2); use PID() "
             "for the hand-set default or tune them with `fohflc tune --controller pid`")
