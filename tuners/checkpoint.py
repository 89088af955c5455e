"""Checkpoints: a run's whole state as ``checkpoint.json`` plus one ``state-NNNNNN.npz``.

The JSON file names the problem (tuner, settings, space, budget, seed, objective), the counters,
the generator state and the best value so far; the ``.npz`` file holds every evaluated point and
value in order plus whatever arrays the tuner published (its population, say). Neither format
can carry code, so loading one needs no pickle and runs nothing.

Writing is atomic and ordered so that a run killed at any instant leaves a loadable checkpoint:
the new ``.npz`` goes to a temporary name and is renamed into place, then the JSON is, and only
then is the previous ``.npz`` deleted. ``checkpoint.json`` is the commit point: it always names
an ``.npz`` that exists and matches it.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

FORMAT = "fohflc-gym/tuner-checkpoint"
VERSION = 1
META_FILE = "checkpoint.json"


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

    :param directory: the folder (created on the first save)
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
        _atomic_write(npz, lambda fh: np.savez(fh, **arrays))
        meta = {"format": FORMAT, "version": VERSION, **meta, "state_file": npz.name}
        text = json.dumps(meta, indent=1, allow_nan=True)
        _atomic_write(self.meta_path, lambda fh: fh.write(text.encode()))
        _fsync_dir(self.directory)
        for old in self.directory.glob("state-*.npz"):
            if old.name != npz.name:
                old.unlink(missing_ok=True)

    def load(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """Read and check a checkpoint.

        :raises ValueError: naming the file, if it is not a checkpoint of this format and
            version or its arrays do not match its counters
        """
        path = self.meta_path
        try:
            meta = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise ValueError(f"checkpoint file {path} cannot be read as JSON: {exc}") from exc
        if not isinstance(meta, dict) or meta.get("format") != FORMAT:
            raise ValueError(f"checkpoint file {path} is not a tuner checkpoint "
                             f"(expected format {FORMAT!r})")
        if meta.get("version") != VERSION:
            raise ValueError(f"checkpoint file {path} has format version {meta.get('version')!r}"
                             f"; this version of tuners reads version {VERSION} only")
        npz = self.directory / str(meta.get("state_file", ""))
        try:
            with np.load(npz, allow_pickle=False) as z:
                arrays = {k: z[k] for k in z.files}
        except (OSError, ValueError) as exc:
            raise ValueError(f"checkpoint state file {npz} cannot be read: {exc}") from exc
        n = int(meta["counters"]["n_evals"])
        for key in ("U", "X", "fun"):
            if key not in arrays or len(arrays[key]) != n:
                raise ValueError(f"checkpoint state file {npz} does not match {path}: "
                                 f"expected {n} rows of {key!r}")
        return meta, arrays
