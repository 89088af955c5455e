"""The tuner registry: built-in tuners plus those of the entry-point group ``fohflc_gym.tuners``.

The library tuners of :mod:`tuners.library` (``cma-es``, ``optuna-tpe``, ``nevergrad``,
``niapy-cuckoo``) are built in too, listed by :func:`available` when their package is installed.

A third-party package adds a tuner by declaring, in its ``pyproject.toml``::

    [project.entry-points."fohflc_gym.tuners"]
    mytuner = "my_package.module:MyTuner"

after which ``tuners.get("mytuner")`` and ``fohflc tune --tuner mytuner`` find it. Built-in
classes and entry points are imported only when asked for, so listing the tuners never imports
torch. A plugin may not take a built-in name.
"""

from __future__ import annotations

import importlib
import warnings
from importlib.metadata import EntryPoint, entry_points

from tuners.base import Tuner

GROUP = "fohflc_gym.tuners"
BUILTIN = {
    "cuckoo": "tuners.cuckoo:CuckooSearch",
    "de": "tuners.de:DifferentialEvolution",
    "random": "tuners.random_search:RandomSearch",
    "rl": "tuners.rl_tuner:RLTuner",
}
_registered: dict[str, type[Tuner]] = {}


def _reserved(name: str) -> bool:
    from tuners.library import LIBRARY

    return name in BUILTIN or name in LIBRARY


def _plugins() -> dict[str, EntryPoint]:
    out = {}
    for ep in entry_points(group=GROUP):
        if _reserved(ep.name) or ep.name in _registered:
            warnings.warn(f"entry point {ep.value!r} of group {GROUP!r} takes the name "
                          f"{ep.name!r} of a built-in tuner and is ignored", stacklevel=3)
            continue
        out.setdefault(ep.name, ep)
    return out


def available() -> list[str]:
    """Names of all tuners: built-in, the library tuners whose package is installed
    (``cma-es``, ``optuna-tpe``, ``nevergrad``, ``niapy-cuckoo``: the ``[tuners]`` extra),
    registered with :func:`register`, and entry points."""
    from tuners.library import LIBRARY, installed

    return sorted({*BUILTIN, *(n for n in LIBRARY if installed(n)), *_registered, *_plugins()})


def register(name: str, cls: type[Tuner]) -> None:
    """Register a tuner class under ``name`` for this process (entry points do it for good)."""
    if not isinstance(name, str) or not name:
        raise ValueError(f"name must be a non-empty string, got {name!r}")
    if _reserved(name):
        raise ValueError(f"name {name!r} is a built-in tuner's; choose another")
    _check_class(cls, f"register({name!r}, ...)")
    _registered[name] = cls


def _check_class(cls, origin: str) -> type[Tuner]:
    if not (isinstance(cls, type) and issubclass(cls, Tuner)):
        raise ValueError(f"{origin} must give a subclass of tuners.Tuner, got {cls!r}")
    return cls


def get(name: str) -> type[Tuner]:
    """The tuner class registered as ``name``; instantiate it with its settings.

    :raises ValueError: for an unknown name (listing the available ones) or an entry point that
        does not load to a :class:`~tuners.Tuner` subclass
    """
    if name in BUILTIN:
        module, _, attr = BUILTIN[name].partition(":")
        return getattr(importlib.import_module(module), attr)
    from tuners.library import LIBRARY, need

    if name in LIBRARY:
        path, lib = LIBRARY[name]
        need(lib, name)  # ValueError naming the extra when the library is missing
        module, _, attr = path.partition(":")
        return getattr(importlib.import_module(module), attr)
    if name in _registered:
        return _registered[name]
    plugins = _plugins()
    if name not in plugins:
        raise ValueError(f"unknown tuner {name!r}; available: {', '.join(available())}")
    ep = plugins[name]
    try:
        cls = ep.load()
    except Exception as exc:
        raise ValueError(f"tuner {name!r}: entry point {ep.value!r} of group {GROUP!r} failed "
                         f"to load: {exc}") from exc
    return _check_class(cls, f"entry point {name} = {ep.value!r}")
