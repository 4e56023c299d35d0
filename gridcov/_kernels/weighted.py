"""Weighted geodesic cells on the 8-connected, no-corner-cutting grid, and free paths.

Power cells give a cell q to the site minimising d_i(q)^2 - w_i, multiplicative cells
to the site minimising d_i(q) / w_i (d the exact grid distance, ties to the lowest
index). Such cells need be neither connected nor star-shaped: the shortest path from
a site to a cell it wins may cross other sites' cells, so one multi-source front that
lets the first site to arrive block the others (the plain Dijkstra) is wrong here.

Instead each site grows a front of its own, a single-source Dijkstra in the fixed point
of :mod:`gridcov._kernels.dijkstra`, and every cell keeps the best (key, site) seen so
far, the *incumbent*, with that site's distance. A front stops growing past a cell
where another site provably wins everything the front could still reach through it:

    **Pruning rule.** Site i pops cell q with its exact distance d_i(q). Let j be a
    site with a known path to q of length D_j >= d_j(q) whose key there beats i's
    (key_j(D_j) < key_i(d_i(q)), or equal keys and j < i). Power cells: if also
    D_j <= d_i(q), i stops at q. Multiplicative cells: if also w_i <= w_j, i stops at q.

    *Proof.* Let x be any cell with a shortest path from i through q, D = d(q, x), so
    d_i(x) = d_i(q) + D, and d_j(x) <= D_j + D (a path through q). Power:
    d_i(x)^2 - w_i - (d_j(x)^2 - w_j) >= [d_i(q)^2 - w_i - (D_j^2 - w_j)]
    + 2 D (d_i(q) - D_j), both terms >= 0 and the first > 0 unless j < i. Multiplicative:
    d_i(x)/w_i - d_j(x)/w_j >= [d_i(q)/w_i - D_j/w_j] + D (1/w_i - 1/w_j), likewise.
    So i loses x to j (or ties it with j < i): no cell i wins has all its shortest paths
    from i through q, and stopping there loses nothing i wins.

    *Exactness.* Every front value is the length of a real path, so it is >= the true
    distance. Take x won by site k and a shortest path k = v_0, ..., v_m = x. If some
    v_t (t < m) were pruned, take the first: v_0 .. v_t were all expanded with exact
    values, so v_t was popped with d_k(v_t) exact and the rule applies, and k loses x,
    a contradiction. So k pops x with its exact distance and key. Every other site's
    value at x is >= its true one, so its key is >= its true key, which loses to k's
    (ties by index included): the incumbent at x ends as k, with d_k(x). The result is
    the brute-force argmin, whatever the order of the fronts and whichever valid
    competitors the rule is tried with.

A front also stops growing past its *reach*: site i can win x only if its key there
is at most the plain nearest site's, hence at most G, the largest such key on the map;
so power fronts stop at d_i = sqrt(G + w_i) and multiplicative ones at d_i = w_i G
(distances only grow along a path, so nothing within the reach is cut off).

Competitors tried at q: the incumbent, and the nearest site of the plain partition
(computed first; its distances are exact, and it prunes a strong site's front early).
Fronts run in order of decreasing weight, so that strong sites' cells are known when
weak sites' fronts run. A power front stops where a site at least as close wins; so
it stays near its own cell. A multiplicative front is stopped only by sites at least
as strong: the strongest site's front sweeps its whole component (it wins far enough
from everyone), the others stop where it wins.

Keys are float64 from the distance in metres: power d * d - w, multiplicative d / w;
cells whose keys differ by rounding only (relative 1e-16) may go either way, as an
exact-arithmetic argmin could not tell them apart either.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from .common import SQRT2, diagonal_sides, neighbour
from .motion import advance

POWER = 0
MULTIPLICATIVE = 1
UNREACHED = np.int64(np.iinfo(np.int64).max)
BUCKET_MARGIN = 8   # a popped cell pushes at most 8 entries


@nb.njit(cache=True, nogil=True)
def key_of(d_fixed, scale, w, kind):
    """The weighted key of a fixed-point distance: power d^2 - w, multiplicative d / w."""
    d = np.float64(d_fixed) * scale
    if kind == POWER:
        return d * d - w
    return d / w


@nb.njit(cache=True, nogil=True)
def _beats(key_a, a, key_b, b):
    return key_a < key_b or (key_a == key_b and a < b)


@nb.njit(cache=True, nogil=True)
def _stops(kind, d_i, key_i, i, w_i, j, d_j, key_j, w_j):
    """The pruning rule: does site j, with a path of fixed-point length d_j and key key_j
    at the cell, win everything site i (exact d_i, key_i) could reach through it?"""
    if j < 0 or j == i or not _beats(key_j, j, key_i, i):
        return False
    if kind == POWER:
        return d_j <= d_i
    return w_i <= w_j


@nb.njit(cache=True, nogil=True)
def _site_waypoint(v, dv, pw, one, diagonal, dist, waypoint, sr, sc, row0, col0):
    """First waypoint of v's shortest path from the front's site at cell (sr, sc): v
    itself where the octile path is free (v seen from the site), else the waypoint of
    the first exact predecessor in direction order (as gridcov._kernels.dijkstra)."""
    vr = v // pw - 1 + row0
    vc = v % pw - 1 + col0
    ar = abs(vr - sr)
    ac = abs(vc - sc)
    if dv == max(ar, ac) * one + min(ar, ac) * (diagonal - one):
        waypoint[0, v] = vr
        waypoint[1, v] = vc
        return
    for d in range(8):
        n = neighbour(v, d ^ 2, pw)   # d ^ 2 is the opposite direction: the step n -> v goes d
        dn = dist[n]
        if dn < 0 or dn == UNREACHED:
            continue
        if d < 4:
            if dn + one != dv:
                continue
        else:
            if dn + diagonal != dv:
                continue
            side_a, side_b = diagonal_sides(n, d, pw)
            if dist[side_a] < 0 or dist[side_b] < 0:
                continue
        waypoint[0, v] = waypoint[0, n]
        waypoint[1, v] = waypoint[1, n]
        return


@nb.njit(cache=True, nogil=True)
def grow_site(dist, seen, touched, pw, shift, site, i, kind, weights, scale, reach, label0, dist0,
              inc_label, inc_dist, inc_key, buckets, blen, cursor, want_waypoints, waypoint,
              out_waypoint, site_rc):
    """Grow site ``i``'s front from flat cell ``site`` with the pruning rule, updating
    the incumbents (``inc_label``, fixed-point ``inc_dist``, ``inc_key``; and
    ``out_waypoint`` with ``want_waypoints``) at every cell it pops.

    ``dist`` is the front's own fixed-point distance (-1 on obstacles, ``UNREACHED``
    elsewhere) and ``seen`` its popped flags; cells it sets are listed in ``touched``
    (``cursor[3]`` of them) for :func:`reset_front`. ``label0``/``dist0``: the plain
    partition's labels and fixed-point distances; ``reach`` the fixed-point distance
    past which the front does not grow. ``waypoint`` is the front's own
    waypoint scratch. Returns 0 when the queue is empty, 1 when a bucket is nearly full
    (enlarge ``buckets`` and call again: ``cursor`` = [bucket, position, empty buckets
    in a row, touched count, started] holds where to resume)."""
    cap = buckets.shape[1] - BUCKET_MARGIN
    one = np.int64(1) << shift
    diagonal = np.int64(round(SQRT2 * 2.0 ** shift))
    w_i = weights[i]
    sr = int(math.floor(site_rc[i, 0] + 0.5))
    sc = int(math.floor(site_rc[i, 1] + 0.5))
    if cursor[4] == 0:   # a fresh start
        cursor[4] = 1
        dist[site] = 0
        touched[cursor[3]] = site
        cursor[3] += 1
        buckets[0, 0] = site
        blen[0] = 1
    cur = cursor[0]
    k = cursor[1]
    empty_run = cursor[2]
    n_touched = cursor[3]
    while True:
        b = cur & 3
        if blen[b] == 0:
            empty_run += 1
            if empty_run > 3:
                break
            cur += 1
            k = 0
            continue
        empty_run = 0
        while k < blen[b]:
            if blen[(b + 1) & 3] >= cap or blen[(b + 2) & 3] >= cap:
                cursor[0] = cur
                cursor[1] = k
                cursor[2] = empty_run
                cursor[3] = n_touched
                return 1
            v = buckets[b, k]
            k += 1
            if seen[v]:
                continue
            seen[v] = 1
            dv = dist[v]
            if want_waypoints:
                _site_waypoint(v, dv, pw, one, diagonal, dist, waypoint, sr, sc, 0, 0)
            key = key_of(dv, scale, w_i, kind)
            j = inc_label[v]
            if j < 0 or j == i or _beats(key, i, inc_key[v], j):
                inc_label[v] = i
                inc_dist[v] = dv
                inc_key[v] = key
                if want_waypoints:
                    out_waypoint[0, v] = waypoint[0, v]
                    out_waypoint[1, v] = waypoint[1, v]
            elif _stops(kind, dv, key, i, w_i, j, inc_dist[v], inc_key[v], weights[j]):
                continue
            if dv > reach:
                continue
            else:
                j0 = label0[v]
                if j0 >= 0 and j0 != i:
                    if _stops(kind, dv, key, i, w_i, j0, dist0[v],
                              key_of(dist0[v], scale, weights[j0], kind), weights[j0]):
                        continue
            dn = dist[v - pw]
            de = dist[v + 1]
            ds = dist[v + pw]
            dw = dist[v - 1]
            nd = dv + one
            nb_ = (nd >> shift) & 3
            for u, du in ((v - pw, dn), (v + 1, de), (v + pw, ds), (v - 1, dw)):
                if nd < du:
                    if du == UNREACHED:
                        touched[n_touched] = u
                        n_touched += 1
                    dist[u] = nd
                    buckets[nb_, blen[nb_]] = u
                    blen[nb_] += 1
            nd = dv + diagonal
            nb_ = (nd >> shift) & 3
            fn = dn >= 0
            fe = de >= 0
            fs = ds >= 0
            fw = dw >= 0
            for u, ok in ((v - pw + 1, fn and fe), (v + pw + 1, fs and fe),
                          (v + pw - 1, fs and fw), (v - pw - 1, fn and fw)):
                if ok:
                    du = dist[u]
                    if nd < du:
                        if du == UNREACHED:
                            touched[n_touched] = u
                            n_touched += 1
                        dist[u] = nd
                        buckets[nb_, blen[nb_]] = u
                        blen[nb_] += 1
        blen[b] = 0
        cur += 1
        k = 0
    cursor[0] = cur
    cursor[1] = 0
    cursor[2] = empty_run
    cursor[3] = n_touched
    return 0


@nb.njit(cache=True, nogil=True)
def plain_keys(label0, dist0, weights, scale, kind, out):
    """Each cell's key for its plain nearest site (inf where none); returns the largest."""
    largest = -np.inf
    for v in range(label0.shape[0]):
        j = label0[v]
        if j < 0:
            out[v] = np.inf
            continue
        key = key_of(dist0[v], scale, weights[j], kind)
        out[v] = key
        if key > largest:
            largest = key
    return largest


