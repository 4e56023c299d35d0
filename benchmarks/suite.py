"""The benchmark sections. Each returns a list of result rows (dicts).

Timing: each case runs ``repeats`` times after one warm-up call, engines interleaved
round by round so that every ratio compares medians taken in the same run under the
same machine load.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

import gridcov
from gridcov import config, synthetic
from gridcov.incremental import IncrementalPartition
from gridcov.partition import Partition

from . import peers

ROOT = Path(__file__).resolve().parent.parent
REAL_MAPS = {
    "willow (ROS, 0.1 m)": ROOT / "maps/ros/willow_2010/willow-2010-02-18-0.10.yaml",
    "intel (SLAM, 0.05 m)": ROOT / "maps/slam/intel.yaml",
    "warehouse (Nav2, 0.03 m)": ROOT / "maps/ros/nav2_warehouse/warehouse.yaml",
    "64room (MovingAI)": ROOT / "maps/movingai/64room_000.map",
}


def synthetic_map(kind: str, n: int):
    side = n * 0.05
    if kind == "empty":
        return synthetic.empty_square(side, 0.05)
    if kind == "office":
        return synthetic.office(side, side, 0.05)
    if kind == "random":
        return synthetic.random_obstacles(n, n, fill=0.2, seed=1)
    if kind == "maze":
        cells = max(2, n // 24)
        return synthetic.maze(cells, cells, passage_m=1.0, wall_m=0.2, resolution=0.05, seed=1)
    raise ValueError(kind)


def sites_on(grid, n: int, seed: int = 0):
    grid = grid.largest_component()
    return grid, gridcov.start_positions(grid, n, "random", seed=seed)


def timed(funcs: dict, repeats: int) -> dict:
    """Median seconds of each function, interleaved round by round, after a warm-up."""
    return {k: med for k, (_, med) in timed_spread(funcs, repeats).items()}


def timed_spread(funcs: dict, repeats: int) -> dict:
    """(minimum, median) seconds of each function, as :func:`timed`. On a shared machine
    the minimum is the figure least disturbed by other work; the median is the headline."""
    for f in funcs.values():
        f()
    times = {k: [] for k in funcs}
    for _ in range(repeats):
        for k, f in funcs.items():
            t = time.perf_counter()
            f()
            times[k].append(time.perf_counter() - t)
    return {k: (float(np.min(v)), float(np.median(v))) for k, v in times.items()}


# -- partitions ------------------------------------------------------------------------------
def partition_case(label: str, grid, n_sites: int, repeats: int, peers_too: bool = True) -> dict:
    grid, sites = sites_on(grid, n_sites)
    cells = grid.world_to_cell(sites)
    res = grid.resolution
    funcs = {
        "gridcov_dijkstra": lambda: gridcov.geodesic_voronoi(grid, sites),
        "gridcov_fmm": lambda: gridcov.geodesic_voronoi(grid, sites, method="fmm"),
    }
    row = {"case": label, "cells": int(grid.shape[0] * grid.shape[1]), "free_cells": grid.free_count,
           "sites": n_sites}
    if peers_too:
        t = time.perf_counter()
        graph = peers.scipy_graph(grid.free, res)
        row["scipy_graph_build_s"] = time.perf_counter() - t
        rc = np.column_stack([(grid.shape[0] - 0.5) - (sites[:, 1] - grid.origin[1]) / res,
                              (sites[:, 0] - grid.origin[0]) / res - 0.5])
        phi, nearest = peers.skfmm_level_set(grid.free, rc)
        funcs.update({
            "scipy_solve": lambda: peers.scipy_partition(graph, grid.shape, cells),
            "skimage_mcp": lambda: peers.skimage_partition(grid.free, cells, res),
            "skfmm_distance": lambda: peers.skfmm_distance(phi, res),
            "skfmm_distance_labels": lambda: (peers.skfmm_distance(phi, res),
                                              peers.skfmm_labels(phi, nearest, res)),
        })
    row.update({f"{k}_s": v for k, v in timed(funcs, repeats).items()})
    if peers_too:
        row["dijkstra_vs_scipy_solve"] = row["scipy_solve_s"] / row["gridcov_dijkstra_s"]
        row["dijkstra_vs_skimage"] = row["skimage_mcp_s"] / row["gridcov_dijkstra_s"]
        row["fmm_vs_skfmm_distance"] = row["skfmm_distance_s"] / row["gridcov_fmm_s"]
        row["fmm_vs_skfmm_labels"] = row["skfmm_distance_labels_s"] / row["gridcov_fmm_s"]
        # the same answer as the oracle, checked while we are here
        ours = gridcov.geodesic_voronoi(grid, sites)
        _, ref = peers.scipy_partition(graph, grid.shape, cells)
        fin = np.isfinite(ref)
        row["dijkstra_max_rel_diff_vs_scipy"] = float(np.max(np.abs(ours.distance[fin] - ref[fin]) /
                                                            np.maximum(ref[fin], 1e-300)))
    return row


def section_partitions(quick: bool, repeats: int) -> list:
    rows = []
    sizes = (256, 512, 1024) if quick else (256, 512, 1024, 2048)
    for kind in ("empty", "office", "random", "maze"):
        for n in sizes:
            rows.append(partition_case(f"{kind} {n}x{n}", synthetic_map(kind, n), 64, repeats,
                                       peers_too=not (quick and n > 512)))
    office = synthetic_map("office", 1024)
    for k in (16, 256) if quick else (16, 256, 1024):
        rows.append(partition_case("office 1024x1024", office, k, repeats))
    for name, path in REAL_MAPS.items():
        rows.append(partition_case(name, gridcov.load_map(path), 64, repeats))
    return rows


# -- the Lloyd step and whole runs ----------------------------------------------------------
def section_lloyd(quick: bool, repeats: int) -> list:
    rows = []
    grid = synthetic_map("office", 1024)
    grid, start = sites_on(grid, 64, seed=3)
    graph = peers.scipy_graph(grid.free, grid.resolution)
    warm = gridcov.Coverage(grid, start, max_speed=1.0, incremental=False)
    for _ in range(3):
        warm.step()
    positions = warm.positions

    def consecutive_steps() -> dict:
        """Seconds per step over a run of steps, as a user's loop sees them (the first,
        which has no previous partition, not counted): the incremental and the
        from-scratch controller and the partition alone, taken in turn at each step."""
        teams = {"gridcov_step": gridcov.Coverage(grid, positions, max_speed=1.0),
                 "gridcov_step_from_scratch": gridcov.Coverage(grid, positions, max_speed=1.0, incremental=False)}
        for team in teams.values():
            team.step()
        times = {name: [] for name in (*teams, "partition_alone")}
        for _ in range(max(20, 4 * repeats)):
            now = teams["gridcov_step"].positions
            for name, team in teams.items():
                t0 = time.perf_counter()
                team.step()
                times[name].append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            gridcov.geodesic_voronoi(grid, now)
            times["partition_alone"].append(time.perf_counter() - t0)
        return {name: float(np.median(v)) for name, v in times.items()}

    consecutive_steps()  # compile and warm
    t = consecutive_steps()
    t["scipy_numpy_step"] = timed({"s": lambda: peers.scipy_lloyd_step(graph, grid, positions)}, repeats)["s"]
    rows.append({"case": "Lloyd step, office 1024x1024, 64 robots, 1 m/s", **{f"{k}_s": v for k, v in t.items()},
                 "step_vs_partition": t["gridcov_step"] / t["partition_alone"],
                 "scratch_step_vs_partition": t["gridcov_step_from_scratch"] / t["partition_alone"],
                 "vs_scipy_numpy_step": t["scipy_numpy_step"] / t["gridcov_step"],
                 "scratch_vs_scipy_numpy_step": t["scipy_numpy_step"] / t["gridcov_step_from_scratch"]})
    # whole runs
    square = synthetic.empty_square(10.0, 0.05)
    paper_start = gridcov.start_positions(square, 20, "corner")
    u = synthetic.u_passage(0.05)
    u_start = gridcov.start_positions(u, 50, "corner")
    runs = {
        "paper experiment (20 robots, fmm, 1 m/s)":
            lambda: gridcov.lloyd(square, paper_start, method="fmm", max_speed=1.0, iterations=400),
        "U world, 50 robots, dijkstra, 1 m/s":
            lambda: gridcov.lloyd(u, u_start, max_speed=1.0, iterations=400),
        "U world deploy (defaults)": lambda: gridcov.deploy(u, u_start),
    }
    for name, f in runs.items():
        f()
        ts = []
        for _ in range(max(3, repeats // 2)):
            t0 = time.perf_counter()
            out = f()
            ts.append(time.perf_counter() - t0)
        steps = getattr(out, "steps", None) or getattr(out, "steps_used", None)
        cost = float(out.costs[-1]) if hasattr(out, "costs") else float(out.cost)
        rows.append({"case": name, "seconds": float(np.median(ts)), "steps": steps, "final_cost": cost})
    return rows


# -- incremental partitions ----------------------------------------------------------------
def _trajectory(grid, n, speed, steps, warm, seed=1):
    team = gridcov.Coverage(grid, gridcov.start_positions(grid, n, "random", seed=seed), max_speed=speed,
                            incremental=False)
    for _ in range(warm):
        team.step()
    out = [team.positions]
    for _ in range(steps):
        team.step()
        out.append(team.positions)
    return out


def section_incremental(quick: bool, repeats: int) -> list:
    grid = synthetic_map("office", 1024)
    rows = []
    scenarios = [("every robot moves up to 3 cells per step (0.15 m/s)", 0.15, 12, 5),
                 ("whole run from a random start (1 m/s), steps 1-60", 1.0, 60, 0),
                 ("converging tail (1 m/s), steps 60-90", 1.0, 30, 60)]
    for n in (64, 256):
        for name, speed, steps, warm in scenarios:
            traj = _trajectory(grid, n, speed, steps if not quick else min(steps, 12), warm)
            inc_t, full_t, moved, fresh = [], [], [], 0
            parts = IncrementalPartition(grid)
            parts.update(traj[0])
            for positions in traj[1:]:
                t0 = time.perf_counter()
                a = parts.update(positions)
                inc_t.append(time.perf_counter() - t0)
                # the next update reads this partition's cell boxes; the controller computes
                # those moments for the centroids anyway, so they are not counted here
                a.bounding_boxes
                moved.append(parts.last_update.get("moved", 0))
                fresh += parts.last_update["mode"] == "full"
                t0 = time.perf_counter()
                b = gridcov.geodesic_voronoi(grid, positions)
                full_t.append(time.perf_counter() - t0)
                assert np.array_equal(a.labels, b.labels) and np.array_equal(a.distance, b.distance)
            rows.append({"case": f"{n} robots: {name}", "incremental_s": float(np.median(inc_t)),
                         "from_scratch_s": float(np.median(full_t)),
                         "speedup": float(np.median(full_t) / np.median(inc_t)),
                         "mean_speedup_over_steps": float(np.sum(full_t) / np.sum(inc_t)),
                         "robots_changing_cell_per_step": float(np.mean(moved)), "steps": len(inc_t),
                         "steps_recomputed_fresh": fresh})
    return rows


# -- both cores ----------------------------------------------------------------------------
def section_cores(quick: bool, repeats: int) -> list:
    rows = []
    grid = synthetic_map("office", 1024)
    grid, sites = sites_on(grid, 64)
    part = gridcov.geodesic_voronoi(grid, sites)
    saved = config.THREADS
    try:
        out = {}
        for threads in (1, 2):
            config.THREADS = threads
            gridcov._parallel._pool = None

            def moments():
                p = Partition.from_flat(part.grid, part.sites, part.site_cells, part.method, part.density,
                                        part.snapped, part.flat_labels, part.flat_distance)
                return p.centroids

            out[threads] = timed({"m": moments, "p": lambda: gridcov.geodesic_voronoi(grid, sites)}, repeats)
        rows.append({"case": "Dijkstra partition (two halves + exact fix-up), office 1024x1024, 64 sites",
                     "one_core_s": out[1]["p"], "two_cores_s": out[2]["p"],
                     "speedup": out[1]["p"] / out[2]["p"]})
        rows.append({"case": "moments (area, mass, centroids, cost), 1024x1024, 64 sites",
                     "one_core_s": out[1]["m"], "two_cores_s": out[2]["m"],
                     "speedup": out[1]["m"] / out[2]["m"]})
    finally:
        config.THREADS = saved
        gridcov._parallel._pool = None
    # several maps at once: kernels release the GIL, so two threads run two partitions,
    # each on one core; against the same two one after another, each split on both cores
    other = synthetic_map("random", 1024)
    other, other_sites = sites_on(other, 64)

    def sequential():
        gridcov.geodesic_voronoi(grid, sites)
        gridcov.geodesic_voronoi(other, other_sites)

    def concurrent():
        t = threading.Thread(target=gridcov.geodesic_voronoi, args=(other, other_sites))
        t.start()
        gridcov.geodesic_voronoi(grid, sites)
        t.join()

    try:
        t_seq = timed({"s": sequential}, repeats)["s"]
        config.THREADS = 1
        gridcov._parallel._pool = None
        t_one_each = timed({"c": concurrent}, repeats)["c"]
    finally:
        config.THREADS = saved
        gridcov._parallel._pool = None
    rows.append({"case": "two maps (office + random, 1024x1024, 64 sites each): one after another on "
                         "both cores, or at once on one core each",
                 "one_core_s": t_seq, "two_cores_s": t_one_each, "speedup": t_seq / t_one_each})
    return rows


# -- compile and cache ---------------------------------------------------------------------
_PROBE = """
import time, sys
t0 = time.perf_counter()
import gridcov
t1 = time.perf_counter()
grid = gridcov.synthetic.office(12.8, 12.8)
sites = gridcov.start_positions(grid, 8, "random")
t2 = time.perf_counter()
gridcov.geodesic_voronoi(grid, sites).centroids
gridcov.geodesic_voronoi(grid, sites, method="fmm").centroids
team = gridcov.Coverage(grid, sites, max_speed=1.0)
team.step(); team.step()
t3 = time.perf_counter()
gridcov.geodesic_voronoi(grid, sites).centroids
gridcov.geodesic_voronoi(grid, sites, method="fmm").centroids
team.step(); team.step()
t4 = time.perf_counter()
print(t1 - t0, t3 - t2, t4 - t3)
"""


def section_compile(quick: bool, repeats: int) -> list:
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache, "PYTHONPATH": str(ROOT)}
        first = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True, text=True, check=True)
        second = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True, text=True, check=True)
    imp1, cold, warm1 = map(float, first.stdout.split())
    imp2, cached, warm2 = map(float, second.stdout.split())
    return [{"case": "first partition (both engines) + two controller steps, small map",
             "compile_s": cold - warm1, "cache_load_s": cached - warm2, "import_s": imp2,
             "warm_s": warm2}]


# -- memory ----------------------------------------------------------------------------------
_MEMORY = """
import sys, gridcov, numpy as np
from gridcov import _memory
def status(key):
    for line in open('/proc/self/status'):
        if line.startswith(key):
            return int(line.split()[1]) * 1024
