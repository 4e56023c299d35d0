"""The any-angle engine against its independent oracle (tests/naive.py: the visibility graph
of the convex corners), analytic cases, symmetry, determinism and bad input."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import gridcov
from gridcov import GridMap, InputError, geodesic_voronoi
from gridcov import anyangle
from gridcov._kernels import anyangle_grid as counters

from conftest import MAPS
from naive import anyangle_oracle, convex_corners, segment_free, segment_is_free


def sites_world(grid, rc):
    """World points of continuous grid coordinates (row, col), cell centres at integers."""
    return grid.grid_to_world(np.asarray(rc, float))


def per_site_oracle(free, rc):
    """(N, H, W) exact distances in cells from each site alone."""
    return np.stack([anyangle_oracle(free, rc[i:i + 1])[0] for i in range(len(rc))])


def labels_where_unique(per_site, margin=1e-6):
    """The exact nearest site, and where it is unique by a relative margin."""
    best = per_site.min(axis=0)
    order = np.sort(per_site, axis=0)
    second = order[1] if len(per_site) > 1 else np.full(best.shape, np.inf)
    finite = np.isfinite(best)
    unique = finite & (second > best * (1 + margin) + 1e-12)
    return np.argmin(per_site, axis=0), unique


@st.composite
def maps_and_sites(draw, max_side=16, max_sites=5):
    h = draw(st.integers(1, max_side))
    w = draw(st.integers(1, max_side))
    rng = np.random.default_rng(draw(st.integers(0, 2 ** 31)))
    free = rng.random((h, w)) < draw(st.floats(0.3, 1.0))
    if not free.any():
        free[rng.integers(h), rng.integers(w)] = True
    cells = np.argwhere(free)
    k = draw(st.integers(1, max_sites))
    chosen = cells[rng.integers(0, len(cells), k)]
    # anywhere in the cell, at its centre, or on its edges and corners (the degenerate
    # lines of sight a grid is full of)
    kind = draw(st.sampled_from(["anywhere", "centre", "lattice"]))
    if kind == "anywhere":
        offsets = rng.uniform(-0.5, 0.5, (k, 2))
    elif kind == "centre":
        offsets = np.zeros((k, 2))
    else:
        offsets = rng.choice([-0.5, 0.0, 0.5], (k, 2))
    rc = chosen + offsets
    # a site on its cell's lower or right edge belongs, by the floor rule, to the cell
    # beyond: keep only those whose own cell is free
    grid = GridMap(free, resolution=0.1, origin=(1.0, -2.0))
    own = grid.world_to_cell(sites_world(grid, rc))
    inside = grid.contains(own)
    keep = np.zeros(k, bool)
    keep[inside] = free[own[inside, 0], own[inside, 1]]
    if not keep.any():
        rc, keep = chosen.astype(float), np.ones(k, bool)
    return free, rc[keep]


@settings(max_examples=120, deadline=None)
@given(maps_and_sites())
def test_matches_the_exact_oracle(case):
    free, rc = case
    grid = GridMap(free, resolution=0.1, origin=(1.0, -2.0))
    part = geodesic_voronoi(grid, sites_world(grid, rc), method="anyangle")
    per_site = per_site_oracle(free, rc) * 0.1
    best = per_site.min(axis=0)
    finite = np.isfinite(best)
    np.testing.assert_array_equal(np.isfinite(part.distance), finite)
    np.testing.assert_array_equal(part.labels >= 0, finite)
    np.testing.assert_allclose(part.distance[finite], best[finite], rtol=1e-9, atol=1e-12)
    exact, unique = labels_where_unique(per_site)
    np.testing.assert_array_equal(part.labels[unique], exact[unique])


def test_multi_source_oracle_agrees_with_per_site_oracle():
    """The oracle's own multi-source labels against its single-site runs."""
    rng = np.random.default_rng(3)
    free = rng.random((14, 17)) < 0.75
    rc = np.argwhere(free)[[0, 40, 90, 120]] + [[0.3, -0.2], [0, 0], [0.5, 0.5], [-0.1, 0.4]]
    dist, labels = anyangle_oracle(free, rc)
    per_site = per_site_oracle(free, rc)
    np.testing.assert_allclose(dist, per_site.min(axis=0), rtol=1e-12)
    exact, unique = labels_where_unique(per_site)
    np.testing.assert_array_equal(labels[unique], exact[unique])


