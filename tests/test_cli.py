import json
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

import gridcov
from gridcov.cli import main

from conftest import MAPS, ROOT, below_title, picture, run_cli, shown_colours
from worlds import u_world


def test_info_prints_summary(capsys):
    assert main(["info", str(MAPS / "slam" / "intel.yaml")]) == 0
    out = capsys.readouterr().out
    assert "848 rows x 888 cols" in out and "components  2570" in out


def test_info_json(capsys):
    assert main(["info", str(MAPS / "movingai" / "den001d.map"), "--resolution", "0.1", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["rows"] == 80 and summary["resolution_m"] == 0.1


@pytest.mark.parametrize("argv, message", [
    (["info", "missing.png"], "gridcov info: error: missing.png: no such map file"),
    (["info", str(MAPS / "slam" / "intel.yaml"), "--resolution", "abc"],
     "gridcov info: error: Invalid value for '--resolution': 'abc' is not a valid float."),
    (["info", str(MAPS / "slam" / "intel.yaml"), "--resolution", "-2"],
     "gridcov info: error: resolution: expected a finite number > 0, got -2.0"),
    (["info"], "gridcov info: error: Missing argument 'MAP'."),
])
def test_errors_exit_2_with_one_line(capsys, argv, message):
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.err.strip() == message
    assert "Traceback" not in captured.err


# -- gridcov run ---------------------------------------------------------------------------

@pytest.fixture(scope="module")
def u_map(tmp_path_factory):
    return u_world(tmp_path_factory.mktemp("maps"))


def test_run_a_map_with_options(u_map, tmp_path, capsys):
    out = tmp_path / "run"
    status, captured = run_cli(["run", u_map, "--robots", 4, "--iterations", 6, "--max-speed", 0.5,
                                "--method", "fmm", "--snapshots", "2,4", "--no-animation", "--out", out], capsys)
    assert status == 0
    assert captured.out.startswith(f"{out}: 4 robots, ")
    assert "gridcov run: step 1/6" in captured.err           # progress unless --quiet
    summary = json.loads((out / "summary.json").read_text())
    s = summary["scenario"]
    assert (s["robots"]["count"], s["motion"]["iterations"], s["motion"]["max_speed"], s["motion"]["method"]) == \
        (4, 6, 0.5, "fmm")
    assert s["map"]["path"] == str(u_map.resolve()) and s["density"] == {"kind": "uniform"}
    assert summary["command"] == ["gridcov", "run", str(u_map), "--robots", "4", "--iterations", "6",
                                  "--max-speed", "0.5", "--method", "fmm", "--snapshots", "2,4",
                                  "--no-animation", "--out", str(out)]
    positions = np.load(out / "trajectory" / "positions.npy")
    assert positions.shape[1:] == (4, 2)
    assert np.hypot(*np.diff(positions, axis=0).T).max() <= 0.5 + 1e-9
    assert shown_colours(out / "snapshot_t2s.png") >= 4 and shown_colours(out / "snapshot_t4s.png") >= 4
    assert (below_title(picture(out / "snapshot_t2s.png")) != below_title(picture(out / "snapshot_t4s.png"))).any()
    assert not (out / "animation.gif").exists()


def test_run_a_scenario_with_overrides_and_quiet(u_map, tmp_path, capsys):
    scenario = tmp_path / "s.toml"
    scenario.write_text(f'name = "u test"\n[map]\npath = "{u_map}"\n[robots]\ncount = 7\nstart = "corner"\n'
                        f'[motion]\niterations = 4\n[output]\ndir = "out"\nanimation = false\n')
    status, captured = run_cli(["run", scenario, "--robots", 3, "--quiet"], capsys)
    assert status == 0 and captured.out == "" and captured.err == ""
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())   # [output] dir, beside the file
    assert summary["scenario"]["robots"] == {"count": 3, "start": "corner", "seed": 0, "snap": False}
    assert summary["name"] == "u test" and summary["steps"] <= 4


def test_run_density_image(u_map, tmp_path, capsys):
    image = tmp_path / "hot.png"
    pixels = np.zeros((25, 50), np.uint8)
    pixels[:, 40:] = 255                               # the right arm only, at half the map's size
    Image.fromarray(pixels).save(image)
    status, _ = run_cli(["run", u_map, "--robots", 3, "--iterations", 2, "--density", image, "--no-animation",
                         "-q", "--out", tmp_path / "run"], capsys)
    assert status == 0
    with np.load(tmp_path / "run" / "density.npz") as z:
        phi = z["density"]
    grid = gridcov.load_map(u_map).largest_component()
    np.testing.assert_array_equal(phi, gridcov.density.from_image(grid, image, resize=True))
    assert phi[:, :78].max() == 0 and phi[:, 82:].min() >= 0 and phi[grid.free[:, 82:].nonzero()[0], 82].all()


def test_run_refuses_an_existing_folder_and_resume_continues(u_map, tmp_path, capsys, monkeypatch):
    out = tmp_path / "run"
    argv = ["run", u_map, "--robots", 3, "--iterations", 8, "--no-animation", "-q", "--out", out]
    calls = {"n": 0}
    real_step = gridcov.Coverage.step

    def step_then_interrupt(self):
        calls["n"] += 1
        if calls["n"] == 4:
            raise KeyboardInterrupt
        return real_step(self)

    monkeypatch.setattr(gridcov.Coverage, "step", step_then_interrupt)
    status, captured = run_cli(argv, capsys)
    assert status == 130
    assert captured.err == (f"gridcov run: interrupted by Ctrl-C after 3 steps; partial results in {out}; "
                            f"continue with: gridcov run --resume --out {out}\n")
    monkeypatch.setattr(gridcov.Coverage, "step", real_step)
    status, captured = run_cli(argv, capsys)
    assert status == 2
    assert captured.err == (f"gridcov run: error: {out}: output folder exists; pass --overwrite "
                            f"to replace it, or continue it with --resume\n")
    status, _ = run_cli(argv + ["--resume"], capsys)        # the same command with --resume
    assert status == 0
    assert json.loads((out / "summary.json").read_text())["status"] == "complete"
    status, captured = run_cli(["run", "--resume", "--out", out], capsys)
    assert status == 2 and captured.err == (f"gridcov run: error: {out}: the run is complete; nothing to resume "
                                            f"(run it again with --overwrite)\n")
    status, _ = run_cli(argv + ["--overwrite"], capsys)
    assert status == 0


def test_resume_with_other_inputs_is_refused(u_map, tmp_path, capsys, monkeypatch):
    out = tmp_path / "run"
    monkeypatch.setattr(gridcov.Coverage, "step", lambda self: (_ for _ in ()).throw(KeyboardInterrupt))
    status, _ = run_cli(["run", u_map, "--robots", 3, "--no-animation", "-q", "--out", out], capsys)
    assert status == 130
    monkeypatch.undo()
    status, captured = run_cli(["run", u_map, "--robots", 4, "--resume", "-q", "--out", out], capsys)
    assert status == 2
    assert captured.err.strip() == (f"gridcov run: error: {out}: cannot resume with other inputs: [robots] count is 4 "
                                    f"here but 3 in the run; drop the option or start a new run")


@pytest.mark.parametrize("argv, message", [
    (["run", "{map}", "--robots", "0"], "gridcov run: error: Invalid value for '--robots' / '-n': expected an integer >= 1, got 0"),
    (["run", "{map}", "--robots", "many"], "gridcov run: error: Invalid value for '--robots' / '-n': 'many' is not a valid integer."),
    (["run", "{map}", "--max-speed", "fast"],
     "gridcov run: error: Invalid value for '--max-speed': expected a number > 0 or \"unlimited\", got 'fast'"),
    (["run", "{map}", "--dt", "-1"], "gridcov run: error: Invalid value for '--dt': expected a number > 0, got -1.0"),
    (["run", "{map}", "--snapshots", "3,x"],
     "gridcov run: error: Invalid value for '--snapshots': expected times in seconds separated by commas, "
     "e.g. 3,6,15,30; got '3,x'"),
    (["run", "{map}", "--snapshots", "1.5", "--dt", "1"],
     "gridcov run: error: command line: [output] snapshots: 1.5 s is not a whole number of steps of dt = 1 s"),
    (["run", "{map}", "--start", "middle"],
     "gridcov run: error: Invalid value for '--start': 'middle' is not one of " + ", ".join(
         f"'{m}'" for m in gridcov.coverage.START_MODES) + "."),
    (["run", "{map}", "--density", "nope.png"],
     "gridcov run: error: Invalid value for '--density': expected \"uniform\" or an image file, got 'nope.png' (no such file)"),
    (["run", "{map}", "--robots", "100000"],
     "gridcov run: error: command line: [robots] count: expected at most 3742 (the free cells of the largest component), got 100000"),
    (["run", "nope.yaml"], "gridcov run: error: nope.yaml: no such map file"),
    (["run", "nope.toml"], "gridcov run: error: nope.toml: no such scenario file"),
    (["run"], "gridcov run: error: Missing argument 'MAP|SCENARIO' (or --resume --out DIR to continue a run)."),
    (["run", "--resume"], "gridcov run: error: --resume needs --out DIR (the run folder), or the MAP|SCENARIO it ran"),
    (["run", "--resume", "--robots", "3", "--out", "x"],
     "gridcov run: error: --resume without MAP|SCENARIO continues with the run's own inputs; leave out the options "
     "that change them (only the pictures' options may change)"),
    (["run", "{map}", "--resume", "--overwrite"],
     "gridcov run: error: --resume continues a run and --overwrite replaces it; give one of them"),
    (["run", "--resume", "--out", "nowhere"], "gridcov run: error: nowhere: no such run folder"),
    (["run", "--resume", "--out", "nowhere", "--snapshots", "3"], "gridcov run: error: nowhere: no such run folder"),
    (["partition", "{map}"], "gridcov partition: error: Missing option '--sites'."),
    (["render", "nowhere"], "gridcov render: error: nowhere: no such run folder"),
])
def test_run_errors_exit_2_with_one_line(u_map, tmp_path, monkeypatch, capsys, argv, message):
    monkeypatch.chdir(tmp_path)
    status, captured = run_cli([a.format(map=u_map) for a in argv], capsys)
    assert status == 2
    assert captured.err.strip() == message
    assert not (tmp_path / "runs").exists()


def test_unknown_option_exits_2_naming_it(u_map, capsys):
    status, captured = run_cli(["run", u_map, "--robot", "3"], capsys)
    assert status == 2 and captured.err.startswith("gridcov run: error: No such option '--robot'.")
    assert captured.err.count("\n") == 1


def test_bad_scenario_key_exits_2_naming_it(u_map, tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text(f'[map]\npath = "{u_map}"\n[motion]\nmax_speed = "fast"\n')
    status, captured = run_cli(["run", path], capsys)
    assert status == 2
    assert captured.err == f"gridcov run: error: {path}: [motion] max_speed: expected a number > 0 or \"unlimited\", got 'fast'\n"


@pytest.mark.parametrize("command", ["run", "partition", "info", "render", None])
def test_every_command_has_help_with_an_example(command, capsys):
    status, captured = run_cli([command, "--help"] if command else ["--help"], capsys)
    assert status == 0
    assert "Example" in captured.out and "gridcov " in captured.out.split("Example", 1)[1]


def test_python_dash_m_gridcov():
    done = subprocess.run([sys.executable, "-m", "gridcov", "--version"], capture_output=True, text=True,
                          cwd=ROOT, env={"PYTHONPATH": str(ROOT), "PATH": ""}, timeout=120)
    assert done.returncode == 0 and done.stdout.startswith("gridcov, version ")


# -- gridcov partition ------------------------------------------------------------------------
SITES = [(1.0, 1.0), (8.5, 4.0), (5.0, 0.6)]


@pytest.mark.parametrize("form", ["csv", "json-list", "json-objects"])
def test_partition_writes_image_and_labels(u_map, tmp_path, capsys, form):
    if form == "csv":
        sites = tmp_path / "sites.csv"
        sites.write_text("robot,x,y\n" + "".join(f"{i},{x},{y}\n" for i, (x, y) in enumerate(SITES)))
    else:
        sites = tmp_path / "sites.json"
        items = [list(p) for p in SITES] if form == "json-list" else [{"x": x, "y": y} for x, y in SITES]
        sites.write_text(json.dumps(items if form == "json-list" else {"sites": items}))
    status, captured = run_cli(["partition", u_map, "--sites", sites, "--method", "fmm", "--out", tmp_path], capsys)
    assert status == 0 and "3 cells" in captured.out
    grid = gridcov.load_map(u_map)
    expected = gridcov.geodesic_voronoi(grid, SITES, method="fmm")
    with np.load(tmp_path / "partition.npz") as z:
        np.testing.assert_array_equal(z["labels"], expected.labels)
        np.testing.assert_array_equal(z["distance"], expected.distance)
        np.testing.assert_array_equal(z["mass"], expected.mass)
        np.testing.assert_array_equal(z["sites"], np.array(SITES))
    with Image.open(tmp_path / "partition.png") as im:
        assert im.format == "PNG"
    status, captured = run_cli(["partition", u_map, "--sites", sites, "--out", tmp_path], capsys)
    assert status == 2 and "partition.png: output file exists" in captured.err


@pytest.mark.parametrize("text, name, message", [
    ("x,y\n1,abc\n", "s.csv", "s.csv: line 2: y: expected a finite number of metres, got 'abc'"),
    ("a,b\n1,2\n", "s.csv", "s.csv: line 1: expected a header with columns x and y, got 'a,b'"),
    ("x,y\n", "s.csv", "s.csv: no sites below the header"),
    ("[[1, 2], [3]]", "s.json", "s.json: sites[1]: expected [x, y] or {\"x\": .., \"y\": ..}, got [3]"),
    ("{\"robots\": []}", "s.json", "s.json: expected a list of sites or an object with key \"sites\""),
    ("[[5, 4]]", "s.json", "sites[0] at (5, 4) m lies on an obstacle (cell (9, 50)); pass --snap to move it to the nearest free cell"),
])
def test_partition_site_errors(u_map, tmp_path, capsys, monkeypatch, text, name, message):
    monkeypatch.chdir(tmp_path)
    (tmp_path / name).write_text(text)
    # Dijkstra: (5, 4) is a corner of an occupied cell (the any-angle engine takes it as free)
    status, captured = run_cli(["partition", u_map, "--sites", name, "--method", "dijkstra"], capsys)
    assert status == 2
    assert captured.err.strip() == f"gridcov partition: error: {message}"
    assert not (tmp_path / "runs").exists()


def test_partition_snap_warns_in_one_line(u_map, tmp_path, capsys):
    (tmp_path / "s.json").write_text("[[5, 4], [1, 1]]")
    status, captured = run_cli(["partition", u_map, "--sites", tmp_path / "s.json", "--snap", "--out", tmp_path,
                                "--method", "dijkstra"], capsys)
    assert status == 0
    assert captured.err.startswith("gridcov partition: warning: sites: moved 1 site(s) to the nearest free cell: 0 -> (")
    assert captured.err.count("\n") == 1


# -- gridcov render -----------------------------------------------------------------------------
def test_render_redraws_a_run(u_map, tmp_path, capsys):
    out = tmp_path / "run"
    assert run_cli(["run", u_map, "--robots", 3, "--iterations", 3, "--no-animation", "-q", "--out", out], capsys)[0] == 0
    before = (out / "partition.png").read_bytes()
    (out / "partition.png").unlink()
    status, captured = run_cli(["render", out, "--snapshots", "1,2"], capsys)
    assert status == 0 and "partition.png" in captured.out
    assert (out / "partition.png").read_bytes() == before
    assert (out / "snapshot_t1s.png").exists() and (out / "snapshot_t2s.png").exists()
    summary = json.loads((out / "summary.json").read_text())
    assert "snapshot_t1s.png" in summary["files"] and summary["scenario"]["output"]["snapshots"] == [1.0, 2.0]
    status, _ = run_cli(["render", out, "--out", tmp_path / "figs", "--animation", "-q"], capsys)
    assert status == 0 and (tmp_path / "figs" / "animation.gif").exists()
    status, captured = run_cli(["render", out, "--out", tmp_path / "figs", "-q"], capsys)
    assert status == 2 and "output folder exists" in captured.err


def test_progress_line_rewrites_on_a_terminal_and_logs_tenths_otherwise():
    import io

    from gridcov.cli.options import ProgressLine

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    tty = Terminal()
    line = ProgressLine("gridcov run", stream=tty)
    for k in range(1, 4):
        line("step", k, 3, "H 1")
    line.finish()
    text = tty.getvalue()
    assert text.count("\r") == 3 and text.endswith("\n") and text.count("\n") == 1
    log = io.StringIO()
    line = ProgressLine("gridcov run", stream=log)
    for k in range(1, 101):
        line("step", k, 100, "H 1")
    line.finish()
    steps = [int(l.split("step ")[1].split("/")[0]) for l in log.getvalue().splitlines()]
    assert steps == [1] + list(range(10, 101, 10))


def test_progress_line_appears_at_least_every_two_seconds():
    """The issue: a run of 10^6 steps logged no line for 100 000 steps (a tenth)."""
    import io

    from gridcov.cli.options import ProgressLine

    now = [0.0]
    log = io.StringIO()
    line = ProgressLine("gridcov run", stream=log, clock=lambda: now[0], heartbeat=False)   # beats by hand
    written = []
    for k in range(1, 41):                         # steps of 0.3 s, far from a tenth of 10^6
        now[0] += 0.3
        before = log.getvalue().count("\n")
        line("step", k, 10**6, "H 1")
        if log.getvalue().count("\n") > before:
            written.append(now[0])
    gaps = np.diff([0.0, *written])
    assert len(written) >= 5 and gaps.max() <= ProgressLine.EVERY_S + 0.3 + 1e-9
    # within one long step, the heartbeat says the line again with the time
    count = log.getvalue().count("\n")
    now[0] = written[-1] + 1.9
    line.beat()
    assert log.getvalue().count("\n") == count           # not yet 2 s since the last line
    now[0] = written[-1] + 2.0
    line.beat()
    assert log.getvalue().count("\n") == count + 1 and log.getvalue().endswith(f"{now[0]:.1f} s\n")


def test_progress_heartbeat_thread_runs_until_the_line_finishes():
    import io
    import threading
    import time

    from gridcov.cli.options import ProgressLine

    log = io.StringIO()
    line = ProgressLine("gridcov run", stream=log)
    line.EVERY_S = 0.05
    line("step", 1, 10**6, "H 1")                   # then a long step: only the heartbeat speaks
    deadline = time.monotonic() + 20
    while log.getvalue().count("\n") < 4 and time.monotonic() < deadline:
        time.sleep(0.05)
    assert log.getvalue().count("\n") >= 4
    line.finish()
    time.sleep(0.2)
    count = log.getvalue().count("\n")
    time.sleep(0.3)
    assert log.getvalue().count("\n") == count          # finished: no more lines
    assert f"gridcov-progress-{id(line):x}" not in {t.name for t in threading.enumerate()}


# -- options users reach for ---------------------------------------------------------------------
def test_run_takes_starts_from_a_file_inflate_and_sensing(u_map, tmp_path, capsys):
    (tmp_path / "starts.csv").write_text("x,y\n1.0,1.0\n2.0,1.0\n8.5,1.0\n")
    out = tmp_path / "run"
    status, captured = run_cli(["run", u_map, "--starts", tmp_path / "starts.csv", "--inflate", 0.2,
                                "--sensing-radius", 1.5, "--iterations", 3, "--no-animation", "-q", "--out", out],
                               capsys)
    assert status == 0
    summary = json.loads((out / "summary.json").read_text())
    s = summary["scenario"]
    assert s["robots"]["start"] == [[1.0, 1.0], [2.0, 1.0], [8.5, 1.0]] and s["robots"]["count"] == 3
    assert s["map"]["inflate"] == 0.2 and s["sensing"]["radius"] == 1.5
    assert "final_covered_fraction" in summary
    np.testing.assert_array_equal(np.load(out / "trajectory" / "positions.npy")[0], [[1.0, 1.0], [2.0, 1.0], [8.5, 1.0]])
    grid = gridcov.load_map(u_map).inflate(0.2).largest_component()
    assert gridcov.load_map(out / "map.yaml") == grid


@pytest.mark.parametrize("extra, message", [
    (["--start", "corner"], "gridcov run: error: --start (a mode) and --starts (a file of positions): give one of them"),
    (["--robots", "5"], "gridcov run: error: --robots 5 but --starts lists 1 positions; leave out --robots"),
])
def test_run_starts_file_conflicts(u_map, tmp_path, capsys, monkeypatch, extra, message):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "starts.json").write_text("[[1, 1]]")
    status, captured = run_cli(["run", u_map, "--starts", "starts.json", *extra], capsys)
    assert status == 2 and captured.err.strip() == message


def test_run_density_of_another_aspect_is_refused_unless_resized(u_map, tmp_path, capsys):
    image = tmp_path / "hot.png"
    Image.fromarray(np.full((40, 40), 200, np.uint8)).save(image)        # square; the map is 2:1
    argv = ["run", u_map, "--robots", 3, "--iterations", 2, "--density", image, "--no-animation", "-q"]
    status, captured = run_cli([*argv, "--out", tmp_path / "a"], capsys)
    assert status == 2
    assert captured.err.strip() == (f"gridcov run: error: command line: [density] {image} (40 x 40 pixels, aspect 1) "
                                    f"does not have the map's aspect ratio (100 x 50 cells, 2); pass --density-resize "
                                    f"to stretch it onto the map")
    assert not (tmp_path / "a").exists()
    status, _ = run_cli([*argv, "--density-resize", "--out", tmp_path / "b"], capsys)
    assert status == 0 and (tmp_path / "b" / "density.npz").exists()
    status, captured = run_cli(["run", u_map, "--density-resize"], capsys)
    assert status == 2 and captured.err.strip() == "gridcov run: error: --density-resize goes with --density IMAGE"


def test_a_ros_map_called_map_yaml_names_its_folder_after_its_own(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    status, captured = run_cli(["run", MAPS / "ros" / "turtlebot3_world" / "map.yaml", "--robots", 3,
                                "--iterations", 2, "--no-animation"], capsys)
    assert status == 0 and captured.out.startswith("runs/turtlebot3_world: 3 robots, ")
    assert json.loads((tmp_path / "runs" / "turtlebot3_world" / "summary.json").read_text())["name"] == \
        "turtlebot3_world"


def test_partition_writes_into_runs_beside_the_run(u_map, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "s.csv").write_text("x,y\n1,1\n9,1\n")
    status, captured = run_cli(["partition", u_map, "--sites", "s.csv"], capsys)
    assert status == 0
    assert captured.out.startswith("runs/u_partition/partition.png, runs/u_partition/partition.npz: 2 cells")
    assert sorted(p.name for p in (tmp_path / "runs" / "u_partition").iterdir()) == ["partition.npz", "partition.png"]


def test_the_last_line_says_how_the_run_ended(u_map, tmp_path, capsys):
    status, captured = run_cli(["run", u_map, "--robots", 3, "--iterations", 2, "--no-animation",
                                "--out", tmp_path / "short"], capsys)
    assert status == 0 and ", stopped at the step limit 2, H " in captured.out
    status, captured = run_cli(["run", u_map, "--robots", 3, "--no-animation", "--out", tmp_path / "long"], capsys)
    summary = json.loads((tmp_path / "long" / "summary.json").read_text())
    assert summary["converged"] and f", settled at step {summary['converged_step']}, H " in captured.out
    assert summary["note"] == f"complete: {summary['steps']} steps, settled at step {summary['converged_step']}"


def test_resume_takes_the_pictures_options_with_or_without_the_map(u_map, tmp_path, capsys, monkeypatch):
    out = tmp_path / "run"
    monkeypatch.setattr(gridcov.Coverage, "step", lambda self: (_ for _ in ()).throw(KeyboardInterrupt))
    assert run_cli(["run", u_map, "--robots", 3, "--iterations", 6, "--no-animation", "-q", "--out", out],
                   capsys)[0] == 130
    monkeypatch.undo()
    status, _ = run_cli(["run", "--resume", "--out", out, "--snapshots", "2", "--no-numbers", "-q"], capsys)
    assert status == 0 and (out / "snapshot_t2s.png").exists()
    output = json.loads((out / "summary.json").read_text())["scenario"]["output"]
    assert output["snapshots"] == [2.0] and output["numbers"] is False
    status, captured = run_cli(["run", u_map, "--robots", 3, "--iterations", 6, "--resume", "--out", out,
                                "--snapshots", "3"], capsys)
    assert status == 2 and "the run is complete" in captured.err


def test_deploy_reports_its_progress(u_map, tmp_path, capsys):
    status, captured = run_cli(["run", u_map, "--robots", 4, "--deploy", "--no-animation", "--out", tmp_path / "d"],
                               capsys)
    assert status == 0
    lines = [line for line in captured.err.splitlines() if "deployment" in line]
    assert lines and lines[0].startswith("gridcov run: deployment, Lloyd steps ")
    budget = json.loads((tmp_path / "d" / "summary.json").read_text())["scenario"]["deploy"]["budget_steps"]
    assert all(f"/{budget}  " in line and ": H " in line and "(best " in line for line in lines)
    assert "kmeans++ seed" in captured.err


def test_summary_counts_the_components_dropped(u_map, tmp_path, capsys):
    out = tmp_path / "run"
    assert run_cli(["run", u_map, "--robots", 3, "--iterations", 1, "--no-animation", "-q", "--out", out], capsys)[0] == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["inputs"]["map"]["dropped"] == {"components": 1, "cells": 4, "area_m2": pytest.approx(0.04)}
    with np.load(out / "dropped.npz") as z:
        assert z["dropped"].sum() == 4 and z["dropped"][10:12, 48:50].all()
    assert "dropped.npz" in summary["files"]
