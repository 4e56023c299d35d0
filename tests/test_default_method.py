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
from gridcov.scenario import MotionSpec, Scenario

from naive import anyangle_oracle, motion_graph


def test_the_default_is_anyangle():
    assert choices.DEFAULT_METHOD == "anyangle"


@pytest.mark.parametrize("func", [gridcov.lloyd, gridcov.Coverage, gridcov.geodesic_voronoi, gridcov.deploy,
                                  plan_deployment, gridcov.assign_goals, shortest_path,
                                  distributed.run])
def test_library_entry_points_default_to_anyangle(func):
    assert inspect.signature(func).parameters["method"].default == "anyangle"


def test_scenario_cli_and_ros_default_to_anyangle():
    assert MotionSpec().method == "anyangle"
    assert Scenario.for_map("maps/office.yaml").motion.method == "anyangle"
    for command in (partition_command, ros_command):
        (option,) = [p for p in command.params if p.name == "method"]
        assert option.default == "anyangle", command.name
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


def test_detection_names_dijkstra_in_its_error(walled):
    with pytest.raises(gridcov.InputError, match='pass method="dijkstra"'):
        gridcov.lloyd(walled, START, objective="detection", sensing=gridcov.Sensing(1.0))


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
