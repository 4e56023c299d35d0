"""What a distributed run returns, and the check of what its robots used against what
the radio delivered to them."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..grid import GridMap
from ..partition import Partition
from ..stepping import Trajectory
from . import messages as msg
from .medium import COUNTERS


@dataclass(frozen=True, eq=False, repr=False)
class DistributedRun(Trajectory):
    """A distributed run. Index t of ``positions``, ``costs`` and ``alive`` is the state
    after t steps; per-step arrays (T, N) are indexed by step and robot. Shaped like
    :class:`gridcov.CoverageRun` where the two overlap.

    Attributes
    ----------
    grid : GridMap
    positions : (T + 1, N, 2) ndarray
        A failed robot keeps its last position.
    costs : (T + 1,) ndarray
        H of the live robots with the true density (H_r with a radius, minus the detection
        value with ``objective="detection"``).
    goals : (T, N, 2) ndarray
        NaN for robots not alive.
    moved : (T, N) ndarray
    alive : (T + 1, N) ndarray of bool
        Live at state t (a robot whose fault is at step t is dead from t).
    partition : Partition
        The true partition of the live robots at the end.
    converged : bool
    converged_step : int or None
    best_step : int
    dt : float
    messages : dict
        Name -> (T, N) int64: messages and bytes sent and received, copies lost, unreachable.
    window_cells : (T, N) ndarray
        Cells of each robot's Dijkstra window (0 when not alive).
    attempts : (T, N) ndarray
        Windows tried before one was certified.
    compute_s, agent_s : (T, N) ndarray
        Seconds of cell, goal and motion computation; seconds in the robot's code, messages included.
    overlap_fraction, gap_fraction, mismatch_fraction : (T,) ndarray
        Reachable free cells claimed by two robots or more; by none; not by exactly their true owner.
    known_fraction : (T, N) ndarray or None
        Sensed mode: the free cells a robot knows the density on.
    cells, provenance, deliveries : optional
        With ``record=True``: per step and robot (Region or None, distances); robot ->
        [(step, phase, datum, sender, delivery, value)]; delivery id -> medium.Delivery.
    settings, timings : dict
    stop_reason : str
        As :class:`gridcov.CoverageRun`: ``"settled"``, ``"cycle"`` or ``"steps"``.
    cycle : (int, int) or None
    stage_steps : tuple
        As :class:`gridcov.CoverageRun` (``objective="detection"``).
    detection, covered_fraction : (T + 1,) ndarray or None
        With a sensing model: its values for the live robots at each state.
    """

    grid: GridMap
    positions: np.ndarray
    costs: np.ndarray
    goals: np.ndarray
    moved: np.ndarray
    alive: np.ndarray
    partition: Partition
    converged: bool
    converged_step: int | None
    best_step: int
    dt: float
    messages: dict
    window_cells: np.ndarray
    attempts: np.ndarray
    compute_s: np.ndarray
    agent_s: np.ndarray
    overlap_fraction: np.ndarray
    gap_fraction: np.ndarray
    mismatch_fraction: np.ndarray
    known_fraction: np.ndarray | None = None
    cells: tuple | None = None
    provenance: dict | None = None
    deliveries: dict | None = None
    settings: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)
    stop_reason: str = "steps"
    cycle: tuple | None = None
    stage_steps: tuple = ()
    detection: np.ndarray | None = None
    covered_fraction: np.ndarray | None = None
    lost: dict = field(default_factory=dict)   # processes: robot -> (step, what happened to its process)

    def __repr__(self) -> str:
        per = self.message_summary()
        lines = super().__repr__()[:-1]
        return (f"{lines};\n    {int(self.alive[-1].sum())} of {self.alive.shape[1]} robots alive at the end, "
                f"{per['sent_messages']:.3g} messages ({per['sent_bytes']:.4g} B) sent per robot per step)")

    def message_summary(self) -> dict:
        """Means per live robot per step: messages and bytes sent and received, copies lost."""
        live = self.alive[:-1]
        count = max(1, int(live.sum()))
        return {name: float(self.messages[name][live].sum() / count) for name in COUNTERS}


def verify_provenance(run: DistributedRun) -> list[str]:
    """Every datum a robot used against what the medium delivered to it: the delivery must
    exist, be addressed to that robot, come from the named sender, have arrived no later
    than the phase that used it, and carry the value used. Returns the violations."""
    if run.provenance is None or run.deliveries is None:
        raise InputError("run: verify_provenance needs a run made with record=True")
    bad = []
    for robot, records in run.provenance.items():
        for step, phase, datum, sender, delivery, value in records:
            d = run.deliveries.get(delivery)
            where = f"robot {robot} step {step} phase {phase} {datum} from {sender} (delivery {delivery})"
            if d is None:
                bad.append(f"{where}: never delivered")
                continue
            if d.recipient != robot:
                bad.append(f"{where}: delivered to robot {d.recipient}")
            if d.sender != sender:
                bad.append(f"{where}: sent by robot {d.sender}")
            if d.delivered > (step, phase):
                bad.append(f"{where}: arrived later, at step {d.delivered[0]} phase {d.delivered[1]}")
            m = msg.decode(d.payload)
            said = {"position": m.position, "cell": None if m.region is None else m.region.count,
                    "handover": m.count, "proposal": m.gain}.get(datum, "?")
            if datum == "position":
                said = None if said is None else (float(said[0]), float(said[1]))
            elif datum == "relayed position":
                said = next(((j, float(xy[0]), float(xy[1])) for j, _, xy, _ in m.entries or () if j == value[0]),
                            None)
            if said != value:
                bad.append(f"{where}: used {value!r} but the message said {said!r}")
    return bad


__all__ = ["DistributedRun", "verify_provenance"]