@nb.njit(cache=True, nogil=True)
def reset_front(dist, seen, touched, n_touched):
    """Undo a front's marks on the cells it touched: ready for the next site."""
    for t in range(n_touched):
        v = touched[t]
        dist[v] = UNREACHED
        seen[v] = 0


@nb.njit(cache=True, nogil=True)
def merge_incumbents(label_a, dist_a, key_a, label_b, dist_b, key_b, in_b, want_waypoints, wp_a, wp_b):
    """Keep in ``a`` the better of the two incumbents at every cell (ties to the lower
    site): the result of fronts run in two groups, each from the plain partition.
    ``in_b[i]``: site i's front ran in group b (only a site's own front sets waypoints)."""
    for v in range(label_a.shape[0]):
        lb = label_b[v]
        if lb < 0:
            continue
        if lb == label_a[v] or _beats(key_b[v], lb, key_a[v], label_a[v]):
            label_a[v] = lb
            dist_a[v] = dist_b[v]
            key_a[v] = key_b[v]
            if want_waypoints and in_b[lb]:
                wp_a[0, v] = wp_b[0, v]
                wp_a[1, v] = wp_b[1, v]


@nb.njit(cache=True, nogil=True)
def keep_best_field(best_label, best_key, best_value, value, label, w, kind, want_waypoints, best_wp, wp):
    """Fold one site's field (metres, inf where unreached) into the running argmin of
    keys; sites come in index order, so an equal key keeps the earlier (lower) site."""
    for v in range(value.shape[0]):
        t = value[v]
        if not t < np.inf:
            continue
        key = t * t - w if kind == POWER else t / w
        if best_label[v] < 0 or key < best_key[v]:
            best_label[v] = label
            best_key[v] = key
            best_value[v] = t
            if want_waypoints:
                best_wp[0, v] = wp[0, v]
                best_wp[1, v] = wp[1, v]


