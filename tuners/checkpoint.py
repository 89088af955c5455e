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
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import tempfile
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
    """SHA-256 of the canonical JSON of ``meta`` without its ``meta_sha256`` key."""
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
    directory
        the folder (created on the first save)
    """

    def __init__(self, directory: str | os.PathLike) -> None:
        self.directory = Path(directory)
        if self.directory.exists() and not self.directory.is_dir():
            raise ValueError(f"checkpoint must be a folder, but {self.directory} is a file")

    @property
    def meta_path(self) -> Path:
        return self.directory / META_FILE

    def exists(self) -> bool:
        return self.meta_path.is_file()

    def save(self, meta: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
        """Write ``arrays`` then ``meta`` atomically (see the module docstring for the order)."""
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

        Raises
        ------
        ValueError
            naming the file, if it is not a checkpoint of this format and
            version, lacks a key, does not match its SHA-256 digests, or its arrays do not
            match its counters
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
