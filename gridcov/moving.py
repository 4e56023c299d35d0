"""Densities that move: phi(q, t).

Three kinds, each a :class:`MovingDensity` whose :meth:`~MovingDensity.at` gives the
density field at a time in seconds, made and checked as :mod:`gridcov.density` makes
static ones (finite, non-negative, zero on obstacles, some mass on free space):

* :class:`DensityFunction`: from a callable ``f(x, y, t)`` on arrays of cell centres;
* :class:`DensityFrames`: a sequence of (H, W) frames with their times, linearly
  interpolated between them and held before the first and after the last;
* :class:`MovingGaussians`: Gaussian hotspots whose means travel along polylines at
  given speeds (stopping at the end, looping, or going back and forth).

The controller (:class:`gridcov.Coverage`) takes any of them as ``density=`` and uses
the field at each step's time. A density that does not move (a speed of 0, equal
frames, an f that ignores t) gives bit for bit the fields, and so the run, of the
static density it stands for.
"""

from __future__ import annotations

import hashlib
import math

import numpy as np

from . import density as static
from .choices import PATH_MODES
from ._validate import as_points, finite_real, positive_number
from .errors import DensityError, InputError, describe
from .grid import GridMap
from .weighted import real_numbers



class MovingDensity:
    """A density that changes with time; :meth:`at` gives its field at ``t`` seconds."""

    def at(self, grid: GridMap, t: float) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def check(self, grid: GridMap) -> None:
        """Check what can be checked before a run (shapes, the field at t = 0)."""
        self.at(grid, 0.0)


def field_key(phi: np.ndarray) -> bytes:
    """A digest of a density field's bits: equal fields, equal keys (for the stop rule)."""
    return hashlib.blake2b(np.ascontiguousarray(phi).data, digest_size=16).digest()


def _time(t, name: str = "t") -> float:
    if not finite_real(t):
        raise InputError(f"{name}: expected a finite time in seconds, got {describe(t)}")
    return float(t)


class DensityFunction(MovingDensity):
    """phi from ``func(x, y, t)``, called with (H, W) arrays of cell-centre coordinates
    (world metres) and the time in seconds."""

    def __init__(self, func):
        if not callable(func):
            raise DensityError(f"density: expected a callable f(x, y, t), got {describe(func)}")
        self.func = func

    def at(self, grid: GridMap, t: float) -> np.ndarray:
        t = _time(t)
        return static.from_callable(grid, lambda x, y: self.func(x, y, t))


class DensityFrames(MovingDensity):
    """Density frames with their times: ``frames`` (K, H, W) array_like (or K arrays)
    of finite non-negative values, ``times`` (K,) strictly increasing seconds. Between
    two frames the field is interpolated linearly; before the first and after the last
    it is that frame. Each frame must have the map's shape and some mass on free space."""

    def __init__(self, frames, times):
        try:
            stack = np.asarray(frames, dtype=np.float64)
        except (TypeError, ValueError):
            raise DensityError(f"frames: expected a (K, H, W) array of numbers, got {describe(frames)}") from None
        if stack.ndim != 3 or len(stack) == 0:
            raise DensityError(f"frames: expected a (K, H, W) array (K frames of the map's shape), "
                               f"got shape {stack.shape}")
        try:
            ts = np.asarray(times, dtype=np.float64)
        except (TypeError, ValueError):
            raise DensityError(f"times: expected {len(stack)} times in seconds, got {describe(times)}") from None
        if ts.shape != (len(stack),):
            raise DensityError(f"times: expected {len(stack)} times (one per frame), got {describe(times)}")
        if not np.isfinite(ts).all() or (np.diff(ts) <= 0).any():
            raise DensityError(f"times: expected strictly increasing finite times, got {describe(times)}")
        self.frames = stack
        self.times = ts
        self._checked: dict = {}

    def _prepared(self, grid: GridMap) -> list:
        entry = self._checked.get(id(grid))
        if entry is None or entry[0] is not grid:
            if self.frames.shape[1:] != grid.shape:
                raise DensityError(f"frames: each frame must have the map's shape {grid.shape}, got "
                                   f"{self.frames.shape[1:]}")
            made = []
            for k, frame in enumerate(self.frames):
                try:
                    made.append(static.from_array(grid, frame))
                except DensityError as exc:
                    raise DensityError(f"frames[{k}]: {str(exc).split(': ', 1)[-1]}") from None
            same_as_next = [np.array_equal(made[k], made[k + 1]) for k in range(len(made) - 1)]
            entry = (grid, made, same_as_next)
            self._checked = {id(grid): entry}
        return entry

    def check(self, grid: GridMap) -> None:
        self._prepared(grid)

    def at(self, grid: GridMap, t: float) -> np.ndarray:
        t = _time(t)
        _, made, same_as_next = self._prepared(grid)
        k = int(np.searchsorted(self.times, t, side="right")) - 1
        if k < 0:
            return made[0]
        if k >= len(made) - 1 or t == self.times[k] or same_as_next[k]:
            return made[k]
        a = (t - self.times[k]) / (self.times[k + 1] - self.times[k])
        return static.from_array(grid, (1.0 - a) * made[k] + a * made[k + 1])


