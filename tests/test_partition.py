"""Geodesic partitions against independent oracles: scipy's csgraph Dijkstra, scikit-fmm,
exact Euclidean geometry and analytic cases."""

import math

from unittest import mock

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.sparse.csgraph import connected_components, dijkstra

import gridcov
from gridcov import halves
from gridcov import GridMap, InputError, SiteError, geodesic_voronoi, synthetic

from conftest import MAPS
from naive import geodesic_around_boxes, motion_graph


@st.composite
def map_and_sites(draw, max_side=20, max_sites=6):
    h = draw(st.integers(1, max_side))
    w = draw(st.integers(1, max_side))
    p_free = draw(st.floats(0.3, 1.0))
    seed = draw(st.integers(0, 2 ** 31))
    rng = np.random.default_rng(seed)
    free = rng.random((h, w)) < p_free
    if not free.any():
        free[rng.integers(h), rng.integers(w)] = True
    cells = np.argwhere(free)
    k = draw(st.integers(1, max_sites))
    chosen = cells[rng.integers(0, len(cells), k)]  # repeats allowed: two sites in one cell
    offsets = rng.uniform(-0.49, 0.49, (k, 2))
    return free, chosen, offsets


def oracle(free, cells, resolution):
    """Per-site distances from scipy, their minimum, and lowest-index-tie labels."""
    h, w = free.shape
    graph = motion_graph(free, resolution)
    per_site = dijkstra(graph, indices=cells[:, 0] * w + cells[:, 1]).reshape(len(cells), h, w)
    best = per_site.min(axis=0)
    tied = per_site <= best * (1 + 1e-12) + 1e-15
    labels = np.where(np.isfinite(best), np.argmax(tied, axis=0), -1)
    unique = np.isfinite(best) & (tied.sum(axis=0) == 1)
    return per_site, best, labels, unique


def sites_world(grid, cells, offsets):
    return grid.cell_to_world(cells) + offsets * grid.resolution


@settings(max_examples=150, deadline=None)
@given(map_and_sites())
def test_dijkstra_matches_scipy(case):
    free, cells, offsets = case
    grid = GridMap(free, resolution=0.1, origin=(2.0, -1.0))
    part = geodesic_voronoi(grid, sites_world(grid, cells, offsets), method="dijkstra")
    _, best, labels, unique = oracle(free, cells, 0.1)
    finite = np.isfinite(best)
    np.testing.assert_array_equal(np.isfinite(part.distance), finite)
    np.testing.assert_allclose(part.distance[finite], best[finite], rtol=1e-9, atol=0)
    # the label is scipy's wherever the nearest site is unique, the lowest index on ties
    scipy_min_only = dijkstra(motion_graph(free, 0.1), indices=cells[:, 0] * free.shape[1] + cells[:, 1],
                              min_only=True, return_predecessors=True)[2].reshape(free.shape)
    site_of_cell = {tuple(c): i for i, c in reversed(list(enumerate(cells.tolist())))}
    scipy_labels = np.array([site_of_cell[divmod(int(s), free.shape[1])] if s >= 0 else -1
                             for s in scipy_min_only.ravel()]).reshape(free.shape)
    np.testing.assert_array_equal(part.labels[unique], scipy_labels[unique])
    np.testing.assert_array_equal(part.labels, labels)
    assert part.labels.dtype == np.int32 and part.distance.dtype == np.float64


