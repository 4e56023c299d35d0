"""Argument coercion and checks shared by the public functions, each with one error text."""

from __future__ import annotations

import math
import numbers

import numpy as np

from .errors import InputError, describe


def as_points(value, name: str, *, allow_empty: bool = False) -> np.ndarray:
    """Coerce a point or a sequence of points to a new (N, 2) float64 array."""
    try:
        raw = np.asarray(value)
        if raw.dtype.kind in "cUSV":  # complex, text, bytes: never coordinates
            raise TypeError
        arr = np.array(raw, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise InputError(f"{name}: expected (x, y) points as an (N, 2) array of numbers, "
                         f"got {describe(value)}") from None
    if arr.ndim == 1 and arr.shape[0] == 2:
        arr = arr.reshape(1, 2)
    if arr.size == 0:
        arr = arr.reshape(0, 2)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise InputError(f"{name}: expected an (N, 2) array of (x, y) points, got shape {arr.shape}")
    if arr.shape[0] == 0 and not allow_empty:
        raise InputError(f"{name}: expected at least one (x, y) point, got none")
    return arr


def as_cells(value, name: str) -> np.ndarray:
    """Coerce a cell or a sequence of (row, col) cells to a new (N, 2) int64 array."""
    try:
        arr = np.array(value)
    except (TypeError, ValueError, OverflowError):
        arr = None
    integral = arr is not None and (np.issubdtype(arr.dtype, np.integer) or arr.size == 0)
    if integral and arr.dtype == np.uint64 and arr.size and arr.max() > np.iinfo(np.int64).max:
        integral = False  # would wrap to negative cells
    if not integral:
        raise InputError(f"{name}: expected (row, col) cells as an (N, 2) array of integers, "
                         f"got {describe(value)}")
    arr = arr.astype(np.int64)
    if arr.ndim == 1 and arr.shape[0] == 2:
        arr = arr.reshape(1, 2)
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise InputError(f"{name}: expected an (N, 2) array of (row, col) cells, got shape {arr.shape}")
    return arr


def _as_float(value) -> float | None:
    """A real number (not a bool) as a float; None for anything else, and for an
    integer too large for a float (which would raise OverflowError)."""
    if not isinstance(value, numbers.Real) or isinstance(value, (bool, np.bool_)):
        return None
    try:
        return float(value)
    except (OverflowError, TypeError, ValueError):
        return None


def finite_real(value) -> bool:
    """Is ``value`` a real number (not a bool) that a float holds finitely?"""
    number = _as_float(value)
    return number is not None and math.isfinite(number)


def positive_number(value, name: str, *, allow_zero: bool = False) -> float:
    """A finite number > 0 (or >= 0 with ``allow_zero``) as a float."""
    number = _as_float(value)
    ok = number is not None and math.isfinite(number) and (number >= 0 if allow_zero else number > 0)
    if ok:
        value = number
    if not ok:
        bound = ">= 0" if allow_zero else "> 0"
        raise InputError(f"{name}: expected a finite number {bound}, got {describe(value)}")
    return value


def fraction(value, name: str) -> float:
    """A finite number in [0, 1] as a float."""
    number = _as_float(value)
    ok = number is not None and 0.0 <= number <= 1.0
    if ok:
        value = number
    if not ok:
        raise InputError(f"{name}: expected a number between 0 and 1, got {describe(value)}")
    return value


def positive_int(value, name: str, *, allow_zero: bool = False) -> int:
    """An integer > 0 (or >= 0 with ``allow_zero``)."""
    ok = isinstance(value, numbers.Integral) and not isinstance(value, (bool, np.bool_))
    if ok:
        value = int(value)
        ok = value >= 0 if allow_zero else value > 0
    if not ok:
        bound = ">= 0" if allow_zero else "> 0"
        raise InputError(f"{name}: expected an integer {bound}, got {describe(value)}")
    return value


def flag(value, name: str) -> bool:
    """A yes/no option: a bool, or the integers 0 and 1."""
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, numbers.Integral) and int(value) in (0, 1):
        return bool(value)
    raise InputError(f"{name}: expected True or False, got {describe(value)}")


