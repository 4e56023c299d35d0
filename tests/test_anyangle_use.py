"""The any-angle engine where the library uses partitions: the controller's two centroid
laws and its motion, goal assignment with exact taut paths, deployment, the command line."""

import itertools
from pathlib import Path

import numpy as np
import pytest

import gridcov
from gridcov import Coverage, GridMap, anyangle, synthetic
from gridcov.assignment import shortest_path
from gridcov.cli import main

from naive import polyline_is_free, polyline_length, taut_string_length


def walled_room():
    free = np.ones((40, 50), bool)
    free[8:32, 20:23] = False          # a wall with ways round both ends
    free[20, 35:50] = False
    return GridMap(free, resolution=0.1)


def test_geodesic_law_is_the_centroid_where_each_robot_sees_its_cell():
    """In a convex room every shortest path is straight, so sum phi d u = sum phi (q - p):
    the geodesic law's goal is the mass centroid, to rounding (a check of the first
    waypoints and of the distances together)."""
    grid = synthetic.empty_square(6.0, 0.1)
    phi = gridcov.density.gaussian_mixture(grid, [[4.0, 2.0]], sigma=1.5, baseline=0.1)
    start = gridcov.start_positions(grid, 7, "random", seed=1)
    a = Coverage(grid, start, density=phi, method="anyangle", centroid="geodesic").goals()
    b = Coverage(grid, start, density=phi, method="anyangle", centroid="projected").goals()
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-9)


def test_geodesic_law_goes_around_a_wall():
    """Mass behind a wall open at the top: every path to it starts toward the wall's top
    corner, and so does the step."""
    free = np.ones((40, 40), bool)
    free[10:40, 18:22] = False
    grid = GridMap(free, resolution=0.1)
    phi = np.where(np.arange(40)[None, :] > 22, 1.0, 0.0) * np.ones((40, 1))
    goal = Coverage(grid, [[1.0, 1.0]], density=phi, centroid="geodesic", method="anyangle").goals()[0]
    up, right = goal[1] - 1.0, goal[0] - 1.0
    corner = np.array([1.8, 3.0]) - 1.0            # the wall's top-left corner, seen from the robot
    assert up > abs(right)
    assert abs(np.arctan2(up, right) - np.arctan2(corner[1], corner[0])) < 0.15


def test_robots_walk_the_exact_shortest_paths():
    grid = walled_room()
    start = np.array([[0.5, 0.5], [4.8, 3.5], [1.0, 3.6]])
    team = Coverage(grid, start, method="anyangle", max_speed=0.7, incremental=False)
    for _ in range(12):
        before = team.positions
        goals = team.goals()
        step = team.step()
        for i, path in enumerate(step.paths):
            np.testing.assert_array_equal(path[0], before[i])
            assert polyline_is_free(grid, path)
            assert polyline_length(path) <= 0.7 + 1e-9
            exact = taut_string_length(grid.free, grid.resolution, grid.origin, before[i], goals[i])
            if np.array_equal(step.new_positions[i], goals[i]):       # arrived: the exact length
                assert polyline_length(path) == pytest.approx(exact, rel=1e-9, abs=1e-12)
            else:                                                    # on the way: the rest is exact
                rest = taut_string_length(grid.free, grid.resolution, grid.origin, path[-1], goals[i])
                assert polyline_length(path) + rest == pytest.approx(exact, rel=1e-9, abs=1e-9)


def test_a_robot_a_hair_inside_a_walls_edge_covers_its_cell():
    """A robot that walked an exact path along a wall stops on the wall's edge up to
    round-off: here (office map, a balanced team's step 1) one ulp of y inside the wall
    cell above. The site is taken as on the free cell's edge, and its flood must start
    there: it once reached no cell, so the robot covered nothing and never moved again."""
    office = synthetic.office(resolution=0.1)
    hair = np.array([[10.096342908159615, float.fromhex("0x1.9333333333334p+2")]])   # y one ulp above 6.3
    free_side = np.array([[10.096342908159615, 6.3 - 1e-9]])
    assert not office.free[tuple(office.world_to_cell(hair)[0])]
    part = gridcov.geodesic_voronoi(office, hair, method="anyangle")
    assert office.free[tuple(part.site_cells[0])] and np.array_equal(part.sites, hair)     # not moved
    assert np.isfinite(part.distance).sum() == office.free.sum()
    np.testing.assert_allclose(part.distance, gridcov.geodesic_voronoi(office, free_side, method="anyangle").distance,
                               rtol=0, atol=1e-8)
    team = np.vstack([hair, [[3.0, 3.0], [15.0, 9.0]]])
    assert (gridcov.geodesic_voronoi(office, team, method="anyangle").mass > 0).all()


