"""Record what gridcov computes on the golden maps and the examples, and compare two records.

    python tools/check_identity.py record DIR [--quick]   # write DIR/<case>.npz
    python tools/check_identity.py compare OLD NEW         # bit for bit; exit 1 on a difference

A refactoring that must not change any result (the one step loop of issue 13) is checked
by recording before it, recording after it and comparing: every array (positions, costs,
goals, moves, travelled paths, labels, distances, per-step messages, ...) and every
number of every summary must be equal to the bit. Timings, dates, versions and paths of
temporary folders are left out. The cases: Lloyd runs with every engine, centroid law,
motion and sensing option on each golden map; distributed runs (perfect radio, short
range, loss and delay, faults, sensed density); deploy and goal assignment; sweep tasks
with and without their run folders; and every example scenario run by the runner (with
its pictures' pixels for one of them), plus the distributed example's three runs.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import gridcov  # noqa: E402
from gridcov import distributed  # noqa: E402

GOLDEN = sorted((ROOT / "tests" / "data" / "golden").glob("*.npz"))
VOLATILE = {"seconds", "started", "finished", "stopped", "versions", "command", "timings", "wall_s", "worker",
            "total_s", "step_median_s", "steps_s", "write_s", "render_s", "prepare_s", "observer_s",
            "robot_step_median_s", "out_dir", "path", "files", "source", "dir", "sha256", "step_seconds",
            "compute_s", "agent_s", "image", "traceback", "run_id"}


def _series(run, name):
    """A run's per-step array under its current or older name."""
    for key in (name, name.rstrip("s")) if name == "costs" else (name,):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            value = getattr(run, key, None)
        if value is not None:
            return np.asarray(value)
    return None


def _paths(paths) -> dict:
    flat = [np.asarray(p, dtype=np.float64).reshape(-1, 2) for step in paths for p in step]
    return {"path_points": np.concatenate(flat) if flat else np.empty((0, 2)),
            "path_lengths": np.array([len(p) for p in flat], dtype=np.int64)}


def _partition(part, prefix="final") -> dict:
    return {f"{prefix}_labels": part.labels, f"{prefix}_distance": part.distance,
            f"{prefix}_sites": part.sites, f"{prefix}_cost": np.float64(part.cost)}


def coverage_run(run) -> dict:
    out = {"positions": run.positions, "costs": _series(run, "costs"), "goals": run.goals, "moved": run.moved,
           "best_step": np.int64(run.best_step), "converged": np.bool_(run.converged),
           "converged_step": np.int64(-1 if run.converged_step is None else run.converged_step),
           "stop_reason": np.str_(run.stop_reason), "cycle": np.array(run.cycle if run.cycle else (-1, -1))}
    for name in ("detection", "covered_fraction"):
        value = getattr(run, name, None)
        if value is not None:
            out[name] = np.asarray(value)
    if getattr(run, "paths", None) is not None:
        out.update(_paths(run.paths))
    out.update(_partition(run.partition))
    return out


def distributed_run(run) -> dict:
    out = coverage_run(run)
    out["alive"] = run.alive
    for name in ("window_cells", "attempts", "overlap_fraction", "gap_fraction", "mismatch_fraction"):
        out[name] = np.asarray(getattr(run, name))
    if run.known_fraction is not None:
        out["known_fraction"] = run.known_fraction
    for name, value in run.messages.items():
        out[f"messages_{name}"] = value
    return out


def _scalars(data, prefix="") -> dict:
    """Numbers and strings of a JSON-like tree, keyed by their path; volatile keys dropped."""
    out = {}
    if isinstance(data, dict):
        for k, v in data.items():
            if k in VOLATILE:
                continue
            out.update(_scalars(v, f"{prefix}{k}."))
    elif isinstance(data, (list, tuple)):
        if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in data) and data:
            out[prefix[:-1]] = np.array(data, dtype=np.float64)
        else:
            for i, v in enumerate(data):
                out.update(_scalars(v, f"{prefix}{i}."))
    elif data is None:
        out[prefix[:-1]] = np.str_("None")
    elif isinstance(data, bool):
        out[prefix[:-1]] = np.bool_(data)
    elif isinstance(data, (int, float)):
        out[prefix[:-1]] = np.float64(data)
    else:
        out[prefix[:-1]] = np.str_(str(data))
    return out


def run_folder(out: Path, pixels: bool = False) -> dict:
    result = {}
    for path in sorted((out / "trajectory").glob("*.npy")):
        if path.stem != "step_seconds":
            result[f"run_{path.stem}"] = np.load(path)
    with np.load(out / "labels.npz") as z:
        result.update({f"labels_{k}": z[k] for k in z.files})
    for name in ("positions.csv", "cost.csv"):
        result[name] = np.str_((out / name).read_text())
    summary = json.loads((out / "summary.json").read_text())
    result.update({f"summary.{k}": v for k, v in _scalars(summary).items()})
    if pixels:
        from PIL import Image

        for png in sorted(out.glob("*.png")):
            result[f"png_{png.name}"] = np.asarray(Image.open(png).convert("RGB"))
    return result


