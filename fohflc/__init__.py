"""Front ends and studies: the ``fohflc`` command line and the studies it runs.

The top layer of the project. Bottom to top, each layer imports only from the ones below:

1. `tuners` — generic optimisers (nothing of the project);
2. `fohflc_gym` — the model, the controllers, the engine, evaluation, metrics, the envs and
   the tuning objective;
3. `agents` — classical and learned policies;
4. `fohflc` — this package: the ``fohflc`` console command (`fohflc.cli`, one module
   per group of subcommands: `fohflc.simulate`, `fohflc.reproduce`,
   `fohflc.tune`, `fohflc.rl`) and the studies (`fohflc.studies`).

Nothing below imports from here; ``tests/test_layers.py`` checks it.
"""

from fohflc_gym import __version__

__all__ = ["__version__"]
