"""Near-optimal deployment, geodesic seeding and goal assignment."""

import itertools

import numpy as np
import pytest

import gridcov
from gridcov import GridMap, InputError, synthetic
from gridcov.deployment import drive, geodesic_distance_matrix, removal_costs, second_distances, shortest_path

from naive import motion_graph, polyline_is_free


def arms(positions):
    x = positions[:, 0]
    return int((x < 10 / 3).sum()), int(((x >= 10 / 3) & (x <= 20 / 3)).sum()), int((x > 20 / 3).sum())


def test_u_world_deploy_beats_the_best_known():
    """The paper script's U world, 50 robots from its start positions (shifted half a cell
    inside): plain Lloyd settles at H 8.33 (best of five random starts 5.55); the best
    configuration known ends at 5.349 with 24 / 6 / 20 robots left / passage / right."""
    grid = synthetic.u_passage(0.05)
    start = gridcov.start_positions(grid, 50, "corner")
    plain = gridcov.lloyd(grid, start, iterations=500)
    result = gridcov.deploy(grid, start)
    assert result.cost <= 5.349                      # measured 5.324, with 22 / 6 / 22
    assert result.cost < plain.costs[-1]
    assert sum(arms(result.positions)) == 50 and min(arms(result.positions)) >= 5
    again = gridcov.geodesic_voronoi(grid, result.positions)
    assert again.cost == pytest.approx(result.cost, rel=1e-12)
    assert grid.is_free(result.positions).all()


def test_deploy_is_deterministic_and_accepts_only_improvements():
    grid = gridcov.load_map(gridcov_map("office.yaml"))
    a = gridcov.deploy(grid, robots=10, starts=2, budget_steps=800, seed=3)
    b = gridcov.deploy(grid, robots=10, starts=2, budget_steps=800, seed=3)
    np.testing.assert_array_equal(a.positions, b.positions)
    assert a.history == b.history and a.steps_used <= 800 + 1
    for start in {h["start"] for h in a.history}:
        accepted = [h["cost"] for h in a.history if h["start"] == start and h["accepted"]]
        assert accepted == sorted(accepted, reverse=True)   # each relocation lowered the cost
        rejected = [h for h in a.history if h["start"] == start and not h["accepted"]]
        for h in rejected:
            before = [c["cost"] for c in a.history if c["start"] == start and c["accepted"]
                      and c["steps"] < h["steps"]][-1]
            assert h["cost"] >= before
    assert a.cost == min(h["cost"] for h in a.history if h["accepted"])


def gridcov_map(name):
    from conftest import MAPS
    return MAPS / name


@pytest.mark.parametrize("seed", range(3))
def test_removal_costs_match_brute_force(seed):
    """Dijkstra: exactly the rise of H when the robot is taken out and the partition
    recomputed. Fast marching: never below it, as the second distances are grown on the
    grid (measured over 144 removals: 1.009 to 2.2 times the rise, median 1.07)."""
    grid = synthetic.u_passage(0.1)
    phi = gridcov.density.gaussian_mixture(grid, [[8.0, 4.0]], sigma=1.0, baseline=0.1)
    pos = gridcov.start_positions(grid, 9, "random", seed=seed)
    for method in ("dijkstra", "fmm"):
        part = gridcov.geodesic_voronoi(grid, pos, density=phi, method=method)
        brute = np.array([gridcov.geodesic_voronoi(grid, np.delete(pos, i, 0), density=phi, method=method).cost
                          - part.cost for i in range(9)])
        fast = removal_costs(part)
        assert (brute > 0).all()
        if method == "dijkstra":
            np.testing.assert_allclose(fast, brute, rtol=1e-10)
        else:
            assert (fast >= brute).all()


def test_second_distances_match_scipy():
    from scipy.sparse.csgraph import dijkstra

    free = np.ones((25, 30), bool)
    free[5:20, 12:14] = False
    grid = GridMap(free, resolution=0.2)
    pos = gridcov.start_positions(grid, 5, "random", seed=4)
    part = gridcov.geodesic_voronoi(grid, pos, method="dijkstra")
    cells = part.site_cells
    per_site = dijkstra(motion_graph(free, 0.2), indices=cells[:, 0] * 30 + cells[:, 1]).reshape(5, 25, 30)
    lab = part.labels
    expected = np.full(free.shape, np.inf)
    for k in range(5):
        others = np.delete(per_site, k, axis=0).min(axis=0)
        expected[lab == k] = others[lab == k]
    got = second_distances(part)
    ok = lab >= 0
    np.testing.assert_allclose(got[ok], expected[ok], rtol=1e-9)


def test_relocation_never_raises_cost_on_a_pathological_start():
    """All robots start in one arm of the U: relocation moves some across the passage."""
    grid = synthetic.u_passage(0.1)
    free_left = np.argwhere(grid.free & (np.arange(grid.shape[1])[None, :] < 30) & (np.arange(grid.shape[0])[:, None] < 30))
    start = grid.cell_to_world(free_left[np.linspace(0, len(free_left) - 1, 12).astype(int)])
    plain = gridcov.lloyd(grid, start, iterations=400)
    result = gridcov.deploy(grid, start, starts=0)
    assert result.start == "given" and result.cost <= plain.costs[-1]
    assert arms(result.positions)[2] >= 3


