"""gridcov: geodesic multi-robot coverage control on occupancy-grid maps."""

from . import config, density, distributed, synthetic
from .errors import (CellLimitError, DensityError, GridcovError, InputError, MapFileError,
                     MapFormatError, MemoryLimitError, OutputExistsError, SiteError, GridcovWarning)
from .grid import GridMap
from .maps import load_map, save_map
from .partition import Partition, geodesic_voronoi
from .coverage import Coverage, CoverageRun, Sensing, StopRule, lloyd, start_positions
from .deployment import Assignment, Deployment, assign_goals, deploy

__version__ = "0.1.0"

__all__ = [
    "GridMap", "load_map", "save_map", "distributed", "geodesic_voronoi", "Partition", "lloyd", "Coverage", "CoverageRun", "Sensing", "StopRule",
    "start_positions", "deploy", "Deployment", "assign_goals", "Assignment", "density", "synthetic", "config",
    "GridcovError", "InputError", "MapFormatError", "MapFileError", "SiteError",
    "DensityError", "CellLimitError", "MemoryLimitError", "OutputExistsError", "GridcovWarning", "__version__",
]
