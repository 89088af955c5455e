"""Controller kinds: one module per kind, one registry everything reads.

``KINDS`` maps a name to its `fohflc_gym.control.base.ControllerKind` (in registration
order: ``fohflc``, ``iohflc``, ``pid``, ``ctc``, ``pd-gravity``). The evaluator
(``evaluate_batch(kind, X)``), the tuning objective, ``GainTuning-v0``, the policies of
`agents` (``agents.POLICIES``), the residual RL agents and the command line all look kinds up
here, so a new kind is one module that builds a ``ControllerKind`` plus ``register(kind)``
(or, from outside the package, `load_module`: the command line's ``--kind-module``; or, from an
installed package, the entry-point group ``fohflc_gym.kinds``, `GROUP`).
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
import inspect
import sys
import warnings
from collections.abc import Callable, Iterator, Mapping
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any

from fohflc_gym.control.base import ControllerKind, Layout
from fohflc_gym.control.hybrid import FOHFLC_KIND, IOHFLC_KIND
from fohflc_gym.control.model_based import CTC_KIND, PDG_KIND
from fohflc_gym.control.pid import PID_KIND

#: The entry-point group an installed package declares its kinds in::
#:
#:     [project.entry-points."fohflc_gym.kinds"]
#:     smc = "my_package.kinds:SMC_KIND"    # a ControllerKind, a list of them, or a module
GROUP = "fohflc_gym.kinds"


class KindPluginWarning(UserWarning):
    """An entry point of `GROUP` that does not load, or whose kind's name is taken."""


class _Registry(dict):
    """`KINDS`: a dict that registers the kinds of the entry points of `GROUP` the first time
    it is listed or looked up (installing the package is the opt-in; importing the package
    imports no plugin)."""

    def _plugins(self) -> None:
        global _plugins_pending
        if _plugins_pending:
            _plugins_pending = False  # first: a plugin that looks kinds up does not recurse
            _load_entry_points()

    def __getitem__(self, name: str) -> ControllerKind:
        self._plugins()
        return dict.__getitem__(self, name)

    def __contains__(self, name: object) -> bool:
        self._plugins()
        return dict.__contains__(self, name)

    def __iter__(self) -> Iterator[str]:
        self._plugins()
        return dict.__iter__(self)

    def __len__(self) -> int:
        self._plugins()
        return dict.__len__(self)

    def __repr__(self) -> str:
        self._plugins()
        return dict.__repr__(self)

    def get(self, name, default=None):
        self._plugins()
        return dict.get(self, name, default)

    def keys(self):
        self._plugins()
        return dict.keys(self)

    def values(self):
        self._plugins()
        return dict.values(self)

    def items(self):
        self._plugins()
        return dict.items(self)


#: name -> kind, in registration order (the shipped kinds, then entry points, then the rest).
KINDS: dict[str, ControllerKind] = _Registry()
#: the entry points of `GROUP` are still to be loaded (set once the shipped kinds are in)
_plugins_pending = False
#: kind name -> the entry point it came from (`origin`)
_from_entry_point: dict[str, tuple[ControllerKind, dict[str, Any]]] = {}


def _entry_point_kinds(value: Any) -> list[ControllerKind]:
    """The kinds an entry point's object stands for: itself, a list of kinds, a module's."""
    if isinstance(value, ControllerKind):
        return [value]
    if inspect.ismodule(value):
        kinds = [k for k in vars(value).values() if isinstance(k, ControllerKind)]
        if not kinds:
            raise ValueError(f"it loads the module {value.__name__}, which defines no "
                             "ControllerKind")
        return kinds
    if isinstance(value, (list, tuple)) and value \
            and all(isinstance(k, ControllerKind) for k in value):
        return list(value)
    raise ValueError(f"it loads a {type(value).__name__}, not a ControllerKind, a list of them "
                     "or a module")


def _warn(ep, what: str) -> None:
    # one line on stderr (no source line under it): named after the group, not this file
    warnings.warn_explicit(f"entry point {ep.name} = {ep.value!r} {what}", KindPluginWarning,
                           filename=GROUP, lineno=0, module=GROUP)


def _load_entry_points() -> None:
    """Register the kinds of every entry point of `GROUP`; a broken one is skipped with a
    `KindPluginWarning` naming it."""
    try:
        eps = list(entry_points(group=GROUP))
    except Exception as exc:  # broken metadata of some installed package
        warnings.warn(f"the entry points of {GROUP!r} cannot be read: {exc}", KindPluginWarning,
                      stacklevel=3)
        return
    for ep in eps:
        before = dict(dict.items(KINDS))
        try:
            kinds = _entry_point_kinds(ep.load())
        except Exception as exc:  # a plugin's bug must not break `fohflc --help`
            for n in [n for n in dict.keys(KINDS) if n not in before]:  # as it was
                dict.pop(KINDS, n)
            _warn(ep, f"of group {GROUP!r} failed to load ({type(exc).__name__}: {exc}); its "
                      "kinds are not registered")
            continue
        dist = getattr(ep, "dist", None)
        record = {"source": "entry-point", "entry_point": f"{ep.name} = {ep.value}",
                  "package": getattr(dist, "name", None), "version": getattr(dist, "version",
                                                                                  None)}
        # and those it registered itself when imported
        kinds += [k for n, k in dict.items(KINDS) if before.get(n) is not k
                  and not any(k is m for m in kinds)]
        for k in kinds:
            prev = before.get(k.name)
            if prev is k:
                continue
            if prev is not None:
                _warn(ep, f"gives a kind named {k.name!r}, a name already registered; "
                          "ignored")
                continue
            dict.__setitem__(KINDS, k.name, k)
            _from_entry_point[k.name] = (k, record)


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
#: kind name -> (the kind, where `load_module` found it), for the kinds registered from a spec
_from_module: dict[str, tuple[ControllerKind, dict[str, Any]]] = {}
#: spec -> where `load_module` found its kinds
_records: dict[str, dict[str, Any]] = {}


