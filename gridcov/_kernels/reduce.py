"""Per-site sums over a partition, one row range at a time (see gridcov._parallel).

All arrays are the flat padded ones of the partition; ``density`` is the unpadded
(H, W) field. Row indices are those of the unpadded grid.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from .common import diagonal_sides, neighbour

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
def label_moments(labels, dist, scale, density, pw, chunk_rows, wanted, regions, spans, sums, bbox):
    """The moments of some labels alone, exactly as ``accumulate_moments`` over the whole
    map gives them: for each label ``wanted[j]``, whose cells all lie in ``regions[j]``
    (min row, max row, min col, max col) and in their rows' ``spans`` (first, last free
    column), row chunk by row chunk of ``chunk_rows`` map rows (the chunks of
    ``partition.cell_moments``), each chunk's sum started from zero and added in chunk
    order, the cells visited in raster order: the same additions in the same order, so
    the same bits. ``dist`` holds fixed-point distances, turned into metres as
    ``dijkstra.finalize_distance`` does (``np.float64(d) * scale``).

    Writes rows ``wanted[j]`` of ``sums`` and ``bbox`` (empty: max, -1, max, -1)."""
    h, w = density.shape
    big = np.iinfo(np.int64).max
    for j in range(wanted.shape[0]):
        k = wanted[j]
        for q in range(N_MOMENTS):
            sums[k, q] = 0.0
        b0 = big
        b1 = -1
        b2 = big
        b3 = -1
        r0 = max(regions[j, 0], 0)
        r1 = min(regions[j, 1], h - 1)
        c0 = max(regions[j, 2], 0)
        c1 = min(regions[j, 3], w - 1)
        start = (r0 // chunk_rows) * chunk_rows
        while r0 <= r1 and c0 <= c1 and start <= r1:
            p0 = 0.0
            p1 = 0.0
            p2 = 0.0
            p3 = 0.0
            p4 = 0.0
            for r in range(max(r0, start), min(r1, start + chunk_rows - 1) + 1):
                base = np.uint64((r + 1) * pw + 1)
                for c in range(max(c0, spans[r, 0]), min(c1, spans[r, 1]) + 1):
                    i = base + np.uint64(c)
                    if labels[i] != k:
                        continue
                    phi = density[r, c]
                    d = np.float64(dist[i]) * scale
                    p0 += 1.0
                    p1 += phi
                    p2 += phi * r
                    p3 += phi * c
                    p4 += phi * d * d
                    b0 = min(b0, r)
                    b1 = max(b1, r)
                    b2 = min(b2, c)
                    b3 = max(b3, c)
            sums[k, 0] += p0
            sums[k, 1] += p1
            sums[k, 2] += p2
            sums[k, 3] += p3
            sums[k, 4] += p4
            start += chunk_rows
        bbox[k, 0] = b0
        bbox[k, 1] = b1
        bbox[k, 2] = b2
        bbox[k, 3] = b3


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
def accumulate_cost(labels, dist, density, pw, row_start, row_stop, kind, scales, radii, sums):
    """Per site k: sum of phi * f(d) with f chosen by ``kind``, with site k's own
    ``scales[k]`` and ``radii[k]``: 0 d^2; 1 exp(-d / scale) inside ``radius``;
    2 max(0, 1 - d / radius); 3 the indicator d <= radius (covered mass)."""
    w = density.shape[1]
    for r in range(row_start, row_stop):
        base = (r + 1) * pw + 1
        for c in range(w):
            i = base + c
            k = labels[i]
            if k < 0:
                continue
            d = dist[i]
            radius = radii[k]
            if kind == 0:
                f = d * d
            elif kind == 1:
                f = np.exp(-d / scales[k]) if d <= radius else 0.0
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


@nb.njit(cache=True, nogil=True)
def second_distance(labels, dist, pw, resolution, seeds, seed_keys, out, buckets, blen):
    """Distance from each cell to the nearest site other than its own, in metres.

    The shortest path from another site to a cell q of site i enters i's cell for the
    last time from a cell b outside it, where that site's distance is at most b's own;
    so it is a Dijkstra inside each cell, started from the cells around it at their own
    distances. ``seeds``/``seed_keys``: the cells just inside a cell boundary with the
    candidate value through their best outside neighbour, sorted by value. Buckets are
    one cell of distance wide (no cell can improve another of its own bucket).
    ``buckets`` (4, cap) must hold a whole band of the front; ``out`` starts at inf.
    """
    sqrt2 = np.sqrt(2.0)
    n_seeds = seeds.shape[0]
    nxt = 0
    cur = 0
    if n_seeds:
        cur = int(seed_keys[0] / resolution)
    empty_run = 0
    while True:
        b = cur & 3
        while nxt < n_seeds and int(seed_keys[nxt] / resolution) <= cur:
            s = seeds[nxt]
            if seed_keys[nxt] < out[s]:
                out[s] = seed_keys[nxt]
                buckets[b, blen[b]] = s
                blen[b] += 1
            nxt += 1
        if blen[b] == 0:
            empty_run += 1
            if empty_run > 3:
                if nxt >= n_seeds:
                    break
                cur = int(seed_keys[nxt] / resolution)
                empty_run = 0
                continue
            cur += 1
            continue
        empty_run = 0
        i = 0
        while i < blen[b]:
            v = buckets[b, i]
            i += 1
            lab = labels[v]
            dv = out[v]
            for d in range(8):
                u = neighbour(v, d, pw)
                if labels[u] != lab:
                    continue
                if d >= 4:
                    side_a, side_b = diagonal_sides(v, d, pw)
                    if labels[side_a] < 0 or labels[side_b] < 0:
                        continue
                    nd = dv + sqrt2 * resolution
                else:
                    nd = dv + resolution
                if nd < out[u]:
                    out[u] = nd
                    nb_ = int(nd / resolution) & 3
                    buckets[nb_, blen[nb_]] = u
                    blen[nb_] += 1
        blen[b] = 0
        cur += 1
    return 0


@nb.njit(cache=True, nogil=True)
def boundary_candidates(labels, dist, pw, resolution, out_cells, out_keys):
    """For each cell with a neighbour of another site (a legal step away), the value
    through its best such neighbour: that neighbour's own distance plus the step."""
    sqrt2 = np.sqrt(2.0)
    n = 0
    for v in range(labels.shape[0]):
        lab = labels[v]
        if lab < 0:
            continue
        best = np.inf
        for d in range(8):
            u = neighbour(v, d, pw)
            lu = labels[u]
            if lu < 0 or lu == lab:
                continue
            if d >= 4:
                side_a, side_b = diagonal_sides(v, d, pw)
                if labels[side_a] < 0 or labels[side_b] < 0:
                    continue
                cand = dist[u] + sqrt2 * resolution
            else:
                cand = dist[u] + resolution
            if cand < best:
                best = cand
        if best < np.inf:
            out_cells[n] = v
            out_keys[n] = best
            n += 1
    return n