n, method = int(sys.argv[1]), sys.argv[2]
grid = gridcov.synthetic.office(n * 0.05, n * 0.05)
sites = gridcov.start_positions(grid, 64, "random")
gridcov.geodesic_voronoi(gridcov.synthetic.office(3.2, 3.2), [[1.0, 1.0]], method=method).centroids
grid = gridcov.GridMap(grid.free, 0.05)   # no cached density or components
estimate = _memory.partition_bytes(grid, method, None, False)
with open('/proc/self/clear_refs', 'w') as fh:
    fh.write('5')  # the high-water mark restarts from the current resident size
before = status('VmRSS')
part = gridcov.geodesic_voronoi(grid, sites, method=method)
part.centroids
print(before, status('VmHWM'), n * n, estimate)
"""


def section_memory(quick: bool, repeats: int) -> list:
    """Peak resident growth of one partition and its centroids (uniform density), in a
    fresh interpreter, against gridcov/_memory.py's estimate."""
    rows = []
    # glibc otherwise raises its mmap threshold after a large free, and later arrays reuse
    # memory that is still resident, which the high-water mark cannot see
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MALLOC_MMAP_THRESHOLD_": "65536"}
    for n in (1024, 2048) if quick else (1024, 2048, 4096):
        for method in ("dijkstra", "fmm"):
            out = subprocess.run([sys.executable, "-c", _MEMORY, str(n), method], capture_output=True,
                                 text=True, check=True, env=env)
            before, after, cells, estimate = map(int, out.stdout.split())
            rows.append({"case": f"office {n}x{n}, 64 sites, {method}", "peak_extra_bytes": after - before,
                         "bytes_per_cell": (after - before) / cells, "estimated_bytes": estimate,
                         "peak_vs_estimate": (after - before) / estimate})
    return rows


