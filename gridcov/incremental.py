"""Partitions updated from the previous one as robots move, equal to a fresh computation.

Between steps robots move a little and most cells keep their owner. Recomputing from
scratch costs a full Dijkstra; here only what can change is redone:

1. Robots whose cell (the grid cell they stand in) did not change keep their distance
   fields exactly: nothing of theirs is touched.
2. Each other robot's old cell gets, cell by cell, the exact distance to the robot's new
   cell wherever a free path of octile length joins the two (found by one sweep over the
   cell's box; nothing is shorter than octile); elsewhere it is emptied.
3. From the frontier (cells next to a cell of another robot or an emptied one, listed
   while refilling) and the robots' new cells, the Dijkstra queue lowers what can be
   lowered, relabelling ties toward the lowest index as it goes.

Every stored value is then the length of a real path to some robot, and no edge can
lower its neighbour any more: the distances are the shortest ones and the labels those
of the lowest-index nearest robot, bit for bit what ``geodesic_voronoi`` returns (tested
on many random runs). Only the Dijkstra engine updates this way; fast marching values
depend on the marching order and are always recomputed.

When the moved robots' cells and the expected holes make up most of the map, a fresh
partition is faster and is computed instead (``config.INCREMENTAL_MAX_WORK``): the keys
of geodesic_voronoi's queue, split into the state in the pass that publishes them.

What the new partition carries is also redone where something changed only, so that a
step on a converging tail costs what changed, not the map. The queue records which
labels it took cells from or gave cells to, and the box of the cells each gained. The
moments (area, mass, centroids, cost, boxes) of those labels and of the moved robots are
summed again over their boxes alone, chunk by chunk in the order a fresh computation
uses, so they are its bits; the other labels keep theirs. The published arrays (labels,
metres) come from a buffer no partition or view holds any more, brought up to date on
the boxes changed since it was written; a new buffer only when every one is held. When
those boxes cost more than the map (most robots moved), and after a fresh partition, one
pass over the map on both cores writes the buffer and sums every label's moments at
once; cells outside each row's span of free cells never change and are never visited.
"""

from __future__ import annotations

import sys

import numpy as np

from . import config, halves
from ._kernels import common, dijkstra, incremental, publish, reduce, search
from ._parallel import map_tasks, worker_count
from .moments import aligned_row_chunks, chunk_sums, combined
from ._validate import readonly
from .density import as_density
from .grid import GridMap
from .partition import Partition
from .sites import prepare_sites


#: Holes per cell of a moved robot's old cell assumed before an update measured them.
HOLES_PER_CELL_GUESS = 0.25


