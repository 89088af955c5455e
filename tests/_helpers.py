"""Helpers shared by several test files (imported as ``from _helpers import ...``; the tests
folder is on ``sys.path``, as for ``conftest``).

Pure functions only: fixtures go in ``conftest.py``.
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np

#: The history arrays `same_run` compares by default: every one a tuner records.
FULL_HISTORY = ("x", "fun", "batch", "is_bound")


def same_run(a, b, history: tuple[str, ...] = FULL_HISTORY) -> bool:
    """True if two tuner results are the same bit for bit: best point and value, number of
    evaluations, and the ``history`` arrays named (`FULL_HISTORY` by default)."""
    return (a.fun == b.fun and np.array_equal(a.x, b.x) and a.nfev == b.nfev
            and all(np.array_equal(getattr(a.history, k), getattr(b.history, k))
                    for k in history))


def numpy_cpu_features() -> dict[str, bool]:
    """The CPU features numpy dispatches on (``AVX512F``, ``X86_V4``, ...); empty if this
    numpy does not say."""
    try:
        from numpy._core._multiarray_umath import __cpu_features__ as feats
    except ImportError:  # numpy < 2
        try:
            from numpy.core._multiarray_umath import __cpu_features__ as feats
        except ImportError:  # pragma: no cover
            return {}
    return {k: bool(v) for k, v in feats.items()}


def read_zip_json(path: Path, member: str) -> dict:
    """A JSON member of a zip (a model's ``fohflc_gym.json`` record, SB3's ``data``)."""
    with zipfile.ZipFile(path) as z:
        return json.loads(z.read(member))


def replace_zip_members(path: Path, **members: bytes) -> None:
    """Rewrite a zip with some members replaced (or added) and the others kept, as a file
    manager or an editor would: nothing re-signed, no digest recomputed. Member names that are
    not identifiers go through ``**{"policy.pth": data}``."""
    with zipfile.ZipFile(path) as z:
        entries = {i.filename: z.read(i.filename) for i in z.infolist()}
    entries.update(members)
    with zipfile.ZipFile(path, "w") as z:
        for name, data in entries.items():
            z.writestr(name, data)


def lockstep(vec, singles, actions, reset_options=None):
    """Step a vector env and one single env per copy with the same actions, in lockstep.

    A single env is reset where its copy was autoreset (``AutoresetMode.NEXT_STEP``: the step
    after the episode's end), with ``options=reset_options(infos, i)`` if given.

    Parameters
    ----------
    vec
        the vector env, already reset
    singles
        its copies as single envs, already reset
    actions
        (steps, num_envs, 2) torques [N m]
    reset_options
        ``(infos, i) -> options`` for a single env's reset, or None

    Yields
    ------
    tuple
        per step and copy: ``i``, the vector env's ``(obs[i], reward[i], terminated[i],
        truncated[i], infos)``, the single env's ``(obs, reward, terminated, truncated, info)``
        (reward 0, not done, the reset's info at a reset) and whether it was reset
    """
    pending = np.zeros(len(singles), bool)
    for a in actions:
        vobs, vr, vte, vtr, vinfo = vec.step(a)
        for i, e in enumerate(singles):
            reset = bool(pending[i])
            if reset:
                o, info = e.reset(options=None if reset_options is None
                                  else reset_options(vinfo, i))
                step = (o, 0.0, False, False, info)
            else:
                step = e.step(a[i])
            yield i, (vobs[i], vr[i], vte[i], vtr[i], vinfo), step, reset
            pending[i] = step[2] or step[3]
