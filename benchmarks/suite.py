"""The benchmark sections. Each returns a list of result rows (dicts).

Timing: each case runs ``repeats`` times after one warm-up call, engines interleaved
round by round, and a figure is the minimum over its repeats (the run least disturbed
by anything else on the machine; the median is kept too). Every ratio compares figures
taken in the same interleaved rounds. Each row records the threads gridcov used, the
cores of the machine and the cores other processes held meanwhile (see load.py); a
case taken while others held more than ``LOAD_LIMIT`` cores is re-taken after waiting
for the machine to be idle, and marked ``busy`` if it never was.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import gridcov
from gridcov import config, deployment, synthetic
from gridcov._kernels import reduce
from gridcov._parallel import worker_count
from gridcov.incremental import IncrementalPartition
from gridcov.partition import Partition

from . import peers
from .load import Load, LoadMeter, cores, wait_for_idle

ROOT = Path(__file__).resolve().parent.parent
REAL_MAPS = {
    "willow (ROS, 0.1 m)": ROOT / "maps/ros/willow_2010/willow-2010-02-18-0.10.yaml",
    "intel (SLAM, 0.05 m)": ROOT / "maps/slam/intel.yaml",
    "warehouse (Nav2, 0.03 m)": ROOT / "maps/ros/nav2_warehouse/warehouse.yaml",
    "64room (MovingAI)": ROOT / "maps/movingai/64room_000.map",
}

# Set by ``python -m benchmarks`` from its options.
LOAD_LIMIT = 0.15   # cores other processes may hold while a figure is taken
RETRIES = 2         # re-takes of a case taken while they held more
WAIT_S = 60.0       # seconds to wait for an idle machine before each take
CASES: tuple = ()   # partitions: only the cases whose "<label> <sites> sites" contains one of these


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


@dataclass
class Timing:
    """Seconds per function: ``best`` (minimum over the repeats) and ``median``; the
    load while they were taken and the threads gridcov had."""

    best: dict
    median: dict
    load: Load
    threads: int


def measured(work, *, wait: bool = True):
    """``work()`` under a LoadMeter, re-taken (after waiting for an idle machine) while
    the others held more than LOAD_LIMIT cores, at most RETRIES times; returns
    (result, load) of the least disturbed take. ``work`` must be repeatable."""
    takes = []
    for attempt in range(RETRIES + 1):
        if wait and WAIT_S > 0:
            wait_for_idle(LOAD_LIMIT, WAIT_S)
        with LoadMeter() as meter:
            result = work()
        takes.append((result, meter.load))
        if not meter.load.busy(LOAD_LIMIT):
            break
    return min(takes, key=lambda take: take[1].others_cores or 0.0)


def interleaved(funcs: dict, repeats: int) -> dict:
    """The seconds of ``repeats`` calls of each function, interleaved round by round (so
    that a burst of load elsewhere hits all of them alike): {key: [seconds, ...]}."""
    times = {k: [] for k in funcs}
    for _ in range(repeats):
        for k, f in funcs.items():
            t = time.perf_counter()
            f()
            times[k].append(time.perf_counter() - t)
    return times


def timed(funcs: dict, repeats: int) -> Timing:
    """Each function ``repeats`` times, interleaved round by round after a warm-up."""
    for f in funcs.values():
        f()
    times, load = measured(lambda: interleaved(funcs, repeats))
    return Timing({k: float(np.min(v)) for k, v in times.items()},
                  {k: float(np.median(v)) for k, v in times.items()}, load, worker_count())


def load_fields(*loads: Load, threads: int | None = None) -> dict:
    """The columns every row carries: threads, cores, the others' cores (the most over
    the row's takes) and whether that exceeded LOAD_LIMIT."""
    seen = [ld.others_cores for ld in loads if ld.others_cores is not None]
    others = max(seen) if seen else None
    return {"threads": worker_count() if threads is None else threads, "cores": cores(),
            "others_cores": others, "busy": bool(others is not None and others > LOAD_LIMIT)}


def moments_pass(part) -> float:
    """One pass over the map that sums each cell's moments (the kernel the centroids
    use), on one thread: the floor a partition is held against."""
    h, w = part.grid.shape
    sums = np.zeros((part.n_sites, reduce.N_MOMENTS))
    bbox = np.empty((part.n_sites, 4), dtype=np.int64)
    reduce.accumulate_moments(part.flat_labels, part.flat_distance, part.density, w + 2, 0, h, 0, 0, sums, bbox)
    return float(sums[0, 0])


