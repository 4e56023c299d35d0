"""The cell edges between two sites' cells, and how fast the boundary there moves.

Each edge between cell a (site i) and its east or south neighbour b (site j != i) is a
piece of the boundary between the two cells, one cell side long, with normal n from a
to b. Where i's cell ends, the key difference f = key_i(d_i) - key_j(d_j) changes sign;
its slope along n is estimated from the distances on either side (one-sided
differences within each site's own cells, 1 cell per cell where the cell behind is not
the site's own), and along the side from central differences. A change delta of f
moves a straight boundary by delta / |grad f|; its staircase has sides across both
axes, each family of which alone sweeps the whole area, so a side across axis n counts
with weight (df/dn)^2 / |grad f|^2: the side's *effective slope* is
|grad f|^2 / (df/dn), and a side carries the mass phi h delta / (effective slope).
"""

from __future__ import annotations

import numba as nb

PLAIN = 0
POWER = 1
MULTIPLICATIVE = 2
#: The slope of f along n is taken as at least this fraction of the two key slopes'
#: mean: a boundary met at a grazing angle would otherwise move without bound.
MIN_SLOPE_FRACTION = 0.1


@nb.njit(cache=True, nogil=True)
def _key_slope(d, w, kind):
    """d key / d d at distance d: 1 (plain), 2 d (power), 1 / w (multiplicative)."""
    if kind == POWER:
        return 2.0 * d
    if kind == MULTIPLICATIVE:
        return 1.0 / w
    return 1.0


@nb.njit(cache=True, nogil=True)
def _along(labels, dist, v, step, lab, resolution):
    """d(dist)/dx at v along the axis of ``step``, per metre, from the neighbours of the
    same label (central where both are, one-sided where one is, 0 where none is)."""
    fwd = labels[v + step] == lab
    back = labels[v - step] == lab
    if fwd and back:
        return (dist[v + step] - dist[v - step]) / (2.0 * resolution)
    if fwd:
        return (dist[v + step] - dist[v]) / resolution
    if back:
        return (dist[v] - dist[v - step]) / resolution
    return 0.0


@nb.njit(cache=True, nogil=True)
def count_edges(labels, pw, h, w):
    n = 0
    for r in range(h):
        base = (r + 1) * pw + 1
        for c in range(w):
            v = base + c
            lv = labels[v]
            if lv < 0:
                continue
            le = labels[v + 1]
            if le >= 0 and le != lv:
                n += 1
            ls = labels[v + pw]
            if ls >= 0 and ls != lv:
                n += 1
    return n


@nb.njit(cache=True, nogil=True)
def collect_edges(labels, dist, density, pw, h, w, resolution, weights, kind, cell_a, cell_b,
                  site_a, site_b, slope, phi):
    """Fill, per edge: flat cells a and b, their sites, the slope df/dn (per metre) and
    the density at the edge (mean of the two cells). Returns the number of edges."""
    n = 0
    for r in range(h):
        base = (r + 1) * pw + 1
        for c in range(w):
            a = base + c
            i = labels[a]
            if i < 0:
                continue
            for step in (1, pw):
                b = a + step
                j = labels[b]
                if j < 0 or j == i:
                    continue
                # one-sided slopes of d_i at a and d_j at b along n (a -> b), per metre
                back = a - step
                if labels[back] == i:
                    di_n = (dist[a] - dist[back]) / resolution
                else:
                    di_n = 1.0
                ahead = b + step
                if labels[ahead] == j:
                    dj_n = (dist[ahead] - dist[b]) / resolution
                else:
                    dj_n = -1.0
                gi = _key_slope(dist[a], weights[i], kind)
                gj = _key_slope(dist[b], weights[j], kind)
                s = gi * di_n - gj * dj_n
                floor = MIN_SLOPE_FRACTION * 0.5 * (gi + gj)
                if s < floor:
                    s = floor
                # the slope along the side: a slanted boundary's staircase has sides of
                # both axes, and each family alone already sweeps the whole area, so
                # each side counts with the weight n_axis^2 of its axis in the normal
                across = pw if step == 1 else 1
                t = gi * _along(labels, dist, a, across, i, resolution) - \
                    gj * _along(labels, dist, b, across, j, resolution)
                s = (s * s + t * t) / s
                cell_a[n] = a
                cell_b[n] = b
                site_a[n] = i
                site_b[n] = j
                slope[n] = s
                rr = r
                cc = c
                phi[n] = 0.5 * (density[rr, cc] + (density[rr, cc + 1] if step == 1 else density[rr + 1, cc]))
                n += 1
    return n
