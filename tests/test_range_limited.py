"""Range-limited partitions (``radius=r``) against scipy's Dijkstra, against the unlimited
partition cut at r, and their uncovered area, mass and cost H_r against numpy sums."""

import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import gridcov
from gridcov import GridMap, InputError, geodesic_voronoi, synthetic

from conftest import MAPS
from test_partition import map_and_sites, oracle, sites_world


def cut_oracle(free, cells, resolution, radius):
    """scipy distances cut per site: (distance, labels) with inf / -1 beyond each site's
    radius, and the cells within 1e-9 m of a radius (where round-off may decide)."""
    _, best, labels, _ = oracle(free, cells, resolution)
    own = radius[np.maximum(labels, 0)]
    inside = np.isfinite(best) & (best <= own)
    edge = np.isfinite(best) & (np.abs(best - own) < 1e-9)
    return np.where(inside, best, np.inf), np.where(inside, labels, -1), edge


@settings(max_examples=120, deadline=None)
@given(map_and_sites(), st.floats(0.05, 2.5), st.booleans())
def test_dijkstra_limited_matches_scipy(case, r, per_site):
    free, cells, offsets = case
    grid = GridMap(free, resolution=0.1, origin=(2.0, -1.0))
    n = len(cells)
    radius = np.linspace(r, 2 * r, n) if per_site else np.full(n, r)
    part = geodesic_voronoi(grid, sites_world(grid, cells, offsets), radius=radius if per_site else r,
                            method="dijkstra")
    dist, labels, edge = cut_oracle(free, cells, 0.1, radius)
    sure = ~edge
    np.testing.assert_array_equal(part.labels[sure], labels[sure])
    np.testing.assert_array_equal(np.isfinite(part.distance[sure]), np.isfinite(dist[sure]))
    finite = np.isfinite(dist) & sure
    np.testing.assert_allclose(part.distance[finite], dist[finite], rtol=1e-9, atol=0)
    # uncovered: reachable by some site (scipy), beyond every radius
    _, best, _, _ = oracle(free, cells, 0.1)
    uncovered = np.isfinite(best) & (part.labels < 0)
    assert part.uncovered_cells == int(uncovered.sum())
    assert part.unreachable_cells == int((free & ~np.isfinite(best)).sum())
    assert part.uncovered_cells + part.unreachable_cells + int((part.labels >= 0).sum()) == int(free.sum())


@pytest.mark.parametrize("method,name", [(m, n) for m in ("dijkstra", "fmm") for n in (
    "office.yaml", "maze.yaml", "ros/willow_2010/willow-2010-02-18-0.10.yaml")] + [
    ("anyangle", "office.yaml"), ("anyangle", "maze.yaml")])
def test_limited_is_the_unlimited_partition_cut_at_r(method, name):
    """Within r every label and distance is the unlimited one, to the bit, on both engines
    (fast marching stops its fronts a few cells past r, so its march order within r is
    unchanged); radius=inf is the unlimited partition itself."""
    grid = gridcov.load_map(MAPS / name)
    sites = gridcov.start_positions(grid, 12, "random", seed=5)
    full = geodesic_voronoi(grid, sites, method=method, first_waypoints=True)
    same = geodesic_voronoi(grid, sites, method=method, first_waypoints=True, radius=np.inf)
    for a, b in ((full.flat_labels, same.flat_labels), (full.flat_distance, same.flat_distance),
                 (full.flat_first_waypoint, same.flat_first_waypoint)):
        np.testing.assert_array_equal(a, b)
    assert same.radius is None and same.cost == full.cost
    rng = np.random.default_rng(1)
    for radius in (0.7, 2.0, rng.uniform(0.5, 3.0, len(sites))):
        part = geodesic_voronoi(grid, sites, method=method, first_waypoints=True, radius=radius)
        own = np.broadcast_to(radius, (len(sites),))[np.maximum(full.labels, 0)]
        keep = full.distance <= own
        np.testing.assert_array_equal(part.labels, np.where(keep, full.labels, -1))
        np.testing.assert_array_equal(part.distance, np.where(keep, full.distance, np.inf))
        inside = part.flat_labels >= 0
        np.testing.assert_array_equal(part.flat_first_waypoint[:, inside], full.flat_first_waypoint[:, inside])


