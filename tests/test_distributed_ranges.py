"""Distributed range-limited coverage on Dijkstra cells (named: the relay and the
range-limited windows are Dijkstra's) against the centralized range-limited controller
(itself held against scipy's Dijkstra in test_range_limited)."""

import warnings

import numpy as np
import pytest

import gridcov
from gridcov import GridcovWarning, distributed, geodesic_voronoi
from gridcov.ranges import exact_range

from conftest import MAPS

BUNDLED = ["paper_square.yaml", "u_passage.yaml", "office.yaml", "maze.yaml", "ros/aws_small_house/map.yaml",
           "ros/nav2_warehouse/warehouse.yaml", "ros/turtlebot3_world/map.yaml",
           "ros/willow_2010/willow-2010-02-18-0.10.yaml", "slam/intel.yaml", "movingai/64room_000.map",
           "movingai/den001d.map", "movingai/maze512-1-0.map"]


def bundled_maps():
    found = sorted(str(p.relative_to(MAPS)) for p in MAPS.rglob("*") if p.suffix in (".yaml", ".map"))
    assert found == sorted(BUNDLED)       # a map added to maps/ is added here too
    return BUNDLED


@pytest.mark.parametrize("name", bundled_maps())
def test_at_twice_the_radius_every_bundled_map_runs_as_centralized(name):
    """Radio range 2r (plus a cell diagonal): trajectories, costs and goals equal
    lloyd(radius=r) to the bit and no cell is claimed twice at any step."""
    grid = gridcov.load_map(MAPS / name).largest_component()
    start = gridcov.start_positions(grid, 12, "random", seed=3)
    kw = dict(method="dijkstra", radius=1.5, iterations=12, max_speed=0.5)
    central = gridcov.lloyd(grid, start, **kw)
    with warnings.catch_warnings():
        warnings.simplefilter("error", GridcovWarning)      # no warning at the exact range
        team = distributed.run(grid, start, comm_range=exact_range(grid, 1.5), **kw)
    np.testing.assert_array_equal(team.positions, central.positions)
    np.testing.assert_array_equal(team.costs, central.costs)
    np.testing.assert_array_equal(team.goals, central.goals)
    assert (team.overlap_fraction == 0).all() and (team.mismatch_fraction == 0).all()
    assert team.settings["radius"] == 1.5


@pytest.mark.parametrize("name,centroid,speed", [("office.yaml", "geodesic", 0.5), ("maze.yaml", "geodesic", None),
                                                 ("u_passage.yaml", "projected", None)])
def test_every_robots_cell_is_its_limited_cell(name, centroid, speed):
    """Each robot's claimed cell and its distances are those of the centralized limited
    partition at every step, and its window is the square of 2r around it."""
    grid = gridcov.load_map(MAPS / name)
    phi = gridcov.density.gaussian_mixture(grid, [[3.0, 3.0]], sigma=2.0, baseline=0.1)
    start = gridcov.start_positions(grid, 9, "random", seed=3)
    r = 1.2
    kw = dict(method="dijkstra", density=phi, radius=r, iterations=15, centroid=centroid, max_speed=speed)
    central = gridcov.lloyd(grid, start, **kw)
    team = distributed.run(grid, start, comm_range=exact_range(grid, r), record=True, **kw)
    np.testing.assert_array_equal(team.positions, central.positions)
    side = 2 * (int(2 * r / grid.resolution) + 1) + 1
    assert team.window_cells.max() <= side * side
    for t, cells in enumerate(team.cells):
        part = geodesic_voronoi(grid, central.positions[t], density=phi, radius=r, method="dijkstra")
        for i, (region, distances) in enumerate(cells):
            np.testing.assert_array_equal(region.cells(), np.argwhere(part.labels == i))
            np.testing.assert_array_equal(distances, part.distance[part.labels == i])


def test_windows_follow_the_ball_not_the_map():
    """The same team and radius in the middle of a map four times as large: the same
    windows, the same work, the same moves."""
    small = gridcov.synthetic.empty_square(12.0, 0.05)
    large = gridcov.synthetic.empty_square(24.0, 0.05)
    start = gridcov.start_positions(small, 8, "random", seed=1) * 0.3 + 4.2     # within [4.2, 7.8]
    a = distributed.run(small, start, method="dijkstra", radius=1.0, comm_range=exact_range(small, 1.0), iterations=4)
    b = distributed.run(large, start + 6.0, method="dijkstra", radius=1.0, comm_range=exact_range(large, 1.0), iterations=4)
    np.testing.assert_array_equal(a.window_cells, b.window_cells)
    np.testing.assert_allclose(b.positions - 6.0, a.positions, atol=1e-12)
    assert (a.window_cells == 83 * 83).all()


