"""The lane backend: the batched closed loops of `fohflc_gym.engine.run_batch` in SIMD lanes.

``lanes.cpp`` beside this file transcribes the engine's continuous and sampled loops, the
hybrid fuzzy (FOHFLC, IOHFLC), PID and model-based (computed torque, PD with gravity
compensation) kernels, the deployment conditions, divergence and early stopping, operation for
operation, on vectors of candidates (8 doubles a vector with AVX-512, 4
with AVX2). It is compiled at first use with the system's C++ compiler (``CXX``, else ``g++``)
into a cache keyed by a digest of the source, the flags, the compiler's version and the CPU's
flags, and loaded with :mod:`ctypes`. The time-only inputs (reference, disturbance, the
payload's plant coefficients) are tabulated by the numba engine's own `time_data`, so both
backends read the same numbers.

Backends (``backend=`` of `fohflc_gym.evaluate.evaluate_batch`, or the environment variable
``FOHFLC_BACKEND``):

- ``"numba"``: the numba engine, the reference;
- ``"c"`` (alias ``"simd"``): the lane backend where it covers the run, else numba;
- ``"auto"`` (default): as ``"c"``.

Where the lane backend does not cover a run (`coverage` says why) or no compiler is present,
the numba engine runs and the result's ``config["backend"]`` says so.
"""

from __future__ import annotations

import contextlib
import ctypes
import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import warnings
from collections import OrderedDict
from pathlib import Path

import numba
import numpy as np
from numba import njit

from fohflc_gym.control.kernels import HYBRID, MODEL, PID
from fohflc_gym.engine import CONTINUOUS, time_data

__all__ = ["BACKENDS", "COVERED", "available", "coverage", "resolve", "run_batch_lanes",
           "status"]

#: Allowed values of ``backend=`` and ``FOHFLC_BACKEND`` (``"simd"`` is ``"c"``).
BACKENDS = ("numba", "c", "simd", "auto")
#: (kernel, timing) pairs the lane backend runs; everything else falls back to numba.
COVERED = {(k, t) for k in ("hybrid", "pid", "model") for t in ("continuous", "sampled")}
_KERNEL_NAMES = {HYBRID: "hybrid", PID: "pid", MODEL: "model"}
ENV_VAR = "FOHFLC_BACKEND"

_SOURCE = Path(__file__).with_name("lanes.cpp")
FLAGS = ("-std=c++17", "-O3", "-march=native", "-fno-fast-math", "-ffp-contract=off",
         "-fPIC", "-shared", "-pthread")

_lock = threading.Lock()
_lib: ctypes.CDLL | None = None
_load_error: str | None = None
_tried = False


def resolve(backend: str | None) -> str:
    """The backend a call runs: ``"numba"`` or ``"c"``.

    Parameters
    ----------
    backend : str or None
        One of `BACKENDS`; ``None``: the environment variable ``FOHFLC_BACKEND``, else
        ``"auto"``.

    Returns
    -------
    str
        ``"numba"`` or ``"c"`` (``"auto"`` and ``"simd"`` are ``"c"``; whether it is available
        is decided when it runs).

    Raises
    ------
    ValueError
        If the value is not one of `BACKENDS`.
    """
    src = "backend"
    if backend is None:
        backend = os.environ.get(ENV_VAR, "").strip().lower() or "auto"
        src = ENV_VAR
    if not isinstance(backend, str) or backend.lower() not in BACKENDS:
        raise ValueError(f"{src} must be one of {', '.join(BACKENDS)}, got {backend!r}")
    return "numba" if backend.lower() == "numba" else "c"


def _cache_dir() -> Path:
    """Beside the source under ``__pycache__`` (as numba caches), else a user cache folder."""
    env = os.environ.get("FOHFLC_CACHE_DIR")
    cands = [Path(env)] if env else []
    cands += [_SOURCE.parent / "__pycache__",
              Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "fohflc_gym"]
    for d in cands:
        try:
            d.mkdir(parents=True, exist_ok=True)
            if os.access(d, os.W_OK):
                return d
        except OSError:
            continue
    return Path(tempfile.gettempdir())


def _cpu_flags() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("flags"):
                return line
    except OSError:
        pass
    return ""


def _compiler() -> str | None:
    cxx = os.environ.get("CXX") or "g++"
    return shutil.which(cxx)


def _build() -> ctypes.CDLL:
    cxx = _compiler()
    if cxx is None:
        raise OSError("no C++ compiler (set CXX or install g++)")
    version = subprocess.run([cxx, "--version"], capture_output=True, text=True,
                             check=True).stdout
    src = _SOURCE.read_bytes()
    key = hashlib.sha256(b"\0".join([src, " ".join(FLAGS).encode(), version.encode(),
                                     _cpu_flags().encode(), sys.platform.encode()]))
    lib = _cache_dir() / f"fohflc_lanes-{key.hexdigest()[:16]}.so"
    if not lib.exists():
        # Built under a unique name and renamed into place: two processes building at once
        # each finish their own file, and the rename is atomic.
        fd, tmp = tempfile.mkstemp(suffix=".so", dir=lib.parent)
        os.close(fd)
        try:
            r = subprocess.run([cxx, *FLAGS, "-o", tmp, str(_SOURCE), "-lm"],
                               capture_output=True, text=True)
            if r.returncode != 0:
                raise OSError(f"{cxx} failed: {r.stderr.strip()[:500]}")
            os.replace(tmp, lib)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
        # Builds of other sources or flags: a process that has one loaded keeps its mapping.
        for old in lib.parent.glob("fohflc_lanes-*.so"):
            if old != lib:
                with contextlib.suppress(OSError):
                    old.unlink()
    return ctypes.CDLL(str(lib))


