"""The coverage controller against exact geometry, analytic optima and its own contracts."""

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

import gridcov
from gridcov import Coverage, GridMap, InputError, SiteError, lloyd, synthetic

from scipy.sparse.csgraph import dijkstra

from conftest import MAPS
from naive import motion_graph, polygon_area_centroid, polygon_second_moment, polyline_is_free, voronoi_cells_in_box


@pytest.fixture(scope="module")
def paper_run():
    """The paper's experiment: 20 robots in the empty 10 m square, 1 m/s, dt 1 s, from a
    small grid in the lower-left corner. Fast marching, whose distances are Euclidean to
    within 2.5 %, so that the result can be held against the exact polygon Voronoi."""
    grid = synthetic.empty_square(10.0, 0.05)
    start = gridcov.start_positions(grid, 20, "corner")
    return grid, lloyd(grid, start, max_speed=1.0, dt=1.0, method="fmm", iterations=400)


def test_paper_start_is_the_scripts_small_grid(paper_run):
    grid, run = paper_run
    i = np.arange(1, 21)
    expected = np.column_stack([0.01 * np.mod(i, 5) * 10, 0.01 * np.floor(i / math.sqrt(20)) * 10]) + 0.025
    np.testing.assert_allclose(run.positions[0], expected)


def test_paper_experiment_against_exact_geometry(paper_run):
    grid, run = paper_run
    assert run.converged and run.converged_step < 100          # measured: settles at step 84
    final = run.final_positions
    cells = voronoi_cells_in_box(final, (0.0, 10.0, 0.0, 10.0))
    centroids = np.array([polygon_area_centroid(c)[1] for c in cells])
    np.testing.assert_allclose(sum(polygon_area_centroid(c)[0] for c in cells), 100.0)
    # a centroidal configuration: each robot within a cell of its exact polygon centroid
    assert np.hypot(*(final - centroids).T).max() <= grid.resolution
    exact = sum(polygon_second_moment(c, p) for c, p in zip(cells, final))
    assert abs(run.costs[-1] - exact) / exact < 0.01                # measured 0.73 %
    # the hexagon bound 0.1604 A^2 / N is approached from above; a CVT of 20 sites sits ~5 % over
    assert 80.2 < exact < 80.2 * 1.08


def test_paper_experiment_respects_speed_and_tracks_best(paper_run):
    grid, run = paper_run
    assert run.moved.max() <= 1.0 + 1e-9
    steps = np.hypot(*np.diff(run.positions, axis=0).T).T
    assert (steps <= 1.0 + 1e-9).all()     # a straight step is never longer than the path walked
    assert run.best_step == int(np.argmin(run.costs)) and run.best_cost == run.costs.min()
    assert run.costs[-1] < 0.02 * run.costs[0]


def test_narrow_passage_world():
    """The paper script's U world with 50 robots: the team ends in free space, reaches
    both arms, and no geodesic cell spans the two arms above the passage."""
    grid = synthetic.u_passage(0.05)
    start = gridcov.start_positions(grid, 50, "corner")
    run = lloyd(grid, start, max_speed=1.0, iterations=400)
    final = run.final_positions
    for positions in run.positions:
        assert grid.is_free(positions).all()
    in_arm = final[:, 1] > 1.25
    left, right = (in_arm & (final[:, 0] < 10 / 3)).sum(), (in_arm & (final[:, 0] > 20 / 3)).sum()
    assert left > 0 and right > 0
    labels = run.partition.labels
    xx, yy = np.meshgrid(*grid.cell_centres())
    upper_left, upper_right = (yy > 1.25) & (xx < 10 / 3), (yy > 1.25) & (xx > 20 / 3)
    spans = [k for k in range(50) if (upper_left & (labels == k)).any() and (upper_right & (labels == k)).any()]
    assert spans == []


