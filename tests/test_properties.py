"""Property-based tests of the public API on random and degenerate maps.

Maps include a single cell, a single row or column, all obstacles, a checkerboard whose
free cells touch only at corners (so each is its own component: no corner cutting),
many one-cell components, and random fills. Partitions are held against scipy's
csgraph Dijkstra on the motion graph (tests/naive.py); the controller against its
contracts. A last group feeds garbage to every public entry point: only
``GridcovError`` subclasses may escape, and no warning.
"""

from __future__ import annotations

import math
import tempfile
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from scipy.sparse.csgraph import connected_components, dijkstra

import gridcov
from gridcov import Coverage, GridcovError, GridMap, SiteError, geodesic_voronoi, lloyd

from conftest import MAPS
from naive import motion_graph

MAP_KINDS = ("random", "one_cell", "row", "column", "all_obstacles", "checkerboard",
             "tiny_components", "all_free", "one_wide_corridors")


@st.composite
def free_masks(draw, max_side=14, kinds=MAP_KINDS):
    kind = draw(st.sampled_from(kinds))
    rng = np.random.default_rng(draw(st.integers(0, 2 ** 32 - 1)))
    h = draw(st.integers(1, max_side))
    w = draw(st.integers(1, max_side))
    if kind == "one_cell":
        return np.array([[draw(st.booleans())]])
    if kind == "row":
        return rng.random((1, w)) < draw(st.floats(0.0, 1.0))
    if kind == "column":
        return rng.random((h, 1)) < draw(st.floats(0.0, 1.0))
    if kind == "all_obstacles":
        return np.zeros((h, w), bool)
    if kind == "all_free":
        return np.ones((h, w), bool)
    rows, cols = np.indices((h, w))
    if kind == "checkerboard":
        return (rows + cols) % 2 == draw(st.integers(0, 1))
    if kind == "tiny_components":  # free cells on a lattice, each alone or in a small blob
        free = (rows % 2 == 0) & (cols % 2 == 0)
        return free | ((rows % 2 == 0) & (rng.random((h, w)) < 0.2) & (cols % 4 == 1))
    if kind == "one_wide_corridors":  # walls every other row, joined by single gaps
        free = rows % 2 == 0
        for r in range(1, h, 2):
            free[r, rng.integers(w)] = True
        return free
    return rng.random((h, w)) < draw(st.floats(0.0, 1.0))


@st.composite
def worlds(draw, max_side=14, max_sites=6, kinds=MAP_KINDS):
    """A map with at least one free cell and sites in free cells (repeats allowed)."""
    free = draw(free_masks(max_side, kinds))
    assume(free.any())
    resolution = draw(st.sampled_from([0.05, 0.1, 0.37, 1.0, 2.5]))
    origin = (draw(st.floats(-100, 100)), draw(st.floats(-100, 100)))
    grid = GridMap(free, resolution, origin)
    cells = np.argwhere(free)
    k = draw(st.integers(1, max_sites))
    picks = draw(st.lists(st.integers(0, len(cells) - 1), min_size=k, max_size=k))
    offsets = np.array(draw(st.lists(st.tuples(st.floats(-0.49, 0.49), st.floats(-0.49, 0.49)),
                                     min_size=k, max_size=k)))
    site_cells = cells[picks]
    sites = grid.cell_to_world(site_cells) + offsets * resolution
    return grid, sites, site_cells


@st.composite
def densities(draw, grid):
    kind = draw(st.sampled_from(["none", "random", "sparse", "tiny", "large"]))
    if kind == "none":
        return None
    rng = np.random.default_rng(draw(st.integers(0, 2 ** 32 - 1)))
    values = rng.random(grid.shape)
    if kind == "sparse":
        values = np.where(rng.random(grid.shape) < 0.3, values, 0.0)
        values[tuple(np.argwhere(grid.free)[0])] = 1.0  # mass on at least one free cell
    scale = {"random": 1.0, "sparse": 1.0, "tiny": 1e-200, "large": 1e200}[kind]
    return values * scale


