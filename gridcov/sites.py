"""Sites (robot positions) checked against a map: finite, on the map, on free cells, or
moved to the nearest free cell when asked (``snap``), with a warning saying which.

Invariants: the input is never modified; a site that is not finite is always an error;
nearest means Euclidean between cell centres, ties to the first cell in raster order.
"""

from __future__ import annotations

import warnings

import numpy as np

from ._kernels import coords
from ._validate import as_points
from .errors import GridcovWarning, InputError, SiteError, describe
from .grid import GridMap


def prepare_sites(grid: GridMap, sites, *, snap: bool = False, name: str = "sites", on_edges: bool = False):
    """Validate sites in world metres; returns (positions, cells, snapped mask).

    A site that is not finite is always an error. A site outside the map or on an
    obstacle is an error, or with ``snap=True`` is moved to the centre of the free cell
    nearest to it (Euclidean, ties to the first in raster order), with a
    :class:`GridcovWarning`. ``on_edges``: a site on the edge or corner of a free cell
    is in free space (the any-angle model, whose paths run along obstacle edges).
    """
    if not isinstance(grid, GridMap):
        raise InputError(f"grid: expected a GridMap, got {describe(grid)}")
    pts = as_points(sites, name)
    cells = np.empty(pts.shape, dtype=np.int64)
    if coords.locate_free(pts, *grid.origin, grid.resolution, grid.free, cells):
        return pts, cells, np.zeros(len(pts), dtype=bool)     # the common case, in one pass
    bad = ~np.isfinite(pts).all(axis=1)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise SiteError(f"{name}[{k}]: expected finite (x, y) metres, got ({pts[k, 0]}, {pts[k, 1]})")
    cells = grid.world_to_cell(pts)
    inside = grid.contains(cells)
    free = np.zeros(len(pts), dtype=bool)
    free[inside] = grid.free[cells[inside, 0], cells[inside, 1]]
    if on_edges and not free.all():
        _onto_free_edges(grid, pts, cells, free)
    snapped = ~free
    if snapped.any():
        if not snap:
            k = int(np.flatnonzero(snapped)[0])
            x, y = pts[k]
            r, c = cells[k]
            if not inside[k]:
                xmin, xmax, ymin, ymax = grid.extent
                raise SiteError(f"{name}[{k}] at ({x:g}, {y:g}) m is outside the map (cell ({r}, {c}); "
                                f"the map spans x {xmin:g}..{xmax:g}, y {ymin:g}..{ymax:g}); "
                                f"pass snap=True to move it to the nearest free cell")
            raise SiteError(f"{name}[{k}] at ({x:g}, {y:g}) m lies on an obstacle (cell ({r}, {c})); "
                            f"pass snap=True to move it to the nearest free cell")
        if grid.free_count == 0:
            raise SiteError(f"{name}: the map has no free cell to snap sites to")
        for k in np.flatnonzero(snapped):
            cells[k] = nearest_free_cell(grid, pts[k])
        pts[snapped] = grid.cell_to_world(cells[snapped])
        moved = ", ".join(f"{k} -> ({pts[k, 0]:g}, {pts[k, 1]:g})" for k in np.flatnonzero(snapped)[:5])
        more = "" if snapped.sum() <= 5 else f" and {int(snapped.sum()) - 5} more"
        warnings.warn(f"{name}: moved {int(snapped.sum())} site(s) to the nearest free cell: {moved}{more}",
                      GridcovWarning, stacklevel=3)
    return pts, cells, snapped


#: Cells of round-off within which a point counts as on a cell edge (world metres go
#: through a division on the way to cells).
EDGE_CELLS = 1e-9


def _onto_free_edges(grid: GridMap, pts, cells, free) -> None:
    """A point on the edge (or corner) of a free cell is in free space for the any-angle
    engine, even when :meth:`GridMap.world_to_cell` gives it to the occupied cell across
    that edge: its exact paths run along obstacle edges and a robot may stop on one. Such a
    site takes the first free cell, in raster order, whose closed square holds it
    (``cells`` and ``free`` are updated in place)."""
    h, w = grid.shape
    g = grid.world_to_grid(pts) + 0.5           # cell r spans [r, r + 1) here
    edge = np.abs(g - np.round(g)) <= EDGE_CELLS
    for k in np.flatnonzero(~free & edge.any(axis=1)):
        rows = [int(np.round(g[k, 0])) - 1, int(np.round(g[k, 0]))] if edge[k, 0] else [int(cells[k, 0])]
        cols = [int(np.round(g[k, 1])) - 1, int(np.round(g[k, 1]))] if edge[k, 1] else [int(cells[k, 1])]
        for r in rows:
            for c in cols:
                if 0 <= r < h and 0 <= c < w and grid.free[r, c]:
                    cells[k] = (r, c)
                    free[k] = True
                    break
            if free[k]:
                break


def nearest_free_cell(grid: GridMap, point) -> np.ndarray:
    """(row, col) of the free cell whose centre is nearest to a world point (Euclidean;
    ties go to the first in raster order). The map must have a free cell."""
    from scipy import ndimage

    h, w = grid.shape
    rc = grid.world_to_cell([point])[0]
    r0, c0 = int(np.clip(rc[0], 0, h - 1)), int(np.clip(rc[1], 0, w - 1))
    nearest = grid.memo("nearest_free", lambda: ndimage.distance_transform_edt(~grid.free, return_indices=True)[1])
    near = nearest[:, r0, c0]
    # the clamped cell's nearest free cell bounds the answer; search the window it spans
    bound = np.hypot(*(grid.cell_to_world([near])[0] - point)) / grid.resolution + 1.5
    span = int(np.ceil(bound)) + abs(int(rc[0]) - r0) + abs(int(rc[1]) - c0)
    rows = slice(max(0, r0 - span), min(h, r0 + span + 1))
    cols = slice(max(0, c0 - span), min(w, c0 + span + 1))
    window = np.argwhere(grid.free[rows, cols]) + [rows.start, cols.start]
    d2 = np.sum((grid.cell_to_world(window) - point) ** 2, axis=1)
    return window[int(np.argmin(d2))]


def into_free_cells(grid: GridMap, pts) -> tuple[np.ndarray, np.ndarray]:
    """(points, which moved): points that :meth:`GridMap.world_to_cell` gives to an
    occupied cell although they lie on the edge or corner of a free cell (as
    prepare_sites(on_edges=True) has it) moved the least into that free cell: onto its
    closed edge, then whole ulps toward its centre until world_to_cell gives it, so that
    :meth:`GridMap.is_free` holds for them. Any other point is returned unchanged."""
    pts = np.array(pts, dtype=np.float64).reshape(-1, 2)
    was_free = grid.is_free(pts)
    if was_free.all():
        return pts, ~was_free
    cells, free = grid.world_to_cell(pts), was_free.copy()
    _onto_free_edges(grid, pts, cells, free)
    moved = free & ~was_free
    half = grid.resolution / 2
    for k in np.flatnonzero(moved):
        centre = grid.cell_to_world(cells[k:k + 1])[0]
        for axis, index in ((0, 1), (1, 0)):        # x gives the column, y the row
            if grid.world_to_cell(pts[k:k + 1])[0, index] != cells[k, index]:
                pts[k, axis] = np.clip(pts[k, axis], centre[axis] - half, centre[axis] + half)
            while grid.world_to_cell(pts[k:k + 1])[0, index] != cells[k, index]:
                pts[k, axis] = np.nextafter(pts[k, axis], centre[axis])
    return pts, moved


__all__ = ["prepare_sites", "nearest_free_cell", "into_free_cells"]
