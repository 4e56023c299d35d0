"""Kernels that publish an updated Dijkstra partition: its fixed-point state (see
dijkstra.py) as float metres and labels on the cells that changed, or over the whole map
with every label's moments summed in the same pass (gridcov.incremental).
"""

from __future__ import annotations

import numba as nb
import numpy as np

from .dijkstra import UNREACHED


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
