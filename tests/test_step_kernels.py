"""The per-step work outside the partition, done in kernels (world <-> cell coordinates,
the sites' check, centroids, goals kept in their cells, walking), against the array
formulas and brute-force searches it replaced: the same bits, the same errors."""

import math

import numpy as np
import pytest

from gridcov import GridMap, geodesic_voronoi
from gridcov._kernels import common, motion, reduce, weighted
from gridcov.errors import InputError
from gridcov.moments import centroids_from_moments
from gridcov.motion import FreePaths, centroid_goals, project_goals, project_to_cells, walk
from gridcov.sites import prepare_sites

FAR = float(2 ** 62)


def array_world_to_cell(grid: GridMap, pts) -> np.ndarray:
    """GridMap.world_to_cell as numpy arrays: floor of metres over the resolution, rows
    from the top, clipped far off the map."""
    pts = np.asarray(pts, dtype=np.float64)
    with np.errstate(over="ignore"):
        col = np.floor((pts[:, 0] - grid.origin[0]) / grid.resolution)
        row = grid.shape[0] - 1 - np.floor((pts[:, 1] - grid.origin[1]) / grid.resolution)
    return np.clip(np.stack([row, col], axis=1), -FAR, FAR).astype(np.int64)


def random_map(rng, h=None, w=None, resolution=None) -> GridMap:
    h = int(rng.integers(6, 40)) if h is None else h
    w = int(rng.integers(6, 40)) if w is None else w
    free = rng.random((h, w)) < 0.8
    res = float(rng.choice([1.0, 0.1, 0.05, 0.37, 3e-3])) if resolution is None else resolution
    origin = rng.uniform(-50, 50, 2) * res * rng.choice([0.0, 1.0])
    grid = GridMap(free, res, tuple(origin))
    return grid.largest_component() if grid.free_count else grid


def test_world_to_cell_matches_the_array_formula_on_edges_and_far_away():
    rng = np.random.default_rng(1)
    for _ in range(40):
        grid = random_map(rng)
        h, w = grid.shape
        xmin, xmax, ymin, ymax = grid.extent
        pts = np.column_stack([rng.uniform(xmin - 3, xmax + 3, 200), rng.uniform(ymin - 3, ymax + 3, 200)])
        # points on cell edges and corners (multiples of the resolution), and far away
        edges = np.column_stack([xmin + rng.integers(-2, w + 3, 50) * grid.resolution,
                                 ymin + rng.integers(-2, h + 3, 50) * grid.resolution])
        far = np.array([[1e300, -1e300], [-1e308, 1e308], [xmin, 1e200], [-0.0, 0.0]])
        pts = np.concatenate([pts, edges, far])
        np.testing.assert_array_equal(grid.world_to_cell(pts), array_world_to_cell(grid, pts))
        assert grid.world_to_cell(np.empty((0, 2))).shape == (0, 2)
    with pytest.raises(InputError, match=r"^xy: expected finite coordinates, got array of shape \(2, 2\)"):
        grid.world_to_cell([[0.0, 0.0], [np.inf, 1.0]])


def test_prepare_sites_in_one_pass_gives_what_the_checks_give():
    """Sites all on free cells take one kernel pass: the same points (a new array), the
    cells GridMap.world_to_cell gives, nothing snapped; anything else takes the checks."""
    rng = np.random.default_rng(2)
    for _ in range(30):
        grid = random_map(rng)
        cells = np.argwhere(grid.free)[rng.integers(0, grid.free_count, 12)]
        sites = grid.cell_to_world(cells) + rng.uniform(-0.49, 0.49, (12, 2)) * grid.resolution
        given = sites.copy()
        pts, got, snapped = prepare_sites(grid, sites)
        np.testing.assert_array_equal(pts, sites)
        assert pts is not sites and np.array_equal(sites, given)
        np.testing.assert_array_equal(got, array_world_to_cell(grid, sites))
        assert snapped.dtype == bool and not snapped.any() and snapped.shape == (12,)
        np.testing.assert_array_equal(got, cells)
    blocked = np.argwhere(~grid.free)
    if len(blocked):
        bad = np.concatenate([sites, grid.cell_to_world(blocked[:1])])
        with pytest.raises(InputError, match=r"^sites\[12\] at .* lies on an obstacle"):
            prepare_sites(grid, bad)
    with pytest.raises(InputError, match=r"^sites\[1\]: expected finite \(x, y\) metres, got \(nan, 0.0\)"):
        prepare_sites(grid, [sites[0], [np.nan, 0.0]])


