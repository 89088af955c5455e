"""Where an objective's batches run: in-process, a ``concurrent.futures`` pool, or Dask.

``executor=None`` calls ``f(X)`` once per batch in this process; the controller objectives are
compiled loops parallel over candidates, so that already uses every core. An
`concurrent.futures.Executor` or a Dask ``distributed`` cluster (a `Client` or a
scheduler address such as ``"tcp://127.0.0.1:8786"``) gets the batch split into contiguous
chunks, one per worker, evaluated as separate calls ``f(chunk)`` and put back in order. The
values therefore depend only on ``f`` being a function of each row alone, never on the executor.
"""

from __future__ import annotations

import os
from concurrent.futures import Executor, ProcessPoolExecutor, ThreadPoolExecutor
from typing import Any

import numpy as np

__all__ = ["BatchRunner", "is_dask_client", "make_executor", "map_jobs"]


def is_dask_client(obj: Any) -> bool:
    """Tell whether ``obj`` is a Dask ``distributed.Client`` (by type, without importing dask).

    Parameters
    ----------
    obj : object
        Anything.

    Returns
    -------
    bool
        True for a ``distributed.Client``.
    """
    return any(c.__module__.startswith("distributed") and c.__name__ == "Client"
               for c in type(obj).__mro__)


def _dask_client(address: str):
    try:
        from distributed import Client
    except ImportError as exc:  # pragma: no cover - dask is an optional extra
        raise ValueError("executor is a Dask scheduler address but dask[distributed] is not "
                         "installed (pip install 'fohflc-gym[distributed]')") from exc
    try:
        return Client(address, timeout=30)
    except OSError as exc:
        raise ValueError(f"executor: no Dask scheduler answered at {address!r} ({exc})") from exc


class BatchRunner:
    """Evaluate ``f`` on a batch through an executor; the engine under every tuner.

    Parameters
    ----------
    executor : Any, optional
        ``None`` (in-process), a `concurrent.futures.Executor`, a Dask
        ``distributed.Client``, or a Dask scheduler address (``"tcp://host:port"``); a client
        made here from an address is closed by `close`.
    n_chunks : int, optional
        Chunks per batch (default: the executor's worker threads).
    """

    def __init__(self, executor: Any = None, n_chunks: int | None = None) -> None:
        self._owned = None
        if isinstance(executor, str):
            if "://" not in executor:
                raise ValueError("executor given as a string must be a Dask scheduler address "
                                 f"such as 'tcp://127.0.0.1:8786', got {executor!r}")
            executor = self._owned = _dask_client(executor)
        if executor is not None and not (isinstance(executor, Executor)
                                         or is_dask_client(executor)):
            raise ValueError("executor must be None, a concurrent.futures.Executor, a "
                             "distributed.Client or a Dask scheduler address, got "
                             f"{type(executor).__name__}")
        self.executor = executor
        self._dask = executor is not None and is_dask_client(executor)
        if n_chunks is not None and not (isinstance(n_chunks, int) and n_chunks >= 1):
            raise ValueError(f"n_chunks must be an integer >= 1, got {n_chunks!r}")
        self._n_chunks = n_chunks

    @property
    def kind(self) -> str:
        """Where the batches run: ``"in-process"``, ``"dask"`` or the executor's class name."""
        if self.executor is None:
            return "in-process"
        return "dask" if self._dask else type(self.executor).__name__

    def n_chunks(self) -> int:
        """Return the chunks a batch is split into.

        Returns
        -------
        int
            ``n_chunks`` if given, else the executor's worker threads (1 in-process).
        """
        if self._n_chunks is not None:
            return self._n_chunks
        if self.executor is None:
            return 1
        if self._dask:
            return max(1, sum(self.executor.nthreads().values()))
        return max(1, int(getattr(self.executor, "_max_workers", None) or os.cpu_count() or 1))

    def map_chunks(self, f, X: np.ndarray) -> list[tuple[int, Any]]:
        """Run ``f`` on contiguous chunks of ``X``.

        Parameters
        ----------
        f : callable
            The batched objective (picklable for a process pool or Dask).
        X : ndarray, shape (n, d)
            The batch.

        Returns
        -------
        list of tuple of (int, object)
            ``[(chunk_length, f(chunk)), ...]``, in the order of ``X``.
        """
        if self.executor is None:
            return [(len(X), f(X))]
        chunks = [c for c in np.array_split(X, min(len(X), self.n_chunks())) if len(c)]
        if self._dask:
            # pure=False: the same chunk may legitimately be evaluated twice (a re-visited
            # point), and Dask must not hand back a cached result keyed by the arguments.
            futures = [self.executor.submit(f, c, pure=False) for c in chunks]
            outs = self.executor.gather(futures)
        else:
            outs = [fut.result() for fut in [self.executor.submit(f, c) for c in chunks]]
        return [(len(c), o) for c, o in zip(chunks, outs, strict=True)]

    def close(self) -> None:
        """Close a Dask client made here from an address (nothing otherwise)."""
        if self._owned is not None:
            self._owned.close()
            self._owned = None