@settings(max_examples=60, deadline=None)
@given(map_and_sites())
def test_partition_invariants(case):
    free, cells, offsets = case
    grid = GridMap(free, resolution=0.25)
    sites = sites_world(grid, cells, offsets)
    sites_copy = sites.copy()
    part = geodesic_voronoi(grid, sites, method="dijkstra")
    np.testing.assert_array_equal(sites, sites_copy)  # inputs are never modified
    labels = part.labels
    comp, _ = grid.components()
    held = set(comp[cells[:, 0], cells[:, 1]].tolist())
    reachable = free & np.isin(comp, list(held))
    np.testing.assert_array_equal(labels >= 0, reachable)       # every reachable free cell is labelled
    assert (labels[~free] == -1).all() and np.isinf(part.distance[~free]).all()
    # each Dijkstra cell is connected in the motion graph and holds its own site
    graph = motion_graph(free)
    for k in np.unique(labels[labels >= 0]):
        members = np.flatnonzero(labels.ravel() == k)
        sub = graph[members][:, members]
        assert connected_components(sub, directed=False)[0] == 1
        r, c = cells[k]
        assert labels[r, c] == k
    # a site sharing a cell with a lower index owns nothing
    first_owner = {}
    for i, c in enumerate(map(tuple, cells.tolist())):
        first_owner.setdefault(c, i)
    for i, c in enumerate(map(tuple, cells.tolist())):
        if first_owner[c] != i:
            assert part.area[i] == 0 and i in part.empty_sites
    assert part.unreachable_cells == int((free & ~reachable).sum())


@pytest.mark.parametrize("path, n_sites", [
    (MAPS / "ros" / "willow_2010" / "willow-2010-02-18-0.10.yaml", 12),
    (MAPS / "slam" / "intel.yaml", 8),
    (MAPS / "movingai" / "den001d.map", 5),
])
def test_dijkstra_matches_scipy_on_real_maps(path, n_sites):
    grid = gridcov.load_map(path)
    rng = np.random.default_rng(7)
    free_cells = np.argwhere(grid.free)
    cells = free_cells[rng.choice(len(free_cells), n_sites, replace=False)]
    part = geodesic_voronoi(grid, grid.cell_to_world(cells), method="dijkstra")
    _, best, labels, unique = oracle(grid.free, cells, grid.resolution)
    finite = np.isfinite(best)
    np.testing.assert_array_equal(np.isfinite(part.distance), finite)
    np.testing.assert_allclose(part.distance[finite], best[finite], rtol=1e-9)
    np.testing.assert_array_equal(part.labels, labels)


def test_empty_square_one_site_is_octile_distance():
    grid = GridMap(np.ones((31, 41), bool), resolution=0.5)
    part = geodesic_voronoi(grid, grid.cell_to_world([[10, 13]]), method="dijkstra")
    r, c = np.mgrid[0:31, 0:41]
    dr, dc = np.abs(r - 10), np.abs(c - 13)
    octile = (np.maximum(dr, dc) + (math.sqrt(2) - 1) * np.minimum(dr, dc)) * 0.5
    np.testing.assert_allclose(part.distance, octile, rtol=1e-12)
    assert (part.labels == 0).all()


def test_straight_corridor():
    grid = synthetic.corridor(10.0, 0.05, resolution=0.05)   # one row of 200 cells
    part = geodesic_voronoi(grid, [[0.025, 0.025], [9.975, 0.025]], method="dijkstra")
    x = np.arange(200)
    np.testing.assert_allclose(part.distance[0], 0.05 * np.minimum(x, 199 - x), rtol=1e-12)
    np.testing.assert_array_equal(part.labels[0], (x >= 100).astype(np.int32))  # 99.5 is the bisector
    np.testing.assert_allclose(part.area, [0.25, 0.25], rtol=1e-12)  # 100 cells of 0.05 m x 0.05 m each


def test_exact_tie_goes_to_lowest_index():
    grid = GridMap(np.ones((1, 5), bool), resolution=1.0)
    # cell 2 is exactly 2 steps from both sites; given in either order, index 0 wins it
    part = geodesic_voronoi(grid, [[0.5, 0.5], [4.5, 0.5]], method="dijkstra")
    assert part.labels.tolist() == [[0, 0, 0, 1, 1]]
    part = geodesic_voronoi(grid, [[4.5, 0.5], [0.5, 0.5]], method="dijkstra")
    assert part.labels.tolist() == [[1, 1, 0, 0, 0]]


