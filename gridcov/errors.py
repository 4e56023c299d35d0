"""Exceptions raised by gridcov.

Every error a user can cause derives from :class:`GridcovError` and also from the
builtin that fits (``ValueError`` for bad values, ``OSError`` for files), so callers
can catch either. Messages name the input, what was expected and what was found.
"""

from __future__ import annotations

import numbers

import numpy as np


class GridcovError(Exception):
    """Root of every error gridcov raises on purpose."""


class InputError(GridcovError, ValueError):
    """An argument has the wrong type, shape or value."""


class MapFormatError(GridcovError, ValueError):
    """A map file exists but its content is not a map gridcov can read."""


class MapFileError(GridcovError, OSError):
    """A map file is missing or cannot be read."""


class SiteError(InputError):
    """A site (robot position) is not finite, off the map or on an obstacle."""


class DensityError(InputError):
    """A density field is not finite, negative, misshaped or has no mass on free space."""


class CellLimitError(GridcovError, ValueError):
    """A map is larger than the configured cell limit (decompression bombs, memory)."""


class OutputExistsError(GridcovError, FileExistsError):
    """An output file or folder exists and overwriting was not asked for."""


def describe(value, limit: int = 60) -> str:
    """A short, readable rendering of a value for an error message."""
    if isinstance(value, np.ndarray):
        return f"array of shape {value.shape} and dtype {value.dtype}"
    if isinstance(value, (bool, np.bool_)):
        return repr(bool(value))
    if isinstance(value, numbers.Number):
        return repr(value.item() if isinstance(value, np.generic) else value)
    if isinstance(value, (str, bytes)):
        text = repr(value)
        return text if len(text) <= limit else text[: limit - 3] + "..."
    if value is None:
        return "None"
    text = repr(value)
    if len(text) > limit:
        text = f"{type(value).__name__} {text[: limit - 3 - len(type(value).__name__)]}..."
    return text


class GridcovWarning(UserWarning):
    """Something was adjusted on the user's behalf (a site snapped to free space, ...)."""