@pytest.mark.parametrize("method", ["dijkstra", "fmm", "anyangle"])
@pytest.mark.parametrize("kind", ["power", "multiplicative"])
def test_weighted_limited_cells_are_the_weighted_cells_cut_at_r(method, kind):
    """Weighted cells with a radius: V_i^w ∩ B(p_i, r_i), the weighted partition cut where
    the distance to its own site passes that site's radius."""
    grid = gridcov.load_map(MAPS / "office.yaml")
    sites = gridcov.start_positions(grid, 8, "random", seed=3)
    weights = np.linspace(-2.0, 3.0, 8) if kind == "power" else np.linspace(0.6, 1.5, 8)
    full = geodesic_voronoi(grid, sites, method=method, weights=weights, kind=kind)
    for radius in (1.5, np.linspace(1.0, 3.0, 8)):
        part = geodesic_voronoi(grid, sites, method=method, weights=weights, kind=kind, radius=radius)
        own = np.broadcast_to(radius, (8,))[np.maximum(full.labels, 0)]
        keep = full.distance <= own
        assert (~keep & (full.labels >= 0)).any() and keep.any()
        np.testing.assert_array_equal(part.labels, np.where(keep, full.labels, -1))
        np.testing.assert_array_equal(part.distance, np.where(keep, full.distance, np.inf))
        assert part.uncovered_cells == int((~keep & (full.labels >= 0)).sum())


@pytest.mark.parametrize("method", ["dijkstra", "fmm"])
def test_uncovered_mass_and_cost_h_r(method):
    """H_r = sum over the limited cells of d^2 phi + r^2 x (mass beyond every ball), from
    plain numpy sums over the unlimited partition."""
    grid = gridcov.load_map(MAPS / "office.yaml")
    phi = gridcov.density.gaussian_mixture(grid, [[4.0, 3.0], [15.0, 9.0]], sigma=2.0, baseline=0.2)
    sites = gridcov.start_positions(grid, 10, "random", seed=2)
    full = geodesic_voronoi(grid, sites, method=method, density=phi)
    r = 1.5
    part = geodesic_voronoi(grid, sites, method=method, density=phi, radius=r)
    a = grid.cell_area
    inside = full.distance <= r
    outside = np.isfinite(full.distance) & ~inside
    assert part.uncovered_area == pytest.approx(outside.sum() * a, rel=1e-12)
    assert part.uncovered_mass == pytest.approx(phi[outside].sum() * a, rel=1e-9)
    expected = (full.distance[inside] ** 2 * phi[inside]).sum() * a + r * r * phi[outside].sum() * a
    assert part.cost == pytest.approx(expected, rel=1e-9)
    assert part.area.sum() + part.uncovered_area == pytest.approx(full.area.sum(), rel=1e-12)
    # a radius beyond the map's reach is the plain partition, with H_r = H
    wide = geodesic_voronoi(grid, sites, method=method, density=phi, radius=1e4)
    np.testing.assert_array_equal(wide.labels, full.labels)
    assert wide.uncovered_mass == 0 and wide.cost == pytest.approx(full.cost, rel=1e-12)


def test_unreachable_is_not_uncovered():
    """A free component holding no site is unreachable, not uncovered."""
    free = np.ones((40, 60), bool)
    free[:, 30] = False
    grid = GridMap(free, 0.1)
    part = geodesic_voronoi(grid, [[0.5, 2.0]], radius=0.8)
    assert part.unreachable_cells == 40 * 29
    assert part.uncovered_cells == 40 * 30 - int((part.labels >= 0).sum())
    assert "uncovered" in repr(part) and "radius 0.8 m" in repr(part)


def test_two_core_split_with_a_cutoff():
    """The split Dijkstra (two halves, joined exactly) with fronts stopped at r."""
    grid = synthetic.office(30.0, 30.0, 0.05)      # 600 x 600: split on two cores
    sites = gridcov.start_positions(grid, 40, "random", seed=3)
    saved = gridcov.config.SPLIT_MIN_CELLS
    try:
        gridcov.config.SPLIT_MIN_CELLS = 1 << 62
        one = geodesic_voronoi(grid, sites, radius=2.3)
        gridcov.config.SPLIT_MIN_CELLS = 0
        two = geodesic_voronoi(grid, sites, radius=2.3)
    finally:
        gridcov.config.SPLIT_MIN_CELLS = saved
    np.testing.assert_array_equal(one.labels, two.labels)
    np.testing.assert_array_equal(one.distance, two.distance)


