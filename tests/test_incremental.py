"""Incremental partitions must equal fresh ones bit for bit."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import gridcov
from gridcov import incremental as incremental_module
from gridcov import GridMap, synthetic
from scipy.sparse.csgraph import dijkstra

from gridcov._kernels.incremental import octile_reach
from gridcov.incremental import IncrementalPartition

from conftest import MAPS
from naive import motion_graph


def assert_same(a, b):
    np.testing.assert_array_equal(a.labels, b.labels)
    np.testing.assert_array_equal(a.distance, b.distance)
    np.testing.assert_array_equal(a.site_cells, b.site_cells)
    # moments redone for the changed labels alone: the fresh computation's bits
    for mine, fresh in zip(a.moments_and_boxes, b.moments_and_boxes):
        np.testing.assert_array_equal(mine, fresh)
    np.testing.assert_array_equal(a.flat_labels, b.flat_labels)      # the padding too
    np.testing.assert_array_equal(a.flat_distance, b.flat_distance)


@pytest.fixture(params=["always incremental", "fresh when cheaper"])
def work_limit(request):
    """The update itself, never replaced by a fresh partition, and the default policy."""
    saved = gridcov.config.INCREMENTAL_MAX_WORK
    if request.param == "always incremental":
        gridcov.config.INCREMENTAL_MAX_WORK = float("inf")
    yield
    gridcov.config.INCREMENTAL_MAX_WORK = saved


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 2 ** 31), n=st.integers(1, 9), p_free=st.floats(0.45, 1.0),
       jump=st.floats(0.0, 1.0))
def test_random_walks_match_fresh_partitions(work_limit, seed, n, p_free, jump):
    rng = np.random.default_rng(seed)
    h, w = rng.integers(3, 36, 2)
    grid = GridMap(rng.random((h, w)) < p_free, resolution=0.1)
    if grid.free_count < n:
        return
    grid = grid.largest_component()
    n = min(n, grid.free_count)
    positions = gridcov.start_positions(grid, n, "random", seed=seed % 1000)
    parts = IncrementalPartition(grid)
    for _ in range(7):
        assert_same(parts.update(positions), gridcov.geodesic_voronoi(grid, positions, method="dijkstra"))
        # some robots move a few cells, some far, some onto another robot's cell
        step = rng.normal(0, 0.2, positions.shape) * (rng.random(n) < 0.7)[:, None]
        far = rng.random(n) < jump * 0.3
        step[far] = rng.normal(0, 2.0, (far.sum(), 2))
        new = positions + step
        if n > 1 and rng.random() < 0.3:
            new[1] = positions[0]
        positions = np.where(grid.is_free(new)[:, None], new, positions)


def test_real_map_walk_matches_and_reports(monkeypatch):
    # every robot changes cell every step: past the default limit; updates all the same
    monkeypatch.setattr(gridcov.config, "INCREMENTAL_MAX_WORK", float("inf"))
    grid = gridcov.load_map(MAPS / "office.yaml")
    team = gridcov.Coverage(grid, gridcov.start_positions(grid, 20, "random", seed=3), max_speed=0.2,
                            incremental=False, method="dijkstra")
    parts = IncrementalPartition(grid)
    modes = []
    for _ in range(12):
        assert_same(parts.update(team.positions), team.partition)
        modes.append(parts.last_update["mode"])
        team.step()
    assert modes == ["full"] + ["incremental"] * 11


def test_fresh_partition_when_most_of_the_map_changes(monkeypatch):
    monkeypatch.setattr(gridcov.config, "INCREMENTAL_MAX_WORK", 0.5)
    grid = synthetic.empty_square(6.0, 0.1)
    start = np.array([[1.05, 1.05], [4.95, 1.05], [1.05, 4.95], [4.95, 4.95]])
    parts = IncrementalPartition(grid)
    parts.update(start)
    one_moves = start + [[0.1, 0.0], [0, 0], [0, 0], [0, 0]]       # a quarter of the map to redo
    assert_same(parts.update(one_moves), gridcov.geodesic_voronoi(grid, one_moves, method="dijkstra"))
    assert parts.last_update["mode"] == "incremental"
    all_move = one_moves + 0.1                                    # the whole map
    assert_same(parts.update(all_move), gridcov.geodesic_voronoi(grid, all_move, method="dijkstra"))
    assert parts.last_update == {"mode": "full", "moved": 4, "work": 1.0}   # holes measured: none


def test_standing_still_reuses_the_partition():
    grid = synthetic.u_passage(0.1)
    parts = IncrementalPartition(grid)
    first = parts.update([[1.0, 1.0], [8.0, 4.0]])
    second = parts.update([[1.01, 1.02], [8.0, 4.0]])    # same grid cells
    assert parts.last_update["mode"] == "same"
    assert_same(first, second)
    np.testing.assert_allclose(second.sites, [[1.01, 1.02], [8.0, 4.0]])


def test_controller_with_and_without_incremental_is_identical():
    grid = gridcov.load_map(MAPS / "maze.yaml")
    start = gridcov.start_positions(grid, 10, "random", seed=8)
    a = gridcov.lloyd(grid, start, max_speed=0.3, iterations=40, incremental=True, method="dijkstra")
    b = gridcov.lloyd(grid, start, max_speed=0.3, iterations=40, incremental=False, method="dijkstra")
    np.testing.assert_array_equal(a.positions, b.positions)
    np.testing.assert_array_equal(a.costs, b.costs)


@pytest.mark.parametrize("team", ["moving density", "unequal weights", "capacity", "equal weights"])
def test_incremental_steps_equal_fresh_ones_for_weights_and_moving_densities(team):
    """Weighted cells are computed afresh and a moving density's moments are summed on each
    step's field; the runs are the fresh runs' bits."""
    from gridcov.moving import MovingGaussians

    grid = gridcov.synthetic.office(resolution=0.1)
    start = gridcov.start_positions(grid, 6, "random", seed=3)
    options = {"moving density": {"density": MovingGaussians([[3.0, 6.0], [17.0, 6.0]], sigma=1.5, speed=0.3)},
               "unequal weights": {"weights": [0.0, 0.5, 1.0, 0.0, 2.0, 0.3]},
               "capacity": {"capacity": [1, 1, 1, 1, 2, 3]},
               "equal weights": {"weights": [0.7] * 6}}[team]
    a = gridcov.lloyd(grid, start, max_speed=0.5, iterations=25, incremental=True, method="dijkstra", **options)
    b = gridcov.lloyd(grid, start, max_speed=0.5, iterations=25, incremental=False, method="dijkstra", **options)
    np.testing.assert_array_equal(a.positions, b.positions)
    np.testing.assert_array_equal(a.costs, b.costs)


def test_successive_teams_share_one_updater():
    """A team handed an IncrementalPartition updates it (even its first partition), with
    a fresh team's bits; one that cannot use it says why."""
    grid = gridcov.load_map(MAPS / "office.yaml")
    shared = IncrementalPartition(grid)
    first = gridcov.Coverage(grid, gridcov.start_positions(grid, 8, "random", seed=1), partitions=shared,
                             method="dijkstra")
    for _ in first.iter_steps(5):
        pass
    start = gridcov.start_positions(grid, 8, "random", seed=2)
    second = gridcov.Coverage(grid, start, partitions=shared, method="dijkstra")
    fresh = gridcov.Coverage(grid, start, incremental=False, method="dijkstra")
    for a, b in zip(second.iter_steps(6), fresh.iter_steps(6)):
        assert_same(a.partition, b.partition)
        np.testing.assert_array_equal(a.positions, b.positions)
    other = gridcov.load_map(MAPS / "maze.yaml")
    for grid_, options in ((grid, {"method": "fmm"}), (grid, {"centroid": "geodesic", "method": "dijkstra"}),
                           (other, {"method": "dijkstra"}), (grid, {"density": np.ones(grid.shape), "method": "dijkstra"})):
        with pytest.raises(gridcov.InputError, match="partitions: expected an IncrementalPartition"):
            gridcov.Coverage(grid_, gridcov.start_positions(grid_, 3, seed=0), partitions=shared, **options)


