"""One default method across the library: the exact any-angle engine, named once in
gridcov.choices.DEFAULT_METHOD; method="dijkstra", named, still gives the grid metric."""
import inspect

import numpy as np
import pytest
from scipy.sparse.csgraph import dijkstra as scipy_dijkstra

import gridcov
from gridcov import GridMap, choices, distributed
from gridcov.cli.partition import partition as partition_command
from gridcov.assignment import shortest_path
from gridcov.deployment import plan_deployment
from gridcov.cli.ros import ros as ros_command
from gridcov.distributed import AgentSettings
from gridcov.ros.controller import CoverageLaw
from gridcov.ros.settings import NodeSettings
from gridcov.scenario import MotionSpec, Scenario, ScenarioError

from naive import anyangle_oracle, motion_graph


def test_the_default_is_anyangle():
    assert choices.DEFAULT_METHOD == "anyangle"


@pytest.mark.parametrize("func", [gridcov.geodesic_voronoi, gridcov.deploy, plan_deployment, gridcov.assign_goals,
                                  shortest_path])
def test_library_entry_points_default_to_anyangle(func):
    assert inspect.signature(func).parameters["method"].default == "anyangle"


@pytest.mark.parametrize("func", [gridcov.lloyd, gridcov.Coverage, distributed.run])
def test_runs_with_dijkstra_only_options_leave_the_method_to_them(func):
    """The runs that take the detection objective (or distributed range-limited cells),
    which exist on Dijkstra cells only: method=None, the default for everything else."""
    assert inspect.signature(func).parameters["method"].default is None
    assert choices.method_for(None) == "anyangle"
    assert choices.method_for(None, "detection") == "dijkstra"
    assert choices.method_for(None, distributed_radius=[1.0, 2.0]) == "dijkstra"
    assert choices.method_for("fmm", "detection") == "fmm"       # named: as named (and refused later)


def test_scenario_cli_and_ros_default_to_anyangle():
    assert MotionSpec().method == "anyangle"
    assert Scenario.for_map("maps/office.yaml").motion.method == "anyangle"
    (option,) = [p for p in partition_command.params if p.name == "method"]
    assert option.default == "anyangle"
    (option,) = [p for p in ros_command.params if p.name == "method"]
    assert option.default is None           # resolved with --objective (see test_detection)
    assert CoverageLaw().method == "anyangle"
    assert AgentSettings.__dataclass_fields__["method"].default == "anyangle"     # gridcov ros agent
    assert NodeSettings.__dataclass_fields__["method"].default == "anyangle"


@pytest.fixture
def walled():
    free = np.ones((14, 18), bool)
    free[3:12, 8] = False           # a wall with gaps at both ends
    free[6, 2:6] = False
    return GridMap(free, resolution=0.1)


START = [(0.15, 0.2), (0.3, 1.1), (1.5, 0.25), (1.6, 1.2)]


def test_default_lloyd_is_the_anyangle_run_with_exact_distances(walled):
    run = gridcov.lloyd(walled, START, max_speed=0.3)
    same = gridcov.lloyd(walled, START, max_speed=0.3, method="anyangle")
    assert run.partition.method == "anyangle"
    assert np.array_equal(run.positions, same.positions) and np.array_equal(run.costs, same.costs)
    want, _ = anyangle_oracle(walled.free, walled.world_to_grid(run.positions[-1]))
    want = want[walled.free]
    got = run.partition.distance[walled.free] / walled.resolution
    far = want > 2.0
    assert np.abs(got[far] - want[far]).max() <= 1e-6 * want[far].max()


def test_named_dijkstra_still_runs_the_grid_metric(walled):
    run = gridcov.lloyd(walled, START, max_speed=0.3, method="dijkstra")
    assert run.partition.method == "dijkstra"
    cells = walled.world_to_cell(run.positions[-1])
    free = walled.free
    dist = scipy_dijkstra(motion_graph(free, walled.resolution),
                          indices=cells[:, 0] * free.shape[1] + cells[:, 1], min_only=True)
    want = dist.reshape(free.shape)[free]
    assert np.allclose(run.partition.distance[free], want, rtol=0, atol=1e-12)
    part = gridcov.geodesic_voronoi(walled, run.positions[-1], method="dijkstra")
    assert np.array_equal(part.labels, run.partition.labels)
    default = gridcov.lloyd(walled, START, max_speed=0.3)
    assert not np.array_equal(default.partition.distance, run.partition.distance)


def test_detection_without_a_method_runs_on_dijkstra_cells(walled):
    """The detection objective exists on Dijkstra cells only: left to the default, a run
    takes them (centralized and distributed alike) instead of failing."""
    kw = dict(objective="detection", sensing=gridcov.Sensing(0.5, "none"), max_speed=0.3, iterations=30)
    named = gridcov.lloyd(walled, START, method="dijkstra", **kw)
    run = gridcov.lloyd(walled, START, **kw)
    assert run.settings["method"] == "dijkstra" and run.partition.method == "dijkstra"
    assert np.array_equal(run.positions, named.positions) and np.array_equal(run.detection, named.detection)
    assert run.stage_steps == named.stage_steps and len(run.stage_steps) == 1     # it did ascend
    team = distributed.run(walled, START, **kw)
    assert team.settings["method"] == "dijkstra"
    np.testing.assert_array_equal(team.positions, named.positions)


