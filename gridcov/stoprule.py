"""When a run stops: :class:`StopRule`, the one stopping rule of every step loop (see
:mod:`gridcov.stepping`): settled, in a cycle, or on to a run's next stage; and the
default stop tolerance, a fraction of a cell (:func:`stop_tolerance`)."""

from __future__ import annotations

import numpy as np

from .choices import stop_words
from .stores import Visits

#: The default stop tolerance, in cells: a run has settled when no robot moved more
#: than this fraction of a cell for ``patience`` steps (a tolerance in metres would
#: mean "never" on a coarse map and "at once" on a fine one).
TOL_CELLS = 0.2


def stop_tolerance(tol, resolution: float) -> float:
    """The stop tolerance in metres: ``tol`` when given, else :data:`TOL_CELLS` of a cell."""
    from ._validate import positive_number

    if tol is None:
        return TOL_CELLS * float(resolution)
    return positive_number(tol, "tol", allow_zero=True)


class StopRule:
    """When a run stops; the one rule for the library, ``gridcov run``, sweeps, deploy and
    distributed runs.

    * **settled**: no robot moved more than ``tol`` in ``patience`` steps in a row;
    * **cycle**: the robots stand exactly where they stood ``min_period`` or more steps
      before (a grid Lloyd can hop between the same cells for ever, and would never
      settle); ``key`` says what "where they stood" is (default: the positions' bits);
    * otherwise the run goes on until its step budget ends.

    During the first ``hold`` steps the team may neither settle nor end in a cycle (a
    distributed team that has not heard of a fault yet). A run of ``stages`` stages (the
    detection objective: spread, then ascend) goes on to the next stage where the rule
    would fire, and starts the rule afresh there; ``stage`` says which one it is in.
    Feed it every step with :meth:`update`; it returns True when the run should stop.
    """

    def __init__(self, tol: float, patience: int, start, *, min_period: int = 2, hold: int = 0, key=None,
                 start_state: bytes | None = None, stages: int = 1):
        self.tol = tol
        self.patience = patience
        self.min_period = min_period
        self.hold = hold
        self._key = key if key is not None else position_bits
        self.steps = 0
        self.still = 0
        self.cycle: tuple | None = None     # (step it returned to, period)
        self.start_state = start_state
        self._seen = Visits()             # digests of the states seen, not their bytes
        self._seen.set(self._state(start, start_state), 0)
        self.stages = stages
        self.stage = 0
        self.stage_steps: list[int] = []    # the steps after which a new stage began

    def _state(self, positions, state: bytes | None) -> bytes:
        key = self._key(positions)        # fixed length for a team: key + state is unambiguous
        return key if state is None else key + b"|" + state

    def update(self, max_moved: float, positions, state: bytes | None = None) -> bool:
        """Record a step after which no robot moved more than ``max_moved`` and the
        robots stand at ``positions``, with ``state`` the rest of what the next step
        depends on (see :attr:`Step.state_key`); True when the run should stop here."""
        self.steps += 1
        held = self.steps <= self.hold
        self.still = self.still + 1 if max_moved <= self.tol and not held else 0
        if self.settled:
            return self._stop(positions, state)
        key = self._state(positions, state)
        earlier = self._seen.get(key)
        if earlier is not None and self.steps - earlier >= self.min_period:
            if held:
                return False       # the earlier visit stays the one a cycle is counted from
            self.cycle = (earlier, self.steps - earlier)
            return self._stop(positions, state)
        self._seen.set(key, self.steps)
        return False

    def _stop(self, positions, state) -> bool:
        if self.stage + 1 >= self.stages:
            return True
        self.stage += 1
        self.stage_steps.append(self.steps)
        self.still, self.cycle = 0, None
        self._seen = Visits()
        self._seen.set(self._state(positions, state), self.steps)
        return False

    @property
    def settled(self) -> bool:
        return self.still >= self.patience

    @property
    def stopped(self) -> bool:
        """Has the rule fired (settled, or in a cycle)?"""
        return self.settled or self.cycle is not None

    @property
    def converged_step(self) -> int | None:
        """The first step from which no robot moved more than ``tol``, once settled."""
        return self.steps - self.still if self.settled else None

    @property
    def reason(self) -> str:
        """``"settled"``, ``"cycle"`` or ``"steps"`` (still going, or out of steps)."""
        return "settled" if self.settled else "cycle" if self.cycle is not None else "steps"

    @property
    def words(self) -> str:
        """How the run ended, for people (see :func:`stop_words`)."""
        return stop_words(self.reason, self.steps, converged_step=self.converged_step, cycle=self.cycle)


def position_bits(positions) -> bytes:
    """The default cycle key: the positions' float64 bits."""
    return np.asarray(positions, dtype=np.float64).tobytes()


__all__ = ["StopRule", "position_bits", "stop_tolerance", "TOL_CELLS"]
