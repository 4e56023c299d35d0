"""What a coverage run returns: :class:`CoverageRun`, the whole run of
:func:`gridcov.lloyd` and :meth:`gridcov.Coverage.run`."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ._validate import readonly
from .balance import DEFAULT_TOL, balanced_from
from .grid import GridMap
from .partition import Partition
from .stepping import RunRecord, Trajectory


@dataclass(frozen=True, eq=False, repr=False)
class CoverageRun(Trajectory):
    """A whole run. Index t of ``positions`` and ``costs`` is the state after t steps.

    Attributes
    ----------
    grid : GridMap
    positions : (T + 1, N, 2) ndarray
        World metres after each step (row 0: the start).
    costs : (T + 1,) ndarray
        The locational cost H at each state (H_r with a radius; minus the detection
        value with ``objective="detection"``).
    goals : (T, N, 2) ndarray
        Each robot's goal at each step.
    moved : (T, N) ndarray
        Metres each robot travelled at each step.
    paths : tuple
        Per step, a tuple of (k, 2) polylines, one per robot.
    partition : Partition
        The partition at the final positions.
    converged : bool
    converged_step : int or None
        The first step from which no robot moved more than ``tol``.
    best_step : int
        The step with the lowest H (``best_cost``, ``best_positions``).
    dt : float
        Seconds per step.
    detection, covered_fraction : (T + 1,) ndarray or None
        With a :class:`gridcov.Sensing` model, its values at each state.
    settings, timings : dict
        The controller's settings; seconds spent.
    stop_reason : str
        ``"settled"``, ``"cycle"`` (see :class:`gridcov.stepping.StopRule`) or ``"steps"``;
        ``stop_words`` says it in words.
    cycle : (int, int) or None
        (the step the robots came back to, the period) when cycling.
    stage_steps : tuple
        ``objective="detection"``: the step after which the ascent began.

    ``run.plot()`` draws the end of the run (a matplotlib figure).
    """

    grid: GridMap
    positions: np.ndarray
    costs: np.ndarray
    goals: np.ndarray
    moved: np.ndarray
    paths: tuple
    partition: Partition
    converged: bool
    converged_step: int | None
    best_step: int
    dt: float
    detection: np.ndarray | None = None
    covered_fraction: np.ndarray | None = None
    settings: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)
    stop_reason: str = "steps"
    cycle: tuple | None = None
    weights: np.ndarray | None = None   # (T + 1, N) the cells' weights at each state (weighted cells)
    shares: np.ndarray | None = None    # (T + 1, N) each robot's share of the mass (weighted cells)
    targets: np.ndarray | None = None   # (N,) the shares balancing aims at (with capacities)
    stage_steps: tuple = ()

    def plot(self, **kwargs):
        """A matplotlib figure of the run's end: the final partition, the robots, their
        goals, starts and trails (keywords as :func:`gridcov.render.partition_figure`)."""
        from .render import run_figure

        return run_figure(self, **kwargs)

    @classmethod
    def from_record(cls, record: RunRecord, grid: GridMap, dt: float, *, sensing: bool, settings: dict,
                    timings: dict, final_weights=None, balancer=None) -> "CoverageRun":
        """The run a finished record describes; ``sensing``: whether it has sensing values;
        ``final_weights``: the weights of the final state, for a weighted team."""
        weighted = {}
        if final_weights is not None:
            final = record.final_partition
            weighted = dict(weights=readonly(np.array(record.extra("weights") + [final_weights])),
                            shares=readonly(np.array(record.extra("shares") + [final.mass / final.mass.sum()])),
                            targets=None if balancer is None else readonly(balancer.target_mass(final) / final.mass.sum()))
        return cls(grid=grid, dt=dt, paths=record.paths, settings=settings, timings=timings,
                   detection=readonly(record.detection) if sensing else None,
                   covered_fraction=readonly(record.covered_fraction) if sensing else None,
                   **record.run_fields(), **weighted)

    @property
    def balanced_step(self) -> int | None:
        """The first step from which every share stayed within the run's ``balance_tol``
        (1 %) of its target (with capacities), else None."""
        return balanced_from(self.shares, self.targets, self.settings.get("balance_tol", DEFAULT_TOL))


__all__ = ["CoverageRun"]
