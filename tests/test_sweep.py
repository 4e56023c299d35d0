"""Sweeps on Dask: the grid, the rows (the library's runs), resuming, failures, a worker
killed mid-sweep, the tables, the plots and the command line."""

import csv
import json
import logging
import os
import shutil
import signal
import sys

import pytest
from PIL import Image

import gridcov
from gridcov import sweep as sweeps
from gridcov.cli import main
from gridcov.errors import OutputExistsError
from gridcov.runner import read_summary

from conftest import MAPS, ROOT, interrupt_at, shown_colours, sigterm_at
from worlds import u_world

distributed = pytest.importorskip("distributed")

MAZE = MAPS / "maze.yaml"


def local_cluster(n_workers=2):
    cluster = distributed.LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                                       dashboard_address=":0", silence_logs=logging.ERROR)
    return cluster, distributed.Client(cluster)


@pytest.fixture(scope="module")
def client():
    cluster, client = local_cluster()
    yield client
    client.close()
    cluster.close()


@pytest.fixture(scope="module")
def u_map(tmp_path_factory):
    return u_world(tmp_path_factory.mktemp("maps"), speck=False)


def write_sweep(folder, text, name="sweep.toml"):
    path = folder / name
    path.write_text(text)
    return path


def small_sweep(folder, u_map, *, robots="[3, 6]", seeds="[0, 1]", extra="", sweep_extra=""):
    return write_sweep(folder, f"""
name = "small"
[motion]
iterations = 12
[sensing]
radius = 1.0
{extra}
[sweep]
dir = "out"
maps = ["{u_map}", "{MAZE}"]
robots = {robots}
starts = ["random", "kmeans++"]
seeds = {seeds}
{sweep_extra}
""")


def library_run(row):
    """The run a row reports, computed here with gridcov.lloyd (an independent path)."""
    grid = gridcov.load_map(row["map_path"]).largest_component()
    sensing = None if row["sensing_radius"] is None else gridcov.Sensing(row["sensing_radius"])
    return gridcov.lloyd(grid, row["start"], robots=row["robots"], seed=row["seed"], iterations=row["iterations"],
                         method=row["method"], centroid=row["centroid"], max_speed=row["max_speed"], dt=row["dt"],
                         tol=row["tol"], patience=row["patience"], sensing=sensing)


def assert_row_is_run(row, run):
    assert row["status"] == "ok" and row["error"] is None
    assert row["initial_cost"] == run.costs[0]
    assert row["final_cost"] == run.costs[-1]
    assert row["best_cost"] == run.best_cost
    assert row["improvement"] == pytest.approx(1 - run.costs[-1] / run.costs[0], rel=1e-12)
    assert row["steps"] == run.steps
    assert (row["converged"], row["converged_step"]) == (run.converged, run.converged_step)
    assert row["distance_m"] == pytest.approx(float(run.moved.sum()), rel=1e-12)
    if run.covered_fraction is not None:
        assert row["covered_fraction"] == run.covered_fraction[-1]
        assert row["detection"] == run.detection[-1]
    assert row["free_cells"] == run.grid.free_count


def parts_bytes(out):
    return {p.name: p.read_bytes() for p in (out / "parts").glob("*.json")}


# -- the grid --------------------------------------------------------------------------------------
def test_grid_expands_every_combination_seeds_fastest(tmp_path, u_map):
    grid = sweeps.load_sweep(small_sweep(tmp_path, u_map))
    assert len(grid.tasks) == 2 * 2 * 2 * 2
    combos = [(t.inputs["map"], t.inputs["robots"], t.inputs["start"], t.inputs["seed"]) for t in grid.tasks]
    assert combos[:4] == [("u", 3, "random", 0), ("u", 3, "random", 1), ("u", 3, "kmeans++", 0),
                          ("u", 3, "kmeans++", 1)]
    assert len(set(combos)) == 16 and len({t.id for t in grid.tasks}) == 16
    assert grid.varying == ("map", "robots", "start", "seed")
    assert grid.describe() == "16 tasks: 2 maps x 2 robot counts x 2 starts x 2 seeds"
    task = grid.tasks[11]
    s = task.scenario
    assert (s.robots.count, s.robots.start, s.robots.seed, s.map.path) == (3, "kmeans++", 1, MAZE.resolve())
    assert (s.motion.iterations, s.sensing.radius) == (12, 1.0)
    assert task.inputs["sensing_radius"] == 1.0 and task.inputs["deploy"] is False


