"""Scale: a sweep's grid is expanded lazily, and a long run keeps its trajectory on disk.

No timing is asserted (benchmarks/scale.py measures); what is tested is the structure
that makes them cheap: how many scenarios a dry run builds, that ids computed without
building equal the built tasks' ids, what a checkpoint writes.
"""

import sys

import numpy as np
import pytest

from gridcov import scenario as scenarios
from gridcov import sweep as sweeps
from gridcov.errors import GridcovWarning
from gridcov.scenario import ScenarioError

from conftest import MAPS, ROOT

sys.path.insert(0, str(ROOT))

from benchmarks.scale import sweep_file  # noqa: E402

U, MAZE = MAPS / "u_passage.yaml", MAPS / "maze.yaml"


def write(tmp_path, text, name="s.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


GRIDS = {
    "named axes": f"""
[motion]
iterations = 5
[sweep]
maps = ["{U}", {{path = "{MAZE}", resolution = 0.1, name = "coarse maze"}}]
robots = [2, 3]
starts = ["random", "kmeans++"]
methods = ["dijkstra", "fmm"]
centroids = ["projected", "geodesic"]
iterations = [4, 6]
seeds = [0, 1, 2]
""",
    "vary, densities, sensing and deploy": f"""
[map]
path = "{U}"
[deploy]
starts = 1
[sweep.densities]
flat = {{kind = "uniform"}}
spot = {{kind = "gaussian", means = [[2.0, 2.0]], sigma = 1.0, baseline = 0.01}}
[sweep.vary]
"motion.max_speed" = [0.5, "unlimited"]
"motion.tol" = [0.0, 0.02]
"sensing.radius" = [1.0, 2.5]
"deploy.objective" = ["total", "longest"]
""",
    "start lists without a count": f"""
[map]
path = "{U}"
[sweep]
starts = ["random", [[1.0, 1.0], [2.0, 1.0]], [[1.0, 1.0], [2.0, 1.0], [3.0, 1.0]]]
seeds = [0, 7]
""",
}


@pytest.mark.parametrize("name", GRIDS)
def test_ids_computed_without_building_equal_every_built_tasks_id(tmp_path, name):
    grid = sweeps.load_sweep(write(tmp_path, GRIDS[name]))
    ids = grid.tasks.ids()
    assert len(ids) == len(grid.tasks) == len(set(ids.tolist()))
    # each built task checks its id against the grid's; the grid order is itertools.product's
    assert [t.id for t in grid.tasks] == [i.decode() for i in ids]
    assert [t.index for t in grid.tasks] == list(range(len(grid.tasks)))


def test_a_combination_that_cannot_be_is_refused_up_front(tmp_path):
    text = f"""
[map]
path = "{U}"
[sweep]
robots = [2, 3]
starts = [[[1.0, 1.0], [2.0, 1.0]]]
"""
    with pytest.raises(ScenarioError, match=r"\[sweep\] task 1 \(robots 3\): \[robots\] count: 3 robots but start "
                                            r"lists 2 positions"):
        sweeps.load_sweep(write(tmp_path, text))


def test_two_values_that_read_the_same_are_refused(tmp_path):
    text = f'[map]\npath = "{U}"\n[sweep.vary]\n"motion.max_speed" = [1, 1.0]\n'
    with pytest.raises(ScenarioError, match=r"\[sweep\] max_speed: values 0 and 1 are the same computation"):
        sweeps.load_sweep(write(tmp_path, text))


def test_a_million_task_dry_run_builds_a_handful_of_scenarios(tmp_path, monkeypatch, capsys):
    """The issue's reproduction: a dry run of 10^6 tasks built every scenario (2.1 GB)."""
    from gridcov.cli import main

    path = sweep_file(tmp_path, 25_000)      # what benchmarks/scale.py measures
    built = []
    real = scenarios.Scenario.from_dict.__func__

    def counted(cls, data, **kw):
        built.append(1)
        return real(cls, data, **kw)

    monkeypatch.setattr(scenarios.Scenario, "from_dict", classmethod(counted))
    with pytest.warns(GridcovWarning, match=r"1000000 tasks \(more than 100000\)"):
        grid = sweeps.load_sweep(path)
    assert len(grid.tasks) == 10 ** 6
    state = sweeps.plan(grid)
    assert len(state["todo"]) == 10 ** 6 and state["todo"].dtype == np.int64
    assert len(built) < 50
    assert main(["sweep", str(path), "--dry-run"]) == 0
    out = capsys.readouterr()
    assert "1000000 tasks: 2 maps x 5 robot counts x 2 starts x 2 methods x 25000 seeds" in out.out
    assert "0 finished, 1000000 to run" in out.out
    assert len(built) < 100
    task = grid.tasks[765_432]                       # any one task, built on demand
    assert task.index == 765_432 and task.inputs["seed"] == 765_432 % 25_000


# -- long runs ----------------------------------------------------------------------------------

def fake_step(t, n, rng):
    from gridcov.stepping import Step

    before = rng.random((n, 2))
    after = rng.random((n, 2))
    return Step(index=t, positions=before, goals=rng.random((n, 2)), new_positions=after,
                moved=rng.random(n), paths=tuple(np.stack([before[i], after[i]]) for i in range(n)),
                partition=None, cost=float(t), seconds=0.001)


def bytes_per_step(record, n, steps=3000):
    import tracemalloc

    rng = np.random.default_rng(0)
    for t in range(200):
        record.add(fake_step(t, n, rng))
    tracemalloc.start()
    before = tracemalloc.get_traced_memory()[0]
    for t in range(200, 200 + steps):
        record.add(fake_step(t, n, rng))
    grown = tracemalloc.get_traced_memory()[0] - before
    tracemalloc.stop()
    return grown / steps


def test_a_runs_record_keeps_its_steps_on_disk_not_in_memory(tmp_path):
    """The issue's reproduction: a long run grew about 4.3 KB per step in memory."""
    from gridcov.runner.trajectory import TrajectoryFiles
    from gridcov.stepping import RunRecord

    n = 16
    start = np.zeros((n, 2))
    in_memory = bytes_per_step(RunRecord(start, tol=0.0, patience=5), n)
    store = TrajectoryFiles.create(tmp_path / "trajectory", start)
    on_disk = bytes_per_step(RunRecord(start, tol=0.0, patience=5, store=store), n)
    store.commit()
    store.close()
    assert in_memory > 2000                  # 16 robots: positions, goals, moves, paths as objects
    assert on_disk < 200                     # what is left: the cycle test's digest of each state
    assert np.load(tmp_path / "trajectory" / "positions.npy", mmap_mode="r").shape == (3201, n, 2)


def test_checkpoints_append_and_never_rewrite_the_trajectory(tmp_path, monkeypatch):
    from gridcov import _atomic
    from gridcov.runner import read_summary, run_scenario
    from gridcov.scenario import Scenario

    monkeypatch.setattr("gridcov.runner.execute.CHECKPOINT_S", 0.0)     # a checkpoint after every step
    written, sizes = [], []
    real = _atomic.write_bytes

    def spy(path, data, **kw):
        written.append(str(path))
        return real(path, data, **kw)

    marks = []

    def after_step(event, done, total, detail):
        if event == "step":
            sizes.append((tmp_path / "run" / "trajectory" / "positions.npy").stat().st_size)
            marks.append(len(written))

    monkeypatch.setattr(_atomic, "write_bytes", spy)
    scenario = Scenario.for_map(U, robots={"count": 6}, motion={"iterations": 40, "patience": 1000},
                                output={"animation": False})
    run_scenario(scenario, tmp_path / "run", progress=after_step)
    stepping = written[marks[0]:marks[-1]]                        # the writes between the first and last step
    assert len(stepping) >= 39                                    # a checkpoint after each
    assert not [w for w in written if "trajectory" in w]          # never rewritten whole
    assert {w.rsplit("/", 1)[-1] for w in stepping} == {"summary.json"}
    # each checkpoint's file grew by one step's rows: appended, committed in place
    assert np.all(np.diff(sizes[1:]) == 6 * 2 * 8)
    assert read_summary(tmp_path / "run")["steps"] == 40


def test_rows_after_the_last_checkpoint_are_cut_off_on_resume(tmp_path):
    from gridcov.runner.trajectory import HEADER, TrajectoryFiles
    from gridcov.stepping import RunRecord

    n = 3
    store = TrajectoryFiles.create(tmp_path, np.zeros((n, 2)))
    record = RunRecord(np.zeros((n, 2)), tol=0.0, patience=5, store=store)
    rng = np.random.default_rng(1)
    for t in range(5):
        record.add(fake_step(t, n, rng))
    store.commit()
    kept = record.positions.copy()
    for t in range(5, 9):                    # written, never committed: a run killed here
        record.add(fake_step(t, n, rng))
    store.close()
    again = TrajectoryFiles.open(tmp_path, 5, writable=True)
    assert again.steps == 5
    np.testing.assert_array_equal(again.positions(), kept)
    assert (tmp_path / "positions.npy").stat().st_size == HEADER + 6 * n * 2 * 8
    replayed = RunRecord.replayed(again, tol=0.0, patience=5)
    assert [len(p) for p in replayed.paths[4]] == [2, 2, 2]
    np.testing.assert_array_equal(replayed.trails(5)[1], np.concatenate([[[0.0, 0.0]], replayed.positions[1:, 1]]))
    again.close()


KILL_LATER = """
import sys
import gridcov.runner.execute as e
e.CHECKPOINT_S = 0.05
from gridcov.runner import run_scenario
from gridcov.scenario import Scenario
run_scenario(Scenario.for_map(sys.argv[1], robots={"count": 5}, motion={"iterations": 3000, "patience": 5000},
                              output={"animation": False}), sys.argv[2])
"""


def test_a_run_killed_with_sigkill_resumes_bit_for_bit_from_its_appended_trajectory(tmp_path):
    import json
    import os
    import signal
    import subprocess
    import sys
    import time

    from conftest import ROOT
    import gridcov
    from gridcov.runner import resume_run

    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-c", KILL_LATER, str(U), str(out)],
                            env=dict(os.environ, PYTHONPATH=str(ROOT)))
    try:
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline:
            try:
                if json.loads((out / "summary.json").read_text()).get("steps", 0) >= 300:
                    break
            except (OSError, ValueError):
                pass
            time.sleep(0.05)
        proc.send_signal(signal.SIGKILL)
        assert proc.wait(timeout=60) == -signal.SIGKILL
    finally:
        proc.kill()
    resumed = resume_run(out)
    grid = gridcov.load_map(U).largest_component()
    expected = gridcov.lloyd(grid, gridcov.start_positions(grid, 5, "random", seed=0), iterations=3000,
                             max_speed=1.0, patience=5000)
    np.testing.assert_array_equal(resumed.coverage.positions, expected.positions)
    np.testing.assert_array_equal(resumed.coverage.costs, expected.costs)
