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


# -- path lengths ----------------------------------------------------------------------------
# What a robot's path must measure, independently of gridcov: the shortest 8-connected
# grid path (scipy) and the exact shortest path in the plane (the taut string). Both scale
# with the resolution exactly, so on one free mask they give the same answer in cells at
# every resolution.

def grid_distance_field(free: np.ndarray, resolution: float, cell) -> np.ndarray:
    """(H, W) metres of the shortest 8-connected no-corner-cutting path from ``cell``
    (scipy's Dijkstra); inf where unreachable."""
    from scipy.sparse.csgraph import dijkstra

    h, w = free.shape
    return dijkstra(motion_graph(free, resolution), indices=int(cell[0]) * w + int(cell[1])).reshape(h, w)


def grid_path_length(cells, resolution: float) -> float:
    """Metres of a grid path given as its (row, col) cells in order, each step checked
    to be one of the eight moves."""
    cells = np.asarray(cells, dtype=np.int64)
    steps = np.abs(np.diff(cells, axis=0))
    assert (steps.max(axis=1, initial=1) == 1).all(), "not a grid path: a step longer than one cell"
    diagonal = (steps == 1).all(axis=1)
    return float(resolution * (np.count_nonzero(~diagonal) + math.sqrt(2.0) * np.count_nonzero(diagonal)))


def _blocked(free: np.ndarray, r: int, c: int) -> bool:
    h, w = free.shape
    return not (0 <= r < h and 0 <= c < w and free[r, c])


def segment_is_free(free: np.ndarray, resolution: float, origin, a, b) -> bool:
    """Exact geometry: the segment a-b (world metres) stays in the closed free squares
    and passes through no grid corner between two diagonal occupied cells (the only way
    between them). Out of the map is occupied.

    The segment is cut where it crosses grid lines; each piece lies inside one cell (free
    if that cell is) or along a cell edge (free if a cell on either side is)."""
    h, w = free.shape
    ox, oy = origin
    eps = 1e-9
    # corner coordinates: x = column boundary index, y = row boundary index (down)
    ax, ay = (a[0] - ox) / resolution, h - (a[1] - oy) / resolution
    bx, by = (b[0] - ox) / resolution, h - (b[1] - oy) / resolution
    dx, dy = bx - ax, by - ay
    cuts = [0.0, 1.0]
    for p0, d in ((ax, dx), (ay, dy)):
        if abs(d) > eps:
            lo, hi = sorted((p0, p0 + d))
            cuts += [(k - p0) / d for k in range(math.ceil(lo - eps), math.floor(hi + eps) + 1)]
    cuts = sorted(t for t in set(cuts) if 0.0 <= t <= 1.0)

    def near_int(v):
        return abs(v - round(v)) < eps

    length = math.hypot(dx, dy)
    for t0, t1 in zip(cuts[:-1], cuts[1:]):
        if (t1 - t0) * length < 1e-7:   # where an x cut and a y cut meet at a corner
            continue
        mx, my = ax + 0.5 * (t0 + t1) * dx, ay + 0.5 * (t0 + t1) * dy
        on_x, on_y = near_int(mx), near_int(my)
        if on_x and on_y:
            return False       # a piece of non-zero length cannot lie on a corner
        if on_x:               # along a vertical edge: the cells left and right of it
            c, r = int(round(mx)), int(math.floor(my))
            if _blocked(free, r, c - 1) and _blocked(free, r, c):
                return False
        elif on_y:             # along a horizontal edge: the cells above and below
            r, c = int(round(my)), int(math.floor(mx))
            if _blocked(free, r - 1, c) and _blocked(free, r, c):
                return False
        elif _blocked(free, int(math.floor(my)), int(math.floor(mx))):
            return False
    for t in cuts:
        px, py = ax + t * dx, ay + t * dy
        if 0.0 < t < 1.0 and near_int(px) and near_int(py):
            i, j = int(round(py)), int(round(px))
            nw, ne, sw, se = (_blocked(free, i - 1, j - 1), _blocked(free, i - 1, j), _blocked(free, i, j - 1),
                              _blocked(free, i, j))
            if (nw and se and not ne and not sw) or (ne and sw and not nw and not se):
                return False
    return True