def test_task_ids_survive_a_larger_grid_reordering_and_moved_maps(tmp_path, u_map):
    first = {(t.inputs["map"], t.inputs["robots"], t.inputs["start"], t.inputs["seed"]): t.id
             for t in sweeps.load_sweep(small_sweep(tmp_path, u_map)).tasks}
    # the map moved to another folder, the axes listed in another order, the grid extended
    moved = tmp_path / "elsewhere"
    moved.mkdir()
    for f in u_map.parent.glob("u.*"):
        shutil.copy(f, moved / f.name)
    other = tmp_path / "other"
    other.mkdir()
    text = small_sweep(other, moved / "u.yaml", robots="[6, 3, 9]", seeds="[1, 0, 2]").read_text()
    again = {(t.inputs["map"], t.inputs["robots"], t.inputs["start"], t.inputs["seed"]): t.id
             for t in sweeps.load_sweep(write_sweep(other, text)).tasks}
    assert len(again) == 2 * 3 * 2 * 3
    assert all(again[key] == task_id for key, task_id in first.items())
    # what decides the result is in the id: another iteration limit, or an edited map, is another task
    changed = small_sweep(tmp_path, u_map).read_text().replace("iterations = 12", "iterations = 13")
    assert not {t.id for t in sweeps.load_sweep(write_sweep(tmp_path, changed, "c.toml")).tasks} & set(first.values())
    image = moved / "u.pgm"
    data = bytearray(image.read_bytes())
    data[-1] ^= 0xFF
    image.write_bytes(bytes(data))
    edited = {t.id for t in sweeps.load_sweep(other / "sweep.toml").tasks if t.inputs["map"] == "u"}
    assert not edited & set(first.values())


def test_base_scenario_named_densities_and_vary(tmp_path, u_map):
    write_sweep(tmp_path, f"""
[map]
path = "{u_map}"
inflate = 0.1
[robots]
count = 4
[motion]
iterations = 50
max_speed = 0.5
""", "base.toml")
    grid = sweeps.load_sweep(write_sweep(tmp_path, """
base = "base.toml"
[motion]
iterations = 7
[sweep]
seeds = [0, 1]
[sweep.densities]
flat = {kind = "uniform"}
spot = {kind = "gaussian", means = [[2.0, 2.0]], sigma = 1.0, baseline = 0.01}
[sweep.vary]
"motion.max_speed" = [0.5, "unlimited"]
"deploy.objective" = ["total", "longest"]
"""))
    assert len(grid.tasks) == 2 * 2 * 2 * 2
    t = grid.tasks[0]
    assert (t.scenario.map.path, t.scenario.map.inflate, t.scenario.robots.count) == (u_map, 0.1, 4)
    assert t.scenario.motion.iterations == 7           # the sweep file's section over the base's
    assert [t.inputs["density"] for t in grid.tasks[::8]] == ["flat", "spot"]
    assert grid.tasks[8].scenario.density.kind == "gaussian"
    assert {t.inputs["max_speed"] for t in grid.tasks} == {0.5, None}
    assert {t.inputs["deploy.objective"] for t in grid.tasks} == {"total", "longest"}
    assert all(t.scenario.deploy is not None for t in grid.tasks)
    assert "deploy.objective" in grid.columns


