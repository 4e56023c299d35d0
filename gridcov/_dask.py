"""The Dask side of a sweep: connecting to a cluster and setting up its workers.

Imported only when a sweep has tasks to run, so that reading and checking sweep files
needs no Dask.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import os

from .errors import GridcovError

try:
    import dask
    import distributed
    from distributed.diagnostics.plugin import WorkerPlugin
except ImportError as exc:  # pragma: no cover - the sweep extra is not installed
    raise GridcovError("running a sweep needs Dask: pip install 'gridcov[sweep]' (dask[distributed], pyarrow)") \
        from exc

CONNECT_TIMEOUT_S = 20


def _warm_up() -> None:
    """Load the kernels a task uses (numba's on-disk cache, compiled on first use)."""
    from . import Sensing, lloyd, synthetic

    grid = synthetic.empty_square(2.0, resolution=0.1)
    for method, start in (("dijkstra", "random"), ("fmm", "kmeans++"), ("dijkstra", "farthest")):
        lloyd(grid, start, robots=3, iterations=2, method=method, max_speed=1.0, sensing=Sensing(0.5))
    lloyd(grid, "corner", robots=3, iterations=2, centroid="geodesic", max_speed=1.0)


class GridcovWorker(WorkerPlugin):
    """Each task on one thread (``gridcov.config.THREADS = 1``; the cluster gives the
    parallelism) and the kernels loaded before the first task, so that a task's wall time
    is its own. Numba's cache stays where it is (``__pycache__``), shared by the workers."""

    name = "gridcov-sweep"

    async def setup(self, worker) -> None:
        from . import config

        config.THREADS = 1
        await asyncio.get_running_loop().run_in_executor(None, _warm_up)


def local_workers() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


@contextlib.contextmanager
def connect(*, client=None, scheduler: str | None = None, workers: int | None = None):
    """Yield (client, description): the given client, a client of the scheduler at
    ``scheduler``, or one of a local cluster of ``workers`` single-threaded processes
    (one per core by default), closed afterwards."""
    if client is not None:
        client.register_plugin(GridcovWorker())
        yield client, f"the cluster at {client.scheduler.address}"
        return
    if scheduler is not None:
        try:
            remote = distributed.Client(scheduler, timeout=CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError, ValueError) as exc:
            raise GridcovError(f"--scheduler {scheduler}: cannot reach a Dask scheduler there "
                               f"({' '.join(str(exc).split())})") from None
        try:
            remote.register_plugin(GridcovWorker())
            yield remote, f"the cluster at {scheduler}"
        finally:
            remote.close()
        return
    n = workers or local_workers()
    # Dask sets MALLOC_TRIM_THRESHOLD_ in its workers to hand freed memory back to the OS at
    # once; that also pins glibc's mmap threshold, and a partition's arrays are then mapped
    # and faulted in afresh at every step: 25-40 % slower runs, for memory a task frees anyway
    with dask.config.set({"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None}):
        cluster = distributed.LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                           dashboard_address=":0", silence_logs=logging.ERROR)
    try:
        with distributed.Client(cluster) as local:
            local.register_plugin(GridcovWorker())
            yield local, f"a local cluster of {n} worker{'s' if n != 1 else ''}"
    finally:
        cluster.close()
