"""The any-angle engine: exact geodesic distances on an occupancy grid, and the memory it
needs. :func:`run` prepares the grid (flags, corners), runs the flood of
:mod:`gridcov._kernels.anyangle` on the whole map or on two halves at once joined by a
fix-up flood, and returns the flat padded arrays a :class:`~gridcov.partition.Partition`
is made of."""

from __future__ import annotations

import numpy as np

from . import config
from ._kernels import anyangle, anyangle_grid as grid_pass, anyangle_queue as queue
from ._kernels.anyangle_grid import (B_FIELDS, B_KEY, B_ROW, BUCKET_WIDTH, FINAL, MARGIN, N_SLOTS, N_STATS, PROBE,
                                     REACHED)
from ._parallel import map_chunks, map_tasks, row_chunks, worker_count
from .sites import EDGE_CELLS

# Working memory, in bytes (see gridcov._memory): per padded cell during the flood the
# distance (float64), pivot and newest bundle (int32 each) and flags (uint8), then the
# distance, pivot and label; per pivot its position and value (3 float64), label,
# parent, first corner (int32), state (uint8) and a corner's cell index (int64), and one
# more copy of the written ones (21 bytes) for the second half of a split map. Kept with
# the map from its first flood (:class:`Layout`): flags per padded cell, and per corner
# its position and cell index.
BYTES_PER_CELL = 17
BYTES_PER_PIVOT = 45
SPLIT_BYTES_PER_PIVOT = 21
LAYOUT_BYTES_PER_CELL = 1
LAYOUT_BYTES_PER_CORNER = 24


LINE = 128     # bytes: two cache lines, as the adjacent-line prefetcher fetches them


def apart(a) -> np.ndarray:
    """A copy of ``a`` on cache lines that no other array shares. The small arrays a flood
    writes as it goes (bucket lengths, counters, the pivots' values) are made so: two
    threads writing one line (the halves' arrays, allocated next to each other) take it
    from each other at every write, which slowed both halves by a varying amount."""
    a = np.asarray(a)
    pad = LINE // a.itemsize
    buf = np.empty(a.size + 3 * pad, dtype=a.dtype)
    start = pad + (-buf.ctypes.data % LINE) // a.itemsize
    out = buf[start: start + a.size].reshape(a.shape)
    out[...] = a
    return out


class Layout:
    """What the flood needs of a map alone, made once per map (kept with it, 1 byte per
    cell): the padded cells' flags (never written: each flood copies them) and the convex
    corners in raster order, their vertex rows and columns and their padded indices
    (ascending)."""

    def __init__(self, grid):
        h, w = grid.shape
        pw = w + 2
        self.flags = np.empty((h + 2) * pw, dtype=np.uint8)
        pchunks = row_chunks(h + 2)                    # padded rows; row i + 1 holds vertex row i
        owned = map_chunks(lambda a, b: grid_pass.mark(grid.free, self.flags, a, b), pchunks)
        starts = np.concatenate([[0], np.cumsum(owned)]).astype(np.int64)
        n = int(starts[-1])
        self.py, self.px = np.empty(n), np.empty(n)
        self.corner_at = np.empty(n, dtype=np.int64)
        ends = map_tasks(lambda k: grid_pass.number_corners(self.flags, self.py, self.px, self.corner_at, starts[k],
                                                            starts[k + 1], 0, pw, *pchunks[k]), range(len(pchunks)))
        if list(ends) != list(starts[1:]):
            raise RuntimeError("anyangle: the corners numbered are not the corners counted (a bug)")


def layout(grid) -> Layout:
    """The map's :class:`Layout`, made at its first flood."""
    return grid.memo("anyangle_layout", lambda: Layout(grid))


def count_corners(grid) -> int:
    """The map's convex corners (the pivots paths can bend at), counted once per map."""
    return grid.memo("convex_corners", lambda: int(grid_pass.count_convex(grid.free)))


def use_split(h: int, w: int) -> bool:
    """Two halves on two threads: on large maps when two cores are free."""
    return h >= 64 and h * w >= config.SPLIT_MIN_CELLS and worker_count() >= 2


