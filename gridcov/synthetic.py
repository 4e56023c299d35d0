"""Synthetic worlds drawn by code: the paper's square, the narrow-passage U, offices, mazes.

Each returns a :class:`~gridcov.grid.GridMap` with its origin at (0, 0). A cell is free
when its centre lies in free space. ``tools/make_maps.py`` writes the bundled copies in
``maps/`` with these functions; benchmarks call them at larger sizes.
"""

from __future__ import annotations

import math

import numpy as np

from . import config
from ._validate import as_points, positive_int, positive_number, seed_rng
from .errors import CellLimitError, InputError, describe
from .grid import GridMap, check_cell_limit

# The corners of the paper script's demo world: a 10 m x 5 m U whose arms join
# through a 1.25 m passage along the bottom (lloydsAlgorithm.m, "a world with a
# narrow passage").
U_PASSAGE_CORNERS = np.array([
    [0.0, 0.0], [0.0, 5.0], [10.0 / 3.0, 5.0], [10.0 / 3.0, 1.25],
    [20.0 / 3.0, 1.25], [20.0 / 3.0, 5.0], [10.0, 5.0], [10.0, 0.0],
])


def _cells(length_m: float, resolution: float, name: str) -> int:
    """Cells along a side, refused (before anything is allocated) when absurdly many."""
    cells = length_m / resolution
    if not math.isfinite(cells) or cells > config.MAX_CELLS:
        raise CellLimitError(f"{name}: {length_m:g} m at {resolution:g} m per cell is more cells along "
                             f"one side than the cell limit of {config.MAX_CELLS} allows")
    return int(round(cells))


def _shape(width_m: float, height_m: float, resolution: float, name: str) -> tuple[int, int]:
    shape = (_cells(height_m, resolution, name), _cells(width_m, resolution, name))
    check_cell_limit(shape, name)
    return shape


def _axes(width_m: float, height_m: float, resolution: float, name: str = "map"):
    """Cell-centre x of each column (ascending) and y of each row (descending, row 0 on top)."""
    rows, cols = _shape(width_m, height_m, resolution, name)
    x = (np.arange(cols) + 0.5) * resolution
    y = (rows - np.arange(rows) - 0.5) * resolution
    return x, y


def _centres(width_m: float, height_m: float, resolution: float, name: str = "map"):
    return np.meshgrid(*_axes(width_m, height_m, resolution, name))


def polygon_world(corners, width_m: float, height_m: float, resolution: float = 0.05,
                  name: str | None = None) -> GridMap:
    """Free space = the inside of a simple polygon (world metres), on a grid from (0, 0)."""
    from skimage.measure import points_in_poly

    res = positive_number(resolution, "resolution")
    polygon = as_points(corners, "corners")
    if len(polygon) < 3 or not np.isfinite(polygon).all():
        raise InputError(f"corners: expected at least 3 finite (x, y) corners, got {describe(corners)}")
    xx, yy = _centres(positive_number(width_m, "width_m"), positive_number(height_m, "height_m"), res,
                      name or "polygon_world")
    inside = points_in_poly(np.column_stack([xx.ravel(), yy.ravel()]), polygon)
    return GridMap(inside.reshape(xx.shape), res, (0.0, 0.0), name=name)


def empty_square(side_m: float = 10.0, resolution: float = 0.05) -> GridMap:
    """The paper's experiment: an empty square, ``side_m`` on each side."""
    side = positive_number(side_m, "side_m")
    res = positive_number(resolution, "resolution")
    shape = _shape(side, side, res, "empty_square")
    return GridMap(np.ones(shape, bool), res, (0.0, 0.0), name="empty_square")


def u_passage(resolution: float = 0.05) -> GridMap:
    """The paper script's 10 m x 5 m U world with a 1.25 m passage joining its arms."""
    return polygon_world(U_PASSAGE_CORNERS, 10.0, 5.0, resolution, name="u_passage")


def corridor(length_m: float, width_m: float, resolution: float = 0.05) -> GridMap:
    """A straight corridor, ``length_m`` along x and ``width_m`` along y, all free."""
    res = positive_number(resolution, "resolution")
    shape = _shape(positive_number(length_m, "length_m"), positive_number(width_m, "width_m"), res,
                   "corridor")
    return GridMap(np.ones(shape, bool), res, (0.0, 0.0), name="corridor")


