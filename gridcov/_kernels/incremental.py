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
def to_metres_in(dist, labels, resolution, shift, out_dist, out_labels, pw, boxes, spans):
    """Float metres (inf where unlabelled) and a copy of the labels on the cells of some
    boxes (min row, max row, min col, max col of the map; they may overlap), within
    each row's span of free cells (``spans``: first, last column; the cells outside
    never change): what changed since ``out_dist``/``out_labels`` were written."""
    scale = resolution / 2.0 ** shift
    for b in range(boxes.shape[0]):
        for r in range(boxes[b, 0], boxes[b, 1] + 1):
            base = np.uint64((r + 1) * pw + 1)
            c0 = max(boxes[b, 2], spans[r, 0])
            c1 = min(boxes[b, 3], spans[r, 1])
            for i in range(base + np.uint64(c0), base + np.uint64(c1 + 1)):   # c0 >= 0, c1 >= -1
                lab = labels[i]
                out_labels[i] = lab
                out_dist[i] = np.float64(dist[i]) * scale if lab >= 0 else np.inf


@nb.njit(cache=True, nogil=True)
def publish_rows(dist, labels, scale, flat_density, w, pw, row_start, row_stop, spans, out_dist, out_labels, sums,
                 bbox):
    """``to_metres_in`` on map rows [row_start, row_stop) within their spans, and the
    moments of ``reduce.accumulate_moments`` over them, in one pass. A label's run of
    cells along a row is summed in registers, loaded from and stored back to ``sums``:
    the same additions in the same order as accumulate_moments, so the same bits,
    without a store and reload per cell; its box is widened once per run. Each cell is
    converted, copied and summed in one visit (a conversion loop and then a summing
    loop over each row took 2.4x as long on office 2048^2, measured).
    ``flat_density``: the (H, W) density raveled, W = ``w`` (flat unsigned indices: no
    negative-index checks)."""
    for r in range(row_start, row_stop):
        base = np.uint64((r + 1) * pw + 1)
        row = np.uint64(r * w)
        c = spans[r, 0]
        stop = spans[r, 1] + 1
        while c < stop:
            i = base + np.uint64(c)
            k = labels[i]
            if k < 0:
                out_labels[i] = k
                out_dist[i] = np.inf
                c += 1
                continue
            run = c
            s0 = sums[k, 0]
            s1 = sums[k, 1]
            s2 = sums[k, 2]
            s3 = sums[k, 3]
            s4 = sums[k, 4]
            while c < stop:
                i = base + np.uint64(c)
                if labels[i] != k:
                    break
                d = np.float64(dist[i]) * scale
                out_labels[i] = k
                out_dist[i] = d
                phi = flat_density[row + np.uint64(c)]
                s0 += 1.0
                s1 += phi
                s2 += phi * r
                s3 += phi * c
                s4 += phi * d * d
                c += 1
            sums[k, 0] = s0
            sums[k, 1] = s1
            sums[k, 2] = s2
            sums[k, 3] = s3
            sums[k, 4] = s4
            bbox[k, 0] = min(bbox[k, 0], r)
            bbox[k, 1] = max(bbox[k, 1], r)
            bbox[k, 2] = min(bbox[k, 2], run)
            bbox[k, 3] = max(bbox[k, 3], c - 1)


@nb.njit(cache=True, nogil=True)
def publish_key_rows(keys, bits, labels, scale, flat_density, w, pw, row_start, row_stop, spans, out_dist,
                     out_labels, sums, bbox):
    """``publish_rows`` from the keys of a fresh partition (gridcov._kernels.keyed),
    which it also splits, in the same visit, into the fixed-point state (``keys`` become
    the distances, in place, and ``labels`` the labels): the same sums, bit for bit.
    Cells outside the rows' spans are obstacles, whose keys are the state's already (-1);
    there ``labels``, ``out_labels`` and ``out_dist`` must hold -1, -1 and inf."""
    mask = (np.int64(1) << bits) - 1
    for r in range(row_start, row_stop):
        base = np.uint64((r + 1) * pw + 1)
        row = np.uint64(r * w)
        c = spans[r, 0]
        stop = spans[r, 1] + 1
        while c < stop:
            i = base + np.uint64(c)
            key = keys[i]
            if key < 0 or key == UNREACHED:
                labels[i] = -1
                out_labels[i] = -1
                out_dist[i] = np.inf
                c += 1
                continue
            k = np.int32(key & mask)
            run = c
            s0 = sums[k, 0]
            s1 = sums[k, 1]
            s2 = sums[k, 2]
            s3 = sums[k, 3]
            s4 = sums[k, 4]
            while c < stop:
                i = base + np.uint64(c)
                key = keys[i]
                if key < 0 or key == UNREACHED or np.int32(key & mask) != k:
                    break
                fixed = key >> bits
                keys[i] = fixed
                labels[i] = k
                d = np.float64(fixed) * scale
                out_labels[i] = k
                out_dist[i] = d
                phi = flat_density[row + np.uint64(c)]
                s0 += 1.0
                s1 += phi
                s2 += phi * r
                s3 += phi * c
                s4 += phi * d * d
                c += 1
            sums[k, 0] = s0
            sums[k, 1] = s1
            sums[k, 2] = s2
            sums[k, 3] = s3
            sums[k, 4] = s4
            bbox[k, 0] = min(bbox[k, 0], r)
            bbox[k, 1] = max(bbox[k, 1], r)
            bbox[k, 2] = min(bbox[k, 2], run)
            bbox[k, 3] = max(bbox[k, 3], c - 1)


@nb.njit(cache=True, nogil=True)
def publish_key_chunks(keys, bits, labels, scale, flat_density, w, pw, edges, chunks, spans, out_dist, out_labels,
                       sums, bbox):
    """``publish_key_rows`` on the row chunks ``chunks`` (see ``publish_chunks``)."""
    for j in chunks:
        publish_key_rows(keys, bits, labels, scale, flat_density, w, pw, edges[j], edges[j + 1], spans, out_dist,
                         out_labels, sums[j], bbox[j])


@nb.njit(cache=True, nogil=True)
def publish_chunks(dist, labels, scale, flat_density, w, pw, edges, chunks, spans, out_dist, out_labels, sums,
                   bbox):
    """``publish_rows`` on the row chunks ``chunks`` (chunk j: map rows edges[j] to
    edges[j + 1]), each summed into its own ``sums[j]``, ``bbox[j]`` (zero and empty
    on entry): one call per thread, no Python in between."""
    for j in chunks:
        publish_rows(dist, labels, scale, flat_density, w, pw, edges[j], edges[j + 1], spans, out_dist, out_labels,
                     sums[j], bbox[j])