class IncrementalPartition:
    """Dijkstra partitions of one map for a sequence of site positions.

    >>> import gridcov
    >>> grid = gridcov.synthetic.office()
    >>> parts = IncrementalPartition(grid)
    >>> first = parts.update(gridcov.start_positions(grid, 8, seed=1))
    >>> second = parts.update(first.sites + 0.05)   # equal to geodesic_voronoi(grid, ...)
    """

    def __init__(self, grid: GridMap, *, density=None):
        self.grid = grid
        self.density = as_density(grid, density)
        self._dist = None      # fixed-point state of the last partition
        self._labels = None
        self._shift = None
        self._last: Partition | None = None
        self._marks = None
        # holes per cell of a moved robot's old cell in the last update; before one, what
        # the first steps from a random start give (0.15-0.5 for 256-16 robots)
        self._holes_per_cell = HOLES_PER_CELL_GUESS
        self._buffers = []          # published flat arrays, and the boxes changed since
        self._journal = None        # the partition of the last restore, and the boxes changed since
        self._spans = _free_spans(grid.free)
        self._chunks = _chunk_shares(self._spans, grid.shape[0])
        self.last_update: dict = {}

    def update(self, sites, *, snap: bool = False) -> Partition:
        """The partition of the map by ``sites`` (world metres)."""
        grid = self.grid
        pts, cells, snapped = prepare_sites(grid, sites, snap=snap)
        last = self._last
        if last is None or len(cells) != last.n_sites:
            return self._fresh(pts, cells, snapped, len(cells))
        same_cell = (cells == last.site_cells).all(axis=1)
        owner = last.labels[cells[:, 0], cells[:, 1]]
        # a robot that owns nothing (its cell is shared with a lower index) is placed again
        moved = ~same_cell | (owner != np.arange(len(cells)))
        if not moved.any():
            self.last_update = {"mode": "same", "moved": 0}
            return self._publish(pts, cells, snapped, reuse=last)
        moved_cells = float(last.area[moved].sum() / grid.cell_area)
        # the cells an update would redo (moved cells, twice the holes expected), per free cell
        work = moved_cells * (1 + 2 * self._holes_per_cell) / grid.free_count
        if work > config.INCREMENTAL_MAX_WORK:
            part = self._fresh(pts, cells, snapped, int(moved.sum()))
            self.last_update["work"] = work
            return part
        h, w = grid.shape
        pw = w + 2
        boxes = np.ascontiguousarray(last.bounding_boxes, dtype=np.int64)
        # moved robots' old cells are disjoint: two groups of about equal box area are
        # refilled, and their queue seeds listed, on two threads (the kernels release the GIL)
        groups = _halves(moved, boxes)
        if self._marks is None or len(self._marks) < len(groups):
            self._marks = [np.zeros(self._dist.shape[0], dtype=np.uint8) for _ in groups]

        # room for every cell of a group's boxes grown by one; allocated here, so that a
        # worker thread only calls the kernel (no wait for the interpreter in between)
        grown = (boxes[:, 1] - boxes[:, 0] + 3) * (boxes[:, 3] - boxes[:, 2] + 3)
        rooms = [np.empty(min(self._dist.shape[0], int(grown[group & (boxes[:, 1] >= 0)].sum())), dtype=np.int64)
                 for group in groups]
        results = map_tasks(lambda task: incremental.refill(self._dist, self._labels, pw, self._shift, boxes,
                                                            task[0], cells, task[1], task[2]),
                            zip(groups, self._marks, rooms))
        listed = [room[:n] for room, (_, n) in zip(rooms, results)]
        holes = sum(r[0] for r in results)
        n_sites = len(cells)
        affected = np.zeros(n_sites, dtype=np.uint8)
        seeds, keys = incremental.place_and_seed(self._dist, self._labels, self._shift, pw, moved, cells, listed[0],
                                                 listed[1] if len(listed) > 1 else listed[0][:0], affected)
        gained = np.empty((n_sites, 4), dtype=np.int64)
        gained[:, 0::2] = np.iinfo(np.int64).max
        gained[:, 1::2] = -1
        dijkstra.run_queue(self._dist, self._labels, pw, self._shift, seeds, keys, True,
                           np.zeros((2, 1)), np.zeros((1, 2)), False,
                           capacity=max(4096, 16 * (h + w)), affected=affected, gained=gained)
        self._holes_per_cell = holes / max(moved_cells, 1.0)
        # the cells that changed: all of a moved robot's (its distances), and those the queue
        # gave to the others (what they lost, another label gained)
        changed, regions, stale = incremental.changed_boxes(np.ascontiguousarray(last.moments_and_boxes[1]), gained,
                                                            moved, cells, affected)
        self.last_update = {"mode": "incremental", "moved": int(moved.sum()), "holes": int(holes),
                            "seeds": len(seeds), "labels_redone": len(changed),
                            "work": work}
        return self._publish(pts, cells, snapped, changed=stale, redo=(changed, regions))

    def restore(self, part: Partition) -> None:
        """Start the next update from ``part``, a partition this object published: a search
        that goes back to an earlier configuration (deploy's relocation trials) then moves
        the robots that differ from it, not those that differ from the last update. The
        next partitions are the same either way (each equals a fresh one)."""
        if self._last is None or part.grid is not self.grid or part.method != "dijkstra" \
                or part.density is not self.density:
            raise ValueError("part: expected a Dijkstra partition of this map and density")
        if part is self._last:
            return
        labels, metres = part.flat_labels, part.flat_distance
        h, w = self.grid.shape
        journal = self._journal
        # back to the partition of the last restore: only what changed since differs
        boxes = (np.concatenate(journal["boxes"]) if journal is not None and journal["part"] is part
                 and journal["boxes"] is not None and journal["boxes"]
                 else None if journal is None or journal["part"] is not part or journal["boxes"] is None
                 else np.empty((0, 4), dtype=np.int64))
        # metres are fixed-point values times scale: rint(metres / scale) gives them back
        # exactly (they are far below 2^51)
        search.fixed_point_from_metres(metres, labels, self.grid.resolution / 2.0 ** self._shift, w + 2,
                                       np.array([[0, h - 1, 0, w - 1]], dtype=np.int64) if boxes is None else boxes,
                                       self._spans, self._dist, self._labels)
        self._last = part
        self._journal = {"part": part, "boxes": []}
        if boxes is not None:
            for held in self._buffers:
                if held["stale"] is not None:
                    held["stale"] = held["stale"] + [boxes]
            return
        # a buffer no one holds is made part's copy, so that the next update publishes on
        # the boxes it changes; the other buffers may differ from part anywhere
        spare = None
        for held in self._buffers:
            held["stale"] = None
            if spare is None and _unheld(held):
                spare = held
        if spare is not None:
            for name, source in (("labels", labels), ("dist", metres)):
                spare[name].flags.writeable = True
                np.copyto(spare[name], source)
                spare[name].flags.writeable = False
            spare["stale"] = []

    def _moments_of(self, changed, regions):
        """The new partition's moments: the last ones, with the changed labels' rows redone
        over their regions alone, bit for bit what a fresh computation gives (see
        reduce.label_moments)."""
        grid = self.grid
        sums, boxes = (a.copy() for a in self._last.moments_and_boxes)
        reduce.label_moments(self._labels, self._dist, grid.resolution / 2.0 ** self._shift, self.density,
                             grid.shape[1] + 2, max(1, int(config.REDUCTION_CHUNK_ROWS)),
                             changed.astype(np.int64), regions, self._spans, sums, boxes)
        return sums, boxes

    def _fresh(self, pts, cells, snapped, moved: int) -> Partition:
        """A fresh partition as geodesic_voronoi computes it (its keys, see halves), whose
        one pass over the map splits the keys into the state, writes the published arrays
        and sums the moments."""
        grid = self.grid
        self._shift = dijkstra.fixed_point_shift(grid.free_count)
        self.last_update = {"mode": "full", "moved": moved}
        keys = halves.fresh_keys(grid, cells, self._shift)
        if keys is None:    # distances beyond the keys: the plain queue's state
            self._dist, self._labels = halves.plain_state(grid.free, cells, self._shift)
            return self._publish(pts, cells, snapped)
        if self._labels is None:   # -1 outside the spans for good
            self._labels = np.full(len(keys[0]), -1, dtype=np.int32)
        self._dist = keys[0]
        return self._publish(pts, cells, snapped, key_bits=keys[1])

    def _publish(self, pts, cells, snapped, reuse: Partition | None = None, changed=None,
                 redo=None, key_bits: int | None = None) -> Partition:
        """The new Partition. Its flat arrays: the last partition's when nothing moved;
        else a buffer no one holds any more (that of a partition two updates back, say),
        brought up to date on the boxes ``changed`` since it was written (all of it after
        a fresh partition, ``changed`` None); else new ones. Its moments: the last ones
        with the labels and regions of ``redo`` summed again, or (after a fresh partition,
        or when the boxes to redo cost more than the map) summed over the map while it is
        converted. ``key_bits``: the state's distances are a fresh partition's keys."""
        if reuse is not None:
            labels, dist = reuse.flat_labels, reuse.flat_distance
            moments = reuse.moments_and_boxes
        else:
            for held in self._buffers:
                if held["stale"] is not None:
                    held["stale"] = None if changed is None else held["stale"] + [changed]
            if self._journal is not None and self._journal["boxes"] is not None:
                self._journal["boxes"] = None if changed is None else self._journal["boxes"] + [changed]
            labels, dist, stale = self._recycled_buffers()
            moments = (self._whole_pass(dist, labels, len(cells), key_bits) if key_bits is not None
                       else self._bring_up_to_date(labels, dist, stale, redo, len(cells)))
            readonly(labels)
            readonly(dist)
            # a view's views hold its base, not it: the fixed-point array under the metres
            self._buffers.append({"labels": labels, "dist": dist, "stale": [], "base": dist.base})
            del self._buffers[:-3]   # this one, the last one, and one free to recycle
        part = Partition.from_flat(self.grid, readonly(pts), readonly(cells), "dijkstra", self.density,
                                   readonly(snapped), labels, dist, moments=moments)
        self._last = part
        return part

    def _recycled_buffers(self):
        """(labels, dist, stale): a held pair no partition or view uses any more and the
        boxes where it differs from the current state (None: all of it), or a new pair."""
        for i, held in enumerate(self._buffers):
            if not _unheld(held):
                continue
            del self._buffers[i]
            labels, dist = held["labels"], held["dist"]
            labels.flags.writeable = True
            dist.flags.writeable = True
            stale = held["stale"]
            return labels, dist, (None if stale is None else
                                  np.concatenate(stale) if stale else np.empty((0, 4), dtype=np.int64))
        # outside the free spans cells are -1 and inf for good: written once, here
        return np.full_like(self._labels, -1), np.full(self._dist.shape[0], np.inf), None

    def _bring_up_to_date(self, labels, dist, stale, redo, n_sites: int):
        """Make ``labels``, ``dist`` the current state's (in metres) where ``stale`` says
        they differ, and return the new moments (see :meth:`_publish`)."""
        h, w = self.grid.shape
        if stale is not None and redo is not None:
            # box kernels run on one core, the whole pass on all (chunks of rows)
            work = _area(stale) + config.MOMENTS_BOX_COST * _area(redo[1])
            if work <= config.PUBLISH_WHOLE_CELLS * h * w:
                if len(stale):
                    publish.to_metres_in(self._dist, self._labels, self.grid.resolution, self._shift, dist,
                                             labels, w + 2, stale, self._spans)
                return self._moments_of(*redo)
        return self._whole_pass(dist, labels, n_sites)

    def _whole_pass(self, dist, labels, n_sites: int, key_bits: int | None = None):
        """Write metres and labels from the fixed-point state over every row's free span
        and sum every label's moments, in one pass (``key_bits``: the state's distances
        are keys, split into it in the same pass)."""
        # the moments' row chunks (fixed, for the bits), shared between the threads by
        # their free cells: one kernel call on each thread
        w = self.grid.shape[1]
        edges, shares = self._chunks
        n_chunks = len(edges) - 1
        sums, bbox = chunk_sums(n_sites, n_chunks)
        scale = self.grid.resolution / 2.0 ** self._shift
        flat_density = np.ascontiguousarray(self.density).reshape(-1)
        if key_bits is None:
            def task(chunks):
                publish.publish_chunks(self._dist, self._labels, scale, flat_density, w, w + 2, edges, chunks,
                                           self._spans, dist, labels, sums, bbox)
        else:
            def task(chunks):
                publish.publish_key_chunks(self._dist, key_bits, self._labels, scale, flat_density, w, w + 2,
                                               edges, chunks, self._spans, dist, labels, sums, bbox)
        map_tasks(task, shares if worker_count() >= 2 else [np.arange(n_chunks)])
        return combined(list(zip(sums, bbox)))


