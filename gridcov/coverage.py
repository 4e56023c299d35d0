"""The coverage controller: Lloyd's algorithm on geodesic Voronoi cells, with robot motion.

Each step: partition the map by the robots' positions, give every robot a goal (the
density-weighted centroid of its cell, kept in its own cell; or a step along the
geodesic gradient), and move the robots toward their goals, jumping there (discrete
Lloyd) or at most ``max_speed * dt`` along the shortest free path. The team settles in a
centroidal Voronoi partition, a local minimum of the locational cost
H = sum_i integral over V_i of d(q, p_i)^2 phi(q) dq. Runs step through the one loop of
:mod:`gridcov.stepping`.

Invariants: every robot ends every step in free space, and when it jumps, inside its own
cell; for a fixed partition, a goal that is its cell's mass centroid minimises that
cell's cost. H need not fall at every step on a grid or a non-convex map (README,
"Coverage from Python", says when it can rise); a run keeps its cheapest state.

Robots that differ: ``max_speed`` may give each robot its own top speed; ``weights``
give weighted cells (``kind="power"`` or ``"multiplicative"``, see
:func:`gridcov.geodesic_voronoi`), and ``capacity`` adapts the weights every step so
that each robot's share of the mass follows its capacity (see :mod:`gridcov.balance`);
the centroid law is unchanged, and robots walk shortest paths over the whole map (a
weighted cell need not contain the path to it). A moving density (see
:mod:`gridcov.moving`) is taken at each step's time; with ``feedforward="tvd-d1"`` the
goals also anticipate the centroids' motion (see :mod:`gridcov.tracking`).
"""

from __future__ import annotations

import dataclasses
import time
from typing import Iterator

import numpy as np

from ._kernels.common import padded_state
from ._validate import choice, finite_real, positive_int, positive_number, radii, radius_setting, readonly
from .balance import DEFAULT_ITERATIONS, DEFAULT_TOL, Balancer, check_capacity, check_speeds
from .choices import CENTROID_LAWS, FEEDFORWARDS, METHODS, START_MODES, method_for
from .density import as_density
from .errors import InputError, describe
from .grid import GridMap
from .incremental import IncrementalPartition
from .detection import ascent_step, cell_radius, check_objective
from .motion import (FreePaths, centroid_goals, geodesic_gradient, gradient_step, move, project_goals,
                     project_to_cells, walk)
from .moving import as_moving, field_key
from .tracking import feedforward_goals
from .partition import Partition, geodesic_voronoi
from .weighted import KINDS, all_equal, check_weights
from .sites import prepare_sites
from .sensing import Sensing, check_partition
from .starts import resolve_start, start_positions
from .coverage_run import CoverageRun
from .stepping import RunRecord, Step, StopRule, Trajectory, iter_steps, stop_tolerance