def reachable_mask(grid, site_cells):
    comp, _ = grid.components()
    held = np.unique(comp[site_cells[:, 0], site_cells[:, 1]])
    return grid.free & np.isin(comp, held)


def scipy_partition(grid, site_cells):
    """Distances and lowest-index-tie labels from scipy's Dijkstra on the motion graph."""
    h, w = grid.shape
    per_site = dijkstra(motion_graph(grid.free, grid.resolution),
                        indices=site_cells[:, 0] * w + site_cells[:, 1]).reshape(-1, h, w)
    best = per_site.min(axis=0)
    # equal step counts give equal lengths; scipy sums in another order, hence the slack
    tied = per_site <= best * (1 + 1e-12)
    labels = np.where(np.isfinite(best), np.argmax(tied, axis=0), -1)
    return best, labels


def assert_same_partition(a, b):
    np.testing.assert_array_equal(a.labels, b.labels)
    assert a.distance.tobytes() == b.distance.tobytes()
    assert a.area.tobytes() == b.area.tobytes() and a.mass.tobytes() == b.mass.tobytes()
    assert a.centroids.tobytes() == b.centroids.tobytes()
    np.testing.assert_array_equal(a.neighbors, b.neighbors)
    assert a.cost == b.cost or (math.isnan(a.cost) and math.isnan(b.cost))


# -- partitions --------------------------------------------------------------------------------
@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(st.data())
def test_dijkstra_partition_invariants(data):
    grid, sites, site_cells = data.draw(worlds())
    density = data.draw(densities(grid))
    sites_before, free_before = sites.copy(), grid.free.copy()
    density_before = None if density is None else density.copy()
    part = geodesic_voronoi(grid, sites, density=density, method="dijkstra")
    # inputs unmodified
    np.testing.assert_array_equal(sites, sites_before)
    np.testing.assert_array_equal(grid.free, free_before)
    if density is not None:
        np.testing.assert_array_equal(density, density_before)
    labels, dist = part.labels, part.distance
    assert labels.dtype == np.int32 and dist.dtype == np.float64 and labels.shape == grid.shape
    # -1 and inf exactly on obstacles and on free cells of components without a site
    reachable = reachable_mask(grid, site_cells)
    np.testing.assert_array_equal(labels >= 0, reachable)
    np.testing.assert_array_equal(np.isfinite(dist), reachable)
    assert (labels[~reachable] == -1).all() and np.isposinf(dist[~reachable]).all()
    # every labelled cell belongs to its nearest site, ties to the lowest index (scipy)
    best, expected = scipy_partition(grid, site_cells)
    np.testing.assert_array_equal(labels, expected)
    np.testing.assert_allclose(dist[reachable], best[reachable], rtol=1e-9, atol=0)
    # each cell is connected in the motion graph and holds its own site; a site sharing a
    # grid cell with a lower index owns nothing
    graph = motion_graph(grid.free)
    first_in_cell = {}
    for k, rc in enumerate(map(tuple, site_cells.tolist())):
        owner = first_in_cell.setdefault(rc, k)
        members = np.flatnonzero(labels.ravel() == k)
        if owner != k:
            assert members.size == 0 and k in part.empty_sites
            continue
        assert labels[rc] == k and dist[rc] == 0.0
        assert connected_components(graph[members][:, members], directed=False)[0] == 1
    # areas add up to the reachable free area; masses to the density over it
    assert part.area.sum() == pytest.approx(reachable.sum() * grid.cell_area, rel=1e-12)
    assert part.unreachable_cells == int((grid.free & ~reachable).sum())
    phi = part.density
    assert part.mass.sum() == pytest.approx(phi[reachable].sum() * grid.cell_area, rel=1e-9)
    # the same call again gives the same bits
    assert_same_partition(part, geodesic_voronoi(grid, sites, density=density, method="dijkstra"))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(st.data(), st.sampled_from([1, 2]), st.booleans())
