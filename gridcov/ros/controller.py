"""The coverage law the ROS node applies to the poses it hears, with no ROS import.

Given the map, the density and the live robots' positions, the goals are those of
:class:`gridcov.Coverage`: each robot's density-weighted centroid, kept in its own
geodesic cell. A robot the node no longer hears is simply left out: its neighbours'
cells grow over the part of the map it had.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np

from ..choices import DEFAULT_METHOD
from ..coverage import Coverage
from ..density import as_density
from ..grid import GridMap
from ..partition import Partition
from ..sensing import Sensing
from ..sites import prepare_sites


@dataclass(frozen=True)
class Goals:
    """What one evaluation gave, for the robots given (in their order)."""

    goals: np.ndarray           # (N, 2) world metres
    positions: np.ndarray       # (N, 2) as used: off-map or blocked poses moved to the nearest free cell
    snapped: np.ndarray         # (N,) bool: which poses were moved so
    partition: Partition

    @property
    def cost(self) -> float:
        return self.partition.cost


@dataclass
class CoverageLaw:
    """The controller's options, as :class:`gridcov.Coverage` takes them."""

    method: str = DEFAULT_METHOD
    centroid: str = "projected"
    sensing: Sensing | None = None
    # further Coverage keyword arguments (one entry per option a later controller adds)
    extra: dict = field(default_factory=dict)

    def coverage_options(self) -> dict:
        return {"method": self.method, "centroid": self.centroid, "sensing": self.sensing, **self.extra}

    def evaluate(self, grid: GridMap, density, positions, *, ascending: bool = False) -> Goals:
        """Goals for robots at ``positions`` (N, 2) on ``grid`` with ``density`` (an
        array on the grid as :func:`gridcov.density.as_density` gives, or None).
        ``ascending``: with ``objective="detection"``, the team has settled and ascends
        the detection value (see :mod:`gridcov.detection`); before, Lloyd's law."""
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")       # the caller reports snapped poses itself
            used, _, snapped = prepare_sites(grid, positions, snap=True, name="poses")
        team = Coverage(grid, used, density=density, incremental=False, **self.coverage_options())
        if ascending:
            team.next_stage()
        part = team.partition
        return Goals(goals=team.goals(part), positions=used, snapped=snapped, partition=part)


def prepared_density(grid: GridMap, density):
    """None (uniform) or the density as an array on ``grid``, checked."""
    return None if density is None else as_density(grid, density)


__all__ = ["CoverageLaw", "Goals", "prepared_density"]
