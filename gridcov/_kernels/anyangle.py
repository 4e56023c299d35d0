"""Exact geodesic distances on an occupancy grid: the any-angle engine.

Model. Occupied cells are closed unit squares, the outside of the map is occupied, and
a path may touch an obstacle's boundary but may not pass through a point where two
occupied cells meet only at a corner. A shortest path from a site to a point is a
polyline that bends only at *convex corners*: grid vertices with exactly one occupied
cell among the four around them. Its last bend (or the site) is the point's *pivot*.

Coordinates. The kernel works in vertex coordinates: cell (r, c) is the square
[r, r + 1] x [c, c + 1] (y = row, down; x = column, right), its centre is
(r + 0.5, c + 0.5) and grid vertices are the integer points. Distances are in cells.

The flood. Work items are *bundles*: (square u, pivot v, an interval of ray directions
from v) meaning "these rays leave v and reach u without touching the inside of an
obstacle or passing through a pinch". A bundle is keyed by D(v) + |centre(u) - v| and
processed in order of a bucket queue (buckets ``BUCKET_WIDTH`` cells wide, FIFO inside).
Processing it

* gives u's centre the value D(v) + |centre - v| when the ray to the centre is in the
  interval (the interval *is* the visibility certificate: exact, no line walk);
* offers D(v) + |k - v| to every convex corner k of the square whose ray is in it;
* passes the rays on through each edge of the square that they leave by into the free
  square beyond (interval intersected with the edge's cone). Rays into an occupied
  square stop; a ray through a vertex is in the closed cones of both edges, so it goes
  on through whichever side square is free, and stops at a pinch, where neither is.

Why it is exact (not only usually right). Let R(v) be the set of points whose shortest
path has pivot v; R(v) is star-shaped from v (a prefix of a shortest path is one). For
any point y of R(v) the segment v-y lies in R(v), and the squares it crosses form a
chain of edge-adjacent free squares, each meeting R(v); the flood follows every such
chain with that ray in its interval, and it drops a bundle only where it provably cannot
matter:

* pruning: a point y of square u has d(y) <= d(centre) + |y - centre| (the square is
  free), and D(v) + |centre - v| <= D(v) + |y - v| + |y - centre|, so if
  D(v) + |centre - v| > d(centre) + 2 * 0.70711 (any upper bound of d(centre)) then v
  is no point's pivot in u and nothing behind u along these rays is in R(v) either;
* taut cones: a corner c whose best path arrives along direction a can be the pivot
  only of points in the cone between a and the far edge of its obstacle cell: a bend
  elsewhere has a shortcut on the free side of c, strictly shorter. So its bundles start
  in that cone. This holds even when another path of the same length arrives from
  another direction: the shortcut of the first is shorter than the second's bend too,
  so ties need no more cones (near ties within rounding cost at most rounding).

So every cell's centre gets the value of its true pivot, and its distance is the minimum
over all the values it was offered: exact to rounding. Corners are finalized in order,
as in Dijkstra: a bundle keyed K offers a corner at least K - 0.70711, so a corner
whose value plus 0.70711 lies below the end of the bucket just drained is final, and
its own bundles start then (their keys lie in later buckets).

Deduplication. A square is reached by a pivot's rays through up to three edges; a
bundle still waiting in the queue for the same (square, pivot) absorbs a new one whose
interval touches or overlaps its own (the union is then again an interval). Otherwise
the new one waits separately; the result is the same either way. The waiting bundle is
found through its square (``where``: the newest bundle queued for it, next to the cells
the front touches anyway); only where two pivots' bundles wait for one square at once
(where fronts meet) does a per-bucket hash table of (square, pivot) find the older.

Memory. The front touches each cell first when it reaches it, far from the cells before
it in memory: the flood asks for the lines of a bundle's cells ``AHEAD`` bundles before
it comes up, keeps only the pivot per cell (its label is the pivot's, set at the end),
and so waits for memory less.

Two cores. On a large map the rows are cut in two halves, each flooded on its own thread
with the other half as outside: bundles whose rays cross the cut are saved, corners on
the cut line wait. A fix-up flood then queues the saved bundles in key order and
finalizes the waiting corners; a corner a half finalized too high (its best path crosses
the cut) is finalized again when a better value reaches it, and floods again. Every value
the halves found is a real path length, and every chain they cut is continued, so the
argument above holds for the whole map.

Ties. A cell takes the smaller value, then the lower site index, then the lower pivot
id, and so does a corner; a corner's value is computed from it and its pivot alone. The
result therefore does not depend on the order in which bundles are processed, nor on the
split: it is the same to the bit.

Hot loops call only inlined scalar helpers that take no arrays (an array argument costs
reference counting per call).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from .anyangle_grid import (AHEAD, B_COL, B_EX, B_EY, B_KEY, B_PIV, B_ROW, B_SX, B_SY, CORNER_BITS,
                            CORNER_BL, CORNER_BR, CORNER_REACH, CORNER_TL, CORNER_TR, CROWDED, FINAL, FREE,
                            PROBE, MARGIN, N_SLOTS, REACHED, SLACK, SLOT_BITS, STAT_DISJOINT, STAT_LATE,
                            STAT_MERGED, STAT_POPPED, STAT_PRUNED, STAT_PUSHED, ccw, prefetch, square_key)
from .anyangle_queue import inject, recall, remember, seed_corner


@nb.njit(cache=True, nogil=True)
def _leave(cursor, cur, i, phase, ci, ii, cj, stats, popped, pushed, merged, pruned, late, disjoint):
    """Note where the flood stands (``cursor``) and add its counters to ``stats``."""
    cursor[0] = cur
    cursor[1] = i
    cursor[2] = phase
    cursor[3] = ci
    cursor[4] = ii
    cursor[5] = cj
    stats[STAT_POPPED] += popped
    stats[STAT_PUSHED] += pushed
    stats[STAT_MERGED] += merged
    stats[STAT_PRUNED] += pruned
    stats[STAT_LATE] += late
    stats[STAT_DISJOINT] += disjoint


@nb.njit(cache=True, nogil=True)
def flood(free, pw, flags, corner_at, dist, piv, py, px, D, plab, parent, pstate, first,
          buckets, blen, where, table, tlen, clist, clen, cursor, inv_w, stats, n_sites,
          r_lo, r_hi, cut_row, fixup, saved, nsaved, inj, cinj, pcell, pgy, pgx, pval, ppiv):
    """Run the queue until it is empty (returns 0) or a bucket, corner list or crossing
    list may be full (returns 1: enlarge and call again; ``cursor`` = [bucket, position,
    phase, corner position, next saved bundle, next saved corner] says where to resume).

    On one half of a split map (rows [r_lo, r_hi)): bundles leaving the half are saved
    in ``saved`` (``nsaved[0]`` of them) instead of queued, and corners on vertex row
    ``cut_row`` are never finalized. The fix-up (``fixup``) queues the saved bundles
    ``inj`` (sorted by key) and lists the corners ``cinj`` (sorted by due bucket) as
    their buckets come up, and may finalize a corner again when a better path reaches
    it: the halves' values are upper bounds, and this flood restores the rest.

    Probes: points (``pgy``, ``pgx``, vertex coordinates) in the cells ``pcell`` (sorted,
    flagged PROBE) get the least value over the bundles whose rays reach them, in
    ``pval``, and its pivot in ``ppiv``, as cell centres do.

    ``where[u]`` (per padded cell) is position << SLOT_BITS | slot of the newest bundle
    queued for square u: a stale entry (its bucket drained, another square's record there
    now) is recognized on the record, so it is never cleared. A waiting bundle that a
    newer one for its square displaces from ``where`` is noted in ``table[slot]``, which
    maps (square, pivot) to the newest such bundle in that bucket: [square << 32 | pivot,
    absolute bucket << 32 | position]; entries of other buckets count as empty, so tables
    are never cleared either. Only CROWDED squares look there."""
    cap = buckets.shape[1] - MARGIN
    ccap = clist.shape[1] - 4 * MARGIN
    xcap = saved.shape[0] - 4
    cur = cursor[0]
    i = cursor[1]
    phase = cursor[2]
    ci = cursor[3]
    ii = cursor[4]
    cj = cursor[5]
    fullest = 0
    cfullest = 0
    tfullest = 0
    tcap = table.shape[1] // 2 - 4 * MARGIN
    n_popped = n_pushed = n_merged = n_pruned = n_late = n_disjoint = 0   # counters, kept in registers
    for s in range(N_SLOTS):
        fullest = max(fullest, blen[s])
        cfullest = max(cfullest, clen[s])
        tfullest = max(tfullest, tlen[s])
    # the cells a bundle reads are first touched when it comes up, far apart in memory:
    # their lines are asked for AHEAD bundles before
    dist_at = dist.ctypes.data
    where_at = where.ctypes.data
    flags_at = flags.ctypes.data
    piv_at = piv.ctypes.data
    while True:
        slot = cur & (N_SLOTS - 1)
        if phase == 0:
            # saved bundles and corners due in this bucket (the fix-up only)
            while ii < inj.shape[0] and int(inj[ii, B_KEY] * inv_w) <= cur:
                if fullest >= cap or tfullest >= tcap:
                    _leave(cursor, cur, i, 0, ci, ii, cj, stats, n_popped, n_pushed, n_merged, n_pruned, n_late,
                           n_disjoint)
                    return 1
                n, t = inject(inj, ii, pw, flags, buckets, blen, where, table, tlen, cur, i, inv_w, stats)
                fullest = max(fullest, n)
                tfullest = max(tfullest, t)
                ii += 1
            while cj < cinj.shape[0] and int((D[cinj[cj]] + CORNER_REACH) * inv_w) <= cur:
                if cfullest >= ccap:
                    _leave(cursor, cur, i, 0, ci, ii, cj, stats, n_popped, n_pushed, n_merged, n_pruned, n_late,
                           n_disjoint)
                    return 1
                clist[slot, clen[slot]] = cinj[cj]
                clen[slot] += 1
                cfullest = max(cfullest, clen[slot])
                cj += 1
            while i < blen[slot]:
                if fullest >= cap or cfullest >= ccap or nsaved[0] >= xcap or tfullest >= tcap:
                    _leave(cursor, cur, i, 0, ci, ii, cj, stats, n_popped, n_pushed, n_merged, n_pruned, n_late,
                           n_disjoint)
                    return 1
                rf = buckets[slot, i, B_ROW]
                cf = buckets[slot, i, B_COL]
                v = int(buckets[slot, i, B_PIV])
                sy = buckets[slot, i, B_SY]
                sx = buckets[slot, i, B_SX]
                ey = buckets[slot, i, B_EY]
                ex = buckets[slot, i, B_EX]
                dv = buckets[slot, i, B_KEY]
                if i + AHEAD < blen[slot]:
                    ua = (int(buckets[slot, i + AHEAD, B_ROW]) + 1) * pw + int(buckets[slot, i + AHEAD, B_COL]) + 1
                    for ub in (ua - pw, ua, ua + pw):
                        prefetch(dist_at + 8 * ub)
                        prefetch(where_at + 4 * ub)
                        prefetch(flags_at + ub)
                    prefetch(piv_at + 4 * ua)
                    for ub in (ua - 1, ua + 1):     # side exits, when on the next or previous line
                        prefetch(dist_at + 8 * ub)
                        prefetch(where_at + 4 * ub)
                i += 1
                n_popped += 1
                full = sy != sy          # a seed: every ray into the square
                r = int(rf)
                c = int(cf)
                u = (r + 1) * pw + c + 1
                vy = py[v]
                vx = px[v]
                dv0 = D[v]
                lv = plab[v]
                # the square's edges relative to v, each vertex's direction by one rounding
                # (integer - v), so that every square sees a vertex in the same direction to
                # the bit: a ray through it is then in one square's interval or the other's
                ty = rf - vy         # top edge
                by = (rf + 1.0) - vy  # bottom edge
                lx = cf - vx         # left edge
                rx = (cf + 1.0) - vx  # right edge
                cy = ty + 0.5
                cx = lx + 0.5
                # the centre, when its ray is among these: a real path of this length
                if full or (ccw(sy, sx, cy, cx) >= 0.0 and ccw(cy, cx, ey, ex) >= 0.0):
                    old = dist[u]
                    if dv < old or (dv == old and (lv < plab[piv[u]] or (lv == plab[piv[u]] and v < piv[u]))):
                        dist[u] = dv
                        piv[u] = v
                if not full and dv > dist[u] + SLACK:
                    n_pruned += 1       # v is no point's pivot in this square
                    continue
                f = flags[u]
                if f & PROBE:
                    k = np.searchsorted(pcell, u)
                    while k < pcell.shape[0] and pcell[k] == u:
                        gy = pgy[k] - vy
                        gx = pgx[k] - vx
                        if full or (ccw(sy, sx, gy, gx) >= 0.0 and ccw(gy, gx, ey, ex) >= 0.0):
                            value = dv0 + math.sqrt(gy * gy + gx * gx)
                            if value < pval[k] or (value == pval[k] and v < ppiv[k]):
                                pval[k] = value
                                ppiv[k] = v
                        k += 1
                if f & CORNER_BITS:
                    for q in range(4):
                        if q == 0:
                            bit, ky, kx, vi = CORNER_TL, ty, lx, u
                        elif q == 1:
                            bit, ky, kx, vi = CORNER_TR, ty, rx, u + 1
                        elif q == 2:
                            bit, ky, kx, vi = CORNER_BL, by, lx, u + pw
                        else:
                            bit, ky, kx, vi = CORNER_BR, by, rx, u + pw + 1
                        if not (f & bit):
                            continue
                        k = n_sites + np.searchsorted(corner_at, vi)
                        if k == v:
                            continue
                        if not (full or (ccw(sy, sx, ky, kx) >= 0.0 and ccw(ky, kx, ey, ex) >= 0.0)):
                            continue
                        # offer corner k the value through v; list it where it becomes due
                        st = pstate[k]
                        if (st & FINAL) and not fixup:
                            continue
                        ay1 = py[k] - vy          # from v to the corner, exact for corner pivots
                        ax1 = px[k] - vx
                        value = dv0 + math.sqrt(ay1 * ay1 + ax1 * ax1)
                        old = D[k]
                        if not (value < old or (value == old and (lv < plab[k] or (lv == plab[k] and v < parent[k])))):
                            continue
                        D[k] = value
                        plab[k] = lv
                        parent[k] = v
                        if st & FINAL:
                            pstate[k] = REACHED   # the fix-up: a better path undoes the finalization
                        elif value == old:
                            continue              # listed already, where this value is due
                        else:
                            pstate[k] = REACHED
                        cs = int((value + CORNER_REACH) * inv_w) & (N_SLOTS - 1)
                        n = clen[cs]
                        clist[cs, n] = k
                        clen[cs] = n + 1
                        if n + 1 > cfullest:
                            cfullest = n + 1
                # exits: an edge is left by the rays when v lies strictly on the square's side
                for q in range(4):
                    if q == 0:       # bottom edge, into the square below: [BL, BR]
                        if by <= 0.0:
                            continue
                        u2, r2, c2 = u + pw, rf + 1.0, cf
                        py1, px1, py2, px2 = by, lx, by, rx
                    elif q == 1:     # top edge: [TR, TL]
                        if ty >= 0.0:
                            continue
                        u2, r2, c2 = u - pw, rf - 1.0, cf
                        py1, px1, py2, px2 = ty, rx, ty, lx
                    elif q == 2:     # right edge: [BR, TR]
                        if rx <= 0.0:
                            continue
                        u2, r2, c2 = u + 1, rf, cf + 1.0
                        py1, px1, py2, px2 = by, rx, ty, rx
                    else:            # left edge: [TL, BL]
                        if lx >= 0.0:
                            continue
                        u2, r2, c2 = u - 1, rf, cf - 1.0
                        py1, px1, py2, px2 = ty, lx, by, lx
                    if not (flags[u2] & FREE):
                        continue
                    if full:
                        s2y, s2x, e2y, e2x = py1, px1, py2, px2
                    else:
                        # the later start and the earlier end
                        if ccw(sy, sx, py1, px1) >= 0.0:
                            s2y, s2x = py1, px1
                        else:
                            s2y, s2x = sy, sx
                        if ccw(py2, px2, ey, ex) >= 0.0:
                            e2y, e2x = py2, px2
                        else:
                            e2y, e2x = ey, ex
                        if ccw(s2y, s2x, e2y, e2x) < 0.0:
                            continue
                    key = square_key(dv0, vy, vx, r2, c2)
                    if r2 < r_lo or r2 >= r_hi:
                        # into the other half: saved for the fix-up (its cells are not ours)
                        saved[nsaved[0], B_ROW] = r2
                        saved[nsaved[0], B_COL] = c2
                        saved[nsaved[0], B_PIV] = v
                        saved[nsaved[0], B_SY] = s2y
                        saved[nsaved[0], B_SX] = s2x
                        saved[nsaved[0], B_EY] = e2y
                        saved[nsaved[0], B_EX] = e2x
                        saved[nsaved[0], B_KEY] = key
                        nsaved[0] += 1
                        continue
                    if key > dist[u2] + SLACK:
                        continue
                    # merge into the bundle for (u2, v) still waiting when the intervals
                    # touch; (u2, v) always falls in the same bucket. ``where[u2]`` points
                    # at the newest bundle queued for u2 (recognized on its record); one it
                    # displaced while waiting is in its bucket's table, and u2 is CROWDED.
                    # anyangle_queue.inject repeats this for the fix-up's saved bundles: one
                    # inlined helper for both made the flood 3.5x slower (reference counts of
                    # its array arguments), 3-7 % compiled without them; so it stays written out
                    kb = int(key * inv_w)
                    ps = kb & (N_SLOTS - 1)
                    at = where[u2]
                    wps = at & (N_SLOTS - 1)
                    wj = at >> SLOT_BITS
                    newest = (at >= 0 and wj < blen[wps] and buckets[wps, wj, B_ROW] == r2
                              and buckets[wps, wj, B_COL] == c2)
                    j = -1
                    if newest and wps == slot and wj < i:
                        newest = False      # already processed
                        if buckets[wps, wj, B_PIV] == v:
                            n_late += 1     # these rays go apart
                    if newest and wps == ps and buckets[wps, wj, B_PIV] == v:
                        j = wj
                    elif flags[u2] & CROWDED:
                        j = recall(table, ps, kb, u2, v)
                        if ps == slot and j >= 0 and j < i:
                            n_late += 1
                            j = -1
                    if j >= 0:
                        oy = buckets[ps, j, B_SY]
                        ox = buckets[ps, j, B_SX]
                        qy = buckets[ps, j, B_EY]
                        qx = buckets[ps, j, B_EX]
                        # the union is an interval when each starts no later than the other ends
                        if ccw(s2y, s2x, qy, qx) >= 0.0 and ccw(oy, ox, e2y, e2x) >= 0.0:
                            if ccw(s2y, s2x, oy, ox) >= 0.0:
                                buckets[ps, j, B_SY] = s2y
                                buckets[ps, j, B_SX] = s2x
                            if ccw(qy, qx, e2y, e2x) >= 0.0:
                                buckets[ps, j, B_EY] = e2y
                                buckets[ps, j, B_EX] = e2x
                            n_merged += 1
                            continue
                        n_disjoint += 1
                    n = blen[ps]
                    buckets[ps, n, B_ROW] = r2
                    buckets[ps, n, B_COL] = c2
                    buckets[ps, n, B_PIV] = v
                    buckets[ps, n, B_SY] = s2y
                    buckets[ps, n, B_SX] = s2x
                    buckets[ps, n, B_EY] = e2y
                    buckets[ps, n, B_EX] = e2x
                    buckets[ps, n, B_KEY] = key
                    blen[ps] = n + 1
                    if newest:
                        # the waiting one stays findable through its bucket's table
                        t = remember(table, tlen, wps, cur + ((wps - cur) & (N_SLOTS - 1)), u2,
                                     int(buckets[wps, wj, B_PIV]), wj)
                        if t > tfullest:
                            tfullest = t
                        flags[u2] |= CROWDED
                    where[u2] = (n << SLOT_BITS) | ps
                    n_pushed += 1
                    if n + 1 > fullest:
                        fullest = n + 1
            blen[slot] = 0
            tlen[slot] = 0
            phase = 1
            ci = 0
        # the bucket is drained: corners whose value + 0.70712 lies in it are final; their
        # first bundles go to the next bucket (their keys and their successors' lie beyond)
        nxt = (cur + 1) & (N_SLOTS - 1)
        while ci < clen[slot]:
            if fullest >= cap:
                _leave(cursor, cur, i, 1, ci, ii, cj, stats, n_popped, n_pushed, n_merged, n_pruned, n_late,
                       n_disjoint)
                return 1
            k = clist[slot, ci]
            ci += 1
            if pstate[k] & FINAL:
                continue
            if int((D[k] + CORNER_REACH) * inv_w) != cur or py[k] == cut_row:
                continue
            n = seed_corner(k, free, py, px, D, parent, pstate, first, buckets, blen, nxt, stats, n_sites)
            if n > fullest:
                fullest = n
        clen[slot] = 0
        phase = 0
        i = 0
        cur += 1
        pending = 0
        for s in range(N_SLOTS):
            pending += blen[s] + clen[s]
        if pending == 0:
            # idle: skip to the next saved bundle or corner, or stop
            nb_ = -1
            if ii < inj.shape[0]:
                nb_ = int(inj[ii, B_KEY] * inv_w)
            if cj < cinj.shape[0]:
                cb = int((D[cinj[cj]] + CORNER_REACH) * inv_w)
                nb_ = cb if nb_ < 0 else min(nb_, cb)
            if nb_ < 0:
                break
            cur = max(cur, nb_)
    _leave(cursor, cur, 0, 0, 0, ii, cj, stats, n_popped, n_pushed, n_merged, n_pruned, n_late, n_disjoint)
    return 0