def test_centroids_match_the_array_formula():
    rng = np.random.default_rng(3)
    for _ in range(20):
        grid = random_map(rng)
        sums = rng.uniform(-5, 40, (9, reduce.N_MOMENTS))
        sums[::3, reduce.MASS] = 0.0           # massless cells: NaN
        sums[1, reduce.MASS] = -1.0
        mass = sums[:, reduce.MASS]
        has = mass > 0
        rc = np.column_stack([sums[has, reduce.MASS_ROW] / mass[has], sums[has, reduce.MASS_COL] / mass[has]])
        want = np.full((9, 2), np.nan)
        want[has] = np.column_stack([grid.origin[0] + (rc[:, 1] + 0.5) * grid.resolution,
                                     grid.origin[1] + (grid.shape[0] - 0.5 - rc[:, 0]) * grid.resolution])
        np.testing.assert_array_equal(centroids_from_moments(grid, sums), want)
        np.testing.assert_array_equal(centroids_from_moments(grid, sums[2:3]), want[2:3])


def team_on(rng, grid, n, density=None):
    cells = np.argwhere(grid.free)[rng.choice(grid.free_count, min(n, grid.free_count), replace=False)]
    sites = grid.cell_to_world(cells) + rng.uniform(-0.4, 0.4, (len(cells), 2)) * grid.resolution
    return geodesic_voronoi(grid, sites, method="dijkstra", density=density), sites


def brute_projection(part, raw, positions) -> np.ndarray:
    """Each goal where it is when it lies in its robot's cell, else the centre of the
    nearest cell of that cell (every cell compared, ties to the first in raster order);
    the position for a massless cell or a goal that is not finite."""
    grid = part.grid
    out = np.array(raw, dtype=np.float64)
    for i in range(len(out)):
        if not (part.mass[i] > 0 and np.isfinite(out[i]).all()):
            out[i] = positions[i]
            continue
        r, c = array_world_to_cell(grid, out[i:i + 1])[0]
        if grid.contains([[r, c]])[0] and part.labels[r, c] == i:
            continue
        pr, pc = grid.world_to_grid(out[i])[0]
        mine = np.argwhere(part.labels == i)       # raster order
        d2 = (mine[:, 0] - pr) ** 2 + (mine[:, 1] - pc) ** 2
        out[i] = grid.cell_to_world(mine[np.argmin(d2):][:1])[0]
    return out


def test_goals_kept_in_their_cells_against_a_brute_force_search():
    rng = np.random.default_rng(4)
    for _ in range(25):
        grid = random_map(rng)
        part, sites = team_on(rng, grid, int(rng.integers(1, 9)))
        n = part.n_sites
        xmin, xmax, ymin, ymax = grid.extent
        raw = np.column_stack([rng.uniform(xmin - 1, xmax + 1, n), rng.uniform(ymin - 1, ymax + 1, n)])
        inside = rng.random(n) < 0.3
        raw[inside] = part.centroids[inside]       # often in their own cell
        raw[rng.random(n) < 0.1] = np.nan
        want = brute_projection(part, raw, sites)
        np.testing.assert_array_equal(project_to_cells(part, raw, sites), want)
        # on a window around one robot's cell, as a distributed robot computes it
        i = int(rng.integers(n))
        if part.mass[i] > 0:
            h, w = grid.shape
            top, bottom, left, right = part.bounding_boxes[i]
            r0, r1, c0, c1 = max(0, top - 1), min(h, bottom + 2), max(0, left - 2), min(w, right + 3)
            win = np.pad(part.labels[r0:r1, c0:c1], 1, constant_values=-1).ravel()
            got = project_goals(grid, win, c1 - c0 + 2, r0, c0, np.array([i]), part.mass[i:i + 1],
                                part.bounding_boxes[i:i + 1], raw[i:i + 1], sites[i:i + 1])
            np.testing.assert_array_equal(got, want[i:i + 1])
    with pytest.raises(InputError, match=r"^xy: expected finite coordinates"):
        project_to_cells(part, np.full((n, 2), np.nan), np.full((n, 2), np.inf))


