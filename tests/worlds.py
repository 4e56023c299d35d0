"""Small map files for the command-line and runner tests."""

import numpy as np

from gridcov import GridMap, save_map, synthetic


def u_world(folder, name="u.yaml", speck=True):
    """The narrow-passage U at 0.1 m (50 x 100 cells), with a free 2 x 2 speck inside the
    wall (a second component) unless ``speck`` is False. Returns the YAML path."""
    grid = synthetic.u_passage(0.1)
    free = np.array(grid.free)
    if speck:
        free[10:12, 48:50] = True
    path = folder / name
    save_map(GridMap(free, grid.resolution, grid.origin), path)
    return path