def test_fast_marching_partition_invariants(data, order, waypoints):
    grid, sites, site_cells = data.draw(worlds())
    sites_before = sites.copy()
    part = geodesic_voronoi(grid, sites, method="fmm", order=order, first_waypoints=waypoints)
    np.testing.assert_array_equal(sites, sites_before)
    labels, dist = part.labels, part.distance
    # fast marching moves along the 4-neighbour stencil: it reaches exactly the free
    # components that hold a site, which are the motion graph's (no corner cutting)
    reachable = reachable_mask(grid, site_cells)
    np.testing.assert_array_equal(labels >= 0, reachable)
    np.testing.assert_array_equal(np.isfinite(dist), reachable)
    assert (labels[reachable] < len(sites)).all() and (dist[reachable] >= 0).all()
    # a site's own cell is seeded with its exact Euclidean distance, or something nearer
    centres = grid.cell_to_world(site_cells)
    # (site positions pass through cell coordinates: round-off of 1e-12 cells at most)
    assert (dist[site_cells[:, 0], site_cells[:, 1]]
            <= np.hypot(*(centres - sites).T) + 1e-12 * grid.resolution).all()
    # a labelled cell is never nearer its site than the straight line (up to the scheme's
    # 2.5 % error and the cell's half diagonal)
    rows, cols = np.nonzero(reachable)
    straight = np.hypot(*(grid.cell_to_world(np.column_stack([rows, cols])) - sites[labels[rows, cols]]).T)
    assert (dist[rows, cols] >= 0.975 * straight - 0.71 * grid.resolution).all()
    assert part.area.sum() == pytest.approx(reachable.sum() * grid.cell_area, rel=1e-12)
    assert_same_partition(part, geodesic_voronoi(grid, sites, method="fmm", order=order,
                                                 first_waypoints=waypoints))


@settings(max_examples=40, deadline=None)
@given(free_masks(kinds=("all_obstacles",)), st.booleans())
def test_map_without_free_cells_refuses_sites(free, snap):
    grid = GridMap(free)
    with pytest.raises(SiteError):
        geodesic_voronoi(grid, [[0.01, 0.01]], snap=snap)
    with pytest.raises(GridcovError):
        gridcov.start_positions(grid, 1)


def test_checkerboard_cells_are_single_cells():
    free = (np.indices((9, 9)).sum(axis=0) % 2) == 0
    grid = GridMap(free, resolution=1.0)
    sites = grid.cell_to_world([[0, 0], [4, 4], [8, 8]])
    part = geodesic_voronoi(grid, sites)
    # without corner cutting no free cell reaches another: each site owns its own cell only
    assert part.area.tolist() == [1.0, 1.0, 1.0]
    assert part.unreachable_cells == int(free.sum()) - 3
    assert part.neighbors.shape == (0, 2)


# -- the controller -----------------------------------------------------------------------------
CONTROLLER_KINDS = ("random", "one_cell", "row", "column", "checkerboard", "tiny_components",
                    "all_free", "one_wide_corridors")


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(st.data(), st.sampled_from(["dijkstra", "fmm"]),
       st.sampled_from(["projected", "geodesic"]), st.one_of(st.none(), st.floats(0.01, 3.0)))
def test_controller_invariants(data, method, centroid, max_speed):
    grid, sites, site_cells = data.draw(worlds(max_side=12, max_sites=5, kinds=CONTROLLER_KINDS))
    assume(len(np.unique(site_cells, axis=0)) == len(site_cells))  # one robot per cell
    density = data.draw(densities(grid))
    dt = data.draw(st.sampled_from([0.5, 1.0]))
    team = Coverage(grid, sites, density=density, method=method, centroid=centroid,
                    max_speed=max_speed, dt=dt)
    for _ in range(4):
        step = team.step()
        part = step.partition
        # positions always free
        assert grid.is_free(step.new_positions).all()
        # speed respected, and each robot's path is as long as it says
        if max_speed is not None:
            assert (step.moved <= max_speed * dt * (1 + 1e-12) + 1e-12).all()
        for path, moved in zip(step.paths, step.moved):
            assert grid.is_free(path).all()
            assert np.hypot(*np.diff(path, axis=0).T).sum() == pytest.approx(moved, rel=1e-9, abs=1e-12)
        # goals in the robot's own cell (a robot whose cell has no mass stays put)
        goal_cells = grid.world_to_cell(step.goals)
        for i, (r, c) in enumerate(goal_cells):
            if part.mass[i] > 0:
                assert part.labels[r, c] == i
            else:
                np.testing.assert_array_equal(step.goals[i], step.positions[i])
        if max_speed is None:
            np.testing.assert_array_equal(step.new_positions, step.goals)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(free_masks(max_side=12, kinds=("random", "all_free", "one_wide_corridors", "row")),
       st.integers(1, 4), st.integers(0, 2 ** 16), st.sampled_from(["dijkstra", "fmm"]))
