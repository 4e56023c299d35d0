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
import warnings

import numpy as np

from ._kernels import search
from ._validate import as_points, choice, positive_int, renamed_arguments, seed_rng
from .choices import SEEDING_MODES, START_MODES
from .density import as_density
from .errors import GridcovWarning, InputError, describe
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
    :func:`start_positions` does. Robots that share a cell are spread to distinct free
    cells, with a warning (see :func:`spread_shared_cells`).
    """
    robots = None if robots is None else positive_int(robots, "robots")
    if isinstance(start, str):
        if robots is None:
            raise InputError(f"robots: a start mode ({start!r}) needs the number of robots")
        start = start_positions(grid, robots, start, seed=seed, density=density)
    elif robots is not None and len(as_points(start, name)) != robots:
        raise InputError(f"robots: expected {robots} {name} positions, got {len(as_points(start, name))}")
    positions, cells, _ = prepare_sites(grid, start, snap=snap, name=name)
    return spread_shared_cells(grid, positions, cells, name=name)


def spread_shared_cells(grid: GridMap, positions: np.ndarray, cells: np.ndarray, *, name: str = "start"):
    """Positions where no two robots share a cell: the first robot (lowest index) of a
    cell keeps its position, each other one moves to the centre of the nearest free cell
    no robot holds (breadth first over free 4-neighbours, in index order), with a
    :class:`GridcovWarning`. Robots in one cell would stay there for good: a cell's
    tie goes to the lowest index, and the others get no cell to move toward."""
    h, w = grid.shape
    keys = cells[:, 0] * w + cells[:, 1]
    _, first = np.unique(keys, return_index=True)
    if len(first) == len(keys):
        return positions
    if len(keys) > grid.free_count:
        raise InputError(f"{name}: {len(keys)} robots do not fit in {grid.free_count} free cells")
    taken = set(keys[first].tolist())
    moved = []
    out = positions.copy()
    keepers = set(first.tolist())
    free = grid.free
    for k in range(len(keys)):
        if k in keepers:
            continue
        seen, queue, head, found = {int(keys[k])}, [int(keys[k])], 0, None
        while head < len(queue):
            key = queue[head]
            head += 1
            if key not in taken:
                found = key
                break
            r, c = divmod(key, w)
            for rr, cc in ((r - 1, c), (r, c - 1), (r, c + 1), (r + 1, c)):
                nk = rr * w + cc
                if 0 <= rr < h and 0 <= cc < w and free[rr, cc] and nk not in seen:
                    seen.add(nk)
                    queue.append(nk)
        if found is None:
            raise InputError(f"{name}[{k}]: its free component has no cell left for it (it shares cell "
                             f"{tuple(cells[k].tolist())} with another robot)")
        taken.add(found)
        out[k] = grid.cell_to_world([divmod(found, w)])[0]
        moved.append(k)
    listed = ", ".join(f"{k} -> ({out[k, 0]:g}, {out[k, 1]:g})" for k in moved[:5])
    more = "" if len(moved) <= 5 else f" and {len(moved) - 5} more"
    warnings.warn(f"{name}: {len(moved)} robot(s) shared a cell with another (they would stay stacked); moved "
                  f"them to the nearest free cells: {listed}{more}", GridcovWarning, stacklevel=3)
    return out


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
    anchor_part = geodesic_voronoi(GridMap(component, res, grid.origin), grid.cell_to_world([anchor]),
                                   method="dijkstra")     # start positions do not follow the default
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
    score, cdf = np.empty(len(cells)), np.empty(len(cells))
    for _ in range(1, n):
        nearest.add(chosen[-1])
        nearest.scores(flat, weights, score)      # phi d^2, as weights * d * d
        if mode == "kmeans++":
            total = score.sum()
            if total <= 0:  # every cell holds a site already
                raise InputError(f"robots: {n} robots do not fit on the {len(cells)} cells with mass")
            # rng.choice(len(cells), p=score / total) in one pass: the same uniform draw
            # and the same cumulative sums, without the probability arrays
            chosen.append(cells[search.draw_index(score, total, rng.random(), cdf)])
        else:
            chosen.append(cells[int(np.argmax(score))])
    return grid.cell_to_world(np.array(chosen))


__all__ = ["start_positions", "resolve_start", "spread_shared_cells", "seeded_start", "START_MODES", "SEEDING_MODES"]
