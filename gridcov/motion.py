"""Goals in each robot's own cell, and motion along shortest free paths.

Each function takes a partition's flat padded arrays (:class:`gridcov.Partition`'s flat
view), of the whole map or of a window whose cell (0, 0) is the map's (row0, col0), so
that the centralized controller and a distributed robot computing its own cell on a
window run the very same code and get the same bits.

Invariants: a goal lies in a free cell of its robot's own cell (or is the robot's
position, for a robot whose cell has no mass); a robot never walks through an obstacle
or between two diagonal obstacles; a robot that reaches its goal ends exactly on it.
"""

from __future__ import annotations

import math

import numpy as np

from ._kernels import common, dijkstra, motion, reduce, weighted
from ._parallel import map_chunks
from ._validate import readonly
from .grid import GridMap
from .partition import Partition, aligned_row_chunks
from .sites import into_free_cells


def gradient_step(part: Partition) -> np.ndarray:
    """(N, 2) per robot: sum of phi d u over its cell divided by its mass (metres), the
    geodesic centroid law's step (needs ``first_waypoints=True``)."""
    return geodesic_gradient(part.flat_labels, part.flat_distance, part.density, part.flat_first_waypoint,
                             part.grid.world_to_grid(part.sites), part.moments[:, reduce.MASS])


def geodesic_gradient(labels_flat, dist_flat, density, waypoint, site_rc, mass, row0: int = 0, *,
                      threads: bool = True) -> np.ndarray:
    """(n, 2) per label: sum of phi d u over its cells (u the unit first-step direction of
    the shortest path) divided by its unscaled mass ``mass``; 0 where the mass is 0.
    Chunked like partition.cell_moments, so a window gives the whole map's bits."""
    n = len(site_rc)
    pw = density.shape[1] + 2

    def chunk(start, stop):
        sums = np.zeros((n, 2))
        reduce.accumulate_gradient(labels_flat, dist_flat, density, waypoint, site_rc, pw, start, stop, sums)
        return sums

    chunks = aligned_row_chunks(row0, density.shape[0])
    parts = map_chunks(chunk, chunks, density.size) if threads else [chunk(a, b) for a, b in chunks]
    sums = np.zeros((n, 2))
    for part_sums in parts:
        sums += part_sums
    out = np.zeros((n, 2))
    has = mass > 0
    out[has] = sums[has] / mass[has, None]
    return out


