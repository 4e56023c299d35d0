"""IncrementalPartition.restore: updates from a partition published earlier (deploy's
relocation trials start from their base) equal fresh partitions bit for bit."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import gridcov
from gridcov import GridMap
from gridcov.incremental import IncrementalPartition

from test_incremental import assert_same


@pytest.fixture(params=["boxes", "whole map"])
def publish(request, monkeypatch):
    """The update after a restore publishes on the changed boxes (from the spare buffer
    restore fills), or by one pass over the map."""
    monkeypatch.setattr(gridcov.config, "INCREMENTAL_MAX_WORK", float("inf"))
    monkeypatch.setattr(gridcov.config, "PUBLISH_WHOLE_CELLS", float("inf") if request.param == "boxes" else 0.0)
    return request.param


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 2 ** 31), n=st.integers(2, 8), p_free=st.floats(0.5, 1.0))
def test_updates_after_a_restore_match_fresh_partitions(publish, seed, n, p_free):
    rng = np.random.default_rng(seed)
    h, w = rng.integers(4, 30, 2)
    grid = GridMap(rng.random((h, w)) < p_free, resolution=0.1)   # unreachable pockets too
    if grid.free_count < n:
        return
    positions = gridcov.start_positions(grid, n, "random", seed=seed % 1000)
    parts = IncrementalPartition(grid)
    base = parts.update(positions)
    for trial in range(4):
        # a trial moves two robots from the base, runs a few steps, and is dropped
        sites = base.sites.copy()
        sites[rng.choice(n, 2, replace=False)] = gridcov.start_positions(grid, 2, "random", seed=trial)
        parts.restore(base)
        assert_same(parts.update(base.sites), base)
        assert parts.last_update["mode"] == "same"      # nothing moved since the base
        for _ in range(3):
            part = parts.update(sites)
            assert_same(part, gridcov.geodesic_voronoi(grid, sites, method="dijkstra"))
            new = sites + rng.normal(0, 0.3, sites.shape)
            sites = np.where(grid.is_free(new)[:, None], new, sites)
            del part
    parts.restore(base)
    moved = sites.copy()
    moved[0] = base.sites[1]
    part = parts.update(moved)
    assert_same(part, gridcov.geodesic_voronoi(grid, moved, method="dijkstra"))


def test_restore_refuses_a_partition_of_another_map():
    grid = gridcov.synthetic.office()
    parts = IncrementalPartition(grid)
    parts.update(gridcov.start_positions(grid, 4, seed=0))
    with pytest.raises(ValueError, match="part: expected"):
        parts.restore(gridcov.geodesic_voronoi(gridcov.synthetic.office(), gridcov.start_positions(grid, 4, seed=0),
                                               method="dijkstra"))