class SiteDistances:
    """Distances to the nearest of a growing set of sites on one map, for seeding: each
    new site lowers the field from its own cell only (the Dijkstra queue from one new
    source on exact distances), so adding the k-th site costs its own cell's area, not
    the map's. Equal, bit for bit, to the distances of a fresh partition by all the
    sites added so far (labels are not kept)."""

    def __init__(self, grid: GridMap):
        h, w = grid.shape
        self.grid = grid
        self._pw = w + 2
        self._shift = dijkstra.fixed_point_shift(grid.free_count)
        self._dist = np.empty((h + 2) * self._pw, dtype=np.int64)
        self._labels = np.empty((h + 2) * self._pw, dtype=np.int32)
        dijkstra.init_padded(grid.free, self._dist, self._labels, 0, h + 2, -1)
        self._count = 0
        self._capacity = max(4096, 16 * (h + w))

    def add(self, cell) -> None:
        """Add a site in grid cell (row, col)."""
        site = common.padded_index([cell[0]], [cell[1]], self.grid.shape[1])
        k = np.array([self._count], dtype=np.int32)
        self._count += 1
        placed = dijkstra.place_sites(self._dist, self._labels, site, k)
        dijkstra.run_queue(self._dist, self._labels, self._pw, self._shift, placed,
                           np.zeros(len(placed), dtype=np.int64), False, np.zeros((2, 1)), np.zeros((1, 2)), False,
                           capacity=self._capacity)

    def flat(self, cells: np.ndarray) -> np.ndarray:
        """Flat padded indices of grid cells (row, col), for :meth:`metres`."""
        return common.padded_index(cells[:, 0], cells[:, 1], self.grid.shape[1])

    def metres(self, flat: np.ndarray) -> np.ndarray:
        """Metres from the cells at ``flat`` (see :meth:`flat`), all reachable from a site,
        to their nearest site (as ``geodesic_voronoi(...).distance`` gives them)."""
        return self._dist.take(flat).astype(np.float64) * (self.grid.resolution / 2.0 ** self._shift)

    def scores(self, flat: np.ndarray, weights: np.ndarray, out: np.ndarray) -> None:
        """``out = weights * d * d``, d = :meth:`metres` at ``flat`` (seeding's phi d^2),
        in one pass."""
        search.seeding_scores(self._dist, flat, self.grid.resolution / 2.0 ** self._shift, weights, out)


