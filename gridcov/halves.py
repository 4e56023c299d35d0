"""Dijkstra partitions on two cores, with the same result as on one.

One map row near the middle becomes a wall for a while. The halves above and below it
are solved at once, each on its own thread from its own sites, in the one buffer: every
value is then the length of a real path, and only the edges through the wall row can
still lower anything. The row is opened and the queue runs once more from the two rows
beside it and the sites on it, relabelling ties as it goes (the incremental update's
argument; see gridcov.incremental). The row is chosen for speed alone (balanced halves,
few free cells); the result never depends on it.

Fresh partitions run on keys (distance and label in one int64, gridcov._kernels.keyed),
with the plain queue of gridcov._kernels.dijkstra taking over where distances outgrow
them; ``split_state`` and ``fresh_state`` give the plain queue's fixed-point (dist,
labels) either way.
"""

from __future__ import annotations

import time

import numpy as np

from . import config
from ._kernels import common, dijkstra, incremental, keyed
from ._parallel import map_tasks, worker_count
from .grid import GridMap


def split_state(grid: GridMap, cells: np.ndarray, shift: int, limit=dijkstra.UNREACHED):
    """The fixed-point (dist, labels) of a fresh Dijkstra partition of ``grid`` by sites
    in ``cells`` (see gridcov.partition.dijkstra_state), on two threads; ``limit``: the
    queue's cutoff (range-limited cells)."""
    bits = keyed.label_bits(len(cells))
    keys = split_keys(grid, cells, shift, bits, limit)
    if keys is None:   # distances outgrew the keys
        return plain_state(grid.free, cells, shift, limit)
    return unkeyed(grid, keys, bits)


def fresh_state(grid: GridMap, cells: np.ndarray, shift: int, limit=dijkstra.UNREACHED):
    """The fixed-point (dist, labels) of a fresh Dijkstra partition, on two threads
    where ``fresh_keys`` says."""
    keys = fresh_keys(grid, cells, shift, limit)
    if keys is None:   # distances outgrew the keys
        return plain_state(grid.free, cells, shift, limit)
    return unkeyed(grid, *keys)


def unkeyed(grid: GridMap, keys: np.ndarray, bits: int):
    """Keys split into fixed-point distances (in place) and labels, on both threads on
    large maps."""
    labels = np.empty(len(keys), dtype=np.int32)
    half = len(keys) // 2
    map_tasks(lambda span: keyed.split_keys(keys, labels, bits, *span), [(0, half), (half, len(keys))],
              grid.free_count)
    return keys, labels


def fresh_keys(grid: GridMap, cells: np.ndarray, shift: int, limit=dijkstra.UNREACHED):
    """(keys, label bits) of a fresh Dijkstra partition (see gridcov._kernels.keyed):
    on two threads on a map of at least ``config.SPLIT_MIN_CELLS`` free cells and 64
    rows when two cores are free, else on one; None when the distances outgrew the keys
    (or would: too many sites for the map's shift)."""
    bits = keyed.label_bits(len(cells))
    h, w = grid.shape
    if keyed.last_bucket(shift, bits) < 1:
        return None
    if h >= 64 and grid.free_count >= config.SPLIT_MIN_CELLS and worker_count() >= 2:
        keys = split_keys(grid, cells, shift, bits, limit)
        return None if keys is None else (keys, bits)
    keys = np.empty((h + 2) * (w + 2), dtype=np.int64)
    keyed.init_keys(grid.free, keys, 0, h + 2)
    placed = keyed.place_keys(keys, common.padded_index(cells[:, 0], cells[:, 1], w),
                              np.arange(len(cells), dtype=np.int32), shift, bits)
    if not keyed.run_keys(keys, w + 2, shift, bits, placed, keys[placed], False, max(4096, 16 * (h + w)), limit):
        return None
    return keys, bits


def split_keys(grid: GridMap, cells: np.ndarray, shift: int, bits: int, limit=dijkstra.UNREACHED):
    """The keys of a fresh partition (gridcov._kernels.keyed) as two halves on two
    threads and their join, or None when the distances outgrew the keys."""
    h, w = grid.shape
    pw = w + 2
    cut = cut_row(grid, cells)
    wall = cut + 1   # padded row
    keys = np.empty((h + 2) * pw, dtype=np.int64)
    keyed.init_keys(grid.free, keys, wall, wall + 1, wall)   # before either half reads it
    order = np.arange(len(cells), dtype=np.int32)
    sites = common.padded_index(cells[:, 0], cells[:, 1], w)

    def solve(half):
        start, stop, inside = half
        began = time.perf_counter()
        keyed.init_keys(grid.free, keys, start, stop)
        placed = keyed.place_keys(keys, sites[inside], order[inside], shift, bits)
        fits = keyed.run_keys(keys, pw, shift, bits, placed, keys[placed], False, max(4096, 8 * (h + w)), limit)
        return time.perf_counter() - began, fits

    halves = [(0, wall, cells[:, 0] < cut), (wall + 1, h + 2, cells[:, 0] > cut)]
    (top, top_fits), (bottom, bottom_fits) = map_tasks(solve, halves)   # the kernels release the GIL
    if not (top_fits and bottom_fits):
        return None
    learn_balance(grid, cut, (top, bottom))
    return keys if join(grid, keys, cells[cells[:, 0] == cut], order[cells[:, 0] == cut], wall, shift, bits,
                        limit) else None