@pytest.mark.parametrize("seed", range(40))
def test_octile_reach_marks_cells_whose_distance_is_octile(seed):
    """Oracle: scipy's Dijkstra from the site; a cell is marked exactly when its
    geodesic distance equals the octile (obstacle-free) distance."""
    rng = np.random.default_rng(seed)
    h, w = rng.integers(1, 60, 2)
    free = rng.random((h, w)) < rng.uniform(0.5, 1.0)
    sr, sc = rng.integers(0, h), rng.integers(0, w)
    free[sr, sc] = True
    graph = motion_graph(free)
    exact = dijkstra(graph, indices=sr * w + sc).reshape(h, w)
    rr, cc = np.mgrid[0:h, 0:w]
    a, b = np.abs(rr - sr), np.abs(cc - sc)
    octile = np.maximum(a, b) + (np.sqrt(2) - 1) * np.minimum(a, b)
    dist = np.full((h + 2) * (w + 2), -1, dtype=np.int64)
    dist.reshape(h + 2, w + 2)[1:-1, 1:-1][free] = 0
    reach = np.zeros(h * w, dtype=np.uint8)   # zero on entry
    octile_reach(dist, w + 2, sr, sc, 0, h - 1, 0, w - 1, reach)
    expected = np.isclose(exact, octile, rtol=1e-12)
    np.testing.assert_array_equal(reach.reshape(h, w).astype(bool), expected)
    # on a box around the site (as refill sweeps it), the same marks: an octile-short
    # path never leaves the rectangle between its ends
    r0, r1 = rng.integers(0, sr + 1), rng.integers(sr, h)
    c0, c1 = rng.integers(0, sc + 1), rng.integers(sc, w)
    boxed = np.zeros((r1 - r0 + 1) * (c1 - c0 + 1), dtype=np.uint8)
    octile_reach(dist, w + 2, sr, sc, r0, r1, c0, c1, boxed)
    np.testing.assert_array_equal(boxed.reshape(r1 - r0 + 1, c1 - c0 + 1).astype(bool),
                                  expected[r0:r1 + 1, c0:c1 + 1])


