"""Run and sweep folders: nothing lost, nothing mixed.

A run folder is known by its summary (format, run id, manifest), ``--overwrite`` removes
exactly the files of its manifest, temporary files carry the run id, and one process
at a time writes into a folder (an OS lock that dies with its process). Real processes
are killed with SIGKILL here; every wait is bounded.
"""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from gridcov._lock import LOCK_NAME, FolderLock
from gridcov.errors import FolderBusyError, OutputExistsError, ResumeError
from gridcov.runner import read_summary, resume_run, run_scenario
from gridcov.scenario import Scenario

from conftest import ROOT, run_cli
from worlds import u_world

ENV = dict(os.environ, PYTHONPATH=str(ROOT))


@pytest.fixture(scope="module")
def u_map(tmp_path_factory):
    return u_world(tmp_path_factory.mktemp("maps"))


def scenario(map_path, iterations=3, **sections):
    return Scenario.for_map(map_path, robots={"count": 4}, motion={"iterations": iterations},
                            output={"animation": False, **sections.pop("output", {})}, **sections)


def files(folder):
    return [p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file()]


def snapshot(folder):
    return {name: (folder / name).read_bytes() for name in files(folder)}


# -- 1. a marker only gridcov writes; the manifest; temporary names ----------------------------

def test_a_folder_with_a_foreign_summary_json_is_never_overwritten(u_map, tmp_path, capsys):
    """The issue's reproduction: a summary.json that is not gridcov's is not a run folder."""
    folder = tmp_path / "uf"
    folder.mkdir()
    (folder / "summary.json").write_text('{"my": 1}')
    (folder / "positions.csv").write_text("precious")
    before = snapshot(folder)
    status, (_, err) = run_cli(["run", u_map, "--out", folder, "--overwrite", "-q", "--iterations", 2], capsys)
    assert status == 2 and "is not a gridcov run folder" in err and err.count("\n") == 1
    assert snapshot(folder) == before


@pytest.mark.parametrize("forged", [
    {"format": "gridcov-run", "status": "complete"},                                 # no run id
    {"format": "gridcov-run", "run_id": "0" * 32, "manifest": ["../victim.txt"]},    # outside the folder
    {"format": "gridcov-run", "run_id": "0" * 32, "manifest": [".hidden"]},
    {"format": "gridcov-run", "run_id": "not hex", "manifest": []},
])
def test_a_summary_that_gridcov_did_not_write_is_refused(u_map, tmp_path, forged, capsys):
    folder = tmp_path / "run"
    folder.mkdir()
    (folder / "summary.json").write_text(json.dumps(forged))
    (tmp_path / "victim.txt").write_text("precious")
    (folder / ".hidden").write_text("precious")
    with pytest.raises(ResumeError, match="not a gridcov run summary"):
        read_summary(folder)
    status, (_, err) = run_cli(["run", u_map, "--out", folder, "--overwrite", "-q", "--iterations", 2], capsys)
    assert status == 2 and "not a gridcov run folder" in err
    status, (_, err) = run_cli(["run", "--resume", "--out", folder, "-q"], capsys)
    assert status == 2 and "not a gridcov run summary" in err
    assert (tmp_path / "victim.txt").read_text() == "precious" and (folder / ".hidden").read_text() == "precious"


def test_overwrite_removes_exactly_the_runs_manifest(u_map, tmp_path):
    folder = tmp_path / "run"
    first = run_scenario(scenario(u_map, output={"snapshots": [1, 2]}), folder)
    manifest = first.summary["manifest"]
    assert sorted(files(folder)) == manifest                              # the manifest is the folder
    assert {"snapshot_t1s.png", "snapshot_t2s.png", "trajectory/positions.npy", "summary.json"} <= set(manifest)
    # the user's own files, among them names gridcov uses for its temporaries and snapshots
    mine = {"notes.txt": b"mine", ".run.npz.abc123.tmp": b"mine", ".summary.json.k2.tmp": b"mine"}
    for name, data in mine.items():
        (folder / name).write_bytes(data)
    second = run_scenario(scenario(u_map, output={"snapshots": [1]}), folder, overwrite=True)
    assert second.summary["run_id"] != first.summary["run_id"]
    assert not (folder / "snapshot_t2s.png").exists()                  # the old run's, removed
    for name, data in mine.items():
        assert (folder / name).read_bytes() == data
    assert sorted(set(files(folder)) - set(mine)) == second.summary["manifest"]


