"""No traceback for valid input or a failing disk: ``--iterations 0``, file names that are
not UTF-8, a full disk, a read-only folder, a write that fails half way.

A full disk and a read-only folder are real (a small tmpfs, a read-only tmpfs, each in
a private mount namespace) where this machine allows mounts, and injected at the write
call everywhere.
"""

import errno
import json
import os
import pathlib
import re
from pathlib import Path
import shutil
import subprocess
import sys

import numpy as np
import pytest

from gridcov import _atomic
from gridcov.errors import OutputWriteError
from gridcov.runner import RunInterrupted, read_summary, resume_run, run_scenario
from gridcov.scenario import Scenario

from conftest import ROOT, run_cli
from worlds import u_world

ENV = dict(os.environ, PYTHONPATH=str(ROOT))


@pytest.fixture(scope="module")
def u_map(tmp_path_factory):
    return u_world(tmp_path_factory.mktemp("maps"))


# -- the atomic writer ------------------------------------------------------------------------

@pytest.mark.parametrize("fault", [lambda: OSError(errno.ENOSPC, "No space left on device"), KeyboardInterrupt])
@pytest.mark.parametrize("write", [
    lambda path: _atomic.write_bytes(path, b"new" * 1000, overwrite=True),
    lambda path: _atomic.write_json(path, {"new": list(range(500))}, overwrite=True),
    lambda path: _atomic.write_npz(path, {"new": np.arange(500)}, overwrite=True),
])
def test_a_write_failing_half_way_leaves_the_previous_file_whole(tmp_path, monkeypatch, write, fault):
    fault = fault()
    target = tmp_path / "file.out"
    target.write_bytes(b"the previous content")
    real = pathlib.Path.write_bytes
    half = {}

    def write_half(self, data):
        real(self, bytes(data)[: len(data) // 2])       # the first half is on disk...
        half["path"] = self
        raise fault                                     # ...then the disk fills, or Ctrl-C

    monkeypatch.setattr(pathlib.Path, "write_bytes", write_half)
    with pytest.raises(type(fault)) as caught:
        write(target)
    monkeypatch.undo()
    assert half["path"].parent == tmp_path and half["path"] != target
    assert target.read_bytes() == b"the previous content"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file.out"]       # no temporary left
    if isinstance(fault, OSError):
        assert caught.value.filename == str(target)                           # named as the user knows it


# -- a full disk, a read-only folder: injected ------------------------------------------------

def fill_disk_at(monkeypatch, name, after=0):
    """Every write of ``name`` (and every write after it) fails as on a full disk: the
    injection is at the atomic writer's writes (whole files and files written in chunks)."""
    real = pathlib.Path.write_bytes
    state = {"seen": 0, "full": False, "names": []}

    def check(path):
        if Path(path).name.startswith(f".{name}."):
            state["names"].append(Path(path).name)
            state["seen"] += 1
            state["full"] = state["full"] or state["seen"] > after
        if state["full"]:
            raise OSError(errno.ENOSPC, "No space left on device")

    def write(self, data):
        check(self)
        return real(self, data)

    def open_checked(path, mode="r", *args, **kwargs):
        if "w" in mode:
            check(path)
        return open(path, mode, *args, **kwargs)

    monkeypatch.setattr(pathlib.Path, "write_bytes", write)
    monkeypatch.setattr(_atomic, "open", open_checked, raising=False)
    return state


@pytest.mark.parametrize("name, kept", [
    ("map.pgm", "kept: the run's inputs and summary in"),
    ("positions.csv", "kept: the first 12 steps in"),
    ("partition.png", "kept: the whole run of 12 steps and its data in"),
])
def test_a_full_disk_is_one_line_naming_the_path_and_what_was_kept_then_resume_finishes(
        u_map, tmp_path, monkeypatch, capsys, name, kept):
    out = tmp_path / "run"
    argv = ["run", u_map, "--out", out, "--robots", 4, "--iterations", 12, "--no-animation", "-q"]
    fill_disk_at(monkeypatch, name)
    status, (_, err) = run_cli(argv, capsys)
    monkeypatch.undo()
    assert status == 1 and err.count("\n") == 1, err
    assert re.match(rf"gridcov run: error: {re.escape(str(out / name))}: cannot write( the map)? \(No space left "
                    rf"on device\); {kept}", err), err
    assert f"gridcov run --resume --out {out}" in err
    assert read_summary(out)["status"] == "partial"
    assert not [p for p in out.iterdir() if p.name.startswith(".")]        # nothing half written
    status, (_, err) = run_cli(["run", "--resume", "--out", out, "-q"], capsys)
    assert status == 0, err
    clean = tmp_path / "clean"
    assert run_cli(argv[:3] + [clean] + argv[4:], capsys)[0] == 0
    for data in ("positions.csv", "cost.csv"):
        assert (out / data).read_bytes() == (clean / data).read_bytes()


def test_a_read_only_folder_is_one_line_and_nothing_is_written(u_map, tmp_path, monkeypatch, capsys):
    out = tmp_path / "ro" / "run"
    real_mkdir = pathlib.Path.mkdir

    def read_only(self, *args, **kwargs):
        if tmp_path / "ro" in (self, *self.parents):
            raise OSError(errno.EROFS, "Read-only file system", str(self))
        return real_mkdir(self, *args, **kwargs)

    monkeypatch.setattr(pathlib.Path, "mkdir", read_only)
    status, (_, err) = run_cli(["run", u_map, "--out", out, "--iterations", 2, "-q"], capsys)
    assert status == 1 and err.strip() == f"gridcov run: error: {out}: cannot write (Read-only file system); " \
                                          f"nothing was written"


def test_a_sweep_on_a_full_disk_keeps_its_rows_in_one_line(tmp_path, monkeypatch, u_map):
    pytest.importorskip("distributed")
    from gridcov import sweep as sweeps

    path = tmp_path / "s.toml"
    path.write_text(f'[motion]\niterations = 2\n[sweep]\ndir = "out"\nmaps = ["{u_map}"]\nrobots = [2, 3]\n')
    state = fill_disk_at(monkeypatch, "sweep.json", after=1)   # the session starts, then the disk is full
    with pytest.raises(OutputWriteError, match=r"cannot write \(No space left on device\); kept: every "
                                               r"finished row"):
        sweeps.run_sweep(sweeps.load_sweep(path), workers=1)
    monkeypatch.undo()
    sweep_id = json.loads((tmp_path / "out" / "sweep.json").read_text())["sweep_id"]
    assert state["names"] and all(f".sweep.json.{sweep_id}." in n for n in state["names"])   # its own names


# -- the same, on real file systems -------------------------------------------------------------

def in_mount(tmp_path, options, argv):
    """``argv`` run with a fresh tmpfs (``options``) at tmp_path/mnt, in a mount namespace
    of its own (nothing to clean up); None where this machine allows no such mount."""
    if shutil.which("unshare") is None:
        return None
    mnt = tmp_path / "mnt"
    mnt.mkdir(exist_ok=True)
    probe = subprocess.run(["unshare", "-m", "sh", "-c", f"mount -t tmpfs -o {options} tmpfs {mnt}"],
                           capture_output=True, timeout=30)
    if probe.returncode != 0:
        return None
    script = f"mount -t tmpfs -o {options} tmpfs {mnt} && exec \"$@\""
    return subprocess.run(["unshare", "-m", "sh", "-c", script, "sh", *map(str, argv)], capture_output=True,
                          text=True, env=ENV, timeout=300)


@pytest.mark.parametrize("options, reason", [("size=64k", "No space left on device"),
                                             ("ro,size=1m", "Read-only file system")])
def test_a_real_full_disk_and_read_only_folder(u_map, tmp_path, options, reason):
    out = tmp_path / "mnt" / "run"
    proc = in_mount(tmp_path, options, [sys.executable, "-m", "gridcov", "run", u_map, "--out", out,
                                        "--robots", 4, "--iterations", 30, "-q"])
    if proc is None:
        pytest.skip("this machine allows no tmpfs mount in a private namespace (the injected tests cover it)")
    assert proc.returncode == 1, proc.stderr
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
    assert f"cannot write ({reason}); " in proc.stderr and str(out) in proc.stderr


# -- valid inputs that crashed -----------------------------------------------------------------

def test_zero_iterations_write_the_start_state_only(u_map, tmp_path, capsys):
    for extra in ([], ["--deploy"]):
        out = tmp_path / f"zero{len(extra)}"
        status, (_, err) = run_cli(["run", u_map, "--out", out, "--robots", 4, "--iterations", 0, "-q", *extra], capsys)
        assert status == 0, err
        summary = read_summary(out)
        assert summary["status"] == "complete" and summary["steps"] == 0
        positions = np.load(out / "trajectory" / "positions.npy")
        assert positions.shape == (1, 4, 2)
        np.testing.assert_array_equal(positions[0], summary["start"])
        assert len((out / "positions.csv").read_text().splitlines()) == 1 + 4
        assert (out / "animation.gif").exists() and (out / "partition.png").exists()


def test_zero_iterations_resume(u_map, tmp_path, capsys):
    out = tmp_path / "run"
    scenario = Scenario.for_map(u_map, robots={"count": 4}, motion={"iterations": 0})

    def stop_while_drawing(event, done, total, detail):
        if event == "render":
            raise KeyboardInterrupt

    with pytest.raises(RunInterrupted):
        run_scenario(scenario, out, progress=stop_while_drawing)
    assert read_summary(out)["status"] == "partial"
    status, (_, err) = run_cli(["run", "--resume", "--out", out, "-q"], capsys)
    assert status == 0, err
    assert read_summary(out)["steps"] == 0 and (out / "animation.gif").exists()
    with pytest.raises(Exception, match="complete"):
        resume_run(out)


def test_a_map_file_name_that_is_not_utf8_is_drawn_safely(u_map, tmp_path, capsys):
    name = os.fsdecode(b"m\xff$x$")
    try:
        shutil.copy(u_map.with_suffix(".pgm"), tmp_path / f"{name}.pgm")
    except (OSError, UnicodeError):
        pytest.skip("this file system refuses names that are not UTF-8")
    out = tmp_path / os.fsdecode(b"out\xfe")
    status, (_, err) = run_cli(["run", tmp_path / f"{name}.pgm", "--out", out, "--robots", 3, "--iterations", 2,
                       "--snapshots", "1"], capsys)
    assert status == 0, err
    summary = read_summary(out)
    assert summary["status"] == "complete" and summary["name"] == name
    assert {"partition.png", "snapshot_t1s.png", "animation.gif", "cost.png"} <= set(summary["files"])
    assert json.loads((out / "summary.json").read_text())["inputs"]["map"]["path"] == str(tmp_path / f"{name}.pgm")


def test_an_animation_into_a_relative_folder_leaves_the_folder_whole(tmp_path, monkeypatch):
    """The MP4's private folder (for names that are not UTF-8) is the only folder ever
    removed: a relative target once made the run folder look like one."""
    from gridcov.encode import AnimationWriter

    monkeypatch.chdir(tmp_path)
    Path("run").mkdir()
    Path("run/summary.json").write_text("{}")
    writer = AnimationWriter(Path("run/animation.gif"), Path("run/animation.mp4"), fps=5)
    for k in range(3):
        writer.add(np.full((32, 48, 3), 40 * k, np.uint8))
    written = writer.close()
    assert written["gif"] is not None
    assert {"summary.json", "animation.gif"} <= {p.name for p in Path("run").iterdir()}
    assert not [p for p in Path("run").iterdir() if p.name.startswith(".")]
