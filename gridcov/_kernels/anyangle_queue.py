"""The any-angle engine's queue: bundles' records in ring buckets, the per-bucket tables that
find a bundle waiting for a (square, pivot) when ``where`` does not, the first bundles of sites and corners, and
the bundles a half of a split map saved for the fix-up. See
:mod:`gridcov._kernels.anyangle`."""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from .anyangle_grid import (B_COL, B_EX, B_EY, B_FIELDS, B_KEY, B_PIV, B_ROW, B_SX, B_SY, CROWDED,
                            FINAL, MARGIN, N_SLOTS, SLOT_BITS, STAT_CORNERS, STAT_MERGED, STAT_PUSHED, ccw,
                            occupied, slot_hash, square_key)


@nb.njit(cache=True, nogil=True)
def push_seed(r, c, v, full, sy, sx, ey, ex, buckets, blen, slot, stats, py, px, D):
    """Queue the bundle of a square that a pivot lies on: all its rays (``full``) or
    [s, e]. Seeds never merge. Returns the bucket's new length."""
    n = blen[slot]
    buckets[slot, n, B_KEY] = square_key(D[v], py[v], px[v], float(r), float(c))
    buckets[slot, n, B_ROW] = r
    buckets[slot, n, B_COL] = c
    buckets[slot, n, B_PIV] = v
    buckets[slot, n, B_SY] = np.nan if full else sy
    buckets[slot, n, B_SX] = sx
    buckets[slot, n, B_EY] = ey
    buckets[slot, n, B_EX] = ex
    blen[slot] = n + 1
    stats[STAT_PUSHED] += 1
    return n + 1


@nb.njit(cache=True, nogil=True)
def seed_corner(k, free, py, px, D, parent, pstate, first, buckets, blen, slot, stats, n_sites):
    """Finalize corner k and queue its first bundles in ``slot``: in its taut cone (all
    three free squares around it when a site lies on it). Returns the fullest bucket
    length."""
    pstate[k] |= FINAL
    stats[STAT_CORNERS] += 1
    p = parent[k]
    first[k] = k if p < n_sites else first[p]
    i = int(py[k])
    j = int(px[k])
    ay = py[k] - py[p]      # the direction the best path arrives in
    ax = px[k] - px[p]
    # the occupied cell among the four around the vertex, and its two edge directions
    if occupied(free, i - 1, j - 1):
        e1y, e1x, e2y, e2x = -1.0, 0.0, 0.0, -1.0
        occ_r, occ_c = i - 1, j - 1
    elif occupied(free, i - 1, j):
        e1y, e1x, e2y, e2x = -1.0, 0.0, 0.0, 1.0
        occ_r, occ_c = i - 1, j
    elif occupied(free, i, j - 1):
        e1y, e1x, e2y, e2x = 1.0, 0.0, 0.0, -1.0
        occ_r, occ_c = i, j - 1
    else:
        e1y, e1x, e2y, e2x = 1.0, 0.0, 0.0, 1.0
        occ_r, occ_c = i, j
    if ay == 0.0 and ax == 0.0:
        fullest = 0
        for rr in (i - 1, i):
            for cc in (j - 1, j):
                if not (rr == occ_r and cc == occ_c):
                    fullest = push_seed(rr, cc, k, True, 0.0, 0.0, 0.0, 0.0, buckets, blen, slot, stats, py, px, D)
        return fullest
    d1 = ay * e1y + ax * e1x
    d2 = ay * e2y + ax * e2x
    if (d1 > 0.0 and d2 > 0.0) or d1 == d2:
        return 0                      # heading into the obstacle: no taut continuation
    # the far edge of the obstacle cell, seen from where the path comes from
    if d1 > d2:
        fy, fx = e1y, e1x
    else:
        fy, fx = e2y, e2x
    cr = ccw(fy, fx, ay, ax)
    if cr == 0.0:
        return 0                      # straight along the obstacle's edge: a graze, no bend
    if cr > 0.0:
        sy, sx, ey, ex = fy, fx, ay, ax
    else:
        sy, sx, ey, ex = ay, ax, fy, fx
    # the cone lies in the free cell across the far edge from the occupied one
    if fy == 0.0:      # the far edge is horizontal: the cell above or below the occupied one
        rr = i - 1 if occ_r == i else i
        cc = occ_c
    else:              # vertical: the cell left or right of it
        rr = occ_r
        cc = j - 1 if occ_c == j else j
    return push_seed(rr, cc, k, False, sy, sx, ey, ex, buckets, blen, slot, stats, py, px, D)


