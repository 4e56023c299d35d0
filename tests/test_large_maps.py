"""Large maps: the partition and the loaders stay within their documented bytes per cell,
and a partition too large for the memory budget is refused before it allocates.

Peak memory is the process's resident high-water mark (VmHWM, which sees numba's and
Pillow's allocations that tracemalloc does not), reset before each measurement, in a
fresh subprocess. The default suite measures 1024 x 1024 and 2048 x 2048 maps; the
slow tests (``pytest -m slow``) 4096 x 4096 and 8192 x 8192, printing the figures.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

import gridcov
from gridcov import InputError, MemoryLimitError
from gridcov import _memory

from conftest import ROOT

pytestmark = pytest.mark.skipif(not os.path.exists("/proc/self/clear_refs"),
                                reason="peak memory is measured with Linux's VmHWM")

MEASURE = textwrap.dedent("""
    import json, sys
    import numpy as np
    import gridcov
    from gridcov import _memory

    def status(key):
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith(key):
                    return int(line.split()[1]) * 1024

    def peak_growth(func):
        with open("/proc/self/clear_refs", "w") as fh:
            fh.write("5")  # the high-water mark restarts from the current resident size
        base = status("VmRSS")
        result = func()
        return status("VmHWM") - base, result

    # compile and warm every kernel first: compiling is not the partition. A small map
    # runs on one thread; a map over config.SPLIT_MIN_CELLS takes the two-core path, whose
    # kernels (a march with a join) compile apart
    small = gridcov.GridMap(np.ones((40, 40), bool), 0.05)
    split = gridcov.GridMap(np.ones((520, 520), bool), 0.05)
    for warm in (small, split):
        for method in ("dijkstra", "fmm", "anyangle"):
            for waypoints in (True, False):   # kernels compile apart for each (numba types None)
                gridcov.geodesic_voronoi(warm, [[0.5, 0.5], [1.5, 1.2]], method=method,
                                         first_waypoints=waypoints).cost
    del split
    out = {}
