"""What produced a result, and writing results without losing earlier ones.

The one owner of three services every front end needs:

- `provenance`: the conditions record every result file carries — the command line, the
  physical and numerical conditions the caller passes (timing, control_dt, sim_dt, torque
  limit, gravity reading, pi_form, ...), library versions, the project's git commit when run
  from a checkout, the CPU model and ISA level, and the reproducibility mode
  (``docs/reproducibility.md``).
- `json_safe`: numpy scalars and arrays, paths and non-finite floats as strict JSON
  (``inf`` and ``nan`` become the strings ``"inf"``, ``"-inf"``, ``"nan"``).
- `prepare_out` and `write_json`: check an output folder *before* any work starts
  (exists as a file, not writable, would overwrite files without ``overwrite``) and write JSON
  atomically.
"""

from __future__ import annotations

import math
import os
import platform
import shlex
import subprocess
import sys
import time
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

_PACKAGE_DIR = Path(__file__).resolve().parent

#: How the project keeps its numbers identical across x86-64 CPUs (docs/reproducibility.md).
REPRODUCIBILITY_MODE = {
    "engine": "portable: basic IEEE-754 operations and scalar libm calls only (no numpy SIMD "
              "transcendentals, no BLAS) on the path from parameters to COF",
    "learned_policies": "float64 forward pass from the saved weights, fixed summation order",
}


def json_safe(obj: Any) -> Any:
    """``obj`` as strict-JSON-serialisable Python data.

    numpy scalars and arrays become Python numbers and lists, paths strings, and non-finite
    floats the strings ``"inf"``, ``"-inf"`` and ``"nan"`` (``json.dumps`` would otherwise write
    the non-standard ``Infinity``).
    """
    if isinstance(obj, Mapping):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, np.ndarray):
        return json_safe(obj.tolist())
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        if math.isfinite(v):
            return v
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf")
    if isinstance(obj, Path):
        return str(obj)
    return obj


def display_path(path: str | Path) -> str:
    """``path`` as a record should hold it: relative to the working directory when inside it.

    Committed records must not carry the absolute paths of the machine that made them.
    """
    p = Path(path)
    if not p.is_absolute():
        return p.as_posix()
    try:
        return p.resolve().relative_to(Path.cwd().resolve()).as_posix()
    except ValueError:
        return p.name if p.name else p.as_posix()


def command_line(argv: Iterable[str] | None = None) -> str:
    """The command that is running, with absolute paths under the working directory made
    relative (``fohflc tune --out runs/x``)."""
    if argv is None:
        argv = sys.argv
    argv = list(argv)
    if not argv:
        return ""
    prog = Path(argv[0]).name
    if prog in ("__main__.py", "cli.py"):
        prog = "fohflc"
    args = [display_path(a) if os.path.isabs(a) else a for a in argv[1:]]
    return shlex.join([prog, *args])


def git_commit() -> dict[str, Any] | None:
    """``{"commit": sha, "dirty": bool}`` of the checkout the package runs from, else None."""
    root = _PACKAGE_DIR.parent
    if not (root / ".git").exists():
        return None
    try:
        sha = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True,
                             text=True, timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain",
                                "--untracked-files=no"], capture_output=True, text=True,
                               timeout=10, check=True).stdout.strip() != ""
    except (OSError, subprocess.SubprocessError):
        return None
    return {"commit": sha, "dirty": dirty}


def cpu_info() -> dict[str, Any]:
    """CPU model, logical cores and the x86-64 ISA level numpy dispatches to."""
    model = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    from tuners._portable import numpy_simd_level

    return {"model": model, "machine": platform.machine(), "logical_cores": os.cpu_count(),
            "numpy_simd": numpy_simd_level(),
            "numpy_simd_disabled": os.environ.get("NPY_DISABLE_CPU_FEATURES") or None}


def versions() -> dict[str, str]:
    """Versions of the project and of the libraries its numbers depend on (the optional ones --
    torch, stable-baselines3, dask, the tuner libraries cma, optuna, nevergrad, niapy, casadi --
    only when the run imported them, so recording provenance never imports them)."""
    import gymnasium
    import numba
    import scipy

    from fohflc_gym import __version__

    out = {"fohflc_gym": __version__, "python": platform.python_version(),
           "numpy": np.__version__, "scipy": scipy.__version__, "numba": numba.__version__,
           "gymnasium": gymnasium.__version__}
    # the optional libraries a result can depend on: learned policies, clusters, the library
    # tuners of the [tuners] extra, NMPC's solver
    for name in ("torch", "stable_baselines3", "dask", "distributed", "cma", "optuna",
                 "nevergrad", "niapy", "casadi"):
        mod = sys.modules.get(name)
        if mod is not None:
            out[name] = getattr(mod, "__version__", "?")
    return out


def extensions() -> dict[str, list[dict[str, Any]]]:
    """The controller kinds and tuners of the user's own code this process registered.

    Returns
    -------
    dict
        ``{"kinds": [...], "tuners": [...]}`` (each key only when not empty; ``{}``: none), each
        entry the `fohflc_gym.control.origin` / `tuners.origin` of a kind or tuner from a
        ``--kind-module`` / ``--tuner-module`` (the spec as given, its file and SHA-256) or an
        entry point (its package and version). Nothing is imported or loaded to find them.
    """
    out: dict[str, list[dict[str, Any]]] = {}
    control = sys.modules.get("fohflc_gym.control")
    if control is not None and (kinds := control.user_kinds()):
        out["kinds"] = kinds
    registry = sys.modules.get("tuners.registry")
    if registry is not None and (tuners := registry.user_tuners()):
        out["tuners"] = tuners
    return out


