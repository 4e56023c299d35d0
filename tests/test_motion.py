"""Path lengths: traced grid paths, driven polylines and goal-assignment paths against the
oracle in naive.py (scipy's shortest grid paths, the exact taut string), on one free mask
at several resolutions. In cells, every answer must be the same at every resolution."""

import math

import numpy as np
import pytest

from gridcov import GridMap, assign_goals, geodesic_voronoi
from gridcov._kernels import common, motion
from gridcov.coverage import move
from gridcov.deployment import shortest_path

from naive import (grid_distance_field, grid_path_length, polyline_is_free, polyline_length, segment_is_free,
                   taut_string_length)

RESOLUTIONS = (1.0, 0.05, 0.1, 0.37)
ORIGIN_CELLS = (-3.0, 1.5)   # the origin, in cells, at every resolution


def rooms() -> np.ndarray:
    """24 x 32: two rooms joined by a door, a pillar, a pinch between two diagonal
    blocks, an L-shaped wall and a dead end."""
    free = np.ones((24, 32), dtype=bool)
    free[:, 15] = False
    free[9:12, 15] = True            # the door
    free[4:6, 6:8] = False           # a pillar
    free[15, 5] = False
    free[16, 6] = False              # a pinch: diagonal blocks, no way between them
    free[14:22, 22] = False
    free[21, 22:30] = False          # an L
    free[2:8, 26] = False
    free[2, 26:31] = False           # a dead end
    return free


def grid_at(resolution: float) -> GridMap:
    return GridMap(rooms(), resolution, (ORIGIN_CELLS[0] * resolution, ORIGIN_CELLS[1] * resolution))


def world(grid: GridMap, rc) -> np.ndarray:
    """World metres of continuous cell coordinates (row, col), cell centres at integers."""
    rc = np.atleast_2d(np.asarray(rc, dtype=np.float64))
    h = grid.shape[0]
    return np.column_stack([grid.origin[0] + (rc[:, 1] + 0.5) * grid.resolution,
                            grid.origin[1] + (h - 0.5 - rc[:, 0]) * grid.resolution])


POINTS = [(1.2, 1.3), (22.1, 2.4), (10.3, 20.2), (19.6, 28.7), (3.4, 29.6), (17.3, 4.6), (6.9, 7.3),
          (12.0, 14.0), (22.6, 30.4)]
PAIRS = [(0, 1), (0, 2), (1, 3), (2, 4), (5, 6), (6, 3), (4, 8), (7, 0), (8, 5), (3, 4)]


def test_oracle_taut_string_is_exact_on_analytic_cases():
    free = np.ones((10, 10), dtype=bool)
    assert taut_string_length(free, 0.5, (0.0, 0.0), (0.25, 0.25), (4.75, 3.25)) == pytest.approx(
        math.hypot(4.5, 3.0), rel=1e-12)
    free[2:10, 5] = False            # a wall from the bottom up to y = 4 m (row 2 is y 3.5..4)
    length = taut_string_length(free, 0.5, (0.0, 0.0), (1.0, 1.0), (4.0, 1.0))
    corner_a, corner_b = (2.5, 4.0), (3.0, 4.0)      # around the wall's top
    expected = math.hypot(1.5, 3.0) + 0.5 + math.hypot(1.0, 3.0)
    assert math.dist((1.0, 1.0), corner_a) + 0.5 + math.dist(corner_b, (4.0, 1.0)) == pytest.approx(expected)
    assert length == pytest.approx(expected, rel=1e-12)
    pinch = np.ones((2, 2), dtype=bool)
    pinch[0, 0] = pinch[1, 1] = False
    assert not segment_is_free(pinch, 1.0, (0.0, 0.0), (0.5, 0.5), (1.5, 1.5))    # through the pinch
    assert segment_is_free(pinch, 1.0, (0.0, 0.0), (1.2, 1.9), (1.9, 1.2))