@nb.njit(cache=True, nogil=True)
def seed_sites(free, py, px, D, buckets, blen, stats, n_sites, r_lo, r_hi):
    """Every site sees the free squares that contain it (one, two at an edge, up to four
    at a vertex): queue those in rows [r_lo, r_hi), with all their rays, in the first
    bucket."""
    h, w = free.shape
    for s in range(n_sites):
        sy = py[s]
        sx = px[s]
        r0 = int(math.floor(sy))
        c0 = int(math.floor(sx))
        for rr in (r0 - 1, r0):
            if rr < max(0, r_lo) or rr >= min(h, r_hi) or not (rr <= sy <= rr + 1):
                continue
            for cc in (c0 - 1, c0):
                if cc < 0 or cc >= w or not (cc <= sx <= cc + 1) or not free[rr, cc]:
                    continue
                push_seed(rr, cc, s, True, 0.0, 0.0, 0.0, 0.0, buckets, blen, 0, stats, py, px, D)


@nb.njit(cache=True, nogil=True)
def remember(table, tlen, ps, kb, u, v, j):
    """Note in bucket ``kb``'s table (slot ``ps``) that bundle ``j`` waits for (u, v):
    done for a bundle that ``where`` no longer points at, so that it can still be found.
    Returns the table's count of entries."""
    mask = table.shape[1] - 1
    key = (np.int64(u) << 32) | v
    h = slot_hash(u, v, mask)
    while (table[ps, h, 1] >> 32) == kb and table[ps, h, 0] != key:
        h = (h + 1) & mask
    if (table[ps, h, 1] >> 32) != kb:
        tlen[ps] += 1
    table[ps, h, 0] = key
    table[ps, h, 1] = (np.int64(kb) << 32) | j
    return tlen[ps]


@nb.njit(cache=True, nogil=True)
def recall(table, ps, kb, u, v):
    """The position of the bundle noted for (u, v) in bucket ``kb`` (slot ``ps``), or -1."""
    mask = table.shape[1] - 1
    key = (np.int64(u) << 32) | v
    h = slot_hash(u, v, mask)
    while (table[ps, h, 1] >> 32) == kb:
        if table[ps, h, 0] == key:
            return table[ps, h, 1] & 0xFFFFFFFF
        h = (h + 1) & mask
    return -1


@nb.njit(cache=True, nogil=True)
def rebuild_tables(buckets, blen, where, table, tlen, pw, cur):
    """Fill fresh (empty) tables, after they grew: every queued bundle that ``where`` does
    not point at."""
    for ps in range(N_SLOTS):
        tlen[ps] = 0
        kb = cur + ((ps - cur) & (N_SLOTS - 1))    # the absolute bucket the slot holds
        for j in range(blen[ps]):
            u = (int(buckets[ps, j, B_ROW]) + 1) * pw + int(buckets[ps, j, B_COL]) + 1
            if where[u] != ((j << SLOT_BITS) | ps):
                remember(table, tlen, ps, kb, u, int(buckets[ps, j, B_PIV]), j)