def _load() -> ctypes.CDLL | None:
    global _lib, _load_error, _tried
    with _lock:
        if not _tried:
            _tried = True
            try:
                _lib = _build()
                _lib.fohflc_lanes_run.argtypes = [ctypes.POINTER(_Args), ctypes.c_void_p]
                _lib.fohflc_lanes_run.restype = ctypes.c_int
            except (OSError, subprocess.SubprocessError) as exc:
                _load_error = str(exc)
                warnings.warn(f"fohflc_gym: lane backend unavailable ({_load_error}); "
                              f"running the numba engine", RuntimeWarning, stacklevel=3)
    return _lib


def available() -> bool:
    """Whether the lane backend is built (or builds now) and loads.

    Returns
    -------
    bool
        True when it does; False (after one warning) when it cannot be built or loaded.
    """
    return _load() is not None


def status() -> dict:
    """What the lane backend is on this machine, for provenance records.

    Returns
    -------
    dict
        ``selected`` (`resolve` of ``FOHFLC_BACKEND``), ``available``, ``lanes`` (doubles per
        vector), ``covers`` (sorted `COVERED`) and ``error`` (why it is unavailable, or None).
    """
    lib = _load() if resolve(None) == "c" else _lib
    return {"selected": resolve(None), "available": lib is not None,
            "lanes": int(lib.fohflc_lanes_width()) if lib is not None else None,
            "covers": sorted(f"{k}/{t}" for k, t in COVERED), "error": _load_error}


def coverage(kind: int, timing: int, SOS: np.ndarray, dep: np.ndarray) -> str | None:
    """Why the lane backend does not run this batch, or None when it does.

    Parameters
    ----------
    kind : int
        Kernel code (`fohflc_gym.control.kernels`).
    timing : int
        `fohflc_gym.engine.CONTINUOUS` or ``SAMPLED``.
    SOS : ndarray, shape (n, m, 6)
        The batch's sampled sections (a Grünwald-Letnikov block has ``SOS[..., 3] < 0``).
    dep : ndarray
        The deployment array (`fohflc_gym.deployment.Deployment.as_array`).

    Returns
    -------
    str or None
        The reason numba runs the batch (for ``config["backend"]``), or None.
    """
    name = _KERNEL_NAMES.get(kind)
    t = "continuous" if timing == CONTINUOUS else "sampled"
    if name is None or (name, t) not in COVERED:
        return f"kernel {kind} in {t} timing is not covered"
    if timing != CONTINUOUS and kind != HYBRID and bool((SOS[:, :, 3] < 0.0).any()):
        return f"Grunwald-Letnikov operators of kernel {kind} are not covered"
    return None


class _Args(ctypes.Structure):
    _fields_ = ([(f, ctypes.c_longlong) for f in
                 ("kind", "timing", "n", "p_len", "m_sec", "m_sos", "n7", "n3", "n_end",
                  "n_sub", "n_noise", "nthreads")]
                + [("nmax", ctypes.c_longlong * 4)]
                + [(f, ctypes.c_void_p) for f in
                   ("P", "SEC", "SOS", "rules7", "rules3", "x0", "TA", "TH", "TE", "dep",
                    "noise", "bound", "out")]
                + [(f, ctypes.c_double) for f in
                   ("sim_dt", "max_angle", "max_rate", "torque_limit", "w1", "w2")]
                + [("series_e", ctypes.c_void_p), ("series_tau", ctypes.c_void_p),
                   ("n_t", ctypes.c_longlong), ("stride", ctypes.c_longlong)])


@njit(cache=True)
def _time_tables(n_end, sim_dt, plant_p, pay_tab, dist_tab, traj_tab, TA, TH, TE):
    """`time_data` at ``k dt``, ``k dt + dt/2`` and ``k dt + dt`` for k = 0 .. n_end, written as
    the engine's loops compute those times."""
    for k in range(n_end + 1):
        t = k * sim_dt
        a = time_data(t, plant_p, pay_tab, dist_tab, traj_tab)
        h = time_data(t + 0.5 * sim_dt, plant_p, pay_tab, dist_tab, traj_tab)
        e = time_data(t + sim_dt, plant_p, pay_tab, dist_tab, traj_tab)
        for f in range(14):
            TA[k, f] = a[f]
            TH[k, f] = h[f]
            TE[k, f] = e[f]


