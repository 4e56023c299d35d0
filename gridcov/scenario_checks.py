"""The value checks of scenario keys: each returns the normalised value or raises
:class:`Expected` with what was expected; :mod:`gridcov.scenario` adds the file, the
section, the key and what was given. No numerical imports: parsing loads no kernels."""

from __future__ import annotations

import math
import numbers
from pathlib import Path
from typing import Callable

from .choices import START_MODES
from .errors import InputError

UNLIMITED = "unlimited"


class ScenarioError(InputError):
    """A scenario file or value is malformed: unknown key, wrong type, bad value."""


class Expected(Exception):
    """Raised by a value check with what was expected; the loader adds where and what was given."""


class Nested(Expected):
    """A check of a value inside a value (a key of one [[robots.team]] entry): says
    where inside, and what was given there."""

    def __init__(self, where: str, expected: str, given):
        super().__init__(expected)
        self.where = where
        self.given = given


def is_number(v) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool) and math.isfinite(v)


def number(minimum: float = 0.0, *, allow_equal: bool = False) -> Callable:
    bound = f">= {minimum:g}" if allow_equal else f"> {minimum:g}"

    def check(v):
        if not is_number(v) or not (v >= minimum if allow_equal else v > minimum):
            raise Expected(f"a number {bound}")
        return float(v)
    return check


def integer(minimum: int = 0) -> Callable:
    def check(v):
        if not isinstance(v, numbers.Integral) or isinstance(v, bool) or v < minimum:
            raise Expected(f"an integer >= {minimum}")
        return int(v)
    return check


def boolean(v):
    if not isinstance(v, bool):
        raise Expected("true or false")
    return v


def resize_mode(v):
    if not isinstance(v, bool) and v != "aspect":
        raise Expected('true, false or "aspect"')
    return v


def one_of(options) -> Callable:
    listed = ", ".join(f'"{o}"' for o in options)

    def check(v):
        if not isinstance(v, str) or v not in options:
            raise Expected(f"one of {listed}")
        return v
    return check


def text(v):
    if not isinstance(v, str):
        raise Expected("a string")
    return v


def path(v):
    if not isinstance(v, (str, Path)) or str(v) == "":
        raise Expected("a file path (a string)")
    return Path(v)


def points(v):
    if isinstance(v, (str, bytes)) or not hasattr(v, "__len__") or len(v) == 0 or not all(
            hasattr(p, "__len__") and not isinstance(p, str) and len(p) == 2 and all(map(is_number, p))
            for p in v):
        raise Expected("a list of [x, y] pairs of numbers (metres)")
    return tuple((float(p[0]), float(p[1])) for p in v)


def positive_numbers(v):
    """One number > 0 or a non-empty list of them."""
    if is_number(v) and v > 0:
        return float(v)
    if isinstance(v, (list, tuple)) and v and all(is_number(x) and x > 0 for x in v):
        return tuple(float(x) for x in v)
    raise Expected("a number > 0 or a list of them")


def weights_list(v):
    if isinstance(v, (list, tuple)) and v and all(is_number(x) and x >= 0 for x in v):
        return tuple(float(x) for x in v)
    raise Expected("a list of numbers >= 0")


def covariance(v):
    def matrix(m):
        return (isinstance(m, (list, tuple)) and len(m) == 2 and all(
            isinstance(r, (list, tuple)) and len(r) == 2 and all(map(is_number, r)) for r in m))
    if matrix(v):
        return tuple(tuple(float(x) for x in r) for r in v)
    if isinstance(v, (list, tuple)) and v and all(map(matrix, v)):
        return tuple(tuple(tuple(float(x) for x in r) for r in m) for m in v)
    raise Expected("a 2 x 2 matrix [[a, b], [b, c]] or a list of them (m^2)")


def max_speed(v):
    if v == UNLIMITED:
        return None
    if is_number(v) and v > 0:
        return float(v)
    raise Expected(f'a number > 0 or "{UNLIMITED}"')


def start(v):
    expected = "one of " + ", ".join(f'"{m}"' for m in START_MODES) + " or a list of [x, y] pairs (metres)"
    if isinstance(v, str):
        if v not in START_MODES:
            raise Expected(expected)
        return v
    try:
        return points(v)
    except Expected:
        raise Expected(expected) from None


def polylines(v):
    """A list of paths, each a list of [x, y] pairs (metres)."""
    if isinstance(v, (list, tuple)) and v and all(isinstance(p, (list, tuple)) for p in v):
        try:
            return tuple(points(p) for p in v)
        except Expected:
            pass
    raise Expected("a list of paths, each a list of [x, y] pairs of numbers (metres)")


def speeds(v):
    """One number >= 0 or a non-empty list of them."""
    if is_number(v) and v >= 0:
        return float(v)
    if isinstance(v, (list, tuple)) and v and all(is_number(x) and x >= 0 for x in v):
        return tuple(float(x) for x in v)
    raise Expected("a number >= 0 or a list of them (m/s)")


def paths_list(v):
    if isinstance(v, (list, tuple)) and v:
        return tuple(path(x) for x in v)
    raise Expected("a list of file paths (strings)")


def increasing_times(v):
    if isinstance(v, (list, tuple)) and v and all(is_number(x) for x in v) and \
            all(b > a for a, b in zip(v[:-1], v[1:])):
        return tuple(float(x) for x in v)
    raise Expected("a list of strictly increasing times in seconds")


def finite(v):
    if not is_number(v):
        raise Expected("a finite number")
    return float(v)


def snapshot_times(v):
    if isinstance(v, (list, tuple)) and all(is_number(x) and x >= 0 for x in v):
        return tuple(sorted(set(float(x) for x in v)))
    raise Expected("a list of times >= 0 in seconds")