def taut_string_length(free: np.ndarray, resolution: float, origin, start, goal) -> float:
    """Exact length of the shortest path from ``start`` to ``goal`` (world metres) that
    stays in free space (closed free squares, never squeezing between two diagonal
    obstacles): Dijkstra on the visibility graph of the obstacle corners it can bend at
    (grid corners with exactly one occupied cell among the four around them)."""
    h, w = free.shape
    ox, oy = origin
    pivots = []
    for i in range(1, h):
        for j in range(1, w):
            around = (_blocked(free, i - 1, j - 1), _blocked(free, i - 1, j), _blocked(free, i, j - 1),
                      _blocked(free, i, j))
            if sum(around) == 1:
                pivots.append((ox + j * resolution, oy + (h - i) * resolution))
    nodes = [np.asarray(start, float)] + [np.array(p) for p in pivots] + [np.asarray(goal, float)]
    n = len(nodes)
    dist = np.full(n, np.inf)
    dist[0] = 0.0
    done = np.zeros(n, dtype=bool)
    while True:
        i = int(np.argmin(np.where(done, np.inf, dist)))
        if done[i] or not np.isfinite(dist[i]):
            return math.inf
        if i == n - 1:
            return float(dist[i])
        done[i] = True
        for j in range(n):
            if done[j]:
                continue
            d = dist[i] + float(np.hypot(*(nodes[i] - nodes[j])))
            if d < dist[j] and segment_is_free(free, resolution, origin, nodes[i], nodes[j]):
                dist[j] = d


def polyline_length(path) -> float:
    path = np.asarray(path, dtype=np.float64)
    return float(np.hypot(*np.diff(path, axis=0).T).sum())


# -- the exact any-angle model --------------------------------------------------------------
# Occupied cells are closed unit squares, the outside of the map is occupied, and a path may
# touch an obstacle's boundary but may not pass through a point where two occupied cells meet
# only at a corner. Points are in vertex coordinates: cell (r, c) is [r, r + 1] x [c, c + 1]
# (y down the rows, x along the columns). Written from the definition, cell by cell, with no
# shared code with gridcov's engine; numba only makes it fast enough for the bundled maps.

import numba as _nb  # noqa: E402


@_nb.njit(cache=True)
def _occ(occ, r, c):
    """Occupied, with the outside of the map occupied (``occ`` carries a ring)."""
    if r < -1 or c < -1 or r > occ.shape[0] - 2 or c > occ.shape[1] - 2:
        return True
    return occ[r + 1, c + 1]


@_nb.njit(cache=True)
def _orient(ay, ax, by, bx, py, px):
    return (bx - ax) * (py - ay) - (by - ay) * (px - ax)


@_nb.njit(cache=True)
def _meets_open_square(ay, ax, by, bx, r, c):
    """Does the closed segment a-b meet the open square (r, r + 1) x (c, c + 1)? The
    separating-axis test for a segment and a box: the two axes and the segment's normal."""
    if max(ay, by) <= r or min(ay, by) >= r + 1 or max(ax, bx) <= c or min(ax, bx) >= c + 1:
        return False
    s1 = _orient(ay, ax, by, bx, r, c)
    s2 = _orient(ay, ax, by, bx, r, c + 1)
    s3 = _orient(ay, ax, by, bx, r + 1, c)
    s4 = _orient(ay, ax, by, bx, r + 1, c + 1)
    if s1 >= 0 and s2 >= 0 and s3 >= 0 and s4 >= 0:
        return False
    if s1 <= 0 and s2 <= 0 and s3 <= 0 and s4 <= 0:
        return False
    return True


@_nb.njit(cache=True)
def _strictly_inside(ay, ax, by, bx, py, px):
    """Point p on the open segment a-b."""
    if _orient(ay, ax, by, bx, py, px) != 0.0:
        return False
    return (py - ay) * (by - ay) + (px - ax) * (bx - ax) > 0 and (py - by) * (ay - by) + (px - bx) * (ax - bx) > 0


