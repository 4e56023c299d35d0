"""Benchmark section "fastmarching": the rows of issue 16's fast-marching goal alone, in
about a minute instead of the partitions section's twelve: gridcov's fast marching
against scikit-fmm's distance (and distance + extension velocities, its labels) on the
office 1024 x 1024 and the bundled Nav2 warehouse, 64 sites; minimums (and medians) of
interleaved repeats, with the load recorded as in every section. The same cases, keys
and peers as those rows of ``--only partitions``.

    python -m benchmarks --only fastmarching
"""

from __future__ import annotations

import numpy as np

import gridcov

from . import peers
from .suite import REAL_MAPS, load_fields, sites_on, synthetic_map, timed


def case(label: str, grid, n_sites: int, repeats: int) -> dict:
    grid, sites = sites_on(grid, n_sites)
    res = grid.resolution
    rc = np.column_stack([(grid.shape[0] - 0.5) - (sites[:, 1] - grid.origin[1]) / res,
                          (sites[:, 0] - grid.origin[0]) / res - 0.5])      # as the partitions section
    phi, nearest = peers.skfmm_level_set(grid.free, rc)
    funcs = {
        "gridcov_fmm": lambda: gridcov.geodesic_voronoi(grid, sites, method="fmm"),
        "skfmm_distance": lambda: peers.skfmm_distance(phi, res),
        "skfmm_distance_labels": lambda: (peers.skfmm_distance(phi, res), peers.skfmm_labels(phi, nearest, res)),
    }
    t = timed(funcs, repeats)
    best, median = t.best, t.median
    return {"case": label, "cells": grid.shape[0] * grid.shape[1], "free_cells": grid.free_count, "sites": n_sites,
            **{f"{k}_s": v for k, v in best.items()},
            **{f"{k}_median_s": v for k, v in median.items()},
            "fmm_ns_per_free_cell": 1e9 * best["gridcov_fmm"] / grid.free_count,
            "fmm_vs_skfmm_distance": best["skfmm_distance"] / best["gridcov_fmm"],
            "fmm_vs_skfmm_distance_of_medians": median["skfmm_distance"] / median["gridcov_fmm"],
            "fmm_vs_skfmm_labels": best["skfmm_distance_labels"] / best["gridcov_fmm"],
            **load_fields(t.load, threads=t.threads)}


def section_fastmarching(quick: bool, repeats: int) -> list:
    return [case("office 1024x1024", synthetic_map("office", 1024), 64, repeats),
            case("warehouse (Nav2, 0.03 m)", gridcov.load_map(REAL_MAPS["warehouse (Nav2, 0.03 m)"]), 64, repeats)]