def project_to_cells(part: Partition, raw_goals: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """Keep each goal that lies in a cell of its own robot's cell where it is; move any
    other to the centre of the nearest cell of that robot's cell (Euclidean, ties to the
    first in raster order). A robot whose cell has no mass keeps its position."""
    return project_goals(part.grid, part.flat_labels, part.padded_width, 0, 0,
                         np.arange(part.n_sites), part.mass, part.bounding_boxes, raw_goals, positions)


def centroid_goals(part: Partition, positions: np.ndarray) -> np.ndarray:
    """``project_to_cells(part, part.centroids, positions)`` in one kernel pass: the same
    bits, without making the centroids, masses and boxes arrays on the way."""
    grid = part.grid
    sums, boxes = part.moments_and_boxes
    positions = np.ascontiguousarray(positions, dtype=np.float64)
    goals = np.empty((part.n_sites, 2))
    ox, oy = grid.origin
    if not motion.centroid_goals(sums, boxes, grid.cell_area, part.flat_labels, part.padded_width, positions,
                                 ox, oy, grid.resolution, grid.shape[0], goals):
        return project_to_cells(part, part.centroids, positions)    # a position that is not finite: its error
    return goals


def project_goals(grid: GridMap, labels_flat: np.ndarray, pw: int, row0: int, col0: int,
                  robot_labels: np.ndarray, mass: np.ndarray, bbox: np.ndarray, raw_goals, positions):
    """project_to_cells on flat padded labels of width ``pw`` (a window at (row0, col0)
    or the whole map), for robots whose cells carry ``robot_labels`` there; ``mass`` and
    ``bbox`` (map rows and columns) are per robot."""
    raw = np.ascontiguousarray(raw_goals, dtype=np.float64).reshape(-1, 2)
    goals = np.empty_like(raw)
    ox, oy = grid.origin
    if not motion.project_all(labels_flat, pw, row0, col0, np.ascontiguousarray(robot_labels, dtype=np.int64),
                              np.ascontiguousarray(mass, dtype=np.float64), np.ascontiguousarray(bbox, dtype=np.int64),
                              raw, np.ascontiguousarray(positions, dtype=np.float64), ox, oy, grid.resolution,
                              grid.shape[0], goals):
        grid.world_to_cell(goals)       # a position kept is not finite: its error
    return goals


class FreePaths:
    """Scratch for shortest paths over the whole map, for robots whose path to their goal
    may cross other robots' cells (weighted cells need be neither connected nor star-
    shaped): one per map, reused every step."""

    def __init__(self, grid: GridMap):
        self.grid = grid
        n = (grid.shape[0] + 2) * (grid.shape[1] + 2)
        free = common.padded_state(grid.free)
        self.dist = np.where(free > 0, weighted.UNREACHED, np.int64(-1))
        self.seen = np.zeros(n, dtype=np.uint8)
        self.parent = np.empty(n, dtype=np.int64)
        self.touched = np.empty(n, dtype=np.int64)
        self.path = np.empty(grid.free_count + 2, dtype=np.int64)
        self.shift = dijkstra.fixed_point_shift(grid.free_count)


def move(part: Partition, positions: np.ndarray, goals: np.ndarray, budget_m, state: np.ndarray,
         free_paths: FreePaths | None = None):
    """Move each robot toward its goal: jump (``budget_m`` None) or walk at most
    ``budget_m`` (metres, one for all or one per robot) along the shortest free path.
    Returns (new positions, metres moved, polylines travelled). A robot that reaches its
    goal ends exactly on it.

    On an any-angle partition the path is the exact one, bending at the obstacle corners
    of the goal cell's path (see :class:`gridcov.anyangle.TautPaths`); otherwise it is
    the grid path down the distances, pulled taut. Weighted cells need ``free_paths``
    (their robots' paths may leave their own cells), except on the any-angle engine,
    whose sites keep their lone floods' exact paths."""
    if part.pivots is not None and budget_m is not None:
        return _walk_exact(part, positions, goals, budget_m, state)
    if free_paths is not None:
        longest = part.grid.free_count + 2
    else:
        # Python's max over a list: no ufunc machinery, cold after the partition update
        longest = int(max(part.moments[:, reduce.COUNT].tolist(), default=0)) + 2
    return walk(part.grid, part.flat_labels, part.flat_distance, part.padded_width, 0, 0,
                np.arange(part.n_sites), longest, positions, goals, budget_m, state, free_paths)


def _walk_exact(part: Partition, positions: np.ndarray, goals: np.ndarray, budget_m, state: np.ndarray):
    grid = part.grid
    res = grid.resolution
    pw = grid.shape[1] + 2
    n = len(positions)
    new = positions.copy()
    moved = np.zeros(n)
    paths = []
    budgets = np.broadcast_to(np.asarray(budget_m, np.float64), (n,))
    for i in range(n):
        if np.array_equal(goals[i], positions[i]):
            paths.append(readonly(positions[i:i + 1].copy()))
            continue
        taut = part.pivots if part.weights is None else part.pivots.site(i)    # weighted: SitePaths
        route = taut.path_rc(positions[i], goals[i])
        total = float(np.hypot(*np.diff(route, axis=0).T).sum())
        walked = np.empty((len(route) + 2, 2))
        m, length = motion.advance(state, pw, route, len(route), min(budgets[i] / res, total + 1.0), walked)
        xy = grid.grid_to_world(walked[:m])
        xy[0] = positions[i]
        if length >= total - 1e-12:
            xy[-1] = goals[i]           # no round-off from the cell-coordinate trip
        new[i] = xy[-1]
        moved[i] = length * res
        paths.append(readonly(xy))
    new, nudged = into_free_cells(grid, new)        # a stop on a wall's edge: in the free cell
    for i in np.flatnonzero(nudged):
        paths[i] = readonly(np.vstack([paths[i][:-1], new[i:i + 1]]))
    return new, moved, tuple(paths)


def walk(grid: GridMap, labels_flat, dist_flat, lpw: int, row0: int, col0: int, robot_labels,
         longest: int, positions: np.ndarray, goals: np.ndarray, budget_m, state: np.ndarray,
         free_paths: FreePaths | None = None):
    """move() on flat padded labels and metre distances of width ``lpw`` (a window at
    (row0, col0) or the whole map) for robots whose cells carry ``robot_labels`` there;
    ``longest`` bounds the cells of a path (the largest cell's count + 2); ``state`` is
    the whole map's padded state; ``free_paths`` (whole map only): find each path over
    the whole map instead of down the robot's own cell."""
    pw = grid.shape[1] + 2
    res = grid.resolution
    n = len(positions)
    positions = np.ascontiguousarray(positions, dtype=np.float64)
    goals = np.ascontiguousarray(goals, dtype=np.float64)
    if budget_m is None:
        return goals.copy(), np.hypot(*(goals - positions).T), _jumps(positions, goals)

    # No path is longer than sqrt(2) cells per cell of the robot's own cell plus a cell at
    # each end, so a larger budget moves no robot farther; capped (in the kernel), it cannot
    # size an absurd buffer (max_speed * dt may be huge, even inf).
    if isinstance(budget_m, (float, int)):      # one for all, the controller's case: no arrays
        everyone, each = float(budget_m), _NO_BUDGETS
    else:
        everyone, each = math.nan, np.ascontiguousarray(np.broadcast_to(np.asarray(budget_m, np.float64), (n,)))
    ox, oy = grid.origin
    h = grid.shape[0]
    robot_labels = np.ascontiguousarray(robot_labels, dtype=np.int64)
    if free_paths is None:
        code, xy, offsets, moved, new = motion.walk_team(labels_flat, dist_flat, lpw, row0, col0, robot_labels,
                                                         state, pw, positions, goals, everyone, each, longest,
                                                         ox, oy, res, h)
    else:
        start_rc, goal_rc, budgets = np.empty((n, 2)), np.empty((n, 2)), np.empty(n)
        goal_flat = np.empty(n, dtype=np.int64)
        code = motion.walk_plan(labels_flat, lpw, row0, col0, robot_labels, positions, goals, everyone, each,
                                2.0 * longest + 4.0, ox, oy, res, h, start_rc, goal_rc, goal_flat, budgets)
        if code >= 0:
            walked = np.empty((code, 2))
            offsets = np.empty(n + 1, dtype=np.int64)
            moved = np.empty(n)
            start_cells = grid.world_to_cell(positions)
            start_flat = (start_cells[:, 0] + 1) * pw + start_cells[:, 1] + 1
            f = free_paths
            used = weighted.walk_free_all(f.dist, f.seen, f.parent, f.touched, pw, f.shift, state, start_flat,
                                          goal_flat, start_rc, goal_rc, budgets, f.path, walked, offsets, moved)
            xy, new = motion.walk_finish(walked, used, offsets, moved, positions, goals, start_rc, goal_rc,
                                         goal_flat, ox, oy, res, h)
    if code == -1:
        grid.world_to_cell(goals)       # its error for a goal that is not finite
    assert code != -2, "goals must lie in their robot's cell (project_to_cells)"
    if code == -3:                      # inf is capped in the kernel: only NaN is left
        raise ValueError(f"budget_m: expected metres per robot (inf for no limit), got {budget_m!r} with NaN")
    readonly(xy)                        # the paths are views of it, read-only too
    ends = offsets.tolist()
    return new, moved, tuple(xy[a:b] for a, b in zip(ends[:-1], ends[1:]))


_NO_BUDGETS = np.empty(0)     # walk_plan's "each" when one budget is for all


def _jumps(positions: np.ndarray, goals: np.ndarray) -> tuple:
    """Each robot's path when it jumps to its goal: its position, then its goal unless
    that is where it stands (read-only views of one array)."""
    moves = ~np.all(goals == positions, axis=1)
    ends = np.cumsum(1 + moves)
    pts = np.empty((int(ends[-1]) if len(ends) else 0, 2))
    pts[ends - 1 - moves] = positions
    pts[ends[moves] - 1] = goals[moves]
    readonly(pts)
    ends = [0] + ends.tolist()
    return tuple(pts[a:b] for a, b in zip(ends[:-1], ends[1:]))


__all__ = ["gradient_step", "geodesic_gradient", "project_to_cells", "centroid_goals", "project_goals", "move", "walk", "FreePaths"]
