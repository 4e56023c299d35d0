"""The one step loop, and what it records: a step, the stopping rule, a run's record.

Everything that steps a team until it stops goes through :func:`iter_steps`:
:meth:`gridcov.Coverage.run` and :meth:`~gridcov.Coverage.iter_steps`, ``gridcov run``
(and its resume), sweep tasks, the distributed observer and deploy's Lloyd phase. A
*team* is anything with ``step() -> Step`` and a ``partition`` at its current positions
(:class:`gridcov.Coverage`, the deploy mode's drive, the distributed observer).

Contract:

* a team may say what it minimises with ``cost_of(partition)`` (the detection
  objective: minus the detection value); otherwise the cost is the partition's; a team
  that works in stages has ``enter_stage(k)``, called with the record's stage before
  each step (so a resumed record puts the team back in its stage);
* a :class:`RunRecord` holds the start and, per step, what :class:`Step` says; index t
  of its positions and costs is the state after t steps; the cost, sensing values and
  timing of a step are recorded in one place (:meth:`RunRecord.add`), and the stopping
  decision is taken there by the record's :class:`StopRule`;
* the loop ends when the rule fires, when the record holds ``iterations`` steps, or
  when the caller stops iterating; only in the first two cases is the final state
  (the partition at the last positions, its cost and sensing values) recorded, so an
  interrupted record is resumed by running the loop again on it;
* best, initial and final costs are taken from the record's costs (the final state
  included), the first lowest being the best.
"""

from __future__ import annotations

import dataclasses
import math
import time
import warnings
from dataclasses import dataclass, field
from typing import Iterator

import numpy as np

from .choices import stop_words
from .partition import Partition
from .stoprule import TOL_CELLS, StopRule, stop_tolerance
from .stores import SERIES, MemoryStore

#: What a record can keep besides positions, costs, moves and timings.
DETAILS = ("goals", "paths", "sensing")


@dataclass(frozen=True, eq=False, repr=False)
class Step:
    """What one step of a team did, as the loop records it.

    Attributes
    ----------
    index : int
        The step's number, from 0.
    positions, new_positions : (N, 2) ndarray
        The robots before and after the move, world metres.
    goals : (N, 2) ndarray
        Each robot's goal.
    moved : (N,) ndarray
        Path length each robot travelled, metres.
    paths : tuple of (k, 2) ndarray
        Per robot, the polyline travelled.
    partition : Partition or None
        The partition at ``positions`` (None in a record read back from a file).
    cost : float
        H at ``positions``.
    detection, covered_fraction : float
        The sensing model's values at ``positions`` (NaN without one).
    seconds : float
        The team's time for the step (partition, goals, move).
    extras : dict
        The team's own per-step numbers, by name.
    adapting : bool
        The team still adapts more than its positions (weights): not settled while True.
    state_key : bytes or None
        What else the next step depends on (weights, a moving density): part of a cycle.
    """

    index: int
    positions: np.ndarray
    goals: np.ndarray
    new_positions: np.ndarray
    moved: np.ndarray
    paths: tuple
    partition: Partition | None
    cost: float
    detection: float = math.nan
    covered_fraction: float = math.nan
    seconds: float = math.nan
    extras: dict = field(default_factory=dict)
    adapting: bool = False
    state_key: bytes | None = None

    def __repr__(self) -> str:
        return (f"Step({self.index}: {len(self.positions)} robots, H = {self.cost:.4g}, "
                f"moved up to {np.max(self.moved, initial=0.0):.3g} m)")