def test_walls_stop_cells():
    free = np.ones((9, 9), bool)
    free[:, 4] = False
    free[8, 4] = True  # a door at the bottom
    grid = GridMap(free, resolution=1.0)
    part = geodesic_voronoi(grid, [[1.5, 7.5], [7.5, 7.5]], method="dijkstra")   # both near the top
    # straight-line Voronoi would split at column 4; the wall sends each side to its own site
    assert (part.labels[:, :4] == 0).all() and (part.labels[:, 5:] == 1).all()
    # site 0 sits in cell (1, 1), site 1 in cell (1, 7): distances are octile on each side
    assert part.distance[0, 3] == pytest.approx(1 + math.sqrt(2), rel=1e-12)
    assert part.distance[0, 5] == pytest.approx(1 + math.sqrt(2), rel=1e-12)
    # alone, site 1 reaches (8, 3) only through the door, which it must enter straight
    # from (8, 5) (the corner rule forbids the diagonal from (7, 5)): 7 rows down with two
    # diagonal steps, then 2 steps west
    door = geodesic_voronoi(grid, [[7.5, 7.5]], method="dijkstra")
    assert door.distance[8, 3] == pytest.approx(7 + 2 * math.sqrt(2), rel=1e-12)


# -- fast marching -------------------------------------------------------------------------
def exact_euclidean(grid, site):
    x, y = grid.cell_centres()
    xx, yy = np.meshgrid(x, y)
    return np.hypot(xx - site[0], yy - site[1])


@pytest.mark.parametrize("order, bound", [(2, 0.025), (1, 0.06)])
def test_fmm_accuracy_on_empty_map(order, bound):
    grid = GridMap(np.ones((161, 161), bool), resolution=0.1)
    site = grid.cell_to_world([[80, 80]])[0] + [0.031, -0.017]
    part = geodesic_voronoi(grid, [site], method="fmm", order=order)
    exact = exact_euclidean(grid, site)
    far = exact > 10 * grid.resolution
    rel = np.abs(part.distance[far] - exact[far]) / exact[far]
    assert rel.max() <= bound
    near = exact <= 2.0 * grid.resolution   # the seeded disk is exact
    np.testing.assert_allclose(part.distance[near], exact[near], rtol=1e-12)


def test_fmm_against_scikit_fmm_and_exact_geodesic():
    """Around a wall, against the exact shortest path (visibility graph of the wall's
    corners): gridcov's marcher is as accurate as scikit-fmm's, both seeded the same way
    (our disk of exact distances; scikit-fmm's zero contour on a circle of 2 cells)."""
    skfmm = pytest.importorskip("skfmm")
    free = np.ones((120, 150), bool)
    free[30:90, 70:75] = False
    grid = GridMap(free, resolution=0.1)
    wall = (7.0, 7.5, 12.0 - 9.0, 12.0 - 3.0)    # the obstacle cells' extent in metres
    site = grid.cell_to_world([[60, 40]])[0]
    part = geodesic_voronoi(grid, [site], method="fmm", order=2)
    r0 = 2.0 * grid.resolution
    phi = np.ma.MaskedArray(exact_euclidean(grid, site) - r0, ~free)
    reference = np.asarray(skfmm.distance(phi, dx=grid.resolution, order=2)) + r0
    rng = np.random.default_rng(0)
    candidates = np.argwhere(free & (exact_euclidean(grid, site) > 10 * grid.resolution))
    cells = candidates[rng.choice(len(candidates), 300, replace=False)]
    exact = geodesic_around_boxes(site, grid.cell_to_world(cells), [wall])
    ours = np.abs(part.distance[cells[:, 0], cells[:, 1]] - exact) / exact
    theirs = np.abs(reference[cells[:, 0], cells[:, 1]] - exact) / exact
    assert ours.max() <= 0.025 and ours.max() <= 1.05 * theirs.max()   # measured 2.32 % and 2.40 %
    assert np.median(ours) <= 0.004                                    # measured 0.27 % (skfmm 0.23 %)
    both = free & (exact_euclidean(grid, site) > 5 * grid.resolution)
    assert np.median(np.abs(part.distance[both] - reference[both]) / reference[both]) < 0.003
    hidden = exact > np.hypot(*(grid.cell_to_world(cells) - site).T) * 1.01
    assert hidden.sum() > 20  # the sample does reach behind the wall


