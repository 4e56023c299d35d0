"""gridcov: geodesic multi-robot coverage control on occupancy-grid maps."""

from . import config, density, synthetic
from .errors import (CellLimitError, DensityError, GridcovError, InputError, MapFileError,
                     MapFormatError, MemoryLimitError, OutputExistsError, SiteError, GridcovWarning)
from .grid import GridMap
from .maps import load_map, save_map
from .partition import Partition, geodesic_voronoi
from .coverage import Coverage, CoverageRun, Sensing, lloyd, start_positions

__version__ = "0.1.0"

__all__ = [
    "GridMap", "load_map", "save_map", "geodesic_voronoi", "Partition", "lloyd", "Coverage", "CoverageRun", "Sensing",
    "start_positions", "density", "synthetic", "config",
    "GridcovError", "InputError", "MapFormatError", "MapFileError", "SiteError",
    "DensityError", "CellLimitError", "MemoryLimitError", "OutputExistsError", "GridcovWarning", "__version__",
]
