"""Kernels for updating a Dijkstra partition after some sites moved.

State: the fixed-point ``dist`` and ``labels`` of the previous partition (see
dijkstra.py). After ``refill`` the queue in dijkstra.grow, run from the
frontier with ``push_ties``, yields exactly the partition a fresh computation gives.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from .common import SQRT2
from .dijkstra import UNREACHED


@nb.njit(cache=True, nogil=True)
def octile_reach(dist, pw, sr, sc, r0, r1, c0, c1, reach):
    """Mark in ``reach`` ((r1 - r0 + 1) x (c1 - c0 + 1), row-major) the cells of the box
    joined to (sr, sc) by a free path as short as the octile distance: a path that only
    takes steps that keep it octile-short (along the longer axis, or diagonal with both
    side cells free). Swept one quadrant at a time outward from (sr, sc), so each cell
    looks only at neighbours already decided. ``dist`` < 0 marks obstacles."""
    width = c1 - c0 + 1
    for sgr in (-1, 1):
        for sgc in (-1, 1):
            r = sr
            while r0 <= r <= r1:
                a = abs(r - sr)
                row = (r - r0) * width - c0
                toward = row - sgr * width  # the row one step nearer sr
                base = (r + 1) * pw + 1
                c = sc
                while c0 <= c <= c1:
                    b = abs(c - sc)
                    ok = 0
                    if dist[base + c] >= 0:
                        if a == 0 and b == 0:
                            ok = 1
                        elif a > b:
                            ok = reach[toward + c]
                        elif b > a:
                            ok = reach[row + c - sgc]
                        if not ok and a > 0 and b > 0 and reach[toward + c - sgc]:
                            # the corner rule: both cells beside the diagonal step free
                            if dist[base - sgr * pw + c] >= 0 and dist[base + c - sgc] >= 0:
                                ok = 1
                    reach[row + c] = ok
                    c += sgc
                r += sgr


@nb.njit(cache=True, nogil=True)
def refill(dist, labels, pw, shift, boxes, moved, new_cells, marks, out_cells):
    """Give every cell a moved site owned an upper bound, and list the cells the queue
    must start from.

    The bound is the exact distance to the site's new cell where a free path of octile
    length joins them (see ``octile_reach``; nothing is shorter than octile), else
    UNREACHED and no label (a hole). Octile distances to one site never lower each other
    along an edge, so only these cells can lower a neighbour: the valued neighbours of a
    hole, and valued cells on a border between two labels (both sides are listed). A
    listed cell that later becomes a hole is dropped by the caller.

    ``boxes``: each site's old cell's bounding box (min row, max row, min col, max col;
    -1 when empty); ``marks``: a zeroed per-cell scratch array of this thread, zeroed
    again on return; ``out_cells``: room for every cell of the boxes grown by one.
    Returns (holes, listed).
    """
    one = np.int64(1) << shift
    diagonal = np.int64(round(SQRT2 * 2.0 ** shift))
    around = np.array([-pw, 1, pw, -1, -pw + 1, pw + 1, pw - 1, -pw - 1])
    holes = 0
    n = 0
    for k in range(moved.shape[0]):
        if not moved[k] or boxes[k, 1] < 0:
            continue
        sr = new_cells[k, 0]
        sc = new_cells[k, 1]
        r0 = min(boxes[k, 0], sr)
        r1 = max(boxes[k, 1], sr)
        c0 = min(boxes[k, 2], sc)
        c1 = max(boxes[k, 3], sc)
        width = c1 - c0 + 1
        reach = np.empty((r1 - r0 + 1) * width, dtype=np.uint8)
        octile_reach(dist, pw, sr, sc, r0, r1, c0, c1, reach)
        for r in range(boxes[k, 0], boxes[k, 1] + 1):
            base = (r + 1) * pw + 1
            row = (r - r0) * width - c0
            for c in range(boxes[k, 2], boxes[k, 3] + 1):
                i = base + c
                if labels[i] != k:
                    continue
                if reach[row + c]:
                    a = abs(r - sr)
                    b = abs(c - sc)
                    dist[i] = max(a, b) * one + min(a, b) * (diagonal - one)
                    # diagonal neighbours count whether or not the step is legal: a
                    # superset is harmless (a seed that lowers nothing costs one pop)
                    for j in range(8):
                        u = i + around[j]
                        lab = labels[u]
                        if lab != k and dist[u] >= 0:
                            if not marks[i]:
                                marks[i] = 1
                                out_cells[n] = i
                                n += 1
                            if lab >= 0 and not marks[u]:
                                marks[u] = 1
                                out_cells[n] = u
                                n += 1
                else:
                    dist[i] = UNREACHED
                    labels[i] = -1
                    holes += 1
                    for j in range(8):
                        u = i + around[j]
                        if labels[u] >= 0 and not marks[u]:
                            marks[u] = 1
                            out_cells[n] = u
                            n += 1
    for j in range(n):
        marks[out_cells[j]] = 0
    return holes, n


@nb.njit(cache=True, nogil=True)
def sort_by_bucket(cells, dist, shift, out_cells, out_keys):
    """Counting sort of cells by bucket (distance >> shift); within a bucket the order
    of ``cells`` is kept. The queue needs only bucket order."""
    n = cells.shape[0]
    top = 0
    for j in range(n):
        top = max(top, dist[cells[j]] >> shift)
    counts = np.zeros(top + 2, dtype=np.int64)
    for j in range(n):
        counts[(dist[cells[j]] >> shift) + 1] += 1
    for b in range(1, top + 2):
        counts[b] += counts[b - 1]
    for j in range(n):
        v = cells[j]
        b = dist[v] >> shift
        out_cells[counts[b]] = v
        out_keys[counts[b]] = dist[v]
        counts[b] += 1


@nb.njit(cache=True, nogil=True)
def to_metres(dist, labels, resolution, shift, out_dist, out_labels, start, stop):
    """Float metres (inf where unlabelled) and a copy of the labels, for a new Partition."""
    scale = resolution / 2.0 ** shift
    for i in range(start, stop):
        lab = labels[i]
        out_labels[i] = lab
        out_dist[i] = np.float64(dist[i]) * scale if lab >= 0 else np.inf


@nb.njit(cache=True, nogil=True)
def to_metres_in(dist, labels, resolution, shift, out_dist, out_labels, pw, boxes):
    """``to_metres`` on the cells of some boxes (min row, max row, min col, max col of the
    map; they may overlap) only: what changed since ``out_dist``/``out_labels`` were made."""
    scale = resolution / 2.0 ** shift
    for b in range(boxes.shape[0]):
        for r in range(boxes[b, 0], boxes[b, 1] + 1):
            base = (r + 1) * pw + 1
            for c in range(boxes[b, 2], boxes[b, 3] + 1):
                i = np.uint64(base + c)
                lab = labels[i]
                out_labels[i] = lab
                out_dist[i] = np.float64(dist[i]) * scale if lab >= 0 else np.inf