def check_extensions(recorded: Mapping[str, Any] | None, where: str,
                     resume: bool = True) -> None:
    """Refuse to resume a result made with a kind or tuner of the user's whose code this run
    lacks or has changed (another file, another content, another package version).

    Kinds and tuners of the user's that the record does not hold may be added (a resumed
    study that takes more kinds); the path of a file may differ, its content may not.

    Parameters
    ----------
    recorded : mapping or None
        The record's provenance (`provenance`; its ``"extensions"``).
    where : str
        The record, as the refusal names it.
    resume : bool, default True
        The check of a ``--resume`` (the refusal says so and advises ``--overwrite``); False:
        of a command that reads the record (re-summarising it, say).

    Raises
    ------
    ValueError
        Naming the kind or tuner, where it came from and what this run has.
    """
    rec = (recorded or {}).get("extensions") or {}
    now = extensions()
    for what, flag in (("kinds", "--kind-module"), ("tuners", "--tuner-module")):
        have = {o["name"]: o for o in now.get(what, [])}
        for old in rec.get(what, []):
            new = have.get(old.get("name"))
            keys = ("source", "sha256") if old.get("source") == "module" else \
                ("source", "package", "version")
            if new is not None and all(new.get(k) == old.get(k) for k in keys):
                continue
            came = (f"{old.get('module')} (SHA-256 {str(old.get('sha256'))[:12]}...)"
                    if old.get("source") == "module" else
                    f"entry point {old.get('entry_point')} of {old.get('package')} "
                    f"{old.get('version')}")
            has = "does not have it" if new is None else (
                f"has it from {new.get('module')} (SHA-256 {str(new.get('sha256'))[:12]}...)"
                if new.get("source") == "module" else
                f"has it from {new.get('source')} {new.get('package') or ''} "
                f"{new.get('version') or ''}".rstrip())
            raise ValueError(("--resume: " if resume else "")
                             + f"{where} was made with {what[:-1]} {old.get('name')!r} from "
                             f"{came}; this run {has}; pass the same {flag}, unchanged"
                             + (", or --overwrite to start afresh" if resume else ""))


def provenance(conditions: Mapping[str, Any] | None = None,
               argv: Iterable[str] | None = None) -> dict[str, Any]:
    """The record that says what produced a result.

    Parameters
    ----------
    conditions : mapping, optional
        The run's physical and numerical conditions, named as in the API: ``timing``,
        ``control_dt`` [s], ``sim_dt`` [s], ``torque_limit`` [N m] (``inf`` = unlimited),
        ``gravity``, ``pi_form``, seeds, budgets, ...
    argv : iterable of str, optional
        The command line (default ``sys.argv``).

    Returns
    -------
    dict
        ``command``, ``conditions``, ``versions``, ``git``, ``cpu``, ``reproducibility``,
        ``backend`` (the engine batches run on by default: `fohflc_gym.backend.status`; each
        batch's ``config["backend"]`` says which one ran it), ``date``, and
        ``extensions`` when kinds or tuners of the user's own code are registered
        (`extensions`: a ``--kind-module`` file's spec and SHA-256, an entry point's package)
        — strict JSON (see `json_safe`).
    """
    from fohflc_gym.backend import status as backend_status

    repro = dict(REPRODUCIBILITY_MODE)
    torch = sys.modules.get("torch")
    if torch is not None:
        repro["torch_threads"] = torch.get_num_threads()
    for var in ("MKL_CBWR", "OPENBLAS_CORETYPE", "OMP_NUM_THREADS", "NUMBA_NUM_THREADS",
                "NUMBA_CPU_NAME"):
        if os.environ.get(var):
            repro[var] = os.environ[var]
    record = {
        "command": command_line(argv),
        "conditions": dict(conditions or {}),
        "versions": versions(),
        "git": git_commit(),
        "cpu": cpu_info(),
        "reproducibility": repro,
        "backend": backend_status(),
        "date": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
    ext = extensions()
    if ext:  # a reader sees that a kind or tuner came from the user's file
        record["extensions"] = ext
    return json_safe(record)


def prepare_out(out: str | Path, files: Iterable[str] = (), overwrite: bool = False,
                flag: str = "--overwrite") -> Path:
    """Check an output folder before any work starts, then create it.

    Parameters
    ----------
    out : path
        The folder results go into.
    files : iterable of str
        Names (relative to ``out``) the command will write; any that exists is refused unless
        ``overwrite``.
    overwrite : bool
        Allow replacing those files.
    flag : str
        How the caller's user allows it (named in the error).

    Raises
    ------
    ValueError
        ``out`` is a file, cannot be created or written, or holds one of ``files`` and
        ``overwrite`` is false. Nothing is created then.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out} is a file, not a folder")
    existing = [f for f in files if (out / f).exists()]
    if existing and not overwrite:
        raise ValueError(f"--out {out} already holds {', '.join(sorted(existing))}; pass "
                         f"{flag} to replace, or choose another folder")
    parent = out
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir() or not os.access(parent, os.W_OK | os.X_OK):
        raise ValueError(f"--out {out}: {parent} is not a writable folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ValueError(f"--out {out} cannot be created: {exc.strerror}") from None
    return out


def write_json(path: str | Path, obj: Any, indent: int | None = 2) -> Path:
    """Write ``json_safe(obj)`` to ``path`` atomically (a temporary file, then a rename)."""
    import json

    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(json_safe(obj), indent=indent, allow_nan=False) + "\n")
    tmp.replace(path)
    return path
