"""Weighted geodesic Voronoi cells: power (d^2 - w_i) and multiplicative (d / w_i).

:func:`gridcov.geodesic_voronoi` with ``weights=`` comes here; equal weights give the
plain partition itself (the argmin is the same and the plain engine decides it). On
Dijkstra the cells are grown one site at a time with a proven pruning rule (see
:mod:`gridcov._kernels.weighted`); on fast marching every site is marched alone over
its whole component and the keys are compared cell by cell, because a marched travel
time is not the length of a path, so the rule's proof does not carry over: its cost is
one march per site, on both cores. The any-angle engine's distances are exact path
lengths, so the rule would hold there too, but it has no pruned kernel yet: its sites
run alone as well, and each site keeps its lone flood's taut paths (4 bytes a cell),
so that its robot walks the exact shortest path to a goal beyond other cells.

The partition's ``distance`` is each cell's distance to the site that owns it, and
``labels`` its owner; everything derived (areas, masses, centroids, cost) is taken
from them as for plain cells.
"""

from __future__ import annotations

import numpy as np

from ._kernels import common, dijkstra
from ._kernels import weighted as kernel
from ._parallel import map_tasks, worker_count
from .choices import CELL_KINDS
from .errors import InputError, describe

#: Weighted cell kinds: ``"power"`` gives q to the site minimising d^2 - w_i (weights in
#: m^2, any finite number), ``"multiplicative"`` to the one minimising d / w_i (weights > 0).
KINDS = CELL_KINDS
_KIND_CODES = {"power": kernel.POWER, "multiplicative": kernel.MULTIPLICATIVE}


def real_numbers(values) -> np.ndarray | None:
    """A new float64 array of real numbers (not text, complex or objects), or None."""
    if isinstance(values, (str, bytes)):
        return None
    try:
        raw = np.asarray(values)
        if raw.dtype.kind not in "biuf":
            return None
        return raw.astype(np.float64)
    except (TypeError, ValueError, OverflowError):
        return None


def check_weights(weights, n_sites: int, kind: str, name: str = "weights") -> np.ndarray:
    """The weights as a new (N,) float64 array, or a one-line InputError naming ``name``."""
    w = real_numbers(weights)
    if w is None or w.shape != (n_sites,):
        raise InputError(f"{name}: expected {n_sites} numbers (one per site), got {describe(weights)}")
    bad = np.flatnonzero(~np.isfinite(w))
    if len(bad):
        raise InputError(f"{name}: expected finite numbers, got {w[bad[0]]} at index {bad[0]}")
    if kind == "multiplicative":
        bad = np.flatnonzero(w <= 0)
        if len(bad):
            raise InputError(f"{name}: expected numbers > 0 for kind=\"multiplicative\", got {w[bad[0]]:g} "
                             f"at index {bad[0]}")
    return w


def all_equal(weights: np.ndarray) -> bool:
    """Equal weights give the plain partition (and are sent to the plain engine)."""
    return bool(len(weights) == 0 or (weights == weights[0]).all())


def weighted_cells(grid, pts: np.ndarray, cells: np.ndarray, weights: np.ndarray, kind: str, method: str,
                   want_waypoints: bool, dijkstra_state, lone_field):
    """Flat padded (labels, distances, waypoints or None) of weighted cells and the
    sites' exact paths (a :class:`SitePaths`, or None): Dijkstra's pruned fronts from
    gridcov.partition's ``dijkstra_state``; for the other engines ``lone_field(points)``,
    one site's (labels, distances, waypoints, taut paths or None) by that engine."""
    if method == "dijkstra":
        return weighted_dijkstra(grid, pts, cells, weights, kind, want_waypoints, dijkstra_state), None
    # the any-angle engine runs its passes on the worker threads itself: its floods, one
    # after another (on worker threads they would wait on the workers they occupy)
    return weighted_lone(grid, pts, weights, kind, want_waypoints, lone_field, on_workers=method != "anyangle")


class SitePaths:
    """Each site's taut paths from its lone any-angle flood, which covers the whole
    component: ``site(i).path_rc(start, goal)`` is robot i's exact path to any point it
    can reach, in or beyond its own weighted cell."""

    def __init__(self, per_site: tuple):
        self.per_site = per_site

    def site(self, i: int):
        return self.per_site[i]


