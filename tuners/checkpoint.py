"""Checkpoints: a run's whole state as ``checkpoint.json`` plus one ``state-NNNNNN.npz``.

The JSON file names the problem (tuner, settings, space, budget, seed, objective), the counters,
the generator state and the best value so far; the ``.npz`` file holds every evaluated point and
value in order plus whatever arrays the tuner published (its population, say). Neither format
can carry code, so loading one needs no pickle and runs nothing.

Writing is atomic and ordered so that a run killed at any instant leaves a loadable checkpoint:
the new ``.npz`` goes to a temporary name and is renamed into place, then the JSON is, and only
then is the previous ``.npz`` deleted. ``checkpoint.json`` is the commit point: it always names
an ``.npz`` that exists and matches it.

Nothing is trusted unverified. The JSON file records the SHA-256 of the ``.npz`` file's bytes
(``state_sha256``) and of its own content (``meta_sha256``, over the canonical JSON of every
other key); `Checkpoint.load` refuses a checkpoint whose files do not match their digests,
that lacks a key, or whose arrays disagree with its counters. (A digest is no signature: whoever
edits the arrays can recompute it. Resuming therefore also replays and re-checks the run itself,
see `tuners.base`.)

A run with a checkpoint holds a lock file beside its folder (`RunLock`: ``<folder>.lock``, the
process id and host), so that two processes never continue one checkpoint at once.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import socket
import tempfile
import threading
from pathlib import Path
from typing import Any

import numpy as np

FORMAT = "fohflc-gym/tuner-checkpoint"
VERSION = 3  # 2: SHA-256 digests of the state file and of the JSON content; 3: early stopping
#            (arrays is_bound and bound, key early_stop)
META_FILE = "checkpoint.json"
#: Keys every checkpoint.json has (besides format, version and the digests).
REQUIRED = ("tuner", "settings", "space", "budget", "seed", "objective", "counters", "rng_state",
            "best", "finished", "message", "state_file", "early_stop")
COUNTERS = ("n_evals", "n_batches", "n_nan", "n_nan_at", "elapsed", "eval_time")
ARRAYS = ("U", "X", "fun", "is_bound", "bound", "batch_sizes", "batch_time")


def meta_digest(meta: dict[str, Any]) -> str:
    """Compute the SHA-256 of the canonical JSON of ``meta`` without its ``meta_sha256`` key.

    Parameters
    ----------
    meta : dict
        A checkpoint's metadata.

    Returns
    -------
    str
        The hexadecimal digest.
    """
    body = {k: v for k, v in meta.items() if k != "meta_sha256"}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=True)
    return hashlib.sha256(text.encode()).hexdigest()


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:  # pragma: no cover - e.g. a platform without directory handles
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover
        pass
    finally:
        os.close(fd)


def _atomic_write(path: Path, write) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


class Checkpoint:
    """One run's checkpoint folder.

    Parameters
    ----------
    directory : str or os.PathLike
        The folder (created on the first save).

    Raises
    ------
    ValueError
        If ``directory`` is a file.
    """

    def __init__(self, directory: str | os.PathLike) -> None:
        self.directory = Path(directory)
        if self.directory.exists() and not self.directory.is_dir():
            raise ValueError(f"checkpoint must be a folder, but {self.directory} is a file")

    @property
    def meta_path(self) -> Path:
        """The metadata file, ``<directory>/checkpoint.json``."""
        return self.directory / META_FILE

    def exists(self) -> bool:
        """Tell whether the folder holds a checkpoint.

        Returns
        -------
        bool
            True if its metadata file exists.
        """
        return self.meta_path.is_file()

    def save(self, meta: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
        """Write ``arrays`` then ``meta`` atomically (see the module docstring for the order).

        Parameters
        ----------
        meta : dict
            The run's metadata (JSON data with ``counters``); the format, the state file and
            the digests are added.
        arrays : dict of str to ndarray
            The run's arrays, written to ``state-<batches>.npz``.
        """
        self.directory.mkdir(parents=True, exist_ok=True)
        n = int(meta["counters"]["n_batches"])
        npz = self.directory / f"state-{n:06d}.npz"
        buf = io.BytesIO()
        # numpy's stub declares a keyword ``allow_pickle: bool`` (numpy >= 2.1) that mypy matches
        # the ``**dict[str, ndarray]`` against; no key here is ``allow_pickle``
        np.savez(buf, **arrays)  # type: ignore[arg-type]
        data = buf.getvalue()
        _atomic_write(npz, lambda fh: fh.write(data))
        meta = {"format": FORMAT, "version": VERSION, **meta, "state_file": npz.name,
                "state_sha256": hashlib.sha256(data).hexdigest()}
        meta["meta_sha256"] = meta_digest(meta)
        text = json.dumps(meta, indent=1, allow_nan=True)
        _atomic_write(self.meta_path, lambda fh: fh.write(text.encode()))
        _fsync_dir(self.directory)
        for old in self.directory.glob("state-*.npz"):
            if old.name != npz.name:
                old.unlink(missing_ok=True)

    def load(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """Read and verify a checkpoint.

        Returns
        -------
        meta : dict
            Its metadata.
        arrays : dict of str to ndarray
            Its arrays.

        Raises
        ------
        ValueError
            Naming the file, if it is not a checkpoint of this format and
            version, lacks a key, does not match its SHA-256 digests, or its arrays do not
            match its counters.
        """
        path = self.meta_path
        try:
            meta = json.loads(path.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ValueError(f"checkpoint file {path} cannot be read as JSON: {exc}") from None
        if not isinstance(meta, dict) or meta.get("format") != FORMAT:
            raise ValueError(f"checkpoint file {path} is not a tuner checkpoint "
                             f"(expected format {FORMAT!r})")
        if meta.get("version") != VERSION:
            raise ValueError(f"checkpoint file {path} has format version {meta.get('version')!r}"
                             f"; this version of tuners reads version {VERSION} only")
        if not isinstance(meta.get("meta_sha256"), str):
            raise ValueError(f"checkpoint file {path} lacks its SHA-256 digest (meta_sha256)")
        if meta_digest(meta) != meta["meta_sha256"]:
            raise ValueError(f"checkpoint file {path} does not match its SHA-256 digest: it was "
                             "edited or damaged after it was written")
        missing = [k for k in (*REQUIRED, "state_sha256") if k not in meta]
        if not missing and isinstance(meta["counters"], dict):
            missing = [f"counters.{k}" for k in COUNTERS if k not in meta["counters"]]
        if missing:
            raise ValueError(f"checkpoint file {path} lacks {', '.join(missing)}")
        name = str(meta["state_file"])
        npz = self.directory / name
        if Path(name).name != name or not name.endswith(".npz"):
            raise ValueError(f"checkpoint file {path} names a state file outside its folder: "
                             f"{name!r}")
        try:
            data = npz.read_bytes()
        except OSError as exc:
            raise ValueError(f"checkpoint state file {npz} cannot be read: "
                             f"{exc.strerror or exc}") from None
        if hashlib.sha256(data).hexdigest() != meta["state_sha256"]:
            raise ValueError(f"checkpoint state file {npz} does not match the SHA-256 digest "
                             f"recorded in {path}: it was edited, truncated or replaced")
        try:
            with np.load(io.BytesIO(data), allow_pickle=False) as z:
                arrays = {k: z[k] for k in z.files}
        except (OSError, ValueError, EOFError) as exc:
            raise ValueError(f"checkpoint state file {npz} cannot be read: {exc}") from None
        try:
            n = int(meta["counters"]["n_evals"])
            n_batches = int(meta["counters"]["n_batches"])
        except (TypeError, ValueError):
            raise ValueError(f"checkpoint file {path} has non-integer counters") from None
        for key in ARRAYS:
            rows = n_batches if key in ("batch_sizes", "batch_time") else n
            if key not in arrays or arrays[key].ndim < 1 or len(arrays[key]) != rows:
                raise ValueError(f"checkpoint state file {npz} does not match {path}: "
                                 f"expected {rows} rows of {key!r}")
        if int(arrays["batch_sizes"].sum()) != n:
            raise ValueError(f"checkpoint state file {npz} does not match {path}: its batch "
                             f"sizes add up to {int(arrays['batch_sizes'].sum())}, not {n}")
        return meta, arrays


class RunLocked(ValueError):
    """The run's lock is held by another process (`RunLock`).

    Parameters
    ----------
    message : str
        The error message.
    pid : int
        The holder's process id.
    host : str
        The holder's host name.
    path : pathlib.Path
        The lock file.
    """

    def __init__(self, message: str, pid: int, host: str, path: Path) -> None:
        super().__init__(message)
        self.pid, self.host, self.path = pid, host, path


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process: alive
        return True
    return True


# the locks this process holds: path -> [thread id, depth], so that a thread may take a lock it
# holds again (the tuner suite takes a run's lock around the tuner's own), while another thread
# of this process is refused like another process
_HELD: dict[Path, list[int]] = {}
_HELD_GUARD = threading.Lock()


class RunLock:
    """Exclusive claim of one run by one process.

    The claim is the file ``<folder>.lock`` beside the checkpoint folder, holding
    ``{"pid", "host"}``.

    Taking it creates the file exclusively (written whole, then hard-linked into place, so a
    lock is never seen half-written). A lock held by a live process on this host, or by any
    process on another host (whose liveness cannot be checked from here), raises `RunLocked`
    naming the holder. A lock whose process is gone from this host, or that is unreadable, is
    taken over. The takeover renames the stale file to a name of this process's own and checks
    that it moved the file it judged stale. If another process had meanwhile taken the lock,
    its file is put back, so two processes that find one stale lock do not both take it. (Three
    that race within microseconds still can: when the file cannot be put back because a third
    has just taken the lock, the first holder is not told.)
    The thread that holds a lock may take it again (nested); the file goes when the outermost
    is released. Use as a context manager; leaving it removes the file.

    Parameters
    ----------
    folder : str or os.PathLike
        The checkpoint folder the lock guards (need not exist).
    what : str, optional
        How error messages name the run (default: the lock file's path).
    """

    def __init__(self, folder: str | os.PathLike, what: str | None = None) -> None:
        d = Path(os.path.abspath(folder))
        self.path = d.with_name(f"{d.name}.lock")
        self.what = what
        self._held = False

    def __enter__(self) -> RunLock:
        """Take the lock (`acquire`)."""
        self.acquire()
        return self

    def __exit__(self, *exc) -> None:
        """Release the lock (`release`)."""
        self.release()

    def _read(self, path: Path) -> tuple[int, str, str | None]:
        try:
            text = path.read_text()
        except FileNotFoundError:
            return -1, "?", None
        except OSError:
            return -1, "?", ""
        try:
            held = json.loads(text)
            return int(held["pid"]), str(held["host"]), text
        except (ValueError, KeyError, TypeError):
            return -1, "?", text  # unreadable: not one this class wrote

    def acquire(self) -> None:
        """Take the lock (see the class docstring).

        Raises
        ------
        RunLocked
            If another process (or another thread of this one) holds it.
        ValueError
            If the lock file cannot be made.
        """
        pid, host = os.getpid(), socket.gethostname()
        me: dict[str, Any] = {"pid": pid, "host": host}
        with _HELD_GUARD:
            held = _HELD.get(self.path)
            if held is not None:
                if held[0] != threading.get_ident():
                    raise RunLocked(f"run {self.what or self.path} is being run by another "
                                    f"thread of this process ({pid} on host {host}; "
                                    f"lock file {self.path})", pid, host, self.path)
                held[1] += 1
                self._held = True
                return
            self._file(me)
            _HELD[self.path] = [threading.get_ident(), 1]
            self._held = True

    def _file(self, me: dict[str, Any]) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        mine = json.dumps(me)
        tmp = self.path.with_name(f"{self.path.name}.{me['pid']}.tmp")
        for _ in range(3):
            tmp.write_text(mine)
            try:
                os.link(tmp, self.path)
                return
            except FileExistsError:
                pass
            finally:
                tmp.unlink(missing_ok=True)
            pid, host, text = self._read(self.path)
            if text is None:  # released meanwhile: try again
                continue
            if (host == me["host"] and pid > 0 and _alive(pid)) or host not in (me["host"], "?"):
                name = self.what or str(self.path)
                raise RunLocked(f"run {name} is being run by process {pid} on host {host} "
                                f"(lock file {self.path})", pid, host, self.path)
            self._take_over(text)
        raise ValueError(f"could not take the lock file {self.path}")

    def _take_over(self, stale: str) -> bool:
        """Remove the lock file if it still holds ``stale``; True if it did."""
        moved = self.path.with_name(f"{self.path.name}.{os.getpid()}.stale")
        try:
            os.rename(self.path, moved)
        except FileNotFoundError:
            return False
        _, _, text = self._read(moved)
        if text == stale:
            moved.unlink(missing_ok=True)
            return True
        # another process took the lock after we read it: give its file back
        try:
            os.link(moved, self.path)
        except FileExistsError:  # a third process took the lock meanwhile (see the docstring)
            pass
        moved.unlink(missing_ok=True)
        return False

    def release(self) -> None:
        """Give the lock up if this object holds it; the outermost release removes the file."""
        if not self._held:
            return
        self._held = False
        with _HELD_GUARD:
            held = _HELD.get(self.path)
            if held is None:
                return
            held[1] -= 1
            if held[1] > 0:
                return
            del _HELD[self.path]
            pid, host, _ = self._read(self.path)
            if pid == os.getpid() and host == socket.gethostname():
                self.path.unlink(missing_ok=True)
