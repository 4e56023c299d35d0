"""The any-angle engine's shared layout and its passes over the grid: which cells are free,
which vertices are convex corners (the pivots a path can bend at), the initial state, the
conversion to metres and the first waypoints. See :mod:`gridcov._kernels.anyangle` for
the flood itself.

Coordinates are vertex coordinates: cell (r, c) is the square [r, r + 1] x [c, c + 1]
(y = row, down; x = column, right), its centre (r + 0.5, c + 0.5), vertices the integer
points; vertex (i, j) is stored at the flat padded index of cell (i, j)."""

from __future__ import annotations

import math

import numba as nb
import numpy as np
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

FREE = np.uint8(1)
# convex corners of a cell: its top-left, top-right, bottom-left and bottom-right vertex
CORNER_TL = np.uint8(2)
CORNER_TR = np.uint8(4)
CORNER_BL = np.uint8(8)
CORNER_BR = np.uint8(16)
CORNER_BITS = np.uint8(30)
PROBE = np.uint8(32)     # the cell holds points whose exact distance is asked for
CROWDED = np.uint8(64)   # bundles of two pivots waited for the cell at once (see ``where``)

# Pivot states.
REACHED = np.uint8(1)
FINAL = np.uint8(2)

BUCKET_WIDTH = 0.5      # cells of distance per bucket; corner seeding needs at most 0.87
N_SLOTS = 8             # live buckets: a push lands at most 2.3 cells (5 buckets) ahead
SLACK = 1.41422         # 2 x half-diagonal of a cell, rounded up: the pruning margin
CORNER_REACH = 0.70712  # half-diagonal rounded up: how far below its key a bundle reaches
MARGIN = 8             # a processed bundle queues at most 4 bundles and lists 4 corners
AHEAD = 12              # bundles between a prefetch of a bundle's cells and their use
SLOT_BITS = 3           # where[u] = position << SLOT_BITS | slot of the newest bundle for u

# A queued bundle is one 64-byte record of float64: square row and column, pivot, the
# interval's start and end directions (relative to the pivot; NaN start: all rays), and
# its key D(v) + |centre - v|, computed by ``square_key`` alone so that its bits depend on the
# square and the pivot only.
B_ROW, B_COL, B_PIV, B_SY, B_SX, B_EY, B_EX, B_KEY = 0, 1, 2, 3, 4, 5, 6, 7
B_FIELDS = 8

# Counters, in ``stats``.
STAT_POPPED = 0        # bundles processed
STAT_PUSHED = 1        # bundles queued
STAT_MERGED = 2        # bundles absorbed by the one waiting for the same square and pivot
STAT_PRUNED = 3        # bundles dropped by the distance test when processed
STAT_CORNERS = 4       # corners finalized
STAT_LATE = 5          # bundles for a (square, pivot) already processed in this bucket
STAT_DISJOINT = 6      # bundles whose rays do not touch those of the one waiting
N_STATS = 7


@intrinsic
def prefetch(typingctx, address):
    """Ask for the cache line at ``address`` (int64) to be loaded, without waiting."""
    sig = types.void(types.int64)

    def codegen(context, builder, signature, args):
        byte_ptr = ir.IntType(8).as_pointer()
        i32 = ir.IntType(32)
        fn = cgutils.get_or_insert_function(builder.module, ir.FunctionType(ir.VoidType(), [byte_ptr, i32, i32, i32]),
                                            "llvm.prefetch.p0")
        # read, keep in all cache levels, data
        builder.call(fn, [builder.inttoptr(args[0], byte_ptr), i32(0), i32(3), i32(1)])
        return context.get_dummy_value()

    return sig, codegen


if nb.config.DISABLE_JIT:       # an intrinsic has no pure-Python form; a hint may do nothing
    def prefetch(address):      # noqa: F811
        """No-op stand-in for the cache hint when NUMBA_DISABLE_JIT=1."""


@nb.njit(cache=True, nogil=True, inline="always")
def ccw(ay, ax, by, bx):
    """> 0 when direction b is counter-clockwise of a in the (row, col) frame's sense."""
    return ay * bx - ax * by


@nb.njit(cache=True, nogil=True, inline="always")
def square_key(d0, vy, vx, rf, cf):
    """D(v) + |centre of square (rf, cf) - v|: the one formula for a square's value."""
    dy = (rf - vy) + 0.5
    dx = (cf - vx) + 0.5
    return d0 + math.sqrt(dy * dy + dx * dx)


@nb.njit(cache=True, nogil=True, inline="always")
def occupied(free, r, c):
    h, w = free.shape
    return r < 0 or c < 0 or r >= h or c >= w or not free[r, c]


@nb.njit(cache=True, nogil=True, inline="always")
def slot_hash(u, v, mask):
    return ((u * 0x9E3779B1) ^ (v * 0x85EBCA77)) & mask


