"""Where a run's record keeps what it remembers: its steps (:class:`MemoryStore`, or the
runner's trajectory files, :class:`gridcov.runner.trajectory.TrajectoryFiles`) and, for
the cycle test of :class:`gridcov.stepping.StopRule`, the states it has seen
(:class:`Visits`)."""

from __future__ import annotations

import hashlib

import numpy as np

class MemoryStore:
    """Where a record keeps its steps by default: in memory, one array per step.

    A store holds the start and, per step, the series of :data:`SERIES` and the
    travelled paths; another store (the runner's trajectory files,
    :class:`gridcov.runner.trajectory.TrajectoryFiles`) keeps them on disk. What a store
    must do is what this one does."""

    def __init__(self, start):
        self._positions = [np.array(start, dtype=np.float64)]
        self._series: dict[str, list] = {name: [] for name in SERIES}
        self._paths: list[tuple] = []

    @property
    def steps(self) -> int:
        return len(self._positions) - 1

    @property
    def n_robots(self) -> int:
        return len(self._positions[0])

    def append(self, values: dict, paths: tuple | None, positions: np.ndarray) -> None:
        """One step: ``values`` (some of SERIES), its paths, then the positions after it
        (last: a step is whole once its positions are in)."""
        for name, value in values.items():
            self._series[name].append(value)
        if paths is not None:
            self._paths.append(paths)
        self._positions.append(positions)

    def truncate(self, steps: int) -> None:
        """Keep the first ``steps`` steps (and what a half recorded step left, dropped)."""
        for series in (*self._series.values(), self._paths):
            del series[steps:]
        del self._positions[steps + 1:]

    def position_at(self, t: int) -> np.ndarray:
        return self._positions[t]

    def positions(self) -> np.ndarray:
        return np.array(self._positions)

    def series(self, name: str) -> np.ndarray:
        return np.array(self._series[name], dtype=np.float64)

    def paths(self):
        return tuple(self._paths)

    def trail(self, robot: int, upto: int) -> np.ndarray:
        return np.concatenate([self._positions[0][robot:robot + 1]] + [p[robot][1:] for p in self._paths[:upto]])


#: The per-step series a record keeps: name -> what each step gives (shapes per step).
SERIES = {"cost": (), "moved": ("n",), "seconds": (), "goals": ("n", 2), "detection": (), "covered_fraction": ()}


class Visits:
    """The last step at which each state was seen, for the cycle test: states are kept
    as 128-bit digests in an open-addressing table (about 40 bytes a step), not as their
    bytes in a dict (a long run of many robots would hold every position it passed)."""

    def __init__(self, capacity: int = 1024):
        self._keys = np.zeros((capacity, 2), dtype=np.uint64)
        self._steps = np.full(capacity, -1, dtype=np.int64)
        self._count = 0

    def _slot(self, key: np.ndarray) -> int:
        mask = len(self._steps) - 1
        i = int(key[0]) & mask
        while self._steps[i] >= 0 and not (self._keys[i, 0] == key[0] and self._keys[i, 1] == key[1]):
            i = (i + 1) & mask
        return i

    @staticmethod
    def _digest(state: bytes) -> np.ndarray:
        return np.frombuffer(hashlib.blake2b(state, digest_size=16).digest(), dtype=np.uint64)

    def get(self, state: bytes):
        i = self._slot(self._digest(state))
        return int(self._steps[i]) if self._steps[i] >= 0 else None

    def set(self, state: bytes, step: int) -> None:
        key = self._digest(state)
        i = self._slot(key)
        if self._steps[i] < 0:
            self._count += 1
            if 2 * self._count > len(self._steps):
                self._grow()
                i = self._slot(key)
        self._keys[i] = key
        self._steps[i] = step

    def _grow(self) -> None:
        keys, steps = self._keys[self._steps >= 0], self._steps[self._steps >= 0]
        self._keys = np.zeros((2 * len(self._steps), 2), dtype=np.uint64)
        self._steps = np.full(len(self._keys), -1, dtype=np.int64)
        for key, step in zip(keys, steps):
            i = self._slot(key)
            self._keys[i] = key
            self._steps[i] = step


__all__ = ["MemoryStore", "SERIES", "Visits"]
