"""The Dask side of a sweep: connecting to a cluster and setting up its workers.

Imported only when a sweep has tasks to run, so that reading and checking sweep files
needs no Dask.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import os
import threading

from .errors import GridcovError, WaitTimeoutError

try:
    import dask
    import distributed
    from distributed.diagnostics.plugin import WorkerPlugin
except ImportError as exc:  # pragma: no cover - the sweep extra is not installed
    raise GridcovError("running a sweep needs Dask: pip install 'gridcov[sweep]' (dask[distributed], pyarrow)") \
        from exc

#: Seconds the scheduler has to answer the handshake (``--connect-timeout``).
CONNECT_TIMEOUT_S = 20.0


def check_scheduler(address: str, timeout: float = CONNECT_TIMEOUT_S) -> dict:
    """The identity of the Dask scheduler at ``address``, asked for within ``timeout``
    seconds, or one line saying what answered instead.

    ``distributed.Client`` bounds the TCP connection but not the handshake after it: a
    port that accepts and stays silent (a listener, an HTTP server, a dashboard) holds it
    for ever. Here the whole exchange (connect, handshake, identity) has one deadline,
    run on an event loop of its own in a thread, so it also works under a running loop
    (a notebook).
    """
    from distributed.comm import connect as comm_connect
    from distributed.security import Security

    async def identity():
        # the connection alone gets most of the time: an address nobody listens at is
        # told apart from one that accepts and stays silent
        comm = await comm_connect(address, timeout=0.8 * timeout, **Security().get_connection_args("client"))
        try:
            await comm.write({"op": "identity", "reply": True})
            return await comm.read()
        finally:
            await comm.close()

    outcome: dict = {}

    def ask():
        try:
            outcome["reply"] = asyncio.run(asyncio.wait_for(identity(), timeout))
        except BaseException as exc:  # handed to the caller's thread
            outcome["error"] = exc

    thread = threading.Thread(target=ask, name="gridcov-scheduler-handshake", daemon=True)
    thread.start()
    thread.join(timeout + 5.0)     # asyncio.wait_for ends it; the margin is for a loop that hangs
    where = f"--scheduler {address}"
    error = outcome.get("error")
    if thread.is_alive() or type(error) in (asyncio.TimeoutError, TimeoutError):
        raise WaitTimeoutError(f"{where}: no Dask scheduler answered the handshake within {timeout:g} s "
                               f"(something listens there, but not a Dask scheduler: an HTTP server or the "
                               f"dashboard port?); give the scheduler's address, e.g. tcp://host:8786, or a "
                               f"longer --connect-timeout") from None
    if error is not None:
        text = " ".join(str(error).split()) or type(error).__name__
        raise GridcovError(f"{where}: cannot reach a Dask scheduler there ({text})") from None
    reply = outcome.get("reply")
    kind = reply.get("type") if isinstance(reply, dict) else None
    if kind != "Scheduler":
        raise GridcovError(f"{where}: a Dask {kind or 'server'} answered, not a scheduler; give the "
                           f"scheduler's address")
    return reply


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
def connect(*, client=None, scheduler: str | None = None, workers: int | None = None,
            timeout: float = CONNECT_TIMEOUT_S):
    """Yield (client, description): the given client, a client of the scheduler at
    ``scheduler`` (which must answer within ``timeout`` seconds, see
    :func:`check_scheduler`), or one of a local cluster of ``workers`` single-threaded
    processes (one per core by default), closed afterwards."""
    if client is not None:
        client.register_plugin(GridcovWorker())
        yield client, f"the cluster at {client.scheduler.address}"
        return
    if scheduler is not None:
        check_scheduler(scheduler, timeout)
        try:
            remote = distributed.Client(scheduler, timeout=timeout)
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
