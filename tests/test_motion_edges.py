"""A robot that stops on a wall's edge stands in the free cell beside it, by the map's own
rule (GridMap.is_free, which gives an edge point to the cell above or to the right): exact
any-angle paths run along obstacle edges, and a budget may end there."""

import numpy as np
import pytest

from gridcov import GridMap, geodesic_voronoi
from gridcov._kernels import common
from gridcov.coverage import move
from gridcov.sites import into_free_cells

from naive import polyline_is_free, polyline_length
from test_motion import world

RES = 0.1


def bar_map(vertical: bool) -> GridMap:
    """12 x 14, a 2 x 6 bar of obstacle cells (rows 3-4, columns 3-8), or its mirror
    image across the diagonal (a vertical bar, columns 3-4)."""
    free = np.ones((12, 14), dtype=bool)
    free[3:5, 3:9] = False
    return GridMap(free.T.copy() if vertical else free, RES, (0.0, 0.0))


@pytest.mark.parametrize("vertical", [False, True])
@pytest.mark.parametrize("method", ["anyangle", "dijkstra", "fmm"])
def test_a_robot_walking_along_a_wall_edge_stops_in_the_free_cell(method, vertical):
    """From just below the bar's lower-left corner to just below its lower-right one, the
    exact path runs along the bar's lower edge (grid row 4.5, columns 2.5 to 8.5, y = 0.7);
    on the vertical bar, from just left of its upper-left corner to just left of its
    lower-left one, along its left edge (column 2.5, x = 0.3). world_to_cell gives a point
    on either edge to the bar (up to round-off). Every budget that ends on the edge leaves
    the robot in a free cell, at that point up to round-off, its path ending there and
    free; the grid walks (dijkstra, fmm) stay in free cells too."""
    grid = bar_map(vertical)
    if vertical:
        start, goal = world(grid, [(1.0, 2.8), (10.5, 2.8)])
    else:
        start, goal = world(grid, [(4.2, 1.0), (4.2, 10.5)])
    part = geodesic_voronoi(grid, [start], method=method)
    state = common.padded_state(grid.free)
    for budget_cells in np.arange(1.75, 7.5, 0.25):     # past the first corner, 1.53 cells on
        new, moved, paths = move(part, start[None], goal[None], budget_cells * RES, state)
        assert grid.is_free(new).all()
        path = paths[0]
        np.testing.assert_array_equal(path[-1], new[0])
        np.testing.assert_array_equal(path[0], start)
        assert polyline_is_free(grid, path)
        assert polyline_length(path) == pytest.approx(moved[0], rel=1e-9)
        assert moved[0] == pytest.approx(budget_cells * RES, rel=1e-12)
        if method == "anyangle":
            along = 2.5 + budget_cells - np.hypot(0.3, 1.5)
            on_edge = world(grid, [(along, 2.5)] if vertical else [(4.5, along)])[0]
            np.testing.assert_allclose(new[0], on_edge, rtol=0, atol=1e-12)


def test_points_on_a_free_cells_edge_or_corner_move_into_it_by_ulps():
    """Free cell (1, 1) with obstacles all around. Its upper edge, its right edge and its
    upper-right corner belong to the obstacles by world_to_cell; each such point, exactly
    on them or within round-off (1e-12 cells) past them, moves into cell (1, 1) by at most
    that round-off plus a few ulps. Points already free, and points deep in an obstacle,
    come back with the same bits."""
    free = np.zeros((3, 3), dtype=bool)
    free[1, 1] = True
    grid = GridMap(free, RES, (0.0, 0.0))
    top, right = 0.2, 0.2                         # y of the upper edge, x of the right edge
    tiny = 1e-12 * RES
    edge_points = np.array([[0.15, top], [right, 0.15], [right, top],
                            [0.15, top + tiny], [right + tiny, 0.13], [right + tiny, top + tiny]])
    assert not grid.is_free(edge_points).any()
    moved_points, moved = into_free_cells(grid, edge_points)
    assert moved.all()
    assert grid.is_free(moved_points).all()
    assert (grid.world_to_cell(moved_points) == [1, 1]).all()
    assert np.abs(moved_points - edge_points).max() <= tiny + 4 * np.spacing(top)
    others = np.array([[0.15, 0.15], [0.1, 0.15], [0.05, 0.05], [0.15, 0.25], [0.2 + 1e-6, 0.15]])
    kept, moved = into_free_cells(grid, others)
    assert not moved.any()
    assert kept.tobytes() == others.tobytes()