def test_fmm_labels_match_exact_euclidean_voronoi():
    grid = GridMap(np.ones((100, 100), bool), resolution=0.1)
    rng = np.random.default_rng(3)
    sites = rng.uniform(0.5, 9.5, (12, 2))
    part = geodesic_voronoi(grid, sites, method="fmm")
    x, y = grid.cell_centres()
    xx, yy = np.meshgrid(x, y)
    d = np.hypot(xx[None] - sites[:, 0, None, None], yy[None] - sites[:, 1, None, None])
    exact = np.argmin(d, axis=0)
    srt = np.sort(d, axis=0)
    # the label is right wherever the two nearest distances differ by more than the
    # marcher's error on both (2.5 % each, the accuracy bound tested above)
    clear = (srt[1] - srt[0]) > 0.05 * srt[1]
    assert clear.mean() > 0.8
    np.testing.assert_array_equal(part.labels[clear], exact[clear])
    assert (part.labels != exact).mean() < 0.01


def test_fmm_respects_walls_and_components():
    free = np.ones((20, 30), bool)
    free[:, 10] = False                         # two components
    grid = GridMap(free, resolution=0.5)
    part = geodesic_voronoi(grid, [[2.0, 5.0]], method="fmm")
    assert (part.labels[:, :10] == 0).all() and (part.labels[:, 11:] == -1).all()
    assert np.isinf(part.distance[:, 11:]).all()
    assert part.unreachable_components == 1
    assert part.unreachable_fraction == pytest.approx(19 / 29)


# -- derived quantities --------------------------------------------------------------------
@pytest.mark.parametrize("method", ["dijkstra", "fmm"])
def test_moments_match_numpy(method):
    grid = gridcov.load_map(MAPS / "office.yaml")
    rng = np.random.default_rng(5)
    cells = np.argwhere(grid.free)[rng.choice(grid.free_count, 9, replace=False)]
    phi = gridcov.density.gaussian_mixture(grid, [[5.0, 5.0]], sigma=3.0, baseline=0.1)
    part = geodesic_voronoi(grid, grid.cell_to_world(cells), method=method, density=phi)
    lab = part.labels
    ok = lab >= 0
    area = np.bincount(lab[ok], minlength=9) * grid.cell_area
    mass = np.bincount(lab[ok], weights=phi[ok], minlength=9) * grid.cell_area
    np.testing.assert_allclose(part.area, area, rtol=1e-12)
    np.testing.assert_allclose(part.mass, mass, rtol=1e-12)
    xx, yy = np.meshgrid(*grid.cell_centres())
    cx = np.bincount(lab[ok], weights=(phi * xx)[ok], minlength=9) * grid.cell_area / mass
    cy = np.bincount(lab[ok], weights=(phi * yy)[ok], minlength=9) * grid.cell_area / mass
    np.testing.assert_allclose(part.centroids, np.column_stack([cx, cy]), rtol=1e-10)
    cost = np.sum(phi[ok] * part.distance[ok] ** 2) * grid.cell_area
    assert part.cost == pytest.approx(cost, rel=1e-10)


def test_neighbors_match_naive():
    grid = gridcov.load_map(MAPS / "office.yaml")
    rng = np.random.default_rng(1)
    cells = np.argwhere(grid.free)[rng.choice(grid.free_count, 15, replace=False)]
    part = geodesic_voronoi(grid, grid.cell_to_world(cells), method="dijkstra")
    lab = part.labels
    pairs = set()
    for a, b in [(lab[:, :-1], lab[:, 1:]), (lab[:-1, :], lab[1:, :])]:
        touch = (a >= 0) & (b >= 0) & (a != b)
        pairs |= {(min(i, j), max(i, j)) for i, j in zip(a[touch].tolist(), b[touch].tolist())}
    assert [tuple(p) for p in part.neighbors.tolist()] == sorted(pairs)


# -- sites -----------------------------------------------------------------------------------
@pytest.fixture
def walled():
    free = np.ones((10, 10), bool)
    free[4:6, 4:6] = False
    return GridMap(free, resolution=1.0, origin=(0.0, 0.0))