class MovingGaussians(MovingDensity):
    """Gaussian hotspots whose means move along polylines.

    Parameters
    ----------
    paths : list of (K_i, 2) array_like, or one (K, 2) array_like
        Each hotspot's path in world metres (one point: it stays there); a single
        list of [x, y] points is one hotspot's path.
    sigma, cov, weights, baseline
        As in :func:`gridcov.density.gaussian_mixture` (one per hotspot, or one for all).
    speed : float or (M,) array_like
        Metres per second along each path (0: the hotspot stays at its first point).
    mode : {"stop", "loop", "bounce"}
        At the end of its path a hotspot stops, starts again from the first point, or
        turns back.
    """

    def __init__(self, paths, *, sigma=None, cov=None, weights=None, baseline: float = 0.0, speed=1.0,
                 mode: str = "stop"):
        single = real_numbers(paths)
        if single is not None and single.ndim == 2:      # one polyline [[x, y], ...]
            paths = [single]
        if isinstance(paths, (str, bytes)) or not hasattr(paths, "__len__") or len(paths) == 0:
            raise DensityError(f"paths: expected a list of polylines [[x, y], ...] (metres), got {describe(paths)}")
        self.paths = []
        for k, p in enumerate(paths):
            pts = as_points(p, f"paths[{k}]")
            if not np.isfinite(pts).all():
                raise DensityError(f"paths[{k}]: expected finite (x, y) points, got {describe(p)}")
            self.paths.append(pts)
        m = len(self.paths)
        try:
            s = np.asarray(speed, dtype=np.float64)
        except (TypeError, ValueError):
            s = None
        if s is None or s.ndim > 1 or (s.ndim == 1 and len(s) != m) or not (np.isfinite(s) & (s >= 0)).all():
            raise DensityError(f"speed: expected a number >= 0 or {m} of them (m/s), got {describe(speed)}")
        self.speed = np.broadcast_to(s, (m,)).copy()
        if mode not in PATH_MODES:
            raise InputError(f"mode: expected one of {', '.join(PATH_MODES)}, got {describe(mode)}")
        self.mode = mode
        self.sigma, self.cov, self.weights = sigma, cov, weights
        self.baseline = positive_number(baseline, "baseline", allow_zero=True)
        self._lengths = [np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(p, axis=0).T))]) for p in self.paths]

    def means(self, t: float) -> np.ndarray:
        """(M, 2) the hotspots' positions at ``t`` seconds (before t = 0: the first points)."""
        t = _time(t)
        out = np.empty((len(self.paths), 2))
        for k, (pts, cum) in enumerate(zip(self.paths, self._lengths)):
            total = cum[-1]
            s = self.speed[k] * max(t, 0.0)
            if s == 0.0 or total == 0.0:
                out[k] = pts[0]
                continue
            if self.mode == "loop":
                s = math.fmod(s, total)
            elif self.mode == "bounce":
                s = math.fmod(s, 2 * total)
                s = 2 * total - s if s > total else s
            s = min(s, total)
            seg = min(int(np.searchsorted(cum, s, side="right")) - 1, len(pts) - 2)
            f = (s - cum[seg]) / (cum[seg + 1] - cum[seg]) if cum[seg + 1] > cum[seg] else 0.0
            out[k] = pts[seg] + f * (pts[seg + 1] - pts[seg])
        return out

    def at(self, grid: GridMap, t: float) -> np.ndarray:
        return static.gaussian_mixture(grid, self.means(t), sigma=self.sigma, cov=self.cov, weights=self.weights,
                                       baseline=self.baseline)


def as_moving(density) -> MovingDensity | None:
    """The density as a MovingDensity (a callable with three positional parameters
    without defaults is ``f(x, y, t)``), or None for a static one."""
    if isinstance(density, MovingDensity):
        return density
    if callable(density) and _positional_parameters(density) >= 3:
        return DensityFunction(density)
    return None


def _positional_parameters(func) -> int:
    import inspect

    try:
        params = inspect.signature(func).parameters.values()
    except (TypeError, ValueError):
        return 0
    kinds = (inspect.Parameter.POSITIONAL_ONLY, inspect.Parameter.POSITIONAL_OR_KEYWORD)
    if any(p.kind == inspect.Parameter.VAR_POSITIONAL for p in params):
        return 0
    return sum(1 for p in params if p.kind in kinds and p.default is inspect.Parameter.empty)


__all__ = ["MovingDensity", "DensityFunction", "DensityFrames", "MovingGaussians", "as_moving", "field_key",
           "PATH_MODES"]
