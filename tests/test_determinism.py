"""Determinism: the same inputs give the same bits in another process, on one thread or
two, and with numba's JIT turned off (``NUMBA_DISABLE_JIT=1``, the kernels run as plain
Python), where integer overflow, float32/float64 promotion or a view instead of a copy
would show up as a difference.

NUMBA_DISABLE_JIT must be set before numba is imported, so that side runs in a fresh
interpreter; both sides compute the same dictionary of arrays (``COMPUTE``) and the
arrays are compared exactly, floats bit for bit.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from conftest import ROOT

COMPUTE = textwrap.dedent("""
    import numpy as np
    import gridcov

    def compute(threads=0):
        gridcov.config.THREADS = threads
        out = {}
        den = gridcov.load_map(gridcov_maps / "movingai" / "den001d.map", resolution=0.25)
        # a 24 x 40 window of a real map: rooms, a corridor and two separate components
        free = np.array(den.free[20:44, 60:100])
        grid = gridcov.GridMap(free, 0.25, (1.5, -2.0))
        cells = np.argwhere(free)
        rng = np.random.default_rng(4)
        sites = grid.cell_to_world(cells[rng.choice(len(cells), 6, replace=False)])
        sites += rng.uniform(-0.1, 0.1, sites.shape)
        sites[5] = grid.cell_to_world(grid.world_to_cell(sites[4:5]))[0] + [0.05, -0.03]  # shares a cell
        phi = gridcov.density.gaussian_mixture(grid, sites[:2], sigma=1.5, baseline=0.1)
        for method, order in (("dijkstra", 2), ("fmm", 1), ("fmm", 2), ("anyangle", 2)):
            part = gridcov.geodesic_voronoi(grid, sites, method=method, order=order, density=phi,
                                            first_waypoints=True)
            key = f"{method}{order}"
            for name in ("labels", "distance", "area", "mass", "cell_cost", "centroids", "neighbors",
                         "bounding_boxes", "empty_sites"):
                out[f"{key}.{name}"] = np.asarray(getattr(part, name))
            out[f"{key}.cost"] = np.array([part.cost])
            out[f"{key}.waypoints"] = np.asarray(part.flat_first_waypoint)
            sensing = gridcov.Sensing(radius=2.0)
            out[f"{key}.sensing"] = np.array([sensing.detection(part), sensing.covered_fraction(part)])
        for method in ("dijkstra", "fmm"):
            for law in ("projected", "geodesic"):
                run = gridcov.lloyd(grid, sites[:4], density=phi, method=method, centroid=law,
                                    max_speed=0.4, iterations=4)
                key = f"lloyd.{method}.{law}"
                for name in ("positions", "costs", "goals", "moved"):
                    out[f"{key}.{name}"] = np.asarray(getattr(run, name))
                out[f"{key}.paths"] = np.concatenate([p for step in run.paths for p in step])
        jump = gridcov.lloyd(grid, "random", robots=3, seed=9, iterations=3)
        out["lloyd.jump.positions"] = np.asarray(jump.positions)
        out["start.corner"] = gridcov.start_positions(grid, 5, "corner")
        out["inflated"] = grid.inflate(0.3).free
        import numba
        from gridcov._kernels import dijkstra
        out["meta.compiled"] = np.array([isinstance(dijkstra.grow, numba.core.dispatcher.Dispatcher)])
        return out
""")


def run_elsewhere(tmp_path, name: str, env_extra: dict, threads: int = 0) -> dict:
    """COMPUTE in a fresh interpreter; returns its arrays."""
    target = tmp_path / f"{name}.npz"
    script = (f"from pathlib import Path\ngridcov_maps = Path({str(ROOT / 'maps')!r})\n" + COMPUTE
              + f"\nnp.savez({str(target)!r}, **compute({threads}))\n")
    env = dict(os.environ, PYTHONPATH=str(ROOT), **env_extra)
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                            timeout=1200, env=env, cwd=ROOT)
    assert result.returncode == 0, result.stderr
    with np.load(target, allow_pickle=False) as data:
        return {k: data[k] for k in data.files}


@pytest.fixture(scope="module")
def here():
    namespace = {"gridcov_maps": ROOT / "maps"}
    exec(COMPUTE, namespace)  # noqa: S102  the same source both sides run
    return namespace["compute"]()


def assert_identical(a: dict, b: dict, what: str) -> None:
    a = {k: v for k, v in a.items() if not k.startswith("meta.")}
    b = {k: v for k, v in b.items() if not k.startswith("meta.")}
    assert sorted(a) == sorted(b)
    different = [k for k in a if a[k].dtype != b[k].dtype or a[k].shape != b[k].shape
                 or a[k].tobytes() != b[k].tobytes()]
    detail = {k: (a[k].dtype, b[k].dtype, a[k].shape, b[k].shape,
                  float(np.nanmax(np.abs(a[k].astype(float) - b[k].astype(float))))
                  if a[k].shape == b[k].shape else None) for k in different}
    assert not different, f"{what} differs in {detail}"


def test_the_cases_are_not_trivial(here):
    assert (here["dijkstra2.labels"] == -1).any()                # obstacles and an unreached part
    assert set(np.unique(here["dijkstra2.labels"])) >= {0, 1, 2, 3}
    assert here["dijkstra2.empty_sites"].tolist() == [5]           # the shared cell
    assert (here["lloyd.fmm.geodesic.moved"] > 0).any()
    assert not np.array_equal(here["fmm1.distance"], here["fmm2.distance"])


def test_same_bits_in_another_process(here, tmp_path):
    assert_identical(here, run_elsewhere(tmp_path, "again", {}), "a second process")


def test_same_bits_on_one_thread_and_two(here, tmp_path):
    assert_identical(here, run_elsewhere(tmp_path, "one", {}, threads=1), "one thread")
    assert_identical(here, run_elsewhere(tmp_path, "two", {}, threads=2), "two threads")


def test_same_bits_without_the_jit(here, tmp_path):
    plain = run_elsewhere(tmp_path, "nojit", {"NUMBA_DISABLE_JIT": "1"})
    assert here["meta.compiled"].all() and not plain["meta.compiled"].any()
    assert_identical(here, plain, "NUMBA_DISABLE_JIT=1")


def test_same_call_twice_in_one_process(here):
    namespace = {"gridcov_maps": ROOT / "maps"}
    exec(COMPUTE, namespace)  # noqa: S102
    assert_identical(here, namespace["compute"](), "a second call")
