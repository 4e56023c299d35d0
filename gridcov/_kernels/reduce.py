"""Per-site sums over a partition, one row range at a time (see gridcov._parallel).

All arrays are the flat padded ones of the partition; ``density`` is the unpadded
(H, W) field. Row indices are those of the unpadded grid.
"""

from __future__ import annotations

import numba as nb
import numpy as np

# Columns of the ``sums`` array filled by accumulate_moments.
COUNT, MASS, MASS_ROW, MASS_COL, MASS_D2 = range(5)
N_MOMENTS = 5


@nb.njit(cache=True, nogil=True)
def accumulate_moments(labels, dist, density, pw, row_start, row_stop, row0, col0, sums, bbox):
    """Per site: cell count, mass, mass-weighted row and column, mass-weighted squared
    distance, and the bounding box (min row, max row, min col, max col) of its cells.

    The arrays may be a window of a larger map whose cell (0, 0) is the map's cell
    (row0, col0): rows, columns and boxes are those of the map."""
    w = density.shape[1]
    for r in range(row_start, row_stop):
        base = (r + 1) * pw + 1
        gr = r + row0
        for c in range(w):
            k = labels[base + c]
            if k < 0:
                continue
            phi = density[r, c]
            d = dist[base + c]
            gc = c + col0
            sums[k, 0] += 1.0
            sums[k, 1] += phi
            sums[k, 2] += phi * gr
            sums[k, 3] += phi * gc
            sums[k, 4] += phi * d * d
            if gr < bbox[k, 0]:
                bbox[k, 0] = gr
            if gr > bbox[k, 1]:
                bbox[k, 1] = gr
            if gc < bbox[k, 2]:
                bbox[k, 2] = gc
            if gc > bbox[k, 3]:
                bbox[k, 3] = gc


@nb.njit(cache=True, nogil=True)
def accumulate_gradient(labels, dist, density, waypoint, site_rc, pw, row_start, row_stop, sums):
    """Per site: sum of phi * d * u over its cells, u the unit direction (x, y) from the
    site to the cell's first waypoint (``waypoint`` holds its (row, col); ``waypoint``
    and ``site_rc`` are in the same frame, that of the whole map for a window)."""
    w = density.shape[1]
    for r in range(row_start, row_stop):
        base = (r + 1) * pw + 1
        for c in range(w):
            i = base + c
            k = labels[i]
            if k < 0:
                continue
            ux = waypoint[1, i] - site_rc[k, 1]
            uy = site_rc[k, 0] - waypoint[0, i]
            norm = np.sqrt(ux * ux + uy * uy)
            if norm == 0:
                continue
            weight = density[r, c] * dist[i] / norm
            sums[k, 0] += weight * ux
            sums[k, 1] += weight * uy


@nb.njit(cache=True, nogil=True)
def accumulate_cost(labels, dist, density, pw, row_start, row_stop, kind, scale, radius, sums):
    """Per site: sum of phi * f(d) with f chosen by ``kind``:
    0 d^2; 1 exp(-d / scale) inside ``radius``; 2 max(0, 1 - d / radius);
    3 the indicator d <= radius (covered mass)."""
    w = density.shape[1]
    for r in range(row_start, row_stop):
        base = (r + 1) * pw + 1
        for c in range(w):
            i = base + c
            k = labels[i]
            if k < 0:
                continue
            d = dist[i]
            if kind == 0:
                f = d * d
            elif kind == 1:
                f = np.exp(-d / scale) if d <= radius else 0.0
            elif kind == 2:
                f = 1.0 - d / radius if d < radius else 0.0
            else:
                f = 1.0 if d <= radius else 0.0
            sums[k] += density[r, c] * f


@nb.njit(cache=True, nogil=True)
def boundary_pairs(labels, pw, h, w, row_start, row_stop, n_sites, codes):
    """Write ``i * n_sites + j`` (i < j) into ``codes`` for every edge between a cell of
    site i and a cell of site j in rows [row_start, row_stop); returns how many."""
    n = 0
    for r in range(row_start, row_stop):
        base = (r + 1) * pw + 1
        for c in range(w):
            a = labels[base + c]
            if a < 0:
                continue
            if c + 1 < w:
                b = labels[base + c + 1]
                if b >= 0 and b != a:
                    codes[n] = min(a, b) * n_sites + max(a, b)
                    n += 1
            if r + 1 < h:
                b = labels[base + c + pw]
                if b >= 0 and b != a:
                    codes[n] = min(a, b) * n_sites + max(a, b)
                    n += 1
    return n