def test_two_exact_segment_tests_agree():
    """The oracle's visibility test against the one the motion tests use (written apart)."""
    rng = np.random.default_rng(11)
    for _ in range(30):
        free = rng.random((9, 11)) < 0.7
        occ = np.pad(~free, 1, constant_values=True)
        grid = GridMap(free, resolution=1.0)
        for _ in range(40):
            # lattice points (corners, centres, edge midpoints) and arbitrary ones
            a, b = (rng.integers(0, 23, 2) / 2.0 if rng.random() < 0.7 else rng.uniform(0, 11, 2) for _ in range(2))
            a[0], b[0] = min(a[0], 9.0), min(b[0], 9.0)
            wa = np.array([a[1], 9.0 - a[0]])     # vertex (y down, x) to world (x, y up)
            wb = np.array([b[1], 9.0 - b[0]])
            if np.allclose(a, b):
                continue
            assert segment_free(occ, a[0], a[1], b[0], b[1]) == segment_is_free(free, 1.0, (0.0, 0.0), wa, wb)


# -- analytic cases ---------------------------------------------------------------------------

def test_convex_room_is_euclidean_to_rounding():
    free = np.ones((37, 53), bool)
    grid = GridMap(free, resolution=0.05)
    rc = np.array([[3.2, 7.9], [30.0, 40.0], [18.5, 26.5], [20.0, -0.5]])   # the last on the map edge
    part = geodesic_voronoi(grid, sites_world(grid, rc), method="anyangle")
    r, c = np.mgrid[0:37, 0:53]
    d = np.stack([np.hypot(r - y, c - x) for y, x in rc]) * 0.05
    np.testing.assert_allclose(part.distance, d.min(axis=0), rtol=1e-13, atol=1e-15)
    exact, unique = labels_where_unique(d)
    np.testing.assert_array_equal(part.labels[unique], exact[unique])


def _via(free, s, q, corners):
    """Length of the shortest path from s to q (cell coordinates) that bends only at the
    given corners: the few a wall, a door or a bend offers. Each leg is checked with the
    oracle's exact segment test."""
    occ = np.pad(~free, 1, constant_values=True)
    nodes = [tuple(s), *corners, tuple(q)]

    def sees(a, b):
        return segment_free(occ, a[0] + 0.5, a[1] + 0.5, b[0] + 0.5, b[1] + 0.5)

    best = {0: 0.0}
    todo = [0]
    while todo:          # a handful of nodes: relax until nothing improves
        i = todo.pop()
        for j in range(1, len(nodes)):
            d = best[i] + math.dist(nodes[i], nodes[j])
            if d < best.get(j, math.inf) - 1e-12 and sees(nodes[i], nodes[j]):
                best[j] = d
                todo.append(j)
    return best.get(len(nodes) - 1, math.inf)


def _assert_lengths_via(part, free, s, rows, cols, corners, resolution=1.0):
    """Every cell of ``rows`` x ``cols`` lies at the length ``_via`` the corners, in metres."""
    for r in rows:
        for c in cols:
            assert part.distance[r, c] == pytest.approx(_via(free, s, (r, c), corners) * resolution, rel=1e-12)