def test_incremental_falls_back_to_fresh_partitions():
    grid = walled_room()
    start = gridcov.start_positions(grid, 5, "random", seed=2)
    a = gridcov.lloyd(grid, start, method="anyangle", max_speed=0.5, iterations=10)
    b = Coverage(grid, start, method="anyangle", max_speed=0.5, incremental=False)
    for _ in range(10):
        b.step()
    np.testing.assert_array_equal(a.positions[-1], b.positions)


def test_shortest_path_is_the_taut_string():
    grid = synthetic.u_passage(0.1)
    path = shortest_path(grid, [1.0, 4.0], [9.0, 4.0], method="anyangle")
    assert polyline_is_free(grid, path)
    want = taut_string_length(grid.free, grid.resolution, grid.origin, [1.0, 4.0], [9.0, 4.0])
    assert polyline_length(path) == pytest.approx(want, rel=1e-12)
    # shorter than the grid's path pulled taut
    grid_path = shortest_path(grid, [1.0, 4.0], [9.0, 4.0], method="dijkstra")
    assert polyline_length(path) < polyline_length(grid_path) - 1e-6


def test_exact_distances_to_points_and_their_paths():
    rng = np.random.default_rng(4)
    free = rng.random((16, 19)) < 0.78
    grid = GridMap(free, resolution=0.2, origin=(-1.0, 3.0))
    cells = np.argwhere(free)
    pts = grid.grid_to_world(cells[rng.choice(len(cells), 7, replace=False)] + rng.uniform(-0.49, 0.49, (7, 2)))
    dist, paths = anyangle.taut_paths(grid, pts[0], pts[1:])
    for k in range(6):
        want = taut_string_length(free, 0.2, (-1.0, 3.0), pts[0], pts[k + 1])
        if np.isinf(want):
            assert np.isinf(dist[k]) and paths[k] is None
            continue
        assert dist[k] == pytest.approx(want, rel=1e-12)
        np.testing.assert_array_equal(paths[k][[0, -1]], pts[[0, k + 1]])
        assert polyline_is_free(grid, paths[k])
        assert polyline_length(paths[k]) == pytest.approx(dist[k], rel=1e-12)


@pytest.mark.parametrize("objective", ["total", "longest"])
def test_assignment_is_optimal_for_the_exact_distances(objective):
    grid = walled_room()
    for trial in range(3):
        robots = gridcov.start_positions(grid, 4, "random", seed=trial)
        goals = gridcov.start_positions(grid, 4, "random", seed=50 + trial)
        result = gridcov.assign_goals(grid, robots, goals, objective=objective, method="anyangle")
        exact = np.array([[taut_string_length(grid.free, 0.1, grid.origin, r, g) for g in goals] for r in robots])
        def key(perm):
            d = exact[np.arange(4), perm]
            return (d.sum(),) if objective == "total" else (d.max(), d.sum())
        best = min(itertools.permutations(range(4)), key=key)
        assert key(tuple(result.goal_of_robot)) == pytest.approx(key(best), rel=1e-9)
        for i, path in enumerate(result.paths):
            assert polyline_is_free(grid, path)
            assert polyline_length(path) == pytest.approx(result.distance[i], rel=1e-12)
            assert result.distance[i] == pytest.approx(exact[i, result.goal_of_robot[i]], rel=1e-12)


def test_deploy_with_exact_cells():
    grid = synthetic.u_passage(0.1)
    start = gridcov.start_positions(grid, 6, "corner")
    a = gridcov.deploy(grid, start, method="anyangle", starts=1, budget_steps=40, seed=1)
    b = gridcov.deploy(grid, start, method="anyangle", starts=1, budget_steps=40, seed=1)
    np.testing.assert_array_equal(a.positions, b.positions)
    assert a.cost <= gridcov.geodesic_voronoi(grid, start, method="anyangle").cost