@nb.njit(cache=True, nogil=True)
def convex_row(free, i, out):
    """out[j] = vertex (i, j) is a convex corner: one occupied cell among the four around
    it, for j = 0..W (uint8). Outside the map is occupied, so vertices on the border never
    are; inside, branch-free sums over two rows."""
    h, w = free.shape
    out[0] = 0
    out[w] = 0
    if i <= 0 or i >= h:
        out[1:w] = 0
        return
    up = free[i - 1]
    down = free[i]
    for j in range(1, w):
        out[j] = (np.uint8(up[j - 1]) + np.uint8(up[j]) + np.uint8(down[j - 1]) + np.uint8(down[j])) == 3


@nb.njit(cache=True, nogil=True)
def mark(free, flags, row_start, row_stop):
    """Padded rows [row_start, row_stop) (0..H+1), in one pass: the cells' flags (FREE and
    which of their four vertices are convex corners; 0 on obstacles and the padding), and
    how many convex vertices these rows hold (vertex (i, j) lives at padded cell (i + 1,
    j + 1))."""
    h, w = free.shape
    pw = w + 2
    count = 0
    top = np.empty(w + 1, dtype=np.uint8)
    bottom = np.empty(w + 1, dtype=np.uint8)
    convex_row(free, max(row_start - 1, 0), top)
    for pr in range(row_start, row_stop):
        base = pr * pw
        r = pr - 1                       # map row of these cells, vertex row of their tops
        if r < 0 or r >= h:
            for q in range(base, base + pw):
                flags[q] = 0
            if r == h:
                count += np.count_nonzero(top)
            continue
        convex_row(free, r + 1, bottom)
        count += np.count_nonzero(top)
        flags[base] = 0
        flags[base + pw - 1] = 0
        row = free[r]
        for c in range(w):      # branch-free: FREE and the corner bits, or 0 on an obstacle
            flags[base + c + 1] = np.uint8(row[c]) * (FREE | (top[c] * CORNER_TL) | (top[c + 1] * CORNER_TR)
                                                      | (bottom[c] * CORNER_BL) | (bottom[c + 1] * CORNER_BR))
        top, bottom = bottom, top
    return count


@nb.njit(cache=True, nogil=True)
def reset(dist, piv, where, start, stop):
    """Flat padded cells [start, stop) unreached: no value, no pivot, no bundle waiting."""
    dist[start:stop] = np.inf
    piv[start:stop] = -1
    where[start:stop] = -1


@nb.njit(cache=True, nogil=True)
def number_corners(flags, py, px, corner_at, first_id, stop_id, n_sites, pw, row_start, row_stop):
    """Give the convex vertices of padded rows [row_start, row_stop) consecutive pivot ids
    from ``first_id`` (to ``stop_id``, as counted) in raster order: their positions, and
    their padded indices in ``corner_at`` (so ascending; pivot k's at corner_at[k -
    n_sites]). A convex vertex is the top-left corner of the free cell below-right of it,
    or else the bottom-left one of the cell above that. Returns the id after the last."""
    k = first_id
    for pr in range(row_start, row_stop):
        base = pr * pw
        for q in range(base + 1, base + pw - 1):
            if (flags[q] & CORNER_TL) or (pr > 0 and (flags[q - pw] & CORNER_BL)):
                if k < stop_id:
                    py[k] = pr - 1
                    px[k] = q - base - 1
                    corner_at[k - n_sites] = q
                k += 1
    return k


@nb.njit(cache=True, nogil=True)
def count_convex(free):
    """How many convex vertices (pivot corners) the map has."""
    h, w = free.shape
    n = 0
    for i in range(h + 1):
        up = i - 1 >= 0
        down = i < h
        a = True
        b = True
        for j in range(w + 1):
            if j < w:
                cu = not (up and free[i - 1, j])
                cd = not (down and free[i, j])
            else:
                cu = True
                cd = True
            if int(a) + int(cu) + int(b) + int(cd) == 1:
                n += 1
            a = cu
            b = cd
    return n


@nb.njit(cache=True, nogil=True)
def finalize(dist, lab, piv, plab, resolution, start, stop):
    """Cells to metres in place (inf where unreached) and their labels: their pivots'
    (the flood keeps only the pivot, one array fewer in the cache)."""
    for p in range(start, stop):
        v = piv[p]
        if v < 0:
            dist[p] = np.inf
            lab[p] = -1
        else:
            dist[p] *= resolution
            lab[p] = plab[v]


@nb.njit(cache=True, nogil=True)
def first_waypoints(piv, lab, first, py, px, pw, n_sites, out, start, stop):
    """The first point after the site on each cell's shortest path, in (row, col) cell
    coordinates (centres at integers): the cell's centre where the site sees it, else
    the first corner of its path."""
    for p in range(start, stop):
        if lab[p] < 0:
            continue
        v = piv[p]
        if v < n_sites:
            out[0, p] = p // pw - 1
            out[1, p] = p % pw - 1
        else:
            f = first[v]
            out[0, p] = py[f] - 0.5
            out[1, p] = px[f] - 0.5
