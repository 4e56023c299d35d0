"""A robot's exact any-angle cell on a window of the map, and its certificate.

The window is flooded by the any-angle engine with the outside as obstacle, from the
sites' vertex coordinates minus the window's integer offset (exact), so every length is
computed from the same differences as on the whole map, to the bit. With d the window's
distances (cells), C the robot's window cell, R the largest d in C, B the free window
squares on *open* sides (sides that are not the map's edge) and h = 0.70712 (half a
cell's diagonal, rounded up), the window's cell is accepted when

  (a) every b in B that d reaches has d(b) + 2h < |centre(b) - p| (p: the robot);
  (b) R < L + e, with L = min over reached b in B of d(b) - h and e the least distance
      from the box of C's centres to an open side;
  (c) every known site left outside the window is more than R from the box of C's centres.

Why. Distances are Lipschitz inside a free square, so a point x of b has
d_j(x) <= d(b) + h for b's owner j, and every path from the robot to x is at least
|x - p| >= |centre(b) - p| - h: by (a) no point of B belongs to the robot. Its true cell
is star-shaped from it, so it never touches an open side: its shortest paths are window
paths and every cell of it is in C with its exact length. Conversely a path that touches
an open side at x is at least d(x) >= L long up to x and then e to C, so by (b) no seeded
site reaches a cell of C that way shorter than the window says, and by (c) no site left
out does either; with every Voronoi neighbour known (as for the Dijkstra cells) C is
exactly the centralized cell. The margins are about a cell, far above rounding; the
checks keep a relative slack of 1e-9 on top.
"""

from __future__ import annotations

import numpy as np

from .. import anyangle
from ..grid import GridMap
from .bounds import box_offsets
from .messages import Region

HALF_DIAGONAL = 0.70712
SLACK = 1e-9


def window_cells(grid, positions, seeds, r0: int, r1: int, c0: int, c1: int, want_waypoints: bool):
    """Flat padded (labels, distances in metres, waypoints or None) of the sites
    ``positions[seeds]`` on rows [r0, r1) x cols [c0, c1) of ``grid``; waypoints in the
    map's cell coordinates."""
    sy, sx = anyangle.site_vertices(grid, positions[seeds])
    window = GridMap(grid.free[r0:r1, c0:c1], grid.resolution)
    labels, dist, waypoints, _ = anyangle.run(window, positions[seeds], want_waypoints, split=False,
                                              site_vertex=(sy - r0, sx - c0))
    if waypoints is not None:
        waypoints[0] += r0
        waypoints[1] += c0
    return labels, dist, waypoints


def grow(grid, positions, inside, mine: int, bounds, want_waypoints: bool):
    """(labels, distances, waypoints, the certified Region, None or False) of robot
    ``mine`` on the window ``bounds`` = (r0, r1, c0, c1), seeded with ``positions[inside]``."""
    r0, r1, c0, c1 = bounds
    seeds = np.flatnonzero(inside)
    labels, dist, waypoints = window_cells(grid, positions, seeds, r0, r1, c0, c1, want_waypoints)
    vertex = np.column_stack(anyangle.site_vertices(grid, positions))
    me = int(np.flatnonzero(seeds == mine)[0])
    region = certified_region(grid, labels, dist, r0, c0, (r1 - r0, c1 - c0), me, vertex[mine], vertex[~inside])
    return labels, dist, waypoints, region


def _strictly_below(a, b) -> bool:
    return a < b - SLACK * (1.0 + abs(b))


def certified_region(grid, labels, dist, r0: int, c0: int, shape, me: int, me_vertex, outside_vertex):
    """The robot's cell (a Region, None when empty) if the certificate holds, else False.
    ``me_vertex``: the robot's (row, col) vertex coordinates in the map;
    ``outside_vertex``: (k, 2) those of the known sites left outside the window."""
    h_map, w_map = grid.shape
    h, w = shape
    lab = labels.reshape(h + 2, w + 2)[1:-1, 1:-1]
    dis = dist.reshape(h + 2, w + 2)[1:-1, 1:-1] / grid.resolution
    mine = lab == me
    rows = np.flatnonzero(mine.any(axis=1))
    if len(rows) == 0:
        return None
    cols = np.flatnonzero(mine.any(axis=0))
    a0, a1, b0, b1 = rows[0], rows[-1], cols[0], cols[-1]
    radius = float(dis[mine].max())
    free = grid.free[r0:r0 + h, c0:c0 + w]
    # open sides: (is open, window cells on it, distance from C's box of centres to it)
    sides = [(r0 > 0, (np.zeros(w, int), np.arange(w)), a0 + 0.5),
             (r0 + h < h_map, (np.full(w, h - 1), np.arange(w)), h - (a1 + 0.5)),
             (c0 > 0, (np.arange(h), np.zeros(h, int)), b0 + 0.5),
             (c0 + w < w_map, (np.arange(h), np.full(h, w - 1)), w - (b1 + 0.5))]
    lowest, gap = np.inf, np.inf
    my, mx = me_vertex[0] - r0, me_vertex[1] - c0
    for is_open, (rr, cc), to_side in sides:
        if not is_open:
            continue
        gap = min(gap, to_side)
        keep = free[rr, cc] & np.isfinite(dis[rr, cc])
        rr, cc = rr[keep], cc[keep]
        if not len(rr):
            continue
        d = dis[rr, cc]
        away = np.hypot(rr + 0.5 - my, cc + 0.5 - mx)
        if not (d + 2 * HALF_DIAGONAL < away - SLACK * (1.0 + away)).all():
            return False                                         # (a)
        lowest = min(lowest, float(d.min()) - HALF_DIAGONAL)
    if np.isfinite(lowest) and not _strictly_below(radius, lowest + gap):
        return False                                             # (b)
    if len(outside_vertex):
        oy = outside_vertex[:, 0] - r0
        ox = outside_vertex[:, 1] - c0
        dy, dx = box_offsets(oy, ox, a0 + 0.5, a1 + 0.5, b0 + 0.5, b1 + 0.5)
        if not _strictly_below(radius, float(np.hypot(dy, dx).min())):
            return False                                         # (c)
    return Region(r0 + int(a0), c0 + int(b0), np.ascontiguousarray(mine[a0:a1 + 1, b0:b1 + 1]))
