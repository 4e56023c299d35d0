"""The result objects as a Python user meets them: short reprs with sizes, cost and how the
run ended; no element-wise equality on arrays; attributes documented where help() shows
them; pictures from plot() and in a notebook."""

import pydoc

import numpy as np
import pytest
from matplotlib.figure import Figure

import gridcov
from gridcov.assignment import Assignment
from gridcov.deployment import Deployment
from gridcov.distributed import run as distributed_run
from gridcov.distributed.runner import DistributedRun
from gridcov.runner import RunResult
from gridcov.stepping import Step


@pytest.fixture(scope="module")
def office():
    grid = gridcov.synthetic.office(resolution=0.1)
    run = gridcov.lloyd(grid, "random", robots=6, seed=1, max_speed=1.0)
    return grid, run


def short(text: str) -> bool:
    return text.count("\n") <= 2 and len(text) < 400


def test_runs_say_their_size_cost_and_how_they_ended(office):
    grid, run = office
    text = repr(run)
    assert short(text)
    assert text.startswith(f"CoverageRun(6 robots, map {grid.shape[0]}x{grid.shape[1]}, {run.steps} steps of 1 s, "
                           f"{run.stop_words};")
    assert f"H {run.initial_cost:.4g} -> {run.final_cost:.4g}, lowest {run.best_cost:.4g} at step {run.best_step}" in text
    assert run.stop_words == f"settled at step {run.converged_step}"
    dist = distributed_run(grid, run.positions[0], comm_range=100.0, iterations=3)
    assert short(repr(dist)) and repr(dist).startswith("DistributedRun(6 robots") and "alive at the end" in repr(dist)


def test_the_other_results_are_one_or_two_lines(office):
    grid, run = office
    team = gridcov.Coverage(grid, run.positions[0], max_speed=0.5)
    step = team.step()
    found = gridcov.deploy(grid, robots=6, starts=1, budget_steps=60)
    trips = gridcov.assign_goals(grid, run.positions[0], found.positions)
    texts = {
        "Coverage": (repr(team), "Coverage(6 robots, map 120x200, at step 1; method='anyangle', centroid='projected', "
                                 "max_speed 0.5 m/s, dt 1 s)"),
        "Step": (repr(step), f"Step(0: 6 robots, H = {step.cost:.4g}, moved up to {step.moved.max():.3g} m)"),
        "Deployment": (repr(found), f"Deployment(6 robots, H = {found.cost:.4g} from the {found.start} start after "
                                    f"{found.relocations} relocations; {found.steps_used} Lloyd steps in "
                                    f"{found.seconds:.2g} s)"),
        "Assignment": (repr(trips), f"Assignment(6 robots to their goals, objective 'total': {trips.total:.4g} m in "
                                    f"all, the longest trip {trips.longest:.4g} m)"),
    }
    for name, (got, expected) in texts.items():
        assert got == expected, name


def test_run_result_repr(tmp_path):
    from gridcov.runner import run_scenario
    from gridcov.scenario import Scenario

    grid = gridcov.synthetic.office(resolution=0.2)
    gridcov.save_map(grid, tmp_path / "office.yaml")
    result = run_scenario(Scenario.for_map(tmp_path / "office.yaml", robots={"count": 3},
                                           motion={"iterations": 3}, output={"animation": False}), tmp_path / "run")
    text = repr(result)
    assert short(text) and text.startswith(f"RunResult({tmp_path / 'run'}: complete, ")
    assert "CoverageRun(3 robots" in text


def test_results_with_arrays_compare_by_identity(office):
    grid, run = office
    again = gridcov.lloyd(grid, "random", robots=6, seed=1, max_speed=1.0)
    assert run == run and run != again              # no "truth value of an array is ambiguous"
    np.testing.assert_array_equal(run.positions, again.positions)


@pytest.mark.parametrize("cls, names", [
    (gridcov.CoverageRun, ["positions", "costs", "goals", "moved", "paths", "converged_step", "stop_reason", "cycle"]),
    (Deployment, ["positions", "cost", "start", "history", "steps_used", "relocations"]),
    (Assignment, ["goal_of_robot", "distance", "total", "longest", "paths", "objective"]),
    (Step, ["index", "positions", "goals", "new_positions", "moved", "paths", "partition", "cost"]),
    (DistributedRun, ["alive", "messages", "window_cells", "overlap_fraction"]),
    (RunResult, ["out_dir", "summary", "coverage"]),
])
def test_help_lists_every_attribute(cls, names):
    text = pydoc.render_doc(cls, renderer=pydoc.plaintext)
    section = text[text.index("Attributes"):]
    for name in names:
        assert f"\n |  {name}" in section or f"\n |  {name}," in section or f", {name}" in section, name


def test_pictures_from_plot_and_in_a_notebook(office):
    grid, run = office
    fig = run.partition.plot()
    assert isinstance(fig, Figure) and fig.axes[0].get_xlabel() == "x (m)"
    fig = run.plot()
    assert isinstance(fig, Figure) and run.stop_words in fig.axes[0].get_title()
    png = run.partition._repr_png_()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