@pytest.mark.parametrize("method", ["dijkstra", "fmm"])
def test_straight_line_cells_leak_through_the_wall_geodesic_cells_do_not(method):
    """A robot high in the left arm and one low in the right: by straight lines the left
    robot is nearer to 507 of the right arm's 5025 cells above the passage (through the
    wall); along free paths it is nearer to none of them."""
    grid = synthetic.u_passage(0.05)
    robots = np.array([[3.0, 4.5], [9.5, 0.3]])
    xx, yy = np.meshgrid(*grid.cell_centres())
    straight = np.argmin(np.hypot(xx[None] - robots[:, 0, None, None], yy[None] - robots[:, 1, None, None]), axis=0)
    upper_right = grid.free & (yy > 1.25) & (xx > 20 / 3)
    assert (upper_right & (straight == 0)).sum() > 400
    part = gridcov.geodesic_voronoi(grid, robots, method=method)
    assert not (upper_right & (part.labels == 0)).any()
    # the left robot's distance to the right arm goes around the wall, by the passage's
    # two corners (exact length `around`; fast marching is within 2.5 %, Dijkstra longer)
    q = np.array([6.9, 4.0])
    r, c = grid.world_to_cell([q])[0]
    around = np.hypot(*(np.array([10 / 3, 1.25]) - robots[0])) + 10 / 3 + np.hypot(*(q - [20 / 3, 1.25]))
    alone = gridcov.geodesic_voronoi(grid, robots[:1], method=method).distance[r, c]
    assert alone > 0.975 * around > 1.5 * np.hypot(*(q - robots[0]))


def test_corridor_exact_cvt():
    """N equal strips of length a and width w are the CVT: H = N a w (a^2 + w^2) / 12."""
    n, length, width = 5, 10.0, 1.0
    grid = synthetic.corridor(length, width, resolution=0.02)
    a = length / n
    exact = n * a * width * (a ** 2 + width ** 2) / 12
    centres = np.column_stack([a * (np.arange(n) + 0.5), np.full(n, 0.5)])
    # the exact CVT is a fixed point
    still = lloyd(grid, centres, method="fmm", iterations=50, tol=1e-6)
    assert np.hypot(*(still.final_positions - centres).T).max() <= grid.resolution
    assert still.costs[-1] == pytest.approx(exact, rel=0.01)          # measured -0.41 %
    # from a packed start the team finds it. A grid cell flips owner only when a site
    # crosses its bisector, so discrete Lloyd stops anywhere in a band about a cell wide
    # per boundary, and the bands add up along the corridor: measured 3 cells at most.
    start = np.column_stack([np.linspace(0.3, 2.0, n), np.full(n, 0.5)])
    run = lloyd(grid, start, method="fmm", iterations=500, tol=1e-5)
    assert run.converged
    order = np.argsort(run.final_positions[:, 0])
    assert np.abs(run.final_positions[order] - centres).max() <= 5 * grid.resolution
    assert run.costs[-1] == pytest.approx(exact, rel=0.01)


def test_centroid_half_step_never_increases_cost():
    """For a fixed partition, moving each robot to its cell's mass centroid minimises
    sum phi |q - p|^2 over the cell: exactly, on any map where no projection is needed."""
    grid = synthetic.empty_square(6.0, 0.1)
    rng = np.random.default_rng(4)
    phi = gridcov.density.gaussian_mixture(grid, [[2.0, 4.0]], sigma=1.5, baseline=0.2)
    xx, yy = np.meshgrid(*grid.cell_centres())
    for _ in range(5):
        pos = rng.uniform(0.5, 5.5, (7, 2))
        part = gridcov.geodesic_voronoi(grid, pos, density=phi, method="fmm")
        lab = part.labels

        def euclidean_cost(p):
            return sum((phi[lab == k] * ((xx[lab == k] - p[k, 0]) ** 2 + (yy[lab == k] - p[k, 1]) ** 2)).sum()
                       for k in range(len(p)))

        goals = Coverage(grid, pos, density=phi, method="fmm").goals(part)
        np.testing.assert_allclose(goals, part.centroids)  # convex map: nothing projected
        assert euclidean_cost(goals) <= euclidean_cost(pos)


@pytest.mark.parametrize("side, resolution, robots", [(10.0, 0.05, 20), (6.0, 0.1, 12), (8.0, 0.05, 40)])
def test_cost_never_increases_on_convex_map(side, resolution, robots):
    """Discrete Lloyd with projected centroids and Dijkstra cells on empty squares, from
    15 random starts each: H never rises (measured over 1248 steps)."""
    grid = synthetic.empty_square(side, resolution)
    for seed in range(15):
        run = lloyd(grid, gridcov.start_positions(grid, robots, "random", seed=seed), iterations=300)
        assert (np.diff(run.costs) <= 0).all(), seed


