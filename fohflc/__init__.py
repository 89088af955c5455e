"""Front ends and studies: the ``fohflc`` command line and the studies it runs.

The top layer of the project. Bottom to top, each layer imports only from the ones below:

1. :mod:`tuners` — generic optimisers (nothing of the project);
2. :mod:`fohflc_gym` — the model, the controllers, the engine, evaluation, metrics, the envs and
   the tuning objective;
3. :mod:`agents` — classical and learned policies;
4. :mod:`fohflc` — this package: the ``fohflc`` console command (:mod:`fohflc.cli`, one module
   per group of subcommands: :mod:`~fohflc.simulate`, :mod:`~fohflc.reproduce`,
   :mod:`~fohflc.tune`, :mod:`~fohflc.rl`) and the studies (:mod:`fohflc.studies`).

Nothing below imports from here; ``tests/test_layers.py`` checks it.
"""

from fohflc_gym import __version__

__all__ = ["__version__"]
