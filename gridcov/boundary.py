"""How cells' masses and centroids change when the boundaries between them move.

Between cell a (robot i) and its neighbour b (robot j), the boundary is where
f = key_i(d_i) - key_j(d_j) changes sign (key = d for plain cells, d^2 - w for power
cells, d / w for multiplicative ones). A change delta of f there moves the boundary by
-delta / (df/dn) along the normal n from a to b, so a cell side of length h carries the
mass phi h delta / (df/dn) from one cell to the other. Summed over the staircase of
cell sides this is the boundary integral of phi / |grad f| of the continuous cells.

Two changes of f are used:

* a robot's weight: f moves by -1 per m^2 of power weight (or -key per unit of log
  weight, multiplicative), which gives the matrix dM/dw, a graph Laplacian over the
  neighbouring cells (:func:`mass_sensitivity`, used to balance work);
* a robot's position: d_i(q) falls by u_i . delta where u_i is the unit direction of
  the first step of the shortest path from p_i to q (the kernels' first waypoints), so
  f moves by -key_i'(d_i) u_i . delta; this gives dc/dp, the centroids' Jacobian
  (:func:`jacobian_times`, used by the TVD-D1 feed-forward of a moving density).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._kernels import boundary as kernel
from .partition import Partition

_KINDS = {None: kernel.PLAIN, "power": kernel.POWER, "multiplicative": kernel.MULTIPLICATIVE}


@dataclass(frozen=True)
class BoundaryEdges:
    """The cell sides between two robots' cells (see the module)."""

    a: np.ndarray          # (E,) flat padded cell on robot i's side
    b: np.ndarray          # (E,) the east or south neighbour, robot j's
    i: np.ndarray          # (E,) robot of a
    j: np.ndarray          # (E,) robot of b
    slope: np.ndarray      # (E,) effective slope |grad f|^2 / (df/dn), key units per metre
    phi: np.ndarray        # (E,) density at the side
    length: float          # a side's length, metres

    @property
    def flux(self) -> np.ndarray:
        """(E,) mass carried across each side per unit change of f."""
        return self.phi * self.length / self.slope


def cell_kind(part: Partition, weights=None, kind=None):
    """(weights, kind) of the keys: the partition's own, or those given (equal weights
    give plain cells; their keys are still the given kind's)."""
    if kind is None:
        return part.weights, part.kind
    return np.asarray(weights, np.float64), kind


def boundary_edges(part: Partition, weights=None, kind=None) -> BoundaryEdges:
    """The sides between cells, with the slopes of the keys of ``kind`` with ``weights``
    (by default the partition's own)."""
    weights, kind = cell_kind(part, weights, kind)
    grid = part.grid
    h, w = grid.shape
    pw = w + 2
    weights = np.ones(part.n_sites) if weights is None else weights
    code = _KINDS[kind]
    n = kernel.count_edges(part.flat_labels, pw, h, w)
    a = np.empty(n, np.int64)
    b = np.empty(n, np.int64)
    i = np.empty(n, np.int64)
    j = np.empty(n, np.int64)
    slope = np.empty(n)
    phi = np.empty(n)
    # the density padded by one column and row of zeros, so that b's lookup never leaves it
    density = np.zeros((h + 1, w + 1))
    density[:h, :w] = part.density
    kernel.collect_edges(part.flat_labels, part.flat_distance, density, pw, h, w, grid.resolution, weights,
                         code, a, b, i, j, slope, phi)
    return BoundaryEdges(a, b, i, j, slope, phi, grid.resolution)


def edge_keys(part: Partition, edges: BoundaryEdges, weights=None, kind=None) -> np.ndarray:
    """(E,) the key at each side (the mean of the two cells' keys)."""
    weights, kind = cell_kind(part, weights, kind)
    d_a = part.flat_distance[edges.a]
    d_b = part.flat_distance[edges.b]
    if kind == "multiplicative":
        return 0.5 * (d_a / weights[edges.i] + d_b / weights[edges.j])
    if kind == "power":
        return 0.5 * (d_a ** 2 - weights[edges.i] + d_b ** 2 - weights[edges.j])
    return 0.5 * (d_a + d_b)