def weighted_dijkstra(grid, pts: np.ndarray, cells: np.ndarray, weights: np.ndarray, kind: str,
                      want_waypoints: bool, dijkstra_state):
    """Flat padded (labels, metres, waypoints or None) of the weighted Dijkstra cells;
    ``dijkstra_state`` makes the plain partition's fixed-point state."""
    h, w = grid.shape
    pw = w + 2
    dist0, label0, _, shift = dijkstra_state(grid, pts, cells, False)
    scale = grid.resolution / 2.0 ** shift
    code = _KIND_CODES[kind]
    # strongest first: their cells are known when the weaker fronts run (ties by index)
    order = np.lexsort((np.arange(len(weights)), -weights))
    flat_sites = common.padded_index(cells[:, 0], cells[:, 1], w)
    site_rc = np.ascontiguousarray(grid.world_to_grid(pts))
    n = dist0.size
    groups = [order[g::2] for g in range(2)] if worker_count() >= 2 and len(order) >= 4 else [order]
    free = common.padded_state(grid.free)
    plain_key = np.empty(n)
    reach = _reach(kernel.plain_keys(label0, dist0, weights, scale, code, plain_key), weights, code, scale)

    def run(group):
        inc_label = label0.copy()
        inc_dist = dist0.copy()
        inc_key = plain_key.copy()
        out_wp = np.zeros((2, n)) if want_waypoints else np.zeros((2, 1))
        wp = np.zeros((2, n)) if want_waypoints else np.zeros((2, 1))
        front = np.where(free > 0, kernel.UNREACHED, np.int64(-1))
        seen = np.zeros(n, dtype=np.uint8)
        touched = np.empty(n, dtype=np.int64)
        buckets, blen = dijkstra.bucket_store(max(4096, 16 * (h + w)), n)
        for i in group:
            cursor = np.zeros(5, dtype=np.int64)
            blen[:] = 0
            while kernel.grow_site(front, seen, touched, pw, shift, flat_sites[i], i, code, weights, scale,
                                   reach[i], label0, dist0, inc_label, inc_dist, inc_key, buckets, blen, cursor,
                                   want_waypoints, wp, out_wp, site_rc):
                buckets = dijkstra.enlarge(buckets)
            kernel.reset_front(front, seen, touched, cursor[3])
        return inc_label, inc_dist, inc_key, out_wp

    results = map_tasks(run, groups)
    labels, dist, keys, waypoints = results[0]
    for group, other in zip(groups[1:], results[1:]):
        in_group = np.zeros(len(weights), dtype=np.bool_)
        in_group[group] = True
        kernel.merge_incumbents(labels, dist, keys, other[0], other[1], other[2], in_group, want_waypoints,
                                waypoints, other[3])
    dijkstra.finalize_distance(dist, labels, grid.resolution, shift, 0, n)
    return labels, dist.view(np.float64), (waypoints if want_waypoints else None)


def _reach(largest_key: float, weights: np.ndarray, code: int, scale: float) -> np.ndarray:
    """Per site, the fixed-point distance past which it cannot win a cell: its key there
    would exceed the largest plain nearest-site key (see gridcov._kernels.weighted).
    Rounded up generously: a larger reach only costs time."""
    if code == kernel.POWER:
        metres = np.sqrt(np.maximum(largest_key + weights, 0.0))
    else:
        metres = weights * largest_key
    fixed = np.ceil(metres * (1.0 + 1e-9) / scale) + 2.0
    return np.where(np.isfinite(fixed) & (fixed < 2.0 ** 62), fixed, 2.0 ** 62).astype(np.int64)


def weighted_lone(grid, pts: np.ndarray, weights: np.ndarray, kind: str, want_waypoints: bool, lone_field,
                  on_workers: bool = True):
    """Flat padded (labels, distances, waypoints or None) of weighted cells on an engine
    without a pruning proof, and the sites' :class:`SitePaths` (None where the engine
    gives no taut paths): each site run alone (``lone_field(points)``), then the argmin
    of the keys, ties to the lowest index. ``on_workers``: run the sites on the worker
    threads, as many at once as there are (False: in turn, in this thread)."""
    n = (grid.shape[0] + 2) * (grid.shape[1] + 2)
    code = _KIND_CODES[kind]
    labels = np.full(n, -1, dtype=np.int32)
    keys = np.full(n, np.inf)
    values = np.full(n, np.inf)
    waypoints = np.zeros((2, n)) if want_waypoints else np.zeros((2, 1))
    none = np.zeros((2, 1))
    batch = max(1, worker_count()) if on_workers else 1
    paths = []
    for start in range(0, len(pts), batch):
        fields = map_tasks(lambda i: lone_field(pts[i:i + 1]),
                           range(start, min(start + batch, len(pts))))
        for offset, (_, travel, first, taut) in enumerate(fields):
            i = start + offset
            kernel.keep_best_field(labels, keys, values, travel, np.int32(i), weights[i], code,
                                   want_waypoints, waypoints, none if first is None else first)
            paths.append(taut)
    site_paths = None if any(p is None for p in paths) else SitePaths(tuple(paths))
    return (labels, values, (waypoints if want_waypoints else None)), site_paths


def kind_code(kind: str) -> int:
    return _KIND_CODES[kind]


__all__ = ["KINDS", "SitePaths", "check_weights", "all_equal", "real_numbers", "weighted_cells", "weighted_dijkstra",
           "weighted_lone"]
