"""Incremental partitions must equal fresh ones bit for bit."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import gridcov
from gridcov import GridMap, synthetic
from gridcov.incremental import IncrementalPartition, obstacle_table

from conftest import MAPS


def assert_same(a, b):
    np.testing.assert_array_equal(a.labels, b.labels)
    np.testing.assert_array_equal(a.distance, b.distance)
    np.testing.assert_array_equal(a.site_cells, b.site_cells)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2 ** 31), n=st.integers(1, 9), p_free=st.floats(0.45, 1.0),
       jump=st.floats(0.0, 1.0))
def test_random_walks_match_fresh_partitions(seed, n, p_free, jump):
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
        assert_same(parts.update(positions), gridcov.geodesic_voronoi(grid, positions))
        # some robots move a few cells, some far, some onto another robot's cell
        step = rng.normal(0, 0.2, positions.shape) * (rng.random(n) < 0.7)[:, None]
        far = rng.random(n) < jump * 0.3
        step[far] = rng.normal(0, 2.0, (far.sum(), 2))
        new = positions + step
        if n > 1 and rng.random() < 0.3:
            new[1] = positions[0]
        positions = np.where(grid.is_free(new)[:, None], new, positions)


def test_real_map_walk_matches_and_reports():
    grid = gridcov.load_map(MAPS / "office.yaml")
    team = gridcov.Coverage(grid, gridcov.start_positions(grid, 20, "random", seed=3), max_speed=0.2,
                            incremental=False)
    parts = IncrementalPartition(grid)
    modes = []
    for _ in range(12):
        assert_same(parts.update(team.positions), team.partition)
        modes.append(parts.last_update["mode"])
        team.step()
    assert modes[0] == "full" and "incremental" in modes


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
    a = gridcov.lloyd(grid, start, max_speed=0.3, iterations=40, incremental=True)
    b = gridcov.lloyd(grid, start, max_speed=0.3, iterations=40, incremental=False)
    np.testing.assert_array_equal(a.positions, b.positions)
    np.testing.assert_array_equal(a.cost, b.cost)


def test_obstacle_table_counts_boxes():
    rng = np.random.default_rng(1)
    grid = GridMap(rng.random((17, 23)) < 0.7)
    table = obstacle_table(grid)
    for _ in range(50):
        r0, r1 = np.sort(rng.integers(0, 17, 2))
        c0, c1 = np.sort(rng.integers(0, 23, 2))
        count = table[r1 + 1, c1 + 1] - table[r0, c1 + 1] - table[r1 + 1, c0] + table[r0, c0]
        assert count == (~grid.free[r0:r1 + 1, c0:c1 + 1]).sum()


@pytest.mark.parametrize("seed", range(6))
def test_two_thread_update_matches_fresh_partitions(seed, monkeypatch):
    """With the threshold at 0, refill and frontier run as two groups on two threads
    (and fresh partitions as two halves); the results still match bit for bit."""
    monkeypatch.setattr(gridcov.config, "SPLIT_MIN_CELLS", 0)
    rng = np.random.default_rng(seed)
    grid = GridMap(rng.random((70, 90)) < 0.8, resolution=0.1).largest_component()
    positions = gridcov.start_positions(grid, 14, "random", seed=seed)
    parts = IncrementalPartition(grid)
    for _ in range(6):
        part = parts.update(positions)
        monkeypatch.setattr(gridcov.config, "SPLIT_MIN_CELLS", 1 << 62)
        assert_same(part, gridcov.geodesic_voronoi(grid, positions))
        monkeypatch.setattr(gridcov.config, "SPLIT_MIN_CELLS", 0)
        new = positions + rng.normal(0, 0.25, positions.shape)
        positions = np.where(grid.is_free(new)[:, None], new, positions)
