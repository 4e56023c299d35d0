"""Layout shared by the kernels: padded flat grids, cell states, neighbour offsets.

Kernels work on flat arrays of a grid padded with one ring of obstacle cells, so a
neighbour index never leaves the array and no kernel checks bounds. Flat padded index of
cell (r, c) of an H x W grid: ``(r + 1) * (W + 2) + (c + 1)``.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

# Cell states in the padded ``state`` array.
OBSTACLE = np.uint8(0)
OPEN = np.uint8(1)      # free, not yet settled
SETTLED = np.uint8(2)   # free, distance final

SQRT2 = math.sqrt(2.0)

# Direction codes 0..7: N, E, S, W, then NE, SE, SW, NW. (dr, dc) per code.
DIRECTIONS = np.array([[-1, 0], [0, 1], [1, 0], [0, -1],
                       [-1, 1], [1, 1], [1, -1], [-1, -1]], dtype=np.int64)
# The two orthogonal codes beside each diagonal code (for the no-corner-cutting rule).
DIAGONAL_SIDES = np.array([[0, 1], [2, 1], [2, 3], [0, 3]], dtype=np.int64)


@nb.njit(cache=True, nogil=True)
def neighbour(v, d, pw):
    """Flat index of the neighbour of ``v`` in direction code ``d`` (N, E, S, W, NE,
    SE, SW, NW) in a padded grid of width ``pw``."""
    if d == 0:
        return v - pw
    if d == 1:
        return v + 1
    if d == 2:
        return v + pw
    if d == 3:
        return v - 1
    if d == 4:
        return v - pw + 1
    if d == 5:
        return v + pw + 1
    if d == 6:
        return v + pw - 1
    return v - pw - 1


@nb.njit(cache=True, nogil=True)
def diagonal_sides(v, d, pw):
    """The two cells beside the diagonal step from ``v`` in direction ``d`` (4..7): the
    step is legal only where both are free."""
    side_a = v - pw if (d == 4 or d == 7) else v + pw
    side_b = v + 1 if (d == 4 or d == 5) else v - 1
    return side_a, side_b


def offsets(padded_width: int) -> np.ndarray:
    """Flat offsets of the eight direction codes in a padded grid."""
    return DIRECTIONS[:, 0] * padded_width + DIRECTIONS[:, 1]


def padded_state(free: np.ndarray) -> np.ndarray:
    """Flat uint8 state array (OPEN on free cells, OBSTACLE elsewhere) with a border ring."""
    h, w = free.shape
    state = np.zeros((h + 2, w + 2), dtype=np.uint8)
    state[1:-1, 1:-1] = free
    return state.ravel()


def padded_index(rows, cols, width: int):
    """Flat padded index of cells (rows, cols) of a grid of the given width."""
    return (np.asarray(rows, dtype=np.int64) + 1) * (width + 2) + (np.asarray(cols, dtype=np.int64) + 1)


def crop(flat: np.ndarray, shape) -> np.ndarray:
    """The (H, W) view of a flat padded array (no copy)."""
    h, w = shape
    return flat.reshape(h + 2, w + 2)[1:-1, 1:-1]


@nb.njit(cache=True, nogil=True)
def segment_is_free(state, padded_width, r0, c0, r1, c1):
    """True when the straight segment between two points, in cell coordinates of the
    unpadded grid (cell (r, c) spans [r - 0.5, r + 0.5] x [c - 0.5, c + 0.5]), touches
    only free cells. A segment through a cell corner checks every cell at that corner,
    so a line never slips between two diagonal obstacles."""
    # Amanatides-Woo traversal in a frame whose cell boundaries are the integers.
    x0 = c0 + 0.5
    y0 = r0 + 0.5
    x1 = c1 + 0.5
    y1 = r1 + 0.5
    ix = int(math.floor(x0))
    iy = int(math.floor(y0))
    ix_end = int(math.floor(x1))
    iy_end = int(math.floor(y1))
    dx = x1 - x0
    dy = y1 - y0
    step_x = 1 if dx > 0 else -1
    step_y = 1 if dy > 0 else -1
    inf = np.inf
    t_delta_x = abs(1.0 / dx) if dx != 0.0 else inf
    t_delta_y = abs(1.0 / dy) if dy != 0.0 else inf
    if dx > 0:
        t_max_x = (ix + 1 - x0) * t_delta_x
    elif dx < 0:
        t_max_x = (x0 - ix) * t_delta_x
    else:
        t_max_x = inf
    if dy > 0:
        t_max_y = (iy + 1 - y0) * t_delta_y
    elif dy < 0:
        t_max_y = (y0 - iy) * t_delta_y
    else:
        t_max_y = inf
    n_steps = abs(ix_end - ix) + abs(iy_end - iy)
    # crossings this close are treated as through the corner (both side cells checked),
    # so round-off never lets a line slip between two diagonal obstacles
    eps = 1e-9
    for _ in range(n_steps + 1):
        if state[(iy + 1) * padded_width + ix + 1] == 0:
            return False
        if ix == ix_end and iy == iy_end:
            return True
        if t_max_x < t_max_y - eps:
            ix += step_x
            t_max_x += t_delta_x
        elif t_max_y < t_max_x - eps:
            iy += step_y
            t_max_y += t_delta_y
        else:
            # through a corner: both side cells must be free too
            if state[(iy + 1) * padded_width + ix + step_x + 1] == 0:
                return False
            if state[(iy + step_y + 1) * padded_width + ix + 1] == 0:
                return False
            ix += step_x
            iy += step_y
            t_max_x += t_delta_x
            t_max_y += t_delta_y
    return True
