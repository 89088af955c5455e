"""Controller parameter sets, their flat vectors and bounds: the names as they were.

Each controller kind now has its own module (`fohflc_gym.control`): the hybrid controllers'
`HybridParams` and Table 4 in `fohflc_gym.control.hybrid`, `PIDParams` in
`fohflc_gym.control.pid`, `Layout` and the bounds in `fohflc_gym.control.base`,
`OperatorOptions` in `fohflc_gym.control.options`. This module keeps every name
importable from here; `LAYOUTS` and `get_layout` read the kind registry, so they
know every registered kind.
"""

from __future__ import annotations

from fohflc_gym.control import RegistryView, get_kind
from fohflc_gym.control.base import GAIN_BOUNDS, ORDER_BOUNDS, Layout
from fohflc_gym.control.hybrid import (
    FOHFLC_TABLE4,
    HYBRID_GAINS,
    IOHFLC_TABLE4,
    ORDERS,
    HybridParams,
)
from fohflc_gym.control.options import COUPLINGS, DEFAULT_OPTIONS, PI_FORMS, OperatorOptions
from fohflc_gym.control.pid import PID_GAINS, PIDParams

#: kind name -> `Layout`, live over the registry (``fohflc``, ``iohflc``, ``pid``, ...).
LAYOUTS = RegistryView(lambda kind: kind.layout)


def get_layout(kind: str) -> Layout:
    """The vector layout of a registered kind; ValueError naming the allowed kinds."""
    return get_kind(kind).layout


__all__ = ["COUPLINGS", "DEFAULT_OPTIONS", "FOHFLC_TABLE4", "GAIN_BOUNDS", "HYBRID_GAINS",
           "IOHFLC_TABLE4", "LAYOUTS", "ORDERS", "ORDER_BOUNDS", "PID_GAINS", "PI_FORMS",
           "HybridParams", "Layout", "OperatorOptions", "PIDParams", "get_layout"]
