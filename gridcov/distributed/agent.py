"""A robot of the distributed controller: it knows only its own state and what it was told.

State: its id and position, its previous cell, a neighbour table (ids, last known
positions, the step they were true at, and which message said so), the map, and what it
knows of the density. Each step runs the paper's Algorithm 1 inside Algorithm 2, in four
phases separated by message delivery:

0. share its position (POSITION); with ``hops`` k > 1 (or None: no limit) more radio
   rounds follow, in which it forwards the positions it newly heard, stamped with their
   step (RELAY; see :class:`gridcov.distributed.medium.PhasePlan`);
1. compute its own cell from itself and its known neighbours, share it (CELL);
2. for each neighbour j whose cell it heard: hand over R_ij = previous cell ∩ j's cell
   (HANDOVER: its mass, and in the sensed mode the density known there);
3. merge what was handed over, compute its centroid goal, move.

With ``objective="detection"`` (:mod:`gridcov.detection`) the team first spreads as above;
once the operator starts the ascent (STAGE, when the team has settled), a robot makes its
proposal in phase 1 and shares its gain (PROPOSAL), decides in phase 2 and moves in phase
3: the centralized functions on the same inputs, equal to the bit when it hears every
robot within ``gridcov.detection.required_range``.

The cell is grown by the multi-source Dijkstra kernel on a window of the map (its previous
cell's box plus a margin), seeded in global-id order with itself and every known neighbour
inside the window. A window result is accepted only with a certificate that it equals the
cell the same sites would give on the whole map; otherwise the margin doubles (the whole
map always passes). The certificate, in the kernel's exact fixed-point distances, with C
the robot's window cell, R the largest distance in C and B the window's edge cells that
have a free neighbour outside it:

  (i)   C holds no cell of B;
  (ii)  R < min over reached b in B of dist(b) + octile(b, box of C);
  (iii) every known site left outside the window is more than R (octile) from the box of C.

Any path that leaves the window passes some b after a prefix inside it of length at least
dist(b), and needs at least octile(b, box of C) more to come back to C; by (ii) it cannot
beat or tie a distance in C, so distances and labels on C are those of the whole map,
and by (i) no cell of the robot's true cell lies beyond the window's edge (its shortest
paths stay in its cell). (iii) does the same for the sites not seeded. With every Voronoi
neighbour known (cells touching across an edge or a legal diagonal), no unknown site can
own a cell of C either: a shortest path from the robot to such a cell must first cross
the cell of a neighbour, and that neighbour beats the robot from there on. So C is then
exactly the centralized cell, distances included, and centroid, goal and motion (the same
functions as the centralized controller, summed in its chunk order) agree to the bit.

With a cell radius r (range-limited cells V_i ∩ B(p_i, r)) no certificate is needed: the
window is the square of 2r around the robot, fronts stop at r. A site that beats the robot
in its ball is within r of that point along a path whose cells are within r of it (a grid
path gains at most one row or column per cell of length), so site and path lie within 2r:
with every robot within 2r known (a radio range of 2r) the cell is the centralized one to
the bit. The window and the work follow the ball, not the map.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from .._kernels import dijkstra, reduce
from .._kernels.common import SQRT2, padded_state
from .. import choices, windows
from ..detection import decide, propose
from ..motion import geodesic_gradient, project_goals, walk
from ..partition import cell_moments, centroids_from_moments, grow_cells
from . import anyangle_window as window, messages as msg
from .bounds import octile
from .medium import PhasePlan
from .messages import Region, trimmed


@dataclass(frozen=True)
class AgentSettings:
    centroid: str = "projected"
    max_speed: float | None = None
    dt: float = 1.0
    timeout: int = 3            # a neighbour whose news is older than this many steps is forgotten
    min_margin: int = 8         # cells of window around the previous cell, at least
    method: str = choices.DEFAULT_METHOD    # "anyangle": exact cells, certified in anyangle_window
    hops: int | None = 1        # radio hops a position may travel (None: no limit)
    relay_rounds: int = 1       # radio rounds of the position phase
    objective: str = "locational"
    sensing: object = None      # gridcov.Sensing, for objective="detection"


@dataclass
class Neighbour:
    position: np.ndarray
    step: int                   # the step at which the position was true
    delivery: int               # the delivery that told it
    via: int = -1               # the robot that sent that delivery (the neighbour itself, unless relayed)
    hops: int = 1               # radio hops the position took to get here


@dataclass
class _Cell:
    """The robot's certified cell of this step, on its window."""

    labels: np.ndarray
    dist: np.ndarray            # metres, flat padded window
    waypoints: np.ndarray | None
    site_rc: np.ndarray
    row0: int
    col0: int
    shape: tuple[int, int]
    me: int                     # the robot's label in the window
    region: Region | None
    attempts: int


