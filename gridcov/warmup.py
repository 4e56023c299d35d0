"""Compile gridcov's kernels into numba's on-disk cache before they are first needed.

numba compiles a kernel the first time it is called with new argument types and, with
``cache=True``, keeps the machine code on disk (in ``__pycache__`` beside the sources,
or under ``NUMBA_CACHE_DIR``); later processes load it in a fraction of a second. A
fresh installation has no cache, so its first command pays for compiling every kernel
it calls (several seconds). ``gridcov compile`` (run by README's set-up command) pays
that once, at install time: it runs small workloads through the public API, split
between processes on the machine's cores so that they compile at once, and every
later command starts from the cache. The workloads call what the commands call, with
the same argument types, so the cache they leave is the one the commands look for.
"""

from __future__ import annotations

import os
import time
from concurrent.futures import ProcessPoolExecutor


def _small_world():
    from . import synthetic

    grid = synthetic.office(6.4, 4.0, 0.1)
    return grid.largest_component()


def _partitions():
    """Both engines, both orders, with and without first waypoints, their derived
    quantities, and the two-core split of each on a map of 64 rows or more."""
    import gridcov
    from gridcov import config

    grid = _small_world()
    sites = gridcov.start_positions(grid, 5, "random", seed=1)
    phi = gridcov.density.gaussian_mixture(grid, sites[:2], sigma=1.0, baseline=0.1)
    saved = config.SPLIT_MIN_CELLS, config.FMM_SPLIT_MIN_CELLS
    try:
        for split in (False, True):
            config.SPLIT_MIN_CELLS = config.FMM_SPLIT_MIN_CELLS = 0 if split else 1 << 62
            for method, order in (("dijkstra", 2), ("fmm", 1), ("fmm", 2)):
                for waypoints in (False, True):
                    for density in (None, phi):
                        part = gridcov.geodesic_voronoi(grid, sites, method=method, order=order, density=density,
                                                        first_waypoints=waypoints)
                        part.centroids, part.neighbors, part.cost, part.bounding_boxes, part.empty_sites
    finally:
        config.SPLIT_MIN_CELLS, config.FMM_SPLIT_MIN_CELLS = saved


def _control():
    """The controller: incremental and fresh partitions, both centroid laws, goals
    projected into non-convex cells, motion, sensing, a whole Lloyd run."""
    import gridcov
    from gridcov import synthetic

    grid = synthetic.u_passage(0.1)
    start = gridcov.start_positions(grid, 4, "corner")
    phi = gridcov.density.gaussian_mixture(grid, start[:1], sigma=1.0, baseline=0.1)
    for method in ("dijkstra", "fmm"):
        for law in ("projected", "geodesic"):
            for density in (None, phi):
                team = gridcov.Coverage(grid, start, density=density, method=method, centroid=law, max_speed=0.5)
                for _ in range(3):
                    team.step()
    gridcov.lloyd(grid, start, max_speed=0.5, iterations=4)
    gridcov.lloyd(grid, start, iterations=2)      # jumps to the goals (no speed limit)
    part = gridcov.geodesic_voronoi(grid, start)
    sensing = gridcov.Sensing(radius=1.0)
    sensing.detection(part), sensing.covered_fraction(part)


def _deploy():
    """Near-optimal deployment and the distributed agents."""
    import gridcov
    from gridcov import distributed

    grid = _small_world()
    start = gridcov.start_positions(grid, 4, "corner")
    gridcov.deploy(grid, start, starts=1, budget_steps=200, relocation_rounds=2)
    distributed.run(grid, start, iterations=2, max_speed=0.5)


WORKLOADS = (_partitions, _control, _deploy)


def _run(index: int) -> float:
    t0 = time.perf_counter()
    WORKLOADS[index]()
    return time.perf_counter() - t0


def compile_kernels(processes: int | None = None) -> float:
    """Run the workloads in ``processes`` worker processes (default: one per core, at
    most one per workload) so that numba compiles and caches every kernel they call;
    returns the wall seconds."""
    from ._parallel import worker_count

    processes = max(1, min(len(WORKLOADS), processes or worker_count()))
    t0 = time.perf_counter()
    if processes == 1:
        for index in range(len(WORKLOADS)):
            _run(index)
    else:
        import multiprocessing

        with ProcessPoolExecutor(processes, mp_context=multiprocessing.get_context("spawn")) as pool:
            list(pool.map(_run, range(len(WORKLOADS))))
    return time.perf_counter() - t0


def cache_location() -> str:
    """Where numba keeps the kernels' cache."""
    from numba.core.config import CACHE_DIR

    if CACHE_DIR:
        return CACHE_DIR
    from ._kernels import dijkstra

    return os.path.join(os.path.dirname(dijkstra.__file__), "__pycache__")


__all__ = ["compile_kernels", "cache_location", "WORKLOADS"]
