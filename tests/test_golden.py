"""Golden partitions (tests/data/golden, written by tools/make_golden.py and looked at).

gridcov must reproduce them exactly, and the files themselves are held against the
oracles: scipy's Dijkstra for the Dijkstra engine, scikit-fmm for fast marching."""

from pathlib import Path

import numpy as np
import pytest
from scipy.sparse.csgraph import dijkstra

from gridcov import GridMap, geodesic_voronoi

from naive import motion_graph

GOLDEN = sorted((Path(__file__).parent / "data" / "golden").glob("*.npz"))


def load(path):
    data = np.load(path)
    grid = GridMap(data["free"], float(data["resolution"]), tuple(data["origin"]))
    return grid, data


def test_golden_files_present():
    assert len(GOLDEN) == 4


@pytest.mark.parametrize("path", GOLDEN, ids=lambda p: p.stem)
def test_reproduces_golden(path):
    grid, data = load(path)
    for method in ("dijkstra", "fmm"):
        part = geodesic_voronoi(grid, data["sites"], method=method)
        np.testing.assert_array_equal(part.labels, data[f"{method}_labels"])
        np.testing.assert_array_equal(part.distance, data[f"{method}_distance"])
        np.testing.assert_array_equal(part.area, data[f"{method}_area"])


@pytest.mark.parametrize("path", GOLDEN, ids=lambda p: p.stem)
def test_golden_dijkstra_agrees_with_scipy(path):
    grid, data = load(path)
    cells = grid.world_to_cell(data["sites"])
    h, w = grid.shape
    per_site = dijkstra(motion_graph(grid.free, grid.resolution),
                        indices=cells[:, 0] * w + cells[:, 1]).reshape(len(cells), h, w)
    best = per_site.min(axis=0)
    finite = np.isfinite(best)
    np.testing.assert_allclose(data["dijkstra_distance"][finite], best[finite], rtol=1e-9)
    labels = np.where(finite, np.argmax(per_site <= best * (1 + 1e-12), axis=0), -1)
    np.testing.assert_array_equal(data["dijkstra_labels"], labels)
    area = np.bincount(labels[finite], minlength=len(cells)) * grid.cell_area
    np.testing.assert_allclose(data["dijkstra_area"], area, rtol=1e-12)


@pytest.mark.parametrize("path", GOLDEN, ids=lambda p: p.stem)
def test_golden_fmm_agrees_with_scikit_fmm(path):
    """scikit-fmm, one run per site from a circle of 2 cells around it, gives the
    distance to each site; its minimum is close to the golden distance everywhere."""
    skfmm = pytest.importorskip("skfmm")
    grid, data = load(path)
    x, y = grid.cell_centres()
    xx, yy = np.meshgrid(x, y)
    per_site = []
    for sx, sy in data["sites"]:
        r0 = 2.0 * grid.resolution
        phi = np.ma.MaskedArray(np.hypot(xx - sx, yy - sy) - r0, ~grid.free)
        d = skfmm.distance(phi, dx=grid.resolution, order=2)
        per_site.append(np.where(np.ma.getmaskarray(d), np.inf, np.ma.getdata(d) + r0))
    best = np.min(per_site, axis=0)
    golden = data["fmm_distance"]
    # beyond 10 cells each marcher is within 2.5 % of the truth, so within 5 % of the other
    both = np.isfinite(golden) & np.isfinite(best) & (best > 10 * grid.resolution)
    rel = np.abs(golden[both] - best[both]) / best[both]
    assert rel.max() < 0.05
    assert np.median(rel) < 0.01   # measured 0.1 % (office) to 0.53 % (maze: many corners)
