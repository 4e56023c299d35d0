"""The paper's own objective: robots that ascend the detection value
J = sum_i integral over V_i of f(d(q, p_i)) phi(q) dq (``objective="detection"``).

J is the integral of f(distance to the nearest robot) times phi, so it depends on a robot
only within the sensing radius R of it. Each step, every robot, on a window of the map
around itself and from the robots it knows there:

1. grows its cell limited to R plus a band (the fronts stop there) and takes the
   gradient of J with respect to its position: the integral over its cell of -f'(d)
   phi u, u the unit direction of the shortest path's first step (minus the gradient
   of d), plus, where f jumps at R, the jump times the integral of phi u over the part
   of its ball's boundary in its cell (by co-area, a band of +-1.5 cells around R). For
   the step falloff only the boundary term is left.
2. proposes a move, backtracking: the gradient's mean direction times R, then half of
   it, ..., and likewise toward its limited cell's centroid (the range-limited Lloyd
   move); each goal kept in its cell and walked to at the speed limit. Its *gain* is the
   change of J if it alone moved (a window sum, exact for J's cells within R of it); it
   keeps the first step of each family that raises J, and the better of the two.
3. moves if its gain is positive and beats the gain of every robot it interacts with
   (robots closer than 2R plus both their moves plus a cell diagonal), ties to the lower
   index. Robots that move at once then change J on disjoint sets of cells, so J rises
   by the sum of their gains: it never falls, on any map.

Robots need to hear the robots within :func:`required_range` (2R plus twice the longest
move, plus a cell diagonal); the distributed agents then compute the very same proposals
(see gridcov.distributed.agent) and the runs are equal to the bit. Dijkstra cells only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._kernels import detection as kernel
from ._validate import choice
from .choices import COVERAGE_OBJECTIVES
from .errors import InputError, describe
from . import windows
from ._kernels import reduce
from .moments import cell_moments, centroids_from_moments
from .motion import project_goals, walk

#: Half-width, in cells, of the band around R over which the boundary term is taken.
SHELL_CELLS = 1.5
#: Halvings of a proposed step before a robot gives up on it.
TRIALS = 5
#: A move is proposed only if it raises J by more than this fraction of the density's
#: mass on the robot's window (far above the round-off of the sums of J).
GAIN_TOL = 1e-9
FALLOFF_CODES = {"exponential": 1, "linear": 2, "none": 3}


def check_objective(objective, sensing, method: str, radius) -> str:
    """The objective, checked with the arguments it needs (one line for each mistake)."""
    objective = choice(objective, "objective", COVERAGE_OBJECTIVES)
    if objective == "detection":
        if sensing is None:
            raise InputError('sensing: objective="detection" needs a sensing model, gridcov.Sensing(radius, '
                             'falloff); got None')
        if method != "dijkstra":
            raise InputError(f'method: objective="detection" runs on Dijkstra cells; pass method="dijkstra" '
                             f'or leave method out, got {describe(method)}')
        if radius is not None:
            raise InputError(f'radius: objective="detection" limits cells to the sensing radius itself; '
                             f'leave radius out, got {describe(radius)}')
        if sensing.per_robot:
            raise InputError(f'sensing: objective="detection" takes one sensing radius for the whole team, '
                             f'got one per robot {describe(sensing.radius)}')
    return objective


def cell_radius(sensing, resolution: float) -> float:
    """How far a robot's cell reaches for the gradient: R plus the boundary band."""
    return sensing.radius + SHELL_CELLS * resolution


def longest_move(sensing, resolution: float, budget_m: float | None) -> float:
    """The longest move a proposal can make: to a goal in the limited cell, walked at
    most ``budget_m`` metres."""
    reach = cell_radius(sensing, resolution)
    return reach if budget_m is None else min(reach, budget_m)


def required_range(grid, sensing, budget_m: float | None) -> float:
    """The radio range (Euclidean) at which a robot knows every robot its proposal and
    its decision depend on."""
    res = grid.resolution
    r_cell = cell_radius(sensing, res)
    s = longest_move(sensing, res, budget_m)
    return max(2.0 * r_cell, 2.0 * sensing.radius + 2.0 * s) + math.sqrt(2.0) * res


def interacts(a, b, move_a: float, move_b: float, radius: float, resolution: float) -> bool:
    """Can two robots' moves change J on a common cell? (Each changes it only within R of
    its old or new cell; a robot stands within half a cell diagonal of its cell's centre.)"""
    return math.hypot(a[0] - b[0], a[1] - b[1]) <= 2.0 * radius + move_a + move_b + math.sqrt(2.0) * resolution


@dataclass(frozen=True)
class Proposal:
    """What a robot proposes in a step (world metres)."""

    goal: np.ndarray            # (2,) where it heads (its position when it stays)
    position: np.ndarray        # (2,) where it would end
    path: np.ndarray            # (k, 2) the polyline it would walk
    moved: float                # metres
    gain: float                 # J after the move minus J now, the others staying
    labels: np.ndarray          # the window's flat padded labels (cells limited to R + band)
    dist: np.ndarray            # and distances (metres)
    row0: int
    col0: int
    shape: tuple
    me: int                     # the robot's label in the window


def window_reach(sensing, resolution: float, budget_m: float | None) -> int:
    """Half-width in cells of a robot's window: its cell's competitors (2 (R + band)) and
    the cells of J its move can change, with their competitors (2R + the move)."""
    r_cell = cell_radius(sensing, resolution)
    s = longest_move(sensing, resolution, budget_m)
    return int(math.floor(max(2.0 * r_cell, 2.0 * sensing.radius + s) / resolution)) + 2


