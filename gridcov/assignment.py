"""Sending robots to goals: the assignment that minimises the total geodesic travel (or
the longest single trip), the taut shortest free path of each trip, and robots driving
their paths at top speed.

Invariants: distances are the partition engine's geodesic distances between the robots'
and the goals' cells, and with ``method="anyangle"`` the exact geodesic distances between
the robots and the goals themselves; every path is free (it bends only where the grid path
turns out of sight; with "anyangle" only at obstacle corners, the taut path whose length is
that distance) and starts and ends exactly at the robot and the goal; a driving robot
moves ``max_speed * dt`` along its path per step and stops at its goal.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import anyangle
from ._kernels import common, motion
from ._validate import choice, readonly, renamed_arguments
from .choices import DEFAULT_METHOD, OBJECTIVES
from .density import as_density
from .errors import InputError
from .grid import GridMap
from .partition import Partition, geodesic_voronoi
from .sites import prepare_sites
from .stepping import Step


@dataclass(frozen=True, eq=False, repr=False)
class Assignment:
    """Which robot goes to which goal, how far, and by which path.

    Attributes
    ----------
    goal_of_robot : (N,) ndarray of int
        Each robot's goal, an index into the goals.
    distance : (N,) ndarray
        Geodesic metres each robot travels.
    total, longest : float
        Metres travelled in all, and by the robot that goes farthest.
    paths : tuple of (k, 2) ndarray
        Per robot, the world polyline from it to its goal.
    objective : str
        ``"total"`` or ``"longest"``: what the assignment minimised.
    """

    goal_of_robot: np.ndarray
    distance: np.ndarray
    total: float
    longest: float
    paths: tuple
    objective: str

    def __repr__(self) -> str:
        return (f"Assignment({len(self.goal_of_robot)} robots to their goals, objective {self.objective!r}: "
                f"{self.total:.4g} m in all, the longest trip {self.longest:.4g} m)")


def geodesic_distance_matrix(grid: GridMap, sources: np.ndarray, targets: np.ndarray,
                             method: str = DEFAULT_METHOD) -> np.ndarray:
    """(N, M) geodesic metres from each source to each target (inf between components):
    to the target's cell, or with ``method="anyangle"`` to the target itself, exactly."""
    if method == "anyangle":
        return np.array([anyangle.taut_paths(grid, s, targets)[0] for s in sources]).reshape(len(sources), -1)
    t_cells = grid.world_to_cell(targets)
    out = np.empty((len(sources), len(targets)))
    for i, s in enumerate(sources):
        part = geodesic_voronoi(grid, s[None], method=method)
        out[i] = part.distance[t_cells[:, 0], t_cells[:, 1]]
    return out


@renamed_arguments(robots="start")
def assign_goals(grid: GridMap, start, goals, *, objective: str = "total",
                 method: str = DEFAULT_METHOD) -> Assignment:
    """Send each robot to one goal along free paths.

    ``objective="total"`` minimises the sum of geodesic travel distances
    (``scipy.optimize.linear_sum_assignment``); ``"longest"`` minimises the longest single
    trip, then the total among the assignments that achieve it. ``start`` is the robots'
    (N, 2) positions (``robots=``, its old name, still works with a DeprecationWarning).
    Needs as many goals as robots (or more: the extra goals stay empty).
    """
    from scipy.optimize import linear_sum_assignment

    objective = choice(objective, "objective", OBJECTIVES)
    start, _, _ = prepare_sites(grid, start, name="start", on_edges=method == "anyangle")
    target, _, _ = prepare_sites(grid, goals, name="goals")
    if len(target) < len(start):
        raise InputError(f"goals: expected at least as many goals as robots ({len(start)}), got {len(target)}")
    if method == "anyangle":     # one flood per robot gives its distances and paths to every goal
        trips = [anyangle.taut_paths(grid, s, target) for s in start]
        dist = np.array([d for d, _ in trips])
    else:
        dist = geodesic_distance_matrix(grid, start, target, method)
    if not np.isfinite(dist).any(axis=1).all():
        k = int(np.flatnonzero(~np.isfinite(dist).any(axis=1))[0])
        raise InputError(f"start[{k}] cannot reach any goal: the goals lie in other free components")
    big = np.nanmax(np.where(np.isfinite(dist), dist, np.nan)) * (len(start) + 1) + 1.0
    finite = np.where(np.isfinite(dist), dist, big)
    if objective == "total":
        rows, cols = linear_sum_assignment(finite)
    else:
        rows, cols = _bottleneck_assignment(finite, big)
    if (finite[rows, cols] >= big).any():
        raise InputError("goals: no assignment sends every robot to a goal it can reach")
    goal_of = np.empty(len(start), dtype=np.int64)
    goal_of[rows] = cols
    d = dist[np.arange(len(start)), goal_of]
    if method == "anyangle":
        paths = tuple(readonly(trips[i][1][goal_of[i]]) for i in range(len(start)))
    else:
        paths = tuple(readonly(shortest_path(grid, start[i], target[goal_of[i]], method)) for i in range(len(start)))
    return Assignment(goal_of_robot=readonly(goal_of), distance=readonly(d), total=float(d.sum()),
                      longest=float(d.max()), paths=paths, objective=objective)


