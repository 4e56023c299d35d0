"""Dijkstra partitions on two cores, with the same result as on one (see
:func:`split_state`)."""

from __future__ import annotations

import numpy as np

from ._kernels import common, dijkstra, incremental
from ._parallel import map_tasks
from .grid import GridMap


def split_state(grid: GridMap, cells: np.ndarray, shift: int, limit=dijkstra.UNREACHED):
    """The fixed-point (dist, labels) of a fresh Dijkstra partition of ``grid`` by sites
    in ``cells`` (see gridcov.partition.dijkstra_state), on two threads; ``limit``: the
    queue's cutoff (range-limited cells).

    The rows are cut in two halves. Each half is solved on its own thread from its own
    sites, the other half being a wall, in one buffer laid out as padded top half,
    shared wall row, padded bottom half. Every value is then the length of a real path,
    and only the edges across the cut can still lower anything: the bottom half is
    moved up over the wall row and the queue runs once more from the two rows beside
    the cut, relabelling ties as it goes (the incremental update's argument).
    """
    h, w = grid.shape
    pw = w + 2
    m = h // 2
    dist_buf = np.empty((h + 3) * pw, dtype=np.int64)
    labels_buf = np.empty((h + 3) * pw, dtype=np.int32)
    halves = []
    for rows, offset in ((slice(0, m), 0), (slice(m, h), (m + 1) * pw)):
        n_rows = rows.stop - rows.start
        size = (n_rows + 2) * pw
        inside = (cells[:, 0] >= rows.start) & (cells[:, 0] < rows.stop)
        halves.append((grid.free[rows], dist_buf[offset:offset + size], labels_buf[offset:offset + size],
                       common.padded_index(cells[inside, 0] - rows.start, cells[inside, 1], w),
                       np.flatnonzero(inside).astype(np.int32), n_rows))

    def solve(half):
        free, dist, labels, seeds, seed_labels, n_rows = half
        dijkstra.init_padded(free, dist, labels, 0, n_rows + 2)
        placed = dijkstra.place_sites(dist, labels, seeds, seed_labels)
        dijkstra.run_queue(dist, labels, pw, shift, placed, np.zeros(len(placed), dtype=np.int64),
                           False, np.zeros((2, 1)), np.zeros((1, 2)), False,
                           capacity=max(4096, 8 * (n_rows + w)), limit=limit)

    map_tasks(solve, halves)   # the kernels release the GIL
    # drop the wall row: the bottom half's rows move up by one, row by row in order (an
    # overlapping slice assignment would copy the whole half to a temporary first)
    for buf in (dist_buf, labels_buf):
        rows = buf.reshape(h + 3, pw)
        for r in range(m + 1, h + 2):
            rows[r] = rows[r + 1]
    dist = dist_buf[:(h + 2) * pw]
    labels = labels_buf[:(h + 2) * pw]
    # the queue again from the two rows beside the cut (unpadded rows m - 1 and m)
    band = np.arange(m * pw, (m + 2) * pw)
    band = band[labels[band] >= 0]
    seeds = np.empty(len(band), dtype=np.int64)
    keys = np.empty(len(band), dtype=np.int64)
    incremental.sort_by_bucket(band, dist, shift, seeds, keys)
    dijkstra.run_queue(dist, labels, pw, shift, seeds, keys, True, np.zeros((2, 1)),
                       np.zeros((1, 2)), False, capacity=max(4096, 16 * (h + w)), limit=limit)
    return dist, labels


__all__ = ["split_state"]
