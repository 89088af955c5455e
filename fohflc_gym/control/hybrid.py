"""The hybrid fuzzy controllers FOHFLC and IOHFLC: parameters, Table 4, packing, their kinds.

The hybrid fuzzy controller of link i (paper Fig. 4, eqs. 5-6, docs/design.md):

    y_i      = F7(sat(Kp * e_i), sat(Kr * D^gamma_i e_i))           FOFLC, 7x7 rules (Table 2)
    tau_F,i  = Ku * y_i + Kd * I^delta_i (dy_i/dt)                  eqs. 4-5 as printed (default)
             = Ku * y_i + Kd * D^(1-delta_i) y_i
       (or   = Ku * y_i + Kd * I^delta_i y_i                        OperatorOptions(pi_form=...))
    tau_C,i  = Ku' * F3(sat(Kp' * e_j), sat(Kr' * D^gamma_j e_j))    C-FOFLC, 3x3 rules (Table 3)
    tau_i    = tau_F,i + tau_C,i                                     eq. 6

with j the other link (cross coupling, the default). FOFLC1 has (Kp1, Kr1, Ku1, Kd1), C-FOFLC1
(feeding link 1) has (Kp2, Kr2, Ku2), C-FOFLC2 (feeding link 2) has (Kp3, Kr3, Ku3), FOFLC2 has
(Kp4, Kr4, Ku4, Kd2). FOHFLC tunes the orders delta_i, gamma_i in (0, 1); IOHFLC fixes them to 1.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass
from typing import Literal

import numpy as np

from fohflc_gym.control.base import (
    OFF,
    ORDER_BOUNDS,
    RELAY_QUANTUM,
    RELAY_RATE_NOISE,
    ControllerKind,
    Layout,
    check_gains,
    design_space,
    refuse_non_real,
    relay_face,
)
from fohflc_gym.control.kernels import (
    H_CROSS,
    H_DSRC,
    H_GAIN,
    H_NSEC,
    H_NSOS,
    HYBRID,
    P_LEN,
    P_LIMIT,
    RULES3,
    RULES7,
    Packed,
)
from fohflc_gym.control.options import IntegralMode, OperatorOptions
from fohflc_gym.fractional import FractionalOperator

HYBRID_GAINS = ("Kp1", "Kr1", "Ku1", "Kd1", "Kp2", "Kr2", "Ku2",
                "Kp3", "Kr3", "Ku3", "Kp4", "Kr4", "Ku4", "Kd2")
ORDERS = ("delta1", "gamma1", "delta2", "gamma2")


@dataclass(frozen=True)
class HybridParams:
    """The 18 parameters of FOHFLC (or the 14 gains of IOHFLC, orders = 1).

    Gains are dimensionless scalings of the normalised fuzzy universes; Ku, Kd carry N m.
    Orders must lie in (0, 1]; 1 is the exact integer operator.
    """

    Kp1: float
    Kr1: float
    Ku1: float
    Kd1: float
    Kp2: float
    Kr2: float
    Ku2: float
    Kp3: float
    Kr3: float
    Ku3: float
    Kp4: float
    Kr4: float
    Ku4: float
    Kd2: float
    delta1: float = 1.0
    gamma1: float = 1.0
    delta2: float = 1.0
    gamma2: float = 1.0

    def __post_init__(self) -> None:
        refuse_non_real(self, HYBRID_GAINS + ORDERS)
        check_gains(self, HYBRID_GAINS)
        for name in ORDERS:
            v = getattr(self, name)
            if not (np.isfinite(v) and 0 < v <= 1):
                raise ValueError(f"order {name} must lie in (0, 1], got {v!r}")

    def to_dict(self) -> dict[str, float]:
        return dataclasses.asdict(self)


# Table 4 of the paper. Its Link2 column lists the second order as gamma_1: a typo for gamma_2.
FOHFLC_TABLE4 = HybridParams(
    Kp1=116.5261, Kr1=0.7034, Ku1=300.0, Kd1=0.9685, Kp2=51.8432, Kr2=0.1275, Ku2=0.3815,
    Kp3=165.0072, Kr3=0.1145, Ku3=0.3300, Kp4=72.1687, Kr4=0.0768, Ku4=0.4875, Kd2=6.1595,
    delta1=0.4240, gamma1=0.0001, delta2=0.8600, gamma2=0.9999,
)
IOHFLC_TABLE4 = HybridParams(
    Kp1=143.9640, Kr1=0.000100, Ku1=160.02250, Kd1=0.006343, Kp2=102.303900, Kr2=0.001919,
    Ku2=0.004482, Kp3=272.7322, Kr3=0.0007660, Ku3=0.0044820, Kp4=274.8904, Kr4=0.0001,
    Ku4=0.005235, Kd2=0.8856,
)


@functools.lru_cache(maxsize=2048)
def _operator(kind: Literal["derivative", "integral"], order: float, wb: float, wh: float,
              n: int, integral: IntegralMode) -> FractionalOperator:
    # Operators are read-only and keep their own cache of Tustin designs per sample period, so
    # sharing one per distinct (kind, order, band, n) skips the Oustaloup and Tustin designs of
    # every repeat: the same controller over 16 scenarios, and orders a tuner clips to a bound.
    return FractionalOperator(kind, order, wb=wb, wh=wh, n=n, integral=integral)


def _operators(params: HybridParams, opts: OperatorOptions) -> list[FractionalOperator | None]:
    """D^gamma1, D^gamma2 and the two operators on the fuzzy outputs (None: identity).

    With ``derivative_source="rate"`` a fractional D^gamma is I^(1-gamma) of the error rate,
    realised as the exact-dc integral (1/s) Oustaloup(s^gamma): on de = s e the same operator as
    Oustaloup(s^gamma) on e.
    """
    band = (float(opts.wb), float(opts.wh), int(opts.n))
    ops: list[FractionalOperator | None] = []
    for gamma in (float(params.gamma1), float(params.gamma2)):
        if opts.derivative_source == "rate" and gamma < 1.0:
            ops.append(_operator("integral", 1.0 - gamma, *band, "exact-dc"))
        else:
            ops.append(_operator("derivative", gamma, *band, "exact-dc"))
    for delta in (params.delta1, params.delta2):
        if opts.pi_form == "integral":
            ops.append(_operator("integral", float(delta), *band, opts.integral))
        elif delta < 1.0:
            # I^delta of dy/dt: the operator s^(1-delta) on y itself.
            ops.append(_operator("derivative", float(1.0 - delta), *band, "exact-dc"))
        else:
            ops.append(None)
    return ops


def pack_hybrid(params: HybridParams, options: OperatorOptions, control_dt: float,
                torque_limit: float, sampled: bool) -> Packed:
    """Hybrid parameters on the ``HYBRID`` kernel (operators discretised for ``control_dt``)."""
    p = np.zeros(P_LEN)
    p[P_LIMIT] = torque_limit
    p[1:15] = [getattr(params, n) for n in HYBRID_GAINS]
    p[H_CROSS] = 1.0 if options.coupling == "cross" else 0.0
    p[H_DSRC] = 1.0 if options.derivative_source == "rate" else 0.0
    secs, soss = [], []
    for j, op in enumerate(_operators(params, options)):
        if (j < 2 and sampled and op is not None and op.is_exact_derivative
                and options.derivative_source == "angle"):
            # the angle for an order of 1 too: the backward difference of e, sampled only
            # (continuous timing has no sensors, its exact derivative is the rate)
            p[H_NSEC + j] = 0
            p[H_GAIN + j] = 1.0
            soss.append(op.sos(control_dt))
            p[H_NSOS + j] = len(soss[-1])
            continue
        # No sections: a derivative slot then reads the measured rate, an output slot passes
        # y through unchanged (a cascade of zero sections is the identity).
        if op is None or op.is_exact_derivative:
            p[H_NSEC + j] = 0
            p[H_GAIN + j] = 1.0
            p[H_NSOS + j] = 0
            continue
        sec, gain = op.continuous_sections()
        p[H_NSEC + j], p[H_GAIN + j] = len(sec), gain
        secs.append(sec)
        if sampled:
            soss.append(op.gl_block(control_dt, options.gl_memory)
                        if options.fo_discretization == "grunwald-letnikov"
                        else op.sos(control_dt))
            p[H_NSOS + j] = len(soss[-1])
    sec = np.ascontiguousarray(np.vstack(secs)) if secs else np.zeros((0, 3))
    sos = np.ascontiguousarray(np.vstack(soss)) if soss else np.zeros((0, 6))
    return Packed(HYBRID, (p, sec, sos, RULES7, RULES3), len(sec), len(sos))


def _integer_orders(params: HybridParams) -> None:
    orders = (params.delta1, params.gamma1, params.delta2, params.gamma2)
    if orders != (1.0, 1.0, 1.0, 1.0):
        raise ValueError(f"IOHFLC orders (delta1, gamma1, delta2, gamma2) must all be 1, "
                         f"got {orders}; use FOHFLC for fractional orders")


# The fair study's search boxes (fohflc_gym.control.base.DesignSpace). Kp scales e into the
# fuzzy input, which saturates at 1: its face is ten times the scale at which one encoder
# count saturates it; Kr scales the (fractional) derivative of e: ten times the scale at which
# one sigma of rate noise does (for an order of 1). Ku (the output scale, N m per unit of the
# fuzzy output) and Kd (the derivative path's gain) have no such limit of their own: their
# upper faces are search limits (arbitrary), wide enough that a tuned value near them shows
# in the face counts. The orders span (0, 1): at 1 the operator is the integer one.
_KP_FACE = relay_face("one encoder count", RELAY_QUANTUM, 1.0, "(fuzzy input)")
_KR_FACE = relay_face("one sigma of rate-sensor noise", RELAY_RATE_NOISE, 1.0, "(fuzzy input)")
_HYBRID_ROW = {"Kp": (1e-4, _KP_FACE[0], True, OFF, _KP_FACE[1]),
               "Kr": (1e-4, _KR_FACE[0], True, OFF, _KR_FACE[1]),
               "Ku": (1e-4, 2e4, True, OFF, None),
               "Kd": (1e-4, 1e5, True, OFF, None)}
_ORDER_ROW = (ORDER_BOUNDS[0], ORDER_BOUNDS[1], False, "order 0: no operator",
              "order 1: the integer-order operator (IOHFLC's)")
HYBRID_SPACE = design_space([_HYBRID_ROW[n[:2]] for n in HYBRID_GAINS])
FOHFLC_SPACE = design_space([*(_HYBRID_ROW[n[:2]] for n in HYBRID_GAINS),
                             *(_ORDER_ROW for _ in ORDERS)])

FOHFLC_KIND = ControllerKind(
    name="fohflc", label="FOHFLC", params_class=HybridParams,
    layout=Layout.of("fohflc", HYBRID_GAINS + ORDERS, HybridParams, linear=ORDERS),
    kernel=HYBRID, packer=pack_hybrid, default_params=FOHFLC_TABLE4,
    paper_params=FOHFLC_TABLE4, takes_options=True, design_space=FOHFLC_SPACE, color="tab:blue",
    summary="Fractional-order hybrid fuzzy logic controller (18 parameters, orders tuned).")

IOHFLC_KIND = ControllerKind(
    name="iohflc", label="IOHFLC", params_class=HybridParams,
    layout=Layout.of("iohflc", HYBRID_GAINS, HybridParams),
    kernel=HYBRID, packer=pack_hybrid, default_params=IOHFLC_TABLE4,
    paper_params=IOHFLC_TABLE4, takes_options=True, check_params=_integer_orders,
    design_space=HYBRID_SPACE, color="tab:orange",
    summary="Integer-order hybrid fuzzy logic controller (14 gains, all orders 1).")

#: The paper's two controllers, the kinds it gives gains for (Table 4): the subjects of the
#: studies that read the paper (assumptions, fidelity) and of ``fohflc reproduce``'s Table 4.
HYBRID_KINDS = (FOHFLC_KIND.name, IOHFLC_KIND.name)
