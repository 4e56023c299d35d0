"""Every robot in its own operating-system process.

Each robot runs the same :class:`RobotAgent` in a process of its own (multiprocessing,
``spawn`` context: a fresh interpreter, nothing inherited). It owns a command queue and a
reply pipe of its own, read in the parent by a thread of its own, so a robot stopped or
killed halfway through an answer holds up nobody else (a shared reply queue has one write
lock, and a reader blocked in one robot's half message). What crosses is the phase
number, the delivered message bytes and, back, the bytes it sends and its telemetry. The medium stays in the parent
(it is the radio: it alone knows where everyone is), so loss and delay are drawn in the
same order as in process and the results are the same to the bit.

Every wait is bounded: the team's start and the first run of each phase (which compiles
or loads the robots' kernels) by ``start_timeout``, every later phase by
``phase_timeout`` seconds. A robot whose process dies is noticed at once, one that does
not answer in time (stopped, hung) at the deadline; either is killed and reported by id
(:class:`RobotLost`, which carries the replies of the others). A robot process watches
its parent and exits when the parent is gone (killed with -9 included), so no robot, and
no resource tracker they keep alive, outlives the run.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import queue
import signal
import threading
import time

from ..errors import GridcovError, WaitTimeoutError
from .team import build_agent

#: Seconds a phase may take before a robot that has not answered is declared lost.
PHASE_TIMEOUT_S = 60.0
#: Seconds the robots may take to start (a fresh interpreter, numba's cache loaded).
START_TIMEOUT_S = 300.0
#: Seconds between a robot's looks at its parent.
WATCH_S = 0.5


class RobotLost(GridcovError, RuntimeError):
    """Robot processes died or did not answer in time.

    ``robots``: their ids; ``reasons``: id -> what happened ("robot 2 (process 123) was
    killed by SIGKILL"); ``replies``: the answers of the robots that did answer; ``run``:
    set by :func:`gridcov.distributed.run`, the finished steps."""

    def __init__(self, message: str, *, robots: set, reasons: dict, replies: dict | None = None):
        super().__init__(message)
        self.robots = robots
        self.reasons = reasons
        self.replies = replies or {}
        self.run = None


def _watch_parent(parent: int) -> None:
    """Exit this robot process as soon as its parent is gone (it is then a child of
    init or of a subreaper, and its parent id changes)."""
    while True:
        if os.getppid() != parent:
            os.kill(os.getpid(), signal.SIGKILL)    # at once: nothing of the run is left to save
        time.sleep(WATCH_S)


def _robot_main(robot_id: int, spec: dict, commands, replies, parent: int) -> None:
    threading.Thread(target=_watch_parent, args=(parent,), name="gridcov-parent-watch", daemon=True).start()
    try:
        agent = build_agent(spec)
        replies.send(("ready", None))
        while True:
            command = commands.get()
            if command[0] == "phase":
                _, k, t, inbox = command
                replies.send(("phase", agent.phase(k, t, inbox)))
            elif command[0] == "finish":
                replies.send(("finish", agent.provenance))
            else:
                return
    except BaseException as exc:  # report, do not hang the parent
        replies.send(("error", f"{type(exc).__name__}: {exc}"))


class Replies:
    """The robots' answers, each robot on a pipe of its own.

    :meth:`add` opens robot ``i``'s pipe and returns its sending end, to hand to the
    robot's process (and then :meth:`started`, which closes the parent's copy, so the pipe
    ends when the robot does). A thread per robot reads its pipe into one local queue;
    :meth:`get` takes from it. A robot stopped or killed mid-answer blocks only its own
    reader, which ends when the robot's process is gone."""

    def __init__(self, ctx):
        self._ctx = ctx
        self._queue = queue.Queue()
        self._senders, self._readers = {}, {}

    def add(self, i: int):
        receiver, sender = self._ctx.Pipe(duplex=False)
        self._senders[i] = sender
        thread = threading.Thread(target=self._read, args=(i, receiver), name=f"gridcov-robot-{i}-replies",
                                  daemon=True)
        thread.start()
        self._readers[i] = thread
        return sender

    def started(self, i: int) -> None:
        self._senders.pop(i).close()

    def _read(self, i: int, receiver) -> None:
        with receiver:
            while True:
                try:
                    got, value = receiver.recv()
                except (EOFError, OSError):      # the robot is gone (a half answer included)
                    return
                self._queue.put((i, got, value))

    def get(self, timeout: float) -> tuple:
        """(robot, kind, value) of the next answer; queue.Empty after ``timeout`` s."""
        return self._queue.get(timeout=timeout)

    def close(self, timeout: float = 10.0) -> None:
        """Wait for the readers, whose robots' processes have ended."""
        for sender in self._senders.values():
            sender.close()
        self._senders.clear()
        for thread in self._readers.values():
            thread.join(timeout=timeout)


