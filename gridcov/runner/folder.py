"""A run folder: the files it holds, its summary, claiming it, its saved inputs and the
trajectory (``run.npz``).

Invariants: a folder is claimed only if it is new, empty, or (with ``overwrite``) a
gridcov run folder, and then only gridcov's own files in it are removed; every file is
written whole (atomically); ``run.npz`` holds a :class:`~gridcov.stepping.RunRecord` at
full precision, so a run resumed from it continues bit for bit.
"""

from __future__ import annotations

import contextlib
import json
import math
import re
from pathlib import Path

import numpy as np

from .. import density as densities
from .._atomic import write_json, write_npz
from ..errors import GridcovError, OutputExistsError, ResumeError
from ..maps import load_map, save_map
from ..scenario import Scenario
from ..stepping import RunRecord, Step, StopRule
from .inputs import Inputs, make_density

FILES = {
    "summary.json": "inputs, versions, status, convergence, costs, timings",
    "run.npz": "positions (T+1, N, 2), cost, goals, moved and travelled paths per step, full precision",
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
    "deploy.npz": "with [deploy]: each robot's goal and its path there (points, offsets)",
}


SNAPSHOT_GLOB = "snapshot_t*s.png"


def write_summary(out: Path, summary: dict) -> None:
    write_json(out / "summary.json", summary, overwrite=True)


def read_summary(out: Path) -> dict:
    path = Path(out) / "summary.json"
    if not Path(out).is_dir():
        raise ResumeError(f"{out}: no such run folder")
    if not path.exists():
        raise ResumeError(f"{out}: not a gridcov run folder (no summary.json)")
    try:
        summary = json.loads(path.read_text(encoding="utf-8"))
    except (ValueError, UnicodeDecodeError) as exc:
        raise ResumeError(f"{path}: not readable JSON ({exc})") from None
    if not isinstance(summary, dict) or summary.get("format") != "gridcov-run":
        raise ResumeError(f"{path}: not a gridcov run summary")
    return summary


def owned_files(out: Path) -> list[Path]:
    found = [out / name for name in FILES if (out / name).exists()]
    found += sorted(out.glob(SNAPSHOT_GLOB)) + sorted(out.glob(".*.tmp*"))
    return found


def claim_folder(out: Path, overwrite: bool) -> None:
    """Make ``out`` ready for a new run: refuse an existing non-empty folder unless
    ``overwrite``, and even then one that is not a gridcov run folder."""
    if out.exists():
        if not out.is_dir():
            raise OutputExistsError(f"{out}: exists and is not a folder")
        if any(out.iterdir()):
            is_run = (out / "summary.json").exists()
            if not overwrite:
                hint = ""
                if is_run:
                    with contextlib.suppress(GridcovError):
                        if read_summary(out).get("status") == "partial":
                            hint = ", or continue it with resume_run()"
                raise OutputExistsError(f"{out}: output folder exists; pass overwrite=True "
                                        f"to replace it{hint}")
            if not is_run:
                raise OutputExistsError(f"{out}: exists and is not a gridcov run folder (no summary.json); "
                                        f"refusing to overwrite it; choose another output folder")
            for f in owned_files(out):
                f.unlink()
    out.mkdir(parents=True, exist_ok=True)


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


def save_record(record: RunRecord, path: Path) -> None:
    """Write ``run.npz``: positions, costs, goals, moves, travelled paths (points and
    offsets), sensing values and step times, and whether the run finished."""
    paths = [p for step in record.paths for p in step]
    index = np.zeros(len(paths) + 1, dtype=np.int64)
    index[1:] = np.cumsum([len(p) for p in paths])
    write_npz(path, {
        "positions": record.positions,
        "cost": record.costs,
        "goals": record.goals,
        "moved": record.moved,
        "path_points": np.concatenate(paths) if paths else np.empty((0, 2)),
        "path_index": index,
        "detection": record.detection,
        "covered_fraction": record.covered_fraction,
        "step_seconds": record.step_seconds,
        "finished": np.array(record.finished),
        # a team that adapts more than its positions (weighted cells, a moving density)
        "adapting": np.array(record.adapting, dtype=bool),
        "state_keys": np.array([_hex(k) for k in record.state_keys], dtype=str),
        "start_state": np.array(_hex(record.rule.start_state)),
        **{f"extra_{name}": np.array(record.extra(name)) for name in record.extra_names},
    }, overwrite=True)


def _hex(key: bytes | None) -> str:
    return "-" if key is None else key.hex()


def _unhex(text: str) -> bytes | None:
    return None if text == "-" else bytes.fromhex(text)


def load_record(path: Path, tol: float, patience: int, stages: int = 1) -> RunRecord:
    """The record ``run.npz`` holds, its stop rule (of ``stages`` stages) replayed step by step."""
    with np.load(path, allow_pickle=False) as z:
        data = {k: z[k] for k in z.files}
    positions = data["positions"]
    start_state = _unhex(str(data["start_state"])) if "start_state" in data else None
    record = RunRecord(positions[0], tol=tol, patience=patience,
                       rule=StopRule(tol, patience, positions[0], start_state=start_state, stages=stages))
    n = positions.shape[1]
    idx, pts = data["path_index"], data["path_points"]
    det, cov = data["detection"], data["covered_fraction"]
    extras = {k[len("extra_"):]: v for k, v in data.items() if k.startswith("extra_")}
    adapting = data.get("adapting", np.zeros(len(positions) - 1, bool))
    keys = data.get("state_keys", np.full(len(positions) - 1, "-"))
    for t in range(len(positions) - 1):
        record.add(Step(index=t, positions=positions[t], goals=data["goals"][t], new_positions=positions[t + 1],
                        moved=data["moved"][t], paths=tuple(pts[idx[t * n + i]:idx[t * n + i + 1]] for i in range(n)),
                        partition=None, cost=float(data["cost"][t]),
                        detection=float(det[t]) if len(det) > t else math.nan,
                        covered_fraction=float(cov[t]) if len(cov) > t else math.nan,
                        seconds=float(data["step_seconds"][t]), extras={k: v[t] for k, v in extras.items()},
                        adapting=bool(adapting[t]), state_key=_unhex(str(keys[t]))))
    if bool(data["finished"]):
        record.final = (float(data["cost"][-1]), float(det[-1]) if len(det) else math.nan,
                        float(cov[-1]) if len(cov) else math.nan)
    return record


__all__ = ["FILES", "SNAPSHOT_GLOB", "write_summary", "read_summary", "claim_folder", "output_dir", "default_name", "map_name",
           "save_inputs",
           "inputs_from_folder", "save_record", "load_record"]