# -- shortest free paths for robots whose path may leave their own cell ----------------------
@nb.njit(cache=True, nogil=True)
def free_path(dist, seen, parent, touched, pw, shift, start, goal, goal_r, goal_c, out):
    """A shortest path on the 8-connected no-corner-cutting grid from flat cell
    ``start`` to ``goal`` (A* in fixed point with the octile distance to the goal, which
    is consistent, so the first pop of the goal is a shortest path); ``dist`` holds -1
    on obstacles and ``UNREACHED`` on free cells, and is restored before returning.
    Writes the path's flat cells, ``start`` first, into ``out``; returns how many (0
    when the goal cannot be reached)."""
    one = np.int64(1) << shift
    diagonal = np.int64(round(SQRT2 * 2.0 ** shift))
    heap = [(np.int64(0), np.int64(0), np.int64(start))]
    heap.pop()
    n_touched = 0
    dist[start] = 0
    parent[start] = -1
    touched[n_touched] = start
    n_touched += 1
    r = start // pw - 1
    c = start % pw - 1
    ar = abs(r - goal_r)
    ac = abs(c - goal_c)
    heap.append((max(ar, ac) * one + min(ar, ac) * (diagonal - one), np.int64(0), np.int64(start)))
    found = False
    while len(heap) > 0:
        f, neg_g, v = _heappop(heap)
        if seen[v]:
            continue
        seen[v] = 1
        if v == goal:
            found = True
            break
        dv = dist[v]
        for d in range(8):
            u = neighbour(v, d, pw)
            if dist[u] < 0:
                continue
            if d < 4:
                nd = dv + one
            else:
                side_a, side_b = diagonal_sides(v, d, pw)
                if dist[side_a] < 0 or dist[side_b] < 0:
                    continue
                nd = dv + diagonal
            if nd < dist[u]:
                if dist[u] == UNREACHED:
                    touched[n_touched] = u
                    n_touched += 1
                dist[u] = nd
                parent[u] = v
                ur = u // pw - 1
                uc = u % pw - 1
                ar = abs(ur - goal_r)
                ac = abs(uc - goal_c)
                _heappush(heap, (nd + max(ar, ac) * one + min(ar, ac) * (diagonal - one), -nd, u))
    n = 0
    if found:
        v = goal
        while v >= 0:
            out[n] = v
            n += 1
            v = parent[v]
        for a in range(n // 2):   # start first
            out[a], out[n - 1 - a] = out[n - 1 - a], out[a]
    for t in range(n_touched):
        v = touched[t]
        dist[v] = UNREACHED
        seen[v] = 0
    return n


@nb.njit(cache=True, nogil=True)
def _heappush(heap, item):
    heap.append(item)
    pos = len(heap) - 1
    while pos > 0:
        up = (pos - 1) >> 1
        if item < heap[up]:
            heap[pos] = heap[up]
            pos = up
        else:
            break
    heap[pos] = item


@nb.njit(cache=True, nogil=True)
def _heappop(heap):
    last = heap.pop()
    if len(heap) == 0:
        return last
    top = heap[0]
    n = len(heap)
    pos = 0
    while True:
        child = 2 * pos + 1
        if child >= n:
            break
        if child + 1 < n and heap[child + 1] < heap[child]:
            child += 1
        if heap[child] < last:
            heap[pos] = heap[child]
            pos = child
        else:
            break
    heap[pos] = last
    return top


@nb.njit(cache=True, nogil=True)
def walk_free_all(dist, seen, parent, touched, pw, shift, state, start_flat, goal_flat, start_rc, goal_rc,
                  budgets, path, walked_rc, offsets, moved):
    """gridcov._kernels.motion.walk_all for robots whose shortest path may cross other
    robots' cells (weighted cells): each path is found by :func:`free_path` on the whole
    map (``dist``/``seen``/``parent``/``touched`` its scratch, ``path`` room for the
    longest path) instead of traced down the robot's own cell. ``goal_flat`` -1: the
    robot stays. Returns the points written."""
    n = start_rc.shape[0]
    pts = np.empty((path.shape[0] + 2, 2))
    used = 0
    for i in range(n):
        offsets[i] = used
        if goal_flat[i] < 0:
            walked_rc[used, 0] = start_rc[i, 0]
            walked_rc[used, 1] = start_rc[i, 1]
            used += 1
            moved[i] = 0.0
            continue
        gr = goal_flat[i] // pw - 1
        gc = goal_flat[i] % pw - 1
        k = free_path(dist, seen, parent, touched, pw, shift, start_flat[i], goal_flat[i], gr, gc, path)
        pts[0, 0] = start_rc[i, 0]
        pts[0, 1] = start_rc[i, 1]
        for j in range(k):
            pts[j + 1, 0] = path[j] // pw - 1
            pts[j + 1, 1] = path[j] % pw - 1
        pts[k + 1, 0] = goal_rc[i, 0]
        pts[k + 1, 1] = goal_rc[i, 1]
        room = int(math.ceil(budgets[i])) + 4
        m, length = advance(state, pw, pts, k + 2, budgets[i], walked_rc[used:used + room])
        used += m
        moved[i] = length
    offsets[n] = used
    return used