def _bottleneck_assignment(cost: np.ndarray, big: float):
    """Minimise the largest cost, then the total among assignments achieving it."""
    from scipy.optimize import linear_sum_assignment
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import maximum_bipartite_matching

    values = np.unique(cost[cost < big])
    lo, hi = 0, len(values) - 1
    n = cost.shape[0]
    while lo < hi:
        mid = (lo + hi) // 2
        match = maximum_bipartite_matching(csr_matrix(cost <= values[mid]), perm_type="column")
        if (match >= 0).sum() == n:
            hi = mid
        else:
            lo = mid + 1
    capped = np.where(cost <= values[lo], cost, big)
    return linear_sum_assignment(capped)


def shortest_path(grid: GridMap, start, goal, method: str = DEFAULT_METHOD) -> np.ndarray:
    """(k, 2) world polyline of the taut shortest free path from ``start`` to ``goal``: the
    grid path pulled taut, or with ``method="anyangle"`` the exact shortest path."""
    start = np.asarray(start, dtype=np.float64)
    goal = np.asarray(goal, dtype=np.float64)
    if method == "anyangle":
        (length,), (path,) = anyangle.taut_paths(grid, start, goal[None])
        if path is None:
            raise InputError(f"goal ({goal[0]:g}, {goal[1]:g}) cannot be reached from ({start[0]:g}, {start[1]:g})")
        return path
    part = geodesic_voronoi(grid, start[None], method=method)
    pw = part.padded_width
    (gr, gc), = grid.world_to_cell(np.asarray(goal, float)[None])
    if part.labels[gr, gc] != 0:
        raise InputError(f"goal ({goal[0]:g}, {goal[1]:g}) cannot be reached from ({start[0]:g}, {start[1]:g})")
    trace = np.empty(int(part.area[0] / grid.cell_area) + 2, dtype=np.int64)
    k = motion.trace_to_site(part.flat_labels, part.flat_distance, pw, (gr + 1) * pw + gc + 1, trace,
                            grid.resolution)
    cells = trace[:k][::-1]
    pts = np.empty((k + 2, 2))
    pts[0] = grid.world_to_grid(start)[0]
    pts[1:-1, 0] = cells // pw - 1
    pts[1:-1, 1] = cells % pw - 1
    pts[-1] = grid.world_to_grid(goal)[0]
    walked = np.empty((k + 2, 2))
    state = common.padded_state(grid.free)
    m, _ = motion.advance(state, pw, pts, k + 2, np.inf, walked)
    out = grid.grid_to_world(walked[:m])
    out[0] = start          # the ends exactly, not through cell coordinates and back
    out[-1] = goal
    return out


def drive(paths, max_speed: float, dt: float = 1.0) -> np.ndarray:
    """(T + 1, N, 2) positions of robots driving their polylines at ``max_speed``; each
    stops at its goal, the last arriving at step T."""
    from ._validate import positive_number

    speed = positive_number(max_speed, "max_speed") * positive_number(dt, "dt")
    lengths = [_arc_lengths(p) for p in paths]
    steps = max(1, max(int(math.ceil(l[-1] / speed - 1e-12)) for l in lengths)) if paths else 0
    out = np.empty((steps + 1, len(paths), 2))
    for i, (p, l) in enumerate(zip(paths, lengths)):
        s = np.minimum(np.arange(steps + 1) * speed, l[-1])
        out[:, i] = _point_at(p, l, s)
    return readonly(out)