def test_short_range_warns_once_and_overlap_is_measured():
    grid = gridcov.load_map(MAPS / "office.yaml")
    start = gridcov.start_positions(grid, 12, "random", seed=3)
    with pytest.warns(GridcovWarning) as caught:
        run = distributed.run(grid, start, method="dijkstra", radius=2.0, comm_range=2.5, iterations=20)
    assert len(caught) == 1
    assert "comm_range: 2.5 m is less than 4.071 m" in str(caught[0].message)
    assert "no longer exact" in str(caught[0].message)
    assert run.overlap_fraction.max() > 0.01           # measured: 0.067
    exact = distributed.run(grid, start, method="dijkstra", radius=2.0, comm_range=exact_range(grid, 2.0), iterations=20)
    assert (exact.overlap_fraction == 0).all()


def test_line_of_sight_hides_competitors_behind_walls():
    """A robot behind a wall can be within 2r along free paths: line-of-sight links at
    2r are not enough on a maze (one warning; overlap measured)."""
    grid = gridcov.load_map(MAPS / "maze.yaml")
    start = gridcov.start_positions(grid, 12, "random", seed=3)
    with pytest.warns(GridcovWarning, match="line-of-sight links do not hear it") as caught:
        run = distributed.run(grid, start, method="dijkstra", radius=1.5, comm_range=exact_range(grid, 1.5), link="line_of_sight",
                              iterations=12, max_speed=0.5)
    assert len(caught) == 1
    assert run.overlap_fraction.max() > 0.05           # measured: 0.198


# -- relaying positions (hops) -------------------------------------------------------------

def connecting_range(positions) -> float:
    """The shortest radio range under which the robots' graph is connected at every
    state of a run: the longest edge of each state's minimum spanning tree (scipy)."""
    from scipy.sparse.csgraph import minimum_spanning_tree

    return max(float(minimum_spanning_tree(np.hypot(*(p[:, None] - p[None]).transpose(2, 0, 1))).max())
               for p in positions)


@pytest.mark.parametrize("name,speed", [("office.yaml", 1.0), ("maze.yaml", None)])
def test_relaying_as_far_as_the_network_reaches_is_centralized_lloyd(name, speed):
    """hops=None on a graph that stays connected: every robot knows every position, and
    the run is gridcov.lloyd's to the bit, while hops=1 at that range is not."""
    grid = gridcov.load_map(MAPS / name)
    start = gridcov.start_positions(grid, 12, "random", seed=3)
    central = gridcov.lloyd(grid, start, method="dijkstra", iterations=30, max_speed=speed)
    reach = connecting_range(central.positions) * (1 + 1e-9)
    flood = distributed.run(grid, start, method="dijkstra", iterations=30, max_speed=speed, comm_range=reach, hops=None, record=True)
    np.testing.assert_array_equal(flood.positions, central.positions)
    np.testing.assert_array_equal(flood.costs, central.costs)
    assert distributed.verify_provenance(flood) == []
    assert (flood.overlap_fraction == 0).all()
    direct = distributed.run(grid, start, method="dijkstra", iterations=30, max_speed=speed, comm_range=reach)
    assert not np.array_equal(direct.positions, central.positions)
    assert direct.overlap_fraction.max() > 0


def test_k_hops_reach_k_robots_down_a_chain():
    """Robots 1 m apart in a row, radio range 1.5 m: with hops=k the first robot uses
    the positions of the k robots after it (k - 1 of them relayed), stamped with step 0."""
    grid = gridcov.synthetic.empty_square(10.0, 0.1)
    start = np.column_stack([np.arange(8) + 1.05, np.full(8, 5.05)])
    for hops, expected in ((1, {1}), (2, {1, 2}), (4, {1, 2, 3, 4}), (None, set(range(1, 8)))):
        run = distributed.run(grid, start, method="dijkstra", iterations=1, comm_range=1.5, hops=hops, record=True)
        used = {r[3] if r[2] == "position" else r[5][0] for r in run.provenance[0] if r[0] == 0 and
                "position" in r[2]}
        assert used == expected, hops
        assert distributed.verify_provenance(run) == []
        assert run.settings["hops"] == hops


