"""The radio between the robots: who hears whom, when, and what is lost.

A message sent in phase p of step t by a robot reaches every live robot (a broadcast) or
its one recipient that is within ``comm_range`` metres of the sender at sending time, and,
with ``link="line_of_sight"``, sees it along a straight line through free cells. Each
copy is lost with probability ``loss`` and otherwise delivered in phase p + 1 of step
t + delay, ``delay`` a whole number of steps or drawn from an inclusive (low, high) range.
All randomness comes from one generator seeded once and drawn in sending order, so a run
is the same in process and across processes. The medium counts messages and bytes sent
and received by every robot in every step, and can keep a log of every delivery (the
ground truth against which the robots' provenance records are checked).
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

import numpy as np

from .._kernels.common import padded_state, segment_is_free
from .messages import HEADER_BYTES

LINKS = ("euclidean", "line_of_sight")
PHASES = 4     # phases of a step without relaying (see PhasePlan)


@dataclass(frozen=True)
class PhasePlan:
    """The phases of a step. The position phase takes ``rounds`` radio rounds: in the
    first every robot says where it is, in each further one it forwards the positions it
    newly heard (a relay); then come the cell, handover and move phases. A message sent
    in phase p arrives in phase p + 1 (of the step its delay says), so one round is one
    more hop. Without relaying (one round) the phases are 0 position, 1 cell, 2 handover,
    3 move."""

    rounds: int = 1

    @property
    def cell(self) -> int:
        return self.rounds

    @property
    def handover(self) -> int:
        return self.rounds + 1

    @property
    def move(self) -> int:
        return self.rounds + 2

    @property
    def count(self) -> int:
        return self.rounds + 3

    def is_relay(self, k: int) -> bool:
        return 0 < k < self.rounds


@dataclass(frozen=True)
class Delivery:
    """One copy of a message as the medium delivered it."""

    delivery: int
    sender: int
    recipient: int
    sent: tuple[int, int]          # (step, phase)
    delivered: tuple[int, int]
    payload: bytes


COUNTERS = ("sent_messages", "sent_bytes", "received_messages", "received_bytes", "lost", "unreachable")


class Counters:
    """Per step, per robot: messages and bytes sent (a broadcast counts once) and
    received, copies lost, and unicasts whose recipient was out of range."""

    def __init__(self, n: int):
        self.n = n
        self.rows = {name: [] for name in COUNTERS}

    def new_step(self) -> None:
        for rows in self.rows.values():
            rows.append(np.zeros(self.n, dtype=np.int64))

    def add(self, name: str, robot: int, value: int = 1) -> None:
        self.rows[name][-1][robot] += value

    def arrays(self) -> dict:
        """name -> (T, N) int64 array."""
        return {name: np.array(rows, dtype=np.int64).reshape(-1, self.n) for name, rows in self.rows.items()}


class Medium:
    def __init__(self, grid, n_robots: int, *, comm_range: float = math.inf, link: str = "euclidean",
                 delay=0, loss: float = 0.0, seed=0, keep_log: bool = False):
        self.grid = grid
        self.n = n_robots
        self.comm_range = comm_range
        self.link = link
        self.delay = (delay, delay) if isinstance(delay, (int, np.integer)) else (int(delay[0]), int(delay[1]))
        self.loss = loss
        self._rng = np.random.default_rng(seed)
        self._queue: list = []
        self._seq = 0
        self._next_id = 0
        self.counters = Counters(n_robots)
        self.log: dict[int, Delivery] | None = {} if keep_log else None
        self._state = padded_state(grid.free) if link == "line_of_sight" else None
        self._step = -1

    def begin_step(self, t: int) -> None:
        self._step = t
        self.counters.new_step()

    def hears(self, sender: int, positions: np.ndarray, alive: np.ndarray) -> np.ndarray:
        """Ids of the live robots that hear ``sender`` now."""
        d = np.hypot(*(positions - positions[sender]).T)
        ok = alive & (d <= self.comm_range)
        ok[sender] = False
        ids = np.flatnonzero(ok)
        if self.link == "line_of_sight" and len(ids):
            g = self.grid
            rc = g.world_to_grid(positions)
            pw = g.shape[1] + 2
            r0, c0 = rc[sender]
            ids = np.array([j for j in ids if segment_is_free(self._state, pw, r0, c0, rc[j, 0], rc[j, 1])],
                           dtype=np.int64)
        return ids

    def send(self, t: int, phase: int, sender: int, recipient: int | None, payload: bytes,
             positions: np.ndarray, alive: np.ndarray) -> None:
        c = self.counters
        c.add("sent_messages", sender)
        c.add("sent_bytes", sender, len(payload))
        hearing = self.hears(sender, positions, alive)
        if recipient is not None:
            if recipient not in hearing:
                c.add("unreachable", sender)
                return
            hearing = np.array([recipient])
        for j in hearing:
            lost = self.loss > 0 and self._rng.random() < self.loss
            wait = int(self._rng.integers(self.delay[0], self.delay[1] + 1)) if self.delay[1] > self.delay[0] \
                else self.delay[0]
            if lost:
                c.add("lost", sender)
                continue
            heapq.heappush(self._queue, (t + wait, phase + 1, self._seq, int(j), sender, t, phase, payload))
            self._seq += 1

    def due(self, t: int, phase: int, alive: np.ndarray) -> dict[int, list]:
        """Pop every copy due by phase ``phase`` of step ``t``: recipient -> [(id, bytes)]."""
        out: dict[int, list] = {}
        c = self.counters
        while self._queue and (self._queue[0][0], self._queue[0][1]) <= (t, phase):
            _, _, _, j, sender, st, sp, payload = heapq.heappop(self._queue)
            if not alive[j]:
                continue
            delivery = self._next_id
            self._next_id += 1
            out.setdefault(j, []).append((delivery, payload))
            c.add("received_messages", j)
            c.add("received_bytes", j, len(payload))
            if self.log is not None:
                self.log[delivery] = Delivery(delivery, sender, j, (st, sp), (t, phase), payload)
        return out


def alone_note(medium, pos, comm_range, link, limited: bool) -> str:
    """What to say when the radio leaves robots with nobody to hear at the start: each
    takes the whole map for its cell (only its own ball with range-limited cells, where
    at the exact range that is right and nothing is said), and a team that never meets
    stacks up. Empty when every robot hears another."""
    n = len(pos)
    if n < 2 or comm_range == math.inf and link == "euclidean":
        return ""
    alive = np.ones(n, dtype=bool)
    alone = [i for i in range(n) if len(medium.hears(i, pos, alive)) == 0]
    if not alone:
        return ""
    listed = ", ".join(map(str, alone[:10])) + (f" and {len(alone) - 10} more" if len(alone) > 10 else "")
    what = "only its own ball (radius)" if limited else "the whole map alone"
    return (f"comm_range: with {comm_range:g} m ({link}), {len(alone)} of the {n} robots hear no other robot at "
            f"the start (robots {listed}); each will cover {what} until it meets another, and robots that "
            f"never meet one end stacked on the same goal")


__all__ = ["alone_note", "Medium", "Delivery", "Counters", "PhasePlan", "COUNTERS", "LINKS", "PHASES", "HEADER_BYTES"]