@pytest.mark.parametrize("seed", range(6))
def test_two_thread_update_matches_fresh_partitions(seed, monkeypatch):
    """With the threshold at 0 and two threads pinned (whatever the machine has), the
    refill runs as two groups and fresh partitions as two halves; the results still
    match one-thread fresh partitions bit for bit."""
    monkeypatch.setattr(gridcov.config, "SPLIT_MIN_CELLS", 0)
    groups = []
    halves = incremental_module._halves
    monkeypatch.setattr(incremental_module, "_halves", lambda *a: groups.append(len(halves(*a))) or halves(*a))
    rng = np.random.default_rng(seed)
    grid = GridMap(rng.random((70, 90)) < 0.8, resolution=0.1).largest_component()
    positions = gridcov.start_positions(grid, 14, "random", seed=seed)
    parts = IncrementalPartition(grid)
    for _ in range(6):
        monkeypatch.setattr(gridcov.config, "THREADS", 2)
        part = parts.update(positions)
        monkeypatch.setattr(gridcov.config, "THREADS", 1)
        assert_same(part, gridcov.geodesic_voronoi(grid, positions, method="dijkstra"))
        new = positions + rng.normal(0, 0.25, positions.shape)
        positions = np.where(grid.is_free(new)[:, None], new, positions)
    assert 2 in groups


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2 ** 31), n=st.integers(1, 12), p_free=st.floats(0.5, 1.0))
def test_site_distances_grow_like_fresh_partitions(seed, n, p_free):
    """Seeding's distance field, lowered by one new site at a time, equals the distances
    of a fresh partition by all the sites so far, bit for bit."""
    from gridcov.incremental import SiteDistances

    rng = np.random.default_rng(seed)
    h, w = rng.integers(3, 40, 2)
    grid = GridMap(rng.random((h, w)) < p_free, resolution=0.1)
    if grid.free_count == 0:
        return
    grid = grid.largest_component()
    cells = np.argwhere(grid.free)
    chosen = cells[rng.integers(0, len(cells), n)]    # repeats allowed: a site on a site
    nearest = SiteDistances(grid)
    flat = nearest.flat(cells)
    for k in range(n):
        nearest.add(chosen[k])
        fresh = gridcov.geodesic_voronoi(grid, grid.cell_to_world(chosen[:k + 1]), method="dijkstra")
        np.testing.assert_array_equal(nearest.metres(flat), fresh.distance[cells[:, 0], cells[:, 1]])