def working_bytes(h: int, w: int, n_pivots: int, n_sites: int, waypoints: bool = False) -> int:
    """Peak bytes run allocates on an h x w map with ``n_pivots`` pivots: the flood's, or,
    with waypoints, theirs (16 bytes per cell, made once the queues, flags and corner ids
    are gone) if that is more."""
    split = use_split(h, w)
    cells = (h + 2) * (w + 2)
    per_pivot = BYTES_PER_PIVOT + (SPLIT_BYTES_PER_PIVOT if split else 0)
    floods = 2 if split else 1        # the halves run at once; the fix-up after them
    flood = cells * BYTES_PER_CELL + floods * queue.queue_bytes(queue.queue_capacity(h, w, n_sites))
    kept = cells * 16                           # distances, pivots, labels
    layout = cells * LAYOUT_BYTES_PER_CELL + max(0, n_pivots - n_sites) * LAYOUT_BYTES_PER_CORNER
    return layout + n_pivots * per_pivot + max(flood, kept + cells * 16 if waypoints else 0)


class Pivots:
    """The pivots' arrays: sites first, then the convex corners in raster order."""

    def __init__(self, py, px, D, plab, parent, pstate, first):
        self.py, self.px, self.D, self.plab, self.parent, self.pstate, self.first = \
            py, px, D, plab, parent, pstate, first

    def private_copy(self):
        """Own copies of the arrays a flood writes (the positions are shared)."""
        return Pivots(self.py, self.px, apart(self.D), apart(self.plab), apart(self.parent),
                       apart(self.pstate), apart(self.first))


class Probes:
    """Points whose exact distance a flood computes besides the cell centres: their cells
    (sorted), vertex coordinates, values (cells) and pivots."""

    def __init__(self, grid, points=None):
        h, w = grid.shape
        pts = np.zeros((0, 2)) if points is None else np.asarray(points, dtype=np.float64).reshape(-1, 2)
        cells = grid.world_to_cell(pts)
        flat = (cells[:, 0] + 1) * (w + 2) + cells[:, 1] + 1
        self.order = np.argsort(flat, kind="stable")
        self.cell = np.ascontiguousarray(flat[self.order], dtype=np.int64)
        self.gy = np.ascontiguousarray(h - (pts[self.order, 1] - grid.origin[1]) / grid.resolution)
        self.gx = np.ascontiguousarray((pts[self.order, 0] - grid.origin[0]) / grid.resolution)
        self.value = np.full(len(pts), np.inf)
        self.pivot = np.full(len(pts), -1, dtype=np.int32)


