"""Cells on a window of the map around one robot, bit for bit as on the whole map.

A robot that needs only what lies within some distance of it (its range-limited cell, the
detection value its move can change) grows its cells on a square window of the map from
the robots it knows in that window, with the whole map's fixed-point arithmetic (see
gridcov._kernels.dijkstra), so that wherever no robot outside the window and no path
leaving it can matter, the window's distances and labels are the whole map's to the bit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._kernels import dijkstra
from .partition import grow_cells


@dataclass(frozen=True)
class Window:
    """Rows [row0, row1) and columns [col0, col1) of the map, and which of the known
    robots stand in it (``seeds``, indices into the known robots, in their order)."""

    row0: int
    row1: int
    col0: int
    col1: int
    seeds: np.ndarray
    me: int                    # the robot's index among the seeds (its label in the window)

    @property
    def shape(self) -> tuple[int, int]:
        return (self.row1 - self.row0, self.col1 - self.col0)


def around(grid, cells: np.ndarray, mine: int, reach: int) -> Window:
    """The window of ``reach`` cells each way around robot ``mine`` (cut at the map's
    edge); ``cells`` are the known robots' (row, col), in id order."""
    h, w = grid.shape
    r, c = cells[mine]
    r0, r1 = max(0, r - reach), min(h, r + reach + 1)
    c0, c1 = max(0, c - reach), min(w, c + reach + 1)
    inside = (cells[:, 0] >= r0) & (cells[:, 0] < r1) & (cells[:, 1] >= c0) & (cells[:, 1] < c1)
    seeds = np.flatnonzero(inside)
    return Window(int(r0), int(r1), int(c0), int(c1), seeds, int(np.flatnonzero(seeds == mine)[0]))


def grow(grid, win: Window, cells: np.ndarray, site_rc: np.ndarray, limit_m: float, want_waypoints: bool = False):
    """Multi-source Dijkstra on the window from the robots at ``cells`` (window seeds
    only; pass the known robots' cells, or the same with one moved), fronts stopped at
    ``limit_m`` metres. Returns flat padded (labels, distances in metres, waypoints)."""
    shift = dijkstra.fixed_point_shift(grid.free_count)
    free = np.ascontiguousarray(grid.free[win.row0:win.row1, win.col0:win.col1])
    labels, dist, first = grow_cells(free, cells[win.seeds] - [win.row0, win.col0], site_rc[win.seeds], shift,
                                     want_waypoints, win.row0, win.col0,
                                     limit=dijkstra.cutoff(limit_m, grid.resolution, shift))
    dijkstra.finalize_distance(dist, labels, grid.resolution, shift, 0, len(dist))
    return labels, dist.view(np.float64), first


__all__ = ["Window", "around", "grow"]
