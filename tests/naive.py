"""Slow, obviously correct versions of what gridcov computes fast: the test oracles.

Nothing here imports gridcov's kernels.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np


def read_pgm(path) -> np.ndarray:
    """Parse a binary (P5) or ASCII (P2) PGM by hand; values scaled to 0..255 as floats."""
    data = Path(path).read_bytes()
    tokens = []
    pos = 0
    while len(tokens) < 4:
        while data[pos:pos + 1].isspace():
            pos += 1
        if data[pos:pos + 1] == b"#":
            while data[pos:pos + 1] not in (b"\n", b""):
                pos += 1
            continue
        start = pos
        while not data[pos:pos + 1].isspace():
            pos += 1
        tokens.append(data[start:pos].decode())
    magic, width, height, maxval = tokens[0], int(tokens[1]), int(tokens[2]), int(tokens[3])
    pos += 1  # exactly one whitespace byte after maxval
    if magic == "P5":
        dtype = np.uint8 if maxval < 256 else np.dtype(">u2")
        values = np.frombuffer(data, dtype=dtype, count=width * height, offset=pos)
    elif magic == "P2":
        values = np.array(data[pos:].split(), dtype=np.int64)[: width * height]
    else:
        raise ValueError(magic)
    return values.reshape(height, width).astype(np.float64) * (255.0 / maxval)


def ros_trinary(values: np.ndarray, free_thresh=0.196, occupied_thresh=0.65, negate=False):
    """ROS map_server's trinary rule cell by cell: returns (free, unknown) masks."""
    h, w = values.shape
    free = np.zeros((h, w), bool)
    unknown = np.zeros((h, w), bool)
    for r in range(h):
        for c in range(w):
            v = values[r, c]
            if negate:
                v = 255.0 - v
            occ = (255.0 - v) / 255.0
            if occ > occupied_thresh:
                continue
            if occ < free_thresh:
                free[r, c] = True
            else:
                unknown[r, c] = True
    return free, unknown


def read_movingai(path) -> np.ndarray:
    """Passable mask of a MovingAI map read line by line."""
    lines = Path(path).read_text().splitlines()
    i = 0
    if lines[0].startswith("type"):
        i = 1
    height = int(lines[i].split()[1])
    width = int(lines[i + 1].split()[1])
    assert lines[i + 2].strip() == "map"
    rows = lines[i + 3:i + 3 + height]
    return np.array([[ch in ".GS" for ch in row[:width]] for row in rows])


def motion_graph(free: np.ndarray, resolution: float = 1.0):
    """The 8-connected, no-corner-cutting motion graph as a scipy CSR matrix.

    Vectorised over the eight offsets, so that it also serves on the real maps.
    """
    from scipy.sparse import csr_matrix

    h, w = free.shape
    padded = np.pad(free, 1, constant_values=False)
    index = np.arange(h * w).reshape(h, w)

    def shifted(dr, dc):
        return padded[1 + dr:1 + dr + h, 1 + dc:1 + dc + w]

    rows, cols, weights = [], [], []
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            if dr == 0 and dc == 0:
                continue
            ok = free & shifted(dr, dc)
            if dr and dc:
                ok &= shifted(dr, 0) & shifted(0, dc)
            src = index[ok]
            rows.append(src)
            cols.append(src + dr * w + dc)
            weights.append(np.full(src.size, resolution * (math.sqrt(2.0) if dr and dc else 1.0)))
    return csr_matrix((np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(h * w, h * w))


def segment_crosses_box(p, q, box, eps=1e-12):
    """Does the segment p-q pass through the open interior of box (x0, x1, y0, y1)?
    Liang-Barsky clipping against the box shrunk by eps."""
    x0, x1, y0, y1 = box[0] + eps, box[1] - eps, box[2] + eps, box[3] - eps
    dx, dy = q[0] - p[0], q[1] - p[1]
    t0, t1 = 0.0, 1.0
    for pk, qk in ((-dx, p[0] - x0), (dx, x1 - p[0]), (-dy, p[1] - y0), (dy, y1 - p[1])):
        if pk == 0:
            if qk < 0:
                return False
            continue
        t = qk / pk
        if pk < 0:
            t0 = max(t0, t)
        else:
            t1 = min(t1, t)
        if t0 > t1:
            return False
    return t0 < t1


def geodesic_around_boxes(p, targets, boxes):
    """Exact shortest-path lengths in the plane from p to each target, around
    axis-aligned box obstacles: Dijkstra on the visibility graph of the box corners."""
    corners = [np.array(c, float) for (x0, x1, y0, y1) in boxes
               for c in ((x0, y0), (x0, y1), (x1, y0), (x1, y1))]
    p = np.asarray(p, float)

    def visible(a, b):
        return not any(segment_crosses_box(a, b, box) for box in boxes)

    nodes = [p] + corners
    n = len(nodes)
    dist = np.full(n, np.inf)
    dist[0] = 0.0
    done = np.zeros(n, bool)
    for _ in range(n):
        i = int(np.argmin(np.where(done, np.inf, dist)))
        done[i] = True
        for j in range(n):
            if not done[j] and visible(nodes[i], nodes[j]):
                dist[j] = min(dist[j], dist[i] + float(np.hypot(*(nodes[i] - nodes[j]))))
    out = []
    for q in np.asarray(targets, float):
        out.append(min(dist[i] + float(np.hypot(*(nodes[i] - q))) for i in range(n) if visible(nodes[i], q)))
    return np.array(out)


def clip_polygon(poly, a, b):
    """Sutherland-Hodgman: keep the part of polygon ``poly`` where a . x <= b."""
    out = []
    n = len(poly)
    for k in range(n):
        p, q = poly[k], poly[(k + 1) % n]
        fp, fq = a @ p - b, a @ q - b
        if fp <= 0:
            out.append(p)
        if fp * fq < 0:
            out.append(p + (q - p) * (fp / (fp - fq)))
    return np.array(out) if out else np.zeros((0, 2))


def voronoi_cells_in_box(sites, box):
    """Exact Euclidean Voronoi cells of ``sites`` clipped to box (x0, x1, y0, y1), as
    polygons: each cell is the box cut by the bisector half-planes of every other site."""
    x0, x1, y0, y1 = box
    square = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], float)
    cells = []
    for i, p in enumerate(sites):
        poly = square
        for j, q in enumerate(sites):
            if i != j and len(poly):
                # |x - p|^2 <= |x - q|^2  <=>  2 (q - p) . x <= |q|^2 - |p|^2
                poly = clip_polygon(poly, 2 * (q - p), q @ q - p @ p)
        cells.append(poly)
    return cells


