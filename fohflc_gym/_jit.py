"""Whether numba's cache holds the compiled engine (a first run compiles it for a minute or two).

Only a query: the command line prints `COMPILE_NOTICE` when `engine_cache_empty`; library calls
say nothing.
"""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path

#: The one line the command line prints before its first compiled call on an empty cache.
COMPILE_NOTICE = ("first run: compiling the simulation engine with numba (about 1-2 minutes, "
                  "once; later runs load it from numba's cache)")


def engine_cache_empty() -> bool:
    """Whether numba's cache holds none of `fohflc_gym.engine`'s compiled functions.

    The engine's first call then compiles it. The cache is numba's: ``__pycache__`` beside
    the engine's source, or under ``NUMBA_CACHE_DIR`` where that is set. The engine is not
    imported.

    Returns
    -------
    bool
        True if no ``engine.*.nbi`` index file is found.
    """
    spec = importlib.util.find_spec("fohflc_gym.engine")
    if spec is None or spec.origin is None:
        return False
    src = Path(spec.origin).resolve()
    pattern = f"{src.stem}.*.nbi"
    root = os.environ.get("NUMBA_CACHE_DIR")
    if root:
        return not any(Path(root).expanduser().rglob(pattern))
    return not any((src.parent / "__pycache__").glob(pattern))