@pytest.mark.parametrize("sites, message", [
    ([[1.0, np.nan]], r"sites\[0\]: expected finite \(x, y\) metres, got \(1.0, nan\)"),
    ([[1.0, 1.0], [np.inf, 2.0]], r"sites\[1\]: expected finite"),
    ([[1.0, 1.0], [12.0, 3.0]], r"sites\[1\] at \(12, 3\) m is outside the map \(cell \(6, 12\); the map spans x 0..10, y 0..10\)"),
    ([[4.5, 4.5]], r"sites\[0\] at \(4.5, 4.5\) m lies on an obstacle \(cell \(5, 4\)\); pass snap=True"),
    ([[1.0, 2.0, 3.0]], r"sites: expected an \(N, 2\) array of \(x, y\) points, got shape \(1, 3\)"),
    ([], r"sites: expected at least one \(x, y\) point"),
    ("abc", r"sites: expected \(x, y\) points"),
])
def test_bad_sites(walled, sites, message):
    with pytest.raises(SiteError if "sites[" in message else InputError, match=message):
        geodesic_voronoi(walled, sites, method="dijkstra")


def test_snap_moves_and_says_so(walled):
    with pytest.warns(gridcov.GridcovWarning, match=r"moved 2 site\(s\) to the nearest free cell: 0 -> \(3.5, 4.5\), 1 -> \(9.5, 0.5\)"):
        part = geodesic_voronoi(walled, [[4.2, 4.7], [30.0, -5.0], [1.5, 1.5]], snap=True, method="dijkstra")
    assert part.snapped.tolist() == [True, True, False]
    np.testing.assert_allclose(part.sites[2], [1.5, 1.5])
    assert walled.is_free(part.sites).all()


def test_two_sites_in_one_cell_is_deterministic(walled):
    a = geodesic_voronoi(walled, [[1.2, 1.2], [1.7, 1.4], [8.5, 8.5]], method="dijkstra")
    b = geodesic_voronoi(walled, [[1.2, 1.2], [1.7, 1.4], [8.5, 8.5]], method="dijkstra")
    np.testing.assert_array_equal(a.labels, b.labels)
    assert a.area[1] == 0 and a.empty_sites.tolist() == [1]
    assert np.isnan(a.centroids[1]).all()


def test_bad_arguments(walled):
    with pytest.raises(InputError, match="method: expected one of 'dijkstra', 'fmm', 'anyangle', got 'astar'"):
        geodesic_voronoi(walled, [[1.5, 1.5]], method="astar")
    with pytest.raises(InputError, match="order: expected 1 or 2, got 3"):
        geodesic_voronoi(walled, [[1.5, 1.5]], method="fmm", order=3)
    with pytest.raises(InputError, match="grid: expected a GridMap"):
        geodesic_voronoi(np.ones((3, 3)), [[1.5, 1.5]], method="dijkstra")
    with pytest.raises(gridcov.DensityError, match="density .shape .2, 2.. must have the same shape"):
        geodesic_voronoi(walled, [[1.5, 1.5]], density=np.ones((2, 2)), method="dijkstra")


def test_partition_is_frozen(walled):
    part = geodesic_voronoi(walled, [[1.5, 1.5]], method="dijkstra")
    with pytest.raises(Exception):
        part.method = "fmm"
    with pytest.raises(ValueError):
        part.labels[0, 0] = 3
    with pytest.raises(ValueError):
        part.distance[0, 0] = 3.0


@settings(max_examples=80, deadline=None)
@given(map_and_sites(max_sites=1), st.floats(-5, 25), st.floats(-5, 25))
def test_nearest_free_cell_brute_force(case, x, y):
    from gridcov.partition import nearest_free_cell

    free, _, _ = case
    grid = GridMap(free, resolution=1.0)
    got = nearest_free_cell(grid, np.array([x, y]))
    cells = np.argwhere(free)
    d2 = np.sum((grid.cell_to_world(cells) - [x, y]) ** 2, axis=1)
    np.testing.assert_array_equal(got, cells[np.argmin(d2)])   # argmin: first in raster order


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2 ** 31), where=st.sampled_from(["anywhere", "top", "cut", "on every row"]),
       n=st.integers(1, 12), share=st.floats(0.25, 0.75))
