"""What a robot knows of the density phi.

``KnownDensity``: the whole field, the same for every robot (the paper's setting, and the
only one in which distributed and centralized runs agree exactly).

``SensedDensity``: a robot knows phi only on cells it has sensed (cell centres within its
sensing radius, Euclidean) or that a region's previous owner handed over with R_ij.
Elsewhere it assumes ``prior`` per m^2 (by default the mean of what it knows). Knowledge
is stored in square tiles, so memory grows with what a robot has learnt, not with the map.
"""

from __future__ import annotations

import numpy as np

from .messages import Region, trimmed

TILE = 64


class KnownDensity:
    mode = "known"

    def __init__(self, phi: np.ndarray):
        self._phi = phi

    def window(self, r0: int, r1: int, c0: int, c1: int, free: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(self._phi[r0:r1, c0:c1])

    def handover_payload(self, region: Region):
        """(mass per cell-area sum, the known part of ``region`` or None, its values)."""
        values = self._phi[region.row:region.row + region.mask.shape[0],
                           region.col:region.col + region.mask.shape[1]][region.mask]
        return float(values.sum()), None, None


class SensedDensity:
    mode = "sensed"

    def __init__(self, shape, prior: float | None = None):
        self._shape = shape
        self._prior = prior
        self._tiles: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}
        self._sum = 0.0
        self._count = 0

    # -- learning ------------------------------------------------------------------------
    def learn(self, rows: np.ndarray, cols: np.ndarray, values: np.ndarray) -> int:
        """Record phi at map cells (rows, cols); returns how many were new."""
        new = 0
        tr, tc = rows // TILE, cols // TILE
        keys = tr * (self._shape[1] // TILE + 1) + tc
        order = np.argsort(keys, kind="stable")
        keys, rows, cols, values = keys[order], rows[order], cols[order], values[order]
        cuts = np.flatnonzero(np.diff(keys)) + 1
        for part in np.split(np.arange(len(keys)), cuts):
            if len(part) == 0:
                continue
            key = (int(rows[part[0]] // TILE), int(cols[part[0]] // TILE))
            tile = self._tiles.get(key)
            if tile is None:
                tile = (np.zeros((TILE, TILE)), np.zeros((TILE, TILE), dtype=bool))
                self._tiles[key] = tile
            lr, lc = rows[part] % TILE, cols[part] % TILE
            fresh = ~tile[1][lr, lc]
            tile[0][lr, lc] = values[part]
            tile[1][lr, lc] = True
            new += int(fresh.sum())
            self._sum += float(values[part][fresh].sum())
            self._count += int(fresh.sum())
        return new

    def learn_region(self, region: Region, values: np.ndarray) -> int:
        cells = region.cells()
        return self.learn(cells[:, 0], cells[:, 1], values)

    # -- reading -------------------------------------------------------------------------
    @property
    def prior(self) -> float:
        if self._prior is not None:
            return self._prior
        return self._sum / self._count if self._count else 1.0

    def known_cells(self) -> int:
        return self._count

    def _known_window(self, r0, r1, c0, c1):
        values = np.zeros((r1 - r0, c1 - c0))
        known = np.zeros((r1 - r0, c1 - c0), dtype=bool)
        for tr in range(r0 // TILE, (r1 - 1) // TILE + 1):
            for tc in range(c0 // TILE, (c1 - 1) // TILE + 1):
                tile = self._tiles.get((tr, tc))
                if tile is None:
                    continue
                a0, a1 = max(r0, tr * TILE), min(r1, (tr + 1) * TILE)
                b0, b1 = max(c0, tc * TILE), min(c1, (tc + 1) * TILE)
                src = (slice(a0 - tr * TILE, a1 - tr * TILE), slice(b0 - tc * TILE, b1 - tc * TILE))
                dst = (slice(a0 - r0, a1 - r0), slice(b0 - c0, b1 - c0))
                values[dst] = tile[0][src]
                known[dst] = tile[1][src]
        return values, known

    def window(self, r0: int, r1: int, c0: int, c1: int, free: np.ndarray) -> np.ndarray:
        """The density this robot works with on a window: what it knows, the prior on
        free cells it does not know, 0 on obstacles."""
        values, known = self._known_window(r0, r1, c0, c1)
        return np.where(known, values, np.where(free, self.prior, 0.0))

    def handover_payload(self, region: Region):
        values, known = self._known_window(region.row, region.row + region.mask.shape[0],
                                           region.col, region.col + region.mask.shape[1])
        inside = known & region.mask
        mass = float(values[inside].sum() + self.prior * np.count_nonzero(region.mask & ~known))
        part = trimmed(inside, region.row, region.col)
        if part is None:
            return mass, None, None
        return mass, part, values[inside]   # raster order, as the trimmed region lists them


class Sensor:
    """A robot's density sensor: reads the true phi at free cell centres within ``radius``
    metres of the robot. It is part of the simulated world, not of the robot's knowledge."""

    def __init__(self, grid, phi: np.ndarray, radius_m: float):
        self._grid = grid
        self._phi = phi
        self.radius = radius_m
        reach = int(np.ceil(radius_m / grid.resolution)) + 1
        dr, dc = np.mgrid[-reach:reach + 1, -reach:reach + 1]
        self._offsets = np.stack([dr.ravel(), dc.ravel()], axis=1)

    def read(self, xy):
        grid = self._grid
        h, w = grid.shape
        cell = grid.world_to_cell([xy])[0]
        cells = self._offsets + cell
        ok = (cells[:, 0] >= 0) & (cells[:, 0] < h) & (cells[:, 1] >= 0) & (cells[:, 1] < w)
        cells = cells[ok]
        centres = grid.cell_to_world(cells)
        near = np.hypot(*(centres - np.asarray(xy)).T) <= self.radius
        cells = cells[near]
        cells = cells[grid.free[cells[:, 0], cells[:, 1]]]
        return cells[:, 0], cells[:, 1], self._phi[cells[:, 0], cells[:, 1]]


__all__ = ["KnownDensity", "SensedDensity", "Sensor", "TILE"]
