"""Range-limited cells (``radius=r``): where the engines stop their fronts, what is cut
off beyond each site's own radius, and what no site covers.

A range-limited cell is V_i ∩ B(p_i, r_i) (Cortés, Martínez and Bullo, ESAIM: COCV 11,
2005). The engines stop at the largest radius: every cell within it then has its
unlimited label and distance (a shortest path to a cell within r runs through cells
within r, and no site nearer to it is farther than r). With radii that differ, a cell
whose nearest site lies beyond that site's own radius is cut off afterwards. Fast
marching stops a few cells beyond the largest radius, so that its march order within
it is the unlimited one.
"""

from __future__ import annotations

import math

import numpy as np

from . import config
from ._kernels import dijkstra, limited
from ._parallel import map_chunks

#: Cells beyond the largest radius (plus a bucket) at which fast-marching fronts stop: a
#: cell's time comes from cells at most two back, frozen at most a bucket out of order,
#: so within the radius the march is the unlimited one.
FMM_SLACK_CELLS = 3.0


def dijkstra_cutoff(site_radius: np.ndarray | None, resolution: float, shift: int) -> np.int64:
    """The Dijkstra queue's fixed-point limit for these radii (none: UNREACHED)."""
    if site_radius is None:
        return dijkstra.UNREACHED
    return dijkstra.cutoff(float(site_radius.max()), resolution, shift)


def fmm_cutoff(site_radius: np.ndarray | None, resolution: float) -> float:
    """The fast-marching limit (metres) for these radii (none: inf)."""
    if site_radius is None:
        return np.inf
    return float(site_radius.max()) + (float(config.FMM_BUCKET_WIDTH) + FMM_SLACK_CELLS) * resolution


def clip(labels: np.ndarray, dist: np.ndarray, site_radius: np.ndarray) -> None:
    """Unassign, in place, the flat cells farther than their own site's radius."""
    half = len(labels) // 2
    map_chunks(lambda a, b: limited.clip_to_radius(labels, dist, site_radius, a, b),
               [(0, half), (half, len(labels))])


def uncovered(grid, site_cells: np.ndarray, labels: np.ndarray, density: np.ndarray) -> tuple[int, float]:
    """(cells, density sum) of the free cells a site can reach (their component holds a
    site) that no cell holds."""
    comp, count = grid.components()
    held = np.zeros(count + 1, dtype=bool)      # held[-1]: obstacles (component -1)
    held[np.unique(comp[site_cells[:, 0], site_cells[:, 1]])] = True
    outside = held[comp] & (labels < 0)
    return int(np.count_nonzero(outside)), float(density[outside].sum())


def exact_range(grid, site_radius) -> float:
    """The radio range (Euclidean) at which distributed range-limited cells are exact: 2r
    for the largest radius r, plus a cell's diagonal, since a robot stands up to half a
    diagonal from the centre of its cell, where its grid distances start."""
    return 2.0 * float(np.max(site_radius)) + math.sqrt(2.0) * grid.resolution


def words(site_radius: np.ndarray) -> str:
    """'1.5' or '0.5-2' (metres), for reprs and logs."""
    lo, hi = float(site_radius.min()), float(site_radius.max())
    return f"{lo:g}" if lo == hi else f"{lo:g}-{hi:g}"


__all__ = ["exact_range", "dijkstra_cutoff", "fmm_cutoff", "clip", "uncovered", "words", "FMM_SLACK_CELLS"]
