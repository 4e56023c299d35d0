"""Exceptions raised by gridcov.

Every error a user can cause derives from :class:`GridcovError` and also from the
builtin that fits (``ValueError`` for bad values, ``OSError`` for files), so callers
can catch either. Messages name the input, what was expected and what was found.
"""

from __future__ import annotations

import numbers
import reprlib

import numpy as np


class GridcovError(Exception):
    """Root of every error gridcov raises on purpose."""


class InputError(GridcovError, ValueError):
    """An argument has the wrong type, shape or value."""


class MapFormatError(GridcovError, ValueError):
    """A map file exists but its content is not a map gridcov can read."""


class MapFileError(GridcovError, OSError):
    """A map file is missing or cannot be read (or written)."""


class SiteError(InputError):
    """A site (robot position) is not finite, off the map or on an obstacle."""


class DensityError(InputError):
    """A density field is not finite, negative, misshaped or has no mass on free space."""


class CellLimitError(GridcovError, ValueError):
    """A map is larger than the configured cell limit (decompression bombs, memory)."""


class MemoryLimitError(GridcovError, MemoryError):
    """A computation would need more memory than ``config.MEMORY_BUDGET`` allows.

    Raised before the large allocations are made, naming the bytes needed and the budget."""


class OutputExistsError(GridcovError, FileExistsError):
    """An output file or folder exists and overwriting was not asked for."""


class ResumeError(GridcovError, ValueError):
    """A run folder cannot be resumed (complete, not a run folder, other inputs, ...)."""


class SweepError(GridcovError, OSError):
    """A sweep cannot go on: its folder, its cluster or its scheduler."""


class FolderBusyError(GridcovError, OSError):
    """A run or sweep folder is locked by another live gridcov process."""


class OutputWriteError(GridcovError, OSError):
    """An output could not be written (disk full, read-only folder, no permission).

    Not the user's input at fault: the CLI exits 1. The message names the path, the
    system's reason and what was kept."""

    exit_code = 1


class WaitTimeoutError(GridcovError, TimeoutError):
    """Something gridcov waited for did not answer in time (a scheduler, a robot process)."""


# Bounded rendering of containers: a YAML document can nest shared lists (aliases) so
# that a plain repr would be exponentially long.
_short_repr = reprlib.Repr()
_short_repr.maxlevel = 3
_short_repr.maxlist = _short_repr.maxtuple = _short_repr.maxset = _short_repr.maxdict = 4
_short_repr.maxstring = _short_repr.maxother = 40


def describe(value, limit: int = 60) -> str:
    """A short, readable rendering of a value for an error message."""
    if isinstance(value, np.ndarray):
        return f"array of shape {value.shape} and dtype {value.dtype}"
    if isinstance(value, (bool, np.bool_)):
        return repr(bool(value))
    if isinstance(value, int) and abs(value).bit_length() > 64:
        return f"an integer of {abs(value).bit_length()} bits"  # repr may refuse one so long
    if isinstance(value, numbers.Number):
        try:
            return repr(value.item() if isinstance(value, np.generic) else value)
        except Exception:
            return f"a {type(value).__name__} object"
    if isinstance(value, (str, bytes)):
        text = repr(value[:limit])
        return text if len(text) <= limit and len(value) <= limit else text[: limit - 3] + "..."
    if value is None:
        return "None"
    try:
        text = _short_repr.repr(value)
    except Exception:  # a user object whose repr fails still gets a message
        return f"a {type(value).__name__} object"
    if len(text) > limit:
        text = f"{type(value).__name__} {text[: limit - 3 - len(type(value).__name__)]}..."
    return text


class GridcovWarning(UserWarning):
    """Something was adjusted on the user's behalf (a site snapped to free space, ...)."""
