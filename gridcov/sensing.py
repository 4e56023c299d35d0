"""The paper's detection value: a robot detects with probability f(d) falling with the
distance d along free paths, 0 beyond its sensing radius.

The team's detection value is sum_i integral over V_i of f(d(q, p_i)) phi(q) dq, to be
maximised; the covered fraction is the density's mass within the radius of its robot.
Both are sums over the partition's cells, in the fixed chunk order of the reductions.
Robots that differ may each sense to their own radius (``radius`` one per robot).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._kernels import reduce
from ._parallel import map_chunks, row_chunks
from ._validate import choice, positive_number, radii
from .choices import FALLOFFS
from .errors import InputError, describe
from .partition import Partition


@dataclass(frozen=True)
class Sensing:
    """A robot's detection performance: f(d) falls with distance and is 0 beyond ``radius``.

    ``falloff="exponential"``: f = exp(-d / scale); ``"linear"``: f = 1 - d / radius;
    ``"none"``: f = 1 within the radius. The team's detection value is
    sum_i integral over V_i of f(d(q, p_i)) phi(q) dq, to be maximised.

    ``radius`` (and ``scale``) may be one number per robot, for robots that differ: kept
    as a tuple, and robot i's cell is summed with its own. The default scale is each
    radius / 2; radii all alike are the scalar model bit for bit.
    """

    radius: float | tuple
    falloff: str = "exponential"
    scale: float | tuple | None = None

    def __post_init__(self):
        object.__setattr__(self, "radius", _radius_or_radii(self.radius, "sensing radius"))
        choice(self.falloff, "sensing falloff", FALLOFFS)
        if self.scale is not None:
            scale = _radius_or_radii(self.scale, "sensing scale")
            if isinstance(scale, tuple) and isinstance(self.radius, tuple) and len(scale) != len(self.radius):
                raise InputError(f"sensing scale: expected {len(self.radius)} numbers (one per radius), "
                                 f"got {len(scale)}")
            object.__setattr__(self, "scale", scale)    # unused unless exponential, but never unchecked
        elif self.falloff == "exponential":
            r = self.radius
            object.__setattr__(self, "scale", tuple(v / 2 for v in r) if isinstance(r, tuple) else r / 2)

    @property
    def per_robot(self) -> bool:
        return isinstance(self.radius, tuple)

    def check_team(self, n_robots: int) -> None:
        """Refuse per-robot radii (or scales) whose count is not the team's, in one line."""
        for name, value in (("sensing radius", self.radius), ("sensing scale", self.scale)):
            if isinstance(value, tuple) and len(value) != n_robots:
                raise InputError(f"{name}: expected {n_robots} numbers (one per robot), got {len(value)}")

    def detection(self, partition: Partition) -> float:
        check_partition(partition)
        kind = {"exponential": 1, "linear": 2, "none": 3}[self.falloff]
        return float(self._sums(partition, kind, self.scale or 1.0).sum() * partition.grid.cell_area)

    def covered_fraction(self, partition: Partition) -> float:
        """Fraction of the density's mass within ``radius`` of its robot."""
        check_partition(partition)
        covered = self._sums(partition, 3, 1.0).sum()
        total = float(partition.density.sum())
        return float(covered / total) if total > 0 else 0.0

    def _sums(self, partition: Partition, kind: int, scale) -> np.ndarray:
        n = partition.n_sites
        if self.per_robot or isinstance(scale, tuple):
            self.check_team(n)
        radii = np.broadcast_to(np.asarray(self.radius, np.float64), (n,)).copy()
        scales = np.broadcast_to(np.asarray(scale, np.float64), (n,)).copy()
        return _cost_sum(partition, kind, scales, radii)


def _radius_or_radii(value, name: str):
    """One finite radius > 0 (a float), or one per robot (a tuple of floats), checked as
    gridcov._validate.radii checks the controller's ``radius=``; else a one-line
    InputError naming ``name``."""
    if not isinstance(value, (list, tuple, np.ndarray)) or (isinstance(value, np.ndarray) and value.ndim == 0):
        return positive_number(value, name)
    arr = radii(value, name, len(value)) if len(value) else None
    if arr is None:
        raise InputError(f"{name}: expected a finite number > 0 or one per robot, got {describe(value)}")
    return tuple(float(v) for v in arr)


def check_partition(partition) -> None:
    """Refuse what is not a gridcov.Partition, in one line."""
    if not isinstance(partition, Partition):
        raise InputError(f"partition: expected a gridcov.Partition, got {describe(partition)}")


def _cost_sum(partition: Partition, kind: int, scales: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Per site sums of phi * f(d), site k with its own ``scales[k]`` and ``radii[k]``."""
    h, w = partition.grid.shape
    n = partition.n_sites

    def chunk(start, stop):
        sums = np.zeros(n)
        reduce.accumulate_cost(partition.flat_labels, partition.flat_distance, partition.density,
                               partition.padded_width, start, stop, kind, scales, radii, sums)
        return sums

    return np.sum(map_chunks(chunk, row_chunks(h), len(partition.flat_labels)), axis=0)


__all__ = ["Sensing", "FALLOFFS"]
