"""Robots that differ and moving densities in scenario files, and gridcov run with them."""

from __future__ import annotations

import csv
import re
import json

import numpy as np
import pytest

import gridcov
from gridcov.runner import RunInterrupted, resume_run, run_scenario
from gridcov.scenario import Scenario, ScenarioError, TeamSpec, load_scenario

from conftest import MAPS, interrupt_at

OFFICE = MAPS / "office.yaml"


def team_scenario(**sections):
    robots = {"start": "random", "seed": 1, "cells": "power", "balance": True,
              "team": [{"name": "scout", "count": 4, "max_speed": 2.0}, {"name": "cart", "count": 8}]}
    robots.update(sections.pop("robots", {}))
    data = {"map": {"path": str(OFFICE)}, "robots": robots,
            "motion": {"iterations": 60, "max_speed": 1.0, **sections.pop("motion", {})},
            "output": {"animation": False, "snapshots": []}, **sections}
    return Scenario.from_dict(data, source="t.toml")


def test_a_team_of_groups_counts_and_lists_its_robots():
    s = team_scenario()
    assert s.robots.count == 12
    assert s.robots.team == (TeamSpec(count=4, name="scout", max_speed=2.0), TeamSpec(count=8, name="cart"))
    arrays = s.team_arrays()
    assert arrays["max_speed"] == [2.0] * 4 + [1.0] * 8
    assert arrays["capacity"] == [2.0] * 4 + [1.0] * 8
    assert arrays["names"] == ["scout"] * 4 + ["cart"] * 8
    assert arrays["weights"] is None
    again = Scenario.from_dict(json.loads(json.dumps(s.to_dict())), source="again")
    assert again == s


def test_one_entry_per_robot_with_weights_and_capacities():
    s = team_scenario(robots={"cells": "multiplicative", "balance": False, "team": [
        {"weight": 1.5}, {"weight": 0.5, "max_speed": 0.5}, {"capacity": 3.0}]})
    arrays = s.team_arrays()
    assert s.robots.count == 3
    assert arrays["weights"] == [1.5, 0.5, 1.0] and arrays["capacity"] is None
    assert arrays["max_speed"] == [1.0, 0.5, 1.0]


def test_the_bundled_examples_load():
    het = load_scenario(gridcov_root() / "examples" / "heterogeneous_office.toml")
    assert het.robots.count == 12 and het.robots.cells == "power" and het.robots.balance
    moving = load_scenario(gridcov_root() / "examples" / "moving_hotspot.toml")
    assert moving.density.kind == "moving_gaussian" and moving.motion.feedforward == "tvd-d1"


def gridcov_root():
    from pathlib import Path

    return Path(gridcov.__file__).resolve().parent.parent


@pytest.mark.parametrize("robots, message", [
    ({"team": [{"count": 2}, {"count": 0}]}, r"\[robots\] team\[1\] count: expected an integer >= 1, got 0$"),
    ({"team": [{"max_speed": -1.0}]}, r"\[robots\] team\[0\] max_speed: expected a number > 0, got -1.0$"),
    ({"team": [{"speed": 1.0}]}, r"\[robots\] team\[0\]: expected keys among count, name, max_speed, weight, "
                                 r"capacity, sensing_radius, got 'speed'$"),
    ({"team": [{"weight": float("nan")}]}, r"\[robots\] team\[0\] weight: expected a finite number, got nan$"),
    ({"team": "scouts"}, r"\[robots\] team: expected a list of \[\[robots.team\]\] tables, got 'scouts'$"),
    ({"count": 5}, r"\[robots\] count: 5 robots but \[\[robots.team\]\] lists 12$"),
    ({"cells": "plain", "balance": False, "team": [{"weight": 2.0}]},
     r"\[robots\] team\[0\] weight: weights need weighted cells"),
    ({"cells": "plain"}, r"\[robots\] balance: balancing adapts the cells' weights"),
    ({"cells": "multiplicative", "balance": False, "team": [{"weight": 0.0}]},
     r"\[robots\] team\[0\] weight: expected a number > 0 for cells = \"multiplicative\", got 0$"),
    ({"cells": "hexagonal"}, r"\[robots\] cells: expected one of \"plain\", \"power\", \"multiplicative\""),
    ({"team": [{"count": 12, "sensing_radius": 2.0}]},
     r"\[robots\] team\[0\] sensing_radius: needs a \[sensing\] section"),
    ({"team": [{"count": 12, "sensing_radius": 0.0}]},
     r"\[robots\] team\[0\] sensing_radius: expected a number > 0, got 0.0$"),
])
def test_bad_team_tables_are_answered_in_one_line(robots, message):
    with pytest.raises(ScenarioError, match=r"^t\.toml: " + message) as info:
        team_scenario(robots=robots)
    assert "\n" not in str(info.value)


