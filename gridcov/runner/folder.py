"""A run folder: the files it holds, its summary, claiming it, its saved inputs and the
trajectory (``trajectory/``).

Invariants: a run folder is one whose ``summary.json`` has gridcov's format, a run id
and a manifest (checked on every read); one process at a time writes into it (an OS
file lock, :mod:`gridcov._lock`); a folder is claimed only if it is new, empty, or (with
``overwrite``) a run folder, and then exactly the files of its manifest are removed,
never a file that run did not write; every file is named in the manifest before it is
written, and written whole (atomically, its temporary name carrying the run id), except the
trajectory, which grows (:mod:`~gridcov.runner.trajectory`) and holds a
:class:`~gridcov.stepping.RunRecord` at full precision, so a run resumed from it
continues bit for bit.
"""

from __future__ import annotations

import contextlib
import fnmatch
import json
import math
import os
import re
import secrets
from pathlib import Path

import numpy as np

from .. import density as densities
from .._atomic import temporaries_of, temporary_names, write_json, write_npz
from .._lock import LOCK_NAME, FolderLock, write_error
from ..errors import GridcovError, OutputExistsError, ResumeError
from ..maps import load_map, save_map
from ..scenario import Scenario
from ..run_pictures import snapshot_name
from ..stepping import RunRecord
from .inputs import Inputs, make_density
from .trajectory import TrajectoryFiles

FILES = {
    "summary.json": "inputs, versions, status, convergence, costs, timings",
    "trajectory/positions.npy": "(T+1, N, 2) positions after t steps, full precision (what --resume reads)",
    "trajectory/cost.npy": "(T,) H before each step",
    "trajectory/moved.npy": "(T, N) metres travelled per step",
    "trajectory/goals.npy": "(T, N, 2) each robot's goal per step",
    "trajectory/detection.npy": "(T,) detection value per step (NaN without sensing)",
    "trajectory/covered_fraction.npy": "(T,) covered fraction per step (NaN without sensing)",
    "trajectory/step_seconds.npy": "(T,) seconds per step",
    "trajectory/path_ends.npy": "(T, N) end of each travelled polyline in path_points.npy",
    "trajectory/path_points.npy": "(P, 2) the travelled polylines, one after the other",
    "trajectory/team.npz": "weighted cells or a moving density: per-step weights and shares, adapting flags, state keys",
    "positions.csv": "step, time_s, robot, x_m, y_m for every step",
    "cost.csv": "step, time_s, cost, max_moved_m (and detection, covered_fraction) per step",
    "labels.npz": "final labels, distance, sites, goals, centroids, area, mass, cell_cost, neighbors",
    "labels.png": "final partition, one pixel per cell, cell i in colour i of gridcov.render.cell_colors",
    "partition.png": "final partition with robots, goals and trajectories",
    "snapshots.png": "the partition at the snapshot times, side by side",
    "cost.png": "cost per step",
    "animation.gif": "the whole run",
    "animation.mp4": "the whole run (MPEG-4), where OpenCV can encode it",
    "map.yaml": "the map the team ran on (ROS map_server), with map.pgm",
    "map.pgm": "the map image that map.yaml names",
    "density.npz": "the density, when not uniform (a moving one: at the start)",
    "dropped.npz": "the free cells largest_component dropped (a mask of the map), when any were",
    "shares.csv": "weighted cells: step, time_s, robot, weight, share (of the mass), target per step",
    "shares.png": "balanced team: each robot's mass share against its target over the run, and at the end",
    "deploy.npz": "with [deploy]: each robot's goal and its path there (points, offsets)",
}


SNAPSHOT_GLOB = "snapshot_t*s.png"
#: The sub-folder of a run's growing trajectory files.
TRAJECTORY = "trajectory"
#: In it, what a team that adapts more than positions keeps per step (rewritten at a checkpoint).
TEAM_FILE = "team.npz"

FORMAT = "gridcov-run"
#: 2: summary.json carries a run id and the manifest of the files the run wrote.
FORMAT_VERSION = 2
_RUN_ID = re.compile(r"[0-9a-f]{32}")


def read_summary(out: Path) -> dict:
    """The summary of the run in ``out``, checked to be one gridcov wrote: its format,
    its run id and its manifest (file names inside the folder only)."""
    path = Path(out) / "summary.json"
    if not Path(out).is_dir():
        raise ResumeError(f"{out}: no such run folder")
    if not path.exists():
        raise ResumeError(f"{out}: not a gridcov run folder (no summary.json)")
    try:
        summary = json.loads(path.read_text(encoding="utf-8"))
    except (ValueError, UnicodeDecodeError) as exc:
        raise ResumeError(f"{path}: not readable JSON ({exc})") from None
    except OSError as exc:
        raise ResumeError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    if not isinstance(summary, dict) or summary.get("format") != FORMAT:
        raise ResumeError(f"{path}: not a gridcov run summary")
    run_id, manifest = summary.get("run_id"), summary.get("manifest")
    if not isinstance(run_id, str) or not _RUN_ID.fullmatch(run_id) or not isinstance(manifest, list) or \
            not all(isinstance(name, str) and _inside(name) for name in manifest):
        raise ResumeError(f"{path}: not a gridcov run summary of format {FORMAT_VERSION} (no run id and "
                          f"manifest: written by hand, or by an earlier gridcov); gridcov leaves this folder "
                          f"alone; move it away or choose another folder")
    return summary