def propose(grid, state, sensing, positions, me: int, density_window, budget_m: float | None) -> Proposal:
    """Robot ``me``'s proposal from the ``positions`` (world metres, in id order) of the
    robots it knows; ``density_window(r0, r1, c0, c1)`` gives phi on a window."""
    res = grid.resolution
    kind = FALLOFF_CODES[sensing.falloff]
    scale = sensing.scale or 1.0
    R = sensing.radius
    cells = grid.world_to_cell(positions)
    site_rc = grid.world_to_grid(positions)
    win = windows.around(grid, cells, me, window_reach(sensing, res, budget_m))
    r0, c0, w_me = win.row0, win.col0, win.me
    free = grid.free[r0:win.row1, c0:win.col1]
    phi = np.ascontiguousarray(density_window(r0, win.row1, c0, win.col1))
    pw = free.shape[1] + 2
    labels, dist, first = windows.grow(grid, win, cells, site_rc, cell_radius(sensing, res), True)
    sums, bbox = cell_moments(labels, dist, phi, len(win.seeds), r0, c0, threads=False)
    mass = sums[w_me:w_me + 1, reduce.MASS] * grid.cell_area
    pos = positions[me:me + 1]
    ascent = np.zeros(3)
    kernel.ascent_sums(labels, dist, phi, first, site_rc[win.seeds], pw, w_me, kind, scale, R, SHELL_CELLS * res,
                       ascent)
    direction = ascent[:2] / ascent[2] if ascent[2] > 0 else np.zeros(2)
    centroid = centroids_from_moments(grid, sums[w_me:w_me + 1])[0]
    _, before, _ = windows.grow(grid, win, cells, site_rc, R)
    tol = GAIN_TOL * float(phi[free].sum()) * grid.cell_area
    longest = int(sums[w_me, reduce.COUNT]) + 2

    def trial(raw):
        goal = project_goals(grid, labels, pw, r0, c0, np.array([w_me]), mass, bbox[w_me:w_me + 1], raw[None, :], pos)
        new, moved, paths = walk(grid, labels, dist, pw, r0, c0, np.array([w_me]), longest, pos, goal, budget_m, state)
        moved_cell = grid.world_to_cell(new)[0]
        if (moved_cell == cells[me]).all():
            return None          # the same cell: J does not change, nor will it for a shorter step
        at = cells.copy()
        at[me] = moved_cell
        _, after, _ = windows.grow(grid, win, at, site_rc, R)
        return goal[0], new[0], paths[0], float(moved[0]), kernel.gain(before, after, phi, pw, kind, scale, R) \
            * grid.cell_area

    best = None
    for target in (pos[0] + R * direction, centroid):
        if not np.isfinite(target).all():
            continue
        for k in range(TRIALS):
            got = trial(pos[0] + (target - pos[0]) * 0.5 ** k)
            if got is None:
                break
            if got[4] > tol:
                if best is None or got[4] > best[4]:
                    best = got
                break
    if best is None:
        here = positions[me].copy()
        best = (here, here, here[None, :].copy(), 0.0, 0.0)
    goal, new, path, moved, gained = best
    return Proposal(goal, new, path, moved, gained, labels, dist, r0, c0, win.shape, w_me)


def decide(me: int, proposal_gain: float, proposal_move: float, position, others, sensing, resolution) -> bool:
    """Does robot ``me`` move? ``others``: (id, gain, move, position) of the robots whose
    proposals it knows; it moves when its gain is positive and beats every positive
    gain of a robot it interacts with (equal gains: the lower id)."""
    if proposal_gain <= 0.0:
        return False
    for j, g, s, p in others:
        if j == me or g <= 0.0:
            continue
        if interacts(position, p, proposal_move, s, sensing.radius, resolution) and \
                (g > proposal_gain or (g == proposal_gain and j < me)):
            return False
    return True


def schedule(positions, proposals, sensing, resolution) -> np.ndarray:
    """(N,) bool: which robots move (:func:`decide` for each, knowing every proposal)."""
    others = [(j, p.gain, p.moved, positions[j]) for j, p in enumerate(proposals) if p.gain > 0.0]
    return np.array([decide(i, p.gain, p.moved, positions[i], others, sensing, resolution)
                     for i, p in enumerate(proposals)], dtype=bool)


def ascent_step(grid, state, sensing, positions, density, budget):
    """One centralized step of the ascent: every robot's proposal (``budget``: metres per
    step, one for all or one per robot, or None) and the moves of the robots
    :func:`schedule` lets go. Returns (goals, new positions, metres moved, paths)."""
    proposals = [propose(grid, state, sensing, positions, i, lambda r0, r1, c0, c1: density[r0:r1, c0:c1],
                         budget if budget is None or np.ndim(budget) == 0 else float(budget[i]))
                 for i in range(len(positions))]
    movers = schedule(positions, proposals, sensing, grid.resolution)
    new, goals, moved, paths = positions.copy(), positions.copy(), np.zeros(len(positions)), []
    for i, p in enumerate(proposals):
        if movers[i]:
            new[i], goals[i], moved[i] = p.position, p.goal, p.moved
        path = p.path.copy() if movers[i] else positions[i:i + 1].copy()
        path.flags.writeable = False
        paths.append(path)
    return goals, new, moved, tuple(paths)


__all__ = ["Proposal", "propose", "ascent_step", "check_objective", "decide", "schedule", "required_range", "cell_radius",
           "window_reach", "SHELL_CELLS", "TRIALS", "GAIN_TOL"]
