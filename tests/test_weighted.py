"""Weighted geodesic cells (power and multiplicative) against a brute-force oracle:
per-site scipy distance fields on the motion graph, then the weighted argmin."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.sparse.csgraph import dijkstra

import gridcov
from gridcov import GridMap, InputError, geodesic_voronoi

from conftest import MAPS
from naive import anyangle_oracle, motion_graph, polyline_is_free, taut_string_length
from test_properties import assert_same_partition, worlds

KINDS = ("power", "multiplicative")


def site_fields(grid, site_cells):
    """(N, H, W) metres from each site alone (scipy's Dijkstra)."""
    h, w = grid.shape
    return dijkstra(motion_graph(grid.free, grid.resolution),
                    indices=site_cells[:, 0] * w + site_cells[:, 1]).reshape(-1, h, w)


def oracle(fields, weights, kind):
    """Brute-force weighted labels (ties to the lowest index), and a mask of the cells
    whose best two keys are too close for two summation orders to agree on."""
    w = np.asarray(weights, float)[:, None, None]
    keys = fields ** 2 - w if kind == "power" else fields / w
    labels = np.argmin(keys, axis=0)
    best = np.take_along_axis(keys, labels[None], 0)[0]
    reachable = np.isfinite(best)
    labels = np.where(reachable, labels, -1)
    scale = np.nanmax(np.where(np.isfinite(keys), np.abs(keys), np.nan)) if reachable.any() else 1.0
    second = np.sort(keys, axis=0)[1] if len(keys) > 1 else np.full(best.shape, np.inf)
    with np.errstate(invalid="ignore"):    # inf - inf where only one site reaches
        ambiguous = reachable & np.isfinite(second) & (second - best <= 1e-9 * max(1.0, scale))
    return labels, ambiguous


def draw_weights(data, n, kind):
    if kind == "power":     # in cells^2: up to the squared size of the maps drawn
        values = st.floats(-150.0, 150.0, allow_nan=False) | st.sampled_from([0.0, 1.0, 2.0, 50.0])
    else:
        values = st.floats(0.2, 5.0, allow_nan=False) | st.sampled_from([0.5, 1.0, 2.0])
    return np.array(data.draw(st.lists(values, min_size=n, max_size=n)))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(st.data(), st.sampled_from(KINDS))
def test_dijkstra_weighted_cells_equal_the_brute_force_argmin(data, kind):
    grid, sites, site_cells = data.draw(worlds(max_side=16, max_sites=7))
    weights = draw_weights(data, len(sites), kind) * grid.resolution ** (2 if kind == "power" else 0)
    part = geodesic_voronoi(grid, sites, weights=weights, kind=kind, method="dijkstra")
    fields = site_fields(grid, site_cells)
    labels, ambiguous = oracle(fields, weights, kind)
    clear = ~ambiguous
    np.testing.assert_array_equal(part.labels[clear], labels[clear])
    # each cell's distance is its owner's, whoever of the near-tied owns it
    own = part.labels >= 0
    np.testing.assert_array_equal(own, labels >= 0)
    owner = np.take_along_axis(fields, np.where(own, part.labels, 0)[None], 0)[0]
    np.testing.assert_allclose(part.distance[own], owner[own], rtol=1e-12, atol=1e-12)
    assert np.isinf(part.distance[~own]).all()


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(st.data(), st.sampled_from(KINDS), st.sampled_from(["dijkstra", "fmm", "anyangle"]), st.booleans())
def test_equal_weights_give_the_plain_partition_bit_for_bit(data, kind, method, waypoints):
    grid, sites, _ = data.draw(worlds(max_side=14, max_sites=6))
    value = data.draw(st.sampled_from([0.5, 1.0, 3.0]))
    plain = geodesic_voronoi(grid, sites, method=method, first_waypoints=waypoints)
    weighted = geodesic_voronoi(grid, sites, method=method, first_waypoints=waypoints,
                                weights=np.full(len(sites), value), kind=kind)
    assert_same_partition(plain, weighted)
    if waypoints:
        assert plain.flat_first_waypoint.tobytes() == weighted.flat_first_waypoint.tobytes()
    assert weighted.weights is None and weighted.kind is None


@pytest.mark.parametrize("kind", KINDS)
def test_on_a_building_map(kind):
    grid = gridcov.load_map(MAPS / "office.yaml")
    sites = gridcov.start_positions(grid, 10, seed=4)
    rng = np.random.default_rng(7)
    weights = rng.uniform(0.0, 6.0, 10) if kind == "power" else rng.uniform(0.5, 2.0, 10)
    part = geodesic_voronoi(grid, sites, weights=weights, kind=kind, method="dijkstra")
    labels, ambiguous = oracle(site_fields(grid, part.site_cells), weights, kind)
    assert (part.labels[~ambiguous] == labels[~ambiguous]).all()
    assert np.array_equal(part.weights, weights) and part.kind == kind
    assert part.area.sum() == pytest.approx(grid.free_count * grid.cell_area)


def test_cells_that_a_front_blocked_by_the_first_arrival_would_get_wrong():
    """A corridor, sites at columns 2 and 20. Power, w = (400, 0): site 0 wins columns
    0..22, around site 1 itself, and site 1 the rest, which its paths reach only through
    site 0's cell. Multiplicative, w = (2, 1): site 0 wins 0..14 and 38..59 (ties at 14
    and 38 to the lower index), site 1 the piece between."""
    grid = GridMap(np.ones((3, 60), bool), 1.0)
    sites = grid.cell_to_world([[1, 2], [1, 20]])
    columns = np.arange(60)
    for kind, weights, zero in (("power", [400.0, 0.0], columns <= 22),
                                ("multiplicative", [2.0, 1.0], (columns <= 14) | (columns >= 38))):
        part = geodesic_voronoi(grid, sites, weights=weights, kind=kind, method="dijkstra")
        np.testing.assert_array_equal(part.labels[1], np.where(zero, 0, 1))
        np.testing.assert_array_equal(part.distance[1], np.abs(columns - np.where(zero, 2, 20)))
        labels, _ = oracle(site_fields(grid, part.site_cells), weights, kind)
        np.testing.assert_array_equal(part.labels, labels)


def test_a_power_front_goes_on_through_a_stronger_sites_cell_that_is_farther():
    """Corridor, sites J (col 2, w 900), K (col 20, w 500), M (col 40, w 0). J wins
    K's own cell, yet K wins 23..42, and 31..42 are nearer to M: a front of K that
    stopped where J wins (J being farther there, the rule does not let it) would leave
    them to M."""
    grid = GridMap(np.ones((3, 80), bool), 1.0)
    sites = grid.cell_to_world([[1, 2], [1, 20], [1, 40]])
    weights = [900.0, 500.0, 0.0]
    part = geodesic_voronoi(grid, sites, weights=weights, method="dijkstra")
    columns = np.arange(80)
    np.testing.assert_array_equal(part.labels[1], np.select([columns <= 22, columns <= 42], [0, 1], 2))
    labels, _ = oracle(site_fields(grid, part.site_cells), weights, "power")
    np.testing.assert_array_equal(part.labels, labels)


def test_a_site_can_lose_its_own_cell():
    grid = GridMap(np.ones((8, 8), bool), 1.0)
    sites = grid.cell_to_world([[4, 3], [4, 4]])
    part = geodesic_voronoi(grid, sites, weights=[0.0, 100.0], method="dijkstra")
    assert (part.labels[grid.free] == 1).all() and part.area[0] == 0
    assert np.isnan(part.centroids[0]).all()


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(st.data(), st.sampled_from(KINDS))
def test_first_waypoints_are_the_owners_own(data, kind):
    """A cell's first waypoint is the one a lone-site partition of its owner gives it."""
    grid, sites, _ = data.draw(worlds(max_side=12, max_sites=5))
    weights = draw_weights(data, len(sites), kind)
    part = geodesic_voronoi(grid, sites, weights=weights, kind=kind, first_waypoints=True, method="dijkstra")
    if part.weights is None:
        return
    for i in range(len(sites)):
        mine = part.labels == i
        if not mine.any():
            continue
        alone = geodesic_voronoi(grid, sites[i:i + 1], first_waypoints=True, method="dijkstra")
        ours = part.flat_first_waypoint.reshape(2, *[s + 2 for s in grid.shape])[:, 1:-1, 1:-1]
        theirs = alone.flat_first_waypoint.reshape(2, *[s + 2 for s in grid.shape])[:, 1:-1, 1:-1]
        np.testing.assert_array_equal(ours[:, mine], theirs[:, mine])
        np.testing.assert_array_equal(part.distance[mine], alone.distance[mine])


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("order", [1, 2])
def test_fast_marching_cells_are_the_argmin_of_lone_marches(kind, order):
    grid = gridcov.synthetic.office(resolution=0.2)
    sites = gridcov.start_positions(grid, 6, seed=1)
    weights = [0.0, 2.0, 5.0, 1.0, 0.5, 3.0] if kind == "power" else [1.0, 1.5, 0.7, 2.0, 1.0, 1.2]
    part = geodesic_voronoi(grid, sites, method="fmm", order=order, weights=weights, kind=kind)
    fields = np.array([geodesic_voronoi(grid, sites[i:i + 1], method="fmm", order=order).distance
                       for i in range(6)])
    w = np.array(weights)[:, None, None]
    keys = fields ** 2 - w if kind == "power" else fields / w
    expected = np.where(np.isfinite(keys.min(0)), np.argmin(keys, axis=0), -1)
    np.testing.assert_array_equal(part.labels, expected)
    own = expected >= 0
    np.testing.assert_array_equal(part.distance[own], np.take_along_axis(fields, expected[None].clip(0), 0)[0][own])


def test_fast_marching_cells_agree_with_scikit_fmm():
    """An independent eikonal solver: scikit-fmm's travel times per site, then the argmin;
    labels agree except within the solvers' difference of the boundaries."""
    skfmm = pytest.importorskip("skfmm")
    grid = gridcov.synthetic.office(resolution=0.1)
    sites = gridcov.start_positions(grid, 5, seed=2)
    weights = np.array([1.0, 1.6, 0.8, 1.2, 1.0])
    part = geodesic_voronoi(grid, sites, method="fmm", weights=weights, kind="multiplicative")
    rc = grid.world_to_grid(sites)
    rows, cols = np.indices(grid.shape)
    fields = []
    for r, c in rc:
        phi = np.ma.MaskedArray(np.hypot(rows - r, cols - c) - 0.5, mask=~grid.free)
        fields.append(np.ma.filled(skfmm.distance(phi, dx=1.0, order=2), np.inf) * grid.resolution)
    keys = np.array(fields) / weights[:, None, None]
    ranked = np.sort(keys, axis=0)
    expected = np.argmin(keys, axis=0)
    with np.errstate(invalid="ignore"):
        clear = grid.free & (ranked[1] - ranked[0] > 0.02 * ranked[0] + grid.resolution)
    assert (part.labels[clear] == expected[clear]).all()
    assert clear.sum() > 0.8 * grid.free_count


@pytest.mark.parametrize("weights, kind, message", [
    ([1.0, np.nan, 2.0], "power", r"^weights: expected finite numbers, got nan at index 1$"),
    ([1.0, 2.0], "power", r"^weights: expected 3 numbers \(one per site\), got "),
    ([[1.0, 2.0, 3.0]], "power", r"^weights: expected 3 numbers \(one per site\), got "),
    ([1.0, -1.0, 2.0], "multiplicative", r"^weights: expected numbers > 0 for kind=\"multiplicative\", "
                                         r"got -1 at index 1$"),
    ([1.0, 0.0, 2.0], "multiplicative", r"^weights: expected numbers > 0"),
    (["a", "b", "c"], "power", r"^weights: expected 3 numbers"),
    ([1.0, np.inf, 2.0], "multiplicative", r"^weights: expected finite numbers, got inf at index 1$"),
    ([1.0, 2.0, 3.0], "additive", r"^kind: expected one of"),
])
def test_bad_weights_are_answered_in_one_line(weights, kind, message):
    grid = GridMap(np.ones((6, 6), bool), 1.0)
    sites = grid.cell_to_world([[1, 1], [4, 4], [1, 4]])
    with pytest.raises(InputError, match=message) as info:
        geodesic_voronoi(grid, sites, weights=weights, kind=kind, method="dijkstra")
    assert "\n" not in str(info.value)


def test_weights_are_not_modified_and_power_weights_may_be_negative():
    grid = GridMap(np.ones((6, 6), bool), 1.0)
    sites = grid.cell_to_world([[1, 1], [4, 4]])
    weights = np.array([-3.0, 2.0])
    weights.setflags(write=False)
    part = geodesic_voronoi(grid, sites, weights=weights, method="dijkstra")
    assert part.weights is not weights and np.array_equal(part.weights, [-3.0, 2.0])
    assert part.area[1] > part.area[0]


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(st.data(), st.sampled_from(KINDS))
def test_any_angle_weighted_cells_equal_the_exact_oracles_argmin(data, kind):
    """Per-site exact fields from the visibility-graph oracle (tests/naive.py), then the
    weighted argmin: the any-angle engine's weighted cells and owners' distances."""
    grid, sites, _ = data.draw(worlds(max_side=12, max_sites=5))
    weights = draw_weights(data, len(sites), kind) * grid.resolution ** (2 if kind == "power" else 0)
    part = geodesic_voronoi(grid, sites, method="anyangle", weights=weights, kind=kind)
    rc = grid.world_to_grid(sites)
    fields = np.stack([anyangle_oracle(grid.free, rc[i:i + 1])[0] for i in range(len(sites))]) * grid.resolution
    labels, ambiguous = oracle(fields, weights, kind)
    np.testing.assert_array_equal(part.labels[~ambiguous], labels[~ambiguous])
    own = part.labels >= 0
    np.testing.assert_array_equal(own, labels >= 0)
    owner = np.take_along_axis(fields, np.where(own, part.labels, 0)[None], 0)[0]
    np.testing.assert_allclose(part.distance[own], owner[own], rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("kind, weights", [("power", [0.0, 30.0, 0.0, -20.0]),
                                           ("multiplicative", [1.0, 2.2, 0.6, 1.0])])
def test_any_angle_weighted_robots_walk_exact_paths_beyond_their_cells(kind, weights):
    """Each robot keeps its lone flood's taut paths: a walk to a goal is free, within the
    budget, and when the goal is reached as long as the oracle's shortest path."""
    grid = gridcov.synthetic.office(resolution=0.25)
    team = gridcov.Coverage(grid, gridcov.start_positions(grid, 4, seed=5), method="anyangle",
                            max_speed=1.5, weights=weights, kind=kind)
    reached = 0
    for step in team.iter_steps(6):
        assert step.partition.pivots is not None
        for i, path in enumerate(step.paths):
            length = np.hypot(*np.diff(path, axis=0).T).sum()
            assert polyline_is_free(grid, path) and length <= 1.5 + 1e-9
            if np.array_equal(path[-1], step.goals[i]) and len(path) > 1:
                want = taut_string_length(grid.free, grid.resolution, grid.origin, path[0], path[-1])
                assert length == pytest.approx(want, rel=1e-9, abs=1e-9)
                reached += 1
    assert reached > 0


@pytest.mark.timeout(240)
def test_any_angle_weighted_cells_on_a_map_of_several_row_chunks(monkeypatch):
    """The any-angle engine spreads its own passes over the worker threads: weighted sites
    run one after another, never from the workers (where they waited on themselves)."""
    monkeypatch.setattr(gridcov.config, "THREADS", 2)
    grid = gridcov.synthetic.office(resolution=0.04)
    assert grid.shape[0] > gridcov.config.REDUCTION_CHUNK_ROWS        # several row chunks
    sites = gridcov.start_positions(grid, 3, seed=4)
    weights = [0.0, 8.0, -3.0]
    part = geodesic_voronoi(grid, sites, method="anyangle", weights=weights)
    fields = np.stack([geodesic_voronoi(grid, sites[i:i + 1], method="anyangle").distance for i in range(3)])
    labels, ambiguous = oracle(fields, weights, "power")
    np.testing.assert_array_equal(part.labels[~ambiguous], labels[~ambiguous])