class RunRecord:
    """What a run keeps: the start, then per step its cost, moves, timing and (as
    ``keep`` says) goals, travelled paths and sensing values, the positions after it and
    the team's own extras; the stop rule's state; and once the run ends by itself, the
    final state's cost and sensing values and its partition.

    Arrays are built on demand: ``positions`` (T + 1, N, 2); ``costs``, ``detection``
    and ``covered_fraction`` (T + 1,) once finished, (T,) before; ``goals`` (T, N, 2),
    ``moved`` (T, N), ``step_seconds`` (T,), ``paths`` (T,) tuples of polylines,
    ``extra(name)``. ``keep_best_partition`` also keeps the partition of the lowest cost.
    The steps are kept by ``store`` (default: a :class:`MemoryStore`; the runner keeps
    them in growing files).
    """

    def __init__(self, start, *, tol: float, patience: int, keep=DETAILS, rule: StopRule | None = None,
                 keep_best_partition: bool = False, stages: int = 1, store=None):
        unknown = set(keep) - set(DETAILS)
        if unknown:
            raise ValueError(f"keep: expected some of {', '.join(DETAILS)}, got {sorted(unknown)}")
        self.keep = frozenset(keep)
        self.rule = rule if rule is not None else StopRule(tol, patience, start, stages=stages)
        self.store = store if store is not None else MemoryStore(start)
        self._extras: dict[str, list] = {}
        self._adapting: list[bool] = []
        self._state_keys: list[bytes | None] = []
        self.final: tuple | None = None           # (cost, detection, covered fraction), once finished
        self.final_partition: Partition | None = None
        self.keep_best_partition = keep_best_partition
        self.best_partition: Partition | None = None
        self._lowest = math.inf

    @classmethod
    def replayed(cls, store, *, tol: float, patience: int, final: tuple | None = None, extras: dict | None = None,
                 adapting=None, state_keys=None, start_state: bytes | None = None, stages: int = 1) -> "RunRecord":
        """The record of the steps ``store`` already holds (and the team's per-step
        ``extras``, ``adapting`` flags and ``state_keys``), its stop rule fed them again
        (a resumed run stops where the uninterrupted one would)."""
        start = store.position_at(0)
        record = cls(start, tol=tol, patience=patience, store=store,
                     rule=StopRule(tol, patience, start, start_state=start_state, stages=stages))
        steps = store.steps
        record._extras = {name: list(values[:steps]) for name, values in (extras or {}).items()}
        record._adapting = [bool(a) for a in adapting[:steps]] if adapting is not None else [False] * steps
        record._state_keys = list(state_keys[:steps]) if state_keys is not None else [None] * steps
        moved = store.series("moved").reshape(-1, store.n_robots).max(axis=1, initial=0.0) \
            if steps else np.zeros(0)
        for t in range(steps):
            record.rule.update(math.inf if record._adapting[t] else float(moved[t]), store.position_at(t + 1),
                               record._state_keys[t])
        record.final = final
        return record

    # -- recording -------------------------------------------------------------------------
    @property
    def steps(self) -> int:
        return self.store.steps

    @property
    def stopped(self) -> bool:
        return self.rule.stopped

    @property
    def finished(self) -> bool:
        return self.final is not None

    def add(self, step: Step) -> bool:
        """Record a step; True when the stop rule says the run should stop here."""
        moved = np.array(step.moved, dtype=np.float64)
        values = {"cost": float(step.cost), "moved": moved, "seconds": float(step.seconds)}
        if "goals" in self.keep:
            values["goals"] = np.array(step.goals, dtype=np.float64)
        if "sensing" in self.keep:
            values.update(detection=float(step.detection), covered_fraction=float(step.covered_fraction))
        paths = tuple(np.array(p, dtype=np.float64) for p in step.paths) if "paths" in self.keep else None
        for name, value in step.extras.items():
            self._extras.setdefault(name, []).append(value)
        self._adapting.append(bool(step.adapting))
        self._state_keys.append(step.state_key)
        self._note_best(step.cost, step.partition)
        # the positions last: a record is whole up to the last step whose positions are in
        self.store.append(values, paths, np.array(step.new_positions, dtype=np.float64))
        max_moved = math.inf if step.adapting else moved.max(initial=0.0)
        return self.rule.update(max_moved, step.new_positions, step.state_key)

    def finish(self, partition: Partition, detection: float = math.nan, covered: float = math.nan,
               cost: float | None = None) -> None:
        """Record the final state: its partition and, unless already recorded (a record
        read back finished), its cost (the partition's unless given) and sensing values."""
        self.final_partition = partition
        if self.final is None:
            self.final = (float(partition.cost if cost is None else cost), float(detection), float(covered))
            self._note_best(self.final[0], partition)

    def _note_best(self, cost: float, partition) -> None:
        if self.keep_best_partition and cost < self._lowest:
            self._lowest = cost
            self.best_partition = partition

    def consistent(self) -> None:
        """Drop a step half recorded by an interruption (its positions never came in)."""
        t = self.steps
        self.store.truncate(t)
        for series in (self._adapting, self._state_keys, *self._extras.values()):
            del series[t:]

    # -- arrays ----------------------------------------------------------------------------
    @property
    def positions(self) -> np.ndarray:
        return self.store.positions()

    def position_at(self, t: int) -> np.ndarray:
        """(N, 2) positions after ``t`` steps (-1: the latest)."""
        return self.store.position_at(t if t >= 0 else self.steps + 1 + t)

    @property
    def n_robots(self) -> int:
        return self.store.n_robots

    def _with_final(self, values: np.ndarray, k: int) -> np.ndarray:
        tail = np.array([] if self.final is None else [self.final[k]], dtype=np.float64)
        return np.concatenate([np.asarray(values, dtype=np.float64).reshape(-1), tail])

    def _sensed(self, name: str) -> np.ndarray:
        return self.store.series(name) if "sensing" in self.keep else np.full(self.steps, math.nan)

    @property
    def costs(self) -> np.ndarray:
        return self._with_final(self.store.series("cost"), 0)

    @property
    def detection(self) -> np.ndarray:
        return self._with_final(self._sensed("detection"), 1)

    @property
    def covered_fraction(self) -> np.ndarray:
        return self._with_final(self._sensed("covered_fraction"), 2)

    @property
    def moved(self) -> np.ndarray:
        return self.store.series("moved").reshape(-1, self.n_robots)

    @property
    def goals(self) -> np.ndarray:
        return self.store.series("goals").reshape(-1, self.n_robots, 2)

    @property
    def paths(self):
        return self.store.paths()

    @property
    def step_seconds(self) -> np.ndarray:
        return self.store.series("seconds")

    def extra(self, name: str) -> list:
        """The team's per-step values of ``name``, in step order."""
        return self._extras.get(name, [])

    @property
    def extra_names(self) -> list:
        return list(self._extras)

    @property
    def adapting(self) -> list:
        """Per step, whether the team was still adapting (see :attr:`Step.adapting`)."""
        return list(self._adapting)

    @property
    def state_keys(self) -> list:
        """Per step, the team's :attr:`Step.state_key` (None for a team of positions only)."""
        return list(self._state_keys)

    # -- what a run reports ----------------------------------------------------------------
    @property
    def initial_cost(self) -> float:
        costs = self.costs
        return float(costs[0]) if len(costs) else math.nan

    @property
    def best_step(self) -> int:
        return int(np.argmin(self.costs))

    @property
    def best_cost(self) -> float:
        return float(self.costs[self.best_step])

    @property
    def best_positions(self) -> np.ndarray:
        return np.array(self.position_at(self.best_step))

    @property
    def distance_m(self) -> float:
        """Metres the team travelled in all."""
        return float(self.moved.sum())

    def trails(self, upto: int) -> list[np.ndarray]:
        """Per robot, the polyline travelled in the first ``upto`` steps (needs paths)."""
        return [self.store.trail(i, upto) for i in range(self.n_robots)]

    def timings(self) -> dict:
        seconds = self.step_seconds
        return {"total_s": float(seconds.sum()), "step_median_s": float(np.median(seconds)) if len(seconds) else 0.0}

    def run_fields(self) -> dict:
        """The fields a run result (:class:`gridcov.CoverageRun`, ``DistributedRun``)
        shares with this record, as arrays; the record must be finished."""
        rule = self.rule
        return dict(positions=_readonly(self.positions), costs=_readonly(self.costs),
                    goals=_readonly(self.goals), moved=_readonly(self.moved), partition=self.final_partition,
                    converged=rule.converged_step is not None, converged_step=rule.converged_step,
                    best_step=self.best_step, stop_reason=rule.reason, cycle=rule.cycle,
                    stage_steps=tuple(rule.stage_steps))


