"""What robots say to each other, as bytes: the wire format of the distributed controller.

Every message is a fixed little-endian header (kind, sender, recipient, step) and a payload.
Robots only ever see decoded bytes, in process and across processes alike, so the byte
counts are those of a real link.

POSITION   (x, y) float64: where the sender is at the start of ``step``.
CELL       (x, y), the cell's mass and cell count, and the cell itself as a region.
HANDOVER   the mass and count of R_ij = (sender's previous cell) ∩ (recipient's cell),
           and in the sensed mode the density values the sender knows there.
RELAY      positions the sender heard and forwards: per robot its id, the step the
           position was true at, (x, y) and the radio hops it has taken (25 bytes).
PROPOSAL   objective="detection": (x, y), the gain of the sender's proposed move and
           its length (see gridcov.detection).
STAGE      from the operator, not a robot: the team's next stage begins (1: the ascent).

A region is run-length coded by rows: its bounding box (row, col, rows, cols) and one
(row offset, first column offset, length) triple per run of consecutive cells, 16-bit
when the box allows. A geodesic Voronoi cell is compact, so it has about one run per row:
some 6 bytes per row of the cell, against rows x cols / 8 for a bitmap of its box. It is
exact, which lets a neighbour intersect it with its own previous cell to find R_ij.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np

POSITION, CELL, HANDOVER, RELAY, PROPOSAL, STAGE = 1, 2, 3, 4, 5, 6
KIND_NAMES = {POSITION: "position", CELL: "cell", HANDOVER: "handover", RELAY: "relay", PROPOSAL: "proposal",
              STAGE: "stage"}
BROADCAST = 0xFFFFFFFF

_HEADER = struct.Struct("<BIIi")          # kind, sender, recipient, step
_POINT = struct.Struct("<dd")
_MASS = struct.Struct("<dI")              # mass, cell count
_BOX = struct.Struct("<IIIIBI")           # row, col, rows, cols, 16/32-bit runs, run count
_COUNT = struct.Struct("<I")
_ENTRY = struct.Struct("<IiddB")          # robot, step, x, y, hops
_PROPOSAL = struct.Struct("<dddd")        # x, y, gain, move length
HEADER_BYTES = _HEADER.size


@dataclass(frozen=True)
class Region:
    """A set of map cells: a bool mask over the box whose top-left cell is (row, col)."""

    row: int
    col: int
    mask: np.ndarray

    @property
    def count(self) -> int:
        return int(np.count_nonzero(self.mask))

    def cells(self) -> np.ndarray:
        """(K, 2) map (row, col) of the region's cells, in raster order."""
        return np.argwhere(self.mask) + [self.row, self.col]

    def intersect(self, other: "Region") -> "Region | None":
        """The cells in both regions (trimmed to their box), or None when there are none."""
        r0, c0 = max(self.row, other.row), max(self.col, other.col)
        r1 = min(self.row + self.mask.shape[0], other.row + other.mask.shape[0])
        c1 = min(self.col + self.mask.shape[1], other.col + other.mask.shape[1])
        if r1 <= r0 or c1 <= c0:
            return None
        both = (self.mask[r0 - self.row:r1 - self.row, c0 - self.col:c1 - self.col]
                & other.mask[r0 - other.row:r1 - other.row, c0 - other.col:c1 - other.col])
        return trimmed(both, r0, c0)


def trimmed(mask: np.ndarray, row: int, col: int) -> "Region | None":
    """The region of ``mask`` (placed at (row, col)) cut to its bounding box; None if empty."""
    rows = np.flatnonzero(mask.any(axis=1))
    if len(rows) == 0:
        return None
    cols = np.flatnonzero(mask.any(axis=0))
    return Region(row + int(rows[0]), col + int(cols[0]),
                  np.ascontiguousarray(mask[rows[0]:rows[-1] + 1, cols[0]:cols[-1] + 1]))


@dataclass(frozen=True)
class Message:
    """A decoded message. ``region`` is the cell (CELL) or the known part of R_ij
    (sensed HANDOVER, with ``values`` in its raster order)."""

    kind: int
    sender: int
    recipient: int
    step: int
    position: tuple[float, float] | None = None
    mass: float | None = None
    count: int | None = None
    region: Region | None = None
    values: np.ndarray | None = None
    entries: tuple | None = None      # RELAY: ((robot, step, (x, y), hops), ...)
    gain: float | None = None         # PROPOSAL (``mass`` holds the move's length)
    stage: int | None = None          # STAGE

    @property
    def kind_name(self) -> str:
        return KIND_NAMES[self.kind]


def position_message(sender: int, step: int, xy) -> bytes:
    return _HEADER.pack(POSITION, sender, BROADCAST, step) + _POINT.pack(float(xy[0]), float(xy[1]))


def cell_message(sender: int, step: int, xy, mass: float, count: int, region: Region | None) -> bytes:
    return (_HEADER.pack(CELL, sender, BROADCAST, step) + _POINT.pack(float(xy[0]), float(xy[1]))
            + _MASS.pack(float(mass), int(count)) + _encode_region(region))


