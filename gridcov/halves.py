"""Dijkstra partitions on two cores, with the same result as on one.

One map row near the middle becomes a wall for a while. The halves above and below it
are solved at once, each on its own thread from its own sites, in the one buffer: every
value is then the length of a real path, and only the edges through the wall row can
still lower anything. The row is opened and the queue runs once more from the two rows
beside it and the sites on it, relabelling ties as it goes (the incremental update's
argument; see gridcov.incremental). The row is chosen for speed alone (balanced halves,
few free cells); the result never depends on it.
"""

from __future__ import annotations

import time

import numpy as np

from ._kernels import common, dijkstra, incremental
from ._parallel import map_tasks
from .grid import GridMap


def split_state(grid: GridMap, cells: np.ndarray, shift: int, limit=dijkstra.UNREACHED):
    """The fixed-point (dist, labels) of a fresh Dijkstra partition of ``grid`` by sites
    in ``cells`` (see gridcov.partition.dijkstra_state), on two threads; ``limit``: the
    queue's cutoff (range-limited cells)."""
    h, w = grid.shape
    pw = w + 2
    cut = cut_row(grid, cells)
    wall = cut + 1   # padded row
    dist = np.empty((h + 2) * pw, dtype=np.int64)
    labels = np.empty((h + 2) * pw, dtype=np.int32)
    dijkstra.init_padded(grid.free, dist, labels, wall, wall + 1, wall)   # before either half reads it
    order = np.arange(len(cells), dtype=np.int32)

    def solve(half):
        start, stop, inside = half
        began = time.perf_counter()
        dijkstra.init_padded(grid.free, dist, labels, start, stop)
        placed = dijkstra.place_sites(dist, labels, common.padded_index(cells[inside, 0], cells[inside, 1], w),
                                      order[inside])
        dijkstra.run_queue(dist, labels, pw, shift, placed, np.zeros(len(placed), dtype=np.int64), False,
                           np.zeros((2, 1)), np.zeros((1, 2)), False, capacity=max(4096, 8 * (h + w)), limit=limit)
        return time.perf_counter() - began

    halves = [(0, wall, cells[:, 0] < cut), (wall + 1, h + 2, cells[:, 0] > cut)]
    seconds = map_tasks(solve, halves)   # the kernels release the GIL
    learn_balance(grid, cut, seconds)
    dijkstra.open_row(grid.free, dist, wall)
    on_cut = cells[:, 0] == cut
    placed = dijkstra.place_sites(dist, labels, common.padded_index(cells[on_cut, 0], cells[on_cut, 1], w),
                                  order[on_cut])
    band = np.arange((wall - 1) * pw, (wall + 2) * pw)
    band = np.concatenate([placed, band[labels[band] >= 0]])
    seeds = np.empty(len(band), dtype=np.int64)
    keys = np.empty(len(band), dtype=np.int64)
    incremental.sort_by_bucket(band, dist, shift, seeds, keys)
    dijkstra.run_queue(dist, labels, pw, shift, seeds, keys, True, np.zeros((2, 1)),
                       np.zeros((1, 2)), False, capacity=max(4096, 16 * (h + w)), limit=limit)
    return dist, labels


def cut_row(grid: GridMap, cells: np.ndarray) -> int:
    """The map row the split walls off: where the free cells above it are the share
    learnt for this map (half at first; see ``learn_balance``), moved within 1/32 of the
    rows to the row with the fewest free cells and no site (fewer paths cross a thin
    row, so the join redoes less)."""
    h = grid.shape[0]
    above = grid.memo("free_cells_above", lambda: np.cumsum(np.count_nonzero(grid.free, axis=1)))
    share = split_balance(grid)["share"]
    target = int(np.clip(np.searchsorted(above, share * above[-1]), 1, h - 2))
    reach = max(1, h // 32)
    rows = np.arange(max(1, target - reach), min(h - 2, target + reach) + 1)
    in_row = np.diff(above, prepend=0)[rows]
    has_site = np.isin(rows, cells[:, 0])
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
    balance["share"] = float(np.clip(0.5 * balance["share"] + 0.5 * balanced, 0.25, 0.75))


__all__ = ["split_state", "cut_row", "learn_balance", "split_balance"]