def test_cost_with_fast_marching_rises_only_by_a_hair():
    """Fast marching measures from each robot's exact position, so sub-cell moves change
    H, and its cells are not exact Voronoi cells: once every robot moves less than a cell
    per step, H can rise a little (measured up to 0.135 % of H); before that it falls."""
    grid = synthetic.empty_square(10.0, 0.05)
    for seed in (2, 3, 4):
        run = lloyd(grid, gridcov.start_positions(grid, 20, "random", seed=seed), method="fmm", iterations=300)
        rise = np.diff(run.costs)
        assert (rise[run.moved.max(axis=1) > grid.resolution] < 0).all()
        assert (rise < 2e-3 * run.costs[1:]).all()


def test_on_a_non_convex_map_only_the_partition_half_step_is_monotone():
    """In a cell that wraps around a wall the mass centroid minimises the straight-line
    second moment, not the geodesic one, so H can rise after a move (on the bundled maze,
    5 robots: by up to 37 %). What holds on any map: for the new positions, their own
    geodesic cells cost no more than the old cells would (oracle: scipy's Dijkstra from
    each new site cell), and the best configuration kept is the cheapest seen."""
    grid = gridcov.load_map(MAPS / "maze.yaml")
    graph = motion_graph(grid.free, grid.resolution)
    h, w = grid.shape
    run = lloyd(grid, gridcov.start_positions(grid, 5, "random", seed=0), iterations=40)
    assert (np.diff(run.costs) > 0).any()
    old = gridcov.geodesic_voronoi(grid, run.positions[0])
    for t in range(1, len(run.positions)):
        new = gridcov.geodesic_voronoi(grid, run.positions[t])
        cells = new.site_cells[:, 0] * w + new.site_cells[:, 1]
        dist = dijkstra(graph, indices=cells)                       # (N, H*W) from the new sites
        owner = old.labels.ravel()
        on = owner >= 0
        old_cells_cost = (dist[owner[on], np.flatnonzero(on)] ** 2).sum() * grid.cell_area
        assert new.cost == pytest.approx(run.costs[t], rel=1e-12)
        assert new.cost <= old_cells_cost * (1 + 1e-12)
        old = new
    assert run.best_cost == pytest.approx(run.costs.min(), rel=1e-12)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(1, 6), speed=st.floats(0.05, 2.0))
@example(seed=0, n=5, speed=0.5)    # an any-angle robot stops on the edge y = 1.4 below an obstacle
def test_motion_never_enters_an_obstacle(seed, n, speed):
    rng = np.random.default_rng(seed)
    free = rng.random((24, 30)) < 0.75
    free[10:14, :] = True
    grid = GridMap(free, resolution=0.1).largest_component()
    team = Coverage(grid, gridcov.start_positions(grid, n, "random", seed=seed), max_speed=speed)
    for _ in range(6):
        step = team.step()
        assert (step.moved <= speed + 1e-9).all()
        for path in step.paths:
            assert polyline_is_free(grid, path)
        assert grid.is_free(step.new_positions).all()


def test_jump_goals_stay_in_own_cell():
    grid = gridcov.load_map(gridcov_maps("office.yaml"))
    start = gridcov.start_positions(grid, 12, "random", seed=5)
    team = Coverage(grid, start)
    for _ in range(4):
        part = team.partition
        goals = team.goals()
        cells = grid.world_to_cell(goals)
        assert (part.labels[cells[:, 0], cells[:, 1]] == np.arange(12)).all()
        team.step()


def gridcov_maps(name):
    from conftest import MAPS
    return MAPS / name


def test_projected_centroid_moves_to_nearest_cell_of_own_cell():
    """An L-shaped cell whose mass centroid lies on the wall it wraps around."""
    free = np.ones((20, 20), bool)
    free[0:14, 6:20] = False            # free space is an L: a left column and a bottom band
    grid = GridMap(free, resolution=1.0)
    team = Coverage(grid, [[2.5, 17.5]])
    part = team.partition
    raw = part.centroids[0]
    assert not grid.is_free([raw])[0]
    goal = team.goals()[0]
    cells = np.argwhere(free)
    d2 = ((grid.cell_to_world(cells) - raw) ** 2).sum(axis=1)
    np.testing.assert_allclose(goal, grid.cell_to_world(cells[[np.argmin(d2)]])[0])