def polygon_area_centroid(poly):
    x, y = poly[:, 0], poly[:, 1]
    xs, ys = np.roll(x, -1), np.roll(y, -1)
    cross = x * ys - xs * y
    area = cross.sum() / 2
    return area, np.array([((x + xs) * cross).sum(), ((y + ys) * cross).sum()]) / (6 * area)


def polygon_second_moment(poly, p):
    """Integral over the polygon of |q - p|^2 dq (uniform density), exactly: a fan of
    triangles from p, each A/6 (|b|^2 + |c|^2 + b.c) with b, c relative to p."""
    total = 0.0
    for k in range(len(poly)):
        b, c = poly[k] - p, poly[(k + 1) % len(poly)] - p
        area = (b[0] * c[1] - b[1] * c[0]) / 2
        total += area / 6 * (b @ b + c @ c + b @ c)
    return total


def polyline_is_free(grid, path):
    """Independent check with exact geometry: no segment enters the open square of an
    obstacle cell, none passes through a grid corner between two diagonal obstacles,
    and none leaves the map. (A point on a free cell's edge is in that free cell.)"""
    xmin, xmax, ymin, ymax = grid.extent
    if not ((path[:, 0] >= xmin) & (path[:, 0] < xmax) & (path[:, 1] >= ymin) & (path[:, 1] < ymax)).all():
        return False
    res = grid.resolution
    h, w = grid.shape

    def blocked(r, c):
        return not (0 <= r < h and 0 <= c < w and grid.free[r, c])

    for a, b in zip(path[:-1], path[1:]):
        lo = grid.world_to_cell([np.minimum(a, b)])[0]
        hi = grid.world_to_cell([np.maximum(a, b)])[0]
        for r in range(max(0, hi[0] - 1), min(h, lo[0] + 2)):
            for c in range(max(0, lo[1] - 1), min(w, hi[1] + 2)):
                (x, y), = grid.cell_to_world([[r, c]])
                box = (x - res / 2, x + res / 2, y - res / 2, y + res / 2)
                if not grid.free[r, c] and segment_crosses_box(a, b, box):
                    return False
                # the corner at this cell's lower-left: does the segment pass through it?
                corner = np.array([box[0], box[2]])
                t = np.clip(np.dot(corner - a, b - a) / max(np.dot(b - a, b - a), 1e-300), 0, 1)
                if 0 < t < 1 and np.hypot(*(a + t * (b - a) - corner)) < 1e-9 * res:
                    # cells around the corner: (r, c-1) (r, c) above; (r+1, c-1) (r+1, c) below
                    if (blocked(r, c - 1) and blocked(r + 1, c)) or (blocked(r, c) and blocked(r + 1, c - 1)):
                        return False
    return True
