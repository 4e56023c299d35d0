"""`gridcov run --deploy`: plan a near-optimal deployment, assign, drive there."""

import json

import numpy as np
import pytest

import gridcov
from gridcov.cli import main
from gridcov.deployment import Drive, drive, plan_deployment
from gridcov.runner import RunInterrupted, resume_run, run_scenario
from gridcov.scenario import Scenario

from conftest import interrupt_at, shown_colours
from naive import polyline_is_free
from worlds import u_world


@pytest.fixture(scope="module")
def deployed(tmp_path_factory):
    folder = tmp_path_factory.mktemp("deploy")
    path = u_world(folder, speck=False)
    out = folder / "run"
    code = main(["run", str(path), "--robots", "12", "--start", "corner", "--deploy", "--max-speed", "0.5",
                 "--out", str(out), "--quiet", "--no-animation"])
    assert code == 0
    return path, out, json.loads((out / "summary.json").read_text())


def test_deploy_run_drives_to_the_planned_goals(deployed):
    path, out, summary = deployed
    grid = gridcov.load_map(path)
    plan = summary["inputs"]["deploy"]
    found, assignment = plan_deployment(grid, np.array(summary["start"]))      # the defaults, as the run
    assert plan["cost"] == pytest.approx(found.cost, rel=1e-12)
    assert plan["cost"] < plan["start_cost"]
    positions = np.load(out / "trajectory" / "positions.npy")
    goals = np.array(plan["positions"])[plan["goal_of_robot"]]
    np.testing.assert_allclose(positions[-1], goals)                 # every robot ended at its goal
    assert summary["final_cost"] == pytest.approx(plan["cost"], rel=1e-12)
    steps = np.hypot(*np.diff(positions, axis=0).T).T
    assert (steps <= 0.5 + 1e-9).all()                               # never faster than top speed
    with np.load(out / "deploy.npz") as z:
        cuts = z["path_offsets"]
        for i in range(12):
            assert polyline_is_free(grid, z["path_points"][cuts[i]:cuts[i + 1]])
    assert summary["status"] == "complete" and summary["converged"]
    assert shown_colours(out / "partition.png") >= 4 and shown_colours(out / "cost.png") >= 3


def test_deploy_run_resumes_exactly(deployed, tmp_path):
    path, out, summary = deployed
    scenario = Scenario.for_map(path, robots={"count": 12, "start": "corner"},
                                motion={"max_speed": 0.5}, deploy={}, output={"animation": False})

    with pytest.raises(RunInterrupted):
        run_scenario(scenario, tmp_path / "r", progress=interrupt_at(3))
    resumed = resume_run(tmp_path / "r")
    np.testing.assert_array_equal(resumed.coverage.positions, np.load(out / "trajectory" / "positions.npy"))


def test_drive_is_a_controller():
    grid = gridcov.synthetic.u_passage(0.1)
    start = np.array([[1.0, 4.0], [9.0, 0.5]])
    goals = np.array([[9.0, 4.0], [1.0, 0.5]])
    paths = gridcov.assign_goals(grid, start, goals).paths
    team = Drive(grid, goals, paths, max_speed=1.0)
    track = drive(paths, 1.0)
    for t in range(len(track) - 1):
        np.testing.assert_array_equal(team.positions, track[t])
        step = team.step()
        assert (step.moved <= 1.0 + 1e-12).all() and step.cost == step.partition.cost
    assert not team.step().moved.any()
    again = Drive(grid, goals, paths, max_speed=1.0, positions=track[4])
    assert again.index == 4


def test_assign_needs_deploy(deployed, capsys):
    path, _, _ = deployed
    assert main(["run", str(path), "--assign", "longest", "--out", "x"]) == 2
    assert "--assign goes with --deploy" in capsys.readouterr().err
