"""The paper's detection value: a robot detects with probability f(d) falling with the
distance d along free paths, 0 beyond its sensing radius.

The team's detection value is sum_i integral over V_i of f(d(q, p_i)) phi(q) dq, to be
maximised; the covered fraction is the density's mass within the radius of its robot.
Both are sums over the partition's cells, in the fixed chunk order of the reductions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._kernels import reduce
from ._parallel import map_chunks, row_chunks
from ._validate import choice, positive_number
from .choices import FALLOFFS
from .errors import InputError, describe
from .partition import Partition


@dataclass(frozen=True)
class Sensing:
    """A robot's detection performance: f(d) falls with distance and is 0 beyond ``radius``.

    ``falloff="exponential"``: f = exp(-d / scale); ``"linear"``: f = 1 - d / radius;
    ``"none"``: f = 1 within the radius. The team's detection value is
    sum_i integral over V_i of f(d(q, p_i)) phi(q) dq, to be maximised.
    """

    radius: float
    falloff: str = "exponential"
    scale: float | None = None

    def __post_init__(self):
        object.__setattr__(self, "radius", positive_number(self.radius, "sensing radius"))
        choice(self.falloff, "sensing falloff", FALLOFFS)
        if self.falloff == "exponential":
            object.__setattr__(self, "scale", positive_number(
                self.radius / 2 if self.scale is None else self.scale, "sensing scale"))
        elif self.scale is not None:  # unused by this falloff, but never passed on unchecked
            object.__setattr__(self, "scale", positive_number(self.scale, "sensing scale"))

    def detection(self, partition: Partition) -> float:
        check_partition(partition)
        kind = {"exponential": 1, "linear": 2, "none": 3}[self.falloff]
        return float(_cost_sum(partition, kind, self.scale or 1.0, self.radius).sum()
                     * partition.grid.cell_area)

    def covered_fraction(self, partition: Partition) -> float:
        """Fraction of the density's mass within ``radius`` of its robot."""
        check_partition(partition)
        covered = _cost_sum(partition, 3, 1.0, self.radius).sum()
        total = float(partition.density.sum())
        return float(covered / total) if total > 0 else 0.0


def check_partition(partition) -> None:
    """Refuse what is not a gridcov.Partition, in one line."""
    if not isinstance(partition, Partition):
        raise InputError(f"partition: expected a gridcov.Partition, got {describe(partition)}")


def _cost_sum(partition: Partition, kind: int, scale: float, radius: float) -> np.ndarray:
    h, w = partition.grid.shape
    n = partition.n_sites

    def chunk(start, stop):
        sums = np.zeros(n)
        reduce.accumulate_cost(partition.flat_labels, partition.flat_distance, partition.density,
                               partition.padded_width, start, stop, kind, scale, radius, sums)
        return sums

    return np.sum(map_chunks(chunk, row_chunks(h), len(partition.flat_labels)), axis=0)


__all__ = ["Sensing", "FALLOFFS"]