# Least recently used first; 16 entries hold the paper's scenario set (a robust objective
# cycles through all of them), 13 MB each at 4 s and 1e-4 s. A table costs ~40 ms to make.
_TABLES: OrderedDict = OrderedDict()
_TABLES_MAX = 16


def _tables(n_end, sim_dt, plant_p, pay_tab, dist_tab, traj_tab):
    key = (n_end, sim_dt, plant_p.tobytes(), pay_tab.tobytes(), dist_tab.tobytes(),
           traj_tab.tobytes())
    with _lock:
        got = _TABLES.get(key)
        if got is not None:
            _TABLES.move_to_end(key)
            return got
    TA, TH, TE = (np.empty((n_end + 1, 14)) for _ in range(3))
    _time_tables(n_end, sim_dt, plant_p, pay_tab, dist_tab, traj_tab, TA, TH, TE)
    with _lock:
        _TABLES[key] = (TA, TH, TE)
        while len(_TABLES) > _TABLES_MAX:
            _TABLES.popitem(last=False)
    return TA, TH, TE


def _ptr(a: np.ndarray) -> int:
    return a.ctypes.data


def run_batch_lanes(kind, P, SEC, SOS, rules7, rules3, n_states, n_sos, timing, x0, n_end,
                    n_sub, sim_dt, plant_p, pay_tab, dist_tab, traj_tab, max_angle, max_rate,
                    torque_limit, dep, noise, SERIES_E, SERIES_TAU, stride, w1, w2, BOUND,
                    OUT) -> bool:
    """`fohflc_gym.engine.run_batch` on the lane backend.

    The caller has checked `coverage`. Threads: numba's thread count (``NUMBA_NUM_THREADS``,
    `numba.set_num_threads`).

    Parameters
    ----------
    kind, P, SEC, SOS, rules7, rules3, n_states, n_sos, timing, x0, n_end, n_sub, sim_dt : Any
        As `fohflc_gym.engine.run_batch`.
    plant_p, pay_tab, dist_tab, traj_tab, max_angle, max_rate, torque_limit, dep : Any
        As `fohflc_gym.engine.run_batch`.
    noise, SERIES_E, SERIES_TAU, stride, w1, w2, BOUND, OUT : Any
        As `fohflc_gym.engine.run_batch` (``OUT`` and the series are written).

    Returns
    -------
    bool
        False when the backend is unavailable (nothing was run), True when ``OUT`` is filled.
    """
    lib = _load()
    if lib is None:
        return False
    n = P.shape[0]
    TA, TH, TE = _tables(int(n_end), float(sim_dt), plant_p, pay_tab, dist_tab, traj_tab)
    from fohflc_gym.control.kernels import H_NSEC, H_NSOS

    nmax = [0, 0, 0, 0]
    if kind == HYBRID:
        col = H_NSEC if timing == CONTINUOUS else H_NSOS
        nmax = [int(P[:, col + j].max()) for j in range(4)]
    arrays = {
        "P": np.ascontiguousarray(P, dtype=np.float64),
        "SEC": np.ascontiguousarray(SEC, dtype=np.float64),
        "SOS": np.ascontiguousarray(SOS, dtype=np.float64),
        "rules7": np.ascontiguousarray(rules7, dtype=np.int64),
        "rules3": np.ascontiguousarray(rules3, dtype=np.int64),
        "x0": np.ascontiguousarray(x0, dtype=np.float64),
        "TA": TA, "TH": TH, "TE": TE,
        "dep": np.ascontiguousarray(dep, dtype=np.float64),
        "noise": np.ascontiguousarray(noise, dtype=np.float64),
        "bound": np.ascontiguousarray(BOUND, dtype=np.float64),
    }
    out = np.zeros((n, 9))
    series_e = np.ascontiguousarray(SERIES_E, dtype=np.float64)
    series_tau = np.ascontiguousarray(SERIES_TAU, dtype=np.float64)
    a = _Args(kind=int(kind), timing=int(timing), n=n, p_len=P.shape[1], m_sec=SEC.shape[1],
              m_sos=SOS.shape[1], n7=rules7.shape[0], n3=rules3.shape[0], n_end=int(n_end),
              n_sub=int(n_sub), n_noise=noise.shape[0], nthreads=numba.get_num_threads(),
              sim_dt=float(sim_dt), max_angle=float(max_angle), max_rate=float(max_rate),
              torque_limit=float(torque_limit), w1=float(w1), w2=float(w2),
              n_t=series_e.shape[1], stride=max(int(stride), 1))
    a.nmax = (ctypes.c_longlong * 4)(*nmax)
    for name, arr in arrays.items():
        setattr(a, name, _ptr(arr))
    a.out = _ptr(out)
    a.series_e = _ptr(series_e)
    a.series_tau = _ptr(series_tau)
    plant = np.ascontiguousarray(plant_p, dtype=np.float64)
    lib.fohflc_lanes_run(ctypes.byref(a), _ptr(plant))
    OUT[:] = out
    if series_e is not SERIES_E:
        SERIES_E[:] = series_e
    if series_tau is not SERIES_TAU:
        SERIES_TAU[:] = series_tau
    return True