@nb.njit(cache=True, nogil=True)
def inject(inj, ii, pw, flags, buckets, blen, where, table, tlen, cur, i, inv_w, stats):
    """Queue saved bundle ``inj[ii]`` (from a half's flood) as any other: merged into the
    one waiting for the same square and pivot when the intervals touch (found as the
    flood finds it, in a copy of the flood's exit code: see the comment there).
    ``cur``, ``i``: the bucket being drained and its next position.
    Returns the bucket's length and the fullest table's count."""
    rf = inj[ii, B_ROW]
    cf = inj[ii, B_COL]
    u2 = (int(rf) + 1) * pw + int(cf) + 1
    v = int(inj[ii, B_PIV])
    kb = int(inj[ii, B_KEY] * inv_w)
    ps = kb & (N_SLOTS - 1)
    slot = cur & (N_SLOTS - 1)
    sy, sx, ey, ex = inj[ii, B_SY], inj[ii, B_SX], inj[ii, B_EY], inj[ii, B_EX]
    at = where[u2]
    wps = at & (N_SLOTS - 1)
    wj = at >> SLOT_BITS
    newest = (at >= 0 and wj < blen[wps] and not (wps == slot and wj < i)
              and buckets[wps, wj, B_ROW] == rf and buckets[wps, wj, B_COL] == cf)
    j = -1
    if newest and wps == ps and buckets[wps, wj, B_PIV] == v:
        j = wj
    elif flags[u2] & CROWDED:
        j = recall(table, ps, kb, u2, v)
        if ps == slot and j < i:
            j = -1
    if j >= 0:
        oy, ox, qy, qx = buckets[ps, j, B_SY], buckets[ps, j, B_SX], buckets[ps, j, B_EY], buckets[ps, j, B_EX]
        if ccw(sy, sx, qy, qx) >= 0.0 and ccw(oy, ox, ey, ex) >= 0.0:
            if ccw(sy, sx, oy, ox) >= 0.0:
                buckets[ps, j, B_SY] = sy
                buckets[ps, j, B_SX] = sx
            if ccw(qy, qx, ey, ex) >= 0.0:
                buckets[ps, j, B_EY] = ey
                buckets[ps, j, B_EX] = ex
            stats[STAT_MERGED] += 1
            return blen[ps], 0
    n = blen[ps]
    for f in range(B_FIELDS):
        buckets[ps, n, f] = inj[ii, f]
    blen[ps] = n + 1
    t = 0
    if newest:      # displaced from ``where``: noted in its table instead
        t = remember(table, tlen, wps, cur + ((wps - cur) & (N_SLOTS - 1)), u2, int(buckets[wps, wj, B_PIV]), wj)
        flags[u2] |= CROWDED
    where[u2] = (n << SLOT_BITS) | ps
    stats[STAT_PUSHED] += 1
    return n + 1, t


@nb.njit(cache=True, nogil=True)
def merge_cut_corners(k0, k1, D, plab, parent, pstate, Db, plabb, parentb, pstateb):
    """Corners on the cut line were offered values by both halves: keep the better, by
    the flood's own rule (value, then site, then pivot)."""
    for k in range(k0, k1):
        db = Db[k]
        if db < D[k] or (db == D[k] and db < np.inf and (plabb[k] < plab[k] or
                                                          (plabb[k] == plab[k] and parentb[k] < parent[k]))):
            D[k] = db
            plab[k] = plabb[k]
            parent[k] = parentb[k]
            pstate[k] = pstateb[k]


def new_buckets(capacity: int) -> np.ndarray:
    """Ring buckets of ``capacity`` records each, every 64-byte record on one cache line
    (numpy aligns to 16 bytes only: a record across two lines costs two fetches)."""
    n = N_SLOTS * (capacity + MARGIN) * B_FIELDS
    flat = np.empty(n + B_FIELDS)
    start = (-flat.ctypes.data % 64) // flat.itemsize
    return flat[start: start + n].reshape(N_SLOTS, capacity + MARGIN, B_FIELDS)


def table_size(capacity: int) -> int:
    """Entries per bucket's table as first allocated: a few squares wait for two pivots'
    bundles at once (where fronts meet), so a small table that stays in cache; it
    grows when half full."""
    return 1 << int(math.ceil(math.log2(max(512, capacity // 16))))


def new_tables(size: int) -> np.ndarray:
    """Per-bucket hash tables of ``size`` entries, empty (generation -1)."""
    table = np.empty((N_SLOTS, size, 2), dtype=np.int64)
    table[:, :, 1] = -1 << 32
    return table


def queue_capacity(h: int, w: int, n_sites: int) -> int:
    """Bundles per bucket as first allocated (the buckets grow when a front needs more)."""
    return max(1024, 2 * (h + w), 8 * n_sites)


def crossing_rows(capacity: int) -> int:
    """Room for the bundles a half saves at the cut, as first allocated: about one per
    column of the cut (the capacity is at least twice the columns), so that the list
    seldom has to grow."""
    return capacity // 2 + 64


def queue_bytes(capacity: int) -> int:
    """A flood's queue as first allocated: buckets, tables, corner lists, crossings."""
    return (N_SLOTS * (capacity + MARGIN) * B_FIELDS * 8 + N_SLOTS * table_size(capacity) * 16
            + N_SLOTS * (max(256, capacity // 4) + 4 * MARGIN) * 4 + crossing_rows(capacity) * B_FIELDS * 8)