class Coverage:
    """The controller as an object, for users who drive the robots themselves.

    >>> import gridcov
    >>> grid = gridcov.synthetic.empty_square(4.0, resolution=0.1)
    >>> team = gridcov.Coverage(grid, [[0.5, 0.5], [0.7, 0.5]], max_speed=1.0)
    >>> step = team.step()          # partition, goals, one move
    >>> team.positions.shape
    (2, 2)

    Parameters are :func:`lloyd`'s, and ``partitions``: an :class:`IncrementalPartition` of
    this map and density to update, e.g. one shared by successive teams (deploy's trials).
    """

    def __repr__(self) -> str:
        h, w = self.grid.shape
        speed = "unlimited" if self.max_speed is None else f"{self.max_speed:g} m/s"
        return (f"Coverage({len(self._positions)} robots, map {h}x{w}, at step {self.index}; "
                f"method={self.method!r}, centroid={self.centroid!r}, max_speed {speed}, dt {self.dt:g} s)")

    def __init__(self, grid: GridMap, start, *, density=None, method: str | None = None,
                 centroid: str = "projected", max_speed=None, dt: float = 1.0,
                 tol: float | None = None, patience: int = 3, sensing: Sensing | None = None,
                 order: int = 2, incremental: bool = True, weights=None, kind: str = "power",
                 capacity=None, balance_tol: float = DEFAULT_TOL,
                 balance_iterations: int = DEFAULT_ITERATIONS, feedforward: str | None = None,
                 start_time: float = 0.0, radius=None, objective: str = "locational",
                 partitions: IncrementalPartition | None = None):
        if not isinstance(grid, GridMap):
            raise InputError(f"grid: expected a GridMap, got {describe(grid)}")
        self.grid = grid
        self.method = choice(method_for(method, objective), "method", METHODS)
        self.centroid = choice(centroid, "centroid", CENTROID_LAWS)
        self.dt = positive_number(dt, "dt")
        self.tol = stop_tolerance(tol, grid.resolution)
        self.patience = positive_int(patience, "patience")
        if sensing is not None and not isinstance(sensing, Sensing):
            raise InputError(f"sensing: expected a gridcov.Sensing, got {describe(sensing)}")
        self.sensing = sensing
        self.objective = check_objective(objective, sensing, self.method, radius)
        self.order = order
        if not finite_real(start_time):
            raise InputError(f"start_time: expected a finite number, got {describe(start_time)}")
        self.start_time = float(start_time)
        self._moving = as_moving(density)
        if self._moving is not None:
            self._moving.check(grid)
            self._static_density = None
        else:
            self._static_density = as_density(grid, density)
        self._fields: dict = {}
        positions, _, _ = prepare_sites(grid, start, name="start", on_edges=self.method == "anyangle")
        if len(positions) > grid.free_count:
            raise InputError(f"start: {len(positions)} robots do not fit in {grid.free_count} free cells")
        n = len(positions)
        if sensing is not None:
            sensing.check_team(n)       # per-robot radii: one per robot
        self.max_speed = check_speeds(max_speed, n)
        self.kind = choice(kind, "kind", KINDS)
        self.balancer = None
        self._weights = None if weights is None else readonly(check_weights(weights, n, self.kind))
        if capacity is not None:
            self.balancer = Balancer(check_capacity(capacity, n, self.max_speed), self.kind, self._weights,
                                     tol=balance_tol, iterations=balance_iterations)
            self._weights = readonly(self.balancer.weights.copy())
        self.feedforward = None if feedforward is None else choice(feedforward, "feedforward", FEEDFORWARDS)
        mixed = [name for name, v in (("weights", weights), ("capacity", capacity), ("a moving density", self._moving))
                 if v is not None]
        if self.objective == "detection" and mixed:
            raise InputError(f'objective: "detection" runs on plain cells of a fixed density, got {", ".join(mixed)}')
        self._positions = positions
        self.radius = radii(radius, "radius", len(positions))
        self._state = padded_state(grid.free)
        self._partition: Partition | None = None
        self._free_paths: FreePaths | None = None
        # Dijkstra cells are updated from the previous step (the same result, faster);
        # the geodesic law and the feed-forward need waypoints, which only a fresh
        # computation gives, and weighted cells are always computed afresh. Fast
        # marching and the any-angle engine start from the exact positions and compute
        # afresh: a robot's move changes the value of every corner its paths bend at, and
        # which cells that reaches is known only once the flood has run. Range-limited
        # fronts stop at r, which is cheaper than any update. The detection objective
        # works in two stages: Lloyd's law spreads the team until it settles (plain
        # Lloyd, bit for bit), then the ascent on cells limited to R + band.
        self.stage = "spread" if self.objective == "detection" else None
        updated = (incremental and self.method == "dijkstra" and self.centroid == "projected"
                   and self.feedforward is None and self.radius is None)
        if partitions is not None and not (updated and partitions.grid is grid
                                           and partitions.density is self._static_density):
            raise InputError("partitions: expected an IncrementalPartition of this map and its static density, "
                             "for incremental Dijkstra cells with projected centroids, no feed-forward, no radius")
        self._incremental = (None if not updated else partitions if partitions is not None
                             else IncrementalPartition(grid, density=self._static_density))
        self.index = 0
        self.last_record: RunRecord | None = None

    @property
    def positions(self) -> np.ndarray:
        """(N, 2) current positions, world metres (a copy)."""
        return self._positions.copy()

    @property
    def weights(self) -> np.ndarray | None:
        """(N,) the cells' weights at the current step (None: plain cells)."""
        return None if self._weights is None else self._weights.copy()

    @property
    def time(self) -> float:
        """Seconds at the current step: ``start_time + index * dt``."""
        return self.start_time + self.index * self.dt

    @property
    def density(self) -> np.ndarray:
        """The density field at the current step (a moving density at :attr:`time`)."""
        return self.density_at(self.time)

    def density_at(self, t: float) -> np.ndarray:
        """The density field at ``t`` seconds (the static one whatever ``t``)."""
        if self._moving is None:
            return self._static_density
        field = self._fields.get(t)
        if field is None:
            field = self._moving.at(self.grid, t)
            self._fields = {k: v for k, v in self._fields.items() if k >= self.time} | {t: field}
        return field

    @property
    def partition(self) -> Partition:
        """The partition at the current positions (and weights and density)."""
        if self._partition is None:
            self._partition = self._compute_partition(self._weights)
        return self._partition

    def _compute_partition(self, weights) -> Partition:
        plain = weights is None or all_equal(weights)
        ascending = self.stage == "ascend"
        if plain and self._incremental is not None and not ascending:
            part = self._incremental.update(self._positions)
            if self._moving is not None:
                part = dataclasses.replace(part, density=self.density)
            return part
        return geodesic_voronoi(self.grid, self._positions, method=self.method, density=self.density,
                                order=self.order, weights=None if plain else weights, kind=self.kind,
                                first_waypoints=(self.centroid == "geodesic" or self.feedforward is not None)
                                and not ascending,
                                radius=cell_radius(self.sensing, self.grid.resolution) if ascending else self.radius)

    def goals(self, partition: Partition | None = None) -> np.ndarray:
        """(N, 2) goals at the current positions: centroids kept in each robot's own cell
        (ahead of them with the feed-forward)."""
        if partition is not None:
            check_partition(partition)
            if partition.grid is not self.grid or partition.n_sites != len(self._positions):
                raise InputError(f"partition: expected one of this team's map with {len(self._positions)} "
                                 f"sites, got {partition!r}")
        if self.stage == "ascend":
            return self._ascend()[0]     # the movers' goals; the others stay
        part = self.partition if partition is None else partition
        if self.centroid == "projected" and self.feedforward is None:
            return centroid_goals(part, self._positions)
        if self.centroid == "projected":
            raw = part.centroids
        else:
            raw = self._positions + gradient_step(part)
        if self.feedforward is not None:
            raw = feedforward_goals(part, self._positions, raw, self.density_at(self.time + self.dt), self.dt,
                                    coupled=self.feedforward == "tvd-d1")
        return project_to_cells(part, raw, self._positions)

    def step(self) -> Step:
        """Partition, goals, one move (and the weights' update). Returns what happened."""
        part = self.partition
        if self.stage == "ascend":
            goals, new, moved, paths = self._ascend()
        else:
            goals = self.goals(part)
            free = None
            if part.weights is not None and part.pivots is None:    # any-angle sites keep exact paths
                if self._free_paths is None:
                    self._free_paths = FreePaths(self.grid)
                free = self._free_paths
            new, moved, paths = move(part, self._positions, goals, self._budget(), self._state, free)
        before_positions = self._positions
        changed = new.tolist() != self._positions.tolist()     # np.array_equal, without a cold ufunc
        extras, adapting = {}, False
        if self._weights is not None:
            extras = {"weights": self._weights, "shares": readonly(part.mass / part.mass.sum())}
        before = self.density if self._moving is not None else None
        self._positions = new
        self.index += 1
        if before is not None and not np.array_equal(before, self.density):
            changed = True
        if changed:
            self._partition = None      # unchanged, the team keeps its partition
        if self.balancer is not None:
            adapting = not self.balancer.balanced(part)
            trials = self.balancer.partitions
            self._partition = self.balancer.solve(self.partition, self._compute_partition)
            extras["balance_partitions"] = self.balancer.partitions - trials
            self._weights = readonly(self.balancer.weights.copy())
        if self._weights is not None:
            extras["next_weights"] = self._weights      # where a resumed run starts from
        return Step(index=self.index - 1, positions=readonly(before_positions.copy()), goals=readonly(goals),
                    new_positions=readonly(new.copy()), moved=readonly(moved), paths=paths,
                    partition=part, cost=self.cost_of(part), extras=extras, adapting=adapting,
                    state_key=self._state_key())

    def _state_key(self) -> bytes | None:
        """What besides positions decides the next step: weights, the density's field."""
        if self._weights is None and self._moving is None:
            return None
        return ((b"" if self._weights is None else self._weights.tobytes()) +
                (b"" if self._moving is None else field_key(self.density)))

    def _ascend(self):
        """One step of the detection ascent (see gridcov.detection.ascent_step)."""
        return ascent_step(self.grid, self._state, self.sensing, self._positions, self.density, self._budget())

    @property
    def stages(self) -> int:
        """How many stages a run of this controller has (the detection objective: 2)."""
        return 2 if self.objective == "detection" else 1

    def next_stage(self) -> None:
        """Go on from spreading to the ascent (objective="detection")."""
        if self.stage == "spread":
            self.stage = "ascend"
            self._partition = None

    def enter_stage(self, k: int) -> None:
        """Be in stage ``k`` of the run (the record's; see gridcov.stepping)."""
        if k >= 1:
            self.next_stage()

    def cost_of(self, partition: Partition) -> float:
        """What this controller minimises at a partition: H (H_r with a radius), or minus
        the detection value for ``objective="detection"``."""
        if self.objective == "detection":
            return -self.sensing.detection(partition)
        return partition.cost

    def _budget(self):
        return None if self.max_speed is None else self.max_speed * self.dt

    def record(self) -> RunRecord:
        """A new record of a run from the current positions, with this team's stop rule
        (``tol``, ``patience``): give it to :meth:`iter_steps`."""
        rule = StopRule(self.tol, self.patience, self._positions, start_state=self._state_key(), stages=self.stages)
        return RunRecord(self._positions, tol=self.tol, patience=self.patience, rule=rule)

    def iter_steps(self, iterations: int, record: RunRecord | None = None) -> Iterator[Step]:
        """Step until the robots settle or cycle (see :class:`StopRule`) or ``record``
        holds ``iterations`` steps, yielding each :class:`Step` once recorded (see
        :func:`gridcov.stepping.iter_steps`). Without ``record`` a new one is made;
        either way it is ``self.last_record`` afterwards::

            for step in team.iter_steps(300):
                send_goals(step.goals)
            team.last_record.rule.words       # "settled at step 41"
        """
        iterations = positive_int(iterations, "iterations", allow_zero=True)
        self.last_record = self.record() if record is None else record
        return iter_steps(self, self.last_record, iterations, sensing=self.sensing)

    def run(self, iterations: int) -> CoverageRun:
        """Step until the robots settle or cycle (see :class:`StopRule`) or
        ``iterations`` steps were taken; the whole run."""
        t_start = time.perf_counter()
        for _ in self.iter_steps(iterations):
            pass
        record = self.last_record
        return CoverageRun.from_record(record, self.grid, self.dt, sensing=self.sensing is not None,
                                       settings=self.settings(),
                                       timings={**record.timings(), "total_s": time.perf_counter() - t_start},
                                       final_weights=self._weights, balancer=self.balancer)

    def settings(self) -> dict:
        out = {"method": self.method, "centroid": self.centroid, "objective": self.objective,
               "max_speed": self.max_speed.tolist() if isinstance(self.max_speed, np.ndarray) else self.max_speed,
               "dt": self.dt, "tol": self.tol, "patience": self.patience, "order": self.order,
               "robots": len(self._positions), "radius": radius_setting(self.radius),
               "sensing": None if self.sensing is None else {
                   "radius": self.sensing.radius, "falloff": self.sensing.falloff,
                   "scale": self.sensing.scale}}
        if self._weights is not None:
            out["kind"] = self.kind
        if self.balancer is not None:
            out.update(capacity=self.balancer.capacity.tolist(), balance_tol=self.balancer.tol,
                       balance_iterations=self.balancer.iterations)
        if self._moving is not None:
            out.update(moving_density=type(self._moving).__name__, start_time=self.start_time,
                       feedforward=self.feedforward)
        return out


