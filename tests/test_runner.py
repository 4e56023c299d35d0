"""Running a scenario into a folder: the result is the library's, the files hold it exactly,
interrupted runs keep what they computed and resume to the uninterrupted result."""

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import gridcov
from gridcov import OutputExistsError, render
from gridcov.runner import ResumeError, RunInterrupted, read_run, render_run, resume_run, run_scenario
from gridcov.scenario import Scenario

from conftest import ROOT, below_title, interrupt_at, picture, shown_colours, sigterm_at
from worlds import u_world


@pytest.fixture(scope="module")
def map_path(tmp_path_factory):
    return u_world(tmp_path_factory.mktemp("maps"))


def scenario_for(map_path, **sections):
    base = {"robots": {"count": 5, "seed": 3}, "motion": {"iterations": 25},
            "output": {"animation": False, "snapshots": [2, 4]}}
    for key, value in sections.items():
        base[key] = {**base.get(key, {}), **value}
    return Scenario.for_map(map_path, **base)


@pytest.fixture(scope="module")
def finished(map_path, tmp_path_factory):
    scenario = scenario_for(map_path, output={"animation": True, "max_frames": 8})
    out = tmp_path_factory.mktemp("runs") / "u"
    return scenario, run_scenario(scenario, out)


def no_temporary_files(folder):
    return not [p for p in folder.iterdir() if p.name.startswith(".")]


def test_the_run_is_the_librarys_run(finished):
    scenario, result = finished
    grid = gridcov.load_map(scenario.map.path).largest_component()
    start = gridcov.start_positions(grid, 5, "random", seed=3)
    expected = gridcov.lloyd(grid, start, iterations=25, max_speed=1.0, dt=1.0, tol=gridcov.stepping.TOL_CELLS * grid.resolution)   # the scenario defaults
    run = result.coverage
    np.testing.assert_array_equal(run.positions, expected.positions)
    np.testing.assert_array_equal(run.costs, expected.costs)
    np.testing.assert_array_equal(run.moved, expected.moved)
    assert (run.converged, run.converged_step) == (expected.converged, expected.converged_step)
    np.testing.assert_array_equal(run.partition.labels, expected.partition.labels)


