"""How much memory a partition needs, checked against a budget before it is allocated.

What the estimate counts of :func:`gridcov.geodesic_voronoi`'s working memory, per cell
of the map (tests/test_large_maps.py holds it against measured peaks; README gives them):

* Dijkstra: 12 bytes (int64 fixed-point distance, turned into float64 metres in place,
  and int32 labels), plus bucket queues of a few megabytes.
* Fast marching: 14 bytes (float64 travel time, int32 labels, uint8 state and a
  one-byte mask at the end), plus bucket queues.
* Any-angle: 21 bytes (float64 distance, turned into metres in place, int32 labels and
  pivots, a uint8 of flags and an int32 corner id), plus 37 bytes per pivot (each site
  and each convex obstacle corner: position, value, label, parent, first corner, state;
  58 when the map is split over two cores, which needs a second copy of the written
  ones), plus bucket queues of a few megabytes (two at once when split). The corners
  are counted on the map (once; cached) before anything is allocated. The partition
  keeps each cell's pivot and the pivots' positions and parents (4 bytes per cell, 20
  per pivot): they give the robots' exact paths.
* ``first_waypoints=True``: 16 bytes more (two float64 coordinates per cell); the
  any-angle engine makes them after its flood, in the room its queues, flags and corner
  ids leave (32 bytes per cell then, if more than the flood's).
* The density: 8 bytes (float64) unless it is already made for this map (the uniform
  density is cached per map; an array returned by ``gridcov.density`` is not copied).
  A callable density is evaluated on two float64 arrays of cell coordinates: 24 bytes
  more while it runs, plus whatever the callable itself allocates.
* ``snap=True``, the first time on a map: 33 bytes while the nearest free cell of every
  cell is found (an exact Euclidean distance transform), of which 8 stay cached on the
  map. Counted whenever snap is asked for, as whether a site needs it is not yet known.

Arrays are padded by one cell on every side. The partition's distances and labels stay
allocated for as long as the :class:`~gridcov.partition.Partition` lives.
"""

from __future__ import annotations

import os

from . import config
from ._parallel import worker_count
from .errors import InputError, MemoryLimitError, describe

KERNEL_BYTES_PER_CELL = {"dijkstra": 12, "fmm": 14, "anyangle": 17}
WAYPOINT_BYTES_PER_CELL = 16
DENSITY_BYTES_PER_CELL = 8
CALLABLE_DENSITY_BYTES_PER_CELL = 24  # cell-centre x and y grids, and the callable's output
SNAP_BYTES_PER_CELL, SNAP_CACHED_BYTES_PER_CELL = 33, 8
DEFAULT_BUDGET_FRACTION = 0.75
# The bucket queues as first allocated (int32 entries; int64 beyond 2**31 cells).
_BUCKET_ENTRIES = {"dijkstra": lambda h, w: 4 * (max(4096, 16 * (h + w)) + 8),
                   "fmm": lambda h, w: 16 * (max(4096, 4 * (h + w)) + 8)}


def physical_memory() -> int | None:
    """Bytes of memory this process may use: the machine's RAM, or the control group's
    limit when that is lower (containers, batch schedulers). None when unknown."""
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, ValueError, OSError):
        total = None
    for limit_file in ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes"):
        try:
            with open(limit_file) as fh:
                text = fh.read().strip()
        except OSError:
            continue
        if text.isdigit():
            limit = int(text)
            total = limit if total is None else min(total, limit)
        break
    return total


def memory_budget() -> int | None:
    """The budget in bytes: ``config.MEMORY_BUDGET``, or by default 75 % of
    :func:`physical_memory`. None when there is no budget (unknown memory, or
    ``config.MEMORY_BUDGET = 0`` to turn the check off)."""
    budget = config.MEMORY_BUDGET
    if budget is None:
        total = physical_memory()
        return None if total is None else int(total * DEFAULT_BUDGET_FRACTION)
    if isinstance(budget, bool) or not isinstance(budget, int) or budget < 0:
        raise InputError(f"gridcov.config.MEMORY_BUDGET: expected a number of bytes (an integer >= 0; "
                         f"0 turns the check off) or None, got {describe(budget)}")
    return budget or None


