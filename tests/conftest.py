"""Shared test fixtures: bundled map paths and small worlds."""

import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
MAPS = ROOT / "maps"
DATA = Path(__file__).resolve().parent / "data"


def pytest_collection_modifyitems(config, items):
    """Slow tests (large maps, whole examples) get an hour each instead of the default
    limit in pyproject.toml."""
    for item in items:
        if item.get_closest_marker("slow") and not item.get_closest_marker("timeout"):
            item.add_marker(pytest.mark.timeout(3600))


@pytest.fixture
def maps_dir():
    return MAPS


@pytest.fixture
def small_free():
    """A 6 x 8 free mask with an L-shaped wall."""
    free = np.ones((6, 8), bool)
    free[1:5, 3] = False
    free[4, 3:7] = False
    return free


@pytest.fixture
def no_mp4_encoder(monkeypatch):
    """OpenCV as on a machine where no MP4 encoder opens."""
    import cv2

    class Closed:
        def __init__(self, *args):
            pass

        def isOpened(self):
            return False

        def release(self):
            pass

    monkeypatch.setattr(cv2, "VideoWriter", Closed)


# CI runs the same examples every time, so main is red only for a real change; the
# "explore" profile draws fresh random examples: pytest --hypothesis-profile=explore
from hypothesis import settings  # noqa: E402

settings.register_profile("default", derandomize=True, print_blob=True)
settings.register_profile("explore", derandomize=False, print_blob=True)
settings.load_profile("default")


def _same_examples_whatever_was_imported():
    """Hypothesis (6.173 here) also draws constants it finds in the local modules that are
    imported when a test runs (gridcov's, benchmarks'), so a derandomized test draws other
    examples in the full suite than alone. Derandomized tests draw without them."""
    try:
        from hypothesis.internal.conjecture import providers
        from hypothesis.internal.constants_ast import Constants
    except ImportError:         # a Hypothesis without local constants
        return
    with_imports = getattr(providers, "_get_local_constants", None)
    if with_imports is None:    # renamed: tests/test_examples_fixed.py says so
        return

    def local_constants():
        return Constants() if settings.default.derandomize else with_imports()

    providers._get_local_constants = local_constants


_same_examples_whatever_was_imported()


def picture(path) -> np.ndarray:
    """A picture's pixels, (H, W, 3) uint8."""
    from PIL import Image

    with Image.open(path) as im:
        return np.asarray(im.convert("RGB"))


def shown_colours(path, min_share: float = 0.002) -> int:
    """How many colours cover at least ``min_share`` of a picture: a blank or one-colour
    picture shows 1 or 2, a map with cells, robots and trails many more."""
    rgb = picture(path).reshape(-1, 3)
    _, counts = np.unique(rgb, axis=0, return_counts=True)
    return int((counts >= min_share * len(rgb)).sum())


def below_title(pixels: np.ndarray) -> np.ndarray:
    """A figure's pixels without the top tenth, where its title is written (two moments
    of a run differ in the title whatever they show)."""
    return pixels[len(pixels) // 10:]


@pytest.fixture(scope="module")
def speck_world():
    """23 x 37 cells at 0.25 m with an odd origin, a wall, a free speck inside an obstacle
    that no site can reach, and its partition by three sites: (grid, partition)."""
    import gridcov

    free = np.ones((23, 37), bool)
    free[5:18, 12:15] = False
    free[0:4, 30:37] = False
    free[1:3, 32:35] = True           # a speck inside the obstacle: unreachable
    grid = gridcov.GridMap(free, 0.25, (-3.0, 1.5))
    sites = grid.cell_to_world([[2, 2], [20, 5], [10, 30]])
    return grid, gridcov.geodesic_voronoi(grid, sites)


def cell_lookup(free, labels, colors) -> np.ndarray:
    """The expected label picture, one cell at a time: the obstacle colour, the unreachable
    colour, or ``colors[label]``."""
    from gridcov import render

    h, w = labels.shape
    out = np.zeros((h, w, 3), np.uint8)
    for r in range(h):
        for c in range(w):
            if not free[r, c]:
                out[r, c] = render.OBSTACLE_RGB
            elif labels[r, c] < 0:
                out[r, c] = render.UNREACHABLE_RGB
            else:
                out[r, c] = colors[labels[r, c]]
    return out


def same_run(a, b):
    """Two coverage runs equal to the bit: positions, costs and how and when they stopped."""
    assert a.positions.tobytes() == b.positions.tobytes()
    assert a.costs.tobytes() == b.costs.tobytes()
    assert a.stop_reason == b.stop_reason and a.converged_step == b.converged_step and a.cycle == b.cycle


def interrupt_at(done, event: str = "step"):
    """A run's progress hook that presses Ctrl-C (raises KeyboardInterrupt) when progress
    ``event`` reaches ``done``."""
    def hook(ev, n, total, detail):
        if ev == event and n == done:
            raise KeyboardInterrupt
    return hook


def run_cli(argv, capsys):
    """``gridcov`` with ``argv`` (any values, made strings) in this process: its exit status
    and what it printed (capsys's (out, err)); a traceback on stderr fails the test."""
    from gridcov.cli import main

    status = main([str(a) for a in argv])
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err
    return status, captured


def sigterm_at(args, marker: str, cwd):
    """``python -m gridcov`` with ``args`` (made strings) in ``cwd``, sent SIGTERM at its
    first stderr line that contains ``marker``: its exit status and the stderr after that line."""
    argv = [sys.executable, "-m", "gridcov", *(str(a) for a in args)]
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    with subprocess.Popen(argv, stderr=subprocess.PIPE, text=True, env=env, cwd=cwd) as proc:
        for line in proc.stderr:
            if marker in line:
                proc.send_signal(signal.SIGTERM)
                break
        rest = proc.stderr.read()
        return proc.wait(timeout=120), rest
