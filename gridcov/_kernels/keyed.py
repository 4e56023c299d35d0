"""The Dijkstra queue of gridcov._kernels.dijkstra on one array of keys.

A key is a cell's fixed-point distance shifted left by ``label_bits`` with its label in
the low bits: ``(dist << label_bits) | label``. Comparing keys compares distances and
then labels, which is the queue's whole rule (lower, or give an equal-length tie to the
lower label), so a step is one add, one compare and one store, and the labels array is
not touched until the end. The result is the same, bit for bit: a cell's label is the
lowest site index among those at its shortest distance, however the queue reaches it.

The keys hold ``label_bits`` fewer bits of distance than the fixed-point form: the queue
stops (returns 2) before a distance could overflow them, and the caller starts again
with the plain queue. Keys are -1 on obstacles and ``UNREACHED`` on free cells not
reached yet, as distances are there.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from .common import SQRT2
from .dijkstra import BUCKET_MARGIN, OBSTACLE_DIST, UNREACHED, bucket_store, enlarge

OVERFLOW = 2   # grow_keys's answer when distances no longer fit the keys


def label_bits(n_sites: int) -> int:
    """Bits that hold every label 0 .. n_sites - 1."""
    return max(0, int(n_sites) - 1).bit_length()


def last_bucket(shift: int, bits: int) -> int:
    """The last bucket (whole cells of distance) the keys can hold with room for a
    step: below it no key reaches 2**62."""
    return (1 << (62 - shift - bits)) - 4


def limit_key(limit, bits: int) -> np.int64:
    """``grow``'s cutoff ``limit`` (fixed point) as a key bound: a key is within it when
    its distance is (UNREACHED, no limit, stays UNREACHED)."""
    limit = int(limit)
    if limit >= int(UNREACHED) >> bits:
        return UNREACHED
    return np.int64((limit << bits) | ((1 << bits) - 1))


@nb.njit(cache=True, nogil=True)
def init_keys(free, keys, row_start, row_stop, wall_row=-1):
    """Rows [row_start, row_stop) of the padded keys from an (H, W) mask (padded row
    indices; rows 0 and H + 1 are the border and so is ``wall_row``)."""
    h, w = free.shape
    pw = w + 2
    one_step = np.uint64(1)
    for pr in range(row_start, row_stop):
        base = np.uint64(pr * pw)
        if pr == 0 or pr == h + 1 or pr == wall_row:
            for pc in range(pw):
                keys[base + np.uint64(pc)] = OBSTACLE_DIST
            continue
        keys[base] = OBSTACLE_DIST
        keys[base + np.uint64(pw - 1)] = OBSTACLE_DIST
        row = free[pr - 1]
        for c in range(w):
            uc = np.uint64(c)
            keys[base + uc + one_step] = UNREACHED if row[uc] else OBSTACLE_DIST


@nb.njit(cache=True, nogil=True)
def place_keys(keys, seeds, seed_labels, shift, bits):
    """Sites at distance 0 with their labels; a cell an earlier (lower) label already
    holds stays with it (``seed_labels`` ascend). Returns the cells placed, in order."""
    placed = np.empty(seeds.shape[0], dtype=np.int64)
    one = np.int64(1) << (shift + bits)
    n = 0
    for k in range(seeds.shape[0]):
        s = seeds[k]
        if 0 <= keys[s] < one:
            continue
        keys[s] = np.int64(seed_labels[k])
        placed[n] = s
        n += 1
    return placed[:n]


@nb.njit(cache=True, nogil=True)
def _lower(u, nk, ku, keys, buckets, row, n, push_all, sh, bounds):
    """Lower cell ``u`` (key ``ku``) to key ``nk`` if that is less and queue it at
    position ``n`` of bucket ``row``; returns the bucket's new length. A cell already
    queued in that bucket is not queued twice (it is taken with the key it has then),
    unless ``push_all`` (cells settled before this queue began, as in a join). Unless
    ``bounds`` is None (that code then compiles away), cells outside the flat range
    [bounds[0], bounds[1]) are left alone, as obstacles are."""
    if bounds is not None:   # a select, not a branch: this function must stay inlined
        ku = ku if (u >= bounds[0]) & (u < bounds[1]) else OBSTACLE_DIST
    if nk < ku:
        keys[u] = nk
        buckets[row, np.uint64(n)] = u
        # branch-free: with a branch here LLVM stops inlining this (10x slower, measured)
        return n + (push_all | ((ku >> sh) != (nk >> sh)))
    return n


@nb.njit(cache=True, nogil=True)
def grow_keys(keys, pw, shift, bits, buckets, blen, cursor, seeds, seed_keys, push_all, limit, last, bounds):
    """dijkstra.grow on keys, without waypoints or tracking: returns 0 when the queue is
    empty, 1 when a bucket is nearly full (enlarge ``buckets``, call again), OVERFLOW
    when the next bucket is beyond ``last`` (see ``last_bucket``). ``seeds`` are cells
    whose keys are set, ``seed_keys`` those keys in ascending bucket order; ``limit``
    the cutoff as a key (see ``limit_key``); ``bounds``: None, or the flat range
    (uint64) of the only cells it may change (another thread may be changing the rest:
    their keys are then read only where they decide nothing, see gridcov.halves)."""
    cap = buckets.shape[1] - BUCKET_MARGIN
    upw = np.uint64(pw)
    one_step = np.uint64(1)
    sh = shift + bits
    one = np.int64(1) << sh
    diagonal = np.int64(round(SQRT2 * 2.0 ** shift)) << bits
    n_seeds = seeds.shape[0]
    cur = cursor[0]
    i = cursor[1]
    empty_run = cursor[2]
    nxt = cursor[3]
    while True:
        if cur > last:
            cursor[0] = cur
            cursor[1] = i
            cursor[2] = empty_run
            cursor[3] = nxt
            return OVERFLOW
        b = cur & 3
        while nxt < n_seeds and (seed_keys[nxt] >> sh) <= cur:
            if blen[b] >= cap:
                cursor[0] = cur
                cursor[1] = i
                cursor[2] = empty_run
                cursor[3] = nxt
                return 1
            s = seeds[nxt]
            if keys[s] == seed_keys[nxt]:
                buckets[b, blen[b]] = s
                blen[b] += 1
            nxt += 1
        if blen[b] == 0:
            empty_run += 1
            if empty_run > 3:
                if nxt >= n_seeds:
                    break
                cur = seed_keys[nxt] >> sh
                empty_run = 0
                i = 0
                continue
            cur += 1
            i = 0
            continue
        empty_run = 0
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
            kv = keys[v]
            if (kv >> sh) != cur:    # lowered into an earlier bucket after it was queued
                continue
            nk = kv + one
            if nk > limit:
                continue
            north = v - upw
            south = v + upw
            kn = keys[north]
            east = v + one_step
            west = v - one_step
            ke = keys[east]
            ks = keys[south]
            kw = keys[west]
            n1 = _lower(north, nk, kn, keys, buckets, next1, n1, push_all, sh, bounds)
            n1 = _lower(east, nk, ke, keys, buckets, next1, n1, push_all, sh, bounds)
            n1 = _lower(south, nk, ks, keys, buckets, next1, n1, push_all, sh, bounds)
            n1 = _lower(west, nk, kw, keys, buckets, next1, n1, push_all, sh, bounds)
            nk = kv + diagonal
            if nk > limit:
                continue
            later = (nk >> sh) - cur - 1          # 0: bucket cur + 1, 1: cur + 2
            row = np.uint64((cur + 1 + later) & 3)
            n = n1 + (n2 - n1) * later
            start = n
            fn = kn >= 0
            fe = ke >= 0
            fs = ks >= 0
            fw = kw >= 0
            # loaded whatever the corner rule says, then a select: 1-4 % faster (measured)
            u = north + one_step
            ku = keys[u]
            ku = ku if fn & fe else OBSTACLE_DIST
            n = _lower(u, nk, ku, keys, buckets, row, n, push_all, sh, bounds)
            u = south + one_step
            ku = keys[u]
            ku = ku if fs & fe else OBSTACLE_DIST
            n = _lower(u, nk, ku, keys, buckets, row, n, push_all, sh, bounds)
            u = south - one_step
            ku = keys[u]
            ku = ku if fs & fw else OBSTACLE_DIST
            n = _lower(u, nk, ku, keys, buckets, row, n, push_all, sh, bounds)
            u = north - one_step
            ku = keys[u]
            ku = ku if fn & fw else OBSTACLE_DIST
            n = _lower(u, nk, ku, keys, buckets, row, n, push_all, sh, bounds)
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
def split_keys(keys, labels, bits, start, stop):
    """Keys into the fixed-point distances (in place) and labels of dijkstra.grow, on
    flat cells [start, stop)."""
    mask = (np.int64(1) << bits) - 1
    for i in range(start, stop):
        ui = np.uint64(i)
        k = keys[ui]
        reached = k >= 0 and k != UNREACHED
        labels[ui] = np.int32(k & mask) if reached else np.int32(-1)
        keys[ui] = k >> bits if reached else k


@nb.njit(cache=True, nogil=True)
def keys_to_metres(keys, labels, bits, resolution, shift, start, stop):
    """Keys into float64 metres (in place: the caller views the buffer as float64
    afterwards; inf where unreached) and labels (-1 there), on flat cells [start, stop):
    split_keys and dijkstra.finalize_distance in one pass, with the same arithmetic."""
    out = keys.view(np.float64)
    scale = resolution / 2.0 ** shift
    mask = (np.int64(1) << bits) - 1
    for i in range(start, stop):
        ui = np.uint64(i)
        k = keys[ui]
        reached = k >= 0 and k != UNREACHED
        labels[ui] = np.int32(k & mask) if reached else np.int32(-1)
        out[ui] = np.float64(k >> bits) * scale if reached else np.inf


def run_keys(keys, pw, shift, bits, seeds, seed_keys, push_all, capacity, limit=UNREACHED, bounds=None) -> bool:
    """``grow_keys`` until done, enlarging the buckets whenever it asks; False when the
    distances outgrew the keys (the caller starts again with dijkstra.run_queue)."""
    buckets, blen = bucket_store(capacity, keys.shape[0])
    cursor = np.zeros(4, dtype=np.int64)
    last = last_bucket(shift, bits)
    bound = limit_key(limit, bits)
    while True:
        answer = grow_keys(keys, pw, shift, bits, buckets, blen, cursor, seeds, seed_keys, push_all, bound, last,
                           None if bounds is None else np.asarray(bounds, dtype=np.uint64))
        if answer == 0:
            return True
        if answer == OVERFLOW:
            return False
        buckets = enlarge(buckets)
