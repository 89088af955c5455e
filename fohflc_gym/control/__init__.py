"""Controller kinds: one module per kind, one registry everything reads.

``KINDS`` maps a name to its `fohflc_gym.control.base.ControllerKind` (in registration
order: ``fohflc``, ``iohflc``, ``pid``, ``ctc``, ``pd-gravity``). The evaluator
(``evaluate_batch(kind, X)``), the tuning objective, ``GainTuning-v0``, the policies of
`agents` (``agents.POLICIES``), the residual RL agents and the command line all look kinds up
here, so a new kind is one module that builds a ``ControllerKind`` plus ``register(kind)``.
A kind is looked up once, at the edge (`get_kind`, which also takes the kind itself), and
passed on as the `ControllerKind`: it packs its own parameters (`ControllerKind.pack`).

Modules: `.kernels` (the compiled control laws and their packed form), `.options`
(`OperatorOptions`), `.base` (`ControllerKind`, `Layout`),
`.hybrid` (FOHFLC, IOHFLC), `.pid` (PID), `.model_based` (computed torque,
PD with gravity compensation, and the designer's model they are built on).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from typing import Any

from fohflc_gym.control.base import ControllerKind, Layout
from fohflc_gym.control.hybrid import FOHFLC_KIND, IOHFLC_KIND
from fohflc_gym.control.model_based import CTC_KIND, PDG_KIND
from fohflc_gym.control.pid import PID_KIND

#: name -> kind, in registration order.
KINDS: dict[str, ControllerKind] = {}


def register(kind: ControllerKind, replace: bool = False) -> ControllerKind:
    """Add ``kind`` to `KINDS` (ValueError if its name is taken, unless ``replace``)."""
    if not isinstance(kind, ControllerKind):
        raise ValueError(f"register takes a ControllerKind, got {type(kind).__name__}")
    if kind.name in KINDS and KINDS[kind.name] is not kind and not replace:
        raise ValueError(f"controller kind {kind.name!r} is already registered")
    KINDS[kind.name] = kind
    return kind


def unregister(name: str) -> None:
    """Remove a kind (tests that register one of their own)."""
    KINDS.pop(name, None)


def get_kind(name: str | ControllerKind) -> ControllerKind:
    """The kind called ``name``; ValueError naming the allowed kinds.

    A `ControllerKind` is returned as it is: public functions take a kind's name or the kind,
    resolve it here once, at the edge, and pass the kind on.
    """
    if isinstance(name, ControllerKind):
        return name
    try:
        return KINDS[name]
    except (KeyError, TypeError):
        raise ValueError(f"controller kind must be one of {list(KINDS)}, got {name!r}") from None


class RegistryView(Mapping):
    """A read-only, live mapping ``name -> value(kind)`` over `KINDS`."""

    def __init__(self, value: Callable[[ControllerKind], Any]) -> None:
        self._value = value

    def __getitem__(self, name: str) -> Any:
        try:
            kind = KINDS[name]
        except TypeError:
            raise KeyError(name) from None
        return self._value(kind)

    def __iter__(self) -> Iterator[str]:
        return iter(list(KINDS))

    def __len__(self) -> int:
        return len(KINDS)

    def __repr__(self) -> str:
        return repr(dict(self))


for _kind in (FOHFLC_KIND, IOHFLC_KIND, PID_KIND, CTC_KIND, PDG_KIND):
    register(_kind)
del _kind

__all__ = ["KINDS", "ControllerKind", "Layout", "RegistryView", "get_kind",
           "register", "unregister"]
