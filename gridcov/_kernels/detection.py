"""The paper's detection objective on a window: its ascent direction and the gain of a move.

Falloff codes, as in reduce.accumulate_cost: 1 exp(-d / scale) inside ``radius``; 2
max(0, 1 - d / radius); 3 the indicator d <= radius. Arrays are the flat padded ones of
a window (see gridcov._kernels.common); ``density`` is the window's (H, W) field.
"""

from __future__ import annotations

import numba as nb
import numpy as np


@nb.njit(cache=True, nogil=True)
def falloff(d, kind, scale, radius):
    """f(d), exactly as reduce.accumulate_cost computes it."""
    if kind == 1:
        return np.exp(-d / scale) if d <= radius else 0.0
    if kind == 2:
        return 1.0 - d / radius if d < radius else 0.0
    return 1.0 if d <= radius else 0.0


@nb.njit(cache=True, nogil=True)
def ascent_sums(labels, dist, density, waypoint, site_rc, pw, me, kind, scale, radius, shell, out):
    """Over the cells of label ``me``: out[0:2] += w phi u and out[2] += w phi, u the unit
    (x, y) direction of the cell's shortest path's first step, w the weight of the
    gradient of sum_i integral over V_i of f(d) phi: -f'(d) inside the radius, plus the
    jump of f at the radius spread over the band |d - radius| < ``shell`` by a triangle
    of unit integral (the boundary integral over V_i ∩ dB(p_i, radius), by co-area)."""
    h, w = density.shape
    if kind == 1:
        jump = np.exp(-radius / scale)
    elif kind == 2:
        jump = 0.0
    else:
        jump = 1.0
    for r in range(h):
        base = (r + 1) * pw + 1
        for c in range(w):
            i = base + c
            if labels[i] != me:
                continue
            d = dist[i]
            weight = 0.0
            if d <= radius:
                if kind == 1:
                    weight = np.exp(-d / scale) / scale
                elif kind == 2:
                    weight = 1.0 / radius
            x = abs(d - radius)
            if jump > 0.0 and x < shell:
                weight += jump * (1.0 - x / shell) / shell
            if weight == 0.0:
                continue
            ux = waypoint[1, i] - site_rc[me, 1]
            uy = site_rc[me, 0] - waypoint[0, i]
            norm = np.sqrt(ux * ux + uy * uy)
            if norm == 0:
                continue
            wp = weight * density[r, c]
            out[0] += wp * ux / norm
            out[1] += wp * uy / norm
            out[2] += wp


@nb.njit(cache=True, nogil=True)
def gain(before, after, density, pw, kind, scale, radius):
    """sum over the window of (f(after) - f(before)) phi, cell by cell in raster order:
    cells whose distance did not change add an exact 0. ``before`` and ``after`` are
    distances to the nearest robot in metres (inf beyond the cutoff)."""
    h, w = density.shape
    total = 0.0
    for r in range(h):
        base = (r + 1) * pw + 1
        for c in range(w):
            i = base + c
            if before[i] == after[i]:
                continue
            total += (falloff(after[i], kind, scale, radius) - falloff(before[i], kind, scale, radius)) * density[r, c]
    return total