def _import_target(target: str):
    """Import ``target``: a ``.py`` file (by path) or a dotted module name."""
    if target.endswith(".py") or "/" in target or "\\" in target:
        path = Path(target).expanduser()
        if not path.is_file():
            raise ValueError(f"kind module file {target!r} does not exist")
        digest = hashlib.sha256(path.read_bytes()).hexdigest()
        name = f"_kind_module_{path.stem}_{digest[:12]}"
        if name in sys.modules:
            return sys.modules[name], path, digest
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
        return module, path, digest
    try:
        module = importlib.import_module(target)
    except Exception as exc:
        raise ValueError(f"kind module {target!r} failed to import: {type(exc).__name__}: "
                         f"{exc}") from exc
    file = getattr(module, "__file__", None)
    if not file or not Path(file).is_file():
        return module, None, None
    return module, Path(file), hashlib.sha256(Path(file).read_bytes()).hexdigest()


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
    for k in kinds:
        _from_module[k.name] = (k, _records[spec])
    return [k.name for k in kinds]


def _kinds_of(spec: str) -> list[ControllerKind]:
    """The kinds the module of ``spec`` defines or registered when imported (`load_module`)."""
    target, _, attr = spec.rpartition(":") if ":" in spec.split("/")[-1] else (spec, "", "")
    if not target or (":" in spec.split("/")[-1] and not attr):
        raise ValueError(f"kind module must be MODULE[:NAME] or FILE.py[:NAME], got {spec!r}")
    before = dict(KINDS)
    module, path, digest = _import_target(target)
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
    from tuners.registry import display_spec

    _records[spec] = {"source": "module", "module": display_spec(spec),
                      "file": None if path is None else display_spec(str(path)),
                      "sha256": digest}
    return kinds


def origin(name: str | ControllerKind) -> dict[str, Any]:
    """Say where a registered kind comes from, for a result's provenance.

    Parameters
    ----------
    name : str or ControllerKind
        A registered kind.

    Returns
    -------
    dict of str to Any
        ``{"name", "source"}`` with ``source`` ``"builtin"`` (shipped), ``"entry-point"``
        (also ``entry_point``, ``package``, ``version``), ``"module"`` (`load_module`: also
        ``module``, the spec as given, and ``file`` and ``sha256``, the file's path and
        digest) or ``"registered"`` (`register` in the running process).

    Raises
    ------
    ValueError
        An unknown kind.
    """
    kind = get_kind(name)
    if any(kind is b for b in _BUILTIN):
        return {"name": kind.name, "source": "builtin"}
    for where in (_from_entry_point, _from_module):
        found = where.get(kind.name)
        if found is not None and found[0] is kind:
            return {"name": kind.name, **found[1]}
    return {"name": kind.name, "source": "registered"}


def code_identity(name: str | ControllerKind) -> dict[str, Any] | None:
    """What identifies the code of a kind from outside the package, as a resume compares it.

    Parameters
    ----------
    name : str or ControllerKind
        A registered kind.

    Returns
    -------
    dict or None
        A `load_module` kind: ``{"source": "module", "sha256"}`` (its file's digest, not its
        path: the same file moved is the same code); an entry point's: ``{"source":
        "entry-point", "package", "version"}``; None for a shipped or in-process kind.

    Raises
    ------
    ValueError
        An unknown kind.
    """
    o = origin(name)
    if o["source"] == "module":
        return {"source": "module", "sha256": o["sha256"]}
    if o["source"] == "entry-point":
        return {"source": "entry-point", "package": o["package"], "version": o["version"]}
    return None


def user_kinds() -> list[dict[str, Any]]:
    """`origin` of every registered kind that is not shipped and not registered in-process.

    Returns
    -------
    list of dict
        The kinds of `load_module` (``--kind-module``) and of entry points, in registration
        order; only what is loaded already (looking loads no entry point).
    """
    return [o for n in list(dict.keys(KINDS))
            if (o := origin(dict.__getitem__(KINDS, n)))["source"] in ("module", "entry-point")]


for _kind in (FOHFLC_KIND, IOHFLC_KIND, PID_KIND, CTC_KIND, PDG_KIND):
    dict.__setitem__(KINDS, _kind.name, _kind)
del _kind
_plugins_pending = True
_BUILTIN = tuple(dict.values(KINDS))

__all__ = ["GROUP", "KINDS", "ControllerKind", "KindPluginWarning", "Layout", "RegistryView",
           "code_identity", "get_kind", "load_module", "origin", "register", "unregister"]
