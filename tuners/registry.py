"""The tuner registry: built-in tuners plus those of the entry-point group ``fohflc_gym.tuners``.

The library tuners of `tuners.library` (``cma-es``, ``optuna-tpe``, ``nevergrad``,
``niapy-cuckoo``) are built in too, listed by `available` when their package is installed.

A third-party package adds a tuner by declaring, in its ``pyproject.toml``::

    [project.entry-points."fohflc_gym.tuners"]
    mytuner = "my_package.module:MyTuner"

after which ``tuners.get("mytuner")`` and ``fohflc tune --tuner mytuner`` find it. Built-in
classes and entry points are imported only when asked for, so listing the tuners never imports
torch. A plugin may not take a built-in name.

Without packaging: `register` a class in the running process, or `load_module` an
importable module or a ``.py`` file (``fohflc tune --tuner-module my_es.py``), which registers
the tuners it defines. `origin` says where a tuner comes from and its version, for the
provenance of results.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import inspect
import sys
import warnings
from importlib.metadata import EntryPoint, entry_points
from pathlib import Path
from typing import Any

from tuners.base import Tuner

GROUP = "fohflc_gym.tuners"
BUILTIN = {
    "cuckoo": "tuners.cuckoo:CuckooSearch",
    "de": "tuners.de:DifferentialEvolution",
    "es": "tuners.es:EvolutionStrategy",
    "random": "tuners.random_search:RandomSearch",
    "rl": "tuners.rl_tuner:RLTuner",
}
_registered: dict[str, type[Tuner]] = {}
#: name -> how a tuner loaded by `load_module` was found (module spec, file and digest,
#: as records show them)
_loaded_from: dict[str, dict[str, Any]] = {}
#: name -> the `load_module` spec as given (to load it again in a worker process)
load_specs: dict[str, str] = {}


def _reserved(name: str) -> bool:
    from tuners.library import LIBRARY

    return name in BUILTIN or name in LIBRARY


def _plugins() -> dict[str, EntryPoint]:
    out: dict[str, EntryPoint] = {}
    for ep in entry_points(group=GROUP):
        if _reserved(ep.name) or ep.name in _registered:
            warnings.warn(f"entry point {ep.value!r} of group {GROUP!r} takes the name "
                          f"{ep.name!r} of a built-in tuner and is ignored", stacklevel=3)
            continue
        out.setdefault(ep.name, ep)
    return out


def available() -> list[str]:
    """List the names of all tuners.

    Returns
    -------
    list of str
        Sorted: built-in, the library tuners whose package is installed (``cma-es``,
        ``optuna-tpe``, ``nevergrad``, ``niapy-cuckoo``: the ``[tuners]`` extra), registered
        with `register`, and entry points.
    """
    from tuners.library import LIBRARY, installed

    return sorted({*BUILTIN, *(n for n in LIBRARY if installed(n)), *_registered, *_plugins()})


def register(name: str, cls: type[Tuner]) -> None:
    """Register a tuner class under ``name`` for this process (entry points do it for good).

    Parameters
    ----------
    name : str
        The name `get` and ``fohflc tune --tuner`` take.
    cls : type
        A subclass of `tuners.Tuner`.

    Raises
    ------
    ValueError
        If ``name`` is empty or a built-in tuner's, or ``cls`` is not a `tuners.Tuner` subclass.
    """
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
    """Look up the tuner class registered as ``name``; instantiate it with its settings.

    Parameters
    ----------
    name : str
        A name of `available`.

    Returns
    -------
    type
        The `tuners.Tuner` subclass.

    Raises
    ------
    ValueError
        For an unknown name (listing the available ones), a library tuner whose package is
        missing (naming the extra) or an entry point that does not load to a `tuners.Tuner`
        subclass.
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
        raise ValueError(f"unknown tuner {name!r}; available: {', '.join(available())} (a "
                         "tuner of your own: tuners.register or tuners.load_module, on the "
                         "command line --tuner-module FILE.py)")
    ep = plugins[name]
    try:
        cls = ep.load()
    except Exception as exc:
        raise ValueError(f"tuner {name!r}: entry point {ep.value!r} of group {GROUP!r} failed "
                         f"to load: {exc}") from exc
    return _check_class(cls, f"entry point {name} = {ep.value!r}")


