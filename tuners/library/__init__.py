"""Tuners over established optimisation libraries (the ``[tuners]`` extra).

Each wraps a library's ask/tell interface (NiaPy's run loop through a batching bridge) in
`tuners.Tuner`, so it gets the project's
budget accounting, seeding, log scales (it searches the unit cube of `tuners.Space`),
executors, history and checkpoints. Resume works as for the built-ins, by replay: the run is
re-executed from its seed and the recorded values are fed back instead of re-evaluating, which
reproduces the library's state exactly because each library is driven only by the seed and the
values it is told. They are reproducible on one machine, not bit for bit across CPUs as the
built-ins are: CMA-ES's eigendecomposition goes through BLAS/LAPACK, Optuna's and nevergrad's
samplers and NiaPy's Lévy flights through numpy's vectorised transcendentals
(docs/reproducibility.md).
"""

from __future__ import annotations

import importlib.util

#: tuner name -> (class path, the module it needs)
LIBRARY = {
    "cma-es": ("tuners.library.cma_es:CMAES", "cma"),
    "optuna-tpe": ("tuners.library.optuna_tpe:OptunaTPE", "optuna"),
    "nevergrad": ("tuners.library.nevergrad_opt:Nevergrad", "nevergrad"),
    "niapy-cuckoo": ("tuners.library.niapy_cuckoo:NiapyCuckoo", "niapy"),
}
#: multi-objective tuners (a vector objective, a front; not `tuners.Tuner`s): name -> (class
#: path, the module it needs)
MULTI_OBJECTIVE = {
    "pymoo-nsga2": ("tuners.library.pymoo_nsga2:PymooNSGA2", "pymoo"),
}
EXTRA = "pip install -e '.[tuners]'"


def installed(name: str) -> bool:
    """Tell whether the library behind tuner ``name`` can be imported (without importing it).

    Parameters
    ----------
    name : str
        A key of `LIBRARY`.

    Returns
    -------
    bool
        True if the package is installed.
    """
    return importlib.util.find_spec(LIBRARY[name][1]) is not None


def need(module: str, tuner: str):
    """Import ``module`` for ``tuner`` or fail naming the extra that provides it.

    Parameters
    ----------
    module : str
        The package to import.
    tuner : str
        The tuner that needs it, for the error.

    Returns
    -------
    module
        The imported package.

    Raises
    ------
    ValueError
        If the package is not installed (naming the extra).
    """
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise ValueError(f"tuner {tuner!r} needs the {module!r} package, which is not "
                         f"installed: {EXTRA}") from exc
