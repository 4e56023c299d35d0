"""Per-site sums over a partition's cells, in a fixed chunk order, for the whole map or a
window of it (see :func:`cell_moments`), and the mass centroids they give."""

from __future__ import annotations

import numpy as np

from . import config
from ._kernels import coords, reduce
from ._parallel import map_chunks
from .grid import GridMap


def aligned_row_chunks(row0: int, n_rows: int) -> list[tuple[int, int]]:
    """Row ranges [start, stop) of a window of ``n_rows`` rows starting at the map's row
    ``row0``, cut where the whole map's reduction chunks are cut (window rows)."""
    step = max(1, int(config.REDUCTION_CHUNK_ROWS))
    cuts = range((row0 // step + 1) * step, row0 + n_rows, step)
    edges = [row0, *cuts, row0 + n_rows]
    return [(a - row0, b - row0) for a, b in zip(edges[:-1], edges[1:]) if b > a]


def cell_moments(labels_flat: np.ndarray, dist_flat: np.ndarray, density: np.ndarray, n_labels: int,
                 row0: int = 0, col0: int = 0, *, threads: bool = True):
    """Per label: the reduce.N_MOMENTS sums and the bounding box (map rows and columns)
    over a partition's flat padded arrays, of the whole map or of a window whose cell
    (0, 0) is the map's (row0, col0); ``density`` is the window's (H, W) field.

    Sums are taken per chunk of the whole map's rows (config.REDUCTION_CHUNK_ROWS), in
    raster order, and chunks are added in order: a label whose cells all lie in the
    window gets bit-equal sums from the window and from the whole map. ``threads``:
    spread the chunks over the worker threads (results do not depend on it)."""
    h, w = density.shape
    pw = w + 2

    def chunk(start, stop):
        sums, bbox = chunk_sums(n_labels)
        reduce.accumulate_moments(labels_flat, dist_flat, density, pw, start, stop, row0, col0, sums, bbox)
        return sums, bbox

    chunks = aligned_row_chunks(row0, h)
    parts = map_chunks(chunk, chunks, h * w) if threads else [chunk(a, b) for a, b in chunks]
    return combined(parts)


def chunk_sums(n_labels: int, n_chunks: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Zero sums and empty boxes (max, -1, max, -1) for one chunk of a moments pass, or
    (with ``n_chunks``) for that many, stacked."""
    lead = () if n_chunks is None else (n_chunks,)
    sums = np.zeros(lead + (n_labels, reduce.N_MOMENTS))
    bbox = np.empty(lead + (n_labels, 4), dtype=np.int64)
    bbox[..., 0::2] = np.iinfo(np.int64).max
    bbox[..., 1::2] = -1
    return sums, bbox


def combined(parts: list) -> tuple[np.ndarray, np.ndarray]:
    """The (sums, boxes) of a moments pass from its chunks' in chunk order: identical on
    any number of cores."""
    sums = np.zeros_like(parts[0][0])
    bbox = parts[0][1].copy()
    for part_sums, part_bbox in parts:
        sums += part_sums
        bbox[:, 0::2] = np.minimum(bbox[:, 0::2], part_bbox[:, 0::2])
        bbox[:, 1::2] = np.maximum(bbox[:, 1::2], part_bbox[:, 1::2])
    return sums, bbox


def centroids_from_moments(grid: GridMap, sums: np.ndarray) -> np.ndarray:
    """(N, 2) world mass centroids from cell_moments sums; NaN where the mass is 0."""
    sums = np.ascontiguousarray(sums, dtype=np.float64)
    out = np.empty((len(sums), 2))
    ox, oy = grid.origin
    coords.centroids(sums, reduce.MASS, reduce.MASS_ROW, reduce.MASS_COL, ox, oy, grid.resolution, grid.shape[0], out)
    return out


__all__ = ["aligned_row_chunks", "cell_moments", "chunk_sums", "combined", "centroids_from_moments"]