def test_controller_same_seed_same_run(free, robots, seed, method):
    grid = GridMap(free, resolution=0.2)
    _, count = grid.components()
    assume(count > 0)
    sizes = np.bincount(grid.components()[0][free])
    assume(sizes.max() >= robots)
    runs = [lloyd(grid, "random", robots=robots, seed=seed, method=method, max_speed=0.3,
                  iterations=5) for _ in range(2)]
    for name in ("positions", "costs", "goals", "moved"):
        assert getattr(runs[0], name).tobytes() == getattr(runs[1], name).tobytes()
    assert runs[0].converged_step == runs[1].converged_step


# -- garbage in: only GridcovError out ----------------------------------------------------------
class Unprintable:
    def __repr__(self):
        raise RuntimeError("no repr")

    def _repr_pretty_(self, printer, cycle):  # how hypothesis prints a failing example
        printer.text("Unprintable()")


def _raises(*args):
    raise ZeroDivisionError("a density callable that fails")


# Values every entry point gets, each one, in the deterministic sweep below; hypothesis also
# draws from them at random, mixed with generated values.
FIXED_GARBAGE = [
    None, True, 0, -1, 2 ** 80, 10 ** 400, -10 ** 400, float("nan"), float("inf"), -float("inf"), 1e-320,
    1 + 2j, "", "random", "fmm", b"\x00", [float("nan")], [[1, 2], [3]], {"a": 1},
    object(), Unprintable(), _raises, lambda x, y: "text", lambda x, y: x * 1j, lambda x, y: np.ones(3),
    (), [], [[]], np.zeros((0, 2)), np.zeros((0,)), np.array(3.0), np.full((2, 2), np.nan), np.ones((3, 3, 3)),
    np.array([[1, 2]], dtype=object), np.array(["a", "b"]), np.ones((2, 2), complex),
    np.ones((4, 5), dtype=np.uint64) * (2 ** 63 + 1), np.array([[1e308, 1e308]]), np.array([[-1e308, 1e308]]),
]

garbage = st.one_of(
    st.none(), st.booleans(), st.integers(), st.integers(-2 ** 80, 2 ** 80), st.sampled_from([10 ** 400, -10 ** 400]),
    st.floats(allow_nan=True, allow_infinity=True), st.complex_numbers(max_magnitude=1e6),
    st.text(max_size=20), st.binary(max_size=20),
    st.lists(st.floats(allow_nan=True), max_size=5),
    st.lists(st.lists(st.integers(-5, 5), max_size=4), max_size=4),
    st.dictionaries(st.text(max_size=3), st.integers(), max_size=3),
    st.sampled_from(FIXED_GARBAGE),
)


