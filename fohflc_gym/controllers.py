"""The public face of the compiled control laws (hybrid fuzzy FOHFLC/IOHFLC and PID).

The kernels and the packed tuple they read are described in `fohflc_gym.control.kernels`;
each kind's packing lives in its own module (`fohflc_gym.control.hybrid`,
`fohflc_gym.control.pid`). This module keeps the names callers import — `pack` and
`KIND_CODES`, which read the kind registry (`fohflc_gym.control`), and the kernels.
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

    Parameters
    ----------
    params
        the parameters of a registered kind (hybrid for FOHFLC/IOHFLC, PID, ...)
    options
        operator realisation and coupling
    control_dt
        sample period of the ``sampled`` realisation [s]
    torque_limit
        the controller's output is clipped to +-torque_limit [N m]
    sampled
        also build the sampled sections; the Tustin design costs ~1 ms per
        operator, which a tuner evaluating in ``continuous`` timing need not pay
    """
    return kind_of(params).pack(params, options, control_dt, torque_limit, sampled)


__all__ = ["HYBRID", "KIND_CODES", "NONE", "PID", "TIMINGS", "Packed", "continuous_torque",
           "no_controller", "pack", "sampled_torque", "sampled_torque_rows", "stack"]