def test_wall_with_a_gap():
    """A wall across a room with a 3-cell gap: below the wall every cell is reached straight
    through the gap or around its corners."""
    free = np.ones((21, 25), bool)
    free[10, :] = False
    free[10, 11:14] = True
    grid = GridMap(free, resolution=1.0)
    s = (3.3, 5.6)
    part = geodesic_voronoi(grid, sites_world(grid, [s]), method="anyangle")
    corners = [(9.5, 10.5), (10.5, 10.5), (9.5, 13.5), (10.5, 13.5)]
    _assert_lengths_via(part, free, s, range(11, 21), range(25), corners)
    # some cells below are seen through the gap, most are not
    straight = np.isclose(part.distance[11:], np.hypot(*(np.mgrid[11:21, 0:25] - np.array(s)[:, None, None])))
    assert 0 < straight.sum() < 100


def test_l_shaped_corridor():
    """A corridor turning a corner: beyond the bend, the path wraps the inner corner."""
    free = np.zeros((30, 30), bool)
    free[0:6, 0:30] = True      # the top arm, 6 cells high
    free[0:30, 24:30] = True    # the right arm, 6 cells wide
    grid = GridMap(free, resolution=0.1)
    s = (2.0, 1.0)
    part = geodesic_voronoi(grid, sites_world(grid, [s]), method="anyangle")
    inner = (5.5, 23.5)          # the inner corner of the bend
    _assert_lengths_via(part, free, s, range(6, 30), range(24, 30), [inner], 0.1)
    assert part.distance[29, 24] == pytest.approx((math.dist(s, inner) + math.dist(inner, (29, 24))) * 0.1)


def test_one_cell_door():
    """A wall with a door one cell wide: beyond it every cell is reached straight through
    the door or around its jambs (one, or one on each side)."""
    free = np.ones((19, 19), bool)
    free[9, :] = False
    free[9, 9] = True
    grid = GridMap(free, resolution=1.0)
    s = (2.0, 3.0)
    part = geodesic_voronoi(grid, sites_world(grid, [s]), method="anyangle")
    jambs = [(8.5, 8.5), (8.5, 9.5), (9.5, 8.5), (9.5, 9.5)]
    _assert_lengths_via(part, free, s, range(10, 19), range(19), jambs)
    assert part.distance[18, 18] > math.dist(s, (18, 18))       # the door is off the line


def test_site_exactly_on_a_corners_line_of_sight():
    """Cell centres exactly on the ray from the site past an obstacle corner are seen (the
    ray only touches the corner); cells just behind it are reached around the corner."""
    free = np.ones((12, 16), bool)
    free[3:6, 4:8] = False                    # a block whose top-right corner is (2.5, 7.5)
    grid = GridMap(free, resolution=1.0)
    s = (0.0, 5.0)                            # the ray s -> (2.5, 7.5) goes on through (5, 10), (10, 15)
    part = geodesic_voronoi(grid, sites_world(grid, [s]), method="anyangle")
    for q in ((5, 10), (10, 15)):
        assert part.distance[q] == pytest.approx(math.dist(s, q), rel=1e-14)
    corner = (2.5, 7.5)
    behind = (5, 9)                           # just inside the block's shadow
    assert part.distance[behind] == pytest.approx(math.dist(s, corner) + math.dist(corner, behind), rel=1e-14)
    assert part.distance[behind] > math.dist(s, behind) + 0.01


def test_no_squeezing_between_diagonal_obstacles():
    """Two occupied cells meeting only at a corner close the way through that corner."""
    free = np.ones((7, 7), bool)
    free[2, 3] = free[3, 2] = False           # they meet at vertex (3, 3) = point (2.5, 2.5)
    free[1:3, 4] = False
    free[4, 1:3] = False                      # walls so that only the pinch would be straight
    grid = GridMap(free, resolution=1.0)
    part = geodesic_voronoi(grid, sites_world(grid, [(2.0, 2.0)]), method="anyangle")
    want = anyangle_oracle(free, np.array([[2.0, 2.0]]))[0]
    np.testing.assert_allclose(part.distance[free], want[free], rtol=1e-12)
    assert part.distance[3, 3] > math.sqrt(2) + 0.5      # not straight through the pinch


