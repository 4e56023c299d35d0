"""World metres and cell coordinates, a point at a time, for kernels.

The arithmetic is :class:`gridcov.GridMap`'s (``world_to_cell``, ``world_to_grid``,
``grid_to_world``) operation for operation, so a kernel converting a point gets the bits
the array methods give. ``h`` is the map's row count, ``(ox, oy)`` its origin, ``res``
its resolution.
"""

from __future__ import annotations

import numba as nb
import numpy as np

#: Cell indices beyond this are outside any map; clamping to it keeps the float -> int64
#: cast defined for points far away.
FAR_CELL = float(2 ** 62)


@nb.njit(cache=True, nogil=True, inline="always")
def cell_of(x, y, ox, oy, res, h):
    """(row, col) of the cell holding the finite world point (x, y): GridMap.world_to_cell."""
    col = np.floor((x - ox) / res)
    row = h - 1 - np.floor((y - oy) / res)
    return int(min(max(row, -FAR_CELL), FAR_CELL)), int(min(max(col, -FAR_CELL), FAR_CELL))


@nb.njit(cache=True, nogil=True, inline="always")
def grid_of(x, y, ox, oy, res, h):
    """Continuous grid (row, col) of a world point: GridMap.world_to_grid."""
    return (h - 0.5) - (y - oy) / res, (x - ox) / res - 0.5


@nb.njit(cache=True, nogil=True, inline="always")
def world_of(r, c, ox, oy, res, h):
    """World (x, y) of continuous grid coordinates (or a cell's centre): GridMap.grid_to_world."""
    return ox + (c + 0.5) * res, oy + (h - 0.5 - r) * res


@nb.njit(cache=True, nogil=True)
def world_to_cells(pts, ox, oy, res, h, cells):
    """Write the cells of the (N, 2) world points ``pts`` into ``cells``; False (and
    ``cells`` partly written) when a coordinate is not finite."""
    for i in range(pts.shape[0]):
        x = pts[i, 0]
        y = pts[i, 1]
        if not (np.isfinite(x) and np.isfinite(y)):
            return False
        cells[i, 0], cells[i, 1] = cell_of(x, y, ox, oy, res, h)
    return True


@nb.njit(cache=True, nogil=True)
def locate_free(pts, ox, oy, res, free, cells):
    """world_to_cells on the map of ``free`` (H, W): True when every point is finite and
    lies in a free cell of the map, else False (then ``cells`` is partly written)."""
    h, w = free.shape
    for i in range(pts.shape[0]):
        x = pts[i, 0]
        y = pts[i, 1]
        if not (np.isfinite(x) and np.isfinite(y)):
            return False
        r, c = cell_of(x, y, ox, oy, res, h)
        cells[i, 0] = r
        cells[i, 1] = c
        if r < 0 or r >= h or c < 0 or c >= w or not free[r, c]:
            return False
    return True


@nb.njit(cache=True, nogil=True)
def centroids(sums, mass_col, row_col, col_col, ox, oy, res, h, out):
    """World mass centroids from per-label moment sums (columns ``mass_col``, the mass;
    ``row_col``, ``col_col``, its row and column moments); NaN where the mass is not > 0."""
    for i in range(sums.shape[0]):
        mass = sums[i, mass_col]
        if mass > 0:
            out[i, 0], out[i, 1] = world_of(sums[i, row_col] / mass, sums[i, col_col] / mass, ox, oy, res, h)
        else:
            out[i, 0] = np.nan
            out[i, 1] = np.nan