def test_a_file_named_like_a_run_file_but_not_in_the_manifest_stops_the_overwrite(u_map, tmp_path, capsys):
    folder = tmp_path / "run"
    run_scenario(scenario(u_map), folder)                 # no animation: animation.gif is not the run's
    (folder / "animation.gif").write_bytes(b"the user's GIF")
    (folder / "snapshot_t9s.png").write_bytes(b"the user's picture")
    before = snapshot(folder)
    status, (_, err) = run_cli(["run", u_map, "--out", folder, "--overwrite", "-q", "--iterations", 2], capsys)
    assert status == 2 and "is not in the manifest of the run there" in err
    assert snapshot(folder) == before


def test_redrawing_removes_only_the_runs_own_stale_snapshots(u_map, tmp_path):
    from gridcov.runner import render_run
    from gridcov.scenario import OutputSpec

    folder = tmp_path / "run"
    run_scenario(scenario(u_map, output={"snapshots": [1, 2]}), folder)
    (folder / "snapshot_t7s.png").write_bytes(b"the user's picture")
    render_run(folder, output=OutputSpec(snapshots=(1.0,), animation=False))
    assert not (folder / "snapshot_t2s.png").exists() and (folder / "snapshot_t1s.png").exists()
    assert (folder / "snapshot_t7s.png").read_bytes() == b"the user's picture"
    assert "snapshot_t2s.png" not in read_summary(folder)["manifest"]


KILL_AT_RENAME = """
import os, signal, sys
from pathlib import Path
real_replace = os.replace
def replace(src, dst, *a, **k):
    if Path(dst).name == sys.argv[2] and Path(dst).exists():
        os.kill(os.getpid(), signal.SIGKILL)        # killed with the new file half way in place
    return real_replace(src, dst, *a, **k)
os.replace = replace
from gridcov.runner import run_scenario
from gridcov.scenario import Scenario
run_scenario(Scenario.for_map(sys.argv[1], robots={"count": 4}, motion={"iterations": 400, "patience": 1000},
                              output={"animation": False}), sys.argv[3])
"""


def test_a_killed_runs_temporary_files_are_its_own_and_go_on_resume(u_map, tmp_path):
    """kill -9 while summary.json is being replaced (at a checkpoint): the temporary file
    left behind carries the run id; resuming removes it, never a file of another name."""
    folder = tmp_path / "run"
    code = KILL_AT_RENAME.replace("from gridcov.runner import run_scenario",
                                  "import gridcov.runner.execute as e; e.CHECKPOINT_S = 0.0\n"
                                  "from gridcov.runner import run_scenario")
    proc = subprocess.run([sys.executable, "-c", code, str(u_map), "summary.json", str(folder)], env=ENV,
                          timeout=300, capture_output=True)
    assert proc.returncode == -signal.SIGKILL
    summary = read_summary(folder)
    left = [p.name for p in folder.iterdir() if p.name.startswith(".summary.json.")]
    assert len(left) == 1 and f".{summary['run_id']}." in left[0]
    (folder / ".run.npz.foreign.tmp").write_bytes(b"not this run's")
    resumed = resume_run(folder)
    assert resumed.summary["status"] == "complete"
    assert sorted(p.name for p in folder.iterdir() if p.name.startswith(".")) == [".run.npz.foreign.tmp"]


# -- 2. one writer at a time ------------------------------------------------------------------

HOLD = """
import sys, time
from gridcov._lock import FolderLock
lock = FolderLock(sys.argv[1], sys.argv[2])
print("locked", flush=True)
time.sleep(120)
"""


@pytest.fixture
def holder(tmp_path):
    """A real process holding a folder's lock until it is killed."""
    procs = []

    def hold(folder, what="run"):
        folder.mkdir(parents=True, exist_ok=True)
        proc = subprocess.Popen([sys.executable, "-c", HOLD, str(folder), what], stdout=subprocess.PIPE,
                                text=True, env=ENV)
        procs.append(proc)
        assert proc.stdout.readline().strip() == "locked"
        return proc

    yield hold
    for proc in procs:
        proc.kill()
        proc.wait(timeout=30)
        proc.stdout.close()