@_nb.njit(cache=True)
def segment_free(occ, ay, ax, by, bx):
    """The model's visibility: the segment a-b meets no open occupied square, no open
    edge between two occupied cells and no pinch (a vertex whose two occupied cells are
    diagonal) except at its ends. ``occ`` is the occupancy padded with one occupied ring."""
    xlo = min(ax, bx)
    xhi = max(ax, bx)
    for c in range(int(np.floor(xlo)) - 1, int(np.floor(xhi)) + 2):
        # the part of the segment over columns [c, c + 1], widened by a cell for round-off
        x0 = max(float(c), xlo)
        x1 = min(float(c + 1), xhi)
        if x0 > x1:
            x0 = x1 = min(max(float(c), xlo), xhi)
        if bx != ax:
            y0 = ay + (by - ay) * (x0 - ax) / (bx - ax)
            y1 = ay + (by - ay) * (x1 - ax) / (bx - ax)
        else:
            y0 = ay
            y1 = by
        for r in range(int(np.floor(min(y0, y1))) - 1, int(np.floor(max(y0, y1))) + 2):
            if _occ(occ, r, c) and _meets_open_square(ay, ax, by, bx, r, c):
                return False
            # the vertex at this cell's top-left: a pinch on the open segment blocks
            a = _occ(occ, r - 1, c - 1)
            b = _occ(occ, r - 1, c)
            d = _occ(occ, r, c - 1)
            e = _occ(occ, r, c)
            if ((a and e and not b and not d) or (b and d and not a and not e)) and \
                    _strictly_inside(ay, ax, by, bx, float(r), float(c)):
                return False
            # an open edge between two occupied cells, run along by the segment
            if ay == by and ay == r and _occ(occ, r - 1, c) and e:      # edge y = r, x in (c, c+1)
                if min(ax, bx) < c + 1 and max(ax, bx) > c:
                    return False
            if ax == bx and ax == c and d and e:                          # edge x = c, y in (r, r+1)
                if min(ay, by) < r + 1 and max(ay, by) > r:
                    return False
    return True


@_nb.njit(cache=True)
def _convex_corners(occ):
    h = occ.shape[0] - 2
    w = occ.shape[1] - 2
    n = 0
    for i in range(h + 1):
        for j in range(w + 1):
            k = int(_occ(occ, i - 1, j - 1)) + int(_occ(occ, i - 1, j)) + int(_occ(occ, i, j - 1)) + int(_occ(occ, i, j))
            if k == 1:
                n += 1
    out = np.empty((n, 2))
    n = 0
    for i in range(h + 1):
        for j in range(w + 1):
            k = int(_occ(occ, i - 1, j - 1)) + int(_occ(occ, i - 1, j)) + int(_occ(occ, i, j - 1)) + int(_occ(occ, i, j))
            if k == 1:
                out[n, 0] = i
                out[n, 1] = j
                n += 1
    return out


def convex_corners(free) -> np.ndarray:
    """(n, 2) vertex coordinates (row, col) of the convex corners in raster order: grid
    vertices with exactly one occupied cell among the four around them."""
    return _convex_corners(np.pad(~np.asarray(free, bool), 1, constant_values=True))


@_nb.njit(cache=True)
def _corner_dijkstra(occ, sites, corners, upper):
    """Exact distances and nearest-site labels of the corners: Dijkstra over the
    visibility graph of sites and corners. ``upper``: a known upper bound per corner
    (skips visibility tests that could not improve; inf to test everything)."""
    n = corners.shape[0]
    D = np.full(n, np.inf)
    lab = np.full(n, -1, dtype=np.int64)
    for k in range(n):
        for s in range(sites.shape[0]):
            d = np.hypot(corners[k, 0] - sites[s, 0], corners[k, 1] - sites[s, 1])
            if d < D[k] and d <= upper[k] and segment_free(occ, sites[s, 0], sites[s, 1], corners[k, 0], corners[k, 1]):
                D[k] = d
                lab[k] = s
    done = np.zeros(n, dtype=np.bool_)
    for _ in range(n):
        a = -1
        best = np.inf
        for k in range(n):
            if not done[k] and D[k] < best:
                best = D[k]
                a = k
        if a < 0:
            break
        done[a] = True
        for b in range(n):
            if done[b]:
                continue
            d = D[a] + np.hypot(corners[a, 0] - corners[b, 0], corners[a, 1] - corners[b, 1])
            if (d < D[b] or (d == D[b] and lab[a] < lab[b])) and d <= upper[b] and \
                    segment_free(occ, corners[a, 0], corners[a, 1], corners[b, 0], corners[b, 1]):
                D[b] = d
                lab[b] = lab[a]
    return D, lab


