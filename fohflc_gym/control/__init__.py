"""Controller kinds: one module per kind, one registry everything reads.

``KINDS`` maps a name to its `fohflc_gym.control.base.ControllerKind` (in registration
order: ``fohflc``, ``iohflc``, ``pid``, ``ctc``, ``pd-gravity``). The evaluator
(``evaluate_batch(kind, X)``), the tuning objective, ``GainTuning-v0``, the policies of
`agents` (``agents.POLICIES``), the residual RL agents and the command line all look kinds up
here, so a new kind is one module that builds a ``ControllerKind`` plus ``register(kind)``
(or, from outside the package, `load_module`: the command line's ``--kind-module``).
A kind is looked up once, at the edge (`get_kind`, which also takes the kind itself), and
passed on as the `ControllerKind`: it packs its own parameters (`ControllerKind.pack`).

Modules: `.kernels` (the compiled control laws and their packed form), `.options`
(`OperatorOptions`), `.base` (`ControllerKind`, `Layout`),
`.hybrid` (FOHFLC, IOHFLC), `.pid` (PID), `.model_based` (computed torque,
PD with gravity compensation, and the designer's model they are built on).
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import sys
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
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


#: spec -> the kinds `load_module` registered from it (loading a spec again is a no-op)
_loaded: dict[str, list[ControllerKind]] = {}


def _import_target(target: str):
    """Import ``target``: a ``.py`` file (by path) or a dotted module name."""
    if target.endswith(".py") or "/" in target or "\\" in target:
        path = Path(target).expanduser()
        if not path.is_file():
            raise ValueError(f"kind module file {target!r} does not exist")
        digest = hashlib.sha256(path.read_bytes()).hexdigest()
        name = f"_kind_module_{path.stem}_{digest[:12]}"
        if name in sys.modules:
            return sys.modules[name]
        spec = importlib.util.spec_from_file_location(name, path)
        if spec is None or spec.loader is None:
            raise ValueError(f"kind module file {target!r} cannot be imported")
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        try:
            spec.loader.exec_module(module)
        except Exception as exc:
            del sys.modules[name]
            raise ValueError(f"kind module file {target!r} failed to import: "
                             f"{type(exc).__name__}: {exc}") from exc
        return module
    try:
        return importlib.import_module(target)
    except Exception as exc:
        raise ValueError(f"kind module {target!r} failed to import: {type(exc).__name__}: "
                         f"{exc}") from exc


def load_module(spec: str) -> list[str]:
    """Register the controller kinds of a module or a ``.py`` file for this process.

    ``"my_pkg.my_kind"`` or ``"path/to/my_kind.py"`` registers every `ControllerKind` the
    module defines at module level (kinds it imports that were registered before, the shipped
    ones say, are left as they are) and keeps what it registered itself when imported;
    ``"...:NAME"`` registers the kind bound to ``NAME`` only. Loading the same spec twice is a
    no-op. The command line's ``--kind-module`` calls it before its parser is built, so the
    commands' choices list the kinds.

    Parameters
    ----------
    spec : str
        ``MODULE``, ``FILE.py``, ``MODULE:NAME`` or ``FILE.py:NAME``.

    Returns
    -------
    list of str
        The names of the kinds registered, in the module's order.

    Raises
    ------
    ValueError
        The module or file does not import, ``NAME`` is missing or not a `ControllerKind`, a
        kind's name is another registered kind's, or the module defines no kind.
    """
    if not isinstance(spec, str) or not spec.strip():
        raise ValueError(f"kind module must be MODULE[:NAME] or FILE.py[:NAME], got {spec!r}")
    spec = spec.strip()
    if spec in _loaded:  # the module is not run again; its kinds back if one was unregistered
        kinds = _loaded[spec]
    else:
        kinds = _kinds_of(spec)
    fresh = [k for k in kinds if KINDS.get(k.name) is not k]
    for k in fresh:  # every name checked before any is registered: a failure changes nothing
        if k.name in KINDS:
            raise ValueError(f"kind module {spec!r}: controller kind {k.name!r} is already "
                             f"registered (another kind of that name)")
    for k in fresh:
        register(k)
    _loaded[spec] = kinds
    return [k.name for k in kinds]


def _kinds_of(spec: str) -> list[ControllerKind]:
    """The kinds the module of ``spec`` defines or registered when imported (`load_module`)."""
    target, _, attr = spec.rpartition(":") if ":" in spec.split("/")[-1] else (spec, "", "")
    if not target or (":" in spec.split("/")[-1] and not attr):
        raise ValueError(f"kind module must be MODULE[:NAME] or FILE.py[:NAME], got {spec!r}")
    before = dict(KINDS)
    module = _import_target(target)
    if attr:
        kind = getattr(module, attr, None)
        if not isinstance(kind, ControllerKind):
            raise ValueError(f"kind module {target!r}: {attr!r} is "
                             + ("missing" if kind is None else
                                f"a {type(kind).__name__}, not a ControllerKind"))
        kinds = [kind]
    else:  # in the order the module defines them, not the kinds it imported
        kinds = [k for k in vars(module).values() if isinstance(k, ControllerKind)
                 and before.get(k.name) is not k]
        # and those it registered itself when imported
        kinds += [k for n, k in KINDS.items() if before.get(n) is not k and k not in kinds]
    if not kinds:
        raise ValueError(f"kind module {spec!r} defines no fohflc_gym.control.ControllerKind "
                         "(and registers none)")
    return kinds


for _kind in (FOHFLC_KIND, IOHFLC_KIND, PID_KIND, CTC_KIND, PDG_KIND):
    register(_kind)
del _kind

__all__ = ["KINDS", "ControllerKind", "Layout", "RegistryView", "get_kind", "load_module",
           "register", "unregister"]
