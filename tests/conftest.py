"""Shared test fixtures: bundled map paths and small worlds."""

from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
MAPS = ROOT / "maps"
DATA = Path(__file__).resolve().parent / "data"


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