def _inside(name: str) -> bool:
    """A manifest entry: a plain relative path inside the folder, no hidden part."""
    parts = name.split("/")
    return 0 < len(parts) <= 2 and all(p and not p.startswith(".") and "\\" not in p for p in parts)


def _may_write(name: str) -> bool:
    """Whether a run may write a file of this name (a file of that name gridcov did not
    write stops a new run: it would be replaced)."""
    return name in FILES or fnmatch.fnmatch(name, SNAPSHOT_GLOB)


def _entries(out: Path) -> list[str]:
    return sorted(e.name for e in out.iterdir() if e.name != LOCK_NAME)


class RunFolder:
    """A run folder held by this process: the lock, the summary and its manifest.

    Every file the run writes is named in the manifest before it is written
    (:meth:`expect`); ``--overwrite`` later removes exactly those. While inside a
    ``with`` block, temporary files carry the run id.
    """

    def __init__(self, path: Path, lock: FolderLock, summary: dict):
        self.path = path
        self.lock = lock
        self.summary = summary
        self.saved_steps = 0       # the steps the folder's record holds (what a failure keeps)
        self._names = contextlib.ExitStack()

    @property
    def run_id(self) -> str:
        return self.summary["run_id"]

    def expect(self, *names: str) -> None:
        """Name files in the manifest before writing them (saves the summary if new)."""
        listed = self.summary["manifest"]
        new = [n for n in names if n not in listed]
        if new:
            listed.extend(new)
            listed.sort()
            self.save()

    def save(self) -> None:
        """Write summary.json (atomically)."""
        if "summary.json" not in self.summary["manifest"]:
            self.summary["manifest"] = sorted([*self.summary["manifest"], "summary.json"])
        write_json(self.path / "summary.json", self.summary, overwrite=True)

    def discard(self, names) -> None:
        """Remove files of the manifest that this run no longer has (stale snapshots)."""
        listed = self.summary["manifest"]
        for name in names:
            if name in listed:
                with contextlib.suppress(FileNotFoundError):
                    (self.path / name).unlink()
                listed.remove(name)
        self.save()

    def settle_manifest(self) -> None:
        """Drop from the manifest what was expected but never written (no MP4 encoder)."""
        self.summary["manifest"] = sorted(n for n in self.summary["manifest"] if (self.path / n).exists()
                                          or n == "summary.json")

    def release(self) -> None:
        self._names.close()
        self.lock.release()

    def __enter__(self) -> "RunFolder":
        self._names.enter_context(temporary_names(self.run_id))
        return self

    def __exit__(self, *exc) -> None:
        self.release()


def claim_folder(out: Path, overwrite: bool, summary: dict | None = None) -> RunFolder:
    """Lock ``out`` for a new run and return it, the summary saved there with a new run
    id (``summary``'s other keys kept). ``out`` must be new, empty, or (with
    ``overwrite``) a gridcov run folder, whose own files (its manifest) are removed and
    nothing else; a folder in use by another process is refused naming it."""
    out = Path(out)
    if out.is_symlink() and not out.exists():
        raise OutputExistsError(f"{out}: a symbolic link to {os.readlink(out)!s}, which does not exist; "
                                f"create the folder it points to, remove the link or choose another folder")
    if out.exists() and not out.is_dir():
        raise OutputExistsError(f"{out}: exists and is not a folder")
    if out.is_dir() and _entries(out) and (out / LOCK_NAME).exists():
        FolderLock(out).release()           # refuses a folder in use before judging its files
    if out.is_dir() and _entries(out):
        _check_replaceable(out, overwrite)  # before anything is created or locked
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise write_error(out, exc, "nothing was written") from None
    lock = FolderLock(out, "run")
    try:
        if _entries(out):
            old = _check_replaceable(out, overwrite)     # again, now that the folder is ours
            for name in sorted(old["manifest"], key=lambda n: -n.count("/")):
                with contextlib.suppress(FileNotFoundError):
                    (out / name).unlink()
            for name in {n.split("/")[0] for n in old["manifest"] if "/" in n}:
                with contextlib.suppress(OSError):
                    (out / name).rmdir()
            for tmp in temporaries_of(out, old["run_id"]):
                tmp.unlink()
        folder = RunFolder(out, lock, {"format": FORMAT, "format_version": FORMAT_VERSION,
                                       "run_id": secrets.token_hex(16), "manifest": [], **(summary or {})})
        with temporary_names(folder.run_id):
            folder.save()
    except OSError as exc:
        lock.release()
        if isinstance(exc, GridcovError):
            raise
        raise write_error(out, exc, "nothing of the new run was written") from None
    except BaseException:
        lock.release()
        raise
    return folder