def office(width_m: float = 20.0, height_m: float = 12.0, resolution: float = 0.05, *,
           room_m: float = 4.0, corridor_m: float = 2.0, door_m: float = 1.0,
           wall_m: float = 0.15) -> GridMap:
    """Rooms along corridors, each room with one door, like a floor of an office.

    The floor is cut into horizontal bands, each a row of rooms, a corridor and another
    row of rooms; a vertical corridor on the left joins the bands' corridors. What is
    left at the top becomes one open hall reached through doors from the corridor below.
    """
    res = positive_number(resolution, "resolution")
    width = positive_number(width_m, "width_m")
    height = positive_number(height_m, "height_m")
    col_x, row_y = _axes(width, height, res, "office")
    y_up = row_y[::-1]
    walls = np.zeros((len(row_y), len(col_x)), bool)

    def cells_in(x0, x1, y0, y1):
        """The block of cells whose centre has x0 <= x < x1 and y0 <= y < y1, by bisection
        (a whole-map mask per wall would make large offices quadratic)."""
        c0, c1 = np.searchsorted(col_x, [x0, x1], side="left")
        lo, hi = np.searchsorted(y_up, [y0, y1], side="left")
        return slice(len(y_up) - hi, len(y_up) - lo), slice(c0, c1)

    def wall_rect(x0, x1, y0, y1):
        walls[cells_in(x0, x1, y0, y1)] = True

    def opening(x0, x1, y0, y1):
        walls[cells_in(x0, x1, y0, y1)] = False

    t = wall_m
    wall_rect(0, width, 0, t)
    wall_rect(0, width, height - t, height)
    wall_rect(0, t, 0, height)
    wall_rect(width - t, width, 0, height)
    spine_x1 = t + corridor_m          # the vertical corridor on the left
    wall_rect(spine_x1, spine_x1 + t, t, height - t)
    band = 2 * room_m + corridor_m + 3 * t
    y = t
    while y + band <= height - t + 1e-9:
        low_top = y + room_m           # top of the lower row of rooms
        corr_top = low_top + t + corridor_m
        high_top = corr_top + t + room_m
        wall_rect(spine_x1, width, low_top, low_top + t)
        wall_rect(spine_x1, width, corr_top, corr_top + t)
        wall_rect(spine_x1, width, high_top, high_top + t)
        opening(spine_x1, spine_x1 + t, low_top + t, corr_top)   # corridor meets the spine
        x0 = spine_x1 + t
        span = width - t - x0
        n_rooms = max(1, int((span + t) // (room_m + t)))
        room_w = (span - (n_rooms - 1) * t) / n_rooms  # rooms stretch to fill the row
        for i in range(n_rooms):
            x = x0 + i * (room_w + t)
            if i < n_rooms - 1:
                wall_rect(x + room_w, x + room_w + t, y, low_top)
                wall_rect(x + room_w, x + room_w + t, corr_top + t, high_top)
            door_x = x + 0.5 * (room_w - door_m)
            opening(door_x, door_x + door_m, low_top, low_top + t)
            opening(door_x, door_x + door_m, corr_top, corr_top + t)
        y = high_top + t
    if y < height - t - 1e-9:
        # A hall above the last band: doors from the spine and through the top wall.
        opening(t, spine_x1, y - t, y)
        opening(spine_x1, spine_x1 + t, y, height - t)
    return GridMap(~walls, res, (0.0, 0.0), name="office")


def maze(cells_x: int = 8, cells_y: int = 8, *, passage_m: float = 1.0, wall_m: float = 0.2,
         resolution: float = 0.05, seed: int = 0) -> GridMap:
    """A perfect maze (one path between any two places) by seeded depth-first search."""
    nx = positive_int(cells_x, "cells_x")
    ny = positive_int(cells_y, "cells_y")
    res = positive_number(resolution, "resolution")
    p = max(1, _cells(positive_number(passage_m, "passage_m"), res, "maze"))
    w = max(1, _cells(positive_number(wall_m, "wall_m"), res, "maze"))
    rng = seed_rng(seed)
    pitch = p + w
    check_cell_limit((ny * pitch + w, nx * pitch + w), "maze")
    free = np.zeros((ny * pitch + w, nx * pitch + w), bool)

    def carve(cx, cy):
        r0 = w + cy * pitch
        c0 = w + cx * pitch
        free[r0:r0 + p, c0:c0 + p] = True

    visited = np.zeros((ny, nx), bool)
    stack = [(0, 0)]
    visited[0, 0] = True
    carve(0, 0)
    while stack:
        cx, cy = stack[-1]
        options = [(dx, dy) for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1))
                   if 0 <= cx + dx < nx and 0 <= cy + dy < ny and not visited[cy + dy, cx + dx]]
        if not options:
            stack.pop()
            continue
        dx, dy = options[int(rng.integers(len(options)))]
        nxt = (cx + dx, cy + dy)
        visited[nxt[1], nxt[0]] = True
        carve(*nxt)
        # knock out the wall between the two cells
        r0 = w + min(cy, nxt[1]) * pitch
        c0 = w + min(cx, nxt[0]) * pitch
        if dx:
            free[r0:r0 + p, c0 + p:c0 + p + w] = True
        else:
            free[r0 + p:r0 + p + w, c0:c0 + p] = True
        stack.append(nxt)
    return GridMap(free, res, (0.0, 0.0), name="maze")


def random_obstacles(rows: int, cols: int, *, fill: float = 0.2, mean_size_cells: float = 12.0,
                     resolution: float = 0.05, seed: int = 0) -> GridMap:
    """Random axis-aligned boxes covering about ``fill`` of the map."""
    h = positive_int(rows, "rows")
    w = positive_int(cols, "cols")
    rng = seed_rng(seed)
    blocked = np.zeros((h, w), bool)
    target = fill * h * w
    while np.count_nonzero(blocked) < target:
        for _ in range(64):  # recount after each batch, not after each box
            bh, bw = np.maximum(1, rng.exponential(mean_size_cells, 2)).astype(int)
            r, c = rng.integers(0, h), rng.integers(0, w)
            blocked[r:r + bh, c:c + bw] = True
    return GridMap(~blocked, positive_number(resolution, "resolution"), (0.0, 0.0), name="random_obstacles")


__all__ = ["U_PASSAGE_CORNERS", "polygon_world", "empty_square", "u_passage", "corridor",
           "office", "maze", "random_obstacles"]
