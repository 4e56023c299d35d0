"""The keyed Dijkstra queue (gridcov._kernels.keyed: distance and label in one int64)
against the plain queue of gridcov._kernels.dijkstra, itself checked against scipy in
test_partition.py: the same fixed-point distances and labels to the bit, on one thread,
on two halves and their join, with cutoffs, cramped buckets and distances that outgrow
the keys."""

from unittest import mock

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import gridcov
from gridcov import GridMap, halves
from gridcov._kernels import common, dijkstra, keyed

from test_partition import map_and_sites


def _limit(radius, shift):
    return dijkstra.UNREACHED if radius is None else dijkstra.cutoff(radius, 1.0, shift)


def _keyed_queue(free, cells, shift, limit, capacity, last=None):
    """Fixed-point (dist, labels) of keyed.grow_keys from ``cells`` on one thread, or
    None when it reports an overflow."""
    h, w = free.shape
    bits = keyed.label_bits(len(cells))
    keys = np.empty((h + 2) * (w + 2), dtype=np.int64)
    keyed.init_keys(free, keys, 0, h + 2)
    placed = keyed.place_keys(keys, common.padded_index(cells[:, 0], cells[:, 1], w),
                              np.arange(len(cells), dtype=np.int32), shift, bits)
    buckets = np.empty((4, capacity + 8), dtype=np.int32)
    blen, cursor = np.zeros(4, dtype=np.int64), np.zeros(4, dtype=np.int64)
    last = keyed.last_bucket(shift, bits) if last is None else last
    while True:
        answer = keyed.grow_keys(keys, w + 2, shift, bits, buckets, blen, cursor, placed, keys[placed], False,
                                 keyed.limit_key(limit, bits), last, None)
        if answer == keyed.OVERFLOW:
            return None
        if answer == 0:
            break
        buckets = dijkstra.enlarge(buckets)
    labels = np.empty(len(keys), dtype=np.int32)
    keyed.split_keys(keys, labels, bits, 0, len(keys))
    return keys, labels


@settings(max_examples=80, deadline=None)
@given(map_and_sites(max_side=40, max_sites=12), st.sampled_from([None, 0.9, 1.0, 3.5, 4.0]), st.sampled_from([1, 4096]))
def test_keyed_queue_gives_the_plain_queues_bits(case, radius, capacity):
    """Repeated sites, ties, cutoffs (some met exactly by a path), and buckets of one
    entry (the queue stops and resumes after nearly every pop)."""
    free, cells, _ = case
    shift = dijkstra.fixed_point_shift(int(free.sum()))
    limit = _limit(radius, shift)
    plain = halves.plain_state(free, cells, shift, limit)
    mine = _keyed_queue(free, cells, shift, limit, capacity)
    np.testing.assert_array_equal(plain[0], mine[0])
    np.testing.assert_array_equal(plain[1], mine[1])


def test_keyed_queue_reports_distances_beyond_its_keys():
    free = np.ones((3, 40), dtype=bool)
    cells = np.array([[1, 0]])
    shift = dijkstra.fixed_point_shift(int(free.sum()))
    assert _keyed_queue(free, cells, shift, dijkstra.UNREACHED, 4096, last=10) is None
    assert _keyed_queue(free, cells, shift, dijkstra.UNREACHED, 4096, last=45) is not None


@settings(max_examples=40, deadline=None)
@given(map_and_sites(max_side=70, max_sites=12), st.sampled_from([None, 2.5]), st.booleans())
def test_two_halves_on_keys_give_the_plain_queues_bits(case, radius, cramped):
    """The split (two halves walled at a row and their join, on keys) against the plain
    queue on the whole map, also when the keys overflow and the plain queue takes over
    (``cramped``: a key budget of a few cells)."""
    free, cells, _ = case
    assume(free.shape[0] >= 3)
    grid = GridMap(free, resolution=1.0)
    shift = dijkstra.fixed_point_shift(grid.free_count)
    limit = _limit(radius, shift)
    plain = halves.plain_state(free, cells, shift, limit)
    with mock.patch.object(keyed, "last_bucket", (lambda s, b: 3) if cramped else keyed.last_bucket):
        split = halves.split_state(grid, cells, shift, limit)
    np.testing.assert_array_equal(plain[0], split[0])
    np.testing.assert_array_equal(plain[1], split[1])


def test_partitions_beyond_the_keys_fall_back_to_the_plain_queue():
    """A key budget of 3 cells of distance: geodesic_voronoi (one thread and two)
    gives the same partition as with keys."""
    grid = gridcov.synthetic.office(20.0, 20.0, 0.1)
    sites = gridcov.start_positions(grid.largest_component(), 9, "random", seed=2)
    saved = gridcov.config.SPLIT_MIN_CELLS, gridcov.config.THREADS
    try:
        for threads in (1, 2):
            gridcov.config.SPLIT_MIN_CELLS, gridcov.config.THREADS = 0, threads
            keys = gridcov.geodesic_voronoi(grid, sites)
            with mock.patch.object(keyed, "last_bucket", lambda s, b: 3):
                plain = gridcov.geodesic_voronoi(grid, sites)
            np.testing.assert_array_equal(keys.labels, plain.labels)
            np.testing.assert_array_equal(keys.distance, plain.distance)
    finally:
        gridcov.config.SPLIT_MIN_CELLS, gridcov.config.THREADS = saved