def test_first_waypoint_is_the_first_corner_of_the_path():
    rng = np.random.default_rng(5)
    free = rng.random((18, 22)) < 0.8
    free[9, 11] = True
    grid = GridMap(free, resolution=1.0)
    s = np.array([9.2, 10.9])
    part = geodesic_voronoi(grid, sites_world(grid, [s]), method="anyangle", first_waypoints=True)
    flat = part.flat_first_waypoint
    occ = np.pad(~free, 1, constant_values=True)
    dist, _ = anyangle_oracle(free, s[None])
    w = free.shape[1] + 2
    for r, c in np.argwhere(np.isfinite(dist)):
        p = (r + 1) * w + c + 1
        wr, wc = flat[0, p], flat[1, p]
        sees = segment_free(occ, s[0] + 0.5, s[1] + 0.5, r + 0.5, c + 0.5)
        if sees:
            assert (wr, wc) == (r, c)
        else:
            # a convex corner the site sees, from which the rest of the path is exact
            assert (wr + 0.5) % 1 == 0 and (wc + 0.5) % 1 == 0
            assert segment_free(occ, s[0] + 0.5, s[1] + 0.5, wr + 0.5, wc + 0.5)
            assert math.dist(s, (wr, wc)) < dist[r, c]


# -- symmetry, determinism, bad input ------------------------------------------------------

@pytest.mark.parametrize("flip", ["updown", "leftright", "transpose"])
def test_symmetric_under_flips_and_transposes(flip):
    rng = np.random.default_rng(8)
    free = rng.random((23, 31)) < 0.78
    cells = np.argwhere(free)[[5, 200, 400, 555]]
    rc = cells + rng.uniform(-0.5, 0.5, (4, 2))
    h, w = free.shape
    if flip == "updown":
        free2, rc2 = free[::-1], np.column_stack([h - 1 - rc[:, 0], rc[:, 1]])
        back = lambda a: a[::-1]                        # noqa: E731
    elif flip == "leftright":
        free2, rc2 = free[:, ::-1], np.column_stack([rc[:, 0], w - 1 - rc[:, 1]])
        back = lambda a: a[:, ::-1]                     # noqa: E731
    else:
        free2, rc2 = free.T, rc[:, ::-1]
        back = lambda a: a.T                            # noqa: E731
    g1, g2 = GridMap(free), GridMap(np.ascontiguousarray(free2))
    p1 = geodesic_voronoi(g1, sites_world(g1, rc), method="anyangle")
    p2 = geodesic_voronoi(g2, sites_world(g2, rc2), method="anyangle")
    fin = np.isfinite(p1.distance)
    np.testing.assert_array_equal(back(np.isfinite(p2.distance)), fin)
    np.testing.assert_allclose(back(p2.distance)[fin], p1.distance[fin], rtol=1e-12)
    # labels agree wherever the nearest site is unique by a margin (the engine's own
    # single-site fields give the margin)
    alone = np.stack([geodesic_voronoi(g1, sites_world(g1, rc[i:i + 1]), method="anyangle").distance
                      for i in range(len(rc))])
    _, unique = labels_where_unique(alone)
    np.testing.assert_array_equal(back(p2.labels)[unique], p1.labels[unique])


def test_deterministic_and_the_same_on_two_cores_as_on_one():
    grid = gridcov.load_map(MAPS / "movingai" / "den001d.map")
    sites = gridcov.start_positions(grid.largest_component(), 9, "random", seed=4)
    runs = [anyangle.run(grid, sites, True, split=split) for split in (False, True, True, False)]
    for lab, dist, wp, taut in runs[1:]:
        np.testing.assert_array_equal(lab, runs[0][0])
        np.testing.assert_array_equal(dist, runs[0][1])
        np.testing.assert_array_equal(wp, runs[0][2])
        np.testing.assert_array_equal(taut.pivot, runs[0][3].pivot)
    part = geodesic_voronoi(grid, sites, method="anyangle")
    np.testing.assert_array_equal(part.flat_distance, runs[0][1])