def lloyd(grid: GridMap, start, *, density=None, iterations: int = 200, method: str | None = None,
          centroid: str = "projected", max_speed: float | None = None, dt: float = 1.0,
          tol: float | None = None, patience: int = 3, sensing: Sensing | None = None,
          robots: int | None = None, seed=0, order: int = 2, incremental: bool = True, weights=None,
          kind: str = "power", capacity=None, balance_tol: float = DEFAULT_TOL,
          balance_iterations: int = DEFAULT_ITERATIONS, feedforward: str | None = None,
          start_time: float = 0.0, radius=None, objective: str = "locational") -> CoverageRun:
    """Run Lloyd's algorithm with robot motion from ``start`` until the team settles.

    Parameters
    ----------
    grid : GridMap
    start : (N, 2) array_like or str
        Start positions in world metres, or a start mode (``"random"``, ``"corner"``,
        ``"farthest"``, ``"kmeans++"``; see :func:`start_positions`) with ``robots`` and
        ``seed``.
    density : array_like, callable or MovingDensity, optional
        Information density phi (uniform by default): a field, ``f(x, y)``, or one that
        moves (``f(x, y, t)``, or a :class:`gridcov.moving.MovingDensity`: frames with
        times, Gaussians moving along paths), taken at each step's time.
    iterations : int
        The most steps to take.
    method : {"dijkstra", "fmm", "anyangle"}, optional
        How cells and distances are computed (see :func:`gridcov.geodesic_voronoi`);
        with "anyangle" robots also walk the exact shortest paths to their goals. None:
        ``gridcov.choices.DEFAULT_METHOD`` ("anyangle"), or "dijkstra" with
        ``objective="detection"``, which runs on Dijkstra cells only.
    centroid : {"projected", "geodesic"}
        ``"projected"``: the mass centroid, moved to the nearest cell of the robot's own
        cell when it lies elsewhere. ``"geodesic"``: a step along the density- and
        distance-weighted sum of the first-step directions of the shortest paths to the
        robot's cells (the gradient of the geodesic cost), projected the same way.
    max_speed : float or (N,) array_like, optional
        Metres per second, one for all or one per robot; each step a robot moves at most
        ``max_speed * dt`` along the shortest free path to its goal. None jumps to the
        goal (discrete Lloyd).
    dt : float
        Seconds per step.
    tol, patience : float, int
        Converged when no robot moved more than ``tol`` metres for ``patience`` steps
        (default ``tol``: 0.2 of a cell, :data:`gridcov.stepping.TOL_CELLS`);
        a run whose robots come back to where they stood before stops too (a cycle; see
        :class:`StopRule`), not converged.
    sensing : Sensing, optional
        Also report the paper's detection value and the covered fraction per step.
    objective : {"locational", "detection"}
        ``"locational"``: Lloyd's algorithm on the locational cost H (H_r with a radius).
        ``"detection"``: ascend the paper's detection value sum_i integral over V_i of
        f(d) phi with ``sensing``'s falloff and radius R (see :mod:`gridcov.detection`):
        Lloyd's law spreads the team until it settles (plain Lloyd, bit for bit), then
        gradient steps and steps toward the R-limited centroid, backtracked, taken by
        the robots whose gain beats their neighbours', raise it until it settles again:
        the value never falls in that stage, and never ends below plain Lloyd's. The
        run's ``costs`` are minus the detection value. Dijkstra cells only.
    incremental : bool
        Update Dijkstra partitions from the previous step instead of from scratch (the
        result is identical; see :mod:`gridcov.incremental`).
    weights, kind : (N,) array_like, {"power", "multiplicative"}
        Weighted cells (see :func:`gridcov.geodesic_voronoi`), same centroid law.
    capacity, balance_tol, balance_iterations : (N,) array_like or "speed", float, int
        Weights adapted every step so that mass shares follow capacities (or top
        speeds), see :mod:`gridcov.balance`; not settled before they are balanced.
    feedforward, start_time : {"tvd-d1", "dcdt"}, float
        A moving density: anticipate the centroids (see :mod:`gridcov.tracking`); the
        time of step 0.
    radius : float or (N,) array_like, optional
        Range-limited coverage (Cortés, Martínez and Bullo 2005): each robot's cell is
        the part of its geodesic cell within ``radius`` metres of it, its goal that
        cell's centroid, and the cost H_r (see :attr:`Partition.cost`), which discrete
        Lloyd decreases. A robot needs only the robots within 2r to find its cell.
        One radius for all, or one per robot. None or inf: no limit.

    Returns
    -------
    CoverageRun
    """
    moving = as_moving(density)
    seeding = moving.at(grid, start_time) if moving is not None and isinstance(start, str) else density
    start = resolve_start(grid, start, robots, seed=seed, density=seeding)
    team = Coverage(grid, start, density=density, method=method, centroid=centroid,
                    max_speed=max_speed, dt=dt, tol=tol, patience=patience, sensing=sensing,
                    order=order, incremental=incremental, weights=weights, kind=kind, capacity=capacity,
                    balance_tol=balance_tol, balance_iterations=balance_iterations, feedforward=feedforward,
                    start_time=start_time, radius=radius, objective=objective)
    return team.run(iterations)


__all__ = ["Coverage", "CoverageRun", "Step", "Sensing", "StopRule", "Trajectory", "lloyd", "start_positions",
           "project_to_cells", "project_goals", "move", "walk", "geodesic_gradient",
           "CENTROID_LAWS", "START_MODES"]
