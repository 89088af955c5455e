"""A new control law as a user adds it: sliding-mode control with a boundary layer (``smc``).

The law itself is compiled code in the package, the ``SMC`` kernel of
`fohflc_gym.control.kernels` (``smc_continuous``/``smc_sampled``, their branches in
``continuous_torque``/``sampled_torque``) with its C beside it (``_smc`` in
`fohflc_gym.export.codegen`, in ``C_GENERATORS``). This file is the rest, what a control
researcher writes: the parameters, how they are packed into the kernel's ``p`` array, the
search boxes and the `ControllerKind`. Per link ``i`` (Slotine & Li, *Applied Nonlinear
Control*, 1991, sections 7.1-7.2 and 9.1; model-free, no gravity compensation)::

    s_i   = de_i + lambda_i e_i
    tau_i = Kd_i s_i + K_i sat(s_i / phi_i),   sat(v) = min(max(v, -1), 1)

with ``e = theta_ref - theta`` and ``de = dtheta_ref - dtheta`` (the measured rate), then the
torque limit. Register it for one command with ``--kind-module examples/kinds_sliding.py``::

    fohflc tune --kind-module examples/kinds_sliding.py --controller smc ...
    fohflc export --kind-module examples/kinds_sliding.py --controller smc ...

or in your process with ``fohflc_gym.control.load_module("examples/kinds_sliding.py")``.
docs/new-law.md walks the whole route (kernel, C, kind, tune, study, export, ``CPolicy``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from fohflc_gym.control.base import (
    OFF,
    RELAY_RATE_NOISE,
    RELAY_TORQUE,
    ControllerKind,
    Layout,
    check_gains,
    design_space,
)
from fohflc_gym.control.kernels import P_LEN, P_LIMIT, RULES3, RULES7, SMC, Packed
from fohflc_gym.control.model_based import W_NYQUIST, W_OFF
from fohflc_gym.control.options import OperatorOptions
from fohflc_gym.control.pid import KD_FACE

#: The parameters in the order of the kernel's ``p[1:9]`` (and of the exported C's constants).
SMC_NAMES = ("lambda1", "Kd1", "K1", "phi1", "lambda2", "Kd2", "K2", "phi2")


@dataclass(frozen=True)
class SMCParams:
    """Sliding mode with a boundary layer, per link.

    Parameters
    ----------
    lambda1, lambda2 : float
        Slope of the sliding surface ``s = de + lambda e`` [1/s] (its pole), >= 0.
    Kd1, Kd2 : float
        Gain on ``s`` [N m s/rad] (a PD with ``Kp = Kd lambda``), >= 0.
    K1, K2 : float
        Switching gain [N m], >= 0: the torque of the switching term outside the layer.
    phi1, phi2 : float
        Boundary-layer thickness [rad/s], > 0: ``sat(s / phi)`` is linear for ``|s| < phi``.
    """

    lambda1: float
    Kd1: float
    K1: float
    phi1: float
    lambda2: float
    Kd2: float
    K2: float
    phi2: float

    def __post_init__(self) -> None:
        check_gains(self, SMC_NAMES)
        for name in ("phi1", "phi2"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} (the boundary layer) must be > 0 rad/s, got "
                                 f"{getattr(self, name)!r}")

    def to_dict(self) -> dict[str, float]:
        """The parameters by name (the gains file's ``params``).

        Returns
        -------
        dict
            name -> value.
        """
        return dataclasses.asdict(self)


# Hand-set, not tuned: PID's hand-set P and D (Kp = Kd lambda = 300 and 150 N m/rad,
# fohflc_gym.control.pid.PID_DEFAULT) plus a switching term of 1 and 0.5 N m in place of the
# integral action, saturating at 0.5 rad/s of s.
SMC_DEFAULT = SMCParams(lambda1=50.0, Kd1=6.0, K1=1.0, phi1=0.5,
                        lambda2=50.0, Kd2=3.0, K2=0.5, phi2=0.5)


def pack_smc(params: SMCParams, options: OperatorOptions, control_dt: float,
             torque_limit: float, sampled: bool) -> Packed:
    """Pack ``params`` for the ``SMC`` kernel: ``p[0]`` the limit, ``p[1:9]`` `SMC_NAMES`.

    Parameters
    ----------
    params : SMCParams
        The parameters.
    options : OperatorOptions
        Not used (the law has no fractional operators).
    control_dt : float
        Not used (the law has no discretised states) [s].
    torque_limit : float
        The output clip [N m].
    sampled : bool
        Not used.

    Returns
    -------
    Packed
        The ``SMC`` controller: no continuous states, no sections (the tuple type of every
        kernel, so no new compiled variant).
    """
    p = np.zeros(P_LEN)
    p[P_LIMIT] = torque_limit
    p[1:9] = [getattr(params, n) for n in SMC_NAMES]
    return Packed(SMC, (p, np.zeros((1, 3)), np.zeros((1, 6)), RULES7, RULES3), 0, 0)


# The paper-style box (log-scaled, what `fohflc tune` searches by default).
_BOX = {"lambda": (1e-1, 1e3), "Kd": (1e-4, 300.0), "K": (1e-4, RELAY_TORQUE),
        "phi": (1e-3, 1e2)}
SMC_LAYOUT = Layout("smc", SMC_NAMES, np.array([_BOX[n[:-1]] for n in SMC_NAMES]),
                    np.ones(len(SMC_NAMES), dtype=bool), SMCParams)

# The fair study's box: every face physical but phi's upper one. lambda is a pole of the error
# on the surface, so its faces are CTC's bandwidths (off below 3e-3 rad/s, the Nyquist limit of
# the 1e-4 s step above); Kd is PID's rate gain (10x the relay of one sigma of rate noise);
# K above the drive's 20 N m only chatters harder; a layer thinner than a tenth of one sigma
# of rate noise makes sat(s / phi) a relay of the sensor.
_ROW = {
    "lambda": (W_OFF, W_NYQUIST, True, f"term off (surface pole below {W_OFF:g} rad/s)",
               "Nyquist: a surface pole at pi / 1e-4 s"),
    "Kd": (1e-4, KD_FACE[0], True, OFF, KD_FACE[1]),
    "K": (1e-4, RELAY_TORQUE, True, OFF,
          f"the torque limit: the switching term alone drives {RELAY_TORQUE:g} N m"),
    "phi": (RELAY_RATE_NOISE / 10, 1e3, True,
            "relay: a layer a tenth of one sigma of rate-sensor noise", None),
}
SMC_SPACE = design_space([_ROW[n[:-1]] for n in SMC_NAMES])

SMC_KIND = ControllerKind(
    name="smc", label="SMC", params_class=SMCParams, layout=SMC_LAYOUT, kernel=SMC,
    packer=pack_smc, default_params=SMC_DEFAULT, design_space=SMC_SPACE,
    display="SMC", color="tab:pink", baseline=False,
    summary="Sliding-mode control with a boundary layer per link (8 parameters).",
    no_paper="the paper has no sliding-mode controller; use the hand-set default or tune it "
             "with `fohflc tune --kind-module examples/kinds_sliding.py --controller smc`")
