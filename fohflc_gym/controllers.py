"""Compiled control laws (hybrid fuzzy FOHFLC/IOHFLC and PID) in both timings of docs/design.md.

A controller reaches the kernels as a *packed* tuple ``ctrl = (p, sec, sos, rules7, rules3)``:

- ``p``: float64 (P_LEN,) — torque limit, gains and operator bookkeeping (layout in
  :mod:`fohflc_gym.control.kernels`);
- ``sec``: float64 (M, 3) — first-order sections ``(b1, b0, p)`` of the operators in
  ``continuous`` timing (:func:`fohflc_gym.fractional.cascade_output_and_deriv`);
- ``sos``: float64 (M, 6) — second-order sections of the operators in ``sampled`` timing
  (:func:`fohflc_gym.fractional.sos_step`);
- ``rules7``, ``rules3``: int64 rule bases of the FOFLC (Table 2) and the C-FOFLC (Table 3).

Operators are stacked in the order D^gamma1 e1, D^gamma2 e2, then the operators on the fuzzy
outputs y1, y2 (D^(1-delta) in the default ``pi_form="literal"``, I^delta in ``"integral"``). An
exact derivative (gamma = 1) has no sections: both timings use the measured error rate
``de = dtheta_ref - dtheta`` instead, the derivative a tachometer gives; an output operator with
no sections is the identity (``pi_form="literal"`` with delta = 1). Every controller kind
uses the same tuple type, so one compiled variant of the simulator serves all of them.

The kernels live in :mod:`fohflc_gym.control.kernels`, each kind's packing in its own module
(:mod:`fohflc_gym.control.hybrid`, :mod:`fohflc_gym.control.pid`); this module is their public
face: :func:`pack` and :data:`KIND_CODES` read the kind registry (:mod:`fohflc_gym.control`).
"""

from __future__ import annotations

import numpy as np

from fohflc_gym.control import RegistryView, kind_of
from fohflc_gym.control.kernels import (  # noqa: F401  (the public names of this module)
    H_CROSS,
    H_GAIN,
    H_NSEC,
    H_NSOS,
    HYBRID,
    NONE,
    P_LEN,
    P_LIMIT,
    PID,
    TIMINGS,
    Packed,
    continuous_torque,
    hybrid_continuous,
    hybrid_sampled,
    no_controller,
    pid_continuous,
    pid_sampled,
    sampled_torque,
    sampled_torque_rows,
    stack,
)
from fohflc_gym.control.options import DEFAULT_OPTIONS, OperatorOptions

#: kind name -> kernel code (HYBRID or PID), live over the registry.
KIND_CODES = RegistryView(lambda kind: kind.kernel)


def pack(params, options: OperatorOptions = DEFAULT_OPTIONS, control_dt: float = 1e-4,
         torque_limit: float = np.inf, sampled: bool = True) -> Packed:
    """Pack one parameter set for the kernels (``control_dt`` sets the Tustin discretisation).

    :param params: the parameters of a registered kind (hybrid for FOHFLC/IOHFLC, PID, ...)
    :param options: operator realisation and coupling
    :param control_dt: sample period of the ``sampled`` realisation [s]
    :param torque_limit: the controller's output is clipped to +-torque_limit [N m]
    :param sampled: also build the sampled sections; the Tustin design costs ~1 ms per
        operator, which a tuner evaluating in ``continuous`` timing need not pay
    """
    return kind_of(params).pack(params, options, control_dt, torque_limit, sampled)


__all__ = ["HYBRID", "KIND_CODES", "NONE", "PID", "TIMINGS", "Packed", "continuous_torque",
           "no_controller", "pack", "sampled_torque", "sampled_torque_rows", "stack"]