def test_centroid_goals_are_the_centroids_kept_in_their_cells():
    """The controller's goals in one pass (centroid, mass and projection per robot)
    against the brute-force projection of Partition.centroids, with massless cells."""
    rng = np.random.default_rng(9)
    for _ in range(25):
        grid = random_map(rng)
        density = rng.random(grid.shape) * (rng.random(grid.shape) < 0.6)
        part, sites = team_on(rng, grid, int(rng.integers(2, 12)), density=density)
        want = brute_projection(part, part.centroids, sites)
        np.testing.assert_array_equal(centroid_goals(part, sites), want)
    density = np.zeros(grid.shape)
    density[tuple(part.site_cells[0])] = 1.0            # the other robots' cells have no mass
    part = geodesic_voronoi(grid, sites, method="dijkstra", density=density)
    assert part.mass[0] > 0 and not part.mass[1:].any()
    np.testing.assert_array_equal(centroid_goals(part, sites)[1:], sites[1:])
    sites[-1] = np.inf
    with pytest.raises(InputError, match=r"^xy: expected finite coordinates"):
        centroid_goals(part, sites)


def array_walk(grid, labels_flat, dist_flat, lpw, row0, col0, robot_labels, longest, positions, goals, budget_m,
               state, free_paths=None):
    """gridcov.motion.walk as it was written with numpy arrays around the walking kernel."""
    pw = grid.shape[1] + 2
    res = grid.resolution
    n = len(positions)
    stays = np.all(goals == positions, axis=1)
    local = array_world_to_cell(grid, goals) - [row0, col0]
    goal_flat = np.where(stays, -1, (local[:, 0] + 1) * lpw + local[:, 1] + 1)
    budgets = np.minimum(np.broadcast_to(np.asarray(budget_m, np.float64) / res, (n,)), 2.0 * longest + 4.0)
    walked = np.empty((int(np.ceil(budgets).sum()) + 4 * n, 2))
    offsets = np.empty(n + 1, dtype=np.int64)
    moved = np.empty(n)
    start_rc, goal_rc = grid.world_to_grid(positions), grid.world_to_grid(goals)
    if free_paths is None:
        used = motion.walk_all(labels_flat, dist_flat, lpw, row0, col0, state, pw, start_rc, goal_rc,
                               goal_flat, budgets, longest, walked, offsets, moved, res)
    else:
        start_cells = array_world_to_cell(grid, positions)
        start_flat = (start_cells[:, 0] + 1) * pw + start_cells[:, 1] + 1
        f = free_paths
        used = weighted.walk_free_all(f.dist, f.seen, f.parent, f.touched, pw, f.shift, state, start_flat,
                                      goal_flat, start_rc, goal_rc, budgets, f.path, walked, offsets, moved)
    xy = grid.grid_to_world(walked[:used])
    paths = tuple(xy[offsets[i]:offsets[i + 1]] for i in range(n))
    new = xy[offsets[1:] - 1]
    reached = ~stays & (moved >= np.hypot(*(goal_rc - start_rc).T) - 1e-12) & \
        (np.hypot(*(new - goals).T) <= 1e-9 * max(1.0, res))
    new[reached] = goals[reached]
    new[stays] = positions[stays]
    return new, moved * res, paths


