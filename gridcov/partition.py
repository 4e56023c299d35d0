"""Geodesic Voronoi partitions: which site is nearest to every free cell along free paths.

``geodesic_voronoi(grid, sites)`` grows every site's cell at once, by exact multi-source
Dijkstra on the 8-connected no-corner-cutting grid (``method="dijkstra"``), by fast
marching, whose distances approximate the Euclidean length of the shortest free path
(``method="fmm"``), or exactly that length by the any-angle engine (``"anyangle"``).

Range-limited cells (``radius=r``): V_i ∩ B(p_i, r), the fronts stopped at r; what lies
beyond every radius is unassigned and reported (see :mod:`gridcov.ranges`).

Ties go to the lowest site index. Two sites in one cell: Dijkstra gives it to the lower
index (the other's is empty until it moves); fmm and anyangle, from exact positions, share it.

With ``weights=`` the cells are weighted: power cells (a cell goes to the site
minimising d^2 - w_i) or multiplicative ones (d / w_i); see :mod:`gridcov.weighted`.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from . import anyangle, config, halves, ranges
from ._kernels import common, dijkstra, fmm, fmm_split, keyed, reduce
from ._memory import check_partition_memory
from ._parallel import map_chunks, map_tasks, row_chunks, worker_count
from ._validate import choice, flag, int_choice, radii, readonly
from .choices import DEFAULT_METHOD, METHODS
from .density import as_density
from .errors import InputError, describe
from .grid import GridMap
from .moments import aligned_row_chunks, cell_moments, centroids_from_moments
from .sites import nearest_free_cell, prepare_sites
from .weighted import KINDS, all_equal, check_weights, weighted_cells


@dataclass(frozen=True, eq=False)
class Partition:
    """A geodesic Voronoi partition of a map's free space.

    Attributes
    ----------
    grid : GridMap
    sites : (N, 2) ndarray of float
        Site positions in world metres (after snapping, when asked).
    site_cells : (N, 2) ndarray of int
        The (row, col) cell of each site.
    labels : (H, W) ndarray of int32
        Index of each cell's nearest site; -1 on obstacles and unreachable cells.
    distance : (H, W) ndarray of float64
        Metres to the nearest site along free paths; inf where unreachable.
    method : str
        ``"dijkstra"``, ``"fmm"`` or ``"anyangle"``.
    density : (H, W) ndarray of float64
        The density the masses were taken with (uniform, 1 per m^2, when none was given).
    snapped : (N,) ndarray of bool
        Which sites ``snap=True`` moved to free space.
    weights, kind : (N,) ndarray of float and str, or None
        The weights and kind (``"power"``, ``"multiplicative"``) of weighted cells; None
        for plain cells, and for equal weights (whose cells are the plain ones).
    radius : (N,) ndarray of float or None
        Each site's cell radius in metres (range-limited cells), None for no limit.

    Derived on first use: ``area``, ``mass``, ``centroids``, ``neighbors``, ``cost``,
    ``unreachable_cells``, ``unreachable_fraction``, ``unreachable_components``,
    ``empty_sites``, and for range-limited cells ``uncovered_cells``, ``uncovered_area``,
    ``uncovered_mass``. ``plot()`` draws it (a matplotlib figure), and a notebook shows it.

    The flat view, for kernels and for code that runs them on windows of the map:
    ``flat_labels``, ``flat_distance`` and ``flat_first_waypoint`` are the same arrays
    padded with one ring of obstacle cells and raveled, cell (r, c) at flat index
    ``(r + 1) * padded_width + c + 1`` (see :mod:`gridcov._kernels.common`);
    ``moments`` are the per-site sums behind ``area``, ``mass``, ``centroids`` and
    ``cost``. Build a partition from flat arrays with :meth:`from_flat`.
    """

    grid: GridMap
    sites: np.ndarray
    site_cells: np.ndarray
    method: str
    density: np.ndarray
    snapped: np.ndarray
    _labels_flat: np.ndarray = field(repr=False)
    _dist_flat: np.ndarray = field(repr=False)
    _first_waypoint: np.ndarray | None = field(default=None, repr=False)
    pivots: object | None = field(default=None, repr=False)   # "anyangle": TautPaths (weighted: SitePaths)
    weights: np.ndarray | None = None
    kind: str | None = None
    radius: np.ndarray | None = None

    @property
    def labels(self) -> np.ndarray:
        return common.crop(self._labels_flat, self.grid.shape)

    @property
    def distance(self) -> np.ndarray:
        return common.crop(self._dist_flat, self.grid.shape)

    @property
    def n_sites(self) -> int:
        return len(self.sites)

    @classmethod
    def from_flat(cls, grid: GridMap, sites, site_cells, method: str, density, snapped, labels, distance,
                  first_waypoint=None, pivots=None, *, weights=None, kind=None, radius=None,
                  moments=None) -> "Partition":
        """A partition from flat padded arrays (see the class docstring), as the engines
        and the incremental update make them; the arrays are taken as they are.
        ``moments``: the (sums, boxes) of :attr:`moments_and_boxes`, when the caller has
        them already (the incremental update keeps them up to date)."""
        part = cls(grid=grid, sites=sites, site_cells=site_cells, method=method, density=density, snapped=snapped,
                   _labels_flat=labels, _dist_flat=distance, _first_waypoint=first_waypoint, pivots=pivots,
                   weights=weights, kind=kind, radius=radius)
        if moments is not None:
            object.__setattr__(part, "_moments", (readonly(moments[0]), readonly(moments[1])))
        return part

    @property
    def flat_labels(self) -> np.ndarray:
        """((H + 2) * (W + 2),) int32: ``labels`` padded with -1 and raveled."""
        return self._labels_flat

    @property
    def flat_distance(self) -> np.ndarray:
        """((H + 2) * (W + 2),) float64: ``distance`` padded with inf and raveled."""
        return self._dist_flat

    @property
    def flat_first_waypoint(self) -> np.ndarray | None:
        """(2, (H + 2) * (W + 2)) float64 grid coordinates (row, col) of each cell's first
        waypoint after its site (``first_waypoints=True``), else None."""
        return self._first_waypoint

    @property
    def padded_width(self) -> int:
        """W + 2: the row length of the flat arrays."""
        return self.grid.shape[1] + 2

    @property
    def moments(self) -> np.ndarray:
        """(N, gridcov._kernels.reduce.N_MOMENTS) per-site sums over each cell, before the
        cell area: cell count, density mass, its row and column moments and the sum of
        phi d^2 (columns ``reduce.COUNT``, ``MASS``, ``MASS_ROW``, ``MASS_COL``,
        ``MASS_D2``), each summed in the fixed chunk order of :func:`cell_moments`."""
        return self._moments[0]

    @property
    def moments_and_boxes(self) -> tuple[np.ndarray, np.ndarray]:
        """(``moments``, boxes): the boxes as :func:`cell_moments` gives them (min row,
        max row, min col, max col; max, -1, max, -1 for an empty cell)."""
        return self._moments

    @functools.cached_property
    def _moments(self):
        sums, bbox = cell_moments(self._labels_flat, self._dist_flat, self.density, self.n_sites)
        return readonly(sums), readonly(bbox)

    @functools.cached_property
    def area(self) -> np.ndarray:
        """(N,) m^2 of each site's cell."""
        return readonly(self._moments[0][:, reduce.COUNT] * self.grid.cell_area)

    @functools.cached_property
    def mass(self) -> np.ndarray:
        """(N,) integral of the density over each site's cell."""
        return readonly(self._moments[0][:, reduce.MASS] * self.grid.cell_area)

    @functools.cached_property
    def cell_cost(self) -> np.ndarray:
        """(N,) locational cost of each cell: integral of d^2 phi over it (m^2 x mass)."""
        return readonly(self._moments[0][:, reduce.MASS_D2] * self.grid.cell_area)

    @functools.cached_property
    def cost(self) -> float:
        """The locational cost H = sum_i integral over V_i of d(q, p_i)^2 phi(q) dq; for
        range-limited cells H_r: over V_i ∩ B(p_i, r), plus r^2 (the largest r) times the
        uncovered mass (Cortés, Martínez and Bullo 2005)."""
        if self.radius is None:
            return float(self.cell_cost.sum())
        return float(self.cell_cost.sum() + float(self.radius.max()) ** 2 * self.uncovered_mass)

    @functools.cached_property
    def _uncovered(self) -> tuple[int, float]:
        return (0, 0.0) if self.radius is None else ranges.uncovered(self.grid, self.site_cells, self.labels,
                                                                    self.density)

    @property
    def uncovered_cells(self) -> int:
        """Reachable free cells beyond every site's radius (0 without one)."""
        return self._uncovered[0]

    @property
    def uncovered_area(self) -> float:
        """m^2 of the reachable free space beyond every site's radius."""
        return self._uncovered[0] * self.grid.cell_area

    @property
    def uncovered_mass(self) -> float:
        """Integral of the density over the reachable free space beyond every radius."""
        return self._uncovered[1] * self.grid.cell_area

    @functools.cached_property
    def bounding_boxes(self) -> np.ndarray:
        """(N, 4) int: min row, max row, min col, max col of each cell (-1 rows if empty)."""
        bbox = self._moments[1].copy()
        if min(bbox[:, 1].tolist(), default=0) < 0:     # an empty cell (a list: no cold ufunc each step)
            bbox[bbox[:, 1] < 0] = -1
        return readonly(bbox)

    @functools.cached_property
    def centroids(self) -> np.ndarray:
        """(N, 2) density-weighted mass centroids in world metres; NaN for massless cells.

        A centroid of a non-convex cell can lie on an obstacle or in another cell; the
        coverage controller projects it (see ``gridcov.coverage``)."""
        return readonly(centroids_from_moments(self.grid, self._moments[0]))

    @functools.cached_property
    def neighbors(self) -> np.ndarray:
        """(M, 2) int array of site pairs (i < j) whose cells share a cell edge, sorted."""
        h, w = self.grid.shape
        n = self.n_sites

        def chunk(start, stop):
            codes = np.empty(2 * (stop - start) * w, dtype=np.int64)
            count = reduce.boundary_pairs(self._labels_flat, w + 2, h, w, start, stop, n, codes)
            return codes[:count]

        codes = np.unique(np.concatenate(map_chunks(chunk, row_chunks(h), h * w)))
        return readonly(np.stack([codes // n, codes % n], axis=1).astype(np.int64).reshape(-1, 2))

    @functools.cached_property
    def unreachable_cells(self) -> int:
        """Free cells that no site can reach (their component holds no site)."""
        return int(self.grid.free_count - self._moments[0][:, reduce.COUNT].sum() - self.uncovered_cells)

    @property
    def unreachable_fraction(self) -> float:
        """Fraction of the free cells that no site can reach."""
        return self.unreachable_cells / self.grid.free_count if self.grid.free_count else 0.0

    @functools.cached_property
    def unreachable_components(self) -> int:
        """Free components that hold no site."""
        comp, count = self.grid.components()
        held = np.unique(comp[self.site_cells[:, 0], self.site_cells[:, 1]])
        return int(count - len(held))

    @functools.cached_property
    def empty_sites(self) -> np.ndarray:
        """Indices of sites whose cell is empty (another site shares their grid cell)."""
        return readonly(np.flatnonzero(self._moments[0][:, reduce.COUNT] == 0))

    def __repr__(self) -> str:
        limited = "" if self.radius is None else \
            f", radius {ranges.words(self.radius)} m, uncovered {self.uncovered_area:.3g} m^2"
        return (f"Partition({self.n_sites} sites, method={self.method!r}, map {self.grid.shape[0]}x"
                f"{self.grid.shape[1]}, unreachable {100 * self.unreachable_fraction:.1f} %{limited})")

    def plot(self, **kwargs):
        """A matplotlib figure of the partition: cells, sites, centroids, a legend (keywords
        as :func:`gridcov.render.partition_figure`)."""
        from .render import partition_figure

        return partition_figure(self, **kwargs)

    def _repr_png_(self) -> bytes:
        """What a notebook shows: :meth:`plot` as PNG."""
        from .render import partition_png

        return partition_png(self)


def geodesic_voronoi(grid: GridMap, sites, *, method: str = DEFAULT_METHOD, density=None,
                     snap: bool = False, order: int = 2, first_waypoints: bool = False,
                     weights=None, kind: str = "power", radius=None) -> Partition:
    """The geodesic Voronoi partition of ``grid``'s free space by ``sites``.

    Parameters
    ----------
    grid : GridMap
    sites : (N, 2) array_like
        Site (robot) positions in world metres.
    method : {"dijkstra", "fmm", "anyangle"}
        ``"dijkstra"``: exact shortest paths on the 8-connected grid without corner
        cutting (edges 1 and sqrt(2) cells). ``"fmm"``: fast marching, an approximation
        of the Euclidean length of the shortest free path, each site seeded with exact
        distances within ``config.FMM_SEED_RADIUS`` cells. ``"anyangle"``: that length
        exactly, from each site to each cell's centre (see :mod:`gridcov.anyangle`); the
        default (``gridcov.choices.DEFAULT_METHOD``).
    density : array_like or callable, optional
        Information density for the masses (uniform, 1 per m^2, by default).
    snap : bool
        Move sites outside the map or on obstacles to the nearest free cell (with a
        warning) instead of raising :class:`SiteError`.
    order : {1, 2}
        Fast marching order (``method="fmm"`` only).
    first_waypoints : bool
        Also find, for each cell, the first point after the site on its shortest path
        (the cell itself where the site sees it, else a cell or with "anyangle" a corner past
        which it turns): the direction to it is the path's first step (the geodesic law's).
    weights, kind : (N,) array_like, {"power", "multiplicative"}
        Weighted cells: a cell goes to the site minimising d^2 - w_i (power, w in m^2)
        or d / w_i (multiplicative, w > 0), ties to the lowest index; ``distance`` is to
        the owner. Equal weights give the plain partition bit for bit; on fast
        marching and "anyangle" each site runs alone. See
        :mod:`gridcov.weighted` for the method and its cost.
    radius : float or (N,) array_like, optional
        Range-limited cells: the part of each site's cell within this many metres of it
        (one radius, or one per site; the fronts stop at the largest, and with radii that
        differ a cell beyond its own site's radius is cut off); cells beyond every radius
        are unassigned. None or inf: no limit (the plain partition, bit for bit). Weighted
        cells are cut at the radius afterwards (exact: ``distance`` is to the owner).

    Returns
    -------
    Partition
    """
    if not isinstance(grid, GridMap):
        raise InputError(f"grid: expected a GridMap, got {describe(grid)}")
    method = choice(method, "method", METHODS)
    order = int_choice(order, "order", (1, 2))
    snap, first_waypoints = flag(snap, "snap"), flag(first_waypoints, "first_waypoints")
    kind = choice(kind, "kind", KINDS)
    check_partition_memory(grid, method, density, first_waypoints, snap, weighted=weights is not None,
                           n_sites=0 if weights is None else len(np.atleast_2d(np.asarray(sites, dtype=object))))
    phi = as_density(grid, density)
    pts, cells, snapped = prepare_sites(grid, sites, snap=snap, on_edges=method == "anyangle")
    w = None if weights is None else check_weights(weights, len(pts), kind)
    if w is not None and all_equal(w):
        w = None    # the plain argmin, decided by the plain engine: bit for bit
    site_radius = radii(radius, "radius", len(pts))
    if w is not None:
        (labels, dist, waypoints), pivots = weighted_cells(
            grid, pts, cells, w, kind, method, first_waypoints, dijkstra_state,
            lambda points: _lone_field(grid, points, method, order, first_waypoints))
        if site_radius is not None:         # V_i^w ∩ B(p_i, r_i): distance is to the owner
            ranges.clip(labels, dist, site_radius)
    elif method == "anyangle":                # with the pivots that give the exact paths
        labels, dist, waypoints, pivots = anyangle.run(grid, pts, first_waypoints)
        if site_radius is not None:
            ranges.clip(labels, dist, site_radius)
    elif method == "dijkstra":
        (labels, dist, waypoints), pivots = _run_dijkstra(grid, pts, cells, first_waypoints, site_radius), None
    else:
        (labels, dist, waypoints), pivots = _run_fmm(grid, pts, order, first_waypoints, site_radius), None
    return Partition.from_flat(grid, readonly(pts), readonly(cells), method, phi, readonly(snapped), readonly(labels),
                               readonly(dist), None if waypoints is None else readonly(waypoints), pivots,
                               weights=None if w is None else readonly(w), kind=None if w is None else kind,
                               radius=None if site_radius is None else readonly(site_radius))


def _lone_field(grid: GridMap, points: np.ndarray, method: str, order: int, want_waypoints: bool):
    """One site's flat (labels, distances, waypoints or None, taut paths or None) by fast
    marching or the any-angle engine, for weighted cells (gridcov.weighted)."""
    if method == "anyangle":
        return anyangle.run(grid, points, want_waypoints)
    return _run_fmm(grid, points, order, want_waypoints) + (None,)


def _run_dijkstra(grid: GridMap, pts: np.ndarray, cells: np.ndarray, want_waypoints: bool,
                  site_radius: np.ndarray | None = None):
    shift = dijkstra.fixed_point_shift(grid.free_count)
    cut = ranges.dijkstra_cutoff(site_radius, grid.resolution, shift)
    keys = None if want_waypoints else halves.fresh_keys(grid, cells, shift, cut)
    if keys is not None:    # labels and metres from the keys in one pass
        dist, bits = keys
        labels, waypoints = np.empty(len(dist), dtype=np.int32), None
        to_metres = functools.partial(keyed.keys_to_metres, dist, labels, bits, grid.resolution, shift)
    else:                   # waypoints, or distances beyond the keys
        labels, dist, waypoints = grow_cells(grid.free, cells, grid.world_to_grid(pts), shift, want_waypoints,
                                             limit=cut)
        to_metres = functools.partial(dijkstra.finalize_distance, dist, labels, grid.resolution, shift)
    if grid.free_count >= config.SPLIT_MIN_CELLS and worker_count() >= 2:
        half = len(dist) // 2
        map_tasks(lambda span: to_metres(*span), [(0, half), (half, len(dist))])
    else:
        to_metres(0, len(dist))
    if site_radius is not None and site_radius.min() < site_radius.max():
        ranges.clip(labels, dist.view(np.float64), site_radius)
    return labels, dist.view(np.float64), waypoints


def _run_fmm(grid: GridMap, pts: np.ndarray, order: int, want_waypoints: bool,
             site_radius: np.ndarray | None = None):
    """Fast marching from sites at world points ``pts``: flat padded labels (int32),
    travel times (float64 metres) and first waypoints or None (see
    gridcov._kernels.fmm); with ``site_radius``, cells limited as gridcov.ranges says."""
    h, w = grid.shape
    pw = w + 2
    n = (h + 2) * pw
    state = np.empty(n, dtype=np.uint8)
    T = np.empty(n)
    labels = np.empty(n, dtype=np.int32)
    half = (h + 2) // 2
    map_tasks(lambda rows: fmm.init_rows(grid.free, state, T, labels, *rows), [(0, half), (half, h + 2)], n)
    first = np.zeros((2, n)) if want_waypoints else np.zeros((2, 1))
    site_rc = grid.world_to_grid(pts)
    seeded = fmm.seed_sites(state, T, labels, first, pw, site_rc, float(config.FMM_SEED_RADIUS), grid.resolution,
                            want_waypoints)
    above = grid.memo("free_cells_above", lambda: np.cumsum(np.count_nonzero(grid.free, axis=1)))
    fmm_split.march_seeded(grid.free, state, T, labels, first, grid.resolution, order, seeded, site_rc,
                           want_waypoints, ranges.fmm_cutoff(site_radius, grid.resolution), above)
    if site_radius is not None:
        ranges.clip(labels, T, site_radius)
    return labels, T, (first if want_waypoints else None)


def dijkstra_state(grid: GridMap, pts: np.ndarray, cells: np.ndarray, want_waypoints: bool = False, *,
                   limit=dijkstra.UNREACHED):
    """The fixed-point state of a fresh Dijkstra partition: (dist, labels, waypoints or
    None, shift), flat and padded (see gridcov._kernels.dijkstra); ``limit``: the
    queue's cutoff (fixed point).

    On a map with at least ``config.SPLIT_MIN_CELLS`` free cells and two cores free the
    work is split in two halves run at once and joined exactly (see gridcov.halves);
    the result does not depend on it."""
    shift = dijkstra.fixed_point_shift(grid.free_count)
    if not want_waypoints:
        dist, labels = halves.fresh_state(grid, cells, shift, limit)
        return dist, labels, None, shift
    labels, dist, waypoints = grow_cells(grid.free, cells, grid.world_to_grid(pts), shift, want_waypoints,
                                         limit=limit)
    return dist, labels, waypoints, shift


def grow_cells(free: np.ndarray, cells: np.ndarray, site_rc: np.ndarray, shift: int, want_waypoints: bool,
               row0: int = 0, col0: int = 0, *, limit=dijkstra.UNREACHED):
    """Multi-source Dijkstra on a free mask: the whole map's, or a window whose cell
    (0, 0) is the map's (row0, col0). ``cells`` are the sites' (row, col) in the mask,
    in the order that breaks ties; ``site_rc`` their continuous cell coordinates in the
    map (for the waypoints); ``shift`` the map's fixed-point shift (fixed_point_shift
    of the whole map's free cells, so that windows and map agree to the bit).

    Returns flat padded (labels, fixed-point int64 distances, waypoints or None); turn
    the distances into metres with dijkstra.finalize_distance. ``limit``: the queue's
    cutoff (fixed point; see dijkstra.cutoff)."""
    h, w = free.shape
    pw = w + 2
    n_padded = (h + 2) * pw
    dist = np.empty(n_padded, dtype=np.int64)
    labels = np.empty(n_padded, dtype=np.int32)
    # memory-bound passes: a second thread does not pay (measured), so these run serially
    dijkstra.init_padded(free, dist, labels, 0, h + 2)
    sites = dijkstra.place_sites(dist, labels, common.padded_index(cells[:, 0], cells[:, 1], w),
                                 np.arange(len(cells), dtype=np.int32))
    first = np.zeros((2, n_padded)) if want_waypoints else np.zeros((2, 1))
    # a bucket holds the cells of one cell-wide band of every front; doubled when full
    dijkstra.run_queue(dist, labels, pw, shift, sites, np.zeros(len(sites), dtype=np.int64), False,
                       first, site_rc, want_waypoints, capacity=max(4096, 16 * (h + w)), row0=row0, col0=col0,
                       limit=limit)
    return labels, dist, (first if want_waypoints else None)


__all__ = ["Partition", "geodesic_voronoi", "prepare_sites", "nearest_free_cell", "grow_cells", "cell_moments",
           "centroids_from_moments", "aligned_row_chunks", "METHODS"]