def test_bad_method_names_the_choices():
    grid = GridMap(np.ones((4, 4), bool))
    with pytest.raises(InputError, match="anyangle"):
        geodesic_voronoi(grid, [[0.1, 0.1]], method="any-angle")


def test_unreachable_cells_and_obstacles():
    free = np.ones((6, 9), bool)
    free[:, 4] = False                          # two rooms, one site
    grid = GridMap(free, resolution=0.5)
    part = geodesic_voronoi(grid, sites_world(grid, [[2.0, 1.0]]), method="anyangle")
    assert (part.labels[:, 5:] == -1).all() and np.isinf(part.distance[:, 5:]).all()
    assert (part.labels[:, 4] == -1).all() and np.isinf(part.distance[:, 4]).all()
    assert (part.labels[:, :4] == 0).all()
    assert part.unreachable_cells == 24


# -- bundled maps -------------------------------------------------------------------------

@pytest.mark.parametrize("name, n_sites", [("movingai/den001d.map", 6), ("maze.yaml", 4), ("office.yaml", 8)])
def test_bundled_maps_against_the_oracle(name, n_sites):
    """Every cell of three bundled maps: the engine's distances are the oracle's to
    rounding, beyond 2 cells of a site and near it alike."""
    grid = gridcov.load_map(MAPS / name).largest_component()
    sites = gridcov.start_positions(grid, n_sites, "random", seed=2)
    part = geodesic_voronoi(grid, sites, method="anyangle")
    rc = grid.world_to_grid(sites)
    dijkstra_part = geodesic_voronoi(grid, sites)
    upper = dijkstra_part.distance / grid.resolution + 1.5        # any path bounds the oracle
    want, labels = anyangle_oracle(grid.free, rc, upper=upper)
    want = want * grid.resolution
    fin = np.isfinite(want)
    np.testing.assert_array_equal(np.isfinite(part.distance), fin)
    rel = np.abs(part.distance[fin] - want[fin]) / want[fin].clip(1e-300)
    assert rel.max() < 1e-9


def test_a_pivot_whose_cell_passes_beside_square_centres():
    """Found by search: with a pruning margin of 0.3 cells instead of two half-diagonals,
    a pivot is dropped from a square its region crosses without covering the centre, and
    cells beyond get a too-long path."""
    rows = [".#.##....##.##",
            "##...##...####",
            "....#.....#.##",
            "##...##...####",
            ".#.##....##.##"]
    free = np.array([[ch == "." for ch in row] for row in rows])
    rc = np.array([[3.3049310244496217, 8.960123366210102], [4.04576654851113, 6.817672729505315],
                   [-0.1491168242603801, 1.7874011358194202], [2.28115886976015, 3.370405058463265]])
    grid = GridMap(free, resolution=1.0)
    part = geodesic_voronoi(grid, sites_world(grid, rc), method="anyangle")
    want, _ = anyangle_oracle(free, rc)
    fin = np.isfinite(want)
    np.testing.assert_allclose(part.distance[fin], want[fin], rtol=1e-12)


