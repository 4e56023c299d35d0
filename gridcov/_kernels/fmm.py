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

from .common import segment_is_free

OBSTACLE = np.uint8(0)
FAR = np.uint8(1)
TRIAL = np.uint8(2)
FROZEN = np.uint8(3)
SEED = np.uint8(4)   # exact seed value, waiting in the queue; never recomputed
UNLABELLED = np.int32(np.iinfo(np.int32).min)  # ~UNLABELLED is larger than any site
_MARGIN = 8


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
          buckets, blen, cursor, want_waypoints, site_rc, visible_slack, limit=np.inf):
    """Freeze cells in bucket order until the queue is empty (returns 0) or a bucket may
    be full (returns 1; enlarge ``buckets`` and call again with the same cursor).

    ``labels`` holds a frozen cell's site as is and a waiting cell's site complemented
    (``~site``, negative), ``UNLABELLED`` elsewhere: ``labels[n] == site`` alone says
    "n is frozen and belongs to site". Freezing v changes only the candidate of v's site
    at its neighbours (the candidates of other sites there depend on cells that did
    not change), so only that one is recomputed and compared with the current best.

    ``limit`` (metres) is the cutoff of range-limited cells: a time above it is never
    given, so the fronts stop there.
    """
    n_buckets = buckets.shape[0]
    mask = n_buckets - 1
    cap = buckets.shape[1] - _MARGIN
    h = resolution
    inv_width = 1.0 / bucket_width
    cur = cursor[0]
    i = cursor[1]
    empty_run = cursor[2]
    fullest = 0
    for s in range(n_buckets):
        fullest = max(fullest, blen[s])
    while True:
        b = cur & mask
        if blen[b] == 0:
            empty_run += 1
            if empty_run > n_buckets:
                break
            cur += 1
            i = 0
            continue
        empty_run = 0
        while i < blen[b]:
            if fullest >= cap:  # a bound: drained buckets are not subtracted
                cursor[0] = cur
                cursor[1] = i
                cursor[2] = empty_run
                return 1
            v = buckets[b, i]
            i += 1
            sv = state[v]
            if sv != TRIAL and sv != SEED:
                continue
            state[v] = FROZEN
            lab = ~labels[v]
            labels[v] = lab
            if want_waypoints and sv == TRIAL:
                _first_waypoint_at(v, lab, T, labels, pw, resolution, waypoint, site_rc,
                                   visible_slack)
            for q in range(4):
                if q == 0:
                    u = v - pw
                elif q == 1:
                    u = v + 1
                elif q == 2:
                    u = v + pw
                else:
                    u = v - 1
                su = state[u]
                if su != FAR and su != TRIAL:
                    continue
                # x axis: the smaller frozen E/W neighbour of this site; y axis: N/S
                te = T[u + 1] if labels[u + 1] == lab else np.inf
                tw = T[u - 1] if labels[u - 1] == lab else np.inf
                tn = T[u - pw] if labels[u - pw] == lab else np.inf
                ts = T[u + pw] if labels[u + pw] == lab else np.inf
                if te <= tw:
                    b0 = te
                    n0 = u + 1
                    step0 = 1
                else:
                    b0 = tw
                    n0 = u - 1
                    step0 = -1
                if tn <= ts:
                    b1 = tn
                    n1 = u - pw
                    step1 = -pw
                else:
                    b1 = ts
                    n1 = u + pw
                    step1 = pw
                has0 = b0 < np.inf
                has1 = b1 < np.inf
                a0 = 1.0
                a1 = 1.0
                if order == 2:
                    if has0 and labels[n0 + step0] == lab and T[n0 + step0] <= b0:
                        a0 = 2.25
                        b0 = (4.0 * b0 - T[n0 + step0]) * (1.0 / 3.0)
                    if has1 and labels[n1 + step1] == lab and T[n1 + step1] <= b1:
                        a1 = 2.25
                        b1 = (4.0 * b1 - T[n1 + step1]) * (1.0 / 3.0)
                t, w0, w1 = _solve(b0, a0, has0, b1, a1, has1, h)
                if t > limit:          # cutoff
                    continue
                t_old = T[u]
                if t < t_old or (t == t_old and lab < ~labels[u]):
                    T[u] = t
                    labels[u] = ~lab
                    state[u] = TRIAL
                    bucket = int(t * inv_width)
                    if bucket < cur:
                        bucket = cur
                    # an entry waiting in this same bucket already stands for u
                    if su == FAR or bucket < max(cur, int(t_old * inv_width)):
                        slot = bucket & mask
                        buckets[slot, blen[slot]] = u
                        blen[slot] += 1
                        if blen[slot] > fullest:
                            fullest = blen[slot]
        blen[b] = 0
        cur += 1
        i = 0
    cursor[0] = cur
    cursor[1] = 0
    cursor[2] = empty_run
    return 0


# names the fast-marching setup in gridcov.partition uses
seed_sites = _seed
BUCKET_MARGIN = _MARGIN