def test_geodesic_law_agrees_with_projected_on_empty_map():
    grid = synthetic.empty_square(10.0, 0.05)
    rng = np.random.default_rng(0)
    for _ in range(3):
        pos = rng.uniform(1, 9, (8, 2))
        a = Coverage(grid, pos, method="fmm", centroid="projected").goals()
        b = Coverage(grid, pos, method="fmm", centroid="geodesic").goals()
        assert np.hypot(*(a - b).T).max() < 0.5 * grid.resolution       # measured 0.2 cells
        # on the 8-connected graph its octile distances tilt the gradient by a few per cent
        c = Coverage(grid, pos, method="dijkstra", centroid="projected").goals()
        d = Coverage(grid, pos, method="dijkstra", centroid="geodesic").goals()
        step = np.hypot(*(c - pos).T)
        assert (np.hypot(*(c - d).T) <= 0.1 * step + grid.resolution).all()  # measured <= 9 %


def test_geodesic_law_goes_around_a_wall():
    free = np.ones((40, 40), bool)
    free[10:40, 18:22] = False       # a wall from the bottom, open at the top
    grid = GridMap(free, resolution=0.1)
    phi = np.where(np.arange(40)[None, :] > 22, 1.0, 0.0) * np.ones((40, 1))  # mass right of the wall
    team = Coverage(grid, [[1.0, 1.0]], density=phi, centroid="geodesic", method="fmm")
    goal = team.goals()[0]
    start = np.array([1.0, 1.0])
    # the first step of every path to the mass goes up toward the opening, not into the wall
    assert goal[1] - start[1] > abs(goal[0] - start[0])


def test_robot_without_mass_stays_still():
    grid = synthetic.empty_square(4.0, 0.1)
    phi = np.zeros(grid.shape)
    phi[:, :10] = 1.0                 # only the left quarter has mass
    team = Coverage(grid, [[0.5, 2.0], [3.5, 2.0]], density=phi)
    part = team.partition
    assert part.mass[1] == 0 or np.isclose(part.mass[1], 0)
    step = team.step()
    np.testing.assert_array_equal(step.new_positions[1], [3.5, 2.0])


def test_identical_runs_for_identical_inputs():
    grid = gridcov.load_map(gridcov_maps("maze.yaml"))
    a = lloyd(grid, "random", robots=9, seed=11, max_speed=0.5, iterations=30)
    b = lloyd(grid, "random", robots=9, seed=11, max_speed=0.5, iterations=30)
    np.testing.assert_array_equal(a.positions, b.positions)
    np.testing.assert_array_equal(a.costs, b.costs)
    c = lloyd(grid, "random", robots=9, seed=12, max_speed=0.5, iterations=30)
    assert not np.array_equal(a.positions[0], c.positions[0])


def test_stateful_form_matches_lloyd():
    grid = synthetic.u_passage(0.1)
    start = gridcov.start_positions(grid, 6, "random", seed=1)
    run = lloyd(grid, start, max_speed=0.7, iterations=10, tol=0.0)
    team = Coverage(grid, start, max_speed=0.7)
    for t in range(10):
        step = team.step()
        np.testing.assert_array_equal(step.positions, run.positions[t])
        np.testing.assert_array_equal(step.new_positions, run.positions[t + 1])
        assert step.cost == run.costs[t]
    assert lloyd(grid, start, iterations=0).positions.shape == (1, 6, 2)