# -- tuners without packaging: a module or a file -------------------------------------------------

def _import_spec(target: str):
    """Import ``target``: a ``.py`` file (by path) or a dotted module name."""
    if target.endswith(".py") or "/" in target or "\\" in target:
        path = Path(target).expanduser()
        if not path.is_file():
            raise ValueError(f"tuner module file {target!r} does not exist")
        digest = hashlib.sha256(path.read_bytes()).hexdigest()
        name = f"_tuner_module_{path.stem}_{digest[:12]}"
        if name in sys.modules:
            return sys.modules[name], path.resolve(), digest
        spec = importlib.util.spec_from_file_location(name, path)
        if spec is None or spec.loader is None:
            raise ValueError(f"tuner module file {target!r} cannot be imported")
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        try:
            spec.loader.exec_module(module)
        except Exception as exc:
            del sys.modules[name]
            raise ValueError(f"tuner module file {target!r} failed to import: "
                             f"{type(exc).__name__}: {exc}") from exc
        return module, path.resolve(), digest
    try:
        module = importlib.import_module(target)
    except Exception as exc:
        raise ValueError(f"tuner module {target!r} failed to import: {type(exc).__name__}: "
                         f"{exc}") from exc
    file = getattr(module, "__file__", None)
    if not file or not Path(file).is_file():
        return module, None, None
    return module, Path(file).resolve(), hashlib.sha256(Path(file).read_bytes()).hexdigest()


def _name_of(cls: type[Tuner]) -> str:
    # the class's own ``name`` (Tuner.name), else its class name in lower case
    return cls.__dict__.get("name") or cls.__name__.lower()


def load_module(spec: str) -> list[str]:
    """Register the tuners of a module or a ``.py`` file for this process.

    ``"my_pkg.my_tuner"`` or ``"path/to/my_tuner.py"`` registers every `Tuner` subclass
    the module defines (under its ``name`` attribute, else its class name in lower case), and
    keeps what the module registered itself with `register` when imported;
    ``"...:ClassName"`` registers that class only. Loading the same spec twice is a no-op.

    Parameters
    ----------
    spec : str
        ``MODULE``, ``FILE.py``, ``MODULE:CLASS`` or ``FILE.py:CLASS``.

    Returns
    -------
    list of str
        The names registered, in the module's order.

    Raises
    ------
    ValueError
        The module or file does not import, the class is missing or not a
        `Tuner`, a name is a built-in's, or the module defines no tuner.
    """
    if not isinstance(spec, str) or not spec.strip():
        raise ValueError(f"tuner module must be MODULE[:CLASS] or FILE.py[:CLASS], got {spec!r}")
    target, _, attr = spec.strip().rpartition(":") if ":" in spec.strip().split("/")[-1] \
        else (spec.strip(), "", "")
    if not target:  # "x:" or ":x"
        raise ValueError(f"tuner module must be MODULE[:CLASS] or FILE.py[:CLASS], got {spec!r}")
    before = dict(_registered)
    module, path, digest = _import_spec(target)
    if attr:
        cls = getattr(module, attr, None)
        if cls is None:
            raise ValueError(f"tuner module {target!r} has no attribute {attr!r}")
        classes = [_check_class(cls, f"{spec}")]
    else:  # in the order the module defines them
        classes = [c for c in vars(module).values() if inspect.isclass(c)
                   and issubclass(c, Tuner) and c is not Tuner and c.__module__ == module.__name__]
    names = []
    for cls in classes:
        name = _name_of(cls)
        if _registered.get(name) is not cls:
            register(name, cls)
        names.append(name)
    # what the module registered itself at import
    names += [n for n, c in _registered.items() if before.get(n) is not c and n not in names]
    if not names:
        raise ValueError(f"tuner module {spec!r} defines no subclass of tuners.Tuner (and "
                         "registers none)")
    for name in names:
        _loaded_from[name] = {"module": display_spec(spec), "file": None if path is None
                              else display_spec(str(path)), "sha256": digest}
        load_specs[name] = spec
    return names


