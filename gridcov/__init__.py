"""gridcov: geodesic multi-robot coverage control on occupancy-grid maps."""

from . import config, density, synthetic
from .errors import (CellLimitError, DensityError, GridcovError, InputError, MapFileError,
                     MapFormatError, OutputExistsError, SiteError)
from .grid import GridMap
from .maps import load_map, save_map

__version__ = "0.1.0"

__all__ = [
    "GridMap", "load_map", "save_map", "density", "synthetic", "config",
    "GridcovError", "InputError", "MapFormatError", "MapFileError", "SiteError",
    "DensityError", "CellLimitError", "OutputExistsError", "__version__",
]