def join(grid: GridMap, keys: np.ndarray, cut_sites: np.ndarray, cut_labels: np.ndarray, wall: int, shift: int,
         bits: int, limit) -> bool:
    """Open the wall (padded row ``wall``) and finish the partition, on both threads:
    the wall row's keys from the rows beside it (and the sites on it) on this thread,
    then each half from the wall row on its own thread, changing only its own rows
    (they read the other's rows only where that decides nothing: a step into them,
    which they may not take, and whether a cell is free, which never changes); again
    until the wall row keeps its keys. Every key is then as low as any step can make
    it, which is the one answer. False when the distances outgrew the keys."""
    h, w = grid.shape
    pw = w + 2
    row = slice(wall * pw, (wall + 1) * pw)
    dijkstra.open_row(grid.free, keys, wall)
    before = keys[row].copy()
    keyed.place_keys(keys, common.padded_index(cut_sites[:, 0], cut_sites[:, 1], w), cut_labels, shift, bits)
    areas = ([0, wall * pw], [(wall + 1) * pw, len(keys)])
    while True:
        beside = np.arange((wall - 1) * pw, (wall + 2) * pw)   # the wall row's own cells: the sites on it
        if not _queue(keys, beside, pw, shift, bits, limit, [wall * pw, (wall + 1) * pw]):
            return False
        changed = np.flatnonzero(keys[row] != before) + wall * pw
        if len(changed) == 0:
            return True
        if not all(map_tasks(lambda area: _queue(keys, changed, pw, shift, bits, limit, area), areas)):
            return False
        before = keys[row].copy()


def _queue(keys, cells, pw, shift, bits, limit, bounds) -> bool:
    """The keyed queue from those of ``cells`` that are reached (all settled before:
    relabelled ties spread), changing only cells in the flat range ``bounds``."""
    cells = cells[(keys[cells] >= 0) & (keys[cells] != dijkstra.UNREACHED)]
    seeds = np.empty(len(cells), dtype=np.int64)
    seed_keys = np.empty(len(cells), dtype=np.int64)
    incremental.sort_by_bucket(cells, keys, shift + bits, seeds, seed_keys)
    return keyed.run_keys(keys, pw, shift, bits, seeds, seed_keys, True, max(4096, 8 * pw), limit, bounds)


def plain_state(free: np.ndarray, cells: np.ndarray, shift: int, limit=dijkstra.UNREACHED,
                capacity: int | None = None):
    """The fixed-point (dist, labels) of a fresh partition by dijkstra.grow on one
    thread, for distances beyond the keys' reach; ``capacity``: the buckets' first length."""
    h, w = free.shape
    dist = np.empty((h + 2) * (w + 2), dtype=np.int64)
    labels = np.empty(len(dist), dtype=np.int32)
    dijkstra.init_padded(free, dist, labels, 0, h + 2)
    placed = dijkstra.place_sites(dist, labels, common.padded_index(cells[:, 0], cells[:, 1], w),
                                  np.arange(len(cells), dtype=np.int32))
    dijkstra.run_queue(dist, labels, w + 2, shift, placed, np.zeros(len(placed), dtype=np.int64), False,
                       np.zeros((2, 1)), np.zeros((1, 2)), False, capacity=capacity or max(4096, 16 * (h + w)),
                       limit=limit)
    return dist, labels


def cut_row(grid: GridMap, cells: np.ndarray) -> int:
    """The map row the split walls off: where the free cells above it are the share
    learnt for this map (half at first; see ``learn_balance``), moved within 1/32 of the
    rows to the row with the fewest free cells and no site (fewer paths cross a thin
    row, so the join redoes less)."""
    h = grid.shape[0]
    above = grid.memo("free_cells_above", lambda: np.cumsum(np.count_nonzero(grid.free, axis=1)))
    share = split_balance(grid)["share"]
    target = min(h - 2, max(1, int(np.searchsorted(above, share * above[-1]))))
    reach = max(1, h // 32)
    rows = np.arange(max(1, target - reach), min(h - 2, target + reach) + 1)
    in_row = above[rows] - above[rows - 1]
    site_rows = np.zeros(h, dtype=bool)
    site_rows[cells[:, 0]] = True
    has_site = site_rows[rows]
    # fewest free cells, then no site, then nearest to the target
    best = np.lexsort((np.abs(rows - target), has_site, in_row))[0]
    return int(rows[best])


def split_balance(grid: GridMap) -> dict:
    """The split's learnt share of free cells for the top half, kept with the map (a
    hint for speed only: the result never depends on it)."""
    return grid.memo("dijkstra_split", lambda: {"share": 0.5})


def learn_balance(grid: GridMap, cut: int, seconds) -> None:
    """Move the split's share of free cells toward equal times for the two halves: the
    next partition of this map (a Lloyd step, say) has its sites nearly where these were."""
    above = grid.memo("free_cells_above", lambda: np.cumsum(np.count_nonzero(grid.free, axis=1)))
    top, bottom = float(above[cut - 1]), float(above[-1] - above[cut])
    if min(top, bottom) <= 0 or min(seconds) <= 0:
        return
    per_top, per_bottom = seconds[0] / top, seconds[1] / bottom
    balanced = per_bottom / (per_top + per_bottom)
    balance = split_balance(grid)
    balance["share"] = min(0.75, max(0.25, 0.5 * balance["share"] + 0.5 * balanced))   # floats: np.clip is slow


__all__ = ["split_state", "fresh_state", "unkeyed", "fresh_keys", "split_keys", "join", "plain_state", "cut_row", "learn_balance", "split_balance"]
