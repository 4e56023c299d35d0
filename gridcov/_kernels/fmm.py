"""Fast marching (Sethian) with labels carried by the front.

* Travel time T solves |grad T| = 1 on free cells with the upwind 4-neighbour scheme,
  first or second order (second order where two frozen cells of the same site line up).
* Each site is seeded with its exact Euclidean distance on every free cell within
  ``config.FMM_SEED_RADIUS`` cells of it that it sees in a straight line; a point source
  seeded as one cell costs several per cent of accuracy near the source.
* A cell's value is computed separately from the frozen neighbours of each site that
  borders it and the smallest wins (ties to the lowest site index): the fronts of two
  sites never mix in one update, so distances stay right up to the cell boundaries.
* The queue is an untidy bucket queue (Yatziv, Bartesaghi and Sapiro 2006): FIFO buckets
  ``config.FMM_BUCKET_WIDTH`` cells of travel time wide. Pops and pushes are O(1); cells
  of one bucket are frozen in arrival order, which perturbs T by a fraction of the
  bucket width.
* With ``want_waypoints`` each cell gets the first waypoint of its shortest path
  after the site: the cell itself where its travel time is within
  ``config.FMM_VISIBLE_SLACK`` of the straight-line distance (the site sees it), else
  the waypoint of its upwind neighbour, copied (not averaged: behind a corner the
  waypoint stays on the ray from the site past the corner, with no smearing).

Hot loops call only scalar helpers: a numba call that passes arrays costs far more
than the arithmetic here.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from .. import config
from .anyangle_grid import prefetch
from .common import segment_is_free

OBSTACLE = np.uint8(0)
FAR = np.uint8(1)
TRIAL = np.uint8(2)
FROZEN = np.uint8(3)
SEED = np.uint8(4)   # exact seed value, waiting in the queue; never recomputed
REVISIT = np.uint8(5)        # frozen before a join, waiting to update its neighbours again
FROZEN_AGAIN = np.uint8(6)   # frozen during a join
# the label of a cell no site has reached, kept to the end (the label of unreached cells):
# ~UNLABELLED = 0 is never above a site, so it wins no tie, nor could it (such a cell's
# time is inf)
UNLABELLED = np.int32(-1)
REOPEN_SLACK = 1.0   # cells: a join reopens a cell for its own site only past this
_MARGIN = 8
AHEAD = 8   # queue entries between a prefetch of a cell's neighbourhood and its use


@nb.njit(cache=True, nogil=True, error_model="numpy")
def _solve(b0, a0, has0, b1, a1, has1, h):
    """Upwind time from one value per axis (beta, alpha); returns (t, w0, w1), the
    weights being each axis' share of the upwind gradient.

    alpha is 1 (first order) or 9/4 (second order), so the divisions by sqrt(alpha) and
    by alpha0 + alpha1 are multiplications by constants."""
    if has0 and has1:
        aa = a0 + a1
        bb = a0 * b0 + a1 * b1
        cc = a0 * b0 * b0 + a1 * b1 * b1 - h * h
        disc = bb * bb - aa * cc
        if disc >= 0.0:
            if aa == 2.0:
                inv_aa = 0.5
            elif aa == 3.25:
                inv_aa = 1.0 / 3.25
            else:
                inv_aa = 1.0 / 4.5
            t = (bb + math.sqrt(disc)) * inv_aa
            if t >= b0 and t >= b1:
                return t, a0 * (t - b0), a1 * (t - b1)
    t0 = b0 + (h if a0 == 1.0 else h * (2.0 / 3.0)) if has0 else np.inf
    t1 = b1 + (h if a1 == 1.0 else h * (2.0 / 3.0)) if has1 else np.inf
    if t0 <= t1:
        return t0, 1.0, 0.0
    return t1, 0.0, 1.0


@nb.njit(cache=True, nogil=True)
def _seed(state, T, labels, waypoint, pw, site_rc, radius, resolution, want_waypoints):
    """Exact distances on the free cells each site sees within ``radius`` cells.
    Returns the flat indices of the seeded cells."""
    hp = state.shape[0] // pw
    r_int = int(math.ceil(radius))
    span = 2 * r_int + 1
    seeded = np.empty(site_rc.shape[0] * span * span, dtype=np.int64)
    n_seeded = 0
    for k in range(site_rc.shape[0]):
        pr = site_rc[k, 0]
        pc = site_rc[k, 1]
        r0 = int(math.floor(pr + 0.5))
        c0 = int(math.floor(pc + 0.5))
        for dr in range(-r_int, r_int + 1):
            for dc in range(-r_int, r_int + 1):
                r = r0 + dr
                c = c0 + dc
                if r < 0 or c < 0 or r >= hp - 2 or c >= pw - 2:
                    continue
                i = (r + 1) * pw + c + 1
                if state[i] == OBSTACLE:
                    continue
                er = r - pr
                ec = c - pc
                d = math.sqrt(er * er + ec * ec)
                if d > radius and not (dr == 0 and dc == 0):
                    continue
                if not segment_is_free(state, pw, pr, pc, float(r), float(c)):
                    continue
                t = d * resolution
                if t < T[i] or (t == T[i] and k < ~labels[i]):
                    if state[i] != SEED:
                        seeded[n_seeded] = i
                        n_seeded += 1
                    T[i] = t
                    labels[i] = ~k
                    state[i] = SEED
                    if want_waypoints:
                        waypoint[0, i] = r
                        waypoint[1, i] = c
    return seeded[:n_seeded]


@nb.njit(cache=True, nogil=True)
def _first_waypoint_at(v, lab, T, labels, pw, h, waypoint, site_rc, slack):
    vr = v // pw - 1
    vc = v % pw - 1
    straight = h * math.hypot(vr - site_rc[lab, 0], vc - site_rc[lab, 1])
    if T[v] <= straight * (1.0 + slack):
        waypoint[0, v] = vr
        waypoint[1, v] = vc
        return
    best = -1
    best_t = np.inf
    for n in (v - pw, v + 1, v + pw, v - 1):
        if labels[n] == lab and T[n] < best_t:
            best_t = T[n]
            best = n
    if best >= 0:
        waypoint[0, v] = waypoint[0, best]
        waypoint[1, v] = waypoint[1, best]


@nb.njit(cache=True, nogil=True, error_model="numpy")
def march(state, T, labels, waypoint, pw, resolution, order, bucket_width,
          buckets, blen, cursor, site_rc, visible_slack, seeds, seed_keys, rejoin, limit):
    """Freeze cells in bucket order until the queue is empty (returns 0) or a bucket may
    be full (returns 1; enlarge ``buckets`` and call again with the same cursor).

    ``labels`` holds a frozen cell's site as is and a waiting cell's site complemented
    (``~site``, negative), ``UNLABELLED`` elsewhere: ``labels[n] == site`` alone says
    "n is frozen and belongs to site". Freezing v changes only the candidate of v's site
    at its neighbours (the candidates of other sites there depend on cells that did
    not change), so only that one is recomputed and compared with the current best.

    ``seeds``, sorted by ``seed_keys`` (their travel times), enter the queue when their
    bucket comes up; cells placed in ``buckets`` beforehand are there from the start.
    ``rejoin`` (None, or True in the join of a split march; see
    gridcov._kernels.fmm_split): cells in state REVISIT were frozen before and are
    frozen again, updating their neighbours once more; a cell frozen before (FROZEN or
    REVISIT) is opened again by a lower value of another site, or of its own site by
    more than ``REOPEN_SLACK`` cells (smaller differences are the untidy queue's own,
    and opening for them would redo the whole map); cells frozen in the join are
    FROZEN_AGAIN and stay frozen.

    ``waypoint`` is None, or receives first waypoints (see ``_first_waypoint_at``).
    None is a type to numba: without waypoints or outside a join, their code is not
    compiled into the loop (1.1x faster, measured).

    The queue's order decides where each cell is read, and the map is larger than the
    caches: the rows around the cell ``AHEAD`` entries later are prefetched (1.2-1.3x
    on office 1024^2 and the warehouse, measured; a prefetch never faults, so rows
    off the array's ends are harmless).

    ``cursor`` = [current bucket, position in it, empty buckets in a row, next seed].

    ``limit`` (metres) is the cutoff of range-limited cells: a time above it is never
    given, so the fronts stop there.
    """
    n_buckets = buckets.shape[0]
    mask = n_buckets - 1
    cap = buckets.shape[1] - _MARGIN
    h = resolution
    inv_width = 1.0 / bucket_width
    slack = REOPEN_SLACK * resolution
    # unsigned cell and bucket indices: numba checks every signed index for a negative
    # value to wrap around, a large share of this loop's work
    upw = np.uint64(pw)
    one = np.uint64(1)
    two = np.uint64(2)
    umask = np.uint64(mask)
    frozen_state = FROZEN if rejoin is None else FROZEN_AGAIN
    # a cell not reached yet is reached first from one neighbour, except in a join (cells
    # beside the opened row froze while it was a wall) or under a cutoff (a neighbour
    # may have found u beyond it)
    first_reach = rejoin is None and limit == np.inf
    T_at = T.ctypes.data
    labels_at = labels.ctypes.data
    state_at = state.ctypes.data
    n_seeds = seeds.shape[0]
    cur = cursor[0]
    i = cursor[1]
    empty_run = cursor[2]
    nxt = cursor[3]
    fullest = 0
    for s in range(n_buckets):
        fullest = max(fullest, blen[s])
    while True:
        b = np.uint64(cur) & umask
        while nxt < n_seeds and int(seed_keys[nxt] * inv_width) <= cur:
            if blen[b] >= cap:
                cursor[0] = cur
                cursor[1] = i
                cursor[2] = empty_run
                cursor[3] = nxt
                return 1
            buckets[b, np.uint64(blen[b])] = seeds[nxt]
            blen[b] += 1
            fullest = max(fullest, blen[b])
            nxt += 1
        if blen[b] == 0:
            empty_run += 1
            if empty_run > n_buckets:
                if nxt >= n_seeds:
                    break
                cur = int(seed_keys[nxt] * inv_width)   # skip to the next seed's bucket
                empty_run = 0
                i = 0
                continue
            cur += 1
            i = 0
            continue
        empty_run = 0
        while i < blen[b]:
            if fullest >= cap:  # a bound: drained buckets are not subtracted
                cursor[0] = cur
                cursor[1] = i
                cursor[2] = empty_run
                cursor[3] = nxt
                return 1
            v = np.uint64(buckets[b, np.uint64(i)])
            if i + AHEAD < blen[b]:
                # the cells a later entry reads: its neighbours' and their neighbours' rows
                ahead = np.int64(buckets[b, np.uint64(i + AHEAD)])
                for r in (ahead - 2 * pw, ahead - pw, ahead, ahead + pw, ahead + 2 * pw):
                    prefetch(T_at + 8 * r)
                    prefetch(labels_at + 4 * r)
                for r in (ahead - pw, ahead, ahead + pw):
                    prefetch(state_at + r)
            i += 1
            sv = state[v]
            if sv == TRIAL or sv == SEED:
                lab = ~labels[v]
                labels[v] = lab
            elif rejoin is not None and sv == REVISIT:
                lab = labels[v]
            else:
                continue
            state[v] = frozen_state
            tv = T[v]
            if waypoint is not None and sv == TRIAL:
                _first_waypoint_at(np.int64(v), lab, T, labels, pw, resolution, waypoint, site_rc,
                                   visible_slack)
            for q in range(4):
                if q == 0:
                    u = v - upw
                elif q == 1:
                    u = v + one
                elif q == 2:
                    u = v + upw
                else:
                    u = v - one
                su = state[u]
                if rejoin is not None:
                    was_frozen = su == FROZEN or su == REVISIT
                else:
                    was_frozen = False
                if su != FAR and su != TRIAL and not was_frozen:
                    continue
                if su == FAR and first_reach:
                    # v is the only cell frozen for this site beside u (any other would
                    # have reached u already): the general update below reduces to one
                    # axis, upwind value T[v], second order from the cell beyond v; the
                    # same arithmetic, without reading the other neighbours; u's old
                    # time is inf, so the new one is taken
                    upwind = tv
                    step = h
                    if order == 2:
                        beyond = v + v - u   # (v + v) - u: never below zero
                        if labels[beyond] == lab and T[beyond] <= tv:
                            upwind = (4.0 * tv - T[beyond]) * (1.0 / 3.0)
                            step = h * (2.0 / 3.0)
                    t = upwind + step
                    t_old = np.inf
                else:
                    # x axis: the smaller frozen E/W neighbour of this site; y axis: N/S
                    te = T[u + one] if labels[u + one] == lab else np.inf
                    tw = T[u - one] if labels[u - one] == lab else np.inf
                    tn = T[u - upw] if labels[u - upw] == lab else np.inf
                    ts = T[u + upw] if labels[u + upw] == lab else np.inf
                    # b0, b1: the upwind value on each axis; f0, f1: the cell beyond it
                    if te <= tw:
                        b0 = te
                        f0 = u + two
                    else:
                        b0 = tw
                        f0 = u - two
                    if tn <= ts:
                        b1 = tn
                        f1 = u - upw - upw
                    else:
                        b1 = ts
                        f1 = u + upw + upw
                    has0 = b0 < np.inf
                    has1 = b1 < np.inf
                    a0 = 1.0
                    a1 = 1.0
                    if order == 2:
                        if has0 and labels[f0] == lab and T[f0] <= b0:
                            a0 = 2.25
                            b0 = (4.0 * b0 - T[f0]) * (1.0 / 3.0)
                        if has1 and labels[f1] == lab and T[f1] <= b1:
                            a1 = 2.25
                            b1 = (4.0 * b1 - T[f1]) * (1.0 / 3.0)
                    t, w0, w1 = _solve(b0, a0, has0, b1, a1, has1, h)
                    if t > limit:          # cutoff
                        continue
                    t_old = T[u]
                    if was_frozen:
                        owner = labels[u]
                        if owner == lab:
                            if not t < t_old - slack:
                                continue
                        elif not (t < t_old or (t == t_old and lab < owner)):
                            continue
                    elif not (t < t_old or (t == t_old and lab < ~labels[u])):
                        continue
                T[u] = t
                labels[u] = ~lab
                state[u] = TRIAL
                bucket = int(t * inv_width)
                if bucket < cur:
                    bucket = cur
                # an entry waiting in this same bucket already stands for u
                if su != TRIAL or bucket < max(cur, int(t_old * inv_width)):
                    slot = np.uint64(bucket) & umask
                    buckets[slot, np.uint64(blen[slot])] = u
                    blen[slot] += 1
                    if blen[slot] > fullest:
                        fullest = blen[slot]
        blen[b] = 0
        cur += 1
        i = 0
    cursor[0] = cur
    cursor[1] = 0
    cursor[2] = empty_run
    cursor[3] = nxt
    return 0


@nb.njit(cache=True, nogil=True)
def init_rows(free, state, T, labels, row_start, row_stop):
    """Padded rows [row_start, row_stop) of the state (OBSTACLE or FAR), travel times
    (inf) and labels (UNLABELLED) from an (H, W) mask; rows 0 and H + 1 are the border.
    Every reached cell ends frozen with its site's label, so no pass after the march
    labels the rest. Slices, not loops over cells: they compile to fills and copies."""
    h, w = free.shape
    pw = w + 2
    T[row_start * pw: row_stop * pw] = np.inf
    labels[row_start * pw: row_stop * pw] = UNLABELLED
    for pr in range(row_start, row_stop):
        base = pr * pw
        if pr == 0 or pr == h + 1:
            state[base: base + pw] = OBSTACLE
            continue
        state[base] = OBSTACLE
        state[base + pw - 1] = OBSTACLE
        state[base + 1: base + 1 + w] = free[pr - 1]   # True is 1 = FAR, False 0 = OBSTACLE


def _n_buckets() -> int:
    # live buckets span the seeds' radius plus one cell of travel time, plus slack
    radius = float(config.FMM_SEED_RADIUS)
    return 1 << int(math.ceil(math.log2((radius + 1.0) / float(config.FMM_BUCKET_WIDTH) + 3)))


def march_all(state, T, labels, first, pw, resolution, order, placed, want_waypoints, site_rc,
           seeds=None, rejoin=False, capacity=4096, limit=np.inf):
    """``march`` to the end: ``placed`` cells in their buckets from the start (in order),
    ``seeds`` (sorted by travel time) entering as their buckets come up; ``limit``: the
    cutoff (metres) of range-limited cells."""
    width = resolution * float(config.FMM_BUCKET_WIDTH)
    n_buckets = _n_buckets()
    capacity = max(capacity, len(placed))
    buckets = np.empty((n_buckets, capacity + _MARGIN), dtype=np.int32 if len(T) < 2 ** 31 else np.int64)
    blen = np.zeros(n_buckets, dtype=np.int64)
    slots = (T[placed] / width).astype(np.int64) & (n_buckets - 1)
    for slot in range(n_buckets):
        members = placed[slots == slot]
        buckets[slot, : len(members)] = members
        blen[slot] = len(members)
    if seeds is None:
        seeds = np.zeros(0, dtype=np.int64)
    keys = T[seeds]
    cursor = np.zeros(4, dtype=np.int64)
    while march(state, T, labels, first if want_waypoints else None, pw, resolution, order, width, buckets, blen,
                cursor, site_rc, float(config.FMM_VISIBLE_SLACK), seeds, keys, True if rejoin else None,
                float(limit)):
        bigger = np.empty((n_buckets, 2 * (buckets.shape[1] - _MARGIN) + _MARGIN), dtype=buckets.dtype)
        bigger[:, : buckets.shape[1]] = buckets
        buckets = bigger


# the name the fast-marching setup in gridcov.partition uses
seed_sites = _seed