def _trace(part, cell):
    pw = part.grid.shape[1] + 2
    out = np.empty(part.grid.free_count + 2, dtype=np.int64)
    k = motion.trace_to_site(part.flat_labels, part.flat_distance, pw, int(common.padded_index(*cell, part.grid.shape[1])),
                             out, part.grid.resolution)
    flat = out[:k]
    return np.column_stack([flat // pw - 1, flat % pw - 1])


def test_traced_paths_are_shortest_grid_paths_at_every_resolution():
    """The bug of issue 13: step lengths in cells added to distances in metres made the
    traced predecessor chain longer than the distance at any resolution but 1 m."""
    site_rc = (12.3, 3.6)
    chains = {}
    for res in RESOLUTIONS:
        grid = grid_at(res)
        part = geodesic_voronoi(grid, world(grid, site_rc), method="dijkstra")
        truth = grid_distance_field(grid.free, res, part.site_cells[0])
        for cell in map(tuple, np.argwhere(part.labels == 0)):
            chain = _trace(part, cell)
            assert tuple(chain[-1]) == tuple(part.site_cells[0])
            assert grid_path_length(chain, res) == pytest.approx(truth[cell], rel=1e-12, abs=1e-12), (res, cell)
            chains.setdefault(cell, []).append(chain)
    for cell, per_res in chains.items():
        for chain in per_res[1:]:
            np.testing.assert_array_equal(chain, per_res[0], err_msg=f"cell {cell}")


def test_traced_paths_break_ties_the_same_way_at_every_resolution():
    """Many grid paths tie on a cluttered map; rounding the metres differently must not
    pick another one (with exact-minimum ties, 88 of these 944 chains changed)."""
    rng = np.random.default_rng(0)
    free = rng.random((80, 90)) >= 0.08
    free[40, 40] = True
    chains = {}
    for res in (1.0, 0.05, 0.1, 0.37, 0.7, 1.3, 0.013, 3.7, 0.021):
        grid = GridMap(free, res, (0.0, 0.0)).largest_component()
        part = geodesic_voronoi(grid, grid.cell_to_world([[40, 40]]))
        for cell in map(tuple, np.argwhere(part.labels == 0)[::7]):
            chains.setdefault(cell, []).append(_trace(part, cell))
    assert len(chains) > 900
    for cell, per_res in chains.items():
        for chain in per_res[1:]:
            np.testing.assert_array_equal(chain, per_res[0], err_msg=f"cell {cell}")


def _bounds(grid, a, b):
    """(taut string, traced-path bound) in metres for a path from world a to world b: no
    free path is shorter than the first; a pulled grid path is no longer than the second
    (start to its cell's centre, the shortest grid path, the goal cell's centre to goal)."""
    res = grid.resolution
    ca, cb = grid.world_to_cell(np.array([a, b]))
    taut = taut_string_length(grid.free, res, grid.origin, a, b)
    grid_len = grid_distance_field(grid.free, res, ca)[tuple(cb)]
    upper = math.dist(a, grid.cell_to_world([ca])[0]) + grid_len + math.dist(grid.cell_to_world([cb])[0], b)
    return taut, upper


def test_shortest_path_lengths_against_the_oracle_and_the_same_in_cells():
    lengths = {}
    for res in RESOLUTIONS:
        grid = grid_at(res)
        for i, j in PAIRS:
            a, b = world(grid, POINTS[i])[0], world(grid, POINTS[j])[0]
            path = shortest_path(grid, a, b)
            assert polyline_is_free(grid, path)
            np.testing.assert_array_equal(path[0], a)
            np.testing.assert_array_equal(path[-1], b)
            length = polyline_length(path)
            taut, upper = _bounds(grid, a, b)
            assert taut * (1 - 1e-12) <= length <= upper * (1 + 1e-12), (res, i, j, taut, length, upper)
            lengths.setdefault((i, j), []).append(length / res)
    for pair, cells in lengths.items():
        np.testing.assert_allclose(cells, cells[0], rtol=1e-9, err_msg=str(pair))


def test_assign_goals_paths_against_the_oracle_at_every_resolution():
    robots_rc, goals_rc = POINTS[:4], POINTS[4:8]
    per_res = []
    for res in RESOLUTIONS:
        grid = grid_at(res)
        robots, goals = world(grid, robots_rc), world(grid, goals_rc)
        plan = assign_goals(grid, robots, goals, method="dijkstra")     # the grid-distance oracle
        cells = grid.world_to_cell(goals)
        for i, path in enumerate(plan.paths):
            goal = goals[plan.goal_of_robot[i]]
            assert polyline_is_free(grid, path)
            truth = grid_distance_field(grid.free, res, grid.world_to_cell(robots[i:i + 1])[0])
            assert plan.distance[i] == pytest.approx(truth[tuple(cells[plan.goal_of_robot[i]])], rel=1e-12)
            taut, upper = _bounds(grid, robots[i], goal)
            assert taut * (1 - 1e-12) <= polyline_length(path) <= upper * (1 + 1e-12)
        per_res.append((plan.goal_of_robot.copy(), np.array([polyline_length(p) for p in plan.paths]) / res))
    for goal_of, cells in per_res[1:]:
        np.testing.assert_array_equal(goal_of, per_res[0][0])
        np.testing.assert_allclose(cells, per_res[0][1], rtol=1e-9)


@pytest.mark.parametrize("budget_cells", [2.5, 7.0, 1000.0])
def test_driven_polylines_against_the_oracle_at_every_resolution(budget_cells):
    """One move of three robots toward far goals in their own cells: every polyline is
    free, as long as ``moved`` says, within the budget, no shorter than the taut string
    to where it ends, and the same in cells at every resolution."""
    sites_rc = [(2.2, 2.7), (20.4, 9.1), (6.6, 25.3)]
    ends = []
    for res in RESOLUTIONS:
        grid = grid_at(res)
        sites = world(grid, sites_rc)
        part = geodesic_voronoi(grid, sites)
        goals = []
        for i in range(3):
            cells = np.argwhere(part.labels == i)
            far = cells[np.argmax(part.distance[cells[:, 0], cells[:, 1]])]
            goals.append(world(grid, far + [0.2, -0.15])[0])
        goals = np.array(goals)
        new, moved, paths = move(part, sites, goals, budget_cells * res, common.padded_state(grid.free))
        for i, path in enumerate(paths):
            assert polyline_is_free(grid, path)
            np.testing.assert_array_equal(path[0], sites[i])
            np.testing.assert_array_equal(path[-1], new[i])
            assert polyline_length(path) == pytest.approx(moved[i], rel=1e-12)
            assert moved[i] <= budget_cells * res * (1 + 1e-12)
            taut, upper = _bounds(grid, sites[i], goals[i])
            assert moved[i] <= upper * (1 + 1e-12)
            assert taut_string_length(grid.free, res, grid.origin, sites[i], new[i]) <= moved[i] * (1 + 1e-12)
            if budget_cells == 1000.0:
                np.testing.assert_array_equal(new[i], goals[i])
                assert moved[i] >= taut * (1 - 1e-12)
        ends.append(((new - grid.origin) / res, moved / res))
    for cells, moved_cells in ends[1:]:
        np.testing.assert_allclose(cells, ends[0][0], rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(moved_cells, ends[0][1], rtol=1e-9)


@pytest.mark.parametrize("res", [1.0, 0.05])
def test_in_a_convex_room_a_robot_drives_the_taut_string(res):
    """Where the goal is in sight the walk is the straight segment to it, whatever the
    budget: the driven polyline is the taut string, not the grid path's octile shape."""
    free = np.ones((40, 60), dtype=bool)
    grid = GridMap(free, res, (0.0, 0.0))
    sites = world(grid, [(36.2, 3.4), (5.3, 55.6)])
    part = geodesic_voronoi(grid, sites)
    goals = world(grid, [(30.1, 25.7), (8.9, 40.2)])
    assert (part.labels[tuple(grid.world_to_cell(goals).T)] == [0, 1]).all()
    for budget_cells in (3.0, 11.5, 1e6):
        new, moved, paths = move(part, sites, goals, budget_cells * res, common.padded_state(free))
        for i in range(2):
            taut = taut_string_length(free, res, grid.origin, sites[i], goals[i])
            assert taut == pytest.approx(math.dist(sites[i], goals[i]), rel=1e-12)
            assert len(paths[i]) == 2
            assert moved[i] == pytest.approx(min(budget_cells * res, taut), rel=1e-12)
            direction = (goals[i] - sites[i]) / taut
            np.testing.assert_allclose(new[i], sites[i] + direction * moved[i], rtol=0, atol=1e-12 * res * 60)


@pytest.mark.parametrize("seed", range(4))
def test_nearest_cell_of_a_label_against_a_whole_box_search(seed):
    """The cell of a label nearest a point (rows searched nearest first, far rows and
    columns skipped) against numpy's argmin over every cell of the box: the same cell,
    ties to the first in raster order, for points inside, outside and far off the box,
    on windows of a larger map too (row0, col0)."""
    rng = np.random.default_rng(seed)
    for _ in range(500):
        h, w = rng.integers(1, 25, 2)
        labels = rng.integers(0, 3, (h + 2, w + 2)).astype(np.int32)
        labels[[0, -1]] = -1
        labels[:, [0, -1]] = -1
        r0, r1 = np.sort(rng.integers(0, h, 2))
        c0, c1 = np.sort(rng.integers(0, w, 2))
        row0, col0 = rng.integers(0, 6, 2)
        # half-cell and whole-cell offsets make exact ties; the last case is far away
        pr, pc = rng.choice([rng.integers(-3, h + 6) + rng.choice([0.0, 0.5]), rng.uniform(-4.0, h + 9.0), 1e15]) + row0, \
            rng.choice([rng.integers(-3, w + 6) + rng.choice([0.0, 0.5]), rng.uniform(-4.0, w + 9.0), -1e15]) + col0
        rows, cols = np.mgrid[r0:r1 + 1, c0:c1 + 1]
        box = labels[rows + 1, cols + 1] == 1
        d2 = ((rows + row0 - pr) ** 2 + (cols + col0 - pc) ** 2)[box]
        flat = ((rows + 1) * (w + 2) + cols + 1)[box]
        want = int(flat[np.argmin(d2)]) if box.any() else -1    # argmin: the first of equals
        assert motion.nearest_cell_of_label(labels.ravel(), w + 2, 1, r0, r1, c0, c1, pr, pc, row0, col0) == want
