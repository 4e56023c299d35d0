"""Tracking a moving density: goals that anticipate the centroids' motion.

The decentralized TVD-D1 law of Lee, Diaz-Mercado and Egerstedt (IEEE T-RO 31, 2015),
p' = (I + dc/dp)(k (c - p) + dc/dt), truncates the exact TVD-C law's inverse
(I - dc/dp)^-1 to its first-order term, so each robot needs only its own and its
neighbours' terms: dc/dt from its cell's centroid under the density one step ahead,
dc/dp from the boundary fluxes of :mod:`gridcov.boundary`. ``"dcdt"`` keeps only the
first factor's identity: p' = k (c - p) + dc/dt, each robot on its own.
"""

from __future__ import annotations

import numpy as np

from .boundary import jacobian_times
from .moments import cell_moments, centroids_from_moments
from .partition import Partition


def feedforward_goals(part: Partition, positions: np.ndarray, targets: np.ndarray, next_density: np.ndarray,
                      dt: float, coupled: bool = True) -> np.ndarray:
    """Goals with the decentralized TVD-D1 term (Lee, Diaz-Mercado and Egerstedt, IEEE
    T-RO 2015): p' = (I + dc/dp)(k (c - p) + dc/dt), with k = 1 / dt (so that without
    motion of the density the goal is the centroid law's target ``targets``), dc/dt the
    centroids' change over the step when the density moves to ``next_density`` (the
    cells held), and dc/dp over neighbours only (gridcov.boundary.jacobian_times);
    without ``coupled``, no dc/dp term ("dcdt")."""
    sums, _ = cell_moments(part.flat_labels, part.flat_distance, next_density, part.n_sites)
    later = centroids_from_moments(part.grid, sums)
    now = part.centroids
    drift = np.where(np.isfinite(later) & np.isfinite(now), later - now, 0.0) / dt
    toward = np.where(np.isfinite(targets), targets - positions, 0.0) / dt
    velocity = toward + drift
    if coupled:
        velocity = velocity + jacobian_times(part, velocity)
    return positions + dt * velocity


__all__ = ["feedforward_goals"]