def _check_replaceable(out: Path, overwrite: bool) -> dict:
    """The summary of the run in ``out`` when ``overwrite`` may replace it; else refuse."""
    try:
        old = read_summary(out)
    except ResumeError as exc:
        reason = "no summary.json" if not (out / "summary.json").exists() else str(exc).split(": ", 1)[-1]
        raise OutputExistsError(f"{out}: exists and is not a gridcov run folder ({reason}); refusing to "
                                f"write into it; choose another output folder") from None
    if not overwrite:
        hint = ", or continue it with resume_run()" if old.get("status") == "partial" else ""
        raise OutputExistsError(f"{out}: output folder exists; pass overwrite=True to replace it{hint}")
    own = set(old["manifest"]) | {n.split("/")[0] for n in old["manifest"]} | \
        {t.name for t in temporaries_of(out, old["run_id"])}
    foreign = [n for n in _entries(out) if n not in own and (_may_write(n) or n == TRAJECTORY)]
    if foreign:
        raise OutputExistsError(f"{out}: {foreign[0]} is not in the manifest of the run there (gridcov did "
                                f"not write it) but is named like a file a run writes; move it away or choose "
                                f"another output folder")
    return old


def open_folder(out: Path) -> RunFolder:
    """Lock the existing run folder ``out`` to continue or redraw it; removes what a
    killed session of the same run left half written (its temporary files)."""
    out = Path(out)
    read_summary(out)                        # a clear error before anything is locked
    lock = FolderLock(out, "run")
    try:
        summary = read_summary(out)
        for tmp in temporaries_of(out, summary["run_id"]):
            tmp.unlink()
    except BaseException:
        lock.release()
        raise
    return RunFolder(out, lock, summary)


def prepare_pictures(folder: RunFolder, output) -> None:
    """Name the pictures about to be drawn in the manifest and remove the run's own
    snapshots of other times (a file gridcov did not write is never touched)."""
    snaps = [snapshot_name(t) for t in output.snapshots]
    stale = [n for n in folder.summary["manifest"] if fnmatch.fnmatch(n, SNAPSHOT_GLOB) and n not in snaps]
    if stale:
        folder.discard(stale)
    names = ["partition.png", "cost.png", *snaps, *(["snapshots.png"] if snaps else [])]
    if output.animation:
        names += ["animation.gif"] + (["animation.mp4"] if output.mp4 else [])
    folder.expect(*names)


def output_dir(scenario: Scenario, out_dir=None) -> Path:
    """Where a scenario's run is written: ``out_dir``, else ``[output] dir``, else
    ``runs/<name>`` in the current folder (see :func:`default_name`; spaces and the like
    as underscores)."""
    if out_dir is not None:
        return Path(out_dir)
    if scenario.output.dir is not None:
        return scenario.output.dir
    return Path("runs") / re.sub(r"[^A-Za-z0-9._-]+", "_", default_name(scenario))


def default_name(scenario: Scenario) -> str:
    """The scenario's name, else its map's (see :func:`map_name`)."""
    return scenario.name or map_name(scenario.map.path)


def map_name(path) -> str:
    """A map's name: its file's stem, or for a ROS map called ``map.yaml`` the name of its
    folder (two ROS maps must not both be "map")."""
    path = Path(path)
    if path.stem.lower() == "map" and path.resolve().parent.name:
        return path.resolve().parent.name
    return path.stem


def save_inputs(out: Path, inputs: Inputs) -> None:
    for name in ("map.yaml", "map.pgm"):
        if (out / name).exists():
            (out / name).unlink()
    if inputs.density is not None:     # a moving one: its field at the start
        write_npz(out / "density.npz", {"density": inputs.field_at(0.0)}, compressed=True, overwrite=True)
    if inputs.dropped is not None:
        write_npz(out / "dropped.npz", {"dropped": inputs.dropped}, compressed=True, overwrite=True)
    if inputs.plan is not None:
        goals, paths = inputs.plan
        write_npz(out / "deploy.npz", {"goals": goals, "path_points": np.concatenate(paths),
                                       "path_offsets": np.cumsum([0] + [len(p) for p in paths])}, overwrite=True)
    save_map(inputs.grid, out / "map.yaml", overwrite=True)