def golden_grids():
    for path in GOLDEN:
        data = np.load(path)
        grid = gridcov.GridMap(data["free"], float(data["resolution"]), tuple(data["origin"]))
        yield path.stem, grid, np.array(data["sites"])


def cases(quick: bool):
    lloyd_configs = [
        dict(method="dijkstra", centroid="projected", max_speed=1.0),
        dict(method="dijkstra", centroid="projected", max_speed=None),
        dict(method="dijkstra", centroid="projected", max_speed=0.3, incremental=False),
        dict(method="fmm", centroid="projected", max_speed=1.0),
        dict(method="dijkstra", centroid="geodesic", max_speed=0.5),
        dict(method="fmm", centroid="geodesic", max_speed=None, order=1),
    ]
    for name, grid, sites in golden_grids():
        phi = gridcov.density.gaussian_mixture(grid, [grid.cell_to_world([[grid.shape[0] // 3, grid.shape[1] // 3]])[0]],
                                               sigma=1.0, baseline=0.01)
        for k, cfg in enumerate(lloyd_configs):
            yield f"lloyd_{name}_{k}", lambda grid=grid, sites=sites, cfg=cfg: coverage_run(
                gridcov.lloyd(grid, sites, iterations=60, **cfg))
        yield f"lloyd_{name}_density_sensing", lambda grid=grid, sites=sites, phi=phi: coverage_run(
            gridcov.lloyd(grid, sites, method="dijkstra", density=phi, iterations=80, max_speed=0.5,
                          sensing=gridcov.Sensing(1.0, "linear")))
        yield f"lloyd_{name}_kmeans", lambda grid=grid, sites=sites, phi=phi: coverage_run(
            gridcov.lloyd(grid, "kmeans++", method="dijkstra", robots=len(sites), density=phi, seed=3, iterations=40, max_speed=1.0))
        yield f"lloyd_{name}_corner_tol0", lambda grid=grid, sites=sites: coverage_run(
            gridcov.lloyd(grid, "corner", method="dijkstra", robots=len(sites), iterations=50, tol=0.0, patience=1))
        yield f"dist_{name}_exact", lambda grid=grid, sites=sites: distributed_run(
            distributed.run(grid, sites, method="dijkstra", iterations=40, max_speed=0.5))
        yield f"dist_{name}_lossy", lambda grid=grid, sites=sites, phi=phi: distributed_run(
            distributed.run(grid, sites, method="dijkstra", density=phi, iterations=40, max_speed=0.5, comm_range=3.0, loss=0.2,
                            delay=(0, 2), seed=2, faults={1: 5}))
        yield f"dist_{name}_sensed", lambda grid=grid, sites=sites, phi=phi: distributed_run(
            distributed.run(grid, sites, method="dijkstra", density=phi, iterations=30, knowledge="sensed", sensing_radius=1.5,
                            centroid="geodesic", max_speed=1.0))
        if not quick:
            yield f"deploy_{name}", lambda grid=grid, sites=sites: _deploy(grid, sites)
    yield from example_cases(quick)


def _deploy(grid, sites) -> dict:
    out = {}
    for k, (robots, kw) in enumerate(((len(sites), dict(starts=2, budget_steps=400)),
                                      (sites, dict(starts=1, budget_steps=150, method="fmm")))):
        found = gridcov.deploy(grid, robots, **{"method": "dijkstra", **kw})
        out.update({f"{k}_positions": found.positions, f"{k}_cost": np.float64(found.cost),
                    f"{k}_steps_used": np.int64(found.steps_used), f"{k}_relocations": np.int64(found.relocations),
                    f"{k}_start": np.str_(found.start), f"{k}_labels": found.partition.labels})
        for i, h in enumerate(found.history):
            out.update({f"{k}_history_{i}.{key}": np.str_(repr(v)) for key, v in h.items()})
        plan = gridcov.assign_goals(grid, sites, found.positions, method="dijkstra")
        out.update({f"{k}_goal_of": plan.goal_of_robot, f"{k}_distance": plan.distance,
                    **{f"{k}_{key}": v for key, v in _paths([plan.paths]).items()}})
    return out


def example_cases(quick: bool):
    from gridcov.runner import run_scenario
    from gridcov.scenario import Scenario, load_scenario
    from gridcov.sweep import run_task

    examples = sorted((ROOT / "examples").glob("*.toml"))
    for path in examples:
        if path.stem.startswith("sweep"):
            continue
        scenario = load_scenario(path)
        first = path == examples[0]
        off = {"output.animation": first, "output.max_frames": 5, "output.mp4": False}
        if not first:
            off["output.snapshots"] = []
        if quick:
            off["motion.iterations"] = 25
        scenario = scenario.with_overrides(off)

        def one(scenario=scenario, pixels=first):
            with tempfile.TemporaryDirectory() as tmp:
                run_scenario(scenario, Path(tmp) / "run")
                return run_folder(Path(tmp) / "run", pixels=pixels)

        yield f"example_{path.stem}", one
        yield f"task_{path.stem}", lambda scenario=scenario: _scalars(run_task(scenario))

    def deployed():
        scenario = Scenario.for_map(ROOT / "maps" / "office.yaml", robots={"count": 6, "seed": 2},
                                    deploy={"starts": 1, "budget_steps": 200},
                                    output={"animation": False, "snapshots": []})
        with tempfile.TemporaryDirectory() as tmp:
            run_scenario(scenario, Path(tmp) / "run")
            folder = run_folder(Path(tmp) / "run")
            folder.update({f"task.{k}": v for k, v in _scalars(run_task(scenario, Path(tmp) / "task")).items()})
            return folder

    yield "example_deploy_office", deployed

    def sensing_task():
        scenario = Scenario.for_map(ROOT / "maps" / "maze.yaml", robots={"count": 5, "start": "kmeans++"},
                                    motion={"iterations": 60, "method": "fmm"}, sensing={"radius": 1.0},
                                    output={"animation": False, "snapshots": []})
        return _scalars(run_task(scenario))

    yield "task_maze_sensing", sensing_task

    def distributed_example():
        grid = gridcov.load_map(ROOT / "maps" / "office.yaml")
        phi = gridcov.density.gaussian_mixture(grid, [[5.0, 5.0], [15.0, 8.0]], sigma=2.0, baseline=0.05)
        start = gridcov.start_positions(grid, 8, "random", seed=4)
        kw = dict(density=phi, iterations=40 if quick else 150, max_speed=0.5)
        out = {f"central.{k}": v for k, v in coverage_run(gridcov.lloyd(grid, start, method="dijkstra", **kw)).items()}
        out.update({f"exact.{k}": v for k, v in distributed_run(
            distributed.run(grid, start, method="dijkstra", comm_range=16.0, **kw)).items()})
        out.update({f"lossy.{k}": v for k, v in distributed_run(
            distributed.run(grid, start, method="dijkstra", comm_range=16.0, loss=0.1, delay=(0, 1), seed=1, **kw)).items()})
        return out

    yield "example_distributed_office", distributed_example


def record(folder: Path, quick: bool, only: str | None) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    for name, make in cases(quick):
        if only and only not in name:
            continue
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            arrays = make()
        np.savez_compressed(folder / f"{name}.npz", **{k: np.asarray(v) for k, v in arrays.items()})
        print(f"{name}: {len(arrays)} arrays", flush=True)


def _equal(a: np.ndarray, b: np.ndarray) -> bool:
    if a.shape != b.shape or a.dtype.kind != b.dtype.kind:
        return False
    if a.dtype.kind == "f":
        return bool(np.array_equal(a, b, equal_nan=True)) and bool(
            (np.signbit(a) == np.signbit(b)).all())
    return bool(np.array_equal(a, b))


def compare(old: Path, new: Path) -> int:
    bad = 0
    names = sorted({p.name for p in old.glob("*.npz")} | {p.name for p in new.glob("*.npz")})
    for name in names:
        if not (old / name).exists() or not (new / name).exists():
            print(f"{name}: only in {'new' if not (old / name).exists() else 'old'}")
            bad += 1
            continue
        with np.load(old / name) as a, np.load(new / name) as b:
            keys = sorted(set(a.files) | set(b.files))
            diff = [k for k in keys if k not in a.files or k not in b.files or not _equal(a[k], b[k])]
            if diff:
                bad += 1
                print(f"{name}: {len(diff)} of {len(keys)} differ: {', '.join(diff[:8])}")
            else:
                print(f"{name}: {len(keys)} arrays identical")
    print("IDENTICAL" if bad == 0 else f"{bad} cases differ")
    return 1 if bad else 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    rec = sub.add_parser("record")
    rec.add_argument("dir", type=Path)
    rec.add_argument("--quick", action="store_true", help="shorter runs, no deploy")
    rec.add_argument("--only", help="only the cases whose name contains this")
    cmp_ = sub.add_parser("compare")
    cmp_.add_argument("old", type=Path)
    cmp_.add_argument("new", type=Path)
    args = parser.parse_args()
    if args.command == "record":
        record(args.dir, args.quick, args.only)
        return 0
    return compare(args.old, args.new)


if __name__ == "__main__":
    sys.exit(main())