def _arc_lengths(path: np.ndarray) -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(path, axis=0).T))])


def _point_at(path: np.ndarray, lengths: np.ndarray, s) -> np.ndarray:
    if len(path) == 1:
        return np.broadcast_to(path[0], (np.size(s), 2)).copy()
    return np.column_stack([np.interp(s, lengths, path[:, 0]), np.interp(s, lengths, path[:, 1])])


class Drive:
    """Robots driving assigned paths at their top speed, stepped like :class:`gridcov.Coverage`.

    Step t moves every robot ``max_speed * dt`` further along its path (less on the
    last leg); a robot at its goal stays. ``partition``, ``goals()`` and ``step()`` behave
    as the controller's, so whatever steps a Coverage (the CLI's runner) steps a Drive.
    The state is the step index: ``index`` may be set to resume.
    """

    def __init__(self, grid: GridMap, goals: np.ndarray, paths, *, max_speed: float | None, dt: float = 1.0,
                 density=None, method: str = DEFAULT_METHOD, tol: float = 0.0, positions=None):
        self.grid = grid
        self.method = method
        self.dt = dt
        self.tol = tol
        self.density = as_density(grid, density)
        self._goals = readonly(np.array(goals, dtype=np.float64))
        self.paths = tuple(paths)
        self._lengths = [_arc_lengths(p) for p in self.paths]
        longest = max((l[-1] for l in self._lengths), default=0.0)
        self.step_length = longest if max_speed is None else max_speed * dt
        self.max_speed = max_speed
        self.index = 0
        if positions is not None:
            self.index = self.step_at(positions)

    @property
    def steps(self) -> int:
        """Steps until the last robot arrives."""
        longest = max((l[-1] for l in self._lengths), default=0.0)
        return int(math.ceil(longest / self.step_length - 1e-12)) if self.step_length > 0 else 0

    def step_at(self, positions) -> int:
        """The step index at which the robots stand at ``positions`` (a state of this drive)."""
        target = np.asarray(positions, dtype=np.float64)
        keep = self.index
        try:
            for t in range(self.steps + 1):
                self.index = t
                if np.array_equal(self.positions, target):
                    return t
        finally:
            self.index = keep
        raise InputError("positions: not a state of this drive (each robot somewhere along its path "
                         "at the same step)")

    def _arc(self, t: int) -> np.ndarray:
        return np.array([min(t * self.step_length, l[-1]) for l in self._lengths])

    @property
    def positions(self) -> np.ndarray:
        s = self._arc(self.index)
        return np.array([_point_at(p, l, [si])[0] for p, l, si in zip(self.paths, self._lengths, s)])

    @property
    def partition(self) -> Partition:
        return geodesic_voronoi(self.grid, self.positions, method=self.method, density=self.density)

    def goals(self, partition: Partition | None = None) -> np.ndarray:
        """Each robot's assigned goal."""
        return self._goals.copy()

    def step(self):
        part = self.partition
        s0, s1 = self._arc(self.index), self._arc(self.index + 1)
        legs = []
        for p, l, a, b in zip(self.paths, self._lengths, s0, s1):
            inside = (l > a) & (l < b)
            legs.append(readonly(np.vstack([_point_at(p, l, [a]), p[inside], _point_at(p, l, [b])])
                                 if b > a else _point_at(p, l, [a])))
        before = self.positions
        self.index += 1
        after = self.positions
        return Step(index=self.index - 1, positions=readonly(before), goals=self.goals(),
                    new_positions=readonly(after), moved=readonly(s1 - s0), paths=tuple(legs),
                    partition=part, cost=part.cost)

    def settings(self) -> dict:
        return {"mode": "drive", "method": self.method, "max_speed": self.max_speed, "dt": self.dt,
                "robots": len(self.paths)}


__all__ = ["assign_goals", "Assignment", "shortest_path", "drive", "Drive", "geodesic_distance_matrix", "OBJECTIVES"]