def test_a_split_network_works_as_separate_teams():
    """Two groups out of each other's range: while they stay apart, each moves exactly as
    a centralized team of its own (hops=None: each knows its group, and only it)."""
    grid = gridcov.synthetic.empty_square(16.0, 0.1)
    rng = np.random.default_rng(2)
    a = rng.uniform([1.0, 1.0], [3.0, 3.0], (4, 2))
    b = rng.uniform([12.0, 12.0], [14.0, 14.0], (5, 2))
    kw = dict(method="dijkstra", iterations=10, max_speed=0.3, tol=0.0)
    team = distributed.run(grid, np.vstack([a, b]), comm_range=4.0, hops=None, **kw)
    alone_a, alone_b = gridcov.lloyd(grid, a, **kw), gridcov.lloyd(grid, b, **kw)
    apart = [np.hypot(*(p[:4, None] - p[None, 4:]).transpose(2, 0, 1)).min() > 4.0 for p in team.positions]
    assert all(apart)                       # the groups never came within range
    np.testing.assert_array_equal(team.positions[:, :4], alone_a.positions)
    np.testing.assert_array_equal(team.positions[:, 4:], alone_b.positions)
    assert team.overlap_fraction.min() > 0.9          # each group claims the whole map


def test_relayed_positions_with_loss_and_delay_keep_their_step():
    """With delays a relayed position arrives late; what a robot used is what was said,
    sender and stamp included (the provenance check), and the run still works."""
    grid = gridcov.load_map(MAPS / "office.yaml")
    start = gridcov.start_positions(grid, 10, "random", seed=4)
    with pytest.warns(GridcovWarning, match="hear no other robot at the start"):   # issue 18's lonely-radio guard
        run = distributed.run(grid, start, method="dijkstra", iterations=15, max_speed=0.5, comm_range=4.0, hops=3, loss=0.2,
                              delay=(0, 2), seed=1, record=True)
    assert distributed.verify_provenance(run) == []
    relayed = [r for records in run.provenance.values() for r in records if r[2] == "relayed position"]
    assert relayed
    stale = [d for d in run.deliveries.values() if d.sent[0] < d.delivered[0]]
    assert stale and run.messages["lost"].sum() > 0


def test_relay_in_processes_equals_in_process():
    grid = gridcov.load_map(MAPS / "u_passage.yaml")
    start = gridcov.start_positions(grid, 4, "random", seed=1)
    kw = dict(method="dijkstra", iterations=6, max_speed=0.5, comm_range=3.0, hops=2, radius=1.0, delay=(0, 1), seed=2, record=True)
    here = distributed.run(grid, start, **kw)
    apart = distributed.run(grid, start, processes=True, **kw)
    np.testing.assert_array_equal(apart.positions, here.positions)
    assert apart.provenance == here.provenance


@pytest.mark.parametrize("hops,shown", [(0, "0"), (-2, "-2"), (1.5, "1.5"), (True, "True"), ("2", "'2'")])
def test_bad_hops(hops, shown):
    grid = gridcov.synthetic.empty_square(4.0, 0.1)
    with pytest.raises(gridcov.InputError) as caught:
        distributed.run(grid, [[1.0, 1.0], [3.0, 3.0]], hops=hops)
    assert str(caught.value) == f"hops: expected an integer >= 1, or None (as far as the network reaches), got {shown}"


def test_the_example_runs(capsys):
    """examples/distributed_ranges.py, briefly: it prints every mode and the ascent line."""
    import runpy

    example = runpy.run_path(str(MAPS.parent / "examples" / "distributed_ranges.py"), run_name="example")
    # at 3 m one of the 4 robots hears nobody: the example shows what that does, and says so
    with pytest.warns(GridcovWarning, match="hear no other robot"):
        assert example["main"](["--robots", "4", "--iterations", "5", "--range", "3"]) == 0
    out = capsys.readouterr().out
    for words in ("direct (hears 3 m only)", "relayed (hops=None", "range-limited (r = 1.46 m)",
                  "to the bit: True", "detection value"):
        assert words in out
