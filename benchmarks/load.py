"""What else the machine was doing while a figure was taken.

A figure taken while another process held a core says little about gridcov: on a 2-core
machine a busy neighbour takes one of the two threads' cores. Linux counts, per clock
tick, the CPU time of every process; the machine's busy time (``/proc/stat``) less this
process's and its children's (``/proc/self/stat``) is what the others used. Divided by
the wall time it is the number of cores the others held, on average, while we measured.
Steal time (a hypervisor giving our virtual cores to someone else) counts as others'.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass

_TICK = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100


def cores() -> int:
    """Cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def _machine_busy() -> int | None:
    """Ticks the whole machine spent busy since boot (None where /proc is missing)."""
    try:
        with open("/proc/stat") as fh:
            fields = [int(v) for v in fh.readline().split()[1:]]
    except OSError:  # pragma: no cover - not Linux
        return None
    idle = fields[3] + (fields[4] if len(fields) > 4 else 0)   # idle and iowait
    guest = sum(fields[8:10])     # guest time is counted in user time already
    return sum(fields) - idle - guest


def _own_busy() -> int:
    """Ticks this process, its threads and its waited-for children spent on a CPU."""
    with open("/proc/self/stat") as fh:
        after_name = fh.read().rsplit(")", 1)[1].split()
    utime, stime, cutime, cstime = (int(v) for v in after_name[11:15])
    return utime + stime + cutime + cstime


@dataclass
class Load:
    """Cores the other processes held, on average, over ``seconds`` of wall time (None
    where the machine does not say)."""

    others_cores: float | None
    seconds: float

    def busy(self, limit: float) -> bool:
        return self.others_cores is not None and self.others_cores > limit


class LoadMeter:
    """``with LoadMeter() as meter: ...``; afterwards ``meter.load``."""

    def __enter__(self):
        self._t0 = time.perf_counter()
        self._machine0 = _machine_busy()
        self._own0 = _own_busy() if self._machine0 is not None else 0
        return self

    def __exit__(self, *exc):
        seconds = time.perf_counter() - self._t0
        machine = _machine_busy()
        if machine is None or self._machine0 is None or seconds <= 0:
            self.load = Load(None, seconds)
            return False
        others = (machine - self._machine0) - (_own_busy() - self._own0)
        self.load = Load(max(0.0, others / _TICK / seconds), seconds)
        return False


def others_now(seconds: float = 1.0) -> float | None:
    """Cores the other processes hold over the next ``seconds``."""
    with LoadMeter() as meter:
        time.sleep(seconds)
    return meter.load.others_cores


def wait_for_idle(limit: float, timeout: float) -> float | None:
    """Wait (at most ``timeout`` seconds) until the others hold at most ``limit`` cores
    over one second; returns the last reading."""
    deadline = time.monotonic() + timeout
    while True:
        seen = others_now(1.0)
        if seen is None or seen <= limit or time.monotonic() >= deadline:
            return seen


def loadavg() -> tuple[float, float, float] | None:
    try:
        return os.getloadavg()
    except OSError:  # pragma: no cover
        return None