def test_kept_partitions_never_change_while_later_ones_recycle_buffers():
    """Published arrays are reused only when nothing holds them: partitions (and views)
    a caller keeps stay as they were; the ones it drops lend their buffers, brought up to
    date on what changed since, and still equal fresh partitions."""
    grid = gridcov.load_map(MAPS / "office.yaml")
    positions = gridcov.start_positions(grid, 12, "random", seed=4)
    rng = np.random.default_rng(0)
    parts = IncrementalPartition(grid)
    kept, copies, view = [], [], None
    for step in range(24):
        part = parts.update(positions)
        assert_same(part, gridcov.geodesic_voronoi(grid, positions, method="dijkstra"))
        if step % 5 == 0:
            kept.append(part)
            copies.append((part.labels.copy(), part.distance.copy()))
        if step == 7:
            view = part.distance[:5, :5]
            view_copy = view.copy()
        del part
        new = positions + rng.normal(0, 0.3, positions.shape)
        positions = np.where(grid.is_free(new)[:, None], new, positions)
    for part, (labels, distance) in zip(kept, copies):
        np.testing.assert_array_equal(part.labels, labels)
        np.testing.assert_array_equal(part.distance, distance)
    np.testing.assert_array_equal(view, view_copy)


@pytest.fixture(params=["boxes", "whole map", "whole map, two threads"])
def publish(request, monkeypatch):
    """After an update the published arrays and moments are redone on the changed boxes
    alone, or by one pass over the map (in row chunks of 4, as two runs on two threads)."""
    monkeypatch.setattr(gridcov.config, "INCREMENTAL_MAX_WORK", float("inf"))
    monkeypatch.setattr(gridcov.config, "REDUCTION_CHUNK_ROWS", 4)
    monkeypatch.setattr(gridcov.config, "PARALLEL_MIN_CELLS", 0)
    if request.param == "boxes":
        monkeypatch.setattr(gridcov.config, "PUBLISH_WHOLE_CELLS", float("inf"))
    else:
        monkeypatch.setattr(gridcov.config, "PUBLISH_WHOLE_CELLS", 0.0)
        monkeypatch.setattr(gridcov.config, "THREADS", 2 if "two" in request.param else 1)
    return request.param


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 2 ** 31), n=st.integers(1, 8), p_free=st.floats(0.5, 1.0))
def test_published_arrays_and_moments_match_fresh_ones(publish, seed, n, p_free):
    """On maps whose rows have free cells in ragged spans (walls around, empty rows and
    columns), both ways of bringing a recycled buffer up to date give the fresh
    partition's labels, metres (padding included) and moments bit for bit."""
    rng = np.random.default_rng(seed)
    h, w = rng.integers(4, 30, 2)
    free = rng.random((h, w)) < p_free
    free[: rng.integers(0, 3)] = False
    free[:, w - rng.integers(0, 4):] = False
    free[rng.integers(0, h), :] = False
    for r in range(h):
        free[r, : rng.integers(0, w // 2 + 1)] = False
    if free.sum() < n:
        return
    grid = GridMap(free, resolution=0.1).largest_component()
    n = min(n, grid.free_count)
    positions = gridcov.start_positions(grid, n, "random", seed=seed % 1000)
    parts = IncrementalPartition(grid)
    for _ in range(6):
        part = parts.update(positions)     # dropped each time: its buffer is recycled
        with_fresh = gridcov.geodesic_voronoi(grid, positions, method="dijkstra")
        assert_same(part, with_fresh)
        del part
        new = positions + rng.normal(0, 0.3, positions.shape)
        positions = np.where(grid.is_free(new)[:, None], new, positions)


def test_an_update_where_every_robot_moved_is_fresh_before_holes_were_measured():
    """Before any update measured how much of a moved robot's cell the queue must regrow,
    a quarter is assumed: a first update that moves every robot computes afresh (measured
    cheaper), one that moves a few updates."""
    grid = synthetic.office()
    start = gridcov.start_positions(grid, 16, "random", seed=2)
    parts = IncrementalPartition(grid)
    parts.update(start)
    parts.update(start + grid.resolution * 2.0)
    assert (parts.last_update["mode"], parts.last_update["moved"]) == ("full", 16)
    parts = IncrementalPartition(grid)
    parts.update(start)
    few = start.copy()
    few[:2] += grid.resolution * 2.0
    parts.update(few)
    assert parts.last_update["mode"] == "incremental"
