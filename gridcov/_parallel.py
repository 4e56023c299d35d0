"""Row-chunked work on both cores with threads and nogil kernels.

Kernels here are plain ``@njit(nogil=True, cache=True)`` functions on a row range;
numba's ``parallel=True`` would defeat ``cache=True``. Chunks are fixed by
``config.REDUCTION_CHUNK_ROWS``, never by the number of threads, and partial results
are combined in chunk order: every result is the same on one core or many.
"""

from __future__ import annotations

import os
import threading
from concurrent.futures import ThreadPoolExecutor

from . import config

_lock = threading.Lock()
_pool: ThreadPoolExecutor | None = None
_pool_size = 0


def worker_count() -> int:
    """Threads used for chunked kernels: ``config.THREADS`` or the cores available."""
    if config.THREADS:
        return max(1, int(config.THREADS))
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def _executor() -> ThreadPoolExecutor:
    """The worker threads, as many as :func:`worker_count` says now (a change of
    ``config.THREADS`` takes effect at the next call)."""
    global _pool, _pool_size
    with _lock:
        wanted = worker_count()
        if _pool is None or _pool_size != wanted:
            if _pool is not None:
                _pool.shutdown(wait=False)
            _pool = ThreadPoolExecutor(max_workers=wanted, thread_name_prefix="gridcov")
            _pool_size = wanted
        return _pool


def row_chunks(n_rows: int, chunk_rows: int | None = None) -> list[tuple[int, int]]:
    """Fixed [start, stop) row ranges covering 0..n_rows."""
    step = max(1, int(chunk_rows or config.REDUCTION_CHUNK_ROWS))
    return [(start, min(start + step, n_rows)) for start in range(0, n_rows, step)]


def map_tasks(func, items, cells: int | None = None) -> list:
    """``[func(item) for item in items]``, on the worker threads when there is more than
    one item and more than one worker, and the work spans at least
    ``config.PARALLEL_MIN_CELLS`` cells when ``cells`` says how many (a hand-off costs
    tens of microseconds); results come back in order. The calling thread takes the
    first item itself, one hand-off fewer than waiting for the pool."""
    items = list(items)
    small = cells is not None and cells < config.PARALLEL_MIN_CELLS
    if len(items) <= 1 or small or worker_count() == 1 or threading.current_thread().name.startswith("gridcov"):
        return [func(item) for item in items]
    futures = [_executor().submit(func, item) for item in items[1:]]
    try:
        first = func(items[0])
    finally:
        rest = [f.result() for f in futures]   # never leave a task running on shared arrays
    return [first, *rest]


def map_chunks(func, chunks, cells: int | None = None) -> list:
    """Call ``func(start, stop)`` on every chunk (see ``map_tasks``)."""
    return map_tasks(lambda chunk: func(*chunk), chunks, cells)
