"""The colours of partition pictures: the map's shades, the cell palette, and the graph
colouring that gives touching cells different colours, stable from frame to frame."""

from __future__ import annotations

import colorsys

import numpy as np

OBSTACLE_RGB = (40, 40, 40)
UNREACHABLE_RGB = (150, 150, 150)
DROPPED_RGB = (92, 104, 138)          # free space cut off by --largest-component
TRAIL_DARK = (22, 22, 22)
TRAIL_LIGHT = (250, 250, 250)
FRAME_RGB = (70, 70, 70)
#: Light cell colours, pairwise at least 16.9 apart in CIEDE2000, chosen by farthest-point
#: sampling of sRGB colours with lightness 70..92 and chroma 24..48 (dark marks show on all).
CELL_PALETTE = np.array([
    (0x6e, 0xb6, 0xc7), (0xfe, 0x88, 0x92), (0xfd, 0xe8, 0x8b), (0xdb, 0xd1, 0xfe),
    (0x62, 0xbe, 0x7e), (0xe2, 0x9c, 0x5c), (0x67, 0xff, 0xef), (0x89, 0xaa, 0xf9),
    (0xe1, 0x90, 0xd7), (0xd1, 0xf1, 0xc9), (0xb2, 0xac, 0x80), (0xfd, 0xc5, 0xb4)], np.uint8)
DENSITY_CMAP = "YlOrRd"
#: Robot markers, one per kind of robot in a team (matplotlib's codes, drawn alike by OpenCV).
ROBOT_MARKERS = ("o", "s", "^", "D", "v", "p")
DISTINCT = 25.0                       # CIEDE2000 difference beyond which two cell colours count as unlike
GOLDEN = 0.6180339887498949
_SHADES = ((0.42, 0.97), (0.62, 0.86), (0.30, 0.90), (0.55, 0.76))   # (saturation, value)


def cell_colors(n: int) -> np.ndarray:
    """(n, 3) uint8 colours, one per robot: hues a golden-ratio turn apart (so robots with
    near indices differ most), light enough for dark dots and lines to show on them."""
    out = np.empty((n, 3), dtype=np.uint8)
    for i in range(n):
        s, v = _SHADES[(i // 7) % len(_SHADES)]
        out[i] = np.round(np.array(colorsys.hsv_to_rgb((i * GOLDEN) % 1.0, s, v)) * 255)
    return out


# -- cell colours ------------------------------------------------------------------------------
def _lab(rgb: np.ndarray) -> np.ndarray:
    from skimage.color import rgb2lab

    return rgb2lab(np.asarray(rgb, np.float64)[None] / 255.0)[0]


def _delta_e(lab_a: np.ndarray, lab_b: np.ndarray) -> np.ndarray:
    from skimage.color import deltaE_ciede2000

    a, b = np.broadcast_arrays(lab_a[:, None, :], lab_b[None, :, :])
    return deltaE_ciede2000(a.reshape(-1, 3), b.reshape(-1, 3)).reshape(a.shape[:2])


class CellColouring:
    """Colours for the robots' cells such that cells sharing an edge differ, stable in time.

    :meth:`update` takes the adjacency of one partition (``Partition.neighbors``) and goes
    through the robots in index order: a robot keeps its previous colour unless a
    neighbour with a lower index already holds it this frame; a robot that must choose
    takes, among the colours none of its neighbours holds, the one farthest (CIEDE2000)
    from all of theirs (any beyond :data:`DISTINCT` counting alike), then the least used,
    then the lowest index. The palette grows
    (colours of :func:`cell_colors`) only when a robot has more neighbours
    than it has colours.
    """

    def __init__(self, palette=CELL_PALETTE):
        self.palette = np.array(palette, np.uint8)
        self._distance = _delta_e(_lab(self.palette), _lab(self.palette))
        self.colours = np.empty(0, np.int64)      # palette index per robot
        self.changes = 0                           # robots whose colour changed, over all updates

    def _grow(self) -> None:
        extra = cell_colors(len(self.palette) + 1)[-1:]
        self.palette = np.vstack([self.palette, extra])
        self._distance = _delta_e(_lab(self.palette), _lab(self.palette))

    def update(self, n: int, neighbors) -> np.ndarray:
        """Colour ``n`` robots' cells given the (M, 2) pairs of neighbouring cells; returns
        (n,) palette indices."""
        pairs = np.asarray(neighbors, np.int64).reshape(-1, 2)
        adjacent = [[] for _ in range(n)]
        for i, j in pairs.tolist():
            if i != j and 0 <= i < n and 0 <= j < n:
                adjacent[i].append(j)
                adjacent[j].append(i)
        previous = np.full(n, -1, np.int64)
        keep = min(n, len(self.colours))
        previous[:keep] = self.colours[:keep]
        new = np.full(n, -1, np.int64)
        used = np.zeros(len(self.palette), np.int64)
        for i in range(n):
            taken = {int(new[j]) for j in adjacent[i] if j < i}
            if previous[i] >= 0 and previous[i] not in taken:
                new[i] = previous[i]
            else:
                ahead = {int(previous[j]) for j in adjacent[i] if j > i and previous[j] >= 0}
                free = [c for c in range(len(self.palette)) if c not in taken and c not in ahead]
                if not free:
                    free = [c for c in range(len(self.palette)) if c not in taken]
                if not free:
                    self._grow()
                    used = np.append(used, 0)
                    free = [len(self.palette) - 1]
                around = sorted(taken | ahead)
                if around:
                    far = self._distance[np.ix_(free, around)].min(axis=1)
                else:
                    far = np.zeros(len(free))
                # clearly distinct from every neighbour is enough; then the least used colour
                best = min(range(len(free)), key=lambda k: (-min(round(float(far[k]), 6), DISTINCT),
                                                            used[free[k]], free[k]))
                new[i] = free[best]
                if previous[i] >= 0:
                    self.changes += 1
            used[new[i]] += 1
        self.colours = new
        return new

    def rgb(self) -> np.ndarray:
        """(n, 3) uint8: each robot's cell colour."""
        return self.palette[self.colours]


def neighbors_of(labels: np.ndarray, n: int) -> np.ndarray:
    """(M, 2) sorted pairs i < j of labels that touch along a row or a column of ``labels``
    (the adjacency a picture shows, when no partition's own is at hand)."""
    labels = np.asarray(labels)
    pairs = []
    for a, b in ((labels[:, :-1], labels[:, 1:]), (labels[:-1, :], labels[1:, :])):
        edge = (a != b) & (a >= 0) & (b >= 0)
        lo, hi = np.minimum(a[edge], b[edge]), np.maximum(a[edge], b[edge])
        pairs.append(lo.astype(np.int64) * n + hi)
    codes = np.unique(np.concatenate(pairs)) if pairs else np.empty(0, np.int64)
    return np.stack([codes // n, codes % n], axis=1).reshape(-1, 2)


__all__ = ["CellColouring", "neighbors_of", "cell_colors", "CELL_PALETTE", "OBSTACLE_RGB", "UNREACHABLE_RGB",
           "DROPPED_RGB", "TRAIL_DARK", "TRAIL_LIGHT", "FRAME_RGB", "DENSITY_CMAP", "DISTINCT", "ROBOT_MARKERS"]
