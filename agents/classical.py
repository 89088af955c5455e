"""FOHFLC, IOHFLC and PID as policies: the compiled sampled control laws behind SB3's predict."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from agents.base import ClassicalPolicy
from fohflc_gym import validation as check
from fohflc_gym.controllers import pack, sampled_torque_rows
from fohflc_gym.params import (
    DEFAULT_OPTIONS,
    FOHFLC_TABLE4,
    IOHFLC_TABLE4,
    HybridParams,
    Layout,
    OperatorOptions,
    PIDParams,
    get_layout,
)
from fohflc_gym.validation import DEFAULT_TORQUE_LIMIT


class SampledController(ClassicalPolicy):
    """A classical controller run at a fixed sample period inside ``TwoLinkArm-v0``.

    The operators are discretised for ``control_dt`` (Tustin sections), so the policy must be
    stepped by an env with the same ``control_dt``; consecutive observations that are not
    ``control_dt`` apart raise ``ValueError``. A row whose observation time is 0 starts a new
    episode and has its operator states reset (this covers Gymnasium's autoreset).

    :param params: the controller's parameters (:class:`HybridParams` for FOHFLC and IOHFLC,
        :class:`PIDParams` for PID)
    :param options: fractional-operator realisation and coupling (hybrid controllers), an
        :class:`OperatorOptions`
    :param control_dt: sample period [s], a finite number > 0; use the env's ``control_dt``
    :param torque_limit: output clip [N m], default ``DEFAULT_TORQUE_LIMIT`` (20 N m, the env's
        action bound, so the policy scores the same in the env and in ``evaluate``);
        ``np.inf`` for an unlimited actuator (the paper's world)
    """

    kind: ClassVar[str]
    params_class: ClassVar[type] = HybridParams

    def __init__(self, params, options: OperatorOptions = DEFAULT_OPTIONS,
                 control_dt: float = 1e-4, torque_limit: float = DEFAULT_TORQUE_LIMIT) -> None:
        if not isinstance(params, self.params_class):
            raise ValueError(f"params must be {self.params_class.__name__}, got "
                             f"{type(params).__name__}")
        if not isinstance(options, OperatorOptions):
            raise ValueError(f"options must be an OperatorOptions, got {type(options).__name__}")
        self.params = params
        self.options = options
        self.control_dt = check.real("control_dt", control_dt, low=0.0, unit="s")
        self.torque_limit = check.torque_limit(torque_limit)
        self._packed = pack(params, options, self.control_dt, self.torque_limit)
        self.reset()

    # -- vectors, bounds, presets (what tuners see) --------------------------------------------

    @classmethod
    def layout(cls) -> Layout:
        return get_layout(cls.kind)

    @classmethod
    def from_vector(cls, x, **kwargs) -> SampledController:
        """Build from a flat vector of finite real numbers in the order of ``layout().names``."""
        return cls(cls.layout().to_params(check.array("x", x)), **kwargs)

    def to_vector(self) -> np.ndarray:
        return self.layout().to_vector(self.params)

    @classmethod
    def bounds(cls) -> np.ndarray:
        """(d, 2) search bounds of the vector entries."""
        return cls.layout().bounds.copy()

    # -- state ----------------------------------------------------------------------------------

    def reset(self) -> None:
        self._z: np.ndarray | None = None
        self._t_prev: np.ndarray | None = None

    def _reset_rows(self, rows: np.ndarray) -> None:
        if self._z is not None and rows.shape[0] == self._z.shape[0]:
            self._z[rows] = 0.0
        else:
            self.reset()

    def _act(self, obs: np.ndarray) -> np.ndarray:
        n = obs.shape[0]
        t = obs[:, 14]
        if self._z is None or self._z.shape[0] != n:
            self._z = np.zeros((n, max(self._packed.n_sos, 1), 2))
            self._t_prev = None
        fresh = t == 0.0
        if fresh.any():
            self._z[fresh] = 0.0
        if self._t_prev is not None:
            cont = ~fresh
            gap = t[cont] - self._t_prev[cont]
            if np.any(np.abs(gap - self.control_dt) > 1e-9 + 1e-6 * self.control_dt):
                raise ValueError(
                    f"{type(self).__name__} is discretised for control_dt = {self.control_dt} s "
                    f"but consecutive observations are {gap.max():.6g} s apart; build it with "
                    f"control_dt equal to the env's")
        self._t_prev = t.copy()
        out = np.empty((n, 2))
        sampled_torque_rows(self._packed.kind, obs, self._packed.ctrl, self._z, out)
        return out

    def __repr__(self) -> str:
        return (f"{type(self).__name__}({self.params!r}, control_dt={self.control_dt}, "
                f"torque_limit={self.torque_limit}, options={self.options!r})")


class FOHFLC(SampledController):
    """Fractional-order hybrid fuzzy logic controller (18 parameters, orders tuned)."""

    kind = "fohflc"

    @classmethod
    def paper(cls, **kwargs) -> FOHFLC:
        """Table 4's FOHFLC gains and orders."""
        return cls(FOHFLC_TABLE4, **kwargs)


class IOHFLC(SampledController):
    """Integer-order hybrid fuzzy logic controller (14 gains, all orders 1)."""

    kind = "iohflc"

    def __init__(self, params: HybridParams, **kwargs) -> None:
        if not isinstance(params, HybridParams):
            raise ValueError(f"params must be HybridParams, got {type(params).__name__}")
        orders = (params.delta1, params.gamma1, params.delta2, params.gamma2)
        if orders != (1.0, 1.0, 1.0, 1.0):
            raise ValueError(f"IOHFLC orders (delta1, gamma1, delta2, gamma2) must all be 1, "
                             f"got {orders}; use FOHFLC for fractional orders")
        super().__init__(params, **kwargs)

    @classmethod
    def paper(cls, **kwargs) -> IOHFLC:
        """Table 4's IOHFLC gains."""
        return cls(IOHFLC_TABLE4, **kwargs)


# Hand-set on the nominal scenario (continuous timing: IAE 9.35e-3, 1.09e-2, peak 3.7 N m);
# the paper gives no PID gains, see PID.paper.
PID_DEFAULT = PIDParams(Kp1=300.0, Ki1=300.0, Kd1=6.0, Kp2=150.0, Ki2=150.0, Kd2=3.0)


class PID(SampledController):
    """Independent PID per link (6 gains)."""

    kind = "pid"
    params_class = PIDParams

    def __init__(self, params: PIDParams = PID_DEFAULT, **kwargs) -> None:
        super().__init__(params, **kwargs)

    @classmethod
    def paper(cls, **kwargs) -> PID:
        raise ValueError("the paper gives no PID gains, only their IAE (8.599e-3, 2.472e-2); "
                         "use PID() for the hand-set default or tune them with "
                         "`fohflc tune --controller pid`")
