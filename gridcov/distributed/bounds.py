"""Lower bounds on path lengths from cells to a box of cells, for the window certificates
(:mod:`gridcov.distributed.agent` for Dijkstra cells, :mod:`.anyangle_window` for exact ones)."""

from __future__ import annotations

import numpy as np


def box_offsets(rr, cc, a0, a1, b0, b1):
    """Rows and columns (>= 0) from points (rr, cc) to the box rows a0..a1, cols b0..b1."""
    return (np.maximum(0, np.maximum(a0 - rr, rr - a1)), np.maximum(0, np.maximum(b0 - cc, cc - b1)))


def octile(rr, cc, a0, a1, b0, b1, one, diagonal):
    """Fixed-point octile distance from cells to the box (``one`` and ``diagonal`` the
    kernel's fixed-point 1 and sqrt 2): no path on the grid between them is shorter."""
    dr, dc = (d.astype(np.int64) for d in box_offsets(rr, cc, a0, a1, b0, b1))
    return np.maximum(dr, dc) * one + np.minimum(dr, dc) * (diagonal - one)