def int_choice(value, name: str, options) -> int:
    """One of a fixed set of integers (not a bool, not an array)."""
    if not isinstance(value, numbers.Integral) or isinstance(value, (bool, np.bool_)) \
            or int(value) not in options:
        listed = " or ".join(map(str, options)) if len(options) == 2 else \
            "one of " + ", ".join(map(str, options))
        raise InputError(f"{name}: expected {listed}, got {describe(value)}")
    return int(value)


def choice(value, name: str, options) -> str:
    """One of a fixed set of strings."""
    if not isinstance(value, str) or value not in options:
        listed = ", ".join(repr(o) for o in options)
        raise InputError(f"{name}: expected one of {listed}, got {describe(value)}")
    return value


def seed_rng(seed, name: str = "seed") -> np.random.Generator:
    """A numpy Generator from an int seed, None (seed 0) or a Generator."""
    if isinstance(seed, np.random.Generator):
        return seed
    if seed is None:
        seed = 0
    return np.random.default_rng(positive_int(seed, name, allow_zero=True))


def readonly(arr: np.ndarray) -> np.ndarray:
    """Mark an array read-only and return it (results are immutable)."""
    arr.setflags(write=False)
    return arr


def renamed_arguments(**renames):
    """Decorator: keyword arguments renamed in this release still work for one more, with
    a DeprecationWarning naming the new spelling (``old="new"``)."""
    import functools
    import warnings

    def wrap(func):
        @functools.wraps(func)
        def inner(*args, **kwargs):
            for old, new in renames.items():
                if old in kwargs:
                    if new in kwargs:
                        raise InputError(f"{old}: renamed {new}; give {new} only, got both")
                    warnings.warn(f"{func.__name__}({old}=...) is deprecated; use {new}=...",
                                  DeprecationWarning, stacklevel=2)
                    kwargs[new] = kwargs.pop(old)
            return func(*args, **kwargs)
        return inner
    return wrap


def radii(value, name: str, n: int) -> np.ndarray | None:
    """A sensing or cell radius in metres: one number for every robot or one per robot
    ((n,) array). Returns None for no limit (None or inf) and else an (n,) float64 array.
    Per-robot radii must all be finite (or all inf)."""
    if value is None:
        return None
    number = _as_float(value)
    if number is not None:
        if not (number > 0):   # also NaN
            raise InputError(f"{name}: expected a number > 0 in metres (inf: no limit), got {describe(value)}")
        return None if number == math.inf else np.full(n, number)
    try:        # real numbers only: complex ones are not radii (and numpy would warn)
        raw = np.asarray(value)
        arr = raw.astype(np.float64) if raw.dtype.kind in "biuf" else None
    except (TypeError, ValueError, OverflowError):
        arr = None
    if arr is None or arr.ndim != 1 or isinstance(value, (str, bytes)):
        raise InputError(f"{name}: expected a number > 0 in metres or one per robot, got {describe(value)}")
    if arr.shape != (n,):
        raise InputError(f"{name}: expected one radius per robot ({n}), got {arr.shape[0]}")
    if not (arr > 0).all():
        raise InputError(f"{name}: expected radii > 0 in metres, got {describe(float(arr[~(arr > 0)][0]))}")
    if np.isinf(arr).all():
        return None
    if np.isinf(arr).any():
        raise InputError(f"{name}: expected finite radii per robot (inf only for all of them), got some inf")
    return arr


def radius_setting(site_radius):
    """How a run records radii: None, one number, or the per-robot list."""
    if site_radius is None:
        return None
    return float(site_radius[0]) if (site_radius == site_radius[0]).all() else [float(r) for r in site_radius]