def _call(func, *args, **kwargs):
    """Call; a GridcovError (or success) is fine, anything else fails the test."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.simplefilter("ignore", gridcov.GridcovWarning)  # snap=True says what it did
        try:
            func(*args, **kwargs)
        except GridcovError:
            pass


def _small_grid():
    free = np.ones((6, 7), bool)
    free[2, 1:5] = False
    return GridMap(free, resolution=0.5, origin=(-1.0, 2.0))


SMALL_GRID = _small_grid()
GOOD_SITES = [[0.0, 2.5], [1.9, 4.6]]

# name -> (argument names, check(argument, value)); each check feeds one bad value to one argument
GARBAGE_TARGETS = {}


def garbage_test(arguments, max_examples):
    """Register a check for the deterministic sweep and return its hypothesis test."""
    def register(check):
        GARBAGE_TARGETS[check.__name__.removeprefix("test_")] = (list(arguments), check)
        return settings(max_examples=max_examples, deadline=None)(
            given(st.sampled_from(list(arguments)), garbage)(check))
    return register


PARTITION_ARGS = {"sites": GOOD_SITES, "method": "dijkstra", "density": None, "snap": False,
                  "order": 2, "first_waypoints": False, "weights": [1.0, 2.0], "kind": "power"}


@garbage_test(sorted(PARTITION_ARGS), 300)
def test_geodesic_voronoi_garbage(name, value):
    kwargs = dict(PARTITION_ARGS, **{name: value})
    sites = kwargs.pop("sites")
    _call(lambda: geodesic_voronoi(SMALL_GRID, sites, **kwargs).cost)


LLOYD_ARGS = {"start": GOOD_SITES, "density": None, "method": "dijkstra", "centroid": "projected",
              "max_speed": 0.5, "dt": 1.0, "tol": 0.01, "patience": 3, "sensing": None, "robots": None,
              "seed": 0, "order": 2, "weights": None, "kind": "power", "capacity": [1.0, 2.0],
              "balance_tol": 0.01, "balance_iterations": 2, "feedforward": None, "start_time": 0.0}


def _short_run(value):
    """A legal but long run is not the point here, the type checks are."""
    if isinstance(value, int) and not isinstance(value, bool) and value > 50:
        return 50
    return value


@garbage_test(sorted(LLOYD_ARGS) + ["iterations"], 480)
def test_lloyd_garbage(name, value):
    if name == "iterations":
        _call(lloyd, SMALL_GRID, GOOD_SITES, iterations=_short_run(value))
        return
    kwargs = dict(LLOYD_ARGS, **{name: value})
    if name == "start" and isinstance(value, str):
        kwargs["robots"] = 2
    _call(lloyd, SMALL_GRID, iterations=3, **kwargs)
    if name != "robots":
        kwargs.pop("robots")
        kwargs.pop("seed")
        _call(lambda: Coverage(SMALL_GRID, **kwargs).step())


@garbage_test(["free", "resolution", "origin", "unknown", "name"], 300)
def test_gridmap_garbage(name, value):
    kwargs = {"free": np.ones((3, 4), bool), "resolution": 0.1, "origin": (0.0, 0.0),
              "unknown": None, "name": None, name: value}
    _call(lambda: GridMap(kwargs.pop("free"), **kwargs).summary())


@garbage_test(["world_to_cell", "cell_to_world", "contains", "is_free", "inflate"], 300)
def test_gridmap_methods_garbage(method, value):
    _call(getattr(SMALL_GRID, method), value)


@garbage_test(["n", "mode", "seed"], 300)
def test_start_positions_garbage(name, value):
    kwargs = {"n": 2, "mode": "random", "seed": 0, name: value}
    _call(gridcov.start_positions, SMALL_GRID, kwargs.pop("n"), kwargs.pop("mode"), **kwargs)


DENSITY_CALLS = {
    "gaussian_mixture.means": lambda g, v: gridcov.density.gaussian_mixture(g, v, sigma=1.0),
    "gaussian_mixture.sigma": lambda g, v: gridcov.density.gaussian_mixture(g, [[0, 3]], sigma=v),
    "gaussian_mixture.cov": lambda g, v: gridcov.density.gaussian_mixture(g, [[0, 3]], cov=v),
    "gaussian_mixture.weights": lambda g, v: gridcov.density.gaussian_mixture(g, [[0, 3]], sigma=1.0, weights=v),
    "gaussian_mixture.baseline": lambda g, v: gridcov.density.gaussian_mixture(g, [[0, 3]], sigma=1.0, baseline=v),
    "from_array": lambda g, v: gridcov.density.from_array(g, v),
    "from_callable": lambda g, v: gridcov.density.from_callable(g, v),
    "from_image": lambda g, v: gridcov.density.from_image(g, v),
    "from_image.resize": lambda g, v: gridcov.density.from_image(g, v, resize=True),
    "as_density": lambda g, v: gridcov.density.as_density(g, v),
    "uniform.grid": lambda g, v: gridcov.density.uniform(v),
}


@garbage_test(sorted(DENSITY_CALLS), 400)
def test_density_garbage(name, value):
    _call(DENSITY_CALLS[name], SMALL_GRID, value)


@garbage_test(["radius", "falloff", "scale"], 200)
def test_sensing_garbage(name, value):
    kwargs = {"radius": 1.0, "falloff": "exponential", "scale": None, name: value}

    def build_and_use():
        model = gridcov.Sensing(**kwargs)
        part = geodesic_voronoi(SMALL_GRID, GOOD_SITES)
        model.detection(part), model.covered_fraction(part)

    _call(build_and_use)


SYNTHETIC_CALLS = {
    "empty_square": lambda v: gridcov.synthetic.empty_square(v, 0.5),
    "empty_square.resolution": lambda v: gridcov.synthetic.empty_square(2.0, v),
    "corridor": lambda v: gridcov.synthetic.corridor(v, 1.0, 0.5),
    "office": lambda v: gridcov.synthetic.office(v, 6.0, 0.5),
    "office.resolution": lambda v: gridcov.synthetic.office(6.0, 6.0, v),
    "maze": lambda v: gridcov.synthetic.maze(v, 2),
    "maze.seed": lambda v: gridcov.synthetic.maze(2, 2, seed=v),
    "u_passage": lambda v: gridcov.synthetic.u_passage(v),
    "polygon_world": lambda v: gridcov.synthetic.polygon_world(v, 2.0, 2.0, 0.5),
}


@garbage_test(sorted(SYNTHETIC_CALLS), 300)
def test_synthetic_garbage(name, value):
    _call(SYNTHETIC_CALLS[name], value)


@garbage_test(["path", "resolution", "origin", "negate", "free_thresh", "occupied_thresh",
               "mode", "unknown", "max_cells", "colour"], 200)
def test_load_map_garbage(name, value):
    path = MAPS / "paper_square.yaml"
    if name == "path":
        _call(gridcov.load_map, value)
    else:
        _call(gridcov.load_map, path, **{name: value})


@garbage_test(["grid", "path", "overwrite"], 100)
def test_save_map_garbage(name, value):
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        kwargs = {"grid": SMALL_GRID, "path": folder / "out.yaml", "overwrite": False, name: value}
        if name == "path" and isinstance(value, (str, bytes)):  # any name, but inside the folder
            text = value if isinstance(value, str) else value.decode("latin-1")
            kwargs["path"] = folder / (text.replace("/", "_").replace("\x00", "_") or "empty")
        _call(gridcov.save_map, kwargs.pop("grid"), kwargs.pop("path"), **kwargs)


@garbage_test(["run", "goals", "detection", "covered_fraction"], 200)
def test_methods_taking_arguments_garbage(method, value):
    team = Coverage(SMALL_GRID, GOOD_SITES, max_speed=0.5)
    if method == "run":
        _call(team.run, _short_run(value))
    elif method == "goals":
        _call(team.goals, value)
    else:
        _call(getattr(gridcov.Sensing(radius=1.0), method), value)


@pytest.mark.parametrize("target", sorted(GARBAGE_TARGETS))
def test_every_fixed_garbage_value(target):
    """Each fixed bad value, to each argument: random draws can miss one for a long time."""
    arguments, check = GARBAGE_TARGETS[target]
    for argument in arguments:
        for value in FIXED_GARBAGE:
            try:
                check(argument, value)
            except BaseException as exc:
                shown = "Unprintable()" if isinstance(value, Unprintable) else repr(value)
                raise AssertionError(f"{target}: {argument}={shown}: {type(exc).__name__}: {exc}") from exc