def test_team_entries_sense_to_their_own_radii():
    robots = {"team": [{"name": "scout", "count": 4, "max_speed": 2.0, "sensing_radius": 3.0},
                       {"name": "cart", "count": 8}]}
    scenario = team_scenario(robots=robots, sensing={"radius": 1.5, "falloff": "none"})
    assert scenario.team_arrays()["sensing_radius"] == [3.0] * 4 + [1.5] * 8
    inputs = gridcov.runner.inputs.prepare(scenario)
    assert inputs.sensing.radius == (3.0,) * 4 + (1.5,) * 8
    assert Scenario.from_dict(scenario.to_dict(), source="again").robots.team == scenario.robots.team
    assert team_scenario(sensing={"radius": 1.5}).team_arrays()["sensing_radius"] is None


def test_balancing_without_a_top_speed_needs_capacities():
    with pytest.raises(ScenarioError, match=r"team\[1\] capacity: balancing needs each robot's capacity"):
        team_scenario(motion={"max_speed": "unlimited"})


@pytest.mark.parametrize("density, message", [
    ({"kind": "moving_gaussian", "sigma": 1.0}, r"\[density\] paths: missing"),
    ({"kind": "moving_gaussian", "paths": [[[1, 5], [19, 5]]]}, r"\[density\] sigma: give exactly one of"),
    ({"kind": "moving_gaussian", "paths": [[[1, 5], [19, 5]]], "sigma": 1.0, "speed": [1.0, 2.0]},
     r"\[density\] speed: expected one value per path \(1\), got 2$"),
    ({"kind": "moving_gaussian", "paths": [[1, 5]], "sigma": 1.0},
     r"\[density\] paths: expected a list of paths, each a list of \[x, y\] pairs"),
    ({"kind": "moving_gaussian", "paths": [[[1, 5]]], "sigma": 1.0, "mode": "wrap"},
     r"\[density\] mode: expected one of \"stop\", \"loop\", \"bounce\""),
    ({"kind": "frames", "frames": ["a.npy", "b.npy"], "times": [0.0]},
     r"\[density\] times: expected one time per frame \(2\), got 1$"),
    ({"kind": "frames", "frames": ["a.npy", "b.npy"], "times": [5.0, 1.0]},
     r"\[density\] times: expected a list of strictly increasing times in seconds, got \[5.0, 1.0\]$"),
    ({"kind": "frames", "times": [0.0]}, r"\[density\] frames: missing"),
    ({"kind": "gaussian", "means": [[1, 1]], "sigma": 1.0, "speed": 2.0},
     r"\[density\] speed: not used with kind = \"gaussian\""),
])
def test_bad_moving_densities_in_a_scenario(density, message):
    with pytest.raises(ScenarioError, match=r"^t\.toml: " + message):
        Scenario.from_dict({"map": {"path": str(OFFICE)}, "density": density}, source="t.toml")


@pytest.fixture(scope="module")
def balanced_run(tmp_path_factory):
    scenario = team_scenario()
    return scenario, run_scenario(scenario, tmp_path_factory.mktemp("team") / "run")