@pytest.mark.parametrize("mode", ["kmeans++", "farthest"])
def test_seeding_is_reproducible_and_spread(mode):
    grid = gridcov.load_map(gridcov_map("maze.yaml"))
    a = gridcov.start_positions(grid, 12, mode, seed=7)
    b = gridcov.start_positions(grid, 12, mode, seed=7)
    np.testing.assert_array_equal(a, b)
    assert grid.is_free(a).all() and len(np.unique(grid.world_to_cell(a), axis=0)) == 12
    rnd = gridcov.start_positions(grid, 12, "random", seed=7)
    # seeded starts cover better than uniform random cells (lower H, same seed)
    assert gridcov.geodesic_voronoi(grid, a).cost < gridcov.geodesic_voronoi(grid, rnd).cost
    if mode == "kmeans++":
        assert not np.array_equal(a, gridcov.start_positions(grid, 12, mode, seed=8))


def test_farthest_point_follows_density():
    grid = synthetic.empty_square(6.0, 0.1)
    phi = gridcov.density.gaussian_mixture(grid, [[4.5, 4.5]], sigma=0.6, baseline=1e-6)
    pts = gridcov.start_positions(grid, 6, "farthest", density=phi)
    assert (np.hypot(*(pts - [4.5, 4.5]).T) < 2.0).mean() >= 0.5


@pytest.mark.parametrize("objective", ["total", "longest"])
def test_assignment_matches_brute_force(objective):
    free = np.ones((20, 24), bool)
    free[4:16, 10:12] = False
    grid = GridMap(free, resolution=0.25)
    rng = np.random.default_rng(0)
    for trial in range(4):
        n = int(rng.integers(2, 6))
        robots = gridcov.start_positions(grid, n, "random", seed=trial)
        goals = gridcov.start_positions(grid, n, "random", seed=100 + trial)
        result = gridcov.assign_goals(grid, robots, goals, objective=objective)
        dist = geodesic_distance_matrix(grid, robots, goals)
        best = None
        for perm in itertools.permutations(range(n)):
            d = dist[np.arange(n), perm]
            key = (d.sum(),) if objective == "total" else (d.max(), d.sum())
            if best is None or key < best[0]:
                best = (key, perm)
        assert result.total == pytest.approx(best[0][-1] if objective == "longest" else best[0][0])
        if objective == "longest":
            assert result.longest == pytest.approx(best[0][0])
        for i, path in enumerate(result.paths):
            np.testing.assert_allclose(path[0], robots[i])
            np.testing.assert_allclose(path[-1], goals[result.goal_of_robot[i]])
            assert polyline_is_free(grid, path)
            length = np.hypot(*np.diff(path, axis=0).T).sum()
            # the taut path is no longer than the grid path, no shorter than a straight line
            assert length <= result.distance[i] + 1e-9
            assert length >= np.hypot(*(path[-1] - path[0])) - 1e-9


def test_assignment_errors():
    grid = synthetic.empty_square(2.0, 0.1)
    with pytest.raises(InputError, match=r"goals: expected at least as many goals as robots \(2\), got 1"):
        gridcov.assign_goals(grid, [[0.5, 0.5], [1.5, 1.5]], [[1.0, 1.0]])
    with pytest.raises(InputError, match="objective: expected one of 'total', 'longest'"):
        gridcov.assign_goals(grid, [[0.5, 0.5]], [[1.0, 1.0]], objective="fastest")


def test_drive_follows_paths_at_top_speed():
    grid = synthetic.u_passage(0.1)
    path = shortest_path(grid, [1.0, 4.0], [9.0, 4.0])
    assert polyline_is_free(grid, path)
    track = drive([path, path[:1]], max_speed=1.0)
    steps = np.hypot(*np.diff(track[:, 0], axis=0).T)
    assert (steps <= 1.0 + 1e-9).all()
    np.testing.assert_allclose(track[-1, 0], [9.0, 4.0])
    np.testing.assert_allclose(track[:, 1], np.repeat(path[:1], len(track), axis=0))
    length = np.hypot(*np.diff(path, axis=0).T).sum()
    assert len(track) - 1 == int(np.ceil(length))


def reference_seeding(grid, n, mode, seed, density=None):
    """k-means++ / farthest-point seeding as written first: a fresh partition by the
    sites so far for every new site, and numpy's weighted choice."""
    labels, count = grid.components()
    main = int(np.argmax(np.bincount(labels[labels >= 0], minlength=count)))
    component = labels == main
    sub = GridMap(component, grid.resolution, grid.origin)
    phi = np.where(component, gridcov.density.as_density(grid, density), 0.0)
    if not phi.any():
        phi = component.astype(np.float64)
    cells = np.argwhere(component)
    weights = phi[cells[:, 0], cells[:, 1]]
    rng = np.random.default_rng(seed)
    if mode == "kmeans++":
        chosen = [cells[rng.choice(len(cells), p=weights / weights.sum())]]
    else:
        xx, yy = np.meshgrid(*grid.cell_centres())
        centre = np.array([(phi * xx).sum(), (phi * yy).sum()]) / phi.sum()
        chosen = [gridcov.sites.nearest_free_cell(sub, centre)]
    for _ in range(1, n):
        d = gridcov.geodesic_voronoi(sub, grid.cell_to_world(np.array(chosen)), method="dijkstra").distance[cells[:, 0], cells[:, 1]]
        score = weights * d * d
        if mode == "kmeans++":
            chosen.append(cells[rng.choice(len(cells), p=score / score.sum())])
        else:
            chosen.append(cells[int(np.argmax(score))])
    return grid.cell_to_world(np.array(chosen))