def test_two_core_split_equals_one_core(seed, where, n, share):
    """The split Dijkstra (two halves at once, joined exactly) gives the same bits,
    wherever the sites are (on the walled row too) and wherever the cut falls. The thread
    count is pinned, so the split runs on any machine (and is seen to run)."""
    from gridcov.halves import cut_row, split_balance

    rng = np.random.default_rng(seed)
    h, w = int(rng.integers(64, 110)), int(rng.integers(8, 80))
    free = rng.random((h, w)) < rng.uniform(0.5, 1.0)
    free[rng.integers(h), rng.integers(w)] = True
    grid = GridMap(free, resolution=0.1)
    split_balance(grid)["share"] = share    # as if learnt from earlier splits of this map
    cells = np.argwhere(free)
    if where == "on every row":   # no row without a site: the wall must take some
        n = h
        picks = [np.flatnonzero(free[r]) for r in range(h)]
        pool = np.array([[r, c[rng.integers(len(c))]] for r, c in enumerate(picks) if len(c)])
        chosen = pool
    else:
        cut = cut_row(grid, cells[:0])
        pool = {"anywhere": cells, "top": cells[cells[:, 0] < cut],
                "cut": cells[np.abs(cells[:, 0] - cut) <= 1]}[where]
        if len(pool) == 0:
            pool = cells
        chosen = pool[rng.integers(0, len(pool), n)]
    sites = grid.cell_to_world(chosen)
    saved = gridcov.config.SPLIT_MIN_CELLS, gridcov.config.THREADS
    try:
        gridcov.config.SPLIT_MIN_CELLS, gridcov.config.THREADS = 0, 1
        one = geodesic_voronoi(grid, sites, method="dijkstra")
        gridcov.config.THREADS = 2
        with mock.patch.object(halves, "split_keys", wraps=halves.split_keys) as split:
            two = geodesic_voronoi(grid, sites, method="dijkstra")
        assert split.call_count == 1
    finally:
        gridcov.config.SPLIT_MIN_CELLS, gridcov.config.THREADS = saved
    np.testing.assert_array_equal(one.labels, two.labels)
    np.testing.assert_array_equal(one.distance, two.distance)


def _queue_state(free, cells, limit, capacity):
    """Fixed-point (dist, labels) of a fresh dijkstra.grow from ``cells``, its buckets
    first ``capacity`` entries long."""
    from gridcov import halves
    from gridcov._kernels import dijkstra

    return halves.plain_state(free, cells, dijkstra.fixed_point_shift(int(free.sum())), limit, capacity)


@settings(max_examples=60, deadline=None)
@given(map_and_sites(max_side=40, max_sites=12), st.sampled_from([None, 0.9, 3.5]))
def test_queue_resumes_where_its_buckets_filled(case, radius):
    """With buckets of one entry the queue stops and is resumed after nearly every pop
    (its two live bucket lengths saved and restored): the same bits as with room to
    spare, with a cutoff too."""
    from gridcov._kernels import dijkstra

    free, cells, _ = case
    shift = dijkstra.fixed_point_shift(int(free.sum()))
    limit = dijkstra.UNREACHED if radius is None else dijkstra.cutoff(radius, 1.0, shift)
    roomy, cramped = _queue_state(free, cells, limit, 4096), _queue_state(free, cells, limit, 1)
    np.testing.assert_array_equal(roomy[0], cramped[0])
    np.testing.assert_array_equal(roomy[1], cramped[1])


