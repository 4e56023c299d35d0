"""Kernels of deploy's search: k-means++ seeding scores and draws, removal costs.

Each does in one pass what numpy did in several, with the same arithmetic in the same
order, so the results are numpy's bits (tests compare them with the numpy formulas).
"""

from __future__ import annotations

import numba as nb
import numpy as np


@nb.njit(cache=True, nogil=True)
def seeding_scores(dist, flat, scale, weights, score):
    """``score[m] = weights[m] * d * d``, d = ``dist[flat[m]] * scale`` (fixed point to
    metres), as ``weights * d * d`` in numpy."""
    for m in range(flat.shape[0]):
        d = np.float64(dist[flat[m]]) * scale
        score[m] = weights[m] * d * d
    return 0


@nb.njit(cache=True, nogil=True)
def draw_index(score, total, u, cdf):
    """The index numpy's ``Generator.choice(len(score), p=score / total)`` picks for
    its uniform draw ``u``: the first m with ``cdf[m] / cdf[-1] > u``, cdf the running
    sum of ``score / total`` (its cumsum, summed in order; ``cdf`` is scratch of
    score's length). The ratios do not fall with m, so a binary search finds it."""
    n = score.shape[0]
    c = 0.0
    for m in range(n):
        c += score[m] / total
        cdf[m] = c
    last = cdf[n - 1]
    lo, hi = 0, n
    while lo < hi:
        mid = (lo + hi) // 2
        if cdf[mid] / last > u:
            hi = mid
        else:
            lo = mid + 1
    return lo


@nb.njit(cache=True, nogil=True)
def removal_sums(labels, dist, second, density, pw, out, unreachable):
    """Per label, in raster order: the sum over its cells of phi (d2^2 - d^2), d2 the
    distance to the nearest other site (``second``; a cell no other site reaches adds
    -phi d^2 and, with phi > 0, marks its label ``unreachable``). ``density`` is (H, W);
    the other arrays are flat padded."""
    h, w = density.shape
    for r in range(h):
        base = (r + 1) * pw + 1
        for c in range(w):
            v = base + c
            k = labels[v]
            if k < 0:
                continue
            phi = density[r, c]
            d = dist[v]
            d2 = second[v]
            if np.isfinite(d2):
                out[k] += phi * (d2 * d2 - d * d)
            else:
                out[k] += phi * (0.0 - d * d)
                if phi > 0:
                    unreachable[k] = True
    return 0


@nb.njit(cache=True, nogil=True)
def fixed_point_from_metres(metres, labels, scale, pw, boxes, spans, dist, out_labels):
    """The incremental partition's state (fixed-point ``dist``, ``out_labels``) made that
    of a published partition (``metres`` = fixed point times ``scale``, ``labels``) on
    some boxes (min row, max row, min col, max col of the map), within each row's span
    of free cells (outside it nothing ever changes). Walls keep their value; free cells
    without a label become unreached (int64 max)."""
    unreached = np.iinfo(np.int64).max
    for b in range(boxes.shape[0]):
        for r in range(boxes[b, 0], boxes[b, 1] + 1):
            base = (r + 1) * pw + 1
            for i in range(base + max(boxes[b, 2], spans[r, 0]), base + min(boxes[b, 3], spans[r, 1]) + 1):
                lab = labels[i]
                out_labels[i] = lab
                if lab >= 0:
                    dist[i] = np.int64(np.rint(metres[i] / scale))
                elif dist[i] >= 0:
                    dist[i] = unreached
    return 0