# -- sweeps ----------------------------------------------------------------------------------
def section_sweep(quick: bool, repeats: int) -> list:
    """What Dask costs per task and what its workers buy: the same tasks one after another
    in this process (``gridcov.sweep.run_task``, one thread, as in a worker), then as sweeps
    on local clusters of 1 and 2 workers, timed from the first task sent to the last row
    written (the cluster's start-up apart). ``overhead_per_task_s``: the workers' time beyond
    the serial time, per task (Dask's cost, plus contention between workers). Small tasks
    show the cost per task, larger ones the speed-up."""
    from gridcov import sweep as sweeps

    cases = [("office", ROOT / "maps/office.yaml", 8, 15, 12 if quick else 40),
             ("willow", REAL_MAPS["willow (ROS, 0.1 m)"], 32, 60, 4 if quick else 12)]
    rows = []
    threads = config.THREADS
    with tempfile.TemporaryDirectory() as tmp:
        for name, path, robots, steps, count in cases:
            folder = Path(tmp) / name
            folder.mkdir()
            (folder / "sweep.toml").write_text(
                f"[motion]\niterations = {steps}\ntol = 0.0\n[sweep]\nmaps = [\"{path}\"]\nrobots = [{robots}]\n"
                f"seeds = {list(range(count))}\n")
            grid = sweeps.load_sweep(folder / "sweep.toml")
            label = f"{count} tasks: {name}, {robots} robots, {steps} steps"
            config.THREADS = 1
            try:
                sweeps.run_task(grid.tasks[0].scenario)       # warm-up, as the workers'
                t0 = time.perf_counter()
                for task in grid.tasks:
                    sweeps.run_task(task.scenario)
                serial = time.perf_counter() - t0
            finally:
                config.THREADS = threads
            rows.append({"case": f"{label}, one after another here", "seconds": serial, "per_task_s": serial / count})
            for workers in (1, 2):
                result = sweeps.run_sweep(grid, folder / f"workers{workers}", workers=workers)
                rows.append({"case": f"{label}, local cluster of {workers}", "seconds": result.tasks_s,
                             "per_task_s": result.tasks_s / count,
                             "overhead_per_task_s": (result.tasks_s * workers - serial) / count,
                             "speedup": serial / result.tasks_s, "startup_s": result.seconds - result.tasks_s})
    return rows