def _readonly(arr: np.ndarray) -> np.ndarray:
    arr.setflags(write=False)
    return arr


def iter_steps(team, record: RunRecord, iterations: int, *, sensing=None) -> Iterator[Step]:
    """The step loop: step ``team`` until ``record``'s stop rule fires or it holds
    ``iterations`` steps, yielding each step once it is recorded (with its sensing values
    when the record keeps them, and its time). At that natural end the final state is
    recorded (see :meth:`RunRecord.finish`); a caller that stops iterating early leaves
    the record unfinished, to be continued by looping on it again.

    A record that is already stopped or finished takes no step; the final partition is
    still the team's, at its current positions.
    """
    enter_stage = getattr(team, "enter_stage", None)     # a team that works in stages
    while not record.finished and not record.stopped and record.steps < iterations:
        if enter_stage is not None:
            enter_stage(record.rule.stage)
        t0 = time.perf_counter()
        step = team.step()
        seconds = time.perf_counter() - t0
        values = {"seconds": seconds}
        if sensing is not None and "sensing" in record.keep:
            values.update(detection=sensing.detection(step.partition),
                          covered_fraction=sensing.covered_fraction(step.partition))
        step = dataclasses.replace(step, **values)
        record.add(step)
        yield step
    final = team.partition
    cost = team.cost_of(final) if hasattr(team, "cost_of") else None   # a team's own objective
    if sensing is None or record.finished:
        record.finish(final, cost=cost)
    else:
        record.finish(final, sensing.detection(final), sensing.covered_fraction(final), cost=cost)