def partition_bytes(grid, method: str, density, first_waypoints: bool, snap: bool = False,
                    weighted: bool = False, n_sites: int = 0) -> int:
    """Peak bytes :func:`gridcov.geodesic_voronoi` allocates for these arguments: the
    largest of its three phases (density, snapping, kernels), each on top of what the
    phases before it keep. ``weighted``: weighted cells (see gridcov.weighted), whose
    ``n_sites`` any-angle sites keep a pivot per cell each."""
    from .density import is_prepared

    h, w = grid.shape
    cells = (h + 2) * (w + 2)
    if method == "anyangle":
        from . import anyangle

        # sites add 37 bytes each; the waypoints come after the flood's queues are gone
        kernel = anyangle.working_bytes(h, w, anyangle.count_corners(grid), 0, first_waypoints)
    else:
        kernel = cells * (KERNEL_BYTES_PER_CELL[method] + (WAYPOINT_BYTES_PER_CELL if first_waypoints else 0))
        kernel += _BUCKET_ENTRIES[method](h, w) * (4 if cells < 2 ** 31 else 8)
    if weighted:
        kernel += cells * weighted_bytes_per_cell(method, first_waypoints)
        if method == "anyangle":
            kernel += cells * 4 * n_sites
    field = making_field = 0
    if not is_prepared(grid, density):
        field = h * w * DENSITY_BYTES_PER_CELL
        making_field = field + (h * w * CALLABLE_DENSITY_BYTES_PER_CELL if callable(density) else 0)
    snapping = snapped = 0
    if snap and not grid.memoized("nearest_free"):
        snapping, snapped = h * w * SNAP_BYTES_PER_CELL, h * w * SNAP_CACHED_BYTES_PER_CELL
    return max(making_field, field + snapping, field + snapped + kernel)


def weighted_bytes_per_cell(method: str, first_waypoints: bool) -> int:
    """Working bytes per cell of weighted cells besides the plain partition's (see
    gridcov.weighted): fronts in two groups on two cores."""
    groups = 2 if worker_count() >= 2 else 1
    if method == "dijkstra":
        # per group: incumbent label, distance and key, front distance, seen flag, touched list
        per_group = 4 + 8 + 8 + 8 + 1 + 8 + (32 if first_waypoints else 0)
        return 8 + groups * per_group
    # per march in flight (one per core): travel time, labels, state; plus the argmin
    return groups * (14 + (16 if first_waypoints else 0)) + 20 + (16 if first_waypoints else 0)


def check_partition_memory(grid, method: str, density, first_waypoints: bool, snap: bool = False,
                           weighted: bool = False, n_sites: int = 0) -> None:
    """Raise :class:`MemoryLimitError` when the partition would exceed the budget."""
    budget = memory_budget()
    if budget is None:
        return
    needed = partition_bytes(grid, method, density, first_waypoints, snap, weighted, n_sites)
    if needed <= budget:
        return
    h, w = grid.shape
    where = ("gridcov.config.MEMORY_BUDGET" if config.MEMORY_BUDGET is not None else
             f"{DEFAULT_BUDGET_FRACTION:.0%} of the {_size(physical_memory())} this process may use")
    extra = " with first waypoints" if first_waypoints else ""
    raise MemoryLimitError(
        f"geodesic_voronoi: a {method} partition{extra} of the {h} x {w} map ({h * w} cells) needs "
        f"about {_size(needed)} ({needed / (h * w):.0f} bytes per cell), more than the memory "
        f"budget of {_size(budget)} ({where}); set gridcov.config.MEMORY_BUDGET to a larger number "
        f"of bytes (0 turns the check off), or use a coarser map")


def _size(n: int | None) -> str:
    if n is None:
        return "unknown memory"
    for unit, scale in (("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= scale:
            return f"{n / scale:.1f} {unit}"
    return f"{n} bytes"


__all__ = ["physical_memory", "memory_budget", "partition_bytes", "check_partition_memory"]
