"""Range-limited cells: what lies beyond a site's radius is no one's.

The engines stop their fronts at the largest radius (a ``limit`` argument of their
queues); with radii that differ per site, a cell its nearest site reached beyond that
site's own radius is then unassigned here. Arrays are a partition's flat padded ones.
"""

from __future__ import annotations

import numba as nb
import numpy as np


@nb.njit(cache=True, nogil=True)
def clip_to_radius(labels, dist, site_radius, start, stop):
    """Flat cells [start, stop) farther (metres) from their site than ``site_radius`` of
    that site get label -1 and distance inf. Returns how many."""
    clipped = 0
    for i in range(start, stop):
        k = labels[i]
        if k >= 0 and dist[i] > site_radius[k]:
            labels[i] = -1
            dist[i] = np.inf
            clipped += 1
    return clipped
