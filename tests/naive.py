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