def inputs_from_folder(out: Path, scenario: Scenario, summary: dict) -> Inputs | None:
    """The inputs a run saved, or None when it was interrupted before saving them."""
    if not (out / "map.yaml").exists() or "start" not in summary:
        return None
    plan = None
    if scenario.deploy is not None:
        if not (out / "deploy.npz").exists():
            return None
        with np.load(out / "deploy.npz", allow_pickle=False) as z:
            cuts = z["path_offsets"]
            plan = (z["goals"], tuple(z["path_points"][a:b] for a, b in zip(cuts[:-1], cuts[1:])))
    grid = load_map(out / "map.yaml")
    field = None
    if scenario.density.kind in ("moving_gaussian", "frames"):
        field = make_density(scenario, grid, str(out / "summary.json"))[0]
    elif scenario.density.kind != "uniform":
        with np.load(out / "density.npz", allow_pickle=False) as z:
            field = densities.from_array(grid, z["density"])
    dropped = None
    if (out / "dropped.npz").exists():
        with np.load(out / "dropped.npz", allow_pickle=False) as z:
            dropped = z["dropped"].astype(bool)
    start = np.array(summary["start"], dtype=np.float64)
    return Inputs(scenario, grid, field, start, summary.get("inputs", {}), plan, dropped)


def trajectory_files() -> list[str]:
    """The manifest names of a run's trajectory files."""
    return [f"{TRAJECTORY}/{name}" for name in (*TrajectoryFiles.NAMES, TEAM_FILE)]


def new_record(folder: RunFolder, start, tol: float, patience: int, rule=None) -> RunRecord:
    """A record for a new run, its steps in growing files of the folder (named in the
    manifest first); ``rule``: the team's own stop rule."""
    folder.expect(*trajectory_files())
    return RunRecord(start, tol=tol, patience=patience, rule=rule,
                     store=TrajectoryFiles.create(folder.path / TRAJECTORY, start))


def saved_steps(summary: dict) -> int:
    """The steps a run folder's trajectory holds for sure (committed at a checkpoint)."""
    return int(summary.get("steps") or 0)


def load_record(out: Path, summary: dict, tol: float, patience: int, *, writable: bool = False,
                stages: int = 1) -> RunRecord:
    """The record a run folder holds (its committed steps; with ``writable``, rows
    written after the last checkpoint are cut off, to be stepped again), its stop rule
    replayed step by step."""
    store = TrajectoryFiles.open(Path(out) / TRAJECTORY, saved_steps(summary), writable=writable)
    final = summary.get("final_state")
    if final is not None:
        final = tuple(math.nan if v is None else float(v) for v in final)
    return RunRecord.replayed(store, tol=tol, patience=patience, final=final, stages=stages, **_read_team(Path(out)))


def _write_team(folder: "RunFolder", record: RunRecord) -> None:
    """The team's per-step values besides the trajectory (weights, shares), its adapting
    flags and state keys: small, and only for a team that adapts more than positions."""
    if not (record.extra_names or record.rule.start_state is not None or any(record.adapting)):
        return
    write_npz(folder.path / TRAJECTORY / TEAM_FILE, {
        "adapting": np.array(record.adapting, dtype=bool),
        "state_keys": np.array([_hex(k) for k in record.state_keys], dtype=str),
        "start_state": np.array(_hex(record.rule.start_state)),
        **{f"extra_{name}": np.array(record.extra(name)) for name in record.extra_names},
    }, overwrite=True)


def _read_team(out: Path) -> dict:
    path = out / TRAJECTORY / TEAM_FILE
    if not path.exists():
        return {}
    with np.load(path, allow_pickle=False) as z:
        data = {k: z[k] for k in z.files}
    return {"adapting": data["adapting"], "state_keys": [_unhex(str(k)) for k in data["state_keys"]],
            "start_state": _unhex(str(data["start_state"])),
            "extras": {k[len("extra_"):]: list(v) for k, v in data.items() if k.startswith("extra_")}}


def _hex(key: bytes | None) -> str:
    return "-" if key is None else key.hex()


def _unhex(text: str) -> bytes | None:
    return None if text == "-" else bytes.fromhex(text)


def checkpoint(folder: RunFolder, record: RunRecord, note: str) -> None:
    """Append what the record holds since the last checkpoint to its files, then say so
    in summary.json (the steps it holds, and once finished its final state)."""
    record.store.commit()
    _write_team(folder, record)
    folder.saved_steps = record.steps
    folder.summary.update(status="partial", note=note, steps=record.steps,
                          final_state=None if record.final is None else list(record.final))
    folder.save()


__all__ = ["FILES", "SNAPSHOT_GLOB", "RunFolder", "prepare_pictures", "read_summary", "claim_folder", "open_folder",
           "output_dir", "default_name", "map_name", "save_inputs", "inputs_from_folder", "new_record", "load_record",
           "checkpoint", "trajectory_files", "saved_steps", "TRAJECTORY"]