# -- scaling ---------------------------------------------------------------------------------
def section_scaling(partition_rows: list) -> list:
    rows = []
    by_size = [r for r in partition_rows if r["case"].startswith("office") and r["sites"] == 64]
    by_sites = [r for r in partition_rows if r["case"] == "office 1024x1024"]
    for engine in ("gridcov_dijkstra_s", "gridcov_fmm_s"):
        if len(by_size) >= 2:
            x = np.log([r["free_cells"] for r in by_size])
            y = np.log([r[engine] for r in by_size])
            rows.append({"case": f"{engine[:-2]}: time vs free cells (office, 64 sites)",
                         "exponent": float(np.polyfit(x, y, 1)[0]),
                         "points": [(r["free_cells"], r[engine]) for r in by_size]})
        if len(by_sites) >= 2:
            x = np.log([r["sites"] for r in by_sites])
            y = np.log([r[engine] for r in by_sites])
            rows.append({"case": f"{engine[:-2]}: time vs sites (office 1024x1024)",
                         "exponent": float(np.polyfit(x, y, 1)[0]),
                         "points": [(r["sites"], r[engine]) for r in by_sites]})
    return rows


def write(results: dict, out: Path) -> None:
    from gridcov._atomic import write_text

    out.mkdir(parents=True, exist_ok=True)
    write_text(out / "results.json", json.dumps(results, indent=2, default=float), overwrite=True)
    write_text(out / "results.md", to_markdown(results), overwrite=True)


def to_markdown(results: dict) -> str:
    lines = ["# gridcov benchmarks", "", f"{results['machine']}", ""]
    for section, rows in results["sections"].items():
        if not rows:
            continue
        lines += [f"## {section}", ""]
        keys = [k for k in rows[0] if k != "points"]
        for r in rows[1:]:
            keys += [k for k in r if k not in keys and k != "points"]
        lines.append("| " + " | ".join(keys) + " |")
        lines.append("|" + "---|" * len(keys))
        for r in rows:
            lines.append("| " + " | ".join(_fmt(r.get(k)) for k in keys) + " |")
        lines.append("")
    return "\n".join(lines)


def _fmt(v) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        if v != 0 and (abs(v) < 1e-3 or abs(v) >= 1e5):
            return f"{v:.3g}"
        return f"{v:.4g}"
    return str(v)
