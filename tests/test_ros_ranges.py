"""The coverage node's range-limited cells (--radius) and detection objective (--objective)."""

from __future__ import annotations


import numpy as np
import pytest

import gridcov
from gridcov.cli import main
from gridcov.ros.controller import CoverageLaw

from ros_fleet import FakeFleet
from ros_support import Spinner, ros_env, wait_for  # noqa: F401  (ros_env is a fixture)
from test_ros_node import PAPER_SQUARE, names, start_node, stop_node


def test_the_law_passes_radius_and_objective_to_the_controller():
    grid = gridcov.load_map(PAPER_SQUARE)
    pos = gridcov.start_positions(grid, 8, "random", seed=2)
    got = CoverageLaw(extra={"radius": 1.2}).evaluate(grid, None, pos)
    team = gridcov.Coverage(grid, pos, radius=1.2)
    np.testing.assert_array_equal(got.goals, team.goals())
    assert got.partition.radius.tolist() == [1.2] * 8 and got.cost == team.partition.cost
    sensing = gridcov.Sensing(1.0, "none")
    law = CoverageLaw(method="dijkstra", sensing=sensing, extra={"objective": "detection"})
    spreading = law.evaluate(grid, None, pos)
    np.testing.assert_array_equal(spreading.goals, gridcov.Coverage(grid, pos, method="dijkstra").goals())
    ascent = gridcov.Coverage(grid, pos, sensing=sensing, objective="detection", method="dijkstra")
    ascent.next_stage()
    np.testing.assert_array_equal(law.evaluate(grid, None, pos, ascending=True).goals, ascent.goals())


@pytest.mark.parametrize("args,message", [
    (["--radius", "-1"], "Invalid value for '--radius': expected a number > 0 in metres, got -1.0"),
    (["--objective", "detection"], "--objective detection needs --sensing-radius, --method dijkstra (or no --method) "
                                   "and no --radius"),
    (["--objective", "detection", "--sensing-radius", "1", "--radius", "2"], "and no --radius"),
    (["--objective", "best"], "Invalid value for '--objective'"),
])
def test_bad_options_are_one_line(args, message, capsys):
    assert main(["ros", "--robots", "a", *args]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1, err


def test_a_fleet_settles_in_range_limited_cells(ros_env, tmp_path):
    """--radius on the node: the fleet settles and the node's cost is H_r at its poses."""
    grid = gridcov.load_map(PAPER_SQUARE)
    start = gridcov.start_positions(grid, 6, "random", seed=1)
    log = tmp_path / "node.log"
    proc = start_node("--robots", ",".join(names(6)), "--map", PAPER_SQUARE, "--rate", 5, "--radius", 1.5, log=log)
    spin = Spinner(ros_env)
    try:
        from std_msgs.msg import String
        import json

        fleet = FakeFleet(names(6), start, context=spin.context)
        spin.add(fleet.node)
        seen = []
        fleet.node.create_subscription(String, "/gridcov/status", lambda m: seen.append(json.loads(m.data)), 10)
        spin.start()
        settled = wait_for(lambda: seen[-1] if seen and seen[-1]["settled"] else None, 120, "the fleet to settle")
    except BaseException:
        spin.close()
        stop_node(proc, log, check=False)
        raise
    spin.close()
    stop_node(proc, log)
    at = np.array(settled["positions"])
    assert settled["cost"] == pytest.approx(gridcov.geodesic_voronoi(grid, at, radius=1.5).cost, rel=1e-9)
    assert settled["cost"] != pytest.approx(gridcov.geodesic_voronoi(grid, at).cost, rel=1e-3)