@pytest.mark.parametrize("free, cells", [
    # (1, 2) is 2 orthogonal steps from site 1 (the diagonal would cut the obstacle's
    # corner) and from site 2
    ([[1, 1, 1, 1], [1, 1, 1, 0]], [[0, 0], [0, 3], [1, 0]]),
    # a tie met by a diagonal step
    ([[1, 1, 1], [1, 1, 1], [1, 1, 1], [1, 1, 1], [1, 1, 0]], [[0, 0], [4, 1], [0, 1]]),
])
@pytest.mark.parametrize("turn", range(8))
def test_tie_reached_first_from_the_higher_index(free, cells, turn):
    """A cell as far from two sites along paths of equal step counts, reached first from
    the higher index: the tie rule must still give it the lower one, as scipy's per-site
    distances say (cases found by search: in most maps the queue meets the lower index
    first, so random maps rarely test the rule). Each case is taken in the eight turns
    and mirrors of the square, so that the tie is met along every direction of step."""
    free, cells = np.array(free, bool), np.array(cells)
    index = np.arange(free.size).reshape(free.shape)   # where each cell goes

    def turned(a):
        return np.rot90(a.T if turn >= 4 else a, turn % 4)

    flat_cells = cells[:, 0] * free.shape[1] + cells[:, 1]
    free, index = turned(free), turned(index)
    cells = np.array([np.argwhere(index == i)[0] for i in flat_cells])
    grid = GridMap(free, resolution=1.0)
    part = geodesic_voronoi(grid, grid.cell_to_world(cells), method="dijkstra")
    _, best, labels, _ = oracle(free, cells, 1.0)
    np.testing.assert_allclose(part.distance, best, rtol=1e-12)
    np.testing.assert_array_equal(part.labels, labels)


def test_split_learns_toward_equal_halves():
    """After a split the map remembers a share of free cells for the top half that moves
    toward equal times; the cut follows it (and the result never depends on it)."""
    from gridcov.halves import cut_row, learn_balance, split_balance

    grid = GridMap(np.ones((200, 50), bool), resolution=0.1)
    cells = np.zeros((0, 2), dtype=int)
    assert abs(cut_row(grid, cells) - 100) <= 1
    learn_balance(grid, 100, [3.0, 1.0])     # the top half took three times as long
    assert split_balance(grid)["share"] < 0.5
    assert cut_row(grid, cells) < 100


# -- fast marching in two halves ------------------------------------------------------------
@pytest.fixture
def fmm_split():
    """Fast marching split on any map of 64 rows or more."""
    saved = gridcov.config.FMM_SPLIT_MIN_CELLS
    gridcov.config.FMM_SPLIT_MIN_CELLS = 0
    yield
    gridcov.config.FMM_SPLIT_MIN_CELLS = saved


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2 ** 31), n=st.integers(1, 10), order=st.sampled_from([1, 2]))
def test_fmm_split_same_on_one_core_and_two(seed, n, order):
    """The split march depends on the map and the sites, never on the cores."""
    rng = np.random.default_rng(seed)
    h, w = int(rng.integers(64, 100)), int(rng.integers(8, 70))
    free = rng.random((h, w)) < rng.uniform(0.6, 1.0)
    free[rng.integers(h), rng.integers(w)] = True
    grid = GridMap(free, resolution=0.1).largest_component()
    cells = np.argwhere(grid.free)
    sites = grid.cell_to_world(cells[rng.integers(0, len(cells), n)]) + rng.uniform(-0.04, 0.04, (n, 2))
    saved = (gridcov.config.FMM_SPLIT_MIN_CELLS, gridcov.config.THREADS)
    try:
        gridcov.config.FMM_SPLIT_MIN_CELLS = 0
        gridcov.config.THREADS = 1
        one = geodesic_voronoi(grid, sites, method="fmm", order=order, first_waypoints=True)
        gridcov.config.THREADS = 2
        two = geodesic_voronoi(grid, sites, method="fmm", order=order, first_waypoints=True)
    finally:
        gridcov.config.FMM_SPLIT_MIN_CELLS, gridcov.config.THREADS = saved
    np.testing.assert_array_equal(one.labels, two.labels)
    np.testing.assert_array_equal(one.distance, two.distance)
    np.testing.assert_array_equal(one._first_waypoint, two._first_waypoint)