def test_command_line_runs_with_anyangle(tmp_path, capsys):
    mask = np.ones((30, 40), bool)
    mask[10:20, 15:18] = False
    np.save(tmp_path / "m.npy", mask)
    out = tmp_path / "run"
    status = main(["run", str(tmp_path / "m.npy"), "--robots", "3", "--iterations", "5", "--max-speed", "0.3",
                   "--method", "anyangle", "--no-animation", "--out", str(out)])
    captured = capsys.readouterr()
    assert status == 0 and "Traceback" not in captured.err
    assert (out / "summary.json").exists()
    sites = tmp_path / "sites.csv"
    sites.write_text("robot,x,y\n0,0.3,0.3\n1,1.5,1.2\n")
    status = main(["partition", str(tmp_path / "m.npy"), "--sites", str(sites), "--method", "anyangle",
                   "--out", str(tmp_path / "p")])
    assert status == 0
    grid = gridcov.load_map(tmp_path / "m.npy")
    with np.load(tmp_path / "p" / "partition.npz") as z:
        np.testing.assert_array_equal(z["distance"], gridcov.geodesic_voronoi(grid, [[0.3, 0.3], [1.5, 1.2]],
                                                                              method="anyangle").distance)


def test_paper_experiment_reaches_the_exact_cvt():
    """The paper's experiment as its example file runs it (the default any-angle cells):
    at the final positions H is within 0.2 % of the exact polygon CVT energy and every
    robot within 0.2 cells of its exact polygon centroid. The file's stopping tolerance
    is 5 mm: with the default 0.2 cell (1 cm here) the worst robot measured 0.203 cells
    away (0.14 short of its grid cell's centroid, which is 0.06 from its polygon's)."""
    from gridcov.scenario import load_scenario
    from naive import polygon_area_centroid, polygon_second_moment, voronoi_cells_in_box

    s = load_scenario(Path(gridcov.__file__).resolve().parent.parent / "examples" / "paper_experiment.toml")
    grid = gridcov.load_map(s.map.path)
    assert grid.shape == (200, 200) and grid.resolution == 0.05 and grid.free.all()
    start = gridcov.start_positions(grid, s.robots.count, s.robots.start)
    m = s.motion
    assert (m.method, m.max_speed, m.dt, s.robots.count) == ("anyangle", 1.0, 1.0, 20)
    run = gridcov.lloyd(grid, start, method=m.method, max_speed=m.max_speed, dt=m.dt, iterations=m.iterations,
                        tol=m.tol, patience=m.patience)
    assert run.converged
    final = run.final_positions
    cells = voronoi_cells_in_box(final, (0.0, 10.0, 0.0, 10.0))
    centroids = np.array([polygon_area_centroid(c)[1] for c in cells])
    exact = sum(polygon_second_moment(c, p) for c, p in zip(cells, final))
    assert abs(run.costs[-1] - exact) / exact < 0.002            # measured 0.012 %
    assert np.hypot(*(final - centroids).T).max() < 0.2 * grid.resolution   # measured 0.077 cells


def test_ros_node_takes_anyangle():
    """The ROS 2 node's --method comes from gridcov.choices; its law gives the same goals
    as the controller (no ROS needed for this)."""
    from gridcov.cli.ros import ros
    from gridcov.ros.settings import NodeSettings

    option = next(p for p in ros.params if p.name == "method")
    assert "anyangle" in option.type.choices
    grid = walled_room()
    poses = gridcov.start_positions(grid, 3, "random", seed=6)
    law = NodeSettings(robots="a,b,c", method="anyangle").law()
    goals = law.evaluate(grid, None, poses)
    assert goals.partition.method == "anyangle"
    np.testing.assert_array_equal(goals.goals, Coverage(grid, poses, method="anyangle", incremental=False).goals())


def test_scenarios_and_sweeps_take_anyangle(tmp_path):
    """A sweep over the three engines expands into one task per engine, and a task runs
    as gridcov.lloyd does (the sweep's task runner, no cluster needed)."""
    from gridcov import sweep as sweeps
    from gridcov.sweep.task import run_task

    mask = np.ones((30, 40), bool)
    mask[8:22, 18:21] = False
    np.save(tmp_path / "m.npy", mask)
    (tmp_path / "s.toml").write_text(f"""
name = "engines"
[map]
path = "{tmp_path / 'm.npy'}"
[motion]
iterations = 6
max_speed = 0.5
[sweep]
dir = "out"
robots = [3]
methods = ["dijkstra", "fmm", "anyangle"]
""")
    grid = sweeps.load_sweep(tmp_path / "s.toml")
    assert [t.scenario.motion.method for t in grid.tasks] == ["dijkstra", "fmm", "anyangle"]
    row = run_task(grid.tasks[2].scenario)
    assert row["status"] == "ok", row
    s = grid.tasks[2].scenario
    run = gridcov.lloyd(gridcov.load_map(s.map.path).largest_component(), s.robots.start, robots=3,
                        seed=s.robots.seed, iterations=6, method="anyangle", max_speed=0.5)
    assert row["final_cost"] == run.costs[-1]
