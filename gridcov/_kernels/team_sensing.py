"""Detection sums for teams whose robots sense to different radii (see gridcov.sensing)."""

from __future__ import annotations

import numba as nb
import numpy as np


@nb.njit(cache=True, nogil=True)
def accumulate_team_cost(labels, dist, density, pw, row_start, row_stop, kind, scales, radii, sums):
    """Per site k: sum of phi * f(d) with its own ``radii[k]`` and ``scales[k]``; ``kind``
    as gridcov._kernels.reduce.accumulate_cost's (1 exponential inside the radius,
    2 linear to 0 at the radius, 3 the indicator d <= radius)."""
    w = density.shape[1]
    for r in range(row_start, row_stop):
        base = (r + 1) * pw + 1
        for c in range(w):
            i = base + c
            k = labels[i]
            if k < 0:
                continue
            d = dist[i]
            radius = radii[k]
            if kind == 1:
                f = np.exp(-d / scales[k]) if d <= radius else 0.0
            elif kind == 2:
                f = 1.0 - d / radius if d < radius else 0.0
            else:
                f = 1.0 if d <= radius else 0.0
            sums[k] += density[r, c] * f
