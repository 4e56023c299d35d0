"""The occupancy grid: an immutable free-space mask with a resolution and a world frame.

Conventions
-----------
* Arrays are indexed ``(row, col)``; row 0 is the top row of the image.
* World points are ``(x, y)`` in metres with y pointing up. ``origin`` is the world
  position of the lower-left corner of the lower-left cell, as in ROS map_server.
* The centre of cell ``(r, c)`` is ``x = ox + (c + 0.5) * res``,
  ``y = oy + (H - r - 0.5) * res``.
* Everything outside the grid is occupied.
* Motion is 8-connected without corner cutting: a diagonal step needs both orthogonal
  cells beside it free. Free space is therefore connected exactly when it is
  4-connected, which is what :meth:`GridMap.components` reports.
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy import ndimage

from . import config
from ._kernels import coords
from ._validate import as_cells, as_points, positive_number, readonly
from .errors import CellLimitError, GridcovWarning, InputError, describe

_FOUR_CONNECTED = ndimage.generate_binary_structure(2, 1)

#: Metres per cell a map may have: wide enough for any robot, narrow enough that cell
#: areas, squared distances and world coordinates stay normal float64 numbers.
MIN_RESOLUTION, MAX_RESOLUTION = 1e-12, 1e12
#: Largest world coordinate (metres) of a map's corners.
MAX_COORDINATE = 1e15


def check_cell_limit(shape, name: str, max_cells: int | None = None) -> None:
    """Refuse a grid of more than ``max_cells`` cells (``config.MAX_CELLS`` by default)."""
    limit = config.MAX_CELLS if max_cells is None else int(max_cells)
    cells = int(np.prod(shape, dtype=object))
    if cells > limit:
        raise CellLimitError(
            f"{name}: map of {shape[0]} x {shape[1]} = {cells} cells exceeds the cell limit of "
            f"{limit}; pass max_cells= or set gridcov.config.MAX_CELLS to allow it")


def check_resolution(value, name: str = "resolution") -> float:
    """Metres per cell as a float, within MIN_RESOLUTION .. MAX_RESOLUTION."""
    res = positive_number(value, name)
    if not MIN_RESOLUTION <= res <= MAX_RESOLUTION:
        raise InputError(f"{name}: expected {MIN_RESOLUTION:g} to {MAX_RESOLUTION:g} metres per cell, "
                         f"got {res:g}")
    return res


def check_extent(shape, resolution: float, origin: tuple[float, float]) -> None:
    """Refuse a map whose corners lie farther than MAX_COORDINATE from (0, 0)."""
    h, w = shape
    if max(abs(origin[0]) + w * resolution, abs(origin[1]) + h * resolution) > MAX_COORDINATE:
        raise InputError(f"origin: the map's corners must lie within {MAX_COORDINATE:g} m of (0, 0), "
                         f"got origin ({origin[0]:g}, {origin[1]:g}) and an extent of "
                         f"{w * resolution:g} x {h * resolution:g} m")


def check_frame(shape, resolution: float, origin: tuple[float, float]) -> None:
    """Refuse a map whose cells do not map back to themselves in float64: the centre of
    every cell, taken to world metres and back (as :meth:`GridMap.cell_to_world` and
    :meth:`GridMap.world_to_cell` do), must land in the same cell. Far from (0, 0) the
    spacing of float64 numbers grows past a cell (about ``resolution * 2**51`` metres);
    warns where coordinates keep less than a millionth of a cell."""
    h, w = shape
    ox, oy = origin
    cols = np.arange(w, dtype=np.float64)
    rows = np.arange(h, dtype=np.float64)
    with np.errstate(over="ignore", invalid="ignore"):
        x = ox + (cols + 0.5) * resolution
        y = oy + (h - 0.5 - rows) * resolution
        bad_cols = int(np.count_nonzero(np.floor((x - ox) / resolution) != cols))
        bad_rows = int(np.count_nonzero(h - 1 - np.floor((y - oy) / resolution) != rows))
    if bad_cols or bad_rows:
        bad = bad_cols * h + bad_rows * w - bad_cols * bad_rows
        limit = resolution * 2.0 ** 51
        raise InputError(f"origin: ({ox:g}, {oy:g}) m with cells of {resolution:g} m: {bad} of the {h * w} "
                         f"cells do not map back to themselves in float64 (coordinates must stay within "
                         f"about {limit:.3g} m of (0, 0) at this resolution: resolution x 2^51); move the "
                         f"origin nearer (0, 0)")
    far = max(abs(ox), abs(ox + w * resolution), abs(oy), abs(oy + h * resolution))
    if np.spacing(far) > 1e-6 * resolution:
        warnings.warn(f"origin: coordinates near {far:.3g} m keep only {np.spacing(far) / resolution:.2g} "
                      f"of a {resolution:g} m cell in float64; results depend on the origin there; move it "
                      f"nearer (0, 0)", GridcovWarning, stacklevel=4)


def _as_array(value, name: str) -> np.ndarray:
    try:
        return np.asarray(value)
    except (TypeError, ValueError, OverflowError):
        raise InputError(f"{name}: expected a 2-D array (H, W), got {describe(value)}") from None


def _as_mask(arr: np.ndarray) -> np.ndarray:
    """A new bool array holding only 0 and 1 bytes (an array read from a file may hold
    other bytes in a bool array, which numpy's own operations then treat inconsistently)."""
    if arr.dtype == np.bool_:
        return np.not_equal(arr.view(np.uint8), 0)
    return arr != 0


class GridMap:
    """An immutable occupancy grid.

    Parameters
    ----------
    free : (H, W) array_like of bool
        True where a robot may be. Copied; the copy is read-only.
    resolution : float
        Metres per cell (> 0).
    origin : (x, y)
        World position, in metres, of the lower-left corner of the lower-left cell.
    unknown : (H, W) array_like of bool, optional
        Cells the source map marked unknown. Informational: whether they are free was
        decided when the map was built (obstacles unless the user said otherwise).
    name : str, optional
        Where the map came from, for summaries and error messages.

    Examples
    --------
    >>> import numpy as np
    >>> grid = GridMap(free=np.ones((4, 6), bool), resolution=0.5, origin=(-1.0, 2.0))
    >>> grid.cell_to_world([[3, 0]])
    array([[-0.75,  2.25]])
    >>> grid.world_to_cell([[-0.75, 2.25]])
    array([[3, 0]])
    """

    __slots__ = ("_free", "_resolution", "_origin", "_unknown", "_name", "_cache", "__weakref__")

    def __init__(self, free, resolution: float = config.DEFAULT_RESOLUTION,
                 origin=(0.0, 0.0), *, unknown=None, name: str | None = None):
        free_arr = _as_array(free, "free")
        if free_arr.ndim != 2 or free_arr.shape[0] == 0 or free_arr.shape[1] == 0:
            raise InputError(f"free: expected a non-empty 2-D array (H, W), got shape {free_arr.shape}")
        check_cell_limit(free_arr.shape, "free")
        if free_arr.dtype != np.bool_:
            if not (np.issubdtype(free_arr.dtype, np.integer) and np.isin(free_arr, (0, 1)).all()):
                raise InputError(f"free: expected a bool array (or integers 0/1), got {describe(free_arr)}")
        res = check_resolution(resolution)
        org = as_points(origin, "origin")
        if org.shape[0] != 1 or not np.isfinite(org).all():
            raise InputError(f"origin: expected one finite (x, y) pair, got {describe(origin)}")
        check_extent(free_arr.shape, res, (float(org[0, 0]), float(org[0, 1])))
        check_frame(free_arr.shape, res, (float(org[0, 0]), float(org[0, 1])))
        unk = None
        if unknown is not None:
            unk = _as_array(unknown, "unknown")
            if unk.dtype != np.bool_ and not (np.issubdtype(unk.dtype, np.integer)
                                              and np.isin(unk, (0, 1)).all()):
                raise InputError(f"unknown: expected a bool array (or integers 0/1), got {describe(unk)}")
            if unk.shape != free_arr.shape:
                raise InputError(f"unknown (shape {unk.shape}) must have the same shape as free "
                                 f"(shape {free_arr.shape})")
            unk = readonly(_as_mask(unk))
        object.__setattr__(self, "_free", readonly(_as_mask(free_arr)))
        object.__setattr__(self, "_resolution", res)
        object.__setattr__(self, "_origin", (float(org[0, 0]), float(org[0, 1])))
        object.__setattr__(self, "_unknown", unk)
        object.__setattr__(self, "_name", name)
        object.__setattr__(self, "_cache", {})

    def __setattr__(self, key, value):
        raise AttributeError("GridMap is immutable; methods such as inflate() return a new map")

    # -- basic properties -------------------------------------------------------------
    @property
    def free(self) -> np.ndarray:
        """(H, W) read-only bool array, True on free cells."""
        return self._free

    @property
    def resolution(self) -> float:
        """Metres per cell."""
        return self._resolution

    @property
    def origin(self) -> tuple[float, float]:
        """World (x, y) of the lower-left corner of the lower-left cell."""
        return self._origin

    @property
    def unknown(self) -> np.ndarray | None:
        """(H, W) read-only bool array of cells the source marked unknown, or None."""
        return self._unknown

    @property
    def name(self) -> str | None:
        return self._name

    @property
    def shape(self) -> tuple[int, int]:
        return self._free.shape

    @property
    def cell_area(self) -> float:
        """Area of one cell in m^2."""
        return self._resolution ** 2

    @property
    def free_count(self) -> int:
        """Number of free cells."""
        return self.memo("free_count", lambda: int(np.count_nonzero(self._free)))

    @property
    def free_area(self) -> float:
        """Free area in m^2."""
        return self.free_count * self.cell_area

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """World bounds ``(xmin, xmax, ymin, ymax)`` in metres."""
        h, w = self.shape
        ox, oy = self._origin
        return (ox, ox + w * self._resolution, oy, oy + h * self._resolution)

    # -- derived values, computed once ---------------------------------------------------
    def memo(self, key: str, compute):
        """``compute()``, computed the first time ``key`` is asked for on this map and kept
        with it (a map never changes, so what is derived from it never goes stale). How
        modules keep per-map values: partitions' nearest-free-cell index, the uniform
        density, components."""
        try:
            return self._cache[key]
        except KeyError:
            value = self._cache[key] = compute()
            return value

    def memoized(self, key: str) -> bool:
        """Has :meth:`memo` kept a value for ``key``?"""
        return key in self._cache

    # -- conversions ------------------------------------------------------------------
    def world_to_cell(self, xy) -> np.ndarray:
        """(N, 2) int64 ``(row, col)`` of the cells holding world points ``xy``.

        Points on a shared cell edge go to the cell above/right of it. Cells outside the
        grid are returned as they fall (use :meth:`contains` or :meth:`is_free`).
        """
        pts = as_points(xy, "xy", allow_empty=True)
        cells = np.empty(pts.shape, dtype=np.int64)
        # points far away become +-inf on the way, and are clamped to coords.FAR_CELL
        if not coords.world_to_cells(pts, *self._origin, self._resolution, self.shape[0], cells):
            raise InputError(f"xy: expected finite coordinates, got {describe(pts)} with NaN or inf")
        return cells

    def cell_to_world(self, rc) -> np.ndarray:
        """(N, 2) float64 world ``(x, y)`` of the centres of cells ``rc``."""
        return self.grid_to_world(as_cells(rc, "rc"))

    def world_to_grid(self, xy) -> np.ndarray:
        """(N, 2) float64 continuous grid coordinates ``(row, col)`` of world points:
        cell (r, c) spans [r - 0.5, r + 0.5] x [c - 0.5, c + 0.5], its centre at (r, c).
        The kernels' coordinates; :meth:`grid_to_world` is the inverse."""
        pts = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        h = self.shape[0]
        return np.column_stack([(h - 0.5) - (pts[:, 1] - self._origin[1]) / self._resolution,
                                (pts[:, 0] - self._origin[0]) / self._resolution - 0.5])

    def grid_to_world(self, rc) -> np.ndarray:
        """(N, 2) float64 world ``(x, y)`` of continuous grid coordinates ``(row, col)``
        (integer ones are cell centres; see :meth:`world_to_grid`)."""
        rc = np.asarray(rc).reshape(-1, 2)
        h = self.shape[0]
        return np.column_stack([self._origin[0] + (rc[:, 1] + 0.5) * self._resolution,
                                self._origin[1] + (h - 0.5 - rc[:, 0]) * self._resolution])

    def contains(self, rc) -> np.ndarray:
        """(N,) bool: which cells lie inside the grid."""
        cells = as_cells(rc, "rc")
        h, w = self.shape
        return (cells[:, 0] >= 0) & (cells[:, 0] < h) & (cells[:, 1] >= 0) & (cells[:, 1] < w)

    def is_free(self, xy) -> np.ndarray:
        """(N,) bool: which world points lie in a free cell (outside the grid is occupied)."""
        cells = self.world_to_cell(xy)
        inside = self.contains(cells)
        out = np.zeros(len(cells), dtype=bool)
        out[inside] = self._free[cells[inside, 0], cells[inside, 1]]
        return out

    def cell_centres(self) -> tuple[np.ndarray, np.ndarray]:
        """World ``x`` (W,) of each column's centres and ``y`` (H,) of each row's."""
        h, w = self.shape
        x = self._origin[0] + (np.arange(w) + 0.5) * self._resolution
        y = self._origin[1] + (h - np.arange(h) - 0.5) * self._resolution
        return x, y

    # -- derived maps and analysis ----------------------------------------------------
    def inflate(self, radius_m: float) -> "GridMap":
        """A new map with obstacles grown by a Euclidean radius (configuration space).

        A free cell stays free only if its centre is farther than ``radius_m`` from the
        centre of every obstacle cell, counting the ring of out-of-bounds cells around
        the grid as obstacles: exactly, the squared distance in cells, an integer, must
        exceed ``(radius_m / resolution) ** 2``. ``radius_m = 0`` returns an equal map.
        """
        import cv2

        radius = positive_number(radius_m, "radius_m", allow_zero=True)
        if radius == 0:
            return self._with_free(self._free)
        # no cell is farther than this from the border; a larger radius clears the map the
        # same way and would overflow the float32 distances
        radius = min(radius, (sum(self.shape) + 2) * self._resolution)
        padded = np.pad(self._free, 1, constant_values=False).astype(np.uint8)
        # DIST_MASK_PRECISE is the exact Euclidean transform (Felzenszwalb-Huttenlocher),
        # computed in float32: the squared distance, an integer, is recovered exactly by
        # rounding (to 2**22, far beyond any robot radius), so a radius equal to a
        # lattice distance is decided exactly.
        # (float32 whatever dstType says; a float32 array against a float scalar would
        # compare in float32, hence the cast)
        dist_cells = cv2.distanceTransform(padded, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)[1:-1, 1:-1]
        dist_cells = dist_cells.astype(np.float64)
        radius_cells = radius / self._resolution
        return self._with_free(self._free & (np.rint(dist_cells * dist_cells) > radius_cells * radius_cells))

    def _with_free(self, free: np.ndarray) -> "GridMap":
        return GridMap(free, self._resolution, self._origin, unknown=self._unknown, name=self._name)

    def components(self) -> tuple[np.ndarray, int]:
        """Connected components of free space under the motion graph.

        Returns ``(labels, count)``: (H, W) int32 labels 0..count-1 on free cells and -1
        on obstacles. Components are numbered in raster order of their first cell.
        """
        def label():
            labels = np.empty(self.shape, dtype=np.int32)  # 4 bytes per cell, no copies
            count = ndimage.label(self._free, structure=_FOUR_CONNECTED, output=labels)
            labels -= 1
            return readonly(labels), int(count)

        return self.memo("components", label)

    def largest_component(self) -> "GridMap":
        """A new map keeping only the largest free component (ties: the first in raster order)."""
        labels, count = self.components()
        if count <= 1:
            return self._with_free(self._free)
        sizes = np.bincount(labels[labels >= 0], minlength=count)
        return self._with_free(labels == int(np.argmax(sizes)))

    def summary(self) -> dict:
        """Size, resolution, extent, free area and fractions, unknown cells, components and
        the largest one's cells and area (what ``largest_component()`` keeps)."""
        h, w = self.shape
        labels, count = self.components()
        largest = int(np.bincount(labels[labels >= 0]).max()) if count else 0
        unknown_cells = 0 if self._unknown is None else int(np.count_nonzero(self._unknown))
        xmin, xmax, ymin, ymax = self.extent
        return {
            "name": self._name,
            "rows": h,
            "cols": w,
            "resolution_m": self._resolution,
            "origin_m": list(self._origin),
            "extent_m": [xmin, xmax, ymin, ymax],
            "free_cells": self.free_count,
            "free_area_m2": self.free_area,
            "free_fraction": self.free_count / (h * w),
            "unknown_cells": unknown_cells,
            "unknown_fraction": unknown_cells / (h * w),
            "components": count,
            "largest_component_cells": largest,
            "largest_component_area_m2": largest * self.cell_area,
        }

    def describe(self) -> str:
        """A readable multi-line summary."""
        s = self.summary()
        xmin, xmax, ymin, ymax = s["extent_m"]
        lines = [
            f"map         {s['name'] or '(array)'}",
            f"size        {s['rows']} rows x {s['cols']} cols ({s['rows'] * s['cols']} cells)",
            f"resolution  {s['resolution_m']:g} m/cell",
            f"extent      x {xmin:g} .. {xmax:g} m, y {ymin:g} .. {ymax:g} m",
            f"free        {s['free_cells']} cells, {s['free_area_m2']:.2f} m^2 "
            f"({100 * s['free_fraction']:.1f} %)",
            f"unknown     {s['unknown_cells']} cells ({100 * s['unknown_fraction']:.1f} %)",
            f"components  {s['components']}" + (
                f"; the largest {s['largest_component_cells']} cells, {s['largest_component_area_m2']:.2f} m^2 "
                f"({100 * s['largest_component_cells'] / max(s['free_cells'], 1):.1f} % of the free cells)"
                if s["components"] > 1 else ""),
        ]
        return "\n".join(lines)

    def __repr__(self) -> str:
        h, w = self.shape
        name = f", name={self._name!r}" if self._name else ""
        return (f"GridMap({h}x{w}, resolution={self._resolution:g}, origin={self._origin}, "
                f"free={self.free_count}{name})")

    def __eq__(self, other) -> bool:
        if not isinstance(other, GridMap):
            return NotImplemented
        return (self._resolution == other._resolution and self._origin == other._origin
                and np.array_equal(self._free, other._free))

    __hash__ = None

    def __reduce__(self):
        # Pickling (multiprocessing, Dask) rebuilds through the validating constructor.
        return (_rebuild, (np.asarray(self._free), self._resolution, self._origin,
                           None if self._unknown is None else np.asarray(self._unknown), self._name))


def _rebuild(free, resolution, origin, unknown, name):
    return GridMap(free, resolution, origin, unknown=unknown, name=name)


__all__ = ["GridMap", "check_cell_limit", "check_resolution", "check_extent", "check_frame"]