def flood_region(free, pw, flags, corner_at, dist, piv, where, pv, stats, n_sites, r_lo, r_hi, cut_row,
                 fixup, inj, cinj, capacity, probes):
    """One flood (a whole map, a half, or the fix-up) with its own queue; returns the
    bundles it saved at the cut."""
    h, w = free.shape
    buckets = queue.new_buckets(capacity)
    blen = apart(np.zeros(N_SLOTS, dtype=np.int64))
    table = queue.new_tables(queue.table_size(capacity))
    tlen = apart(np.zeros(N_SLOTS, dtype=np.int64))
    clist = np.empty((N_SLOTS, max(256, capacity // 4) + 4 * MARGIN), dtype=np.int32)
    clen = apart(np.zeros(N_SLOTS, dtype=np.int64))
    saved = np.empty((queue.crossing_rows(capacity) if cut_row >= 0 else 12, B_FIELDS))
    nsaved = apart(np.zeros(1, dtype=np.int64))
    inv_w = 1.0 / BUCKET_WIDTH
    if not fixup:
        queue.seed_sites(free, pv.py, pv.px, pv.D, buckets, blen, stats, n_sites, r_lo, r_hi)
    cursor = apart(np.zeros(6, dtype=np.int64))
    while anyangle.flood(free, pw, flags, corner_at, dist, piv, pv.py, pv.px, pv.D, pv.plab, pv.parent, pv.pstate,
                pv.first, buckets, blen, where, table, tlen, clist, clen, cursor, inv_w, stats, n_sites,
                float(r_lo), float(r_hi), float(cut_row), fixup, saved, nsaved, inj, cinj,
                probes.cell, probes.gy, probes.gx, probes.value, probes.pivot):
        if blen.max() >= buckets.shape[1] - 2 * MARGIN:
            bigger = queue.new_buckets(2 * (buckets.shape[1] - MARGIN))
            bigger[:, : buckets.shape[1]] = buckets
            buckets = bigger          # positions stay: ``where`` and the tables hold
        if tlen.max() >= table.shape[1] // 2 - 8 * MARGIN:
            table = queue.new_tables(2 * table.shape[1])
            queue.rebuild_tables(buckets, blen, where, table, tlen, pw, cursor[0])
        if clen.max() >= clist.shape[1] - 8 * MARGIN:
            bigger = np.empty((N_SLOTS, 2 * (clist.shape[1] - 4 * MARGIN) + 4 * MARGIN), dtype=np.int32)
            bigger[:, : clist.shape[1]] = clist
            clist = bigger
        if nsaved[0] >= saved.shape[0] - 8:
            saved = np.concatenate([saved, np.empty_like(saved)])
    return saved[: nsaved[0]]


class TautPaths:
    """What an any-angle partition keeps to give each robot its exact path to a point of
    its own cell: every cell's pivot (flat padded, int32) and the pivots' positions and
    parents (the path bends at a pivot, then at its parent, and so on to the site)."""

    def __init__(self, grid, pivot, pivots: Pivots, n_sites: int):
        self.grid, self.pivot, self.py, self.px, self.parent = grid, pivot, pivots.py, pivots.px, pivots.parent
        self.n_sites = n_sites

    def bends(self, v: int) -> np.ndarray:
        """(k, 2) grid coordinates (row, col) of the site and the corners up to pivot v."""
        out = []
        while v >= 0:
            out.append((self.py[v] - 0.5, self.px[v] - 0.5))      # vertex to grid coordinates
            v = self.parent[v]
        return np.array(out[::-1])

    def path_rc(self, start, goal) -> np.ndarray:
        """(k, 2) grid coordinates of the shortest path from robot ``start`` to ``goal``
        (world), which lies in the robot's own cell: the corners the path to the goal's
        cell centre bends at, then that centre unless the last bend sees the goal in a
        straight line (checked conservatively, the centre is seen), then the goal."""
        from ._kernels.common import padded_state, segment_is_free

        grid = self.grid
        pw = grid.shape[1] + 2
        (r, c), = grid.world_to_cell(np.asarray(goal, float)[None])
        pts = self.bends(int(self.pivot[(r + 1) * pw + c + 1]))
        pts[0] = grid.world_to_grid(np.asarray(start, float)[None])[0]
        g = grid.world_to_grid(np.asarray(goal, float)[None])[0]
        state = grid.memo("padded_state", lambda: padded_state(grid.free))
        last = pts[-1]
        if not segment_is_free(state, pw, last[0], last[1], g[0], g[1]):
            pts = np.vstack([pts, [[r, c]]])
        return np.vstack([pts, g[None]])


class Solution:
    """Everything one flood found: flat padded labels, distances (metres) and first
    waypoints (or None), each cell's pivot, the pivots, and the probes."""

    def __init__(self, grid, labels, distance, waypoints, pivot, pivots, probes, stats):
        self.grid, self.labels, self.distance, self.waypoints = grid, labels, distance, waypoints
        self.pivot, self.pivots, self.probes, self.stats = pivot, pivots, probes, stats

    def chain(self, v: int) -> np.ndarray:
        """(k, 2) world points of the pivots from the site to pivot v: the taut path's bends."""
        pv = self.pivots
        out = []
        while v >= 0:
            out.append((pv.py[v], pv.px[v]))
            v = pv.parent[v]
        rc = np.array(out[::-1]) - 0.5            # vertex to grid coordinates
        return self.grid.grid_to_world(rc)


def site_vertices(grid, pts: np.ndarray):
    """(rows, cols) of world points in the kernel's vertex coordinates: cell (r, c) spans
    [r, r + 1] x [c, c + 1].

    A site on a free cell's edge is in free space (:func:`gridcov.sites.prepare_sites`,
    within ``EDGE_CELLS`` of round-off), but the division here can leave it a hair inside
    the occupied cell across the edge, from where the flood reaches no cell at all (a
    robot that walked an exact path along a wall then covered nothing). Such a coordinate
    is put on the edge itself; a site inside a free cell keeps its bits."""
    h, w = grid.shape
    rows = h - (pts[:, 1] - grid.origin[1]) / grid.resolution
    cols = (pts[:, 0] - grid.origin[0]) / grid.resolution
    r = np.floor(rows).astype(np.int64)
    c = np.floor(cols).astype(np.int64)
    inside = (r >= 0) & (r < h) & (c >= 0) & (c < w)
    occupied = ~inside
    occupied[inside] = ~grid.free[r[inside], c[inside]]
    if occupied.any():
        rows, cols = rows.copy(), cols.copy()
        for axis in (rows, cols):
            near = occupied & (np.abs(axis - np.round(axis)) <= EDGE_CELLS)
            axis[near] = np.round(axis[near])
    return rows, cols


def run(grid, pts: np.ndarray, want_waypoints: bool, stats: np.ndarray | None = None,
        split: bool | None = None, site_vertex=None):
    """Labels (int32), distances (float64 metres), optional first waypoints (flat and
    padded) and the :class:`TautPaths` for sites at world points ``pts`` (which must lie
    in free cells).

    ``split``: flood the two halves of the map on two threads and join them with a
    fix-up flood (None: when the map is large and two cores are free). The result is
    the same to the bit. ``stats``, when given, receives the N_STATS counters.
    ``site_vertex``: the sites' (row, col) vertex coordinates, given instead of computed
    from ``pts`` (a window passes the map's minus its integer offset, which is exact, so
    that window and map compute every length from the same differences, to the bit)."""
    sol = solve(grid, pts, want_waypoints, split=split, site_vertex=site_vertex)
    if stats is not None:
        stats[:] = sol.stats
    return sol.labels, sol.distance, sol.waypoints, TautPaths(grid, sol.pivot, sol.pivots, len(pts))


def solve(grid, pts: np.ndarray, want_waypoints: bool = False, split: bool | None = None,
          probe_points=None, site_vertex=None) -> Solution:
    """The flood on the whole map (see :func:`run`), with exact distances to
    ``probe_points`` (world, in free cells) too; probes run on one core."""
    h, w = grid.shape
    pw = w + 2
    n_padded = (h + 2) * pw
    free = grid.free
    n_sites = len(pts)
    lay = layout(grid)
    flags = lay.flags.copy()
    dist = np.empty(n_padded)
    piv = np.empty(n_padded, dtype=np.int32)
    where = np.empty(n_padded, dtype=np.int32)
    n_pivots = n_sites + len(lay.corner_at)
    py = np.empty(n_pivots)
    px = np.empty(n_pivots)
    py[n_sites:], px[n_sites:] = lay.py, lay.px
    corner_at = lay.corner_at
    probes = Probes(grid, probe_points)
    flags[probes.cell] |= PROBE
    # sites in vertex coordinates: cell (r, c) spans [r, r + 1] x [c, c + 1]
    if site_vertex is not None:
        py[:n_sites], px[:n_sites] = site_vertex
    elif n_sites:
        py[:n_sites], px[:n_sites] = site_vertices(grid, pts)
    D = np.full(n_pivots, np.inf)
    D[:n_sites] = 0.0
    plab = np.full(n_pivots, -1, dtype=np.int32)
    plab[:n_sites] = np.arange(n_sites, dtype=np.int32)
    parent = np.full(n_pivots, -1, dtype=np.int32)
    pstate = np.zeros(n_pivots, dtype=np.uint8)
    pstate[:n_sites] = FINAL | REACHED
    first = np.full(n_pivots, -1, dtype=np.int32)
    first[:n_sites] = np.arange(n_sites, dtype=np.int32)
    D, plab, parent, pstate, first = (apart(a) for a in (D, plab, parent, pstate, first))
    pv = Pivots(py, px, D, plab, parent, pstate, first)
    cells = [(a * pw, b * pw) for a, b in row_chunks(h + 2)]
    cap = queue.queue_capacity(h, w, n_sites)
    counters = apart(np.zeros(N_STATS, dtype=np.int64))
    no_bundles = np.empty((0, B_FIELDS))
    no_corners = np.empty(0, dtype=np.int32)
    if split is None:
        split = use_split(h, w) and not len(probes.value)
    if not split or h < 2:
        map_chunks(lambda a, b: grid_pass.reset(dist, piv, where, a, b), cells)
        flood_region(free, pw, flags, corner_at, dist, piv, where, pv, counters, n_sites, 0, h, -1, False,
                     no_bundles, no_corners, cap, probes)
    else:
        m = h // 2
        cells = [(0, (m + 1) * pw), ((m + 1) * pw, n_padded)]    # the passes after: one hand-off
        part_stats = [apart(np.zeros(N_STATS, dtype=np.int64)) for _ in range(4)]
        # corners: above the cut line the upper half's, below it the lower half's, on it both
        corner_rows = py[n_sites:]
        k0 = n_sites + int(np.searchsorted(corner_rows, m, side="left"))
        k1 = n_sites + int(np.searchsorted(corner_rows, m, side="right"))

        def halves(lower, inj_upper, inj_lower, fixup, stats):
            """Both halves at once (the lower one on its own pivot arrays), then their
            corners joined into ``pv``; returns the bundles they saved at the cut."""
            tasks = [(pv, 0, m, inj_upper, stats[0]), (lower, m, h, inj_lower, stats[1])]

            def flood_half(t):
                if not fixup:       # each half sets its own padded rows up, on its own thread
                    grid_pass.reset(dist, piv, where, (t[1] + (t[1] > 0)) * pw, (t[2] + 1 + (t[2] == h)) * pw)
                return flood_region(free, pw, flags, corner_at, dist, piv, where, t[0], t[4], n_sites, t[1], t[2],
                                    m, fixup, t[3], no_corners, cap, probes)

            saved = map_tasks(flood_half, tasks)
            for name in ("D", "plab", "parent", "pstate", "first"):
                getattr(pv, name)[k1:] = getattr(lower, name)[k1:]
            queue.merge_cut_corners(k0, k1, D, plab, parent, pstate, lower.D, lower.plab, lower.parent, lower.pstate)
            inj = np.concatenate(saved)
            return inj[np.argsort(inj[:, B_KEY], kind="stable")]

        inj = halves(pv.private_copy(), no_bundles, no_bundles, False, part_stats[:2])
        # the paths the cut broke, continued on both halves again (the fix-up's rules: a
        # corner may be finalized again), and what crosses back, with the corners on the
        # cut line, by one fix-up flood over the whole map
        into_upper = inj[:, B_ROW] < m
        inj = halves(pv.private_copy(), inj[into_upper], inj[~into_upper], True, part_stats[2:])
        cut = np.arange(k0, k1, dtype=np.int32)
        cut = cut[np.isfinite(D[k0:k1])]
        cut = cut[np.argsort(D[cut], kind="stable")]
        flood_region(free, pw, flags, corner_at, dist, piv, where, pv, counters, n_sites, 0, h, -1, True,
                     inj, cut, cap, probes)
        counters += np.sum(part_stats, axis=0)
    waypoints = None
    del flags, where          # the flood's own: the labels and waypoints take their room
    lab = np.empty(n_padded, dtype=np.int32)
    map_chunks(lambda a, b: grid_pass.finalize(dist, lab, piv, plab, grid.resolution, a, b), cells)
    if want_waypoints:
        waypoints = np.zeros((2, n_padded))
        map_chunks(lambda a, b: grid_pass.first_waypoints(piv, lab, first, py, px, pw, n_sites, waypoints, a, b),
                   cells)
    back = np.empty_like(probes.order)
    back[probes.order] = np.arange(len(back))
    probes.value, probes.pivot = probes.value[back] * grid.resolution, probes.pivot[back]
    return Solution(grid, lab, dist, waypoints, piv, pv, probes, counters)


def taut_paths(grid, start, points):
    """Exact geodesic metres from ``start`` to each of ``points`` (world, free cells) and
    each taut shortest path, as a (k, 2) world polyline from ``start`` to the point that
    bends only at obstacle corners; inf and None where a point cannot be reached."""
    start = np.asarray(start, dtype=np.float64).reshape(1, 2)
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    sol = solve(grid, start, probe_points=pts)
    paths = []
    for k, v in enumerate(sol.probes.pivot):
        if v < 0:
            paths.append(None)
            continue
        bends = sol.chain(int(v))
        bends[0] = start[0]                      # the site exactly, not through grid coordinates
        paths.append(np.vstack([bends, pts[k]]))
    return sol.probes.value, paths