@pytest.mark.parametrize("text, message", [
    ("[sweep]\nmaps = ['{u}']\nrobots = [8, 0]", "[sweep] robots[1]: expected an integer >= 1, got 0"),
    ("[sweep]\nmaps = ['{u}']\nrobots = 8", "[sweep] robots: expected a non-empty list of values, got 8"),
    ("[sweep]\nmaps = ['{u}']\nrobots = [8, 8]", "[sweep] robots: 8 is listed twice"),
    ("[sweep]\nmaps = ['{u}']\nstarts = ['middle']", "[sweep] starts[0]: expected one of \"random\", "
                                                     "\"corner\", \"farthest\", \"kmeans++\" or a list of"),
    ("[sweep]\nmaps = ['{u}']\nmethod = ['fmm']", "[sweep] unknown key 'method'; expected one of dir, outputs, "
                                                 "maps,"),
    ("[sweep]\nmaps = ['{u}', 'missing.yaml']", "[sweep] maps[1]: "),
    ("[sweep]\nmaps = ['{u}', '{u}']", "[sweep] maps[1]: the name 'u' is taken by maps[0]; give the entry a name"),
    ("[sweep]\nmaps = [{{path = '{u}', resolutoin = 0.1}}]", "[sweep] maps[0]: unknown key 'resolutoin'"),
    ("[sweep]\nrobots = [3]", "[sweep] maps: missing; give the maps to cover"),
    ("[sweep]\nmaps = ['{u}']\n[sweep.densities]\nhot = {{kind = 'gaussian', sigma = 1.0}}",
     "[sweep.densities] hot: [density] means: missing"),
    ("[sweep]\nmaps = ['{u}']\n[sweep.vary]\n'motion.speed' = [1]", "[sweep.vary]: unknown key 'motion.speed'"),
    ("[sweep]\nmaps = ['{u}']\n[sweep.vary]\n'robots.count' = [1]",
     "[sweep.vary] 'robots.count': sweep it with [sweep] robots"),
    ("[sweep]\nmaps = ['{u}']\n[sweep.vary]\n'motion.dt' = [1, -1]",
     "[sweep.vary] 'motion.dt'[1]: expected a number > 0, got -1"),
    ("[motion]\niterations = -1\n[sweep]\nmaps = ['{u}']",
     "[sweep] task 0 (u): [motion] iterations: expected an integer >= 0, got -1"),
    ("[robots]\nstart = [[1.0, 1.0]]\n[sweep]\nmaps = ['{u}']\nrobots = [1, 2]",
     "[sweep] task 1 (robots 2): [robots] count: 2 robots but start lists 1 positions"),
    ("[motion]\niterations = 5", "[sweep]: missing; a sweep file needs a [sweep] table of axes"),
    ("sweeps = 1\n[sweep]\nmaps = ['{u}']", "unknown key 'sweeps'"),
    ("base = 'nowhere.toml'\n[sweep]\nmaps = ['{u}']", "base: "),
])
def test_bad_sweep_files_fail_up_front_with_one_line_naming_the_key(tmp_path, u_map, capsys, text, message):
    path = write_sweep(tmp_path, text.format(u=u_map))
    with pytest.raises(gridcov.GridcovError) as info:
        sweeps.load_sweep(path)
    assert str(info.value).startswith(f"{path}: ") and message in str(info.value)
    assert main(["sweep", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


# -- running -----------------------------------------------------------------------------------------
def test_rows_are_the_librarys_runs_and_the_tables_hold_them(tmp_path, u_map, client):
    grid = sweeps.load_sweep(small_sweep(tmp_path, u_map))
    result = sweeps.run_sweep(grid, client=client)
    assert result.out_dir == tmp_path / "out"
    assert len(result.computed) == 16 and result.skipped == () and result.failed == ()
    assert [r["task_id"] for r in result.rows] == [t.id for t in grid.tasks]
    workers = set(client.scheduler_info()["workers"])
    for row in result.rows:
        assert_row_is_run(row, library_run(row))
        assert row["worker"] in workers and row["wall_s"] > 0 and row["out_dir"] is None
    assert set(client.run(lambda: gridcov.config.THREADS).values()) == {1}
    # the tables: the CSV and the Parquet file hold the parts exactly
    out = result.out_dir
    import pyarrow.parquet as pq

    table = pq.read_table(out / "results.parquet").to_pylist()
    with open(out / "results.csv", newline="") as f:
        text_rows = list(csv.DictReader(f))
    parts = sweeps.read_parts(out)
    assert len(table) == len(text_rows) == len(parts) == 16
    for row, typed, text in zip(result.rows, table, text_rows):
        assert typed == row == {c: parts[row["task_id"]].get(c) for c in grid.columns}
        assert float(text["final_cost"]) == row["final_cost"] and int(text["steps"]) == row["steps"]
        assert text["converged"] == str(row["converged"]).lower()
        assert json.loads(text["scenario"]) == json.loads(row["scenario"])
    record = json.loads((out / "sweep.json").read_text())
    assert record["sessions"][-1]["computed"] == 16 and record["sessions"][-1]["status"] == "finished"


def test_summary_is_mean_and_std_over_the_seeds(tmp_path, u_map, client):
    result = sweeps.run_sweep(sweeps.load_sweep(small_sweep(tmp_path, u_map, seeds="[0, 1, 2]")), client=client)
    with open(result.out_dir / "summary.csv", newline="") as f:
        summary = list(csv.DictReader(f))
    assert len(summary) == 2 * 2 * 2
    for group in summary:
        seeds = [r for r in result.rows if (r["map"], str(r["robots"]), r["start"]) ==
                 (group["map"], group["robots"], group["start"])]
        costs = [r["final_cost"] for r in seeds]
        assert int(group["runs"]) == 3 and int(group["failed"]) == 0
        assert float(group["final_cost_mean"]) == pytest.approx(sum(costs) / 3, rel=1e-12)
        mean = sum(costs) / 3
        assert float(group["final_cost_std"]) == pytest.approx((sum((c - mean) ** 2 for c in costs) / 2) ** 0.5,
                                                             rel=1e-9)
        settled = [r["converged_step"] for r in seeds if r["converged"]]
        assert int(group["settled"]) == len(settled)
        if settled:
            assert float(group["converged_step_mean"]) == pytest.approx(sum(settled) / len(settled))
    markdown = (result.out_dir / "summary.md").read_text().splitlines()
    assert markdown[0].startswith("| map | robots | start | runs | final cost H |") and len(markdown) == 2 + 8
    for name in sweeps.PLOTS:
        with Image.open(result.out_dir / "plots" / name) as image:
            assert image.format == "PNG" and image.width > 400 and image.height > 250
        assert shown_colours(result.out_dir / "plots" / name, min_share=0.0005) >= 3, name


def test_outputs_write_each_run_folder_with_the_same_numbers(tmp_path, u_map, client):
    text = small_sweep(tmp_path, u_map, robots="[3]", seeds="[0]",
                       extra="[output]\nanimation = false", sweep_extra="outputs = true").read_text()
    with_outputs = sweeps.run_sweep(sweeps.load_sweep(write_sweep(tmp_path, text)), client=client)
    plain = sweeps.run_sweep(sweeps.load_sweep(write_sweep(tmp_path, text.replace("outputs = true", ""), "p.toml")),
                             tmp_path / "plain", client=client)
    numbers = ("initial_cost", "final_cost", "best_cost", "steps", "converged_step", "covered_fraction",
               "detection", "free_cells")
    for row, cheap in zip(with_outputs.rows, plain.rows):
        folder = with_outputs.out_dir / row["out_dir"]
        assert row["out_dir"] == f"runs/{row['task_id']}"
        summary = read_summary(folder)
        assert summary["status"] == "complete" and shown_colours(folder / "partition.png") >= 4
        assert summary["final_cost"] == row["final_cost"] and summary["converged_step"] == row["converged_step"]
        assert {k: row[k] for k in numbers} == {k: cheap[k] for k in numbers}
        assert row["distance_m"] == cheap["distance_m"] == summary["distance_travelled_m"]
    # a folder finished before its row was written is read back, not run again
    lost = with_outputs.rows[0]
    (with_outputs.out_dir / "parts" / f"{lost['task_id']}.json").unlink()
    stamp = (with_outputs.out_dir / lost["out_dir"] / "summary.json").stat().st_mtime_ns
    again = sweeps.run_sweep(sweeps.load_sweep(tmp_path / "sweep.toml"), client=client)
    assert again.computed == (lost["task_id"],)
    assert (with_outputs.out_dir / lost["out_dir"] / "summary.json").stat().st_mtime_ns == stamp
    assert {k: again.rows[0][k] for k in numbers} == {k: lost[k] for k in numbers}


class StopAfter:
    """A progress callback that presses Ctrl-C after ``n`` finished tasks."""

    def __init__(self, n):
        self.n = n

    def __call__(self, p):
        if p.done >= self.n:
            raise KeyboardInterrupt


def test_stopped_and_extended_sweeps_skip_what_is_finished(tmp_path, u_map, client):
    first = sweeps.run_sweep(sweeps.load_sweep(small_sweep(tmp_path, u_map, seeds="[0]")), client=client)
    assert len(first.computed) == 8
    kept = parts_bytes(first.out_dir)
    bigger = sweeps.load_sweep(small_sweep(tmp_path, u_map, seeds="[0, 1, 2]"))
    with pytest.raises(sweeps.SweepInterrupted) as info:
        sweeps.run_sweep(bigger, client=client, progress=StopAfter(3))
    assert info.value.exit_code == 130 and "run the same command again to continue" in str(info.value)
    after_stop = parts_bytes(first.out_dir)
    assert {k: after_stop[k] for k in kept} == kept       # nothing finished is lost or rewritten
    assert len(after_stop) >= 8 + 3
    with open(first.out_dir / "results.csv", newline="") as f:
        assert len(list(csv.DictReader(f))) == len(after_stop)    # the tables of what finished
    resumed = sweeps.run_sweep(bigger, client=client)
    assert set(resumed.skipped) == {name[:-5] for name in after_stop}
    assert set(resumed.computed) == {t.id for t in bigger.tasks} - set(resumed.skipped)
    assert len(resumed.rows) == 24 and all(r["status"] == "ok" for r in resumed.rows)
    final = parts_bytes(first.out_dir)
    assert {k: final[k] for k in after_stop} == after_stop
    record = json.loads((first.out_dir / "sweep.json").read_text())
    assert [s["status"] for s in record["sessions"]] == ["finished", "interrupted", "finished"]
    # nothing left: no cluster is needed at all
    done = sweeps.run_sweep(bigger, scheduler="tcp://127.0.0.1:1")
    assert done.computed == () and len(done.skipped) == 24


def test_failed_tasks_are_recorded_do_not_stop_the_sweep_and_retry_on_request(tmp_path, u_map, client):
    grid = sweeps.load_sweep(small_sweep(tmp_path, u_map, robots="[3, 100000]", seeds="[0]"))
    result = sweeps.run_sweep(grid, client=client)
    failed = [r for r in result.rows if r["status"] == "failed"]
    assert len(result.rows) == 8 and len(failed) == 4 and set(result.failed) == {r["task_id"] for r in failed}
    for row in failed:
        assert row["robots"] == 100000 and row["final_cost"] is None
        assert row["error"].startswith("InputError: ") and "[robots] count: expected at most" in row["error"]
    for row in result.rows:
        if row["status"] == "ok":
            assert_row_is_run(row, library_run(row))
    with open(result.out_dir / "summary.csv", newline="") as f:
        assert {(g["robots"], g["failed"]) for g in csv.DictReader(f)} == {("3", "0"), ("100000", "1")}
    again = sweeps.run_sweep(grid, client=client)
    assert again.computed == () and len(again.skipped) == 8
    retried = sweeps.run_sweep(grid, client=client, retry_failed=True)
    assert set(retried.computed) == set(result.failed) and set(retried.failed) == set(result.failed)


def test_a_worker_killed_mid_sweep_loses_no_result(tmp_path):
    grid = sweeps.load_sweep(write_sweep(tmp_path, f"""
[motion]
iterations = 40
tol = 0.0
[sweep]
maps = ["{MAZE}"]
robots = [8]
seeds = [0, 1, 2, 3, 4, 5, 6, 7]
"""))
    cluster, client = local_cluster()
    killed = {}

    def kill_a_busy_worker(p):
        if p.done == 1 and not killed:
            busy = {w: keys for w, keys in client.processing().items() if keys}
            address = sorted(busy)[0]
            pid = client.run(os.getpid, workers=[address])[address]
            killed.update(address=address, tasks={k.split("-")[2] for k in busy[address]})
            os.kill(pid, signal.SIGKILL)

    try:
        result = sweeps.run_sweep(grid, tmp_path / "out", client=client, progress=kill_a_busy_worker)
        assert killed["address"] not in client.scheduler_info()["workers"]
    finally:
        client.close()
        cluster.close()
    assert killed["tasks"] and len(result.rows) == 8 and result.failed == ()
    for row in result.rows:
        assert row["status"] == "ok"
        if row["task_id"] in killed["tasks"]:          # rescheduled on a worker that lived
            assert row["worker"] != killed["address"]
            assert_row_is_run(row, library_run(row))


# -- folders, tables, command line ------------------------------------------------------------------
def test_a_folder_that_is_not_a_sweep_folder_is_refused(tmp_path, u_map):
    grid = sweeps.load_sweep(small_sweep(tmp_path, u_map))
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "notes.txt").write_text("mine")
    with pytest.raises(OutputExistsError, match="is not a gridcov sweep folder"):
        sweeps.run_sweep(grid)
    assert (tmp_path / "out" / "notes.txt").read_text() == "mine"


def test_without_pyarrow_the_table_is_csv_only(tmp_path, u_map, client, monkeypatch):
    grid = sweeps.load_sweep(small_sweep(tmp_path, u_map, robots="[3]", seeds="[0]"))
    sweeps.run_sweep(grid, client=client)
    (tmp_path / "out" / "results.parquet").unlink()
    monkeypatch.setitem(sys.modules, "pyarrow", None)
    rows, files, notes = sweeps.write_tables(grid, tmp_path / "out")
    assert "results.parquet" not in files and not (tmp_path / "out" / "results.parquet").exists()
    assert "pyarrow" in notes["parquet"] and len(rows) == 4


def test_cli_sweep_on_a_scheduler_then_dry_run(tmp_path, u_map, client, capsys):
    path = small_sweep(tmp_path, u_map, robots="[3]", seeds="[0]")
    assert main(["sweep", str(path), "--scheduler", client.scheduler.address]) == 0
    captured = capsys.readouterr()
    assert (f"{tmp_path / 'out'}: 4 of 4 tasks ok, 0 failed; ran 4 on the cluster at {client.scheduler.address} "
            f"in ") in captured.out
    assert "gridcov sweep: tasks 4/4  0 failed" in captured.err
    assert main(["sweep", str(path), "--dry-run"]) == 0
    assert capsys.readouterr().out.splitlines() == [
        f"{path}: 4 tasks: 2 maps x 2 starts", f"sweep folder {tmp_path / 'out'}: 4 finished, 0 to run"]


def test_cli_sweep_on_its_own_local_cluster(tmp_path, u_map, capsys):
    path = small_sweep(tmp_path, u_map, robots="[3, 100000]", seeds="[0]")
    assert main(["sweep", str(path), "--workers", "1", "--quiet"]) == 0
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.startswith("gridcov sweep: warning: 4 tasks failed; their error is in the error column")
    assert len(sweeps.read_parts(tmp_path / "out")) == 8


@pytest.mark.parametrize("extra, message", [
    (["--workers", "2", "--scheduler", "tcp://127.0.0.1:1"], "gridcov sweep: error: --workers sizes the local "
                                                              "cluster"),
    (["--workers", "0"], "gridcov sweep: error: Invalid value for '--workers': 0 is not in the range x>=1."),
    (["--scheduler", "tcp://127.0.0.1:1"], "gridcov sweep: error: --scheduler tcp://127.0.0.1:1: cannot reach a Dask "
                                           "scheduler there"),
])
def test_cli_errors_exit_2_with_one_line(tmp_path, u_map, capsys, monkeypatch, extra, message):
    from gridcov import _dask

    monkeypatch.setattr(_dask, "CONNECT_TIMEOUT_S", 1)
    path = small_sweep(tmp_path, u_map, robots="[3]", seeds="[0]")
    assert main(["sweep", str(path), "--quiet", *extra]) == 2
    err = capsys.readouterr().err
    assert err.startswith(message) and err.count("\n") == 1
    assert not sweeps.read_parts(tmp_path / "out")


def test_sigterm_stops_the_sweep_with_143_keeping_every_finished_row(tmp_path, client):
    """A real process, a real signal; the next run finishes the rest."""
    path = write_sweep(tmp_path, f"""
[motion]
iterations = 25
tol = 0.0
[sweep]
dir = "out"
maps = ["{MAZE}"]
robots = [8]
seeds = {list(range(12))}
""")
    status, rest = sigterm_at(["sweep", path, "--workers", "2"], "tasks 2/12", tmp_path)
    assert status == 143
    rest = rest.splitlines()
    assert rest[-1].startswith("gridcov sweep: interrupted by SIGTERM after ")
    finished = int(rest[-1].split(" after ")[1].split(" of ")[0])
    assert 2 <= finished < 12 and len(sweeps.read_parts(tmp_path / "out")) == finished
    resumed = sweeps.run_sweep(sweeps.load_sweep(path), client=client)
    assert len(resumed.skipped) == finished and len(resumed.computed) == 12 - finished
    assert len(resumed.rows) == 12 and all(r["status"] == "ok" for r in resumed.rows)


def test_a_task_resumes_its_interrupted_run_folder(tmp_path, u_map):
    """What a worker does with outputs = true when a killed sweep left a partial folder."""
    from gridcov.runner import RunInterrupted, run_scenario

    grid = sweeps.load_sweep(small_sweep(tmp_path, u_map, robots="[3]", seeds="[0]",
                                         extra="[output]\nanimation = false"))
    scenario = grid.tasks[0].scenario
    folder = tmp_path / "runs" / grid.tasks[0].id

    with pytest.raises(RunInterrupted):
        run_scenario(scenario, folder, progress=interrupt_at(5))
    assert read_summary(folder)["status"] == "partial"
    row = sweeps.run_task(scenario, folder)
    summary = read_summary(folder)
    assert summary["status"] == "complete" and len(summary["sessions"]) == 2
    inputs = {**grid.tasks[0].inputs, "map_path": str(scenario.map.path)}
    assert_row_is_run({**inputs, **row}, library_run(inputs))


def test_the_example_sweep_is_valid():
    grid = sweeps.load_sweep(ROOT / "examples" / "sweep_bundled_maps.toml")
    assert grid.describe() == "150 tasks: 5 maps x 3 robot counts x 2 starts x 5 seeds"
    assert grid.axes["map"] == ["office", "maze", "willow", "intel", "64room"]
    assert grid.dir == ROOT / "sweeps" / "bundled_maps"


@pytest.mark.slow
def test_the_example_sweep_runs(tmp_path, client):
    result = sweeps.run_sweep(sweeps.load_sweep(ROOT / "examples" / "sweep_bundled_maps.toml"), tmp_path,
                              client=client)
    assert len(result.rows) == 150 and not result.failed
    for row in result.rows[::15]:
        assert_row_is_run(row, library_run(row))