def test_distributed_range_limited_cells_without_a_method_are_dijkstras(walled):
    kw = dict(radius=0.6, max_speed=0.3, iterations=12)
    team = distributed.run(walled, START, **kw)
    assert team.settings["method"] == "dijkstra"
    named = distributed.run(walled, START, method="dijkstra", **kw)
    np.testing.assert_array_equal(team.positions, named.positions)
    assert gridcov.lloyd(walled, START, **kw).settings["method"] == "anyangle"   # centralized: exact cut cells


@pytest.mark.parametrize("run, kwargs, text", [
    (gridcov.lloyd, dict(objective="detection", sensing=gridcov.Sensing(1.0)),
     'method: objective="detection" runs on Dijkstra cells; pass method="dijkstra" or leave method out, '
     'got \'anyangle\''),
    (distributed.run, dict(objective="detection", sensing=gridcov.Sensing(1.0)),
     'method: objective="detection" runs on Dijkstra cells; pass method="dijkstra" or leave method out, '
     'got \'anyangle\''),
    (distributed.run, dict(radius=1.0),
     'method: range-limited distributed cells (radius=) are Dijkstra\'s; pass method="dijkstra" or leave method '
     'out, got \'anyangle\''),
])
def test_anyangle_named_for_a_dijkstra_only_option_is_one_line(walled, run, kwargs, text):
    with pytest.raises(gridcov.InputError) as caught:
        run(walled, START, method="anyangle", **kwargs)
    assert str(caught.value) == text


def test_scenarios_and_the_cli_give_detection_dijkstra_cells(tmp_path, capsys):
    from conftest import run_cli

    sensing = {"radius": 0.5, "falloff": "none"}
    s = Scenario.for_map("maps/u_passage.yaml", motion={"objective": "detection"}, sensing=sensing)
    assert s.motion.method == "dijkstra"
    assert Scenario.from_dict(s.to_dict()) == s
    plain = Scenario.for_map("maps/u_passage.yaml", sensing=sensing)
    assert plain.motion.method == "anyangle"
    assert plain.with_overrides({"motion.objective": "detection"}).motion.method == "dijkstra"
    with pytest.raises(ScenarioError):         # a method named is kept, and refused
        plain.with_overrides({"motion.method": "fmm"}).with_overrides({"motion.objective": "detection"})
    with pytest.raises(ScenarioError, match=r'method = "dijkstra" \(or no method\)'):
        Scenario.for_map("maps/u_passage.yaml", motion={"objective": "detection", "method": "anyangle"},
                         sensing=sensing)
    status, captured = run_cli(["run", "maps/u_passage.yaml", "--robots", 3, "--iterations", 8, "--objective",
                                "detection", "--sensing-radius", 0.5, "--out", tmp_path / "run", "--quiet"], capsys)
    assert status == 0, captured.err
    import json

    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["scenario"]["motion"]["method"] == "dijkstra"
    status, captured = run_cli(["ros", "--robots", "a,b", "--objective", "detection", "--sensing-radius", 1,
                                "--method", "anyangle"], capsys)
    assert status == 2
    assert "--objective detection needs --sensing-radius, --method dijkstra (or no --method)" in captured.err


def test_an_anyangle_site_on_an_obstacle_edge_is_in_free_space(walled):
    """Exact paths run along obstacle edges, so a robot may stop on one (it did on
    Willow): the any-angle engine takes the free cell beside it, while Dijkstra keeps
    its rule (a point on a shared edge is in the cell above it: here the wall)."""
    grid = GridMap(walled.free, resolution=0.125)        # edges exact in binary
    on_edge = grid.cell_to_world([[6, 3]])[0] - [0.0, 0.0625]    # bottom edge of wall cell (6, 3)
    assert grid.world_to_cell([on_edge]).tolist() == [[6, 3]] and not grid.free[6, 3]
    part = gridcov.geodesic_voronoi(grid, [on_edge, (1.5, 1.2)])
    assert part.site_cells[0].tolist() == [7, 3] and grid.free[7, 3]
    assert np.array_equal(part.sites[0], on_edge)       # not moved
    with pytest.raises(gridcov.SiteError, match="lies on an obstacle"):
        gridcov.geodesic_voronoi(grid, grid.cell_to_world([[6, 3]]))      # inside the wall: still an error
    with pytest.raises(gridcov.SiteError, match="lies on an obstacle"):
        gridcov.geodesic_voronoi(grid, [on_edge], method="dijkstra")
    # a team starts (or a run resumes) from there too: a balanced office run stopped a robot
    # on a wall's edge at step 4, and its resume was refused
    team = gridcov.Coverage(grid, [on_edge, (1.5, 1.2)], max_speed=0.2)
    assert np.array_equal(team.positions[0], on_edge) and (team.step().partition.mass > 0).all()
    assert gridcov.assign_goals(grid, [on_edge, (1.5, 1.2)], [(0.3, 0.3), (1.9, 1.5)]).goal_of_robot.tolist() == [0, 1]
    with pytest.raises(gridcov.SiteError, match=r"^start\[0\] at .* lies on an obstacle"):
        gridcov.Coverage(grid, [on_edge, (1.5, 1.2)], method="dijkstra")
