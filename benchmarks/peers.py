"""What a user would use instead of gridcov, written the way they would write it.

* scipy: ``scipy.sparse.csgraph.dijkstra(min_only=True)`` on the 8-connected,
  no-corner-cutting graph (built once per map, timed apart); labels are the sources.
* scikit-image: ``skimage.graph.MCP_Geometric`` with cost 1 on free cells (inf on
  obstacles, 8-connected; it cuts corners, so its distances can be slightly shorter);
  labels are not returned: each cell's start is found by following the traceback
  offsets, resolved for all cells at once by pointer jumping.
* scikit-fmm: ``skfmm.distance`` on a masked level set whose zero contour is a small
  circle around each site; labels from ``skfmm.extension_velocities`` extending the
  site index from the seeds, rounded.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
# the 8-connected, no-corner-cutting CSR graph a scipy user builds is the tests' oracle graph
from naive import motion_graph as scipy_graph  # noqa: E402,F401


def scipy_partition(graph, shape, cells):
    """(labels, distance) from one multi-source scipy Dijkstra."""
    from scipy.sparse.csgraph import dijkstra

    h, w = shape
    flat = cells[:, 0] * w + cells[:, 1]
    dist, _, sources = dijkstra(graph, indices=flat, min_only=True, return_predecessors=True)
    index_of = np.full(h * w, -1, dtype=np.int64)
    index_of[flat[::-1]] = np.arange(len(flat))[::-1]   # a shared cell goes to the lowest index
    labels = np.where(sources >= 0, index_of[np.maximum(sources, 0)], -1)
    return labels.reshape(shape), dist.reshape(shape)


def skimage_partition(free, cells, resolution):
    """(labels, distance) from MCP_Geometric, labels by pointer jumping on the traceback."""
    from skimage.graph import MCP_Geometric

    costs = np.where(free, 1.0, np.inf)
    mcp = MCP_Geometric(costs, fully_connected=True)
    cumulative, traceback = mcp.find_costs([tuple(c) for c in cells])
    h, w = free.shape
    offsets = np.asarray(mcp.offsets)
    flat = np.arange(h * w)
    tb = traceback.ravel()
    valid = tb >= 0
    pred = flat.copy()
    r, c = np.divmod(flat[valid], w)
    pred[valid] = (r - offsets[tb[valid], 0]) * w + (c - offsets[tb[valid], 1])
    while True:                       # pointer jumping: O(log path length) passes
        nxt = pred[pred]
        if np.array_equal(nxt, pred):
            break
        pred = nxt
    index_of = np.full(h * w, -1, dtype=np.int64)
    fl = cells[:, 0] * w + cells[:, 1]
    index_of[fl[::-1]] = np.arange(len(fl))[::-1]
    labels = np.where(np.isfinite(cumulative.ravel()), index_of[pred], -1)
    return labels.reshape(free.shape), cumulative * resolution


def skfmm_level_set(free, sites_rc, radius_cells=2.0):
    """Masked level set: distance to the nearest site minus a small seed radius (cells)."""
    h, w = free.shape
    rr, cc = np.mgrid[0:h, 0:w]
    d = np.full(free.shape, np.inf)
    nearest = np.zeros(free.shape, dtype=np.int64)
    for k, (r, c) in enumerate(sites_rc):
        dk = np.hypot(rr - r, cc - c)
        closer = dk < d
        d[closer] = dk[closer]
        nearest[closer] = k
    return np.ma.MaskedArray(d - radius_cells, ~free), nearest


def skfmm_distance(phi, resolution):
    import skfmm

    return skfmm.distance(phi, dx=resolution, order=2)


def skfmm_labels(phi, nearest, resolution):
    """Labels by extending the nearest site's index from the seed circles."""
    import skfmm

    speed = np.ma.MaskedArray(nearest.astype(np.float64), np.ma.getmaskarray(phi))
    _, ext = skfmm.extension_velocities(phi, speed, dx=resolution, order=2)
    return np.rint(np.ma.getdata(ext)).astype(np.int64)


def scipy_lloyd_step(graph, grid, positions):
    """One projected-centroid Lloyd step written with scipy and numpy: partition,
    centroids, cost, projection into the own cell, jump to the goal."""
    cells = grid.world_to_cell(positions)
    labels, dist = scipy_partition(graph, grid.shape, cells)
    n = len(positions)
    ok = labels >= 0
    lab = labels[ok]
    xx, yy = np.meshgrid(*grid.cell_centres())
    mass = np.bincount(lab, minlength=n).astype(float)
    cx = np.bincount(lab, weights=xx[ok], minlength=n) / np.maximum(mass, 1)
    cy = np.bincount(lab, weights=yy[ok], minlength=n) / np.maximum(mass, 1)
    cost = float((dist[ok] ** 2).sum() * grid.cell_area)
    goals = np.column_stack([cx, cy])
    gc = grid.world_to_cell(goals)
    for i in range(n):
        if mass[i] == 0:
            goals[i] = positions[i]
            continue
        r, c = gc[i]
        if not (0 <= r < grid.shape[0] and 0 <= c < grid.shape[1] and labels[r, c] == i):
            mine = np.argwhere(labels == i)
            k = np.argmin(((grid.cell_to_world(mine) - goals[i]) ** 2).sum(axis=1))
            goals[i] = grid.cell_to_world(mine[[k]])[0]
    return goals, cost


# -- drawing: the way a matplotlib user draws an animation frame ------------------------------
class MatplotlibFrame:
    """One partition frame as gridcov drew it before its fast renderer, and as a matplotlib
    user would: one figure whose artists (the label image, trails, goals, robots, title)
    are updated for every frame and rendered by Agg."""

    def __init__(self, grid, n_robots: int, *, long_side_in: float = 6.0, dpi: int = 100):
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.collections import LineCollection
        from matplotlib.figure import Figure

        from gridcov.render import free_view

        self.grid = grid
        xmin, xmax, ymin, ymax = free_view(grid)
        w, h = xmax - xmin, ymax - ymin
        pw, ph = (long_side_in, long_side_in * h / w) if w >= h else (long_side_in * w / h, long_side_in)
        self.fig = Figure(figsize=(pw + 0.8, ph + 0.9), dpi=dpi)
        FigureCanvasAgg(self.fig)
        ax = self.fig.add_axes((0.62 / (pw + 0.8), 0.48 / (ph + 0.9), pw / (pw + 0.8), ph / (ph + 0.9)))
        self.ax = ax
        self.image = ax.imshow(np.zeros((*grid.shape, 3), np.uint8), extent=grid.extent, interpolation="nearest")
        self.trails = LineCollection([], colors="black", linewidths=1.0)
        ax.add_collection(self.trails)
        (self.goals,) = ax.plot([], [], "k+", markersize=7)
        (self.robots,) = ax.plot([], [], "o", markerfacecolor="black", markeredgecolor="white", markersize=5)
        ax.set_xlim(xmin, xmax)
        ax.set_ylim(ymin, ymax)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")

    def draw(self, labels, positions, goals, trails, title: str) -> np.ndarray:
        from gridcov.render import label_image

        self.image.set_data(label_image(self.grid.free, labels))
        self.trails.set_segments(trails)
        self.goals.set_data(goals[:, 0], goals[:, 1])
        self.robots.set_data(positions[:, 0], positions[:, 1])
        self.ax.set_title(title, fontsize=9)
        self.fig.canvas.draw()
        return np.asarray(self.fig.canvas.buffer_rgba())[:, :, :3].copy()