def handover_message(sender: int, recipient: int, step: int, mass: float, count: int,
                     region: Region | None = None, values: np.ndarray | None = None) -> bytes:
    out = _HEADER.pack(HANDOVER, sender, recipient, step) + _MASS.pack(float(mass), int(count))
    if region is not None:
        out += _encode_region(region) + np.ascontiguousarray(values, dtype="<f8").tobytes()
    return out


def relay_message(sender: int, step: int, entries) -> bytes:
    """Forwarded positions: ``entries`` are (robot, step it was true at, (x, y), hops)."""
    return (_HEADER.pack(RELAY, sender, BROADCAST, step) + _COUNT.pack(len(entries))
            + b"".join(_ENTRY.pack(int(j), int(s), float(xy[0]), float(xy[1]), min(int(h), 255))
                       for j, s, xy, h in entries))


def proposal_message(sender: int, step: int, xy, gain: float, move: float) -> bytes:
    return _HEADER.pack(PROPOSAL, sender, BROADCAST, step) + _PROPOSAL.pack(float(xy[0]), float(xy[1]),
                                                                             float(gain), float(move))


def stage_message(step: int, stage: int) -> bytes:
    return _HEADER.pack(STAGE, BROADCAST, BROADCAST, step) + bytes([stage])


def decode(payload: bytes) -> Message:
    kind, sender, recipient, step = _HEADER.unpack_from(payload, 0)
    at = _HEADER.size
    if kind == POSITION:
        return Message(kind, sender, recipient, step, position=_POINT.unpack_from(payload, at))
    if kind == CELL:
        xy = _POINT.unpack_from(payload, at)
        mass, count = _MASS.unpack_from(payload, at + _POINT.size)
        region, _ = _decode_region(payload, at + _POINT.size + _MASS.size)
        return Message(kind, sender, recipient, step, position=xy, mass=mass, count=count, region=region)
    if kind == HANDOVER:
        mass, count = _MASS.unpack_from(payload, at)
        at += _MASS.size
        region = values = None
        if at < len(payload):
            region, at = _decode_region(payload, at)
            k = 0 if region is None else region.count
            values = np.frombuffer(payload, dtype="<f8", count=k, offset=at).astype(np.float64)
        return Message(kind, sender, recipient, step, mass=mass, count=count, region=region, values=values)
    if kind == PROPOSAL:
        x, y, gain, move = _PROPOSAL.unpack_from(payload, at)
        return Message(kind, sender, recipient, step, position=(x, y), gain=gain, mass=move)
    if kind == STAGE:
        return Message(kind, sender, recipient, step, stage=payload[at])
    if kind == RELAY:
        (n,) = _COUNT.unpack_from(payload, at)
        at += _COUNT.size
        entries = []
        for _ in range(n):
            j, s, x, y, h = _ENTRY.unpack_from(payload, at)
            entries.append((j, s, (x, y), h))
            at += _ENTRY.size
        return Message(kind, sender, recipient, step, entries=tuple(entries))
    raise ValueError(f"message: unknown kind {kind}")


def _encode_region(region: Region | None) -> bytes:
    if region is None:
        return _BOX.pack(0, 0, 0, 0, 16, 0)
    h, w = region.mask.shape
    padded = np.zeros((h, w + 2), dtype=np.int8)
    padded[:, 1:-1] = region.mask
    step = np.diff(padded, axis=1)
    rows, starts = np.nonzero(step == 1)
    _, ends = np.nonzero(step == -1)
    bits = 16 if max(h, w) < 2 ** 16 else 32
    runs = np.stack([rows, starts, ends - starts], axis=1).astype("<u2" if bits == 16 else "<u4")
    return _BOX.pack(region.row, region.col, h, w, bits, len(runs)) + runs.tobytes()


def _decode_region(payload: bytes, at: int):
    row, col, h, w, bits, n = _BOX.unpack_from(payload, at)
    at += _BOX.size
    if h == 0:
        return None, at
    dtype = "<u2" if bits == 16 else "<u4"
    runs = np.frombuffer(payload, dtype=dtype, count=3 * n, offset=at).reshape(n, 3).astype(np.int64)
    at += 3 * n * (bits // 8)
    mask = np.zeros((h, w), dtype=bool)
    flat = mask.reshape(-1)
    lengths = runs[:, 2]
    first = runs[:, 0] * w + runs[:, 1]
    total = int(lengths.sum())
    index = np.repeat(first - np.concatenate([[0], np.cumsum(lengths)[:-1]]), lengths) + np.arange(total)
    flat[index] = True
    return Region(row, col, mask), at


__all__ = ["POSITION", "CELL", "HANDOVER", "RELAY", "BROADCAST", "HEADER_BYTES", "Message", "Region", "trimmed",
           "PROPOSAL", "STAGE", "position_message", "cell_message", "handover_message", "relay_message",
           "proposal_message", "stage_message", "decode"]
