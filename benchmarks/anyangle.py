"""Benchmark section "anyangle": the exact any-angle engine against scipy's csgraph solve
(the 8-connected graph, its build timed apart and not counted), gridcov's own Dijkstra and
fast marching, on the cases issue 14 names: the office 1024 x 1024 with 64 sites and the
bundled Nav2 warehouse with 64 sites; medians and minimums of interleaved repeats, with the
load average before and after. Also one core against two, the CPU time per call (all
threads) and how far two threads' wall time is from half of it, how many bundles the
flood processes per free cell, and the working memory per cell.

    python -m benchmarks --only anyangle
"""

from __future__ import annotations

import os
import resource
import time

import numpy as np

import gridcov
from gridcov import anyangle
from gridcov._kernels import anyangle_grid as counters
from gridcov._memory import partition_bytes

from . import peers
from .suite import REAL_MAPS, load_fields, sites_on, synthetic_map, timed


def case(label: str, grid, n_sites: int, repeats: int) -> dict:
    grid, sites = sites_on(grid, n_sites)
    cells = grid.world_to_cell(sites)
    t0 = time.perf_counter()
    graph = peers.scipy_graph(grid.free, grid.resolution)
    build = time.perf_counter() - t0
    funcs = {
        "anyangle": lambda: gridcov.geodesic_voronoi(grid, sites, method="anyangle"),
        "anyangle_one_core": lambda: anyangle.run(grid, sites, False, split=False),
        "dijkstra": lambda: gridcov.geodesic_voronoi(grid, sites, method="dijkstra"),
        "fmm": lambda: gridcov.geodesic_voronoi(grid, sites, method="fmm"),
        "scipy_solve": lambda: peers.scipy_partition(graph, grid.shape, cells),
    }
    load_before = os.getloadavg()[0]
    timing = timed(funcs, repeats)
    t, best = timing.median, timing.best
    cpu = {k: cpu_per_call(funcs[k]) for k in ("anyangle", "anyangle_one_core")}
    stats = np.zeros(counters.N_STATS, dtype=np.int64)
    anyangle.run(grid, sites, False, stats)
    free = grid.free_count
    h, w = grid.shape
    return {"case": label, "cells": h * w, "free_cells": free, "sites": n_sites,
            "corners": anyangle.count_corners(grid), "scipy_graph_build_s": build,
            **{f"{k}_s": v for k, v in t.items()},
            **{f"{k}_min_s": v for k, v in best.items()},
            "anyangle_vs_scipy_solve": t["scipy_solve"] / t["anyangle"],
            "anyangle_vs_scipy_solve_of_minimums": best["scipy_solve"] / best["anyangle"],
            "anyangle_one_core_vs_scipy_solve": t["scipy_solve"] / t["anyangle_one_core"],
            "two_cores_vs_one": t["anyangle_one_core"] / t["anyangle"],
            **{f"{k}_cpu_s": v for k, v in cpu.items()},
            "anyangle_wall_over_half_cpu": t["anyangle"] / (cpu["anyangle"] / 2),
            "anyangle_vs_dijkstra": t["anyangle"] / t["dijkstra"],
            "bundles_per_free_cell": stats[counters.STAT_POPPED] / free,
            "merged_per_free_cell": stats[counters.STAT_MERGED] / free,
            "pruned_per_free_cell": stats[counters.STAT_PRUNED] / free,
            "late_per_free_cell": stats[counters.STAT_LATE] / free,
            "estimated_bytes_per_cell": partition_bytes(grid, "anyangle", None, False) / (h * w),
            "load_average": " ".join(f"{x:.1f}" for x in os.getloadavg()),
            "load_before": round(load_before, 1), **load_fields(timing.load, threads=timing.threads)}


def cpu_per_call(func, calls: int = 5) -> float:
    """Median CPU seconds of all this process's threads per call: the work, which a busy
    neighbour inflates less than the wall time (two threads' wall over half their CPU
    is 1 when both cores work the whole call; a map too small to split runs on one)."""
    spent = []
    for _ in range(calls):
        r0 = resource.getrusage(resource.RUSAGE_SELF)
        func()
        r1 = resource.getrusage(resource.RUSAGE_SELF)
        spent.append((r1.ru_utime + r1.ru_stime) - (r0.ru_utime + r0.ru_stime))
    return float(np.median(spent))


def section_anyangle(quick: bool, repeats: int) -> list:
    rows = [case("office 1024x1024", synthetic_map("office", 1024), 64, repeats),
            case("warehouse (Nav2, 0.03 m)", gridcov.load_map(REAL_MAPS["warehouse (Nav2, 0.03 m)"]), 64, repeats)]
    if not quick:
        rows.append(case("office 1024x1024", synthetic_map("office", 1024), 256, repeats))
        for name in ("willow (ROS, 0.1 m)", "intel (SLAM, 0.05 m)", "64room (MovingAI)"):
            rows.append(case(name, gridcov.load_map(REAL_MAPS[name]), 64, repeats))
    return rows