@pytest.mark.parametrize("mode", ["kmeans++", "farthest"])
def test_seeding_equals_fresh_partitions_and_numpy_choice(mode):
    """Seeding by one distance field lowered per new site and one-pass draws picks, bit
    for bit, the sites that fresh partitions and numpy's Generator.choice pick."""
    maps = [gridcov.load_map(gridcov_map("office.yaml")), gridcov.load_map(gridcov_map("maze.yaml")),
            synthetic.u_passage(0.1)]
    for k, grid in enumerate(maps):
        phi = None if k != 2 else gridcov.density.gaussian_mixture(grid, [[8.0, 4.0]], sigma=1.0, baseline=0.01)
        for seed in range(3 if mode == "kmeans++" else 1):
            got = gridcov.start_positions(grid, 14, mode, seed=seed, density=phi)
            np.testing.assert_array_equal(got, reference_seeding(grid, 14, mode, seed, density=phi))


def test_seeding_draws_and_scores_are_numpys_bits():
    """draw_index picks what Generator.choice(p=score / total) picks from the same
    generator state; seeding_scores gives the bits of weights * d * d."""
    from gridcov._kernels import search

    source = np.random.default_rng(11)
    for trial in range(400):
        n = int(source.integers(1, 60))
        score = source.random(n) ** 3 * (source.random(n) < 0.7)
        score[int(source.integers(n))] += 1e-3
        total = score.sum()
        a, b = np.random.default_rng(trial), np.random.default_rng(trial)
        assert search.draw_index(score, total, a.random(), np.empty(n)) == b.choice(n, p=score / total)
    dist = source.integers(0, 2 ** 40, 500)
    flat = source.permutation(500)[:300]
    weights = source.random(300)
    out = np.empty(300)
    search.seeding_scores(dist, flat, 0.05 / 2.0 ** 20, weights, out)
    d = dist.take(flat).astype(np.float64) * (0.05 / 2.0 ** 20)
    np.testing.assert_array_equal(out, weights * d * d)


@pytest.mark.parametrize("method", ["dijkstra", "fmm"])
def test_deploy_with_a_density_and_either_engine(method):
    """With a density and fast marching too: the cost deploy reports is that of a fresh
    partition at its positions, below plain Lloyd's from the same start, and the same
    twice."""
    grid = synthetic.u_passage(0.1)
    phi = gridcov.density.gaussian_mixture(grid, [[8.0, 4.0]], sigma=1.0, baseline=0.05)
    start = gridcov.start_positions(grid, 10, "corner")
    plain = gridcov.lloyd(grid, start, density=phi, method=method, iterations=300)
    a = gridcov.deploy(grid, start, density=phi, method=method, budget_steps=600)
    b = gridcov.deploy(grid, start, density=phi, method=method, budget_steps=600)
    np.testing.assert_array_equal(a.positions, b.positions)
    again = gridcov.geodesic_voronoi(grid, a.positions, density=phi, method=method)
    assert again.cost == pytest.approx(a.cost, rel=1e-12)
    assert a.cost < plain.costs[-1] and grid.is_free(a.positions).all()
    assert a.steps_used <= 600 + 1 and any(h["stage"].startswith("relocate") for h in a.history)


def test_a_start_lloyd_stops_stall_steps_after_its_best():
    """deploy's Lloyd from a start follows plain Lloyd's trajectory and stops once its
    best cost is STALL steps old (or it settled): compared with plain Lloyd's costs."""
    from gridcov import deployment

    grid = gridcov.load_map(gridcov_map("office.yaml"))
    start = gridcov.start_positions(grid, 16, "random", seed=5)
    costs = gridcov.lloyd(grid, start, iterations=500, tol=0.0, patience=1, method="dijkstra").costs
    stop = next((t for t in range(1, len(costs) + 1) if t - 1 - int(np.argmin(costs[:t])) >= deployment.STALL),
                None)
    assert stop is not None and stop < len(costs) - 1        # this run's tail does stall
    phi = gridcov.density.as_density(grid, None)
    search = deployment._Search(grid, phi, "dijkstra", 4000, 500)
    positions, cost, part = search.lloyd(start)
    assert search.spent == stop
    assert cost == costs[:stop].min() == part.cost
    np.testing.assert_array_equal(part.labels, gridcov.geodesic_voronoi(grid, positions, method="dijkstra").labels)