def _single_threaded_numba() -> None:
    # Each pool worker would otherwise start one numba thread per core: N workers x N threads
    # on N cores only adds contention.
    try:
        import numba

        numba.set_num_threads(1)
    except Exception:  # noqa: BLE001 - an optimisation only
        pass


def make_executor(spec: str | None):
    """Build an executor from a command-line spec.

    Parameters
    ----------
    spec : str, optional
        ``None``/``"none"``/``"inline"`` (in-process, all cores through the compiled
        loop), ``"processes[:N]"`` or ``"threads[:N]"`` (a local pool of N workers, default: the
        number of cores), ``"dask-local[:N]"`` (a ``distributed.LocalCluster`` of N single-thread
        worker processes started here), or a Dask scheduler address ``"tcp://host:port"``.

    Returns
    -------
    object
        ``(executor, closer)``: pass ``executor`` to ``minimize``, call ``closer()`` after.
    """
    if spec is None or spec in ("none", "inline", ""):
        return None, lambda: None
    name, _, count = spec.partition(":")
    if "://" in spec:
        client = _dask_client(spec)
        return client, client.close
    try:
        n = int(count) if count else (os.cpu_count() or 1)
    except ValueError:
        n = 0
    if n < 1:
        raise ValueError(f"executor {spec!r}: the worker count after ':' must be an integer >= 1")
    ex: Executor
    if name == "processes":
        ex = ProcessPoolExecutor(n, initializer=_single_threaded_numba)
        return ex, ex.shutdown
    if name == "threads":
        ex = ThreadPoolExecutor(n)
        return ex, ex.shutdown
    if name == "dask-local":
        try:
            from distributed import Client, LocalCluster
        except ImportError as exc:  # pragma: no cover
            raise ValueError("executor 'dask-local' needs dask[distributed]") from exc
        # One numba thread per worker process: N workers each starting one thread per core
        # oversubscribe the machine (measured: 2 workers on 2 cores, 26.6 episodes/s against
        # 35.6 in-process; benchmarks/bench_scaling.py). The variable must be in the workers'
        # environment from their start: a spawned worker re-imports the caller's main module,
        # which may import numba before the Nanny's ``env`` is applied.
        saved = os.environ.get("NUMBA_NUM_THREADS")
        os.environ["NUMBA_NUM_THREADS"] = "1"
        try:
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                   dashboard_address=None, env={"NUMBA_NUM_THREADS": "1"})
        finally:
            if saved is None:
                del os.environ["NUMBA_NUM_THREADS"]
            else:
                os.environ["NUMBA_NUM_THREADS"] = saved
        client = Client(cluster)

        def close() -> None:
            client.close()
            cluster.close()

        return client, close
    raise ValueError(f"executor must be 'none', 'processes[:N]', 'threads[:N]', "
                     f"'dask-local[:N]' or a Dask address 'tcp://host:port', got {spec!r}")


def map_jobs(fn, jobs: dict, executor: Any = None):
    """Run independent jobs, in this process or on an executor, as they finish.

    A study's cells (a tune and its judgement each) are independent: with an executor they are
    submitted at once and come back in the order they finish; in-process they run one after
    the other in the order given. Each job's result depends only on its arguments, never on
    where it ran.

    Parameters
    ----------
    fn : callable
        Called as ``fn(*args)`` for each job; picklable (a module-level function) when an
        executor runs it.
    jobs : dict
        Key -> tuple of arguments; the keys identify the results.
    executor : Any, optional
        ``None`` (in-process), a `concurrent.futures.Executor`, a Dask ``distributed.Client``
        or a Dask scheduler address (`BatchRunner`).

    Yields
    ------
    tuple
        ``(key, result)`` for each job, as it finishes.

    Raises
    ------
    ValueError
        ``executor`` is none of the above.
    Exception
        The first job that raised: the others are cancelled where the executor allows.
    """
    if executor is None:
        for key, args in jobs.items():
            yield key, fn(*args)
        return
    runner = BatchRunner(executor)
    try:
        if runner.kind == "dask":
            from distributed import as_completed as dask_completed

            futures = {runner.executor.submit(fn, *args, pure=False): key
                       for key, args in jobs.items()}
            done: Any = dask_completed(list(futures))
        else:
            from concurrent.futures import as_completed

            futures = {runner.executor.submit(fn, *args): key for key, args in jobs.items()}
            done = as_completed(list(futures))
        try:
            for fut in done:
                yield futures[fut], fut.result()
        except BaseException:
            for fut in futures:
                fut.cancel()
            raise
    finally:
        runner.close()