def test_the_folder_holds_the_run_exactly(finished):
    scenario, result = finished
    out, run = result.out_dir, result.coverage
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "complete" and summary["format"] == "gridcov-run"
    assert set(summary["files"]) == {p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file()}
    assert sorted(summary["files"]) == summary["manifest"]
    assert no_temporary_files(out)
    assert summary["steps"] == run.steps and summary["converged_step"] == run.converged_step
    assert summary["final_cost"] == run.costs[-1] and summary["best_cost"] == run.costs.min()
    assert summary["seed"] == 3 and set(summary["versions"]) >= {"gridcov", "numpy", "numba", "scipy"}
    assert Scenario.from_dict(summary["scenario"]) == scenario
    assert summary["timings"]["total_s"] > 0 and summary["timings"]["step_median_s"] > 0

    with open(out / "positions.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == (run.steps + 1) * 5
    xy = np.array([[float(r["x_m"]), float(r["y_m"])] for r in rows]).reshape(run.steps + 1, 5, 2)
    np.testing.assert_array_equal(xy, run.positions)        # full precision in the CSV
    assert [int(r["robot"]) for r in rows[:5]] == list(range(5))
    with open(out / "cost.csv", newline="") as f:
        costs = np.array([float(r["cost"]) for r in csv.DictReader(f)])
    np.testing.assert_array_equal(costs, run.costs)

    trajectory = out / "trajectory"
    np.testing.assert_array_equal(np.load(trajectory / "positions.npy"), run.positions)
    np.testing.assert_array_equal(np.load(trajectory / "cost.npy"), run.costs[:-1])
    ends, points = np.load(trajectory / "path_ends.npy").reshape(-1), np.load(trajectory / "path_points.npy")
    for t in (0, run.steps - 1):
        for i in range(5):
            k = t * 5 + i
            np.testing.assert_array_equal(points[(ends[k - 1] if k else 0):ends[k]], run.paths[t][i])

    grid = gridcov.load_map(scenario.map.path).largest_component()
    assert gridcov.load_map(out / "map.yaml") == grid
    final = gridcov.geodesic_voronoi(grid, run.final_positions)
    with np.load(out / "labels.npz") as z:
        np.testing.assert_array_equal(z["labels"], final.labels)
        np.testing.assert_array_equal(z["area"], final.area)
        np.testing.assert_array_equal(z["sites"], run.final_positions)
    labels_png = np.asarray(Image.open(out / "labels.png").convert("RGB"))
    colors = render.cell_colors(5)
    expected = np.where(grid.free[..., None], np.array(render.UNREACHABLE_RGB, np.uint8), np.array(render.OBSTACLE_RGB, np.uint8))
    for i in range(5):
        expected[final.labels == i] = colors[i]
    np.testing.assert_array_equal(labels_png, expected)


def test_pictures_and_animation(finished):
    """Every picture shows something (cells, obstacles, robots: several colours, not a
    blank canvas), and what it shows is its own moment of the run."""
    scenario, result = finished
    out = result.out_dir
    for name in ("partition.png", "snapshot_t2s.png", "snapshot_t4s.png", "snapshots.png", "cost.png"):
        with Image.open(out / name) as im:
            assert im.format == "PNG" and min(im.size) > 200
        assert shown_colours(out / name) >= (3 if name == "cost.png" else 4), name
    run = result.coverage
    assert not np.array_equal(run.positions[2], run.positions[4])
    assert (below_title(picture(out / "snapshot_t2s.png")) != below_title(picture(out / "snapshot_t4s.png"))).any()
    # every ceil(26 / 8) = 4th state of the 25-step budget is a frame, and the last one
    steps = run.steps
    with Image.open(out / "animation.gif") as im:
        assert im.n_frames == len(range(0, steps, 4)) + 1
        first = np.asarray(im.convert("RGB"))
        im.seek(im.n_frames - 1)
        last = np.asarray(im.convert("RGB"))
    assert (below_title(first) != below_title(last)).any()
    assert result.summary["notes"]["animation"] == f"{len(range(0, steps, 4)) + 1} of {steps + 1} steps shown: " \
                                                   f"every 4th step (max_frames) and the last"
    timings = result.summary["timings"]
    assert set(timings["render"]) == {"setup_s", "frames_s", "stills_s", "plots_s"}
    assert timings["render_s"] == pytest.approx(sum(timings["render"].values()))


def test_largest_component_drops_the_speck(map_path, tmp_path):
    result = run_scenario(scenario_for(map_path, map={"largest_component": False}, motion={"iterations": 2}),
                          tmp_path / "all")
    assert result.coverage.partition.unreachable_cells == 4      # the 2 x 2 speck, drawn grey
    summary = result.summary
    assert summary["inputs"]["map"]["as_loaded"]["components"] == 2
    assert summary["inputs"]["map"]["used"]["components"] == 2


@pytest.mark.parametrize("stop_after", [1, 6])
def test_interrupted_run_keeps_its_steps_and_resumes_exactly(finished, tmp_path, stop_after):
    scenario, full = finished
    out = tmp_path / "run"

    with pytest.raises(RunInterrupted) as info:
        run_scenario(scenario, out, progress=interrupt_at(stop_after))
    assert info.value.exit_code == 130 and info.value.step == stop_after
    assert f"after {stop_after} steps" in str(info.value) and "--resume" in str(info.value)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "partial" and summary["steps"] == stop_after
    assert "gridcov run --resume" in summary["note"]
    np.testing.assert_array_equal(np.load(out / "trajectory" / "positions.npy"),
                                  full.coverage.positions[:stop_after + 1])
    assert no_temporary_files(out)

    resumed = resume_run(out)
    np.testing.assert_array_equal(resumed.coverage.positions, full.coverage.positions)
    np.testing.assert_array_equal(resumed.coverage.costs, full.coverage.costs)
    assert resumed.summary["converged_step"] == full.summary["converged_step"]
    assert resumed.summary["status"] == "complete" and len(resumed.summary["sessions"]) == 2
    for name in ("labels.npz", "positions.csv", "cost.csv", "partition.png", "snapshots.png", "animation.gif"):
        assert (out / name).read_bytes() == (full.out_dir / name).read_bytes(), name   # pictures of the whole run


def test_interrupted_while_drawing_resumes_to_the_same_folder(finished, tmp_path):
    scenario, full = finished

    with pytest.raises(RunInterrupted):      # after the last step, while the last pictures are drawn
        run_scenario(scenario, tmp_path / "run", progress=interrupt_at(0, "render"))
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["status"] == "partial" and "drawing" in summary["note"]
    assert not (tmp_path / "run" / "animation.gif").exists() and no_temporary_files(tmp_path / "run")
    resumed = resume_run(tmp_path / "run")
    assert resumed.summary["steps"] == full.summary["steps"]
    assert (tmp_path / "run" / "animation.gif").exists()
    np.testing.assert_array_equal(resumed.coverage.positions, full.coverage.positions)


def test_sigterm_saves_and_exits_143_then_resume_matches(map_path, tmp_path):
    """A real process, a real signal, in a run that cannot settle before it comes."""
    out = tmp_path / "run"
    scenario_file = tmp_path / "long.toml"
    scenario_file.write_text(f'[map]\npath = "{map_path}"\n[robots]\ncount = 6\n'
                             f'[motion]\niterations = 2000\npatience = 5000\n')
    status, rest = sigterm_at(["run", scenario_file, "--no-animation", "--out", out], "step 200/2000", tmp_path)
    assert status == 143
    assert rest.startswith("gridcov run: interrupted by SIGTERM after ") and rest.count("\n") == 1
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "partial" and 200 <= summary["steps"] < 2000
    assert summary["command"][:3] == ["gridcov", "run", str(scenario_file)]
    assert len(np.load(out / "trajectory" / "positions.npy")) == summary["steps"] + 1

    scenario = Scenario.from_dict(summary["scenario"]).with_overrides({"motion.iterations": summary["steps"] + 30})
    grid = gridcov.load_map(map_path).largest_component()
    expected = gridcov.lloyd(grid, gridcov.start_positions(grid, 6, "random", seed=0),
                             iterations=scenario.motion.iterations, max_speed=1.0, patience=5000)
    with pytest.raises(ResumeError, match=r"\[motion\] iterations is"):     # a different run
        resume_run(out, scenario=scenario)
    resumed = resume_run(out)
    np.testing.assert_array_equal(resumed.coverage.positions[:len(expected.positions)], expected.positions)
    assert resumed.summary["steps"] == 2000 and len(resumed.summary["sessions"]) == 2


def test_an_existing_folder_is_never_overwritten_silently(map_path, tmp_path):
    out = tmp_path / "run"
    scenario = scenario_for(map_path, motion={"iterations": 3}, output={"snapshots": [1, 2]})
    run_scenario(scenario, out)
    (out / "mine.txt").write_text("the user's notes")
    with pytest.raises(OutputExistsError, match=r"output folder exists; pass overwrite=True to replace it$"):
        run_scenario(scenario, out)
    run_scenario(scenario_for(map_path, motion={"iterations": 3}, output={"snapshots": [3]}), out, overwrite=True)
    assert (out / "mine.txt").read_text() == "the user's notes"        # not ours: kept
    assert not (out / "snapshot_t1s.png").exists() and (out / "snapshot_t3s.png").exists()  # stale: gone

    other = tmp_path / "other"
    other.mkdir()
    (other / "data.csv").write_text("1,2\n")
    with pytest.raises(OutputExistsError, match="not a gridcov run folder"):
        run_scenario(scenario, other, overwrite=True)
    assert (other / "data.csv").exists()
    (tmp_path / "empty").mkdir()
    run_scenario(scenario, tmp_path / "empty")     # an empty folder is fine


def test_bad_inputs_fail_before_anything_is_written(map_path, tmp_path):
    scenario = scenario_for(map_path, robots={"count": 2, "start": [[5.0, 4.0], [1.0, 1.0]]})
    with pytest.raises(gridcov.SiteError, match=r"\[robots\] start\[0\] at \(5, 4\) m lies on an obstacle .*"
                                                r"set \[robots\] snap = true"):
        run_scenario(scenario, tmp_path / "run")
    assert not (tmp_path / "run").exists()


def test_density_image_of_another_size_names_the_key_to_set(map_path, tmp_path):
    image = tmp_path / "d.png"
    Image.fromarray(np.full((10, 20), 200, np.uint8)).save(image)
    scenario = scenario_for(map_path, density={"kind": "image", "image": str(image)})
    with pytest.raises(gridcov.DensityError, match=r"^scenario: \[density\] .*d\.png \(size 20 x 10 pixels\) must "
                                                   r"match the map \(100 x 50 cells\); set \[density\] resize = true"):
        run_scenario(scenario, tmp_path / "run")
    result = run_scenario(scenario.with_overrides({"density.resize": True, "motion.iterations": 1}), tmp_path / "run")
    assert result.summary["inputs"]["density"]["kind"] == "image"


def test_resume_refuses_with_reasons(finished, map_path, tmp_path):
    scenario, full = finished
    with pytest.raises(ResumeError, match="the run is complete; nothing to resume"):
        resume_run(full.out_dir)
    with pytest.raises(ResumeError, match="no such run folder"):
        resume_run(tmp_path / "nothing")
    (tmp_path / "plain").mkdir()
    with pytest.raises(ResumeError, match=r"not a gridcov run folder \(no summary.json\)"):
        resume_run(tmp_path / "plain")

    def hook(event, done, total, detail):
        if done == 2:
            raise KeyboardInterrupt

    with pytest.raises(RunInterrupted):
        run_scenario(scenario, tmp_path / "part", progress=hook)
    with pytest.raises(ResumeError, match=r"\[motion\] max_speed is 2.0 here but 1.0 in the run"):
        resume_run(tmp_path / "part", scenario=scenario.with_overrides({"motion.max_speed": 2.0}))
    # other pictures are fine
    resumed = resume_run(tmp_path / "part", scenario=scenario.with_overrides({"output.snapshots": [3]}))
    assert (tmp_path / "part" / "snapshot_t3s.png").exists()
    np.testing.assert_array_equal(resumed.coverage.positions, full.coverage.positions)


def test_gaussian_density_and_sensing_are_saved_and_resumed(map_path, tmp_path):
    scenario = scenario_for(map_path, density={"kind": "gaussian", "means": [[8.0, 3.0]], "sigma": 1.5,
                                               "baseline": 0.01},
                            sensing={"radius": 1.5}, motion={"iterations": 12})
    full = run_scenario(scenario, tmp_path / "full")
    grid = gridcov.load_map(map_path).largest_component()
    phi = gridcov.density.gaussian_mixture(grid, [[8.0, 3.0]], sigma=1.5, baseline=0.01)
    with np.load(tmp_path / "full" / "density.npz") as z:
        np.testing.assert_array_equal(z["density"], phi)
    sensing = gridcov.Sensing(1.5)
    final = gridcov.geodesic_voronoi(grid, full.coverage.final_positions, density=phi)
    assert full.summary["final_detection"] == sensing.detection(final)
    assert full.summary["final_covered_fraction"] == sensing.covered_fraction(final)
    assert full.summary["final_cost"] == final.cost
    with open(tmp_path / "full" / "cost.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert float(rows[-1]["detection"]) == sensing.detection(final)

    def hook(event, done, total, detail):
        if done == 5:
            raise KeyboardInterrupt

    with pytest.raises(RunInterrupted):
        run_scenario(scenario, tmp_path / "part", progress=hook)
    resumed = resume_run(tmp_path / "part")
    np.testing.assert_array_equal(resumed.coverage.positions, full.coverage.positions)
    np.testing.assert_array_equal(resumed.coverage.detection, full.coverage.detection)


def test_render_redraws_from_the_saved_data(finished, tmp_path):
    scenario, full = finished
    drawn = render_run(full.out_dir, tmp_path / "again")
    assert "partition.png" in drawn["drawn"] and "animation.gif" in drawn["drawn"]
    for name in ("partition.png", "snapshot_t2s.png", "snapshots.png", "cost.png", "animation.gif"):
        # drawn while it ran, or redrawn from the saved data: the same pictures
        assert (tmp_path / "again" / name).read_bytes() == (full.out_dir / name).read_bytes(), name
    inputs, record, summary = read_run(full.out_dir)
    np.testing.assert_array_equal(np.array(record.positions), full.coverage.positions)


def test_render_draws_a_partial_run_as_far_as_it_got(finished, tmp_path):
    scenario, full = finished

    with pytest.raises(RunInterrupted):
        run_scenario(scenario, tmp_path / "part", progress=interrupt_at(3))
    drawn = render_run(tmp_path / "part")
    assert "partition.png" in drawn["drawn"] and (tmp_path / "part" / "animation.gif").exists()
    with Image.open(tmp_path / "part" / "animation.gif") as im:
        assert im.n_frames == 2                  # step 0 (every 4th) and the last, 3
    assert json.loads((tmp_path / "part" / "summary.json").read_text())["status"] == "partial"
    np.testing.assert_array_equal(resume_run(tmp_path / "part").coverage.positions, full.coverage.positions)


def test_default_output_folder_is_named_after_the_scenario(map_path, tmp_path, monkeypatch):
    from gridcov.runner import output_dir

    monkeypatch.chdir(tmp_path)
    scenario = scenario_for(map_path)
    assert output_dir(scenario) == Path("runs") / "u"
    assert output_dir(scenario.with_overrides({"name": "my test: 2"})) == Path("runs") / "my_test_2"
    assert output_dir(scenario, "elsewhere") == Path("elsewhere")


def test_mp4_note_when_no_encoder(map_path, tmp_path, no_mp4_encoder):
    result = run_scenario(scenario_for(map_path, motion={"iterations": 3}, output={"animation": True}),
                          tmp_path / "run")
    assert "cannot encode MPEG-4" in result.summary["notes"]["mp4"]
    assert (tmp_path / "run" / "animation.gif").exists() and not (tmp_path / "run" / "animation.mp4").exists()


@pytest.mark.slow
@pytest.mark.parametrize("name", ["paper_experiment", "narrow_passage", "willow_hotspots"])
def test_examples_run(name, tmp_path):
    from gridcov.scenario import load_scenario

    result = run_scenario(load_scenario(ROOT / "examples" / f"{name}.toml"), tmp_path / name)
    assert result.summary["status"] == "complete"
    assert result.coverage.costs[-1] < 0.5 * result.coverage.costs[0]


def test_pictures_are_drawn_on_a_second_thread_unless_gridcov_has_one_core(map_path, tmp_path, monkeypatch):
    import threading

    from gridcov import config
    from gridcov import run_pictures as pictures

    seen = []
    real = pictures.RunPictures._work

    def work(self, item):
        seen.append(threading.current_thread().name)
        return real(self, item)

    monkeypatch.setattr(pictures.RunPictures, "_work", work)
    scenario = scenario_for(map_path, motion={"iterations": 3}, output={"animation": True})
    monkeypatch.setattr(config, "THREADS", 2)
    run_scenario(scenario, tmp_path / "two")
    assert set(seen) == {"gridcov-frames"}
    seen.clear()
    monkeypatch.setattr(config, "THREADS", 1)
    run_scenario(scenario, tmp_path / "one")
    assert set(seen) == {threading.current_thread().name}
    for name in ("partition.png", "animation.gif"):
        assert (tmp_path / "one" / name).read_bytes() == (tmp_path / "two" / name).read_bytes()