def code_identity(cls: type) -> dict[str, Any] | None:
    """Identify the code of a tuner class loaded by `load_module`, as a resumed run compares it.

    Parameters
    ----------
    cls : type
        A tuner class.

    Returns
    -------
    dict or None
        ``{"source": "module", "sha256"}`` (the digest of the module's file, not its path)
        for a class `load_module` registered; None for any other.
    """
    for name, rec in _loaded_from.items():
        if _registered.get(name) is cls:
            return {"source": "module", "sha256": rec["sha256"]}
    return None


def user_tuners() -> list[dict[str, Any]]:
    """List the `origin` of every tuner `load_module` registered that is registered still.

    Returns
    -------
    list of dict
        In load order.
    """
    return [origin(n) for n in _loaded_from if n in _registered]


def display_spec(text: str) -> str:
    """Shorten a path (or a ``FILE.py:CLASS`` spec) as a record may hold it.

    Parameters
    ----------
    text : str
        The path or spec.

    Returns
    -------
    str
        Relative to the working directory when inside it, else the file name alone (no
        machine's absolute paths); a relative path as given.
    """
    head, sep, attr = text.rpartition(":") if ":" in text.split("/")[-1] else (text, "", "")
    p = Path(head)
    if p.is_absolute():
        try:
            head = p.resolve().relative_to(Path.cwd().resolve()).as_posix()
        except ValueError:
            head = p.name
    return head + sep + attr


def _distribution(module_name: str) -> tuple[str | None, str | None]:
    """(distribution, version) that installs the top-level package of ``module_name``."""
    from importlib.metadata import PackageNotFoundError, packages_distributions, version

    top = module_name.split(".")[0]
    for dist in packages_distributions().get(top, []):
        try:
            return dist, version(dist)
        except PackageNotFoundError:
            continue
    return None, None


def origin(name: str) -> dict[str, Any]:
    """Say where tuner ``name`` comes from, for a result's provenance.

    Parameters
    ----------
    name : str
        A name of `available`.

    Returns
    -------
    dict[str, Any]
        ``{"name", "source", "class", "package", "version"}`` with ``source`` one of
        ``"builtin"``, ``"library"`` (``library``: the optimisation library and its version),
        ``"entry-point"``, ``"registered"`` or ``"module"`` (`load_module`: also the
        ``module`` spec, and for a file its path and SHA-256); ``version`` is the module's
        ``__version__``, else its installed distribution's, else None.

    Raises
    ------
    ValueError
        an unknown tuner
    """
    cls = get(name)
    out: dict[str, Any] = {"name": name, "class": f"{cls.__module__}:{cls.__qualname__}"}
    mod = sys.modules.get(cls.__module__)
    own_version = getattr(mod, "__version__", None)
    if name in BUILTIN:
        out["source"] = "builtin"
    else:
        from tuners.library import LIBRARY

        if name in LIBRARY:
            lib = LIBRARY[name][1]
            lib_mod = sys.modules.get(lib)
            dist, ver = _distribution(lib)
            out.update(source="library", library=lib, library_version=getattr(
                lib_mod, "__version__", None) or ver)
        elif name in _loaded_from:
            out.update(source="module", **_loaded_from[name])
        elif name in _registered:
            out["source"] = "registered"
        else:
            ep = _plugins()[name]
            out.update(source="entry-point", entry_point=ep.value)
            if ep.dist is not None:
                out.update(package=ep.dist.name, version=ep.dist.version)
                return out
    dist, ver = _distribution(cls.__module__)
    out.setdefault("package", dist)
    out["version"] = own_version or ver
    return out