class RobotAgent:
    """One robot. Talks only through :meth:`phase`: delivered messages in, messages out."""

    def __init__(self, robot_id: int, position, grid, knowledge, settings: AgentSettings, *,
                 sensor=None, state: np.ndarray | None = None, record: bool = False,
                 radius: float | None = None):
        self.id = int(robot_id)
        self.position = np.array(position, dtype=np.float64)
        self.grid = grid
        self.knowledge = knowledge
        self.settings = settings
        self.sensor = sensor
        self._state = padded_state(grid.free) if state is None else state
        self._shift = dijkstra.fixed_point_shift(grid.free_count)
        self._one = np.int64(1) << self._shift
        self._diagonal = np.int64(round(SQRT2 * 2.0 ** self._shift))
        self.radius = radius            # cell radius in metres (range-limited cells), or None
        self.neighbours: dict[int, Neighbour] = {}
        self.plan = PhasePlan(settings.relay_rounds)
        self.stage = "spread" if settings.objective == "detection" else None
        self._proposal = None
        self._proposals: list = []          # (id, gain, move, position, delivery) heard this step
        self._moving = False
        self._to_forward: dict[int, None] = {}      # robots whose position is news to pass on
        self.prev_cell: Region | None = None
        self._prev_radius_cells: float | None = None
        self._cell: _Cell | None = None
        self._fresh_cells: list[tuple[int, Region | None, int]] = []
        self._handovers: list[tuple[int, msg.Message, int]] = []
        self.record = record
        self.provenance: list[tuple] = []   # (step, phase, datum, sender, delivery, value)

    # -- the protocol ------------------------------------------------------------------------
    def phase(self, k: int, t: int, inbox):
        """Run phase ``k`` of step ``t`` on delivered ``(delivery id, bytes)``; returns
        (outgoing ``(recipient or None for broadcast, bytes)``, telemetry for the observer)."""
        t0 = time.perf_counter()
        self._receive(t, k, inbox)
        out, info = [], {}
        plan = self.plan
        if k == 0:
            self._forget(t)
            if self.sensor is not None:
                self.knowledge.learn(*self.sensor.read(self.position))
            out.append((None, msg.position_message(self.id, t, self.position)))
        elif plan.is_relay(k):
            out = self._relay(t)
        elif k == plan.cell:
            c0 = time.perf_counter()
            self._cell = self._compute_cell(t)
            cell = self._cell
            count = 0 if cell.region is None else cell.region.count
            mass = 0.0
            if cell.region is not None:
                r, c = cell.region.row, cell.region.col
                hh, ww = cell.region.mask.shape
                phi = self.knowledge.window(r, r + hh, c, c + ww, self.grid.free[r:r + hh, c:c + ww])
                mass = float(phi[cell.region.mask].sum() * self.grid.cell_area)
            out.append((None, msg.cell_message(self.id, t, self.position, mass, count, cell.region)))
            if self.stage == "ascend":
                p = self._proposal
                out.append((None, msg.proposal_message(self.id, t, self.position, p.gain, p.moved)))
            info = {"region": cell.region, "window_cells": cell.shape[0] * cell.shape[1],
                    "attempts": cell.attempts, "compute_s": time.perf_counter() - c0}
            if self.record:
                info["distance"] = self._cell_distances(cell)
        elif k == plan.handover:
            out = self._handover(t)
            if self.stage == "ascend":
                self._moving = self._decide(t)
        else:
            c0 = time.perf_counter()
            self._merge_handovers(t)
            if self.stage == "ascend":
                p = self._proposal
                goal, new, moved = (p.goal, p.position, p.moved) if self._moving else \
                    (self.position.copy(), self.position.copy(), 0.0)
            else:
                goal, new, moved = self._goal_and_move()
            self.prev_cell = self._cell.region
            self._prev_radius_cells = None if self.radius is not None or self.stage == "ascend" else \
                self._radius_cells(self._cell)
            self.position = new
            info = {"position": new, "goal": goal, "moved": moved, "compute_s": time.perf_counter() - c0}
            if self.sensor is not None:
                info["known_cells"] = self.knowledge.known_cells()
        info["agent_s"] = time.perf_counter() - t0
        return out, info

    def _receive(self, t: int, k: int, inbox) -> None:
        for delivery, payload in inbox:
            m = msg.decode(payload)
            if m.sender == self.id:
                continue
            if m.position is not None:
                self._learn(m.sender, m.step, m.position, delivery, m.sender, 1)
            if m.kind == msg.RELAY:
                for j, step, xy, hops in m.entries:
                    if j != self.id:
                        self._learn(j, step, xy, delivery, m.sender, hops + 1)
            elif m.kind == msg.PROPOSAL:
                self._proposals.append((m.sender, m.gain, m.mass, m.position, m.step, delivery))
            elif m.kind == msg.STAGE:
                self.stage = "ascend"
            elif m.kind == msg.CELL:
                self._fresh_cells.append((m.sender, m.region, delivery))
            elif m.kind == msg.HANDOVER:
                self._handovers.append((m.sender, m, delivery))

    def _learn(self, j: int, step: int, xy, delivery: int, via: int, hops: int) -> None:
        """Keep j's newest position (fewest hops); pass on news that may travel further."""
        known = self.neighbours.get(j)
        if known is None or step > known.step or (step == known.step and hops < known.hops):
            self.neighbours[j] = Neighbour(np.array(xy, dtype=np.float64), step, delivery, via, hops)
            limit = self.settings.hops
            if limit is None or hops < limit:
                self._to_forward[j] = None
        elif step == known.step and via == j:     # the robot itself said it again (its CELL)
            self.neighbours[j] = Neighbour(known.position, step, delivery, via, hops)

    def _relay(self, t: int):
        """Forward the positions newly heard (stamped with their step and hops)."""
        fresh, self._to_forward, known = sorted(self._to_forward), {}, self.neighbours
        entries = [(j, known[j].step, known[j].position, known[j].hops) for j in fresh if j in known]
        return [(None, msg.relay_message(self.id, t, entries))] if entries else []

    def _forget(self, t: int) -> None:
        for j in [j for j, n in self.neighbours.items() if t - n.step > self.settings.timeout]:
            del self.neighbours[j]

    def _use(self, t: int, k: int, datum: str, sender: int, delivery: int, value) -> None:
        if self.record:
            self.provenance.append((t, k, datum, sender, delivery, value))

    # -- phase 1: the cell ---------------------------------------------------------------------
    def _compute_cell(self, t: int) -> _Cell:
        grid = self.grid
        h_map, w_map = grid.shape
        ids = np.array(sorted([*self.neighbours, self.id]), dtype=np.int64)
        positions = np.array([self.position if j == self.id else self.neighbours[j].position for j in ids])
        for j in ids:
            if j != self.id:
                n = self.neighbours[j]
                xy = (float(n.position[0]), float(n.position[1]))
                if n.via == j:
                    self._use(t, self.plan.cell, "position", int(j), n.delivery, xy)
                else:
                    self._use(t, self.plan.cell, "relayed position", n.via, n.delivery, (int(j), *xy))
        cells = grid.world_to_cell(positions)
        mine = int(np.flatnonzero(ids == self.id)[0])
        if self.stage == "ascend":
            return self._proposal_cell(positions, mine)
        if self.radius is not None:
            return self._ball_cell(cells, mine, grid.world_to_grid(positions))
        r, c = cells[mine]
        if self.prev_cell is None:
            box = [r, r, c, c]
            others = np.delete(np.arange(len(ids)), mine)
            nearest = np.hypot(*(cells[others] - cells[mine]).T).min() if len(others) else 0.0
            margin = int(math.ceil(nearest)) + 2
        else:
            p = self.prev_cell
            box = [min(r, p.row), max(r, p.row + p.mask.shape[0] - 1),
                   min(c, p.col), max(c, p.col + p.mask.shape[1] - 1)]
            budget = 0.0 if self.settings.max_speed is None else \
                self.settings.max_speed * self.settings.dt / grid.resolution
            # a margin of the cell's radius passes (ii) nearly always; half of it is
            # refused so often that the retries cost more than the smaller window saves
            margin = int(math.ceil(self._prev_radius_cells + budget)) + 2
        margin = max(margin, self.settings.min_margin)
        want_waypoints = self.settings.centroid == "geodesic"
        site_rc_all = grid.world_to_grid(positions)
        attempts = 0
        while True:
            attempts += 1
            r0, r1 = max(0, box[0] - margin), min(h_map, box[1] + margin + 1)
            c0, c1 = max(0, box[2] - margin), min(w_map, box[3] + margin + 1)
            inside = (cells[:, 0] >= r0) & (cells[:, 0] < r1) & (cells[:, 1] >= c0) & (cells[:, 1] < c1)
            free = np.ascontiguousarray(grid.free[r0:r1, c0:c1])
            seeds = np.flatnonzero(inside)
            me = int(np.flatnonzero(seeds == mine)[0])
            whole = r0 == 0 and c0 == 0 and r1 == h_map and c1 == w_map
            if self.settings.method == "anyangle":      # exact cells, in metres already
                labels, dist, waypoints, region = window.grow(grid, positions, inside, mine, (r0, r1, c0, c1),
                                                              want_waypoints)
            else:
                labels, dist, waypoints = grow_cells(free, cells[seeds] - [r0, c0], site_rc_all[seeds],
                                                     self._shift, want_waypoints, r0, c0)
                region = self._certified_region(labels, dist, free, r0, c0, me, cells[~inside])
            if region is not False:
                break
            assert not whole, "the whole map has no edge and seeds every site: it always passes"
            margin *= 2
        if dist.dtype == np.int64:      # Dijkstra's fixed point
            dijkstra.finalize_distance(dist, labels, grid.resolution, self._shift, 0, len(dist))
        return _Cell(labels, dist.view(np.float64), waypoints, site_rc_all[seeds], r0, c0, free.shape, me,
                     region, attempts)

    def _ball_cell(self, cells: np.ndarray, mine: int, site_rc_all: np.ndarray) -> _Cell:
        """The range-limited cell, on the window of 2r around it (see the module docstring)."""
        win = windows.around(self.grid, cells, mine, int(math.floor(2.0 * self.radius / self.grid.resolution)) + 1)
        labels, dist, waypoints = windows.grow(self.grid, win, cells, site_rc_all, self.radius,
                                               self.settings.centroid == "geodesic")
        region = self._region_of(labels, win.shape, win.row0, win.col0, win.me)
        return _Cell(labels, dist, waypoints, site_rc_all[win.seeds], win.row0, win.col0, win.shape, win.me,
                     region, 1)

    def _proposal_cell(self, positions: np.ndarray, mine: int) -> _Cell:
        """The detection ascent's proposal and cell (limited to R + band; gridcov.detection)."""
        grid = self.grid
        budget = None if self.settings.max_speed is None else self.settings.max_speed * self.settings.dt
        p = propose(grid, self._state, self.settings.sensing, positions, mine,
                    lambda r0, r1, c0, c1: self.knowledge.window(r0, r1, c0, c1, grid.free[r0:r1, c0:c1]), budget)
        self._proposal = p
        region = self._region_of(p.labels, p.shape, p.row0, p.col0, p.me)
        return _Cell(p.labels, p.dist, None, None, p.row0, p.col0, p.shape, p.me, region, 1)

    def _decide(self, t: int) -> bool:
        """Move this step? Only with a gain above that of every robot it interacts with."""
        heard, self._proposals = self._proposals, []
        others = []
        for j, gain, move, xy, step, delivery in heard:
            if step == t:
                self._use(t, self.plan.handover, "proposal", j, delivery, gain)
                others.append((j, gain, move, np.array(xy)))
        p = self._proposal
        return decide(self.id, p.gain, p.moved, self.position, others, self.settings.sensing, self.grid.resolution)

    @staticmethod
    def _region_of(labels, shape, r0, c0, me):
        h, w = shape
        return trimmed(labels.reshape(h + 2, w + 2)[1:-1, 1:-1] == me, r0, c0)

    def _certified_region(self, labels, dist, free, r0, c0, me, outside_cells):
        """The robot's cell on this window if the certificate holds (None when the cell is
        empty: a lower id shares the robot's grid cell), else False."""
        grid = self.grid
        h_map, w_map = grid.shape
        h, w = free.shape
        lab = labels.reshape(h + 2, w + 2)[1:-1, 1:-1]
        dis = dist.reshape(h + 2, w + 2)[1:-1, 1:-1]
        mine = lab == me
        rows = np.flatnonzero(mine.any(axis=1))
        if len(rows) == 0:
            return None
        cols = np.flatnonzero(mine.any(axis=0))
        box = a0, a1, b0, b1 = rows[0], rows[-1], cols[0], cols[-1]
        radius = dis[mine].max()
        edge_r, edge_c = [], []
        if r0 > 0:
            cs = np.flatnonzero(free[0] & grid.free[r0 - 1, c0:c0 + w])
            edge_r.append(np.zeros_like(cs)), edge_c.append(cs)
        if r0 + h < h_map:
            cs = np.flatnonzero(free[-1] & grid.free[r0 + h, c0:c0 + w])
            edge_r.append(np.full_like(cs, h - 1)), edge_c.append(cs)
        if c0 > 0:
            rs = np.flatnonzero(free[:, 0] & grid.free[r0:r0 + h, c0 - 1])
            edge_r.append(rs), edge_c.append(np.zeros_like(rs))
        if c0 + w < w_map:
            rs = np.flatnonzero(free[:, -1] & grid.free[r0:r0 + h, c0 + w])
            edge_r.append(rs), edge_c.append(np.full_like(rs, w - 1))
        if edge_r:
            er, ec = np.concatenate(edge_r), np.concatenate(edge_c)
            if mine[er, ec].any():
                return False                                     # (i)
            reached = lab[er, ec] >= 0
            er, ec = er[reached], ec[reached]
            bound = dis[er, ec] + octile(er, ec, *box, self._one, self._diagonal)
            if len(bound) and bound.min() <= radius:
                return False                                     # (ii)
        if len(outside_cells):
            far = octile(outside_cells[:, 0] - r0, outside_cells[:, 1] - c0, *box, self._one, self._diagonal)
            if far.min() <= radius:
                return False                                     # (iii)
        return Region(r0 + int(a0), c0 + int(b0), np.ascontiguousarray(mine[a0:a1 + 1, b0:b1 + 1]))

    def _radius_cells(self, cell: _Cell) -> float:
        if cell.region is None:
            return 0.0
        h, w = cell.shape
        lab = cell.labels.reshape(h + 2, w + 2)[1:-1, 1:-1]
        dis = cell.dist.reshape(h + 2, w + 2)[1:-1, 1:-1]
        return float(dis[lab == cell.me].max()) / self.grid.resolution

    @staticmethod
    def _cell_distances(cell: _Cell) -> np.ndarray | None:
        if cell.region is None:
            return None
        h, w = cell.shape
        reg = cell.region
        dis = cell.dist.reshape(h + 2, w + 2)[1:-1, 1:-1]
        r, c = reg.row - cell.row0, reg.col - cell.col0
        return dis[r:r + reg.mask.shape[0], c:c + reg.mask.shape[1]][reg.mask].copy()

    # -- phase 2: handover -------------------------------------------------------------------
    def _handover(self, t: int):
        out = []
        fresh, self._fresh_cells = self._fresh_cells, []
        if self.prev_cell is None:
            return out
        for j, region, delivery in fresh:
            self._use(t, self.plan.handover, "cell", j, delivery, None if region is None else region.count)
            if region is None:
                continue
            shared = self.prev_cell.intersect(region)
            if shared is None:
                continue
            mass, known, values = self.knowledge.handover_payload(shared)
            out.append((j, msg.handover_message(self.id, j, t, mass * self.grid.cell_area, shared.count,
                                                known, values)))
        return out

    # -- phase 3: merge, goal, move ----------------------------------------------------------
    def _merge_handovers(self, t: int) -> None:
        pending, self._handovers = self._handovers, []
        for j, m, delivery in pending:
            self._use(t, self.plan.move, "handover", j, delivery, m.count)
            if m.region is not None and self.knowledge.mode == "sensed":
                self.knowledge.learn_region(m.region, m.values)

    def _goal_and_move(self):
        cell = self._cell
        grid = self.grid
        h, w = cell.shape
        r0, c0 = cell.row0, cell.col0
        pos = self.position[None, :]
        if cell.region is None:
            return self.position.copy(), self.position.copy(), 0.0
        free = grid.free[r0:r0 + h, c0:c0 + w]
        phi = self.knowledge.window(r0, r0 + h, c0, c0 + w, free)
        n = len(cell.site_rc)
        sums, bbox = cell_moments(cell.labels, cell.dist, phi, n, r0, c0, threads=False)
        me = cell.me
        mass = sums[me:me + 1, reduce.MASS] * grid.cell_area
        if self.settings.centroid == "projected":
            raw = centroids_from_moments(grid, sums[me:me + 1])
        else:
            raw = pos + geodesic_gradient(cell.labels, cell.dist, phi, cell.waypoints, cell.site_rc,
                                          sums[:, reduce.MASS], r0, threads=False)[me:me + 1]
        labels_of_me = np.array([me])
        goal = project_goals(grid, cell.labels, w + 2, r0, c0, labels_of_me, mass, bbox[me:me + 1], raw, pos)
        budget = None if self.settings.max_speed is None else self.settings.max_speed * self.settings.dt
        longest = int(sums[me, reduce.COUNT]) + 2
        new, moved, _ = walk(grid, cell.labels, cell.dist, w + 2, r0, c0, labels_of_me, longest, pos, goal,
                             budget, self._state)
        return goal[0], new[0], float(moved[0])


__all__ = ["RobotAgent", "AgentSettings", "Neighbour"]
