"""Kernels for updating a Dijkstra partition after some sites moved.

State: the fixed-point ``dist`` and ``labels`` of the previous partition (see
dijkstra.py). After ``refill`` the queue in dijkstra.grow, run from the
frontier with ``push_ties``, yields exactly the partition a fresh computation gives.
Publishing the result: gridcov._kernels.publish.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from .common import SQRT2
from .dijkstra import UNREACHED


@nb.njit(cache=True, nogil=True)
def octile_reach(dist, pw, sr, sc, r0, r1, c0, c1, reach):
    """Mark in ``reach`` ((r1 - r0 + 1) x (c1 - c0 + 1), row-major, zero on entry) the
    cells of the box joined to (sr, sc) by a free path as short as the octile distance:
    a path that only takes steps that keep it octile-short (along the longer axis, or
    diagonal with both side cells free). Swept one quadrant at a time outward from
    (sr, sc), so each cell looks only at neighbours already decided. ``dist`` < 0 marks
    obstacles. A row of a quadrant is taken in three parts, so that no cell compares its
    offsets: nearer the site's column than its row (reached from the row before), on the
    diagonal, and beyond it (from the cell before). A row looks only at the offsets from
    the site's column that the row before reached (lo to hi, and one more), and at those
    its own cells reach beyond; a row that reaches none ends the quadrant: the rest of
    the box, walled off, is never read (on maps dense with corners most of a cell's box).
    Indices are cast to unsigned where they are used: no check for a negative index."""
    width = c1 - c0 + 1
    for sgr in (-1, 1):
        for sgc in (-1, 1):
            r = sr
            end = c1 if sgc > 0 else c0            # the quadrant's last column
            span = (end - sc) * sgc                # its columns beyond sc
            lo = 0
            hi = -1
            while r0 <= r <= r1:
                a = abs(r - sr)
                row = (r - r0) * width - c0
                toward = row - sgr * width  # the row one step nearer sr
                base = (r + 1) * pw + 1
                beside = base - sgr * pw    # the same row of the map one step nearer sr
                if a == 0:
                    # the site's row: the site, then each cell from the one before it
                    if dist[np.uint64(base + sc)] < 0:
                        break
                    reach[np.uint64(row + sc)] = 1
                    hi = 0
                    for b in range(1, span + 1):
                        c = sc + sgc * b
                        if dist[np.uint64(base + c)] < 0:
                            break
                        reach[np.uint64(row + c)] = 1
                        hi = b
                    r += sgr
                    continue
                new_lo = span + 1
                new_hi = -1
                # b < a: from the cell one row nearer (the corner rule for b > 0)
                for b in range(lo, min(a - 1, span, hi + 1) + 1):
                    c = sc + sgc * b
                    ok = 0
                    if dist[np.uint64(base + c)] >= 0:
                        ok = reach[np.uint64(toward + c)]
                        if not ok and b > 0 and reach[np.uint64(toward + c - sgc)]:
                            if dist[np.uint64(beside + c)] >= 0 and dist[np.uint64(base + c - sgc)] >= 0:
                                ok = 1
                    if ok:
                        reach[np.uint64(row + c)] = 1
                        new_lo = min(new_lo, b)
                        new_hi = b
                # b == a: the diagonal step only
                if a <= span and lo + 1 <= a <= hi + 1:
                    c = sc + sgc * a
                    if dist[np.uint64(base + c)] >= 0 and reach[np.uint64(toward + c - sgc)]:
                        if dist[np.uint64(beside + c)] >= 0 and dist[np.uint64(base + c - sgc)] >= 0:
                            reach[np.uint64(row + c)] = 1
                            new_lo = min(new_lo, a)
                            new_hi = a
                # b > a: from the cell before in the row (the corner rule too); past hi the
                # row before reaches nothing, so a cell not reached ends the row
                for b in range(max(a + 1, lo + 1), span + 1):
                    c = sc + sgc * b
                    ok = 0
                    if dist[np.uint64(base + c)] >= 0:
                        ok = reach[np.uint64(row + c - sgc)]
                        if not ok and reach[np.uint64(toward + c - sgc)]:
                            if dist[np.uint64(beside + c)] >= 0 and dist[np.uint64(base + c - sgc)] >= 0:
                                ok = 1
                    if ok:
                        reach[np.uint64(row + c)] = 1
                        new_lo = min(new_lo, b)
                        new_hi = b
                    elif b > hi:
                        break
                if new_hi < 0:
                    break
                lo = new_lo
                hi = new_hi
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
    # unsigned indices, the neighbours' offsets wrapping: no check for a negative index
    up = np.uint64(pw)
    u1 = np.uint64(1)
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
        reach = np.zeros((r1 - r0 + 1) * width, dtype=np.uint8)
        octile_reach(dist, pw, sr, sc, r0, r1, c0, c1, reach)
        own = np.int32(k)
        for r in range(boxes[k, 0], boxes[k, 1] + 1):
            base = np.uint64((r + 1) * pw + 1)
            row = np.uint64((r - r0) * width - c0)
            a = abs(r - sr)
            for c in range(boxes[k, 2], boxes[k, 3] + 1):
                i = base + np.uint64(c)
                if labels[i] != own:
                    continue
                if reach[row + np.uint64(c)]:
                    b = abs(c - sc)
                    dist[i] = max(a, b) * one + min(a, b) * (diagonal - one)
                    # inside the cell (most cells): all eight neighbours its own, nothing
                    # to list; one test before the general loop
                    if labels[i - up] == own and labels[i + up] == own and labels[i - u1] == own and \
                            labels[i + u1] == own and labels[i - up + u1] == own and labels[i + up + u1] == own and \
                            labels[i + up - u1] == own and labels[i - up - u1] == own:
                        continue
                    # N, E, S, W, NE, SE, SW, NW; diagonal neighbours count whether or not
                    # the step is legal: a superset is harmless (a seed that lowers nothing
                    # costs one pop)
                    for u in (i - up, i + u1, i + up, i - u1, i - up + u1, i + up + u1, i + up - u1, i - up - u1):
                        lab = labels[u]
                        if lab != own and dist[u] >= 0:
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
                    for u in (i - up, i + u1, i + up, i - u1, i - up + u1, i + up + u1, i + up - u1, i - up - u1):
                        if labels[u] >= 0 and not marks[u]:
                            marks[u] = 1
                            out_cells[n] = u
                            n += 1
    for j in range(n):
        marks[out_cells[j]] = 0
    return holes, n


@nb.njit(cache=True, nogil=True)
def place_moved(dist, labels, new_sites, moved_labels):
    """Give each moved site's new cell (flat ``new_sites``, labels ``moved_labels``
    ascending) distance 0 and its label, unless a lower label holds it at 0 already
    (a robot that did not move, or a moved one placed before)."""
    for j in range(new_sites.shape[0]):
        s = new_sites[j]
        k = moved_labels[j]
        if dist[s] != 0 or not (0 <= labels[s] < k):
            dist[s] = 0
            labels[s] = k


@nb.njit(cache=True, nogil=True)
def split_moved(moved, boxes, min_area):
    """The moved sites as two groups of about equal bounding-box area (``boxes``: min
    row, max row, min col, max col; -1 when empty): (first, second), the second all
    False when their total area is below ``min_area``."""
    n = moved.shape[0]
    area = np.zeros(n, dtype=np.int64)
    total = 0
    for k in range(n):
        if moved[k] and boxes[k, 1] >= 0:
            area[k] = (boxes[k, 1] - boxes[k, 0] + 1) * (boxes[k, 3] - boxes[k, 2] + 1)
            total += area[k]
    first = moved.copy()
    second = np.zeros(n, dtype=np.bool_)
    if total < min_area:
        return first, second
    acc = 0
    cut = n
    for k in range(n):
        if moved[k]:
            acc += area[k]
            if acc >= total / 2:
                cut = k
                break
    for k in range(cut + 1, n):
        if moved[k]:
            first[k] = False
            second[k] = True
    return first, second


@nb.njit(cache=True, nogil=True)
def place_and_seed(dist, labels, shift, pw, moved, cells, first, second, affected):
    """After ``refill``: mark in ``affected`` the labels that held a moved site's new
    cell (it changes too), place the moved sites there (``place_moved``), and return the
    queue's seeds and keys: the cells ``first`` and ``second`` list (refill's two
    threads; a cell both list is harmless, a second seed pops and lowers nothing) and the
    new cells, those still labelled (a listed cell may have been made a hole), sorted by
    bucket as ``sort_by_bucket`` sorts them."""
    n_moved = 0
    for k in range(moved.shape[0]):
        if moved[k]:
            n_moved += 1
    sites = np.empty(n_moved, dtype=np.int64)
    ks = np.empty(n_moved, dtype=np.int32)
    j = 0
    for k in range(moved.shape[0]):
        if moved[k]:
            sites[j] = (cells[k, 0] + 1) * pw + cells[k, 1] + 1
            ks[j] = k
            held = labels[sites[j]]
            if held >= 0:
                affected[held] = 1
            j += 1
    place_moved(dist, labels, sites, ks)
    found = np.empty(first.shape[0] + second.shape[0] + n_moved, dtype=np.int64)
    n = 0
    for part in (first, second, sites):
        for j in range(part.shape[0]):
            v = part[j]
            if labels[v] >= 0:
                found[n] = v
                n += 1
    seeds = np.empty(n, dtype=np.int64)
    keys = np.empty(n, dtype=np.int64)
    sort_by_bucket(found[:n], dist, shift, seeds, keys)
    return seeds, keys


@nb.njit(cache=True, nogil=True)
def changed_boxes(old, gained, moved, cells, affected):
    """After the queue: the labels that changed (moved, or ``affected``), each one's
    region (map box holding all its cells before and after: its old box ``old``, the
    padded box the queue gave it ``gained``, its new site's cell if it moved) and the
    boxes whose cells changed (a moved label's region, else what it gained), the empty
    ones left out."""
    top = np.iinfo(np.int64).max
    n = 0
    for k in range(moved.shape[0]):
        if moved[k] or affected[k]:
            n += 1
    changed = np.empty(n, dtype=np.int64)
    regions = np.empty((n, 4), dtype=np.int64)
    stale = np.empty((n, 4), dtype=np.int64)
    j = 0
    m = 0
    for k in range(moved.shape[0]):
        if not (moved[k] or affected[k]):
            continue
        changed[j] = k
        for q in range(4):
            got = top if gained[k, q] == top else gained[k, q] - 1   # padded to the map's
            if moved[k]:
                site = cells[k, q // 2]
            else:
                site = top if q % 2 == 0 else -1
            if q % 2 == 0:
                regions[j, q] = min(min(old[k, q], got), site)
            else:
                regions[j, q] = max(max(old[k, q], got), site)
            stale[m, q] = regions[j, q] if moved[k] else got
        if stale[m, 1] >= 0:
            m += 1
        j += 1
    return changed, regions, stale[:m]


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