def test_split_fast_marching_with_a_cutoff(monkeypatch):
    """Fast marching in two halves and their join, fronts stopped at r: the unlimited
    split march cut at r, the same on one thread and on two."""
    monkeypatch.setattr(gridcov.config, "FMM_SPLIT_MIN_CELLS", 0)
    grid = synthetic.office(12.0, 12.0, 0.05)       # 240 x 240: marched in two halves
    sites = gridcov.start_positions(grid, 12, "random", seed=5)
    full = geodesic_voronoi(grid, sites, method="fmm")
    for threads in (1, 2):
        monkeypatch.setattr(gridcov.config, "THREADS", threads)
        part = geodesic_voronoi(grid, sites, method="fmm", radius=1.7)
        keep = full.distance <= 1.7
        np.testing.assert_array_equal(part.labels, np.where(keep, full.labels, -1))
        np.testing.assert_array_equal(part.distance, np.where(keep, full.distance, np.inf))


@pytest.mark.parametrize("radius,text", [
    (0, "radius: expected a number > 0 in metres (inf: no limit), got 0"),
    (-1.0, "radius: expected a number > 0 in metres (inf: no limit), got -1.0"),
    (float("nan"), "radius: expected a number > 0 in metres (inf: no limit), got nan"),
    ("2", "radius: expected a number > 0 in metres or one per robot, got '2'"),
    ([1.0, 2.0, 3.0], "radius: expected one radius per robot (2), got 3"),
    ([1.0, -2.0], "radius: expected radii > 0 in metres, got -2.0"),
    ([1.0, float("nan")], "radius: expected radii > 0 in metres, got nan"),
    ([1.0, float("inf")], "radius: expected finite radii per robot"),
])
def test_bad_radius(radius, text):
    grid = synthetic.empty_square(4.0, 0.1)
    with pytest.raises(InputError, match=re.escape(text)):
        geodesic_voronoi(grid, [[1.0, 1.0], [3.0, 3.0]], radius=radius)


# -- the range-limited controller ----------------------------------------------------------

@pytest.mark.parametrize("side, resolution, robots", [(10.0, 0.05, 20), (6.0, 0.1, 12), (8.0, 0.05, 40)])
@pytest.mark.parametrize("r", [0.5, 1.0, 1.7, 3.0])
def test_h_r_never_rises_under_discrete_lloyd_on_empty_squares(side, resolution, robots, r):
    """Each half-step of Lloyd lowers H_r: the limited partition gives every point its
    nearest robot or the outside charge r^2, whichever is less, and the centroid
    minimises a cell's second moment (measured: no rise in 1593 steps over 72 runs)."""
    grid = synthetic.empty_square(side, resolution)
    for seed in range(4):
        run = gridcov.lloyd(grid, gridcov.start_positions(grid, robots, "random", seed=seed), iterations=300,
                            radius=r)
        assert run.converged, seed
        assert (np.diff(run.costs) <= 0).all(), seed
        assert run.costs[-1] == run.partition.cost and run.partition.radius is not None


@pytest.mark.parametrize("speed", [None, 0.5])
def test_a_lone_robot_covers_its_own_ball_and_stays(speed):
    """A robot farther than 2r from every other one: its cell is its whole geodesic ball
    (scipy's distances from its cell), the ball's centroid is where it stands, and it
    never moves."""
    from naive import grid_distance_field

    grid = synthetic.empty_square(12.0, 0.05)
    lone = grid.cell_to_world([[170, 50]])[0]             # a cell centre
    others = gridcov.start_positions(grid, 6, "random", seed=1) * 0.3 + [8.0, 8.0]
    start = np.vstack([lone, others])
    r = 1.21      # off the grid's distances: no cell lies on the ball's edge
    run = gridcov.lloyd(grid, start, radius=r, iterations=60, max_speed=speed, method="dijkstra")
    assert run.converged
    assert (run.moved[:, 0] == 0).all()
    np.testing.assert_array_equal(run.positions[:, 0], np.broadcast_to(lone, (run.steps + 1, 2)))
    ball = grid_distance_field(grid.free, grid.resolution, (170, 50)) <= r
    np.testing.assert_array_equal(run.partition.labels == 0, ball)