class Trajectory:
    """What runs have in common: ``positions`` (T + 1, N, 2), ``costs`` (T + 1,),
    ``best_step`` and ``dt``.

    Names: ``cost`` is a float everywhere (a partition's, a step's, a deployment's);
    ``costs`` is the per-step array of a run, index t the state after t steps.
    """

    @property
    def steps(self) -> int:
        return len(self.positions) - 1

    @property
    def times(self) -> np.ndarray:
        return np.arange(len(self.positions)) * self.dt

    @property
    def final_positions(self) -> np.ndarray:
        return self.positions[-1]

    @property
    def best_positions(self) -> np.ndarray:
        return self.positions[self.best_step]

    @property
    def best_cost(self) -> float:
        return float(self.costs[self.best_step])

    @property
    def initial_cost(self) -> float:
        return float(self.costs[0])

    @property
    def final_cost(self) -> float:
        return float(self.costs[-1])

    @property
    def stop_words(self) -> str:
        """How the run ended: "settled at step N", "in a cycle of period P from step N" or
        "stopped at the step limit N"."""
        return stop_words(self.stop_reason, self.steps, converged_step=self.converged_step, cycle=self.cycle)

    def __repr__(self) -> str:
        h, w = self.grid.shape
        return (f"{type(self).__name__}({len(self.positions[0])} robots, map {h}x{w}, {self.steps} steps of "
                f"{self.dt:g} s, {self.stop_words};\n    H {self.initial_cost:.4g} -> {self.final_cost:.4g}, lowest "
                f"{self.best_cost:.4g} at step {self.best_step}, {float(np.sum(self.moved)):.4g} m travelled)")

    @property
    def cost(self) -> np.ndarray:
        """Deprecated spelling of ``costs`` (the array), kept for one release."""
        warnings.warn("run.cost (the per-step array) is deprecated; use run.costs, or run.final_cost",
                      DeprecationWarning, stacklevel=2)
        return self.costs


__all__ = ["Step", "StopRule", "RunRecord", "MemoryStore", "SERIES", "iter_steps", "Trajectory", "DETAILS", "TOL_CELLS",
           "stop_tolerance", "stop_words"]