def test_fmm_split_as_accurate_as_one_march(fmm_split):
    """On an empty map, against exact Euclidean distances: the split march's error is
    that of one march over the whole map, and the two differ on few cells, by little."""
    from gridcov._kernels.fmm_split import cut_row

    grid = GridMap(np.ones((240, 200), bool), resolution=0.1)
    rng = np.random.default_rng(5)
    sites = rng.uniform(0.5, [19.5, 23.5], (9, 2))
    site_rc = np.column_stack([(240 - 0.5) - sites[:, 1] / 0.1, sites[:, 0] / 0.1 - 0.5])
    assert 100 <= cut_row(grid.free, site_rc) <= 140
    split = geodesic_voronoi(grid, sites, method="fmm")
    gridcov.config.FMM_SPLIT_MIN_CELLS = 1 << 62
    whole = geodesic_voronoi(grid, sites, method="fmm")
    x, y = grid.cell_centres()
    xx, yy = np.meshgrid(x, y)
    exact = np.min([np.hypot(xx - sx, yy - sy) for sx, sy in sites], axis=0)
    far = exact > 10 * grid.resolution
    err_split = np.abs(split.distance[far] - exact[far]) / exact[far]
    err_whole = np.abs(whole.distance[far] - exact[far]) / exact[far]
    assert err_split.max() <= err_whole.max() * 1.02 and err_split.mean() <= err_whole.mean() * 1.02
    differ = split.distance != whole.distance
    assert 0 < differ.mean() < 0.1
    np.testing.assert_allclose(split.distance, whole.distance, rtol=0.01)
    assert (split.labels != whole.labels).mean() < 0.002


def test_fmm_split_reaches_across_the_wall_row(fmm_split):
    """A site on one side of the cut reaches the other side, around a wall with one
    door, as accurately as one march does (exact geodesics around the wall)."""
    free = np.ones((120, 150), bool)
    free[60, :] = False          # a wall across the middle with a door near the right
    free[60, 130:136] = True
    grid = GridMap(free, resolution=0.1)
    site = grid.cell_to_world([[20, 30]])[0]
    split = geodesic_voronoi(grid, [site], method="fmm")
    gridcov.config.FMM_SPLIT_MIN_CELLS = 1 << 62
    whole = geodesic_voronoi(grid, [site], method="fmm")
    rng = np.random.default_rng(2)
    below = np.argwhere(free[70:, :]) + [70, 0]
    cells = below[rng.choice(len(below), 150, replace=False)]
    walls = [(0.0, 13.0, 5.9, 6.0), (13.6, 15.0, 5.9, 6.0)]   # x0, x1, y0, y1 of the wall's pieces
    exact = geodesic_around_boxes(site, grid.cell_to_world(cells), walls)
    ours = np.abs(split.distance[cells[:, 0], cells[:, 1]] - exact) / exact
    theirs = np.abs(whole.distance[cells[:, 0], cells[:, 1]] - exact) / exact
    assert ours.max() <= 1.02 * theirs.max() + 1e-3 and np.median(ours) <= 1.02 * np.median(theirs) + 1e-4


@pytest.mark.parametrize("order", [1, 2])
@pytest.mark.parametrize("split", [False, True])
def test_fmm_first_reach_shortcut_gives_the_general_update(order, split, monkeypatch):
    """A cell first reached from one frozen neighbour is updated by a shortcut (one axis,
    no other neighbour read); a cutoff, even one far beyond the map, turns the shortcut
    off, so the general update's bits must be the shortcut's on every cell."""
    monkeypatch.setattr(gridcov.config, "FMM_SPLIT_MIN_CELLS", 0 if split else 1 << 62)
    grid = synthetic.office(12.0, 12.0, 0.05)
    sites = gridcov.start_positions(grid, 12, "random", seed=4)
    fast = geodesic_voronoi(grid, sites, method="fmm", order=order, first_waypoints=True)
    general = geodesic_voronoi(grid, sites, method="fmm", order=order, first_waypoints=True, radius=1e6)
    np.testing.assert_array_equal(fast.flat_labels, general.flat_labels)
    np.testing.assert_array_equal(fast.flat_distance, general.flat_distance)
    np.testing.assert_array_equal(fast.flat_first_waypoint, general.flat_first_waypoint)