@pytest.mark.parametrize("free_paths", [False, True])
def test_walking_matches_the_array_formulation(free_paths):
    rng = np.random.default_rng(5 + free_paths)
    for _ in range(30):
        grid = random_map(rng)
        part, sites = team_on(rng, grid, int(rng.integers(1, 9)))
        n = part.n_sites
        raw = np.column_stack([rng.uniform(grid.extent[0], grid.extent[1], n),
                               rng.uniform(grid.extent[2], grid.extent[3], n)])
        goals = project_to_cells(part, raw, sites)
        stay = rng.random(n) < 0.3
        goals[stay] = sites[stay]
        budget = rng.choice([0.3, 1.7, 40.0, np.inf]) * grid.resolution * rng.uniform(0.5, 2.0, rng.choice([1, n]))
        budget = float(budget[0]) if budget.size == 1 and rng.random() < 0.5 else budget
        longest = int(part.moments[:, reduce.COUNT].max()) + 2
        state = common.padded_state(grid.free)
        free = FreePaths(grid) if free_paths else None
        if free_paths:
            longest = grid.free_count + 2
        args = (grid, part.flat_labels, part.flat_distance, part.padded_width, 0, 0, np.arange(n), longest,
                sites, goals, budget, state, free)
        new, moved, paths = walk(*args)
        want_new, want_moved, want_paths = array_walk(*args)
        np.testing.assert_array_equal(new, want_new)
        np.testing.assert_array_equal(moved, want_moved)
        assert len(paths) == n
        for got, want in zip(paths, want_paths):
            np.testing.assert_array_equal(got, want)
            assert not got.flags.writeable


def test_walking_refuses_what_it_refused():
    rng = np.random.default_rng(7)
    grid = random_map(rng, 12, 14, 0.1)
    part, sites = team_on(rng, grid, 3)
    state = common.padded_state(grid.free)
    goals = project_to_cells(part, part.centroids, sites)
    longest = int(part.moments[:, reduce.COUNT].max()) + 2
    args = (grid, part.flat_labels, part.flat_distance, part.padded_width, 0, 0, np.arange(3), longest)
    other = np.argwhere(part.labels == 1)[0]
    with pytest.raises(AssertionError, match="goals must lie in their robot's cell"):
        walk(*args, sites, np.vstack([grid.cell_to_world([other]), goals[1:]]), 1.0, state)
    with pytest.raises(InputError, match=r"^xy: expected finite coordinates"):
        walk(*args, sites, np.vstack([goals[:2], [[np.nan, 0.0]]]), 1.0, state)
    with pytest.raises(ValueError, match=r"^budget_m: expected metres per robot \(inf for no limit\), got nan with NaN$"):
        walk(*args, sites, goals, np.nan, state)
    with pytest.raises(ValueError):
        walk(*args, sites, goals, [1.0, 2.0], state)        # one budget per robot, or one for all


def test_jumping_paths_are_the_position_then_the_goal():
    rng = np.random.default_rng(8)
    grid = random_map(rng, 12, 14, 0.1)
    part, sites = team_on(rng, grid, 4)
    goals = project_to_cells(part, part.centroids, sites)
    goals[2] = sites[2]
    new, moved, paths = walk(grid, part.flat_labels, part.flat_distance, part.padded_width, 0, 0, np.arange(4),
                             0, sites, goals, None, common.padded_state(grid.free))
    np.testing.assert_array_equal(new, goals)
    np.testing.assert_array_equal(moved, [math.hypot(*(g - p)) for g, p in zip(goals, sites)])
    for i, path in enumerate(paths):
        want = sites[i:i + 1] if i == 2 else np.stack([sites[i], goals[i]])
        np.testing.assert_array_equal(path, want)
        assert not path.flags.writeable


def test_bounding_boxes_of_cells_and_of_empty_cells():
    """min row, max row, min col, max col of every cell, -1 for a cell that is empty (a
    second robot in a cell another one holds)."""
    rng = np.random.default_rng(10)
    grid = random_map(rng, 16, 18, 0.1)
    part, sites = team_on(rng, grid, 5)
    for shared in (False, True):
        if shared:
            part = geodesic_voronoi(grid, np.vstack([sites, sites[2:3]]), method="dijkstra")
        for i in range(part.n_sites):
            cells = np.argwhere(part.labels == i)
            want = [-1] * 4 if not len(cells) else [cells[:, 0].min(), cells[:, 0].max(), cells[:, 1].min(),
                                                    cells[:, 1].max()]
            assert part.bounding_boxes[i].tolist() == want
    assert part.bounding_boxes[-1].tolist() == [-1] * 4