class ProcessTeam:
    """One process per robot, spoken to through a command queue and a reply pipe each."""

    def __init__(self, specs: list[dict], *, phase_timeout: float = PHASE_TIMEOUT_S,
                 start_timeout: float = START_TIMEOUT_S):
        ctx = mp.get_context("spawn")
        self.phase_timeout = float(phase_timeout)
        self.start_timeout = float(start_timeout)
        self._warm = set()       # phases run once: the first run of each compiles (or loads) kernels
        self._replies = Replies(ctx)
        self._commands = {}
        self._procs = {}
        try:
            for spec in specs:
                i = spec["robot_id"]
                self._commands[i] = ctx.Queue()
                proc = ctx.Process(target=_robot_main,
                                   args=(i, spec, self._commands[i], self._replies.add(i), os.getpid()),
                                   name=f"gridcov-robot-{i}", daemon=True)
                proc.start()
                self._replies.started(i)
                self._procs[i] = proc
            self._collect(set(self._procs), "ready", "start", float(start_timeout))
        except BaseException:
            self.close()
            raise

    @property
    def pids(self) -> list[int]:
        """Process ids of the robots still in the team, in robot order."""
        return [self._procs[i].pid for i in sorted(self._procs)]

    def _collect(self, robots: set, kind: str, what: str, timeout: float) -> dict:
        """The replies of ``robots``, waiting at most ``timeout`` seconds; robots that die
        or do not answer are killed, dropped from the team and raised as RobotLost."""
        out, lost = {}, {}
        deadline = time.monotonic() + timeout
        while len(out) + len(lost) < len(robots):
            try:
                robot, got, value = self._replies.get(timeout=min(0.2, max(0.0, deadline - time.monotonic())))
            except queue.Empty:
                for i in sorted(robots - set(out) - set(lost)):
                    proc = self._procs[i]
                    if proc.exitcode is not None:
                        lost[i] = f"{self._who(i)} {_ended(proc.exitcode)}", f"in {what}"
                if time.monotonic() >= deadline:
                    for i in sorted(robots - set(out) - set(lost)):
                        lost[i] = (f"{self._who(i)} {_state(self._procs[i].pid)}",
                                   f": it did not answer {what} within {timeout:g} s")
                continue
            if robot not in robots or robot in lost:
                continue             # a late word from a robot already given up
            if got == "error":
                raise GridcovError(f"processes: robot {robot} failed: {value}")
            if got != kind:
                raise GridcovError(f"processes: robot {robot} answered {got!r} where {kind!r} was due")
            out[robot] = value
        if lost:
            for i in lost:
                self._drop(i)
            if kind == "ready":
                hint = ("; a script that starts processes must guard its main code with "
                        "if __name__ == '__main__'") if any(" exited with code 1" in r for r, _ in lost.values()) else ""
                raise WaitTimeoutError("processes: " + "; ".join(r + w for r, w in lost.values()) + hint)
            raise RobotLost("processes: " + "; ".join(r + (" " if w.startswith("in ") else "") + w
                                                      for r, w in lost.values()),
                            robots=set(lost), reasons={i: r for i, (r, _) in lost.items()}, replies=out)
        return out

    def _who(self, i: int) -> str:
        return f"robot {i} (process {self._procs[i].pid})"

    def _drop(self, i: int) -> None:
        proc = self._procs.pop(i)
        if proc.is_alive():
            proc.kill()          # SIGKILL: a stopped process ignores SIGTERM until continued
        proc.join(timeout=10)
        q = self._commands.pop(i)
        q.close()
        q.cancel_join_thread()

    def phase(self, k: int, t: int, inboxes: dict) -> dict:
        for i, inbox in inboxes.items():
            self._commands[i].put(("phase", k, t, inbox))
        timeout = self.phase_timeout if k in self._warm else max(self.phase_timeout, self.start_timeout)
        out = self._collect(set(inboxes), "phase", f"phase {k} of step {t}", timeout)
        self._warm.add(k)
        return out

    def finish(self) -> dict:
        for q in self._commands.values():
            q.put(("finish",))
        return self._collect(set(self._commands), "finish", "the final report", self.phase_timeout)

    def close(self) -> None:
        for q in self._commands.values():
            try:
                q.put(("stop",))
            except (OSError, ValueError):
                pass
        for proc in self._procs.values():
            proc.join(timeout=10)
            if proc.is_alive():
                proc.kill()
                proc.join(timeout=5)
        for q in self._commands.values():
            q.close()
            q.join_thread()
        self._replies.close()


def _ended(code: int) -> str:
    if code < 0:
        try:
            return f"was killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"was killed by signal {-code}"
    return f"exited with code {code}"


def _state(pid: int) -> str:
    """Why a live robot may not answer: stopped, or busy."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            state = f.read().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        state = "?"
    return "is stopped (SIGSTOP?)" if state in ("T", "t") else "is alive but silent"


__all__ = ["ProcessTeam", "RobotLost", "PHASE_TIMEOUT_S", "START_TIMEOUT_S"]
