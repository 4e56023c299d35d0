"""Goals in free space and robot motion along shortest free paths.

Positions here are continuous cell coordinates ``(row, col)`` of the unpadded grid:
cell (r, c) spans [r - 0.5, r + 0.5] x [c - 0.5, c + 0.5], its centre at (r, c).
Arrays are the partition's flat padded ones.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from .common import diagonal_sides, neighbour, segment_is_free
from .coords import cell_of, grid_of, world_of
from .reduce import MASS, MASS_COL, MASS_ROW

SQRT2 = math.sqrt(2.0)


@nb.njit(cache=True, nogil=True)
def nearest_cell_of_label(labels, pw, lab, r0, r1, c0, c1, pr, pc, row0=0, col0=0):
    """Flat index of the cell labelled ``lab`` inside rows r0..r1, cols c0..c1 whose
    centre is nearest to (pr, pc); ties go to the first in raster order. On a window
    whose cell (0, 0) is the map's (row0, col0), rows and columns are the window's and
    (pr, pc) the map's, so that distances are computed exactly as on the whole map.

    Rows are visited nearest first, and only the columns that could hold a cell as near
    as the best so far: a row farther than the best distance is never read."""
    best = -1
    best_d2 = np.inf
    # the row nearest (pr, pc), clamped into r0..r1; then alternately below and above
    centre = int(min(max(np.floor(pr - row0 + 0.5), r0), r1))   # clamped as a float: pr may be far
    below = centre
    above = centre - 1
    while below <= r1 or above >= r0:
        # the nearer of the next row down and the next row up
        d_below = (below + row0 - pr) ** 2 if below <= r1 else np.inf
        d_above = (above + row0 - pr) ** 2 if above >= r0 else np.inf
        if d_below <= d_above:
            r = below
            dr2 = d_below
            below += 1
        else:
            r = above
            dr2 = d_above
            above -= 1
        if dr2 > best_d2:
            break       # every row left is farther still
        lo = c0
        hi = c1
        if best_d2 < np.inf:
            reach = np.sqrt(best_d2 - dr2) + 1.0    # a margin over the rounding of sqrt
            lo = int(min(max(np.floor(pc - col0 - reach), c0), c1 + 1))
            hi = int(max(min(np.ceil(pc - col0 + reach), c1), c0 - 1))
        base = (r + 1) * pw + 1
        for c in range(lo, hi + 1):
            if labels[base + c] == lab:
                d2 = dr2 + (c + col0 - pc) ** 2
                if d2 < best_d2 or (d2 == best_d2 and base + c < best):
                    best_d2 = d2
                    best = base + c
    return best


@nb.njit(cache=True, nogil=True)
def project_all(labels, lpw, row0, col0, robot_labels, mass, bbox, raw, positions, ox, oy, res, h, goals):
    """Every robot's goal in its own cell (see gridcov.motion.project_goals): ``raw`` where
    it lies in a cell labelled ``robot_labels[i]`` of the flat padded ``labels`` (width
    ``lpw``, a window at (row0, col0) or the whole map), else the centre of the nearest
    such cell (inside ``bbox[i]``, map rows and columns); the robot's position where its
    mass is 0 or ``raw`` is not finite. Writes ``goals``; returns False when a position
    kept is not finite (then ``goals`` holds the goals before projection, where it stopped)."""
    n = raw.shape[0]
    for i in range(n):      # as they come, or kept; the goals as GridMap.world_to_cell would see them
        keep = not (mass[i] > 0 and np.isfinite(raw[i, 0]) and np.isfinite(raw[i, 1]))
        goals[i, 0] = positions[i, 0] if keep else raw[i, 0]
        goals[i, 1] = positions[i, 1] if keep else raw[i, 1]
        if not (np.isfinite(goals[i, 0]) and np.isfinite(goals[i, 1])):
            return False
    wh = labels.shape[0] // lpw - 2
    for i in range(n):
        if mass[i] > 0 and np.isfinite(raw[i, 0]) and np.isfinite(raw[i, 1]):
            goals[i, 0], goals[i, 1] = in_own_cell(labels, lpw, wh, row0, col0, robot_labels[i], bbox[i],
                                                   raw[i, 0], raw[i, 1], ox, oy, res, h)
    return True


@nb.njit(cache=True, nogil=True, inline="always")
def in_own_cell(labels, lpw, wh, row0, col0, lab, box, gx, gy, ox, oy, res, h):
    """The world point (gx, gy) if it lies in a cell labelled ``lab``, else the centre of
    the nearest such cell inside ``box`` (map rows and columns): project_all for one robot."""
    r, c = cell_of(gx, gy, ox, oy, res, h)
    r -= row0
    c -= col0
    if 0 <= r < wh and 0 <= c < lpw - 2 and labels[(r + 1) * lpw + c + 1] == lab:
        return gx, gy
    pr, pc = grid_of(gx, gy, ox, oy, res, h)
    flat = nearest_cell_of_label(labels, lpw, lab, box[0] - row0, box[1] - row0, box[2] - col0, box[3] - col0,
                                 pr, pc, row0, col0)
    return world_of(flat // lpw - 1 + row0, flat % lpw - 1 + col0, ox, oy, res, h)


@nb.njit(cache=True, nogil=True)
def centroid_goals(sums, boxes, cell_area, labels, lpw, positions, ox, oy, res, h, goals):
    """project_all of every cell's mass centroid on a whole map's partition (robot i's
    cell labelled i), from its moment sums and boxes: the centroids as coords.centroids
    computes them, the masses as Partition.mass (``sums`` mass times ``cell_area``).
    False when a position kept is not finite (``goals`` partly written)."""
    wh = labels.shape[0] // lpw - 2
    for i in range(sums.shape[0]):
        m = sums[i, MASS]
        gx = np.nan
        gy = np.nan
        if m > 0:
            gx, gy = world_of(sums[i, MASS_ROW] / m, sums[i, MASS_COL] / m, ox, oy, res, h)
        if m * cell_area > 0 and np.isfinite(gx) and np.isfinite(gy):
            goals[i, 0], goals[i, 1] = in_own_cell(labels, lpw, wh, 0, 0, i, boxes[i], gx, gy, ox, oy, res, h)
        else:
            goals[i, 0] = positions[i, 0]
            goals[i, 1] = positions[i, 1]
            if not (np.isfinite(goals[i, 0]) and np.isfinite(goals[i, 1])):
                return False
    return True


# Two steps whose keys differ by less than this many cells (plus the rounding of the
# distances) are a tie, given to the first in direction order. Dijkstra's fixed-point
# lengths of true ties differ by rounding only (below 1e-11 cells); lengths m + n sqrt(2)
# that differ at all differ by more than 1e-9 cells on any path shorter than 1e8 cells.
TIE_CELLS = 1e-9


@nb.njit(cache=True, nogil=True)
def trace_to_site(labels, dist, pw, start, out, resolution):
    """Follow shortest-path predecessors from cell ``start`` down to its site.

    ``dist`` is in metres and a step is ``resolution`` (orthogonal) or ``sqrt(2) *
    resolution`` (diagonal) metres long. From each cell, step to the neighbour of the
    same site that minimises ``dist[n] + step length`` among those closer to the site
    (diagonals only where both cells beside the step are free); keys within
    ``TIE_CELLS`` cells of the least go to the first in direction order (N, E, S, W,
    NE, SE, SW, NW), so the path does not depend on the resolution. With Dijkstra
    distances every step is an exact predecessor (the traced path's length is the
    distance); with fast marching it descends the travel time. Writes flat indices,
    ``start`` first, into ``out`` and returns how many; stops at a cell with no closer
    neighbour (the site's own cell).
    """
    lab = labels[start]
    cur = start
    n = 0
    out[n] = cur
    n += 1
    diagonal = SQRT2 * resolution
    keys = np.empty(8)
    while n < out.shape[0]:
        dc = dist[cur]
        best_key = np.inf
        for d in range(8):
            keys[d] = np.inf
            nb_ = neighbour(cur, d, pw)
            if labels[nb_] != lab or not dist[nb_] < dc:
                continue
            if d >= 4:
                side_a, side_b = diagonal_sides(cur, d, pw)
                if labels[side_a] < 0 or labels[side_b] < 0:
                    continue
                keys[d] = dist[nb_] + diagonal
            else:
                keys[d] = dist[nb_] + resolution
            if keys[d] < best_key:
                best_key = keys[d]
        if best_key == np.inf:
            break
        tie = best_key + TIE_CELLS * resolution + 4e-16 * dc
        for d in range(8):
            if keys[d] <= tie:
                cur = neighbour(cur, d, pw)
                break
        out[n] = cur
        n += 1
    return n


@nb.njit(cache=True, nogil=True)
def advance(state, pw, path_rc, n_points, budget, walked_rc):
    """Walk at most ``budget`` (in cells) from path_rc[0] toward path_rc[n_points - 1]
    along the taut string through the path's points, never through an obstacle.

    ``path_rc`` holds (row, col) points: the robot, the centres of the cells of its grid
    path, the goal; consecutive points are in one cell or in cells a legal step apart.
    From the current point the walk heads for the farthest point ahead that it sees in a
    straight line (up to the first point it cannot see), so every segment walked is free
    and where the goal is in sight the walk is the straight segment to it, whatever the
    budget. Writes the walked polyline (start, turns, end) into
    ``walked_rc`` and returns (number of its points, length walked).
    """
    cr = path_rc[0, 0]
    cc = path_rc[0, 1]
    walked_rc[0, 0] = cr
    walked_rc[0, 1] = cc
    n_walked = 1
    remaining = budget
    walked = 0.0
    idx = 0
    while idx < n_points - 1 and remaining > 0.0:
        j = idx + 1
        while j + 1 < n_points:
            if not segment_is_free(state, pw, cr, cc, path_rc[j + 1, 0], path_rc[j + 1, 1]):
                break
            j += 1
        tr = path_rc[j, 0]
        tc = path_rc[j, 1]
        seg = math.hypot(tr - cr, tc - cc)
        if seg <= remaining:
            cr = tr
            cc = tc
            remaining -= seg
            walked += seg
            idx = j
        else:
            f = remaining / seg
            cr = cr + f * (tr - cr)
            cc = cc + f * (tc - cc)
            walked += remaining
            remaining = 0.0
        walked_rc[n_walked, 0] = cr
        walked_rc[n_walked, 1] = cc
        n_walked += 1
    return n_walked, walked


@nb.njit(cache=True, nogil=True)
def walk_all(labels, dist, lpw, row0, col0, state, pw, start_rc, goal_rc, goal_flat, budgets,
             longest, walked_rc, offsets, moved, resolution):
    """Move every robot i at most ``budgets[i]`` cells along its shortest free path.

    ``labels``/``dist`` (metres; cells are ``resolution`` metres wide) are a partition's
    flat padded arrays of width ``lpw``, either of the whole map or of a window whose
    cell (0, 0) is the map's (row0, col0); ``state`` is the whole map's (width ``pw``).
    ``start_rc``/``goal_rc``: (N, 2) positions in the map's cell coordinates;
    ``goal_flat``: the flat padded cell of each goal in ``labels`` (which is in the
    robot's own cell), or -1 for a robot that stays. ``longest``: the most cells a path
    can have (the largest cell's size).
    Robot i's walked polyline goes into ``walked_rc[offsets[i]:offsets[i + 1]]``, whose
    room is ``ceil(budgets[i]) + 4`` points: every segment but the first and the last is
    at least one cell long (``walked_rc`` holds the sum). ``moved`` receives the lengths
    walked, in cells.
    """
    n = start_rc.shape[0]
    trace = np.empty(longest, dtype=np.int64)
    pts = np.empty((longest + 2, 2))
    used = 0
    for i in range(n):
        offsets[i] = used
        if goal_flat[i] < 0:
            walked_rc[used, 0] = start_rc[i, 0]
            walked_rc[used, 1] = start_rc[i, 1]
            used += 1
            moved[i] = 0.0
            continue
        k = trace_to_site(labels, dist, lpw, goal_flat[i], trace, resolution)
        pts[0, 0] = start_rc[i, 0]
        pts[0, 1] = start_rc[i, 1]
        for j in range(k):
            cell = trace[k - 1 - j]
            pts[j + 1, 0] = cell // lpw - 1 + row0
            pts[j + 1, 1] = cell % lpw - 1 + col0
        pts[k + 1, 0] = goal_rc[i, 0]
        pts[k + 1, 1] = goal_rc[i, 1]
        room = int(math.ceil(budgets[i])) + 4
        m, length = advance(state, pw, pts, k + 2, budgets[i], walked_rc[used:used + room])
        used += m
        moved[i] = length
    offsets[n] = used
    return used


@nb.njit(cache=True, nogil=True)
def walk_plan(labels, lpw, row0, col0, robot_labels, positions, goals, everyone, each, cap, ox, oy, res, h,
              start_rc, goal_rc, goal_flat, budgets):
    """What walk_all needs, from world positions and goals (see gridcov.motion.walk):
    writes their grid coordinates, the goals' flat cells in ``labels`` (-1 for a robot
    whose goal is its position) and the budgets in cells: ``each[i]`` metres (or
    ``everyone`` when ``each`` is empty) over ``res``, at most ``cap``. Returns the room
    the walked polylines need (``ceil(budgets[i]) + 4`` points each); or -1 when a goal is
    not finite, -2 when a goal lies outside its robot's cell (``robot_labels``), -3 when
    a budget is not finite."""
    n = positions.shape[0]
    for i in range(n):
        if not (np.isfinite(goals[i, 0]) and np.isfinite(goals[i, 1])):
            return -1
    for i in range(n):
        gx = goals[i, 0]
        gy = goals[i, 1]
        start_rc[i, 0], start_rc[i, 1] = grid_of(positions[i, 0], positions[i, 1], ox, oy, res, h)
        goal_rc[i, 0], goal_rc[i, 1] = grid_of(gx, gy, ox, oy, res, h)
        if gx == positions[i, 0] and gy == positions[i, 1]:
            goal_flat[i] = -1
            continue
        r, c = cell_of(gx, gy, ox, oy, res, h)
        flat = (r - row0 + 1) * lpw + c - col0 + 1
        if flat < 0 or flat >= labels.shape[0] or labels[flat] != robot_labels[i]:
            return -2
        goal_flat[i] = flat
    room = 0
    for i in range(n):
        b = (everyone if each.shape[0] == 0 else each[i]) / res
        if b > cap:         # np.minimum: NaN stays NaN
            b = cap
        if not np.isfinite(b):
            return -3
        budgets[i] = b
        room += int(math.ceil(b)) + 4
    return room


@nb.njit(cache=True, nogil=True)
def walk_finish(walked_rc, used, offsets, moved, positions, goals, start_rc, goal_rc, goal_flat, ox, oy, res, h):
    """The walked polylines in world metres (a new (used, 2) array) and each robot's new
    position: its path's last point, exactly its goal when it reached it, its position
    when it stays. Scales ``moved`` from cells to metres."""
    xy = np.empty((used, 2))
    for k in range(used):
        xy[k, 0], xy[k, 1] = world_of(walked_rc[k, 0], walked_rc[k, 1], ox, oy, res, h)
    n = positions.shape[0]
    new = np.empty((n, 2))
    close = 1e-9 * max(1.0, res)
    for i in range(n):
        last = offsets[i + 1] - 1
        new[i, 0] = xy[last, 0]
        new[i, 1] = xy[last, 1]
        if goal_flat[i] < 0:
            new[i, 0] = positions[i, 0]
            new[i, 1] = positions[i, 1]
        elif (moved[i] >= math.hypot(goal_rc[i, 0] - start_rc[i, 0], goal_rc[i, 1] - start_rc[i, 1]) - 1e-12
              and math.hypot(new[i, 0] - goals[i, 0], new[i, 1] - goals[i, 1]) <= close):
            new[i, 0] = goals[i, 0]     # no round-off from the cell-coordinate trip
            new[i, 1] = goals[i, 1]
        moved[i] *= res
    return xy, new


@nb.njit(cache=True, nogil=True)
def walk_team(labels, dist, lpw, row0, col0, robot_labels, state, pw, positions, goals, everyone, each, longest,
              ox, oy, res, h):
    """walk_plan, walk_all and walk_finish in one call: (code, walked world points,
    offsets, metres moved, new positions); ``code`` < 0 is walk_plan's error."""
    n = positions.shape[0]
    start_rc = np.empty((n, 2))
    goal_rc = np.empty((n, 2))
    goal_flat = np.empty(n, dtype=np.int64)
    offsets = np.zeros(n + 1, dtype=np.int64)
    moved = np.zeros(n)
    budgets = np.empty(n)
    room = walk_plan(labels, lpw, row0, col0, robot_labels, positions, goals, everyone, each, 2.0 * longest + 4.0,
                     ox, oy, res, h, start_rc, goal_rc, goal_flat, budgets)
    if room < 0:
        return room, np.empty((0, 2)), offsets, moved, np.empty((0, 2))
    walked_rc = np.empty((room, 2))
    used = walk_all(labels, dist, lpw, row0, col0, state, pw, start_rc, goal_rc, goal_flat, budgets, longest,
                    walked_rc, offsets, moved, res)
    xy, new = walk_finish(walked_rc, used, offsets, moved, positions, goals, start_rc, goal_rc, goal_flat,
                          ox, oy, res, h)
    return 0, xy, offsets, moved, new