""")


def measure(body: str, timeout: float = 900) -> dict:
    """Run MEASURE + body in a fresh interpreter; body fills the dict ``out``."""
    script = MEASURE + textwrap.dedent(body) + "\nprint(json.dumps(out))\n"
    # A fixed mmap threshold: glibc otherwise raises it after each large free, and later
    # arrays reuse memory that is still resident, which the high-water mark cannot see.
    env = dict(os.environ, PYTHONPATH=str(ROOT), MALLOC_MMAP_THRESHOLD_="65536")
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                            timeout=timeout, env=env, cwd=ROOT)
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout.strip().splitlines()[-1])


PARTITIONS = """
    side = {side}
    free = np.ones((side, side), bool)
    free[side // 3, : side - side // 5] = False      # a long wall: fronts bend round it
    free[2 * side // 3, side // 5:] = False
    grid = gridcov.GridMap(free, 0.05)
    del free
    sites = [[0.5 * side * 0.05, 0.9 * side * 0.05], [0.1 * side * 0.05, 0.1 * side * 0.05]]
    for method, waypoints in {configs}:
        key = method + ("+waypoints" if waypoints else "")
        fresh = gridcov.GridMap(grid.free, 0.05)   # no cached uniform density yet
        estimate = _memory.partition_bytes(fresh, method, None, waypoints)
        peak, part = peak_growth(lambda: gridcov.geodesic_voronoi(fresh, sites, method=method,
                                                                  first_waypoints=waypoints))
        assert part.labels.shape == (side, side)
        out[key] = {{"peak": peak, "estimate": estimate, "cells": side * side,
                    "reached": int((part.labels >= 0).sum())}}
        del part, fresh
"""


def check_partition_figures(results: dict, side: int) -> None:
    for key, r in results.items():
        assert r["reached"] == side * side - (side - side // 5) - (side - side // 5), key
        # never more than the documented figure (plus a little interpreter noise) ...
        assert r["peak"] <= r["estimate"] + 2 * 2 ** 20, (key, r)
        # ... and the documented figure is not a loose bound
        assert r["peak"] >= 0.85 * r["estimate"], (key, r)


def test_partition_memory_within_documented_figure():
    configs = [("dijkstra", False), ("fmm", False), ("dijkstra", True), ("fmm", True), ("anyangle", False),
               ("anyangle", True)]
    results = measure(PARTITIONS.format(side=1024, configs=configs))
    check_partition_figures(results, 1024)
    per_cell = {k: r["peak"] / r["cells"] for k, r in results.items()}
    # the per-cell figures of gridcov/_memory.py: kernel + 8 bytes of density
    assert per_cell["dijkstra"] == pytest.approx(12 + 8, abs=1.5)
    assert per_cell["fmm"] == pytest.approx(14 + 8, abs=1.5)
    assert per_cell["dijkstra+waypoints"] == pytest.approx(12 + 16 + 8, abs=1.5)
    # any-angle: 17 bytes, bucket queues of a few megabytes, a handful of corners here
    assert per_cell["anyangle"] == pytest.approx(17 + 8, abs=5)
    assert per_cell["anyangle"] <= 40


def test_snapping_memory_within_documented_figure():
    results = measure("""
        import warnings
        warnings.simplefilter("ignore", gridcov.GridcovWarning)
        free = np.ones((1024, 1024), bool)
        free[:, 500:540] = False
        grid = gridcov.GridMap(free, 0.05)
        site = [[520 * 0.05, 512 * 0.05]]                 # on the wall: snapped
        estimate = _memory.partition_bytes(grid, "dijkstra", None, False, snap=True)
        peak, part = peak_growth(lambda: gridcov.geodesic_voronoi(grid, site, snap=True))
        assert part.snapped.all()
        out["snap"] = {"peak": peak, "estimate": estimate, "cells": 1024 * 1024}
        # the second time the nearest free cells are cached on the map
        out["again"] = _memory.partition_bytes(grid, "dijkstra", None, False, snap=True)
        out["plain"] = _memory.partition_bytes(grid, "dijkstra", None, False)
    """)
    r = results["snap"]
    assert 0.85 * r["estimate"] <= r["peak"] <= r["estimate"] + 2 * 2 ** 20, r
    assert results["again"] == results["plain"] < r["estimate"]  # snapping is paid once per map


def test_budget_refuses_before_allocating():
    results = measure("""
        grid = gridcov.GridMap(np.ones((2048, 2048), bool), 0.05)
        gridcov.config.MEMORY_BUDGET = 50 * 2 ** 20
        def attempt():
            try:
                gridcov.geodesic_voronoi(grid, [[1.0, 1.0]], method="dijkstra")
            except gridcov.MemoryLimitError as exc:
                return str(exc)
        peak, message = peak_growth(attempt)
        out["peak"], out["message"] = peak, message
        out["needed"] = _memory.partition_bytes(grid, "dijkstra", None, False)
        gridcov.config.MEMORY_BUDGET = 0   # the check off: the same call runs
        out["ran"] = int(gridcov.geodesic_voronoi(grid, [[1.0, 1.0]]).labels.max()) == 0
    """)
    assert results["peak"] < 2 ** 20        # refused before any of the 80 MB it needs
    assert results["ran"]
    message = results["message"]
    assert results["needed"] / 2048 ** 2 == pytest.approx(20.0, abs=0.6)  # 12 + 8, the padding, queues
    assert "2048 x 2048 map (4194304 cells)" in message
    assert f"needs about {results['needed'] / 1e6:.1f} MB (20 bytes per cell)" in message
    assert "memory budget of 52.4 MB (gridcov.config.MEMORY_BUDGET)" in message
    assert "set gridcov.config.MEMORY_BUDGET" in message


def test_default_budget_is_three_quarters_of_memory(monkeypatch):
    with open("/proc/meminfo") as fh:
        total = next(int(line.split()[1]) * 1024 for line in fh if line.startswith("MemTotal"))
    limit = total
    for name in ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes"):
        if os.path.exists(name):
            with open(name) as fh:
                text = fh.read().strip()
            if text.isdigit():
                limit = min(limit, int(text))
            break
    monkeypatch.setattr(gridcov.config, "MEMORY_BUDGET", None)
    # MemTotal omits memory the kernel reserves for itself; sysconf counts it
    assert _memory.physical_memory() == pytest.approx(limit, rel=0.05)
    assert _memory.memory_budget() == int(_memory.physical_memory() * 0.75)


@pytest.mark.parametrize("budget", [-1, 1.5e9, "1GB", True])
def test_bad_budget_is_an_input_error(monkeypatch, budget):
    monkeypatch.setattr(gridcov.config, "MEMORY_BUDGET", budget)
    grid = gridcov.GridMap(np.ones((4, 4), bool))
    with pytest.raises(InputError, match="gridcov.config.MEMORY_BUDGET: expected a number of bytes"):
        gridcov.geodesic_voronoi(grid, [[0.1, 0.1]])


def test_estimate_counts_what_is_already_made(monkeypatch):
    grid = gridcov.GridMap(np.ones((300, 200), bool))
    fresh = _memory.partition_bytes(grid, "dijkstra", None, False)
    phi = gridcov.density.uniform(grid)              # now cached on the map
    assert _memory.partition_bytes(grid, "dijkstra", None, False) == fresh - 300 * 200 * 8
    assert _memory.partition_bytes(grid, "dijkstra", phi, False) == fresh - 300 * 200 * 8
    raw = np.ones((300, 200))                        # a plain array is checked and copied
    assert _memory.partition_bytes(grid, "dijkstra", raw, False) == fresh
    # a callable needs its coordinate grids while it runs
    assert _memory.partition_bytes(grid, "dijkstra", lambda x, y: x, False) >= 300 * 200 * 32
    monkeypatch.setattr(gridcov.config, "MEMORY_BUDGET", fresh - 1)
    with pytest.raises(MemoryLimitError):
        gridcov.geodesic_voronoi(grid, [[1.0, 1.0]], density=raw, method="dijkstra")
    gridcov.geodesic_voronoi(grid, [[1.0, 1.0]], density=phi, method="dijkstra")  # fits: nothing to make
    assert issubclass(MemoryLimitError, MemoryError) and issubclass(MemoryLimitError, gridcov.GridcovError)


LOADERS = """
    from PIL import Image
    import tempfile, pathlib
    folder = pathlib.Path(tempfile.mkdtemp())
    side = {side}
    rng = np.random.default_rng(0)
    gray = np.where(rng.random((side, side)) < 0.2, 0, np.where(rng.random((side, side)) < 0.1, 205, 254))
    gray = gray.astype(np.uint8)
    files = {{}}
    Image.fromarray(gray).save(folder / "gray.png"); files["png gray"] = folder / "gray.png"
    Image.fromarray(gray).save(folder / "gray.pgm"); files["pgm"] = folder / "gray.pgm"
    rgba = np.dstack([gray, gray, gray, np.full_like(gray, 255)])
    Image.fromarray(rgba).save(folder / "rgba.png"); files["png rgba"] = folder / "rgba.png"
    np.save(folder / "free.npy", gray == 254); files["npy bool"] = folder / "free.npy"
    np.save(folder / "occ.npy", np.where(gray == 254, 0, 100).astype(np.int8)); files["npy int8"] = folder / "occ.npy"
    text = "\\n".join("".join(row) for row in np.where(gray == 254, ".", "@"))
    (folder / "m.map").write_text(f"type octile\\nheight {{side}}\\nwidth {{side}}\\nmap\\n{{text}}\\n")
    files["movingai"] = folder / "m.map"
    del rgba, text
    # trinary mode averages alpha in: (3 g + 255) / 4 is free for g = 205 (ROS map_server)
    rgba_free = (255 - (3 * gray.astype(float) + 255) / 4) / 255 < 0.196
    for name, path in files.items():
        peak, grid = peak_growth(lambda: gridcov.load_map(path))
        assert (grid.free == (rgba_free if name == "png rgba" else gray == 254)).all(), name
        out[name] = {{"peak": peak, "cells": side * side}}
        del grid
"""

# Peak bytes per cell while loading, as gridcov/maps.py documents them.
LOADER_BYTES_PER_CELL = {"png gray": 5, "pgm": 5, "png rgba": 13, "npy bool": 6, "npy int8": 6, "movingai": 8}


def check_loader_figures(results: dict) -> None:
    for name, r in results.items():
        assert r["peak"] <= LOADER_BYTES_PER_CELL[name] * r["cells"] + 2 * 2 ** 20, (name, r)


def test_loaders_memory_within_documented_figure():
    check_loader_figures(measure(LOADERS.format(side=2048)))


# -- the large maps themselves (pytest -m slow) ----------------------------------------------
def _report(title: str, results: dict) -> None:
    print(f"\n{title}")
    for key, r in results.items():
        extra = f", estimate {r['estimate'] / 2 ** 20:.0f} MiB" if "estimate" in r else ""
        print(f"  {key:20s} peak {r['peak'] / 2 ** 20:7.0f} MiB = {r['peak'] / r['cells']:5.2f} bytes/cell{extra}")


@pytest.mark.slow
@pytest.mark.parametrize("side", [4096, 8192])
def test_large_partitions(side):
    configs = [("dijkstra", False), ("fmm", False)] + ([("dijkstra", True), ("fmm", True)] if side == 4096 else [])
    results = measure(PARTITIONS.format(side=side, configs=configs), timeout=3600)
    _report(f"partition peak memory, {side} x {side}", results)
    check_partition_figures(results, side)


@pytest.mark.slow
def test_large_coverage_step():
    results = measure("""
        side = 4096
        grid = gridcov.synthetic.office(side * 0.05, side * 0.05, 0.05)
        start = gridcov.start_positions(grid, 32, seed=3)
        team = gridcov.Coverage(grid, start, max_speed=1.0)
        peak, step = peak_growth(team.step)
        assert grid.is_free(step.new_positions).all()
        out["office step"] = {"peak": peak, "cells": side * side}
    """, timeout=3600)
    _report("one coverage step on a 4096 x 4096 office", results)
    # a partition (20 bytes per cell with its density) and the controller's own state
    assert results["office step"]["peak"] <= 26 * results["office step"]["cells"]


@pytest.mark.slow
def test_large_loaders():
    results = measure(LOADERS.format(side=8192), timeout=3600)
    _report("loader peak memory, 8192 x 8192", results)
    check_loader_figures(results)


@pytest.mark.slow
def test_map_beyond_the_budget_is_refused_with_its_figures():
    results = measure("""
        def attempt(grid):
            try:
                gridcov.geodesic_voronoi(grid, [[1.0, 1.0]], method="fmm")
            except gridcov.MemoryLimitError as exc:
                return str(exc)

        gridcov.config.MAX_CELLS = 2 ** 36
        free = np.lib.stride_tricks.as_strided(np.ones(1, bool), (40000, 40000), (0, 0))
        grid = gridcov.GridMap(free, 0.05)           # 1.6 GB of mask: the map itself fits
        gridcov.config.MEMORY_BUDGET = 16 * 10 ** 9
        peak, message = peak_growth(lambda: attempt(grid))
        out["message"], out["peak"] = message, peak
    """, timeout=3600)
    assert results["peak"] < 2 ** 20
    assert "fmm partition of the 40000 x 40000 map (1600000000 cells) needs about 35.2 GB" in results["message"]