@_nb.njit(cache=True)
def _cell_values(occ, sites, corners, D, lab, targets, upper):
    """Per target point: the smallest D(v) + |q - v| over the sites and corners v that see
    it, and that pivot's label. Candidates are tried in increasing value; the first one
    visible is the answer."""
    nt = targets.shape[0]
    out = np.full(nt, np.inf)
    out_lab = np.full(nt, -1, dtype=np.int64)
    ns = sites.shape[0]
    nc = corners.shape[0]
    vals = np.empty(ns + nc)
    labs = np.empty(ns + nc, dtype=np.int64)
    py = np.empty(ns + nc)
    px = np.empty(ns + nc)
    for t in range(nt):
        qy = targets[t, 0]
        qx = targets[t, 1]
        m = 0
        for s in range(ns):
            d = np.hypot(qy - sites[s, 0], qx - sites[s, 1])
            if d <= upper[t]:
                vals[m] = d
                labs[m] = s
                py[m] = sites[s, 0]
                px[m] = sites[s, 1]
                m += 1
        for k in range(nc):
            if D[k] < np.inf:
                d = D[k] + np.hypot(qy - corners[k, 0], qx - corners[k, 1])
                if d <= upper[t]:
                    vals[m] = d
                    labs[m] = lab[k]
                    py[m] = corners[k, 0]
                    px[m] = corners[k, 1]
                    m += 1
        # lowest label among equal values: sort by (value, label)
        order = np.argsort(vals[:m] + 0.0, kind="mergesort")
        best = np.inf
        for idx in order:
            if vals[idx] > best:
                break
            if segment_free(occ, py[idx], px[idx], qy, qx):
                if vals[idx] < best or labs[idx] < out_lab[t]:
                    best = vals[idx]
                    out[t] = best
                    out_lab[t] = labs[idx]
    return out, out_lab


def anyangle_oracle(free, sites_rc, targets=None, upper=None):
    """Exact shortest-path lengths in the any-angle model, in cells, from the nearest of
    the sites (continuous (row, col), cell centres at integers) to each free cell's centre
    (or to ``targets``, (M, 2) integer cells), with the nearest site's index (ties to
    the lowest). ``upper``: optional upper bounds per target cell (H, W) in cells (any
    path length, e.g. the 8-connected grid distance + 1.5): only prunes candidates.
    Returns (distance, labels) shaped like ``free`` (or like ``targets``)."""
    free = np.asarray(free, bool)
    occ = np.pad(~free, 1, constant_values=True)
    sites = np.asarray(sites_rc, float).reshape(-1, 2) + 0.5      # vertex coordinates
    corners = _convex_corners(occ)
    if targets is None:
        cells = np.argwhere(free)
    else:
        cells = np.asarray(targets, int).reshape(-1, 2)
    if upper is None:
        corner_upper = np.full(len(corners), np.inf)
        target_upper = np.full(len(cells), np.inf)
    else:
        up = np.pad(np.asarray(upper, float), 1, constant_values=np.inf)
        i, j = corners[:, 0].astype(int), corners[:, 1].astype(int)
        # a corner is within 0.7072 of each of its free cells' centres, in a straight line
        around = np.minimum(np.minimum(up[i, j], up[i, j + 1]), np.minimum(up[i + 1, j], up[i + 1, j + 1]))
        corner_upper = around + 0.7072
        target_upper = up[cells[:, 0] + 1, cells[:, 1] + 1] * (1 + 1e-12) + 1e-9
    D, lab = _corner_dijkstra(occ, sites, corners, corner_upper)
    values, labels = _cell_values(occ, sites, corners, D, lab, cells + 0.5, target_upper)
    if targets is not None:
        return values, labels
    dist = np.full(free.shape, np.inf)
    labs = np.full(free.shape, -1, dtype=np.int64)
    dist[cells[:, 0], cells[:, 1]] = values
    labs[cells[:, 0], cells[:, 1]] = labels
    return dist, labs