# -- partitions ------------------------------------------------------------------------------
def partition_case(label: str, grid, n_sites: int, repeats: int, peers_too: bool = True) -> dict:
    grid, sites = sites_on(grid, n_sites)
    cells = grid.world_to_cell(sites)
    res = grid.resolution
    part = gridcov.geodesic_voronoi(grid, sites, method="dijkstra")
    funcs = {
        "gridcov_dijkstra": lambda: gridcov.geodesic_voronoi(grid, sites, method="dijkstra"),
        "gridcov_fmm": lambda: gridcov.geodesic_voronoi(grid, sites, method="fmm"),
        "moments_pass": lambda: moments_pass(part),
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
    t = timed(funcs, repeats)
    row.update({f"{k}_s": v for k, v in t.best.items()})
    free = grid.free_count
    row["dijkstra_ns_per_free_cell"] = 1e9 * t.best["gridcov_dijkstra"] / free
    row["fmm_ns_per_free_cell"] = 1e9 * t.best["gridcov_fmm"] / free
    row["dijkstra_vs_moments_pass"] = t.best["gridcov_dijkstra"] / t.best["moments_pass"]
    row["fmm_vs_moments_pass"] = t.best["gridcov_fmm"] / t.best["moments_pass"]
    if peers_too:
        row["dijkstra_vs_scipy_solve"] = t.best["scipy_solve"] / t.best["gridcov_dijkstra"]
        row["dijkstra_vs_skimage"] = t.best["skimage_mcp"] / t.best["gridcov_dijkstra"]
        row["fmm_vs_skfmm_distance"] = t.best["skfmm_distance"] / t.best["gridcov_fmm"]
        row["fmm_vs_skfmm_labels"] = t.best["skfmm_distance_labels"] / t.best["gridcov_fmm"]
        # the same answer as the oracle, checked while we are here
        _, ref = peers.scipy_partition(graph, grid.shape, cells)
        fin = np.isfinite(ref)
        row["dijkstra_max_rel_diff_vs_scipy"] = float(np.max(np.abs(part.distance[fin] - ref[fin]) /
                                                            np.maximum(ref[fin], 1e-300)))
    row.update(load_fields(t.load, threads=t.threads))
    return row


def chosen(label: str, n_sites: int) -> bool:
    """Whether the partitions case is among CASES (all when it is empty)."""
    return not CASES or any(c in f"{label} {n_sites} sites" for c in CASES)


def section_partitions(quick: bool, repeats: int) -> list:
    rows = []
    sizes = (256, 512, 1024) if quick else (256, 512, 1024, 2048)
    for kind in ("empty", "office", "random", "maze"):
        for n in sizes:
            if chosen(f"{kind} {n}x{n}", 64):
                rows.append(partition_case(f"{kind} {n}x{n}", synthetic_map(kind, n), 64, repeats,
                                           peers_too=not (quick and n > 512)))
    for k in (16, 256) if quick else (16, 256, 1024):
        if chosen("office 1024x1024", k):
            rows.append(partition_case("office 1024x1024", synthetic_map("office", 1024), k, repeats))
    for name, path in REAL_MAPS.items():
        if chosen(name, 64):
            rows.append(partition_case(name, gridcov.load_map(path), 64, repeats))
    return rows


# -- the Lloyd step and whole runs ----------------------------------------------------------
def section_lloyd(quick: bool, repeats: int) -> list:
    rows = []
    grid = synthetic_map("office", 1024)
    grid, start = sites_on(grid, 64, seed=3)
    graph = peers.scipy_graph(grid.free, grid.resolution)
    warm = gridcov.Coverage(grid, start, method="dijkstra", max_speed=1.0, incremental=False)
    for _ in range(3):
        warm.step()
    positions = warm.positions

    def consecutive_steps() -> dict:
        """Seconds per step over a run of steps, as a user's loop sees them (the first,
        which has no previous partition, not counted): the incremental and the
        from-scratch controller and the partition alone, taken in turn at each step."""
        teams = {"gridcov_step": gridcov.Coverage(grid, positions, method="dijkstra", max_speed=1.0),
                 "gridcov_step_from_scratch": gridcov.Coverage(grid, positions, method="dijkstra", max_speed=1.0, incremental=False)}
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
            gridcov.geodesic_voronoi(grid, now, method="dijkstra")
            times["partition_alone"].append(time.perf_counter() - t0)
        return {name: float(np.median(v)) for name, v in times.items()}

    consecutive_steps()  # compile and warm
    # the steps of a run differ, so each figure is the median over the run's steps
    t, steps_load = measured(consecutive_steps)
    peer = timed({"s": lambda: peers.scipy_lloyd_step(graph, grid, positions)}, repeats)
    t["scipy_numpy_step"] = peer.best["s"]
    rows.append({"case": "Lloyd step, office 1024x1024, 64 robots, 1 m/s", **{f"{k}_s": v for k, v in t.items()},
                 "step_vs_partition": t["gridcov_step"] / t["partition_alone"],
                 "scratch_step_vs_partition": t["gridcov_step_from_scratch"] / t["partition_alone"],
                 "vs_scipy_numpy_step": t["scipy_numpy_step"] / t["gridcov_step"],
                 "scratch_vs_scipy_numpy_step": t["scipy_numpy_step"] / t["gridcov_step_from_scratch"],
                 **load_fields(steps_load, peer.load)})
    # whole runs
    square = synthetic.empty_square(10.0, 0.05)
    paper_start = gridcov.start_positions(square, 20, "corner")
    u = synthetic.u_passage(0.05)
    u_start = gridcov.start_positions(u, 50, "corner")
    runs = {
        "paper experiment (20 robots, fmm, 1 m/s)":
            lambda: gridcov.lloyd(square, paper_start, method="fmm", max_speed=1.0, iterations=400),
        "U world, 50 robots, dijkstra, 1 m/s":
            lambda: gridcov.lloyd(u, u_start, method="dijkstra", max_speed=1.0, iterations=400),
        "U world deploy (defaults)": lambda: gridcov.deploy(u, u_start, method="dijkstra"),
    }
    for name, f in runs.items():
        out = f()
        t = timed({"run": f}, max(3, repeats // 2))
        steps = getattr(out, "steps", None) or getattr(out, "steps_used", None)
        cost = float(out.costs[-1]) if hasattr(out, "costs") else float(out.cost)
        rows.append({"case": name, "seconds": t.best["run"], "steps": steps, "final_cost": cost,
                     **load_fields(t.load, threads=t.threads)})
    return rows


# -- steps on every map size, and deploy -----------------------------------------------------
STEP_MAPS = {"office 256x256": lambda: synthetic_map("office", 256), "office 512x512": lambda: synthetic_map("office", 512),
             "office 1024x1024": lambda: synthetic_map("office", 1024),
             "office 2048x2048": lambda: synthetic_map("office", 2048),
             "willow": lambda: gridcov.load_map(REAL_MAPS["willow (ROS, 0.1 m)"]),
             "intel": lambda: gridcov.load_map(REAL_MAPS["intel (SLAM, 0.05 m)"])}


def section_steps(quick: bool, repeats: int) -> list:
    """A Lloyd step (partition, centroids, cost, goals, motion) against a fresh partition
    alone (no centroids) at the same positions, taken in turn at each step: over steps
    1-20 of a run from a random start, and over a converging tail (steps 60-90), where an
    incremental step redoes only what changed. Medians over the steps (they differ), the
    ratio of the sums (a step that keeps its partition costs almost nothing), and the
    cells whose label changed: on a tail a step's time should follow them, not the map.
    Each step's time is its minimum over ``repeats`` runs (a third of them on maps of
    a million free cells or more); the runs are identical, cell for cell."""
    rows = []
    names = list(STEP_MAPS) if not quick else ["office 256x256", "office 1024x1024", "willow"]
    for name in names:
        grid, start = sites_on(STEP_MAPS[name](), 64, seed=3)
        for phase, skip, count in (("steps 1-20", 0, 20), ("converging tail, steps 60-90", 60, 30)):
            def run():
                team = gridcov.Coverage(grid, start, method="dijkstra", max_speed=1.0)
                for _ in range(skip):
                    team.step()
                steps, fresh, changed = [], [], []
                labels, distance = team.partition.labels.copy(), team.partition.distance.copy()
                for _ in range(count):
                    now = team.positions
                    t0 = time.perf_counter()
                    step = team.step()
                    steps.append(time.perf_counter() - t0)
                    t0 = time.perf_counter()
                    gridcov.geodesic_voronoi(grid, now, method="dijkstra")
                    fresh.append(time.perf_counter() - t0)
                    # cells whose label or distance differs from the step before's: what a
                    # step must redo (a robot that moves changes every distance in its cell)
                    part = step.partition
                    changed.append(int(np.count_nonzero((part.labels != labels) | (part.distance != distance))))
                    labels, distance = part.labels.copy(), part.distance.copy()
                    del part
                    del step      # as the loop before: the step's partition held by no one
                return steps, fresh, changed

            def runs():     # each step's minimum over the runs: a busy neighbour does not decide it
                taken = [run() for _ in range(repeats if grid.free_count < 1 << 20 else max(1, repeats // 3))]
                return (np.min([t[0] for t in taken], axis=0).tolist(), np.min([t[1] for t in taken], axis=0).tolist(),
                        taken[0][2])

            run()   # compile and warm
            (steps, fresh, changed), load = measured(runs)
            step_s = float(np.median(steps))
            # a least-squares line through (changed cells, seconds) over the steps: its
            # slope is the time per changed cell, its intercept what a step costs anyway
            slope, intercept = np.polyfit(np.asarray(changed, float), np.asarray(steps), 1) \
                if len(set(changed)) > 1 else (float("nan"), step_s)
            rows.append({"case": f"{name}, 64 robots, 1 m/s, {phase}", "free_cells": grid.free_count,
                         "step_s": step_s, "partition_s": float(np.median(fresh)),
                         "step_vs_partition": float(np.median(steps) / np.median(fresh)),
                         "mean_step_vs_partition": float(np.sum(steps) / np.sum(fresh)),
                         "mean_changed_cells": float(np.mean(changed)),
                         "ns_per_changed_cell": 1e9 * float(np.sum(steps)) / max(float(np.sum(changed)), 1.0),
                         "fit_ns_per_changed_cell": 1e9 * float(slope), "fit_fixed_s": float(intercept),
                         "step_ns_per_free_cell": 1e9 * step_s / grid.free_count, **load_fields(load)})
    return rows


def section_deploy(quick: bool, repeats: int) -> list:
    """deploy (defaults, 32 robots) against whole Lloyd runs (discrete, from a random
    start, as deploy's own runs), on Willow and Intel, interleaved; with both costs. Once
    each, for what the defaults leave out: every run and trial to its end (no give-up,
    no stall stop), and four starts (the default before one)."""
    rows = []
    for name in ("willow (ROS, 0.1 m)", "intel (SLAM, 0.05 m)"):
        grid = gridcov.load_map(REAL_MAPS[name]).largest_component()
        start = gridcov.start_positions(grid, 32, "random", seed=0)
        out = {}

        def lloyd_run():
            out["lloyd"] = gridcov.lloyd(grid, start, method="dijkstra", iterations=500)

        def deploy():
            out["deploy"] = gridcov.deploy(grid, method="dijkstra", robots=32)

        def every_trial_to_the_end():   # the search without its early stops
            saved = deployment.GIVE_UP, deployment.STALL
            deployment.GIVE_UP = deployment.STALL = float("inf")
            try:
                out["exhaustive"] = gridcov.deploy(grid, method="dijkstra", robots=32)
            finally:
                deployment.GIVE_UP, deployment.STALL = saved

        t = timed({"lloyd": lloyd_run, "deploy": deploy}, 1 if quick else max(1, repeats // 3))
        t0 = time.perf_counter()
        every_trial_to_the_end()
        exhaustive_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        four = gridcov.deploy(grid, method="dijkstra", robots=32, starts=4)
        four_s = time.perf_counter() - t0
        rows.append({"case": f"deploy, {name}, 32 robots", "deploy_s": t.best["deploy"], "lloyd_run_s": t.best["lloyd"],
                     "deploy_vs_lloyd_runs": t.best["deploy"] / t.best["lloyd"],
                     "deploy_cost": float(out["deploy"].cost), "deploy_steps": out["deploy"].steps_used,
                     "every_trial_to_the_end_s": exhaustive_s, "every_trial_to_the_end_cost": float(out["exhaustive"].cost),
                     "every_trial_to_the_end_steps": out["exhaustive"].steps_used,
                     "four_starts_s": four_s, "four_starts_cost": float(four.cost), "four_starts_steps": four.steps_used,
                     "lloyd_cost": float(out["lloyd"].costs[-1]), "lloyd_steps": out["lloyd"].steps,
                     **load_fields(t.load, threads=t.threads)})
    return rows


# -- incremental partitions ----------------------------------------------------------------
def _trajectory(grid, n, speed, steps, warm, seed=1):
    team = gridcov.Coverage(grid, gridcov.start_positions(grid, n, "random", seed=seed), method="dijkstra", max_speed=speed,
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

            def replay():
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
                    b = gridcov.geodesic_voronoi(grid, positions, method="dijkstra")
                    full_t.append(time.perf_counter() - t0)
                    assert np.array_equal(a.labels, b.labels) and np.array_equal(a.distance, b.distance)
                return inc_t, full_t, moved, fresh

            (inc_t, full_t, moved, fresh), load = measured(replay)
            rows.append({"case": f"{n} robots: {name}", "incremental_s": float(np.median(inc_t)),
                         "from_scratch_s": float(np.median(full_t)),
                         "speedup": float(np.median(full_t) / np.median(inc_t)),
                         "mean_speedup_over_steps": float(np.sum(full_t) / np.sum(inc_t)),
                         "robots_changing_cell_per_step": float(np.mean(moved)), "steps": len(inc_t),
                         "steps_recomputed_fresh": fresh, **load_fields(load)})
    return rows


# -- both cores ----------------------------------------------------------------------------
def on_threads(threads: int, func):
    """``func`` run with gridcov limited to ``threads`` threads (0: all cores)."""
    def run():
        saved = config.THREADS
        config.THREADS = threads
        try:
            return func()
        finally:
            config.THREADS = saved
    return run


def section_cores(quick: bool, repeats: int) -> list:
    """The second core: the same work on one thread and on two, interleaved."""
    rows = []
    grid = synthetic_map("office", 1024)
    grid, sites = sites_on(grid, 64)
    part = gridcov.geodesic_voronoi(grid, sites, method="dijkstra")

    def moments():
        p = Partition.from_flat(part.grid, part.sites, part.site_cells, part.method, part.density,
                                part.snapped, part.flat_labels, part.flat_distance)
        return p.centroids

    def partition():
        return gridcov.geodesic_voronoi(grid, sites, method="dijkstra")

    t = timed({"p1": on_threads(1, partition), "p2": on_threads(0, partition),
               "m1": on_threads(1, moments), "m2": on_threads(0, moments)}, repeats)
    fields = load_fields(t.load, threads=t.threads)
    rows.append({"case": "Dijkstra partition (two halves + exact join), office 1024x1024, 64 sites",
                 "one_core_s": t.best["p1"], "two_cores_s": t.best["p2"],
                 "speedup": t.best["p1"] / t.best["p2"], **fields})
    rows.append({"case": "moments (area, mass, centroids, cost), 1024x1024, 64 sites",
                 "one_core_s": t.best["m1"], "two_cores_s": t.best["m2"],
                 "speedup": t.best["m1"] / t.best["m2"], **fields})
    # several maps at once: kernels release the GIL, so two threads run two partitions,
    # each on one core; against the same two one after another, each split on both cores
    other = synthetic_map("random", 1024)
    other, other_sites = sites_on(other, 64)

    def sequential():
        gridcov.geodesic_voronoi(grid, sites, method="dijkstra")
        gridcov.geodesic_voronoi(other, other_sites, method="dijkstra")

    def concurrent():
        t = threading.Thread(target=gridcov.geodesic_voronoi, args=(other, other_sites))
        t.start()
        gridcov.geodesic_voronoi(grid, sites, method="dijkstra")
        t.join()

    t = timed({"s": on_threads(0, sequential), "c": on_threads(1, concurrent)}, repeats)
    rows.append({"case": "two maps (office + random, 1024x1024, 64 sites each): one after another on "
                         "both cores, or at once on one core each",
                 "one_core_s": t.best["s"], "two_cores_s": t.best["c"], "speedup": t.best["s"] / t.best["c"],
                 **load_fields(t.load, threads=t.threads)})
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
    """Cold start. A probe in fresh interpreters: its first calls compile (or load from
    the cache) the kernels they use. Then README's first ``gridcov run`` in a fresh
    environment (an empty kernel cache), against the same run after ``gridcov compile``
    (README's set-up) and ``gridcov compile`` itself."""
    def probe():
        with tempfile.TemporaryDirectory() as cache:
            env = {**os.environ, "NUMBA_CACHE_DIR": cache, "PYTHONPATH": str(ROOT)}
            run = [sys.executable, "-c", _PROBE]
            first = subprocess.run(run, env=env, capture_output=True, text=True, check=True)
            second = subprocess.run(run, env=env, capture_output=True, text=True, check=True)
        return first.stdout, second.stdout

    (first, second), load = measured(probe)
    imp1, cold, warm1 = map(float, first.split())
    imp2, cached, warm2 = map(float, second.split())
    rows = [{"case": "first partition (both engines) + two controller steps, small map",
             "compile_s": cold - warm1, "cache_load_s": cached - warm2, "import_s": imp2,
             "warm_s": warm2, **load_fields(load)}]
    gridcov_cli = Path(sys.executable).with_name("gridcov")
    readme_run = [str(gridcov_cli), "run", str(REAL_MAPS["willow (ROS, 0.1 m)"]), "--snapshots", "5,15", "--quiet"]

    def first_runs():
        with tempfile.TemporaryDirectory() as tmp:
            out = {}
            # a cache of its own for the cold run; gridcov compile fills the other from empty
            for name, cache, command in (("run_cold", "cold", readme_run + ["--out", f"{tmp}/cold"]),
                                         ("compile", "compiled", [str(gridcov_cli), "compile"]),
                                         ("run_after_compile", "compiled", readme_run + ["--out", f"{tmp}/after"])):
                env = {**os.environ, "NUMBA_CACHE_DIR": str(Path(tmp) / f"cache-{cache}")}
                t0 = time.perf_counter()
                subprocess.run(command, env=env, capture_output=True, text=True, check=True, cwd=ROOT)
                out[name] = time.perf_counter() - t0
            return out

    if gridcov_cli.exists():
        t, load = measured(first_runs)
        rows.append({"case": "README's first gridcov run (Willow, 16 robots) in a fresh environment",
                     "run_cold_s": t["run_cold"], "gridcov_compile_s": t["compile"],
                     "run_after_compile_s": t["run_after_compile"],
                     "cold_start_saved_s": t["run_cold"] - t["run_after_compile"], **load_fields(load)})
    return rows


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

                def serially():
                    t0 = time.perf_counter()
                    for task in grid.tasks:
                        sweeps.run_task(task.scenario)
                    return time.perf_counter() - t0

                serial, load = measured(serially)
            finally:
                config.THREADS = threads
            rows.append({"case": f"{label}, one after another here", "seconds": serial, "per_task_s": serial / count,
                         **load_fields(load, threads=1)})
            for workers in (1, 2):
                wait_for_idle(LOAD_LIMIT, WAIT_S)
                with LoadMeter() as meter:
                    result = sweeps.run_sweep(grid, folder / f"workers{workers}", workers=workers)
                rows.append({"case": f"{label}, local cluster of {workers}", **load_fields(meter.load, threads=workers),
                             "seconds": result.tasks_s,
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
        for picked, along, label in ((by_size, "free_cells", "free cells (office, 64 sites)"),
                                     (by_sites, "sites", "sites (office 1024x1024)")):
            if len(picked) >= 2:
                x = np.log([r[along] for r in picked])
                y = np.log([r[engine] for r in picked])
                rows.append({"case": f"{engine[:-2]}: time vs {label}",
                             "exponent": float(np.polyfit(x, y, 1)[0]),
                             "points": [(r[along], r[engine]) for r in picked]})
    return rows


def write(results: dict, out: Path) -> None:
    from gridcov._atomic import write_text

    out.mkdir(parents=True, exist_ok=True)
    write_text(out / "results.json", json.dumps(results, indent=2, default=float), overwrite=True)
    write_text(out / "results.md", to_markdown(results), overwrite=True)


def to_markdown(results: dict) -> str:
    lines = ["# gridcov benchmarks", "", f"{results['machine']}", "",
             f"Rows marked **busy** were taken while other processes held more than {results.get('load_limit', LOAD_LIMIT)} "
             "of the machine's cores (column others_cores, after the retries): re-take them on an idle machine.", ""]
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
            lines.append("| " + " | ".join(("**busy**" if r.get(k) else "") if k == "busy" else _fmt(r.get(k))
                                           for k in keys) + " |")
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
