"""Where a sweep's chunks run: in this process (default) or on a Dask cluster.

An executor maps `jaxbez.sweep._work.run_chunk` over the pending chunks and
yields ``(chunk, columns)`` as chunks finish; the engine writes each one. Results do
not depend on where a chunk ran: a chunk's scenarios come from the spec alone and a
scenario's result from its data and the solver config (``jaxbez.solve``).

Dask (``jaxbez[distributed]``) rather than Ray: it is pure Python and pip-installable
everywhere jaxbez runs, a ``LocalCluster`` needs no services (so the tests start and
stop one), the same ``Client(address)`` reaches a cluster started by
``dask scheduler``/``dask worker``, dask-jobqueue (SLURM, PBS, SGE) or Kubernetes, and
its scheduler re-runs the tasks of a worker that dies (``retries`` covers tasks that
raise). Each worker process keeps JAX's compiled solver between chunks.
"""

from __future__ import annotations

import contextlib
import logging
import uuid
from collections.abc import Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, wait

from jaxbez._cache import compilation_cache_directory
from jaxbez._threads import Executor
from jaxbez.sweep._spec import SweepSpec
from jaxbez.sweep._work import run_chunk

__all__ = ["EXECUTORS", "DaskExecutor", "LocalExecutor", "make_executor"]

EXECUTORS = ("local", "dask")


class LocalExecutor(contextlib.AbstractContextManager):
    """Runs chunks in this process, ``concurrent`` at a time on threads (one compiled solve).

    ``jaxbez.solve`` runs its lane groups on one thread per CPU; at the end of a chunk
    fewer groups are occupied and cores idle, so a second chunk in flight fills the
    tail. Results do not depend on it (a scenario's result depends on its data and the
    config only). At most ``concurrent`` chunks are computed or waiting at once, which
    bounds the memory; a stop request lets no new chunk start. ``progress(chunk,
    scenarios)``, if given to `map`, is called as a chunk's scenarios finish.

    Args:
        concurrent: chunks in flight (default 2; 1 runs them one after another).
    """

    def __init__(self, *, concurrent: int = 2):
        if isinstance(concurrent, bool) or not isinstance(concurrent, int) or concurrent < 1:
            raise ValueError(f"concurrent must be an int >= 1; got {concurrent!r}.")
        self.concurrent = concurrent

    def map(
        self, spec: SweepSpec, chunks: Iterable[int], progress=None
    ) -> Iterator[tuple[int, dict]]:
        # `chunks` is read lazily: a chunk starts only once the caller has taken a
        # result, and an iterator that ends (a stop request) lets the ones in flight
        # finish. jaxbez's executor: daemon threads, so a stop at once does not wait.
        todo = iter(chunks)
        running: dict[Future, int] = {}
        with Executor(self.concurrent, name="jaxbez-sweep-chunk") as threads:
            while True:
                while len(running) < self.concurrent:
                    chunk = next(todo, None)
                    if chunk is None:
                        break
                    running[threads.submit(run_chunk, spec, chunk, progress)] = chunk
                if not running:
                    return
                done, _ = wait(running, return_when=FIRST_COMPLETED)
                for future in sorted(done, key=running.get):
                    yield running.pop(future), future.result()

    def __exit__(self, *exc):
        return None


class DaskExecutor(contextlib.AbstractContextManager):
    """Runs chunks as tasks of a Dask cluster: a new ``LocalCluster`` or ``address``.

    Args:
        address: a scheduler address (``tcp://host:8786``); ``None`` starts a
            ``LocalCluster`` of ``workers`` processes on this machine, closed on exit.
        workers: worker processes of the local cluster (default 2).
        retries: re-runs of a chunk whose task raised (a dead worker's tasks are
            re-run by the scheduler in any case).
        in_flight: chunks submitted at once per worker (bounds the driver's memory).
    """

    def __init__(self, *, address=None, workers=None, retries=2, in_flight=2):
        try:
            import distributed
        except ImportError as error:  # pragma: no cover - depends on the install
            raise ImportError(
                "the dask executor needs dask.distributed: pip install 'jaxbez[distributed]'"
            ) from error
        if address is None:
            self._cluster = distributed.LocalCluster(
                n_workers=2 if workers is None else int(workers),
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                silence_logs=logging.ERROR,
            )
            self._client = distributed.Client(self._cluster)
        else:
            self._cluster = None
            self._client = distributed.Client(address)
        self._retries, self._in_flight = retries, in_flight
        self._token = uuid.uuid4().hex[:8]

    @property
    def client(self):
        """The ``distributed.Client``."""
        return self._client

    def map(self, spec: SweepSpec, chunks: Iterable[int]) -> Iterator[tuple[int, dict]]:
        # `chunks` is read lazily, as chunks finish: an iterator that ends (a stop
        # request) lets the ones in flight finish.
        from distributed import as_completed

        pending = iter(chunks)
        width = max(1, self._in_flight * len(self._client.scheduler_info()["workers"]))

        cache = compilation_cache_directory()  # the workers keep their compilations there too

        def submit(chunk):
            return self._client.submit(
                run_chunk,
                spec,
                chunk,
                None,
                None if cache is None else str(cache),
                key=f"jaxbez-chunk-{chunk}-{self._token}",
                retries=self._retries,
                pure=False,
            )

        futures = {}
        for chunk in pending:
            futures[submit(chunk)] = chunk
            if len(futures) >= width:
                break
        queue = as_completed(list(futures))
        for future in queue:
            chunk = futures.pop(future)
            columns = future.result()
            future.release()
            nxt = next(pending, None)
            if nxt is not None:
                new = submit(nxt)
                futures[new] = nxt
                queue.add(new)
            yield chunk, columns

    def __exit__(self, *exc):
        self._client.close()
        if self._cluster is not None:
            self._cluster.close()
        return None


def make_executor(name: str = "local", *, address=None, workers=None):
    """The executor called ``name`` (``"local"`` or ``"dask"``)."""
    if name not in EXECUTORS:
        raise ValueError(f"executor must be one of {EXECUTORS}; got {name!r}.")
    if name == "local":
        if address is not None or workers is not None:
            raise ValueError("the local executor takes no address or workers; use 'dask'.")
        return LocalExecutor()
    return DaskExecutor(address=address, workers=workers)