def test_sensing_values_match_numpy():
    grid = synthetic.empty_square(5.0, 0.1)
    phi = gridcov.density.gaussian_mixture(grid, [[2.5, 2.5]], sigma=1.0)
    pos = np.array([[1.0, 1.0], [4.0, 3.5]])
    part = gridcov.geodesic_voronoi(grid, pos, density=phi)
    d = part.distance
    for falloff, f in [("exponential", np.where(d <= 1.5, np.exp(-d / 0.5), 0.0)),
                       ("linear", np.clip(1 - d / 1.5, 0, None)), ("none", (d <= 1.5) * 1.0)]:
        model = gridcov.Sensing(radius=1.5, falloff=falloff, scale=0.5 if falloff == "exponential" else None)
        assert model.detection(part) == pytest.approx((phi * f).sum() * grid.cell_area, rel=1e-12)
    model = gridcov.Sensing(radius=1.5)
    assert model.covered_fraction(part) == pytest.approx(phi[d <= 1.5].sum() / phi.sum(), rel=1e-12)
    run = lloyd(grid, pos, density=phi, sensing=model, iterations=20)
    assert run.covered_fraction[-1] > run.covered_fraction[0]
    assert run.detection.shape == run.costs.shape


@pytest.mark.parametrize("kwargs, error, message", [
    ({"start": [[50.0, 50.0]]}, SiteError, r"start\[0\] at \(50, 50\) m is outside the map"),
    ({"start": [[1.0, 1.0]], "max_speed": -1.0}, InputError, "max_speed: expected a finite number > 0, got -1.0"),
    ({"start": [[1.0, 1.0]], "dt": 0}, InputError, "dt: expected a finite number > 0, got 0"),
    ({"start": [[1.0, 1.0]], "centroid": "median"}, InputError, "centroid: expected one of 'projected', 'geodesic'"),
    ({"start": [[1.0, 1.0]], "iterations": -3}, InputError, "iterations: expected an integer >= 0, got -3"),
    ({"start": "random"}, InputError, r"robots: a start mode \('random'\) needs the number of robots"),
    ({"start": "random", "robots": 999}, InputError, r"robots: expected at most 400 \(the free cells of the largest component\), got 999"),
    ({"start": "middle", "robots": 3}, InputError, "start: expected one of 'random', 'corner'"),
    ({"start": [[1.0, 1.0]], "sensing": 3}, InputError, "sensing: expected a gridcov.Sensing"),
])
def test_bad_inputs(kwargs, error, message):
    grid = synthetic.empty_square(2.0, 0.1)
    with pytest.raises(error, match=message):
        lloyd(grid, **kwargs)


def test_polyline_oracle_catches_collisions():
    free = np.ones((4, 4), bool)
    free[1, 1] = free[2, 2] = False          # two diagonal obstacles meeting at (2, 2) m
    grid = GridMap(free, resolution=1.0)
    assert not polyline_is_free(grid, np.array([[1.5, 1.5], [2.5, 2.5]]))   # through their corner
    assert not polyline_is_free(grid, np.array([[0.5, 2.5], [3.5, 2.5]]))   # through cell (1, 1)
    assert not polyline_is_free(grid, np.array([[0.5, 0.5], [-0.5, 0.5]]))  # off the map
    assert polyline_is_free(grid, np.array([[0.5, 3.5], [3.5, 3.5], [3.5, 0.5]]))


def test_stop_rule():
    a, b, c = np.zeros((2, 2)), np.ones((2, 2)), np.full((2, 2), 2.0)
    rule = gridcov.StopRule(tol=0.01, patience=2, start=a)
    assert not rule.update(1.0, b) and not rule.update(1.0, c)
    assert rule.update(1.0, a) and rule.reason == "cycle" and rule.cycle == (0, 3)
    assert rule.converged_step is None
    still = gridcov.StopRule(tol=0.01, patience=2, start=a)
    assert not still.update(1.0, b) and not still.update(0.0, b) and still.update(0.005, b)
    assert still.reason == "settled" and still.converged_step == 1 and still.cycle is None


def test_a_cycling_run_stops_and_says_so():
    """On the Intel map 24 robots end hopping between two states: the run stops when
    they stand where they stood before, instead of running out its 300 steps."""
    grid = gridcov.load_map(gridcov_maps("slam/intel.yaml")).largest_component()
    # Dijkstra named: the cycle comes from its discrete metric (any-angle cells settle here)
    run = lloyd(grid, "random", robots=24, seed=0, max_speed=1.0, iterations=300, method="dijkstra")
    assert run.stop_reason == "cycle" and not run.converged and run.steps < 300
    returned, period = run.cycle
    assert period >= 2 and run.steps - returned == period
    np.testing.assert_array_equal(run.positions[-1], run.positions[returned])