def test_radius_inf_is_plain_lloyd_to_the_bit():
    grid = gridcov.load_map(MAPS / "office.yaml")
    start = gridcov.start_positions(grid, 8, "random", seed=2)
    plain = gridcov.lloyd(grid, start, iterations=15, max_speed=0.5)
    same = gridcov.lloyd(grid, start, iterations=15, max_speed=0.5, radius=np.inf)
    np.testing.assert_array_equal(plain.positions, same.positions)
    np.testing.assert_array_equal(plain.costs, same.costs)
    assert same.settings["radius"] is None


@pytest.mark.parametrize("method,centroid", [("dijkstra", "projected"), ("dijkstra", "geodesic"),
                                             ("fmm", "projected"), ("anyangle", "projected"),
                                             ("anyangle", "geodesic")])
def test_limited_goals_are_the_limited_cells_centroids(method, centroid):
    """Each goal is its limited cell's centroid (kept in the cell), and the robots end
    every step in free space, on a non-convex map."""
    grid = gridcov.load_map(MAPS / "office.yaml")
    start = gridcov.start_positions(grid, 10, "random", seed=7)
    team = gridcov.Coverage(grid, start, method=method, centroid=centroid, radius=1.5, max_speed=0.5)
    for _ in range(8):
        part = team.partition
        assert part.radius is not None and (part.distance[part.labels >= 0] <= 1.5).all()
        step = team.step()
        cells = grid.world_to_cell(step.goals)
        np.testing.assert_array_equal(part.labels[cells[:, 0], cells[:, 1]], np.arange(10))
        if centroid == "projected":
            inside = part.labels[tuple(grid.world_to_cell(part.centroids).T)] == np.arange(10)
            np.testing.assert_array_equal(step.goals[inside], part.centroids[inside])
        new = grid.world_to_cell(step.new_positions)
        assert grid.free[new[:, 0], new[:, 1]].all()
    assert team.settings()["radius"] == 1.5


def test_per_robot_radii():
    """Robot i's cell stops at its own radius (the scalar case is the documented one)."""
    grid = synthetic.empty_square(8.0, 0.05)
    start = gridcov.start_positions(grid, 6, "random", seed=3)
    radius = np.array([0.5, 0.8, 1.0, 1.2, 1.5, 2.0])
    run = gridcov.lloyd(grid, start, radius=radius, iterations=40)
    part = run.partition
    for i, r in enumerate(radius):
        assert (part.distance[part.labels == i] <= r).all()
    assert run.settings["radius"] == radius.tolist()


# -- scenarios and the command line -------------------------------------------------------

def test_scenario_robots_radius(tmp_path):
    from gridcov.runner import run_scenario
    from gridcov.scenario import Scenario, ScenarioError

    s = Scenario.for_map(MAPS / "u_passage.yaml", robots={"count": 4, "radius": 1.25},
                         motion={"iterations": 12}, output={"animation": False})
    assert s.robots.radius == 1.25 and Scenario.from_dict(s.to_dict()) == s
    result = run_scenario(s, tmp_path / "run")
    part = result.coverage.partition
    assert part.radius.tolist() == [1.25] * 4
    assert result.summary["final_cost"] == part.cost
    assert result.summary["final_uncovered_area_m2"] == pytest.approx(part.uncovered_area)
    per_robot = Scenario.for_map(MAPS / "u_passage.yaml", robots={"count": 2, "radius": [1.0, 2.0]})
    assert per_robot.robots.radius == (1.0, 2.0)
    with pytest.raises(ScenarioError, match=re.escape("[robots] radius: expected one radius per robot (3), got 2")):
        Scenario.for_map(MAPS / "u_passage.yaml", robots={"count": 3, "radius": [1.0, 2.0]})
    with pytest.raises(ScenarioError, match=re.escape("[robots] radius: expected a number > 0 or a list of them, "
                                                      "got -1")):
        Scenario.for_map(MAPS / "u_passage.yaml", robots={"radius": -1})


def test_cli_radius(tmp_path, capsys):
    from gridcov.cli import main

    out = tmp_path / "run"
    assert main(["run", str(MAPS / "u_passage.yaml"), "--robots", "3", "--radius", "1.5", "--iterations", "5",
                 "--no-animation", "--quiet", "--out", str(out)]) == 0
    import json
    summary = json.loads((out / "summary.json").read_text())
    assert summary["scenario"]["robots"]["radius"] == 1.5
    for bad in ("0", "nan", "-2"):
        assert main(["run", str(MAPS / "u_passage.yaml"), "--radius", bad, "--out", str(tmp_path / "x")]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "Invalid value for '--radius': expected a number > 0" in err
