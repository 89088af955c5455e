"""Classical controllers as policies: the compiled sampled control laws behind SB3's predict.

`SampledController` is generic: it asks its controller kind (`fohflc_gym.control`)
for everything kind-specific. `policy_class` makes the policy class of a kind, so a
registered kind has a policy with no other code; ``FOHFLC``, ``IOHFLC`` and ``PID`` are those of
the three built-in kinds.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from agents.base import ClassicalPolicy, check_period
from fohflc_gym import validation as check
from fohflc_gym.control import ControllerKind, get_kind
from fohflc_gym.control.base import Layout
from fohflc_gym.control.kernels import sampled_torque_rows
from fohflc_gym.control.options import DEFAULT_OPTIONS, OperatorOptions
from fohflc_gym.control.pid import PID_DEFAULT
from fohflc_gym.engine import OBS_T
from fohflc_gym.validation import DEFAULT_TORQUE_LIMIT


class SampledController(ClassicalPolicy):
    """A classical controller run at a fixed sample period inside ``TwoLinkArm-v0``.

    The operators are discretised for ``control_dt`` (Tustin sections), so the policy must be
    stepped by an env with the same ``control_dt``; consecutive observations that are not
    ``control_dt`` apart raise ``ValueError``. A row whose observation time is 0 starts a new
    episode and has its operator states reset (this covers Gymnasium's autoreset).

    Parameters
    ----------
    params : object, optional
        The controller's parameters, an instance of its kind's ``params_class``
        (``HybridParams`` for FOHFLC and IOHFLC, ``PIDParams`` for PID); default: the kind's
        ``default_params`` (Table 4 for the hybrid controllers, the hand-set PID gains).
    options : OperatorOptions, default DEFAULT_OPTIONS
        Fractional-operator realisation and coupling (kinds that take them).
    control_dt : float, default 1e-4
        Sample period [s], a finite number > 0; use the env's ``control_dt``.
    torque_limit : float, default DEFAULT_TORQUE_LIMIT
        Output clip [N m] (``DEFAULT_TORQUE_LIMIT`` is 20 N m, the env's action bound, so the
        policy scores the same in the env and in ``evaluate``); ``np.inf`` for an unlimited
        actuator (the paper's world).

    Raises
    ------
    ValueError
        If ``params`` is not a valid parameter set of the kind, ``options`` is not an
        `OperatorOptions`, or ``control_dt`` or ``torque_limit`` is out of range.
    """

    kind: ClassVar[str]
    params_class: ClassVar[type]
    #: the kind itself, set by `policy_class` (resolved once, when the class is made)
    _controller_kind: ClassVar[ControllerKind]

    def __init__(self, params=None, options: OperatorOptions = DEFAULT_OPTIONS,
                 control_dt: float = 1e-4, torque_limit: float = DEFAULT_TORQUE_LIMIT) -> None:
        spec = self.controller_kind()
        if params is None:
            params = spec.default_params
        spec.check(params)
        if not isinstance(options, OperatorOptions):
            raise ValueError(f"options must be an OperatorOptions, got {type(options).__name__}")
        self.params = params
        self.options = options
        self.control_dt = check.real("control_dt", control_dt, low=0.0, unit="s")
        self.torque_limit = check.torque_limit(torque_limit)
        self._packed = spec.pack(params, options, self.control_dt, self.torque_limit)
        self.reset()

    # -- the kind -------------------------------------------------------------------------------

    @classmethod
    def controller_kind(cls) -> ControllerKind:
        """Return the registered kind of this policy (the one `policy_class` made it for).

        Returns
        -------
        ControllerKind
            The kind.
        """
        return cls._controller_kind

    @classmethod
    def paper(cls, **kwargs) -> SampledController:
        """Build the policy with the paper's parameters (Table 4).

        Parameters
        ----------
        **kwargs
            Passed on to the constructor (``options``, ``control_dt``, ``torque_limit``).

        Returns
        -------
        SampledController
            The policy.

        Raises
        ------
        ValueError
            For a kind the paper gives no parameters of.
        """
        return cls(cls.controller_kind().paper(), **kwargs)

    # -- vectors, bounds, presets (what tuners see) --------------------------------------------

    @classmethod
    def layout(cls) -> Layout:
        """Return how the kind's parameters map to a flat vector (what tuners see).

        Returns
        -------
        Layout
            The kind's layout.
        """
        return cls.controller_kind().layout

    @classmethod
    def from_vector(cls, x, **kwargs) -> SampledController:
        """Build from a flat vector of finite real numbers in the order of ``layout().names``.

        Parameters
        ----------
        x : array_like, shape (d,)
            The parameter vector.
        **kwargs
            Passed on to the constructor (``options``, ``control_dt``, ``torque_limit``).

        Returns
        -------
        SampledController
            The policy.

        Raises
        ------
        ValueError
            If ``x`` is not an array of finite real numbers of the layout's shape.
        """
        return cls(cls.layout().to_params(check.array("x", x)), **kwargs)

    def to_vector(self) -> np.ndarray:
        """Return the parameters as a flat vector in the order of ``layout().names``.

        Returns
        -------
        ndarray, shape (d,)
            The parameter vector.
        """
        return self.layout().to_vector(self.params)

    @classmethod
    def bounds(cls) -> np.ndarray:
        """Return the search bounds of the vector entries.

        Returns
        -------
        ndarray, shape (d, 2)
            Lower and upper bound of each entry (a copy).
        """
        return cls.layout().bounds.copy()

    # -- state ----------------------------------------------------------------------------------

    def reset(self) -> None:
        """Forget the operator states of every row and the last observation time."""
        self._z: np.ndarray | None = None
        self._t_prev: np.ndarray | None = None

    def _reset_rows(self, rows: np.ndarray) -> None:
        if self._z is not None and rows.shape[0] == self._z.shape[0]:
            self._z[rows] = 0.0
        else:
            self.reset()

    def _act(self, obs: np.ndarray) -> np.ndarray:
        n = obs.shape[0]
        t = obs[:, OBS_T]
        if self._z is None or self._z.shape[0] != n:
            self._z = np.zeros((n, max(self._packed.n_sos, 1), 2))
            self._t_prev = None
        fresh = t == 0.0
        if fresh.any():
            self._z[fresh] = 0.0
        check_period(t, self._t_prev, fresh, self.control_dt, type(self).__name__,
                     "build it with control_dt equal to the env's")
        self._t_prev = t.copy()
        out = np.empty((n, 2))
        sampled_torque_rows(self._packed.kind, obs, self._packed.ctrl, self._z, out)
        return out

    def __repr__(self) -> str:
        """Return the parameters, period, torque limit and options."""
        return (f"{type(self).__name__}({self.params!r}, control_dt={self.control_dt}, "
                f"torque_limit={self.torque_limit}, options={self.options!r})")


_CLASSES: dict[ControllerKind, type[SampledController]] = {}


def policy_class(kind: ControllerKind | str) -> type[SampledController]:
    """Return the policy class of a registered kind (made once, then cached).

    Parameters
    ----------
    kind : ControllerKind or str
        The kind or its registered name.

    Returns
    -------
    type of SampledController
        A `SampledController` subclass named after the kind's label, with the kind's summary
        as its docstring.

    Raises
    ------
    ValueError
        If ``kind`` is not a registered kind.
    """
    spec = get_kind(kind)
    cls = _CLASSES.get(spec)
    if cls is None:
        cls = type(spec.label, (SampledController,),
                   {"kind": spec.name, "params_class": spec.params_class,
                    "_controller_kind": spec,
                    "__doc__": spec.summary, "__module__": __name__, "__qualname__": spec.label})
        _CLASSES[spec] = cls
    return cls


FOHFLC = policy_class("fohflc")
IOHFLC = policy_class("iohflc")
PID = policy_class("pid")

__all__ = ["FOHFLC", "IOHFLC", "PID", "PID_DEFAULT", "SampledController", "policy_class"]
