"""Kernels for updating a Dijkstra partition after some sites moved.

State: the fixed-point ``dist`` and ``labels`` of the previous partition (see
dijkstra.py). After ``refill`` and ``frontier`` the queue in dijkstra.grow, run from the
frontier with ``push_ties``, yields exactly the partition a fresh computation gives.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from .common import SQRT2
from .dijkstra import UNREACHED


@nb.njit(cache=True, nogil=True)
def refill(dist, labels, pw, shift, sat, boxes, moved, new_cells):
    """Give every cell a moved site owned an upper bound: the exact distance to that
    site's new cell where the box spanned by the two is obstacle-free (an octile path
    runs inside it, and nothing is shorter than octile), else UNREACHED and no label.

    ``sat``: (H + 1, W + 1) summed-area table of obstacle cells; ``boxes``: each site's
    old cell's bounding box (min row, max row, min col, max col; -1 when empty).
    Returns the number of cells left without a value.
    """
    one = np.int64(1) << shift
    diagonal = np.int64(round(SQRT2 * 2.0 ** shift))
    holes = 0
    for k in range(moved.shape[0]):
        if not moved[k] or boxes[k, 1] < 0:
            continue
        sr = new_cells[k, 0]
        sc = new_cells[k, 1]
        for r in range(boxes[k, 0], boxes[k, 1] + 1):
            base = (r + 1) * pw + 1
            for c in range(boxes[k, 2], boxes[k, 3] + 1):
                i = base + c
                if labels[i] != k:
                    continue
                r0 = min(r, sr)
                r1 = max(r, sr)
                c0 = min(c, sc)
                c1 = max(c, sc)
                blocked = sat[r1 + 1, c1 + 1] - sat[r0, c1 + 1] - sat[r1 + 1, c0] + sat[r0, c0]
                if blocked == 0:
                    a = r1 - r0
                    b = c1 - c0
                    dist[i] = max(a, b) * one + min(a, b) * (diagonal - one)
                else:
                    dist[i] = UNREACHED
                    labels[i] = -1
                    holes += 1
    return holes


@nb.njit(cache=True, nogil=True)
def frontier(dist, labels, pw, h, w, boxes, moved, extra, marks, out_cells):
    """Cells that may lower a neighbour: valued cells with a free neighbour of another
    label or of none, inside the moved sites' old boxes grown by one,
    plus the ``extra`` cells (the moved sites' new cells). Each is listed once (``marks``
    is a zeroed per-cell scratch array, zeroed again on return). Returns the count."""
    n = 0
    for k in range(moved.shape[0]):
        if not moved[k] or boxes[k, 1] < 0:
            continue
        for r in range(max(0, boxes[k, 0] - 1), min(h, boxes[k, 1] + 2)):
            base = (r + 1) * pw + 1
            for c in range(max(0, boxes[k, 2] - 1), min(w, boxes[k, 3] + 2)):
                v = base + c
                lab = labels[v]
                if lab < 0 or marks[v]:
                    continue
                # a superset is harmless (a seed that lowers nothing costs one pop), so
                # diagonal neighbours count whether or not the step is legal
                edge = False
                for u in (v - pw, v + 1, v + pw, v - 1, v - pw + 1, v + pw + 1, v + pw - 1, v - pw - 1):
                    if labels[u] != lab and dist[u] >= 0:
                        edge = True
                        break
                if edge:
                    marks[v] = 1
                    out_cells[n] = v
                    n += 1
    for j in range(extra.shape[0]):
        v = extra[j]
        if not marks[v]:
            marks[v] = 1
            out_cells[n] = v
            n += 1
    for j in range(n):
        marks[out_cells[j]] = 0
    return n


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
def to_metres(dist, labels, resolution, shift, out_dist, out_labels):
    """Float metres (inf where unlabelled) and a copy of the labels, for a new Partition."""
    scale = resolution / 2.0 ** shift
    for i in range(dist.shape[0]):
        lab = labels[i]
        out_labels[i] = lab
        out_dist[i] = np.float64(dist[i]) * scale if lab >= 0 else np.inf
