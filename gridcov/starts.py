"""Where a team starts: start modes, geodesic seeding, and the one helper that turns a
``start`` argument into positions.

A ``start`` is either listed positions ((N, 2) world metres) or a start mode
(:data:`gridcov.choices.START_MODES`) with a team size ``robots`` and a ``seed``.
:func:`resolve_start` is what :func:`gridcov.lloyd`, :func:`gridcov.distributed.run`,
:func:`gridcov.deploy` and the runner call, so the same arguments give the same start
everywhere (the density included: seeding weighs by it).
"""

from __future__ import annotations

import math

import numpy as np

from ._validate import as_points, choice, positive_int, renamed_arguments, seed_rng
from .choices import SEEDING_MODES, START_MODES
from .density import as_density
from .errors import InputError, describe
from .grid import GridMap
from .incremental import SiteDistances
from .partition import geodesic_voronoi
from .sites import nearest_free_cell, prepare_sites


@renamed_arguments(n="robots", mode="start")
def start_positions(grid: GridMap, robots: int, start: str = "random", *, seed=0, density=None) -> np.ndarray:
    """(robots, 2) world positions to start a team from, on the largest free component.

    ``"random"``: distinct free cells of the largest free component, drawn with
    ``seed``, at their centres. ``"corner"``: the paper's start, a small grid packed in
    the lower-left corner. On the paper's maps its formula is used as is: robot i
    (1..n) at ``(0.01 * (i mod ceil(sqrt n)) * width, 0.01 * floor(i / sqrt n) * height)``
    from the origin, shifted half a cell inside. Where those points are not all free and
    in distinct cells (real maps), robots take the lattice points of the same spacing
    (1 % of the larger side, at least one cell) nearest, along free paths, to the free
    cell closest to the map's lower-left corner. ``"farthest"`` and ``"kmeans++"``: see
    :func:`seeded_start` (weighted by ``density``).

    (``n`` and ``mode``, the old names of ``robots`` and ``start``, still work with a
    DeprecationWarning.)
    """
    if not isinstance(grid, GridMap):
        raise InputError(f"grid: expected a GridMap, got {describe(grid)}")
    n = positive_int(robots, "robots")
    mode = choice(start, "start", START_MODES)
    labels, count = grid.components()
    if count == 0:
        raise InputError("grid: the map has no free cell to start robots in")
    sizes = np.bincount(labels[labels >= 0], minlength=count)
    main = int(np.argmax(sizes))
    if n > sizes[main]:
        raise InputError(f"robots: expected at most {int(sizes[main])} (the free cells of the largest "
                         f"component), got {n}")
    rng = seed_rng(seed)
    if mode == "random":
        cells = np.argwhere(labels == main)
        pick = np.sort(rng.choice(len(cells), n, replace=False))
        return grid.cell_to_world(cells[pick])
    if mode == "corner":
        return _corner_start(grid, n, labels == main)
    return seeded_start(grid, n, mode, rng=rng, component=labels == main, density=density)


def resolve_start(grid: GridMap, start, robots=None, *, seed=0, density=None, snap: bool = False,
                  name: str = "start") -> np.ndarray:
    """(N, 2) validated world positions from a ``start`` argument.

    ``start`` is listed positions (then ``robots``, when given, must be their number;
    ``snap`` moves positions off obstacles as :func:`gridcov.geodesic_voronoi` does) or
    a start mode, which needs ``robots`` and uses ``seed`` and ``density`` as
    :func:`start_positions` does.
    """
    robots = None if robots is None else positive_int(robots, "robots")
    if isinstance(start, str):
        if robots is None:
            raise InputError(f"robots: a start mode ({start!r}) needs the number of robots")
        start = start_positions(grid, robots, start, seed=seed, density=density)
    elif robots is not None and len(as_points(start, name)) != robots:
        raise InputError(f"robots: expected {robots} {name} positions, got {len(as_points(start, name))}")
    positions, _, _ = prepare_sites(grid, start, snap=snap, name=name)
    return positions


def _corner_start(grid: GridMap, n: int, component: np.ndarray) -> np.ndarray:
    h, w = grid.shape
    res = grid.resolution
    width, height = w * res, h * res
    i = np.arange(1, n + 1)
    ox, oy = grid.origin
    paper = np.column_stack([ox + 0.01 * np.mod(i, math.ceil(math.sqrt(n))) * width + res / 2,
                             oy + 0.01 * np.floor(i / math.sqrt(n)) * height + res / 2])
    cells = grid.world_to_cell(paper)
    inside = grid.contains(cells)
    if inside.all() and component[cells[:, 0], cells[:, 1]].all() and \
            len(np.unique(cells, axis=0)) == n:
        return paper
    # a lattice of the same spacing, grown along free paths from the free cell nearest
    # the lower-left corner
    corner = np.array([ox, oy])
    anchor = nearest_free_cell(GridMap(component, res, grid.origin), corner)
    spacing = max(1, int(round(0.01 * max(width, height) / res)))
    anchor_part = geodesic_voronoi(GridMap(component, res, grid.origin), grid.cell_to_world([anchor]))
    rows, cols = np.nonzero(component)
    on_lattice = ((rows - anchor[0]) % spacing == 0) & ((cols - anchor[1]) % spacing == 0)
    rows, cols = rows[on_lattice], cols[on_lattice]
    if len(rows) < n:
        rows, cols = np.nonzero(component)
    d = anchor_part.distance[rows, cols]
    order = np.lexsort((cols, rows, d))[:n]
    return grid.cell_to_world(np.column_stack([rows[order], cols[order]]))


def seeded_start(grid: GridMap, n: int, mode: str, *, rng, component: np.ndarray,
                 density=None) -> np.ndarray:
    """Geodesic farthest-point or k-means++ seeding on one free component.

    ``"kmeans++"``: the first site is drawn with probability proportional to phi, each
    next one proportional to phi(q) d(q)^2 (``rng``). ``"farthest"``: the first site is the
    cell nearest the density's centroid, each next one the cell maximising
    phi(q) d(q)^2 (ties to the first in raster order); ``rng`` is not used.
    """
    mode = choice(mode, "start", SEEDING_MODES)
    sub = GridMap(component, grid.resolution, grid.origin)
    phi = np.where(component, as_density(grid, density), 0.0)
    if not phi.any():
        phi = component.astype(np.float64)
    cells = np.argwhere(component)
    weights = phi[cells[:, 0], cells[:, 1]]
    if mode == "kmeans++":
        first = cells[rng.choice(len(cells), p=weights / weights.sum())]
    else:
        xx, yy = np.meshgrid(*grid.cell_centres())
        centre = np.array([(phi * xx).sum(), (phi * yy).sum()]) / phi.sum()
        first = nearest_free_cell(sub, centre)
    chosen = [first]
    nearest = SiteDistances(sub)   # each new site lowers the distances from its own cell only
    flat = nearest.flat(cells)
    for _ in range(1, n):
        nearest.add(chosen[-1])
        d = nearest.metres(flat)
        score = weights * d * d
        if mode == "kmeans++":
            total = score.sum()
            if total <= 0:  # every cell holds a site already
                raise InputError(f"robots: {n} robots do not fit on the {len(cells)} cells with mass")
            chosen.append(cells[rng.choice(len(cells), p=score / total)])
        else:
            chosen.append(cells[int(np.argmax(score))])
    return grid.cell_to_world(np.array(chosen))


__all__ = ["start_positions", "resolve_start", "seeded_start", "START_MODES", "SEEDING_MODES"]
