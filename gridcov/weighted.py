"""Weighted geodesic Voronoi cells: power (d^2 - w_i) and multiplicative (d / w_i).

:func:`gridcov.geodesic_voronoi` with ``weights=`` comes here; equal weights give the
plain partition itself (the argmin is the same and the plain engine decides it). On
Dijkstra the cells are grown one site at a time with a proven pruning rule (see
:mod:`gridcov._kernels.weighted`); on fast marching every site is marched alone over
its whole component and the keys are compared cell by cell, because a marched travel
time is not the length of a path, so the rule's proof does not carry over: its cost is
one march per site, on both cores.

The partition's ``distance`` is each cell's distance to the site that owns it, and
``labels`` its owner; everything derived (areas, masses, centroids, cost) is taken
from them as for plain cells.
"""

from __future__ import annotations

import numpy as np

from ._kernels import common, dijkstra
from ._kernels import weighted as kernel
from ._parallel import map_tasks, worker_count
from .errors import InputError, describe

#: Weighted cell kinds: ``"power"`` gives q to the site minimising d^2 - w_i (weights in
#: m^2, any finite number), ``"multiplicative"`` to the one minimising d / w_i (weights > 0).
KINDS = ("power", "multiplicative")
_KIND_CODES = {"power": kernel.POWER, "multiplicative": kernel.MULTIPLICATIVE}


def check_weights(weights, n_sites: int, kind: str, name: str = "weights") -> np.ndarray:
    """The weights as a new (N,) float64 array, or a one-line InputError naming ``name``."""
    try:
        raw = np.asarray(weights)
        if raw.dtype.kind not in "biuf":
            raise TypeError
        w = raw.astype(np.float64).reshape(-1) if raw.ndim <= 1 else None
    except (TypeError, ValueError, OverflowError):
        w = None
    if w is None or raw.ndim != 1 or len(w) != n_sites:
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


def weighted_dijkstra(grid, pts: np.ndarray, cells: np.ndarray, weights: np.ndarray, kind: str,
                      want_waypoints: bool):
    """Flat padded (labels, metres, waypoints or None) of the weighted Dijkstra cells."""
    from .partition import dijkstra_state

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
    plain_key = np.full(n, np.inf)
    has = label0 >= 0
    d0 = dist0[has].astype(np.float64) * scale
    w0 = weights[label0[has]]
    plain_key[has] = d0 * d0 - w0 if code == kernel.POWER else d0 / w0
    reach = _reach(plain_key[has].max(initial=-np.inf), weights, code, scale)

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


def weighted_fmm(grid, pts: np.ndarray, weights: np.ndarray, kind: str, order: int, want_waypoints: bool):
    """Flat padded (labels, travel times, waypoints or None) of the weighted fast-marching
    cells: each site marched alone, then the argmin of the keys, ties to the lowest index."""
    from .partition import _run_fmm

    n = (grid.shape[0] + 2) * (grid.shape[1] + 2)
    code = _KIND_CODES[kind]
    labels = np.full(n, -1, dtype=np.int32)
    keys = np.full(n, np.inf)
    values = np.full(n, np.inf)
    waypoints = np.zeros((2, n)) if want_waypoints else np.zeros((2, 1))
    none = np.zeros((2, 1))
    batch = max(1, worker_count())
    for start in range(0, len(pts), batch):
        fields = map_tasks(lambda i: _run_fmm(grid, pts[i:i + 1], order, want_waypoints),
                           range(start, min(start + batch, len(pts))))
        for offset, (_, travel, first) in enumerate(fields):
            i = start + offset
            kernel.keep_best_field(labels, keys, values, travel, np.int32(i), weights[i], code,
                                   want_waypoints, waypoints, none if first is None else first)
    return labels, values, (waypoints if want_waypoints else None)


def weighted_bytes_per_cell(method: str, first_waypoints: bool) -> int:
    """Working bytes per cell besides the plain partition's (see gridcov._memory)."""
    groups = 2 if worker_count() >= 2 else 1
    if method == "dijkstra":
        # per group: incumbent label, distance and key, front distance, seen flag, touched list
        per_group = 4 + 8 + 8 + 8 + 1 + 8 + (32 if first_waypoints else 0)
        return 8 + groups * per_group
    # per march in flight (one per core): travel time, labels, state; plus the argmin
    return groups * (14 + (16 if first_waypoints else 0)) + 20 + (16 if first_waypoints else 0)


def kind_code(kind: str) -> int:
    return _KIND_CODES[kind]


__all__ = ["KINDS", "check_weights", "all_equal", "weighted_dijkstra", "weighted_fmm"]