def mass_sensitivity(part: Partition, weights=None, kind=None) -> np.ndarray:
    """(N, N) dM/dw: how each cell's mass changes with each robot's weight, per m^2 of
    power weight or per unit of log weight for multiplicative cells, for keys of
    ``kind`` with ``weights`` (by default the partition's own). Symmetric, rows summing
    to 0: a graph Laplacian over the neighbouring cells."""
    weights, kind = cell_kind(part, weights, kind)
    if kind is None:
        raise ValueError("mass_sensitivity: plain cells have no weights; give weights and kind")
    edges = boundary_edges(part, weights, kind)
    coupling = edges.flux
    if kind == "multiplicative":
        coupling = coupling * edge_keys(part, edges, weights, kind)
    n = part.n_sites
    laplacian = np.zeros((n, n))
    np.add.at(laplacian, (edges.i, edges.j), -coupling)
    np.add.at(laplacian, (edges.j, edges.i), -coupling)
    laplacian[np.diag_indices(n)] = -laplacian.sum(axis=1)
    return laplacian


def _first_step_directions(part: Partition, cells: np.ndarray, sites: np.ndarray) -> np.ndarray:
    """(E, 2) world unit vectors from each site toward the first waypoint of its path to
    each cell (0 where the cell is the site's own)."""
    wp = part.flat_first_waypoint
    rc = np.stack([wp[0, cells], wp[1, cells]], axis=1)
    xy = part.grid.grid_to_world(rc) - part.sites[sites]
    norm = np.hypot(xy[:, 0], xy[:, 1])
    out = np.zeros_like(xy)
    ok = norm > 0
    out[ok] = xy[ok] / norm[ok, None]
    return out


def _key_slopes(part: Partition, cells: np.ndarray, sites: np.ndarray) -> np.ndarray:
    d = part.flat_distance[cells]
    if part.kind == "power":
        return 2.0 * d
    if part.kind == "multiplicative":
        return 1.0 / part.weights[sites]
    return np.ones_like(d)     # plain cells, and equal weights of either kind


def jacobian_times(part: Partition, v: np.ndarray, edges: BoundaryEdges | None = None) -> np.ndarray:
    """(N, 2): sum_j (dc_i / dp_j) v_j for every robot i, the centroids' Jacobian times the
    robots' velocities ``v`` (N, 2), over neighbouring cells only (each cell's centroid
    depends on its own robot and its neighbours). Needs first waypoints; cells without
    mass get 0."""
    if part.flat_first_waypoint is None:
        raise ValueError("jacobian_times needs a partition with first_waypoints=True")
    edges = boundary_edges(part) if edges is None else edges
    grid = part.grid
    pw = part.padded_width
    flux = edges.flux
    # the sides' midpoints, world metres
    mid = 0.5 * (np.stack(divmod(edges.a, pw), 1) + np.stack(divmod(edges.b, pw), 1)) - 1.0
    q = grid.grid_to_world(mid)
    # f falls by key_i' u_i . v_i when robot i moves by v_i: the side moves toward j by
    # that over the slope, and i gains the mass; robot j's move does the opposite
    push_i = _key_slopes(part, edges.a, edges.i) * np.einsum(
        "ek,ek->e", _first_step_directions(part, edges.a, edges.i), v[edges.i])
    push_j = _key_slopes(part, edges.b, edges.j) * np.einsum(
        "ek,ek->e", _first_step_directions(part, edges.b, edges.j), v[edges.j])
    gained = flux * (push_i - push_j)          # mass rate into i's cell (out of j's)
    mass = part.mass
    centroids = part.centroids
    out = np.zeros((part.n_sites, 2))
    np.add.at(out, edges.i, gained[:, None] * (q - centroids[edges.i]))
    np.add.at(out, edges.j, -gained[:, None] * (q - centroids[edges.j]))
    has = mass > 0
    out[has] /= mass[has, None]
    out[~has] = 0.0
    return out


def centroid_jacobian(part: Partition) -> np.ndarray:
    """(N, 2, N, 2) dc_i/dp_j from :func:`jacobian_times` (for tests and inspection)."""
    n = part.n_sites
    edges = boundary_edges(part)
    out = np.zeros((n, 2, n, 2))
    for j in range(n):
        for k in range(2):
            v = np.zeros((n, 2))
            v[j, k] = 1.0
            out[:, :, j, k] = jacobian_times(part, v, edges)
    return out


__all__ = ["BoundaryEdges", "boundary_edges", "mass_sensitivity", "jacobian_times", "centroid_jacobian"]