def test_gridcov_run_balances_a_team(balanced_run):
    scenario, result = balanced_run
    s = result.summary
    assert s["converged"] and s["balanced_step"] is not None and s["balance_error"] <= 0.01
    assert s["targets"] == pytest.approx([0.125] * 4 + [0.0625] * 8)
    with open(result.out_dir / "shares.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 12 * (s["steps"] + 1)
    assert [float(r["share"]) for r in rows[-12:]] == pytest.approx(s["final_shares"])
    moved = result.coverage.moved
    assert (moved[:, :4] <= 2.0 + 1e-9).all() and (moved[:, 4:] <= 1.0 + 1e-9).all()
    assert moved[:, :4].max() > 1.0 + 1e-6      # the scouts use their speed


def test_an_interrupted_balancing_run_resumes_exactly(balanced_run, tmp_path):
    scenario, full = balanced_run

    with pytest.raises(RunInterrupted):
        run_scenario(scenario, tmp_path / "part", progress=interrupt_at(4))
    resumed = resume_run(tmp_path / "part")
    np.testing.assert_array_equal(resumed.coverage.positions, full.coverage.positions)
    np.testing.assert_array_equal(resumed.coverage.weights, full.coverage.weights)
    assert resumed.summary["converged_step"] == full.summary["converged_step"]
    assert (tmp_path / "part" / "shares.csv").read_bytes() == (full.out_dir / "shares.csv").read_bytes()


def test_gridcov_run_with_density_frames(tmp_path):
    grid = gridcov.load_map(OFFICE).largest_component()
    x, y = np.meshgrid(*grid.cell_centres())
    files = []
    for k, cx in enumerate((3.0, 10.0, 17.0)):
        np.save(tmp_path / f"f{k}.npy", np.exp(-((x - cx) ** 2 + (y - 5.0) ** 2) / 4.0) + 0.01)
        files.append(str(tmp_path / f"f{k}.npy"))
    scenario = Scenario.from_dict({
        "map": {"path": str(OFFICE)}, "density": {"kind": "frames", "frames": files, "times": [0, 10, 20]},
        "robots": {"count": 4, "seed": 3}, "motion": {"iterations": 25},
        "output": {"animation": False, "snapshots": []}}, source="frames.toml")
    result = run_scenario(scenario, tmp_path / "run")
    frames = gridcov.moving.DensityFrames([np.load(f) for f in files], [0, 10, 20])
    team = gridcov.Coverage(grid, result.coverage.positions[0], density=frames, max_speed=1.0)
    for _ in team.iter_steps(25):
        pass
    np.testing.assert_array_equal(result.coverage.positions, team.last_record.positions)

    with pytest.raises(RunInterrupted):
        run_scenario(scenario, tmp_path / "part", progress=interrupt_at(12))
    np.testing.assert_array_equal(resume_run(tmp_path / "part").coverage.positions, result.coverage.positions)


@pytest.mark.parametrize("frame, message", [
    (np.ones((3, 3)), r"frames\[1\] \S+b\.npy: density \(shape \(3, 3\)\) must have the same shape as the map"),
    ("nan", r"frames\[1\] \S+b\.npy: density: expected finite values, got nan at cell \(row 5, col 5\)"),
    ("negative", r"frames\[1\] \S+b\.npy: density: expected non-negative values, got -1 at cell"),
    ("text", r"frames\[1\]: \S+b\.npy is not a readable \.npy array"),
])
def test_gridcov_run_names_a_bad_density_frame_in_one_line(tmp_path, capsys, frame, message):
    from gridcov.cli import main

    shape = gridcov.load_map(OFFICE).shape
    np.save(tmp_path / "a.npy", np.ones(shape))
    if isinstance(frame, str) and frame == "text":
        (tmp_path / "b.npy").write_text("not an array")
    else:
        bad = frame if not isinstance(frame, str) else np.ones(shape)
        if isinstance(frame, str) and frame == "nan":
            bad[5, 5] = np.nan
        elif isinstance(frame, str) and frame == "negative":
            bad = -bad
        np.save(tmp_path / "b.npy", bad)
    (tmp_path / "s.toml").write_text(f'[map]\npath = "{OFFICE}"\n[density]\nkind = "frames"\n'
                                     f'frames = ["{tmp_path / "a.npy"}", "{tmp_path / "b.npy"}"]\ntimes = [0, 10]\n'
                                     '[motion]\niterations = 2\n[output]\nanimation = false\nsnapshots = []\n')
    status = main(["run", str(tmp_path / "s.toml"), "--out", str(tmp_path / "run")])
    err = capsys.readouterr().err
    assert status == 2 and "Traceback" not in err and err.count("\n") == 1
    assert re.match(r"^gridcov run: error: \S+s\.toml: \[density\] " + message, err)
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("team, message", [
    ('count = 3\nweight = nan', r"\[robots\] team\[0\] weight: expected a finite number, got nan$"),
    ('count = 3\nweight = -1.0', r"\[robots\] team\[0\] weight: expected a number > 0 for cells = \"multiplicative\", got -1$"),
    ('count = 2', r"\[robots\] count: 3 robots but \[\[robots.team\]\] lists 2$"),
])
def test_gridcov_run_names_a_bad_weight_in_one_line(tmp_path, capsys, team, message):
    from gridcov.cli import main

    (tmp_path / "s.toml").write_text(f'[map]\npath = "{OFFICE}"\n[robots]\ncount = 3\ncells = "multiplicative"\n'
                                     f'[[robots.team]]\n{team}\n')
    status = main(["run", str(tmp_path / "s.toml"), "--out", str(tmp_path / "run")])
    err = capsys.readouterr().err
    assert status == 2 and "Traceback" not in err and err.count("\n") == 1
    assert re.match(r"^gridcov run: error: \S+s\.toml: " + message, err.strip())
