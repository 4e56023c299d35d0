"""Multi-source Dijkstra on the 8-connected, no-corner-cutting grid.

Exact Dijkstra with a Dial bucket queue and no heap. Edge lengths are 1 and sqrt(2)
cells. Buckets are one cell of distance wide: the shortest edge is one cell, so no cell
can improve another cell of its own bucket, and the cells of a bucket may be taken in
any order. Pops and pushes are O(1); only three buckets are ever live.

Distances are kept in fixed point with ``shift`` fractional bits: an orthogonal step
adds ``2**shift`` and a diagonal step ``round(sqrt(2) * 2**shift)``. ``shift`` is the
most that cannot overflow on the map (a shortest path visits a cell at most once):
44 bits up to about 130 000 free cells, 41 at a million, 35 at 8192 x 8192. Integer
sums are exact and associative, so two paths with the same numbers of orthogonal and
diagonal steps have bit-equal lengths and an equal-length tie is a true tie, given to
the lowest site index. Paths with different step counts never tie, and their order is
that of exact arithmetic unless their lengths differ by less than about 1e-11
relative. Converted to metres, distances agree with a float64 Dijkstra to about 1e-13.

One int64 array serves as distance and cell state: -1 on obstacles (and the padding
ring), ``UNREACHED`` on free cells not reached yet. A comparison ``new < old`` is then
false for obstacles and settled cells alike, so the kernel needs no separate state.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from .common import SQRT2, diagonal_sides, neighbour

MAX_SHIFT = 44
UNREACHED = np.int64(np.iinfo(np.int64).max)
OBSTACLE_DIST = np.int64(-1)
BUCKET_MARGIN = 8  # a popped cell pushes at most 8 entries


@nb.njit(cache=True, nogil=True)
def init_padded(free, dist, labels, row_start, row_stop, wall_row=-1):
    """Fill rows [row_start, row_stop) of the padded dist/labels from an (H, W) mask.

    Row index is in padded coordinates (0 .. H + 1); rows 0 and H + 1 are the border,
    and so is ``wall_row`` (a map row made a wall for a while; see partition.py)."""
    h, w = free.shape
    pw = w + 2
    one_step = np.uint64(1)
    for pr in range(row_start, row_stop):
        base = np.uint64(pr * pw)
        if pr == 0 or pr == h + 1 or pr == wall_row:
            for pc in range(pw):
                dist[base + np.uint64(pc)] = OBSTACLE_DIST
                labels[base + np.uint64(pc)] = -1
            continue
        dist[base] = OBSTACLE_DIST
        labels[base] = -1
        dist[base + np.uint64(pw - 1)] = OBSTACLE_DIST
        labels[base + np.uint64(pw - 1)] = -1
        row = free[pr - 1]
        for c in range(w):   # unsigned indices and a select: the loop vectorises
            uc = np.uint64(c)
            dist[base + uc + one_step] = UNREACHED if row[uc] else OBSTACLE_DIST
            labels[base + uc + one_step] = -1


@nb.njit(cache=True, nogil=True)
def open_row(free, dist, padded_row):
    """Undo ``wall_row``: the free cells of that padded row become unreached again."""
    w = free.shape[1]
    pw = w + 2
    row = free[padded_row - 1]
    base = padded_row * pw + 1
    for c in range(w):
        if row[c]:
            dist[base + c] = UNREACHED


@nb.njit(cache=True, nogil=True)
def place_sites(dist, labels, seeds, seed_labels):
    """Give each site's cell distance 0 and the site's label; a cell an earlier (lower)
    label already holds stays with it (``seed_labels`` ascend). Returns the flat cells
    that got a site, in order."""
    placed = np.empty(seeds.shape[0], dtype=np.int64)
    n = 0
    for k in range(seeds.shape[0]):
        s = seeds[k]
        if labels[s] >= 0 and dist[s] == 0:
            continue
        labels[s] = seed_labels[k]
        dist[s] = 0
        placed[n] = s
        n += 1
    return placed[:n]


@nb.njit(cache=True, nogil=True, inline="always")
def _record_change(affected, gained, labels, u, lab, upw, pw):
    """Flag the label cell ``u`` is taken from and ``lab``, which gets it, and widen
    ``lab``'s box (padded rows and columns) to ``u``; called before ``labels[u]`` is set.
    Inlined (numba IR) into the queue loop's four relabelling branches: one copy of the
    bookkeeping, the loop compiled as when each branch spelled it out."""
    old = labels[u]
    if old >= 0:
        affected[old] = 1
    affected[lab] = 1
    r = np.int64(u // upw)
    c = np.int64(u) - r * pw
    gained[lab, 0] = min(gained[lab, 0], r)
    gained[lab, 1] = max(gained[lab, 1], r)
    gained[lab, 2] = min(gained[lab, 2], c)
    gained[lab, 3] = max(gained[lab, 3], c)


@nb.njit(cache=True, nogil=True)
def grow(dist, labels, pw, shift, buckets, blen, cursor, seeds, seed_keys, push_ties,
         waypoint, site_rc, row0, col0, affected, gained, limit):
    """Run the bucket queue from ``seeds`` until it is empty (returns 0) or a bucket is
    nearly full (returns 1; enlarge ``buckets`` and call again: ``cursor`` holds where to
    resume).

    ``seeds`` are flat cells whose distance and label are already set, with
    ``seed_keys`` their distances, sorted ascending; each enters the queue when its
    bucket comes up, unless it was lowered meanwhile. From scratch the seeds are the
    sites at distance 0. With ``push_ties`` a cell relabelled by an equal-length path
    from a lower site index is queued again so that its relabelling spreads (needed
    when the cells after it were settled before, as in an incremental update).

    ``cursor`` = [current bucket, position in it, empty buckets in a row, next seed].
    Unless ``waypoint`` is None, ``waypoint[:, v]`` receives the (row, col) of the first
    waypoint of v's shortest path from its site (see ``_first_waypoint_at``; ``site_rc``
    holds the sites' positions in cell coordinates). On a window of a larger map whose
    cell (0, 0) is the map's (row0, col0), ``site_rc`` and the waypoints are the map's.

    ``affected`` (one flag per label) and ``gained`` (per label: min row, max row, min
    col, max col, padded) record what the queue changed, unless they are None:
    every label a cell was taken from or given to is flagged, and each cell given to a
    label widens that label's box (an incremental update then redoes those labels'
    moments alone; see gridcov.incremental).

    ``limit`` (fixed point) is the cutoff of range-limited cells: no cell gets a distance
    above it, so the fronts stop there and the work falls with it.

    None is a type to numba: without waypoints or tracking, their code is not compiled
    into the loop at all (a fresh partition's queue is then 1.15x faster, measured).
    """
    cap = buckets.shape[1] - BUCKET_MARGIN
    # unsigned cell and bucket indices: numba checks every signed index for a negative
    # value to wrap around, which costs 15-20 % here (measured)
    upw = np.uint64(pw)
    one_step = np.uint64(1)
    one = np.int64(1) << shift
    diagonal = np.int64(round(SQRT2 * 2.0 ** shift))
    n_seeds = seeds.shape[0]
    cur = cursor[0]
    i = cursor[1]
    empty_run = cursor[2]
    nxt = cursor[3]
    while True:
        b = cur & 3
        while nxt < n_seeds and (seed_keys[nxt] >> shift) <= cur:
            if blen[b] >= cap:
                cursor[0] = cur
                cursor[1] = i
                cursor[2] = empty_run
                cursor[3] = nxt
                return 1
            s = seeds[nxt]
            if dist[s] == seed_keys[nxt]:
                buckets[b, blen[b]] = s
                blen[b] += 1
            nxt += 1
        if blen[b] == 0:
            empty_run += 1
            if empty_run > 3:
                if nxt >= n_seeds:
                    break
                cur = seed_keys[nxt] >> shift  # skip to the next seed's bucket
                empty_run = 0
                i = 0
                continue
            cur += 1
            i = 0
            continue
        empty_run = 0
        # a cell taken in bucket cur queues cells in buckets cur + 1 (orthogonal steps)
        # and cur + 1 or cur + 2 (diagonal ones) only: those two lengths stay in
        # registers, not a store and a load per push (1.4-2x faster, measured)
        next1 = np.uint64((cur + 1) & 3)
        next2 = np.uint64((cur + 2) & 3)
        n1 = blen[next1]
        n2 = blen[next2]
        stop = blen[b]
        while i < stop:
            if n1 >= cap or n2 >= cap:
                blen[next1] = n1
                blen[next2] = n2
                cursor[0] = cur
                cursor[1] = i
                cursor[2] = empty_run
                cursor[3] = nxt
                return 1
            v = np.uint64(buckets[np.uint64(b), np.uint64(i)])
            i += 1
            dv = dist[v]
            # lowered into an earlier bucket after it was queued: taken there, with the
            # distance and label it has now (any later change queues it again)
            if (dv >> shift) != cur:
                continue
            lab = labels[v]
            if waypoint is not None:
                _first_waypoint_at(np.int64(v), lab, dv, pw, one, diagonal, dist, labels, waypoint,
                                   site_rc, row0, col0)
            if dv + one > limit:       # cutoff: no step from v stays within it
                continue
            north = v - upw
            south = v + upw
            dn = dist[north]
            de = dist[v + one_step]
            ds = dist[south]
            dw = dist[v - one_step]
            # the eight steps spelled out: as loops over tuples of neighbours the
            # queue was 1.2-1.5x slower (measured), one branch for all directions; as
            # calls of one small function, LLVM did not inline it where changes are
            # tracked and an incremental update's queue was 3-4x slower (measured)
            nd = dv + one
            u = north
            if nd < dn:
                if affected is not None:   # what changed, for the update's moments
                    _record_change(affected, gained, labels, u, lab, upw, pw)
                dist[u] = nd
                labels[u] = lab
                buckets[next1, np.uint64(n1)] = u
                n1 += 1
            elif nd == dn and lab < labels[u]:
                if affected is not None:
                    _record_change(affected, gained, labels, u, lab, upw, pw)
                labels[u] = lab
                buckets[next1, np.uint64(n1)] = u
                n1 += push_ties
            u = v + one_step
            if nd < de:
                if affected is not None:   # what changed, for the update's moments
                    _record_change(affected, gained, labels, u, lab, upw, pw)
                dist[u] = nd
                labels[u] = lab
                buckets[next1, np.uint64(n1)] = u
                n1 += 1
            elif nd == de and lab < labels[u]:
                if affected is not None:
                    _record_change(affected, gained, labels, u, lab, upw, pw)
                labels[u] = lab
                buckets[next1, np.uint64(n1)] = u
                n1 += push_ties
            u = south
            if nd < ds:
                if affected is not None:   # what changed, for the update's moments
                    _record_change(affected, gained, labels, u, lab, upw, pw)
                dist[u] = nd
                labels[u] = lab
                buckets[next1, np.uint64(n1)] = u
                n1 += 1
            elif nd == ds and lab < labels[u]:
                if affected is not None:
                    _record_change(affected, gained, labels, u, lab, upw, pw)
                labels[u] = lab
                buckets[next1, np.uint64(n1)] = u
                n1 += push_ties
            u = v - one_step
            if nd < dw:
                if affected is not None:   # what changed, for the update's moments
                    _record_change(affected, gained, labels, u, lab, upw, pw)
                dist[u] = nd
                labels[u] = lab
                buckets[next1, np.uint64(n1)] = u
                n1 += 1
            elif nd == dw and lab < labels[u]:
                if affected is not None:
                    _record_change(affected, gained, labels, u, lab, upw, pw)
                labels[u] = lab
                buckets[next1, np.uint64(n1)] = u
                n1 += push_ties
            if dv + diagonal > limit:  # cutoff
                continue
            # diagonals: only where both orthogonal cells beside the step are free
            nd = dv + diagonal
            later = (nd >> shift) - cur - 1          # 0: bucket cur + 1, 1: cur + 2
            row = np.uint64((cur + 1 + later) & 3)
            n = n1 + (n2 - n1) * later
            start = n
            fn = dn >= 0
            fe = de >= 0
            fs = ds >= 0
            fw = dw >= 0
            u = north + one_step
            du = dist[u] if fn and fe else OBSTACLE_DIST
            if nd < du:
                if affected is not None:   # what changed, for the update's moments
                    _record_change(affected, gained, labels, u, lab, upw, pw)
                dist[u] = nd
                labels[u] = lab
                buckets[row, np.uint64(n)] = u
                n += 1
            elif nd == du and lab < labels[u]:
                if affected is not None:
                    _record_change(affected, gained, labels, u, lab, upw, pw)
                labels[u] = lab
                buckets[row, np.uint64(n)] = u
                n += push_ties
            u = south + one_step
            du = dist[u] if fs and fe else OBSTACLE_DIST
            if nd < du:
                if affected is not None:   # what changed, for the update's moments
                    _record_change(affected, gained, labels, u, lab, upw, pw)
                dist[u] = nd
                labels[u] = lab
                buckets[row, np.uint64(n)] = u
                n += 1
            elif nd == du and lab < labels[u]:
                if affected is not None:
                    _record_change(affected, gained, labels, u, lab, upw, pw)
                labels[u] = lab
                buckets[row, np.uint64(n)] = u
                n += push_ties
            u = south - one_step
            du = dist[u] if fs and fw else OBSTACLE_DIST
            if nd < du:
                if affected is not None:   # what changed, for the update's moments
                    _record_change(affected, gained, labels, u, lab, upw, pw)
                dist[u] = nd
                labels[u] = lab
                buckets[row, np.uint64(n)] = u
                n += 1
            elif nd == du and lab < labels[u]:
                if affected is not None:
                    _record_change(affected, gained, labels, u, lab, upw, pw)
                labels[u] = lab
                buckets[row, np.uint64(n)] = u
                n += push_ties
            u = north - one_step
            du = dist[u] if fn and fw else OBSTACLE_DIST
            if nd < du:
                if affected is not None:   # what changed, for the update's moments
                    _record_change(affected, gained, labels, u, lab, upw, pw)
                dist[u] = nd
                labels[u] = lab
                buckets[row, np.uint64(n)] = u
                n += 1
            elif nd == du and lab < labels[u]:
                if affected is not None:
                    _record_change(affected, gained, labels, u, lab, upw, pw)
                labels[u] = lab
                buckets[row, np.uint64(n)] = u
                n += push_ties
            n1 += (n - start) * (1 - later)
            n2 += (n - start) * later
        blen[next1] = n1
        blen[next2] = n2
        blen[b] = 0
        cur += 1
        i = 0
    cursor[0] = cur
    cursor[1] = 0
    cursor[2] = empty_run
    cursor[3] = nxt
    return 0


@nb.njit(cache=True, nogil=True)
def _first_waypoint_at(v, lab, dv, pw, one, diagonal, dist, labels, waypoint, site_rc, row0, col0):
    """The first point after the site on v's shortest path: v itself where an octile
    path from the site's cell to v is free (the site sees v), else the first waypoint
    of a shortest-path predecessor (the first in direction order), which behind a
    corner is a cell on the ray from the site past that corner."""
    vr = v // pw - 1 + row0
    vc = v % pw - 1 + col0
    sr = int(math.floor(site_rc[lab, 0] + 0.5))
    sc = int(math.floor(site_rc[lab, 1] + 0.5))
    ar = abs(vr - sr)
    ac = abs(vc - sc)
    if dv == max(ar, ac) * one + min(ar, ac) * (diagonal - one):
        waypoint[0, v] = vr
        waypoint[1, v] = vc
        return
    for d in range(8):
        n = neighbour(v, d ^ 2, pw)   # d ^ 2 is the opposite direction: the step n -> v goes d
        dn = dist[n]
        if dn < 0 or labels[n] != lab:
            continue
        if d < 4:
            if dn + one != dv:
                continue
        else:
            if dn + diagonal != dv:
                continue
            # the corner rule, seen from n: the two cells beside the step n -> v
            side_a, side_b = diagonal_sides(n, d, pw)
            if dist[side_a] < 0 or dist[side_b] < 0:
                continue
        waypoint[0, v] = waypoint[0, n]
        waypoint[1, v] = waypoint[1, n]
        return


@nb.njit(cache=True, nogil=True)
def finalize_distance(dist, labels, resolution, shift, start, stop):
    """Turn fixed-point distances into float64 metres in place (same buffer, viewed as
    float64 by the caller afterwards): inf wherever the label is -1."""
    out = dist.view(np.float64)
    scale = resolution / 2.0 ** shift
    for i in range(start, stop):
        ui = np.uint64(i)   # unsigned and a select: the loop vectorises
        out[ui] = np.float64(dist[ui]) * scale if labels[ui] >= 0 else np.inf


def cutoff(radius_m: float, resolution: float, shift: int) -> np.int64:
    """The fixed-point ``limit`` of ``grow`` for a radius in metres: the largest distance
    that finalize_distance turns into no more than ``radius_m`` (UNREACHED for inf)."""
    if not math.isfinite(radius_m):
        return UNREACHED
    scale = resolution / 2.0 ** shift
    if radius_m / scale >= 2.0 ** 62:   # beyond any path on the map
        return np.int64(UNREACHED - 1)
    k = int(radius_m / scale)
    while k > 0 and float(np.float64(k) * scale) > radius_m:
        k -= 1
    while float(np.float64(k + 1) * scale) <= radius_m:
        k += 1
    return np.int64(min(k, int(UNREACHED) - 1))


def fixed_point_shift(free_cells: int) -> int:
    """Fractional bits such that no shortest path on a map with ``free_cells`` free
    cells can overflow an int64 (sqrt(2) per cell at most, with room to add one step)."""
    bound = max(1, free_cells) * 1.5 + 2
    return int(min(MAX_SHIFT, 62 - math.ceil(math.log2(bound))))


def run_queue(dist, labels, pw, shift, seeds, seed_keys, push_ties, waypoint, site_rc,
              want_waypoints, capacity, row0=0, col0=0, affected=None, gained=None, limit=UNREACHED):
    """``grow`` until done, enlarging the buckets whenever it asks; ``affected`` and
    ``gained`` record what changed (see ``grow``), when given; ``limit``: its cutoff."""
    buckets, blen = bucket_store(capacity, dist.shape[0])
    cursor = np.zeros(4, dtype=np.int64)
    while grow(dist, labels, pw, shift, buckets, blen, cursor, seeds, seed_keys, push_ties,
               waypoint if want_waypoints else None, site_rc, row0, col0, affected, gained, limit):
        buckets = enlarge(buckets)


def bucket_store(capacity: int, n_cells: int) -> tuple[np.ndarray, np.ndarray]:
    """Four FIFO buckets of ``capacity`` entries (plus margin) and their lengths; int32
    entries when every flat index fits."""
    dtype = np.int32 if n_cells < 2 ** 31 else np.int64
    return (np.empty((4, capacity + BUCKET_MARGIN), dtype=dtype), np.zeros(4, dtype=np.int64))


def enlarge(buckets: np.ndarray) -> np.ndarray:
    """A bucket store of twice the capacity holding the same entries."""
    bigger = np.empty((4, 2 * (buckets.shape[1] - BUCKET_MARGIN) + BUCKET_MARGIN), dtype=buckets.dtype)
    bigger[:, : buckets.shape[1]] = buckets
    return bigger