def test_rays_grazing_a_vertex_are_never_lost():
    """Found on a 1024 x 1024 map: seen from a site at a fractional position, a vertex's
    direction was rounded differently by the two squares beside it, and a ray within a
    rounding error of the vertex fell out of both: two open cells went unreached. Every
    square now computes a vertex's direction by one subtraction (integer - site)."""
    side = 1024
    free = np.ones((side, side), bool)
    free[side // 3, : side - side // 5] = False
    free[2 * side // 3, side // 5:] = False
    grid = GridMap(free, 0.05)
    sites = [[0.5 * side * 0.05, 0.9 * side * 0.05], [0.1 * side * 0.05, 0.1 * side * 0.05]]
    part = geodesic_voronoi(grid, sites, method="anyangle")
    assert (part.labels[free] >= 0).all()
    cells = np.array([[994, 731], [1021, 964]])           # the two that were lost
    want, _ = anyangle_oracle(free, grid.world_to_grid(sites), targets=cells)
    np.testing.assert_allclose(part.distance[cells[:, 0], cells[:, 1]], want * 0.05, rtol=1e-12)


# -- the queue: finding the bundle that waits for a square ----------------------------------

def flood_counts(grid, sites, split=False):
    stats = np.zeros(counters.N_STATS, dtype=np.int64)
    lab, dist, _, taut = anyangle.run(grid, sites, False, stats, split=split)
    return lab, dist, taut.pivot, stats


def test_waiting_bundles_are_found_where_fronts_meet():
    """A square reached by one pivot through two edges gets one bundle, also where other
    pivots' bundles wait for it too (found through the bucket's table): about one
    bundle per free cell, on a map where 40 fronts meet."""
    grid = gridcov.load_map(MAPS / "office.yaml").largest_component()
    sites = gridcov.start_positions(grid, 40, "random", seed=3)
    _, _, _, stats = flood_counts(grid, sites)
    assert stats[counters.STAT_POPPED] < 1.1 * grid.free_count, stats


def test_tables_that_grow_find_the_same_bundles(monkeypatch):
    """Tables that start tiny and grow many times mid-flood (rebuilt from the queue) find
    every waiting bundle the big ones find: the same counts, the same result."""
    grid = gridcov.load_map(MAPS / "office.yaml").largest_component()
    sites = gridcov.start_positions(grid, 40, "random", seed=3)
    for split in (False, True):
        want = flood_counts(grid, sites, split)
        with monkeypatch.context() as m:
            m.setattr(anyangle.queue, "table_size", lambda capacity: 128)
            got = flood_counts(grid, sites, split)
        for a, b in zip(got, want):
            np.testing.assert_array_equal(a, b)


@settings(max_examples=60, deadline=None)
@given(maps_and_sites(max_side=24), st.integers(1, 5))
def test_corners_and_flags_are_found_in_any_row_chunks(case, chunk_rows):
    """The one pass that sets the cells up, on row chunks of any size (the boundaries fall
    between a cell's top and bottom vertex rows): its corners are the oracle's, in raster
    order, and every distance is the same as on one chunk."""
    free, rc = case
    grid = GridMap(free, resolution=0.1, origin=(1.0, -2.0))
    sites = sites_world(grid, rc)
    whole = anyangle.solve(grid, sites)
    with pytest.MonkeyPatch.context() as m:
        m.setattr(gridcov.config, "REDUCTION_CHUNK_ROWS", chunk_rows)
        # a map of its own, whose layout is made on these chunks (the first one's is kept)
        chunked = anyangle.solve(GridMap(free, resolution=0.1, origin=(1.0, -2.0)), sites)
    corners = np.column_stack([chunked.pivots.py[len(rc):], chunked.pivots.px[len(rc):]])
    np.testing.assert_array_equal(corners, convex_corners(free))
    np.testing.assert_array_equal(chunked.distance, whole.distance)
    np.testing.assert_array_equal(chunked.labels, whole.labels)


@settings(max_examples=80, deadline=None)
@given(maps_and_sites(max_side=28, max_sites=9))
def test_two_halves_and_their_fix_ups_give_the_one_core_result(case):
    """The split flood (both halves, both halves again on what the cut broke, one fix-up
    of what crosses back and of the corners on the cut line) is the one-core flood to the
    bit: distances, labels, pivots."""
    free, rc = case
    grid = GridMap(free, resolution=0.1, origin=(1.0, -2.0))
    sites = sites_world(grid, rc)
    one = anyangle.run(grid, sites, True, split=False)
    two = anyangle.run(grid, sites, True, split=True)
    for a, b in zip(one[:3], two[:3]):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(one[3].pivot, two[3].pivot)


def test_a_site_on_an_obstacle_edge_is_in_free_space():
    """Exact paths run along obstacle edges, so a robot may stop on one (it did on
    Willow, gridcov run --method anyangle, step 2): the any-angle engine takes the free
    cell beside it, while Dijkstra keeps its rule (a point on a shared edge is in the
    cell above it: here the wall)."""
    free = np.ones((14, 18), bool)
    free[3:12, 8] = False
    free[6, 2:6] = False
    grid = GridMap(free, resolution=0.125)        # edges exact in binary
    on_edge = grid.cell_to_world([[6, 3]])[0] - [0.0, 0.0625]    # bottom edge of wall cell (6, 3)
    assert grid.world_to_cell([on_edge]).tolist() == [[6, 3]] and not grid.free[6, 3]
    part = geodesic_voronoi(grid, [on_edge, (1.5, 1.2)], method="anyangle")
    assert part.site_cells[0].tolist() == [7, 3] and grid.free[7, 3]
    assert np.array_equal(part.sites[0], on_edge)       # not moved
    with pytest.raises(gridcov.SiteError, match="lies on an obstacle"):
        geodesic_voronoi(grid, grid.cell_to_world([[6, 3]]), method="anyangle")   # inside the wall: still an error
    with pytest.raises(gridcov.SiteError, match="lies on an obstacle"):
        geodesic_voronoi(grid, [on_edge], method="dijkstra")


def test_a_maps_layout_is_made_once_and_never_written():
    """The flags and corners kept with a map (made at its first flood) are the same after
    floods that mark squares where fronts meet and squares holding probes, and a second
    flood on the map gives the first one's bits and counts."""
    grid = gridcov.load_map(MAPS / "office.yaml").largest_component()
    sites = gridcov.start_positions(grid, 40, "random", seed=3)
    first = flood_counts(grid, sites)
    made = anyangle.layout(grid)
    kept = made.flags.copy()
    flood_counts(grid, sites, split=True)
    anyangle.taut_paths(grid, sites[0], sites[1:])
    again = flood_counts(grid, sites)
    assert anyangle.layout(grid) is made
    np.testing.assert_array_equal(made.flags, kept)
    assert not np.any(kept & (counters.CROWDED | counters.PROBE))
    for a, b in zip(again, first):
        np.testing.assert_array_equal(a, b)


def test_the_arrays_a_flood_writes_as_it_goes_share_no_cache_line():
    """Bucket, table and corner-list lengths, cursor, counters and the pivots' values of
    each flood (both halves of a split map run at once) each lie on 128 bytes of their
    own: two threads writing one line slow each other down at every write."""
    grid = gridcov.load_map(MAPS / "office.yaml").largest_component()
    sites = gridcov.start_positions(grid, 12, "random", seed=1)
    kernel = anyangle.anyangle.flood
    written = []

    def spy(*args):
        # D, plab, parent, pstate, first, blen, tlen, clen, cursor, stats, nsaved
        written.extend(args[i] for i in (8, 9, 10, 11, 12, 14, 17, 19, 20, 22, 29))
        return kernel(*args)

    with pytest.MonkeyPatch.context() as m:
        m.setattr(anyangle.anyangle, "flood", spy)
        anyangle.run(grid, sites, False, split=True)
    assert len(written) >= 5 * 11
    for a in written:
        start, end = a.ctypes.data, a.ctypes.data + a.nbytes
        base = a.base if isinstance(a.base, np.ndarray) else a
        assert start % anyangle.LINE == 0
        assert base.ctypes.data <= start - anyangle.LINE and end + anyangle.LINE <= base.ctypes.data + base.nbytes
