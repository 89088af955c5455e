"""Tuners as plugins: minimise a batched black-box objective over a (log-scaled) box.

::

    import tuners
    tuners.available()                              # ['cuckoo', 'de', 'random', 'rl', ...]
    tuner = tuners.get("cuckoo")(n_nests=25, pa=0.25)
    result = tuner.minimize(f, bounds, budget=5025, seed=0, scale="log")
    result.x, result.fun, result.history

``f`` maps an (n, d) array to (n,) values. Tuners know nothing about manipulators: the same
tuner minimises `tuners.testfunctions.rastrigin` or an FOHFLC COF
(`fohflc_gym.objective.ControllerObjective`). Built-in: ``cuckoo`` (the paper's cuckoo
search), ``random``, ``de`` (scipy's differential evolution) and ``rl`` (a stable-baselines3
agent); more come from the entry-point group ``fohflc_gym.tuners`` (see ``docs/tuners.md``), from
`register` in the running process, or from `load_module` (a module or a ``.py``
file, ``--tuner-module`` on the command line).
"""

from tuners.base import (
    BudgetExhausted,
    History,
    Problem,
    Progress,
    StopTuning,
    Tuner,
    TuneResult,
    as_seed_sequence,
)
from tuners.registry import GROUP, available, get, load_module, origin, register
from tuners.space import Space

__all__ = ["GROUP", "BudgetExhausted", "History", "Problem", "Progress", "Space", "StopTuning",
           "TuneResult", "Tuner", "as_seed_sequence", "available", "get", "load_module", "origin",
           "register"]
