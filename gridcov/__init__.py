"""gridcov: geodesic multi-robot coverage control on occupancy-grid maps.

The names below are imported on first use, so that ``import gridcov.scenario`` (or the
CLI's ``--help``) does not load numba and the kernels.
"""

import importlib

__version__ = "0.1.0"

_EXPORTS = {
    "GridMap": ".grid", "load_map": ".maps", "save_map": ".maps",
    "geodesic_voronoi": ".partition", "Partition": ".partition",
    "lloyd": ".coverage", "Coverage": ".coverage", "CoverageRun": ".coverage", "Sensing": ".coverage",
    "StopRule": ".stepping", "Step": ".stepping",
    "start_positions": ".starts",
    "deploy": ".deployment", "Deployment": ".deployment", "assign_goals": ".assignment",
    "Assignment": ".assignment",
    **{name: ".errors" for name in ("GridcovError", "InputError", "MapFormatError", "MapFileError", "SiteError",
                                    "DensityError", "CellLimitError", "MemoryLimitError", "OutputExistsError",
                                    "GridcovWarning")},
}
_SUBMODULES = ("config", "density", "detection", "distributed", "synthetic")

__all__ = [*_EXPORTS, *_SUBMODULES, "__version__"]


def __getattr__(name):
    if name in _EXPORTS:
        value = getattr(importlib.import_module(_EXPORTS[name], __name__), name)
    elif name in _SUBMODULES:
        value = importlib.import_module(f".{name}", __name__)
    else:
        raise AttributeError(f"module 'gridcov' has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
