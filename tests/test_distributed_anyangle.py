"""Distributed any-angle cells against the centralized any-angle partition (itself held
against the visibility-graph oracle in test_anyangle): every robot's certified window
cell and its distances equal the whole map's, to the bit."""

import numpy as np
import pytest

import gridcov
from gridcov import InputError, distributed, geodesic_voronoi
from gridcov.distributed import agent as agent_module
from gridcov.distributed import anyangle_window
from gridcov.distributed import messages as msg

from conftest import MAPS


def phase_one(grid, sites, i, min_margin=1):
    """Robot i's phase-1 cell, told every other position through real message bytes."""
    phi = gridcov.density.uniform(grid)
    a = agent_module.RobotAgent(i, sites[i], grid, distributed.KnownDensity(phi),
                                agent_module.AgentSettings(min_margin=min_margin, method="anyangle"), record=True)
    inbox = [(j, msg.position_message(j, 0, sites[j])) for j in range(len(sites)) if j != i]
    a.phase(0, 0, [])
    _, info = a.phase(1, 0, inbox)
    return info


def random_sites(grid, rng, n):
    free = np.argwhere(grid.free)
    sites = grid.cell_to_world(free[rng.choice(len(free), n, replace=False)])
    return sites + rng.uniform(-0.4, 0.4, sites.shape) * grid.resolution


def robot_windows(grid):
    """Three random site sets on ``grid`` (seed 11), each with its whole-map partition:
    every robot's phase-1 info and the cells of its window cell (none when refused)."""
    rng = np.random.default_rng(11)
    for trial in range(3):
        sites = random_sites(grid, rng, int(rng.integers(2, 14)))
        part = geodesic_voronoi(grid, sites, method="anyangle")
        for i in range(len(sites)):
            info = phase_one(grid, sites, i)
            region = info["region"]
            got = np.empty((0, 2), dtype=np.int64) if region is None else region.cells()
            yield info, got, part, i


@pytest.mark.parametrize("name", ["office.yaml", "u_passage.yaml", "maze.yaml"])
def test_window_cells_equal_the_whole_maps_to_the_bit(name):
    retried = 0
    for info, got, part, i in robot_windows(gridcov.load_map(MAPS / name)):
        retried += info["attempts"] > 1
        np.testing.assert_array_equal(got, np.argwhere(part.labels == i))
        if info["region"] is not None:
            np.testing.assert_array_equal(info["distance"], part.distance[part.labels == i])
    assert retried        # small windows were refused and grown: the certificate was exercised


def test_without_the_certificate_a_window_cell_goes_wrong(monkeypatch):
    """Accept every first window instead: some robot's cell then differs from the whole
    map's (so the test above depends on the certificate)."""
    grid = gridcov.load_map(MAPS / "maze.yaml")
    monkeypatch.setattr(anyangle_window, "certified_region",
                        lambda grid, labels, dist, r0, c0, shape, me, *rest: agent_module.RobotAgent._region_of(
                            labels, shape, r0, c0, me))
    wrong = 0
    for _, got, part, i in robot_windows(grid):
        truth = np.argwhere(part.labels == i)
        wrong += got.shape != truth.shape or not np.array_equal(got, truth)
    assert wrong


def test_a_distributed_run_keeps_the_centralized_cells_every_step():
    grid = gridcov.load_map(MAPS / "office.yaml")
    start = gridcov.start_positions(grid, 6, "random", seed=3)
    run = distributed.run(grid, start, iterations=6, max_speed=0.5, record=True, method="anyangle")
    assert len(run.cells) == 6
    for t, cells in enumerate(run.cells):
        part = geodesic_voronoi(grid, run.positions[t], method="anyangle")
        assert part.method == "anyangle"
        for i, (region, distances) in enumerate(cells):
            np.testing.assert_array_equal(region.cells(), np.argwhere(part.labels == i))
            np.testing.assert_array_equal(distances, part.distance[part.labels == i])
        np.testing.assert_array_equal(run.costs[t], part.cost)
    assert (run.mismatch_fraction == 0).all()
    assert run.costs[-1] < run.costs[0]


@pytest.mark.parametrize("kwargs,text", [
    (dict(method="fmm"), "method"),
    (dict(method="anyangle", radius=0.5), "radius"),
])
def test_what_has_no_window_certificate_is_refused_by_name(kwargs, text):
    grid = gridcov.synthetic.empty_square(2.0, 0.1)
    with pytest.raises(InputError, match=text):
        distributed.run(grid, [[0.5, 0.5], [1.5, 1.5]], iterations=2, **kwargs)