def test_a_second_writer_is_refused_naming_the_holder_and_a_killed_holder_leaves_no_lock(u_map, tmp_path,
                                                                                           holder, capsys):
    folder = tmp_path / "run"
    run_scenario(scenario(u_map, iterations=2), folder)
    proc = holder(folder)
    for argv in (["run", u_map, "--out", folder, "--overwrite"], ["run", "--resume", "--out", folder],
                 ["render", folder]):
        status, (_, err) = run_cli([*argv, "-q"], capsys)
        assert status == 2 and err.count("\n") == 1, err
        assert f"in use by gridcov run, process {proc.pid} on " in err
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    assert (folder / LOCK_NAME).exists()                       # the file stays, its lock died
    status, (_, err) = run_cli(["run", u_map, "--out", folder, "--overwrite", "-q", "--iterations", 2], capsys)
    assert status == 0, err
    assert not (folder / LOCK_NAME).exists()


def test_two_runs_started_together_never_mix(u_map, tmp_path):
    """The issue's reproduction: two runs of different seeds into one folder at once."""
    folder = tmp_path / "same"
    argv = [sys.executable, "-m", "gridcov", "run", str(u_map), "--out", str(folder), "--robots", "4",
            "--iterations", "5", "--no-animation", "-q"]
    procs = [subprocess.Popen(argv + ["--seed", str(seed)], stderr=subprocess.PIPE, text=True, env=ENV)
             for seed in (1, 2)]
    results = [(p.wait(timeout=300), p.stderr.read()) for p in procs]
    for p in procs:
        p.stderr.close()
    assert sorted(code for code, _ in results) == [0, 2], results
    loser = next(err for code, err in results if code == 2)
    assert "in use by gridcov run, process" in loser or "output folder exists" in loser
    summary = read_summary(folder)
    np.testing.assert_array_equal(np.load(folder / "trajectory" / "positions.npy")[0], summary["start"])
    with np.load(folder / "labels.npz") as z:
        np.testing.assert_array_equal(z["sites"], np.loadtxt(folder / "positions.csv", delimiter=",", skiprows=1)
                                      [-4:, 3:5])


def test_a_second_sweep_on_a_folder_is_refused_naming_the_holder(tmp_path, holder, u_map):
    from gridcov import sweep as sweeps

    path = tmp_path / "s.toml"
    path.write_text(f'[motion]\niterations = 2\n[sweep]\ndir = "out"\nmaps = ["{u_map}"]\nrobots = [2, 3]\n')
    grid = sweeps.load_sweep(path)
    proc = holder(tmp_path / "out", "sweep")
    with pytest.raises(FolderBusyError, match=f"in use by gridcov sweep, process {proc.pid} on "):
        sweeps.run_sweep(grid, workers=1)
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == [LOCK_NAME]      # nothing written
    assert len(sweeps.plan(grid)["todo"]) == 2                                              # reading is not writing


def test_the_lock_is_exclusive_within_one_process_too(tmp_path):
    first = FolderLock(tmp_path, "run")
    with pytest.raises(FolderBusyError, match=f"process {os.getpid()} "):
        FolderLock(tmp_path, "run")
    first.release()
    with FolderLock(tmp_path, "sweep") as again:
        assert again.held
    assert not (tmp_path / LOCK_NAME).exists()


def test_a_dangling_symlink_as_out_is_one_line(u_map, tmp_path, capsys):
    link = tmp_path / "dl"
    link.symlink_to(tmp_path / "missing" / "x")
    status, (_, err) = run_cli(["run", u_map, "--out", link, "-q", "--iterations", 1], capsys)
    assert status == 2 and err.count("\n") == 1
    assert f"{link}: a symbolic link to {tmp_path / 'missing' / 'x'}, which does not exist" in err
    with pytest.raises(OutputExistsError):
        run_scenario(scenario(u_map), link)
    assert link.is_symlink() and not (tmp_path / "missing").exists()