def _free_spans(free: np.ndarray) -> np.ndarray:
    """(H, 2) int64: each row's first and last free column (0, -1 for a row without)."""
    h, w = free.shape
    has = free.any(axis=1)
    first = np.where(has, np.argmax(free, axis=1), 0)
    last = np.where(has, w - 1 - np.argmax(free[:, ::-1], axis=1), -1)
    return np.ascontiguousarray(np.column_stack([first, last]), dtype=np.int64)


def _chunk_shares(spans: np.ndarray, h: int) -> tuple[np.ndarray, list]:
    """The moments' row chunks as edges (chunk j: rows edges[j] to edges[j + 1]), and
    the chunks of each of two threads: largest first to the one with fewer span cells."""
    chunks = aligned_row_chunks(0, h)
    edges = np.array([a for a, _ in chunks] + [h], dtype=np.int64)
    cells = [int(np.maximum(spans[a:b, 1] - spans[a:b, 0] + 1, 0).sum()) for a, b in chunks]
    shares, loads = ([], []), [0, 0]
    for j in sorted(range(len(chunks)), key=lambda j: -cells[j]):
        lighter = int(loads[1] < loads[0])
        shares[lighter].append(j)
        loads[lighter] += cells[j]
    return edges, [np.array(sorted(share), dtype=np.int64) for share in shares if share]


def _unheld(held: dict) -> bool:
    """Whether no partition or view holds a published buffer pair any more."""
    # references: the dict's, and getrefcount's argument; a Partition or a view adds one
    # (to the metres, or to the array under them that they view: also the metres' own)
    return sys.getrefcount(held["labels"]) <= 2 and sys.getrefcount(held["dist"]) <= 2 and \
        (held["base"] is None or sys.getrefcount(held["base"]) <= 3)


def _area(boxes: np.ndarray) -> int:
    """Cells of (min row, max row, min col, max col) boxes, overlaps counted twice."""
    return int(np.sum(np.maximum(boxes[:, 1] - boxes[:, 0] + 1, 0) * np.maximum(boxes[:, 3] - boxes[:, 2] + 1, 0)))


def _halves(moved: np.ndarray, boxes: np.ndarray) -> list:
    """The moved robots in one group, or two of about equal bounding-box area when both
    cores are there and the work is worth a second thread."""
    if worker_count() < 2:
        return [moved]
    first, second = incremental.split_moved(moved, boxes, config.SPLIT_MIN_CELLS // 4)
    return [first, second] if second.any() else [first]


__all__ = ["IncrementalPartition", "SiteDistances"]
