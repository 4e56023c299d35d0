"""Running a sweep: its folder, the tasks sent to Dask biggest first, each row written
as it arrives.

Invariants: a row is on disk (``parts/<id>.json``, atomically and synced) as soon as its
task is done, so killing the sweep, or the machine, costs at most the running tasks; a second run of the same
command skips every finished task; a task that raises is recorded with its error and
the sweep goes on (retried only with ``retry_failed``); the folder is written by the
client only, but with outputs the workers write the run folders, so they must see the
sweep folder at the same path.
"""

from __future__ import annotations

import contextlib
import secrets
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from .. import __version__
from .._atomic import temporaries_of, temporary_names
from .._lock import FolderLock, write_error
from .._signals import interruption, sigterm_as_interrupt
from ..errors import GridcovError, InputError, SweepError
from ..provenance import utc_now, versions
from .folder import FORMAT, claim, read_parts, sweep_dir, write_part, write_record
from .spec import Sweep
from .tables import write_tables
from .task import one_line, run_task


class SweepInterrupted(KeyboardInterrupt):
    """A sweep stopped by Ctrl-C or SIGTERM; every finished row is on disk."""

    def __init__(self, message: str, *, out_dir: Path, exit_code: int):
        super().__init__(message)
        self.message = message
        self.out_dir = out_dir
        self.exit_code = exit_code

    def __str__(self) -> str:
        return self.message


@dataclass(frozen=True)
class SweepProgress:
    """Where a session of a sweep is: ``done`` of ``total`` tasks sent this session
    (``failed`` of them failed), ``skipped`` finished before; ``row`` the latest."""

    done: int
    total: int
    failed: int
    skipped: int
    elapsed_s: float
    row: dict | None = None

    @property
    def rate(self) -> float | None:
        """Tasks per second so far this session."""
        return self.done / self.elapsed_s if self.done and self.elapsed_s > 0 else None

    @property
    def eta_s(self) -> float | None:
        return (self.total - self.done) / self.rate if self.rate else None


@dataclass(frozen=True)
class SweepResult:
    """A finished session: the folder, every row of the grid in grid order, and what this
    session computed (task ids), skipped and saw fail; ``seconds`` in all, ``tasks_s``
    from the first task sent to the last row written (without starting the cluster)."""

    out_dir: Path
    rows: list
    computed: tuple
    skipped: tuple
    failed: tuple
    seconds: float
    tasks_s: float
    cluster: str | None
    files: tuple
    notes: dict


def plan(sweep: Sweep, out_dir=None, *, retry_failed: bool = False) -> dict:
    """What a run would do, without starting anything: the folder, the finished and
    failed task ids, ``todo`` the indices (in grid order, an int64 array) of the tasks to
    run, and ``stale`` the finished rows of tasks not in this grid. No task is built; ids
    are computed only when the folder has rows to match."""
    out = sweep_dir(sweep, out_dir)
    parts = read_parts(out) if claim(out) is not None else {}
    if not parts:
        return {"out_dir": out, "finished": set(), "failed": set(), "todo": np.arange(len(sweep.tasks)),
                "stale": 0}
    ids = sweep.tasks.ids()
    done = np.isin(ids, np.array(sorted(parts), dtype="S16"))
    finished = {i.decode() for i in ids[done]}
    failed = {i for i in finished if parts[i].get("status") == "failed"}
    rerun = done & np.isin(ids, np.array(sorted(failed), dtype="S16")) if retry_failed and failed else \
        np.zeros(len(ids), dtype=bool)
    return {"out_dir": out, "finished": finished, "failed": failed, "todo": np.flatnonzero(~done | rerun),
            "stale": len(parts) - len(finished)}


def run_sweep(sweep: Sweep, out_dir=None, *, client=None, scheduler: str | None = None,
              workers: int | None = None, retry_failed: bool = False,
              progress: Callable[[SweepProgress], None] | None = None,
              catch_sigterm: bool = False, connect_timeout: float = 20.0) -> SweepResult:
    """Run every task of the sweep that is not finished in its folder, then write the
    tables and plots.

    Tasks go to ``client`` (a ``distributed.Client``), else to the Dask scheduler at
    ``scheduler``, else to a local cluster of ``workers`` processes (one per core by
    default) started for the sweep and stopped after it; nothing is started when every
    task is finished; a scheduler must answer its handshake within ``connect_timeout``
    seconds. ``progress(SweepProgress)`` is called once before the first task
    and after every task. Ctrl-C (and SIGTERM with ``catch_sigterm``) cancels the
    running tasks, writes the tables of what finished and raises
    :class:`SweepInterrupted`.
    """
    if client is not None and (scheduler is not None or workers is not None):
        raise InputError("client: give a client, or a scheduler address, or a number of local workers")
    if workers is not None and scheduler is not None:
        raise InputError("workers: the number of workers is for a local cluster; a scheduler has its own")
    if not (isinstance(connect_timeout, (int, float)) and 0 < connect_timeout < float("inf")):
        raise InputError(f"connect_timeout: expected a number of seconds > 0, got {connect_timeout!r}")
    t0 = time.perf_counter()
    out = sweep_dir(sweep, out_dir)
    claim(out)                     # a folder that is not a sweep's is refused before anything is created
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise write_error(out, exc, "nothing was written") from None
    with FolderLock(out, "sweep"):
        record = claim(out) or {"format": FORMAT, "name": sweep.name, "sessions": []}
        record.setdefault("sweep_id", secrets.token_hex(16))
        with temporary_names(record["sweep_id"]):
            for folder in (out, out / "parts"):
                for stale in temporaries_of(folder, record["sweep_id"]):   # left by a killed session
                    stale.unlink()
            return _session(sweep, out, record, t0, client, scheduler, workers, retry_failed, progress,
                            catch_sigterm, connect_timeout)


def _session(sweep, out, record, t0, client, scheduler, workers, retry_failed, progress, catch_sigterm,
             connect_timeout):
    state = plan(sweep, out, retry_failed=retry_failed)
    todo = state["todo"]
    skipped = tuple(sorted(state["finished"] - (state["failed"] if retry_failed else set())))
    session = {"started": utc_now(), "tasks": len(sweep.tasks), "to_run": len(todo), "skipped": len(skipped),
               "retry_failed": retry_failed, "status": "running"}
    record.update(name=sweep.name, source=sweep.source, file=sweep.text, tasks=len(sweep.tasks),
                  axes=sweep.axes, outputs=sweep.outputs, versions=versions())
    record["sessions"].append(session)
    write_record(out, record)
    computed, failed = [], []
    status = "finished"
    tasks_s = 0.0
    try:
        with sigterm_as_interrupt(catch_sigterm):
            if len(todo):
                from .._dask import connect

                with connect(client=client, scheduler=scheduler, workers=workers,
                             timeout=connect_timeout) as (dask_client, where):
                    session["cluster"] = where
                    tasks_s = _submit_all(dask_client, sweep, todo, out, len(skipped), computed, failed, progress)
            elif progress is not None:
                progress(SweepProgress(0, 0, 0, len(skipped), 0.0))
    except KeyboardInterrupt as exc:
        status = "interrupted"
        signal_name, code = interruption(exc)
        interrupted = SweepInterrupted(
            f"interrupted by {signal_name} after {len(computed)} of {len(todo)} tasks; every finished row is in "
            f"{out / 'parts'}; run the same command again to continue", out_dir=out, exit_code=code)
    except BaseException as exc:
        status = "failed"
        with contextlib.suppress(Exception):
            write_tables(sweep, out)
        if isinstance(exc, OSError) and not isinstance(exc, GridcovError):
            raise write_error(out, exc, f"kept: every finished row ({len(computed)} of this session) in "
                                        f"{out / 'parts'}; run the same command again once the folder can "
                                        f"be written") from None
        raise
    finally:
        session.update(finished=utc_now(), status=status, computed=len(computed), failed=len(failed),
                       seconds=time.perf_counter() - t0, tasks_s=tasks_s)
        with contextlib.suppress(Exception):
            write_record(out, record)
    try:
        rows, files, notes = write_tables(sweep, out)
    except OSError as exc:
        if isinstance(exc, GridcovError):
            raise
        raise write_error(out, exc, f"kept: every finished row in {out / 'parts'}; run the same command "
                                    f"again to write the tables") from None
    if status == "interrupted":
        raise interrupted
    return SweepResult(out, rows, tuple(computed), skipped, tuple(failed), time.perf_counter() - t0, tasks_s,
                       session.get("cluster"), tuple(files), notes)


#: Tasks in flight per worker thread: the rest wait here, unbuilt, so a grid of a million
#: tasks is never a million scenarios in memory (here or on the scheduler).
IN_FLIGHT_PER_THREAD = 4


def _submit_all(client, sweep: Sweep, todo, out: Path, skipped: int, computed: list, failed: list,
                progress) -> float:
    """Send the tasks, biggest first, a window at a time, and write each row as it
    arrives; returns the seconds."""
    from distributed import as_completed

    t0 = time.perf_counter()
    if progress is not None:
        progress(SweepProgress(0, len(todo), 0, skipped, 0.0))
    nonce = secrets.token_hex(4)     # a key of its own per session: never a cached result
    runs = (out / "runs").resolve()
    todo = np.asarray(todo, dtype=np.int64)
    order = iter(todo[np.lexsort((todo, -sweep.tasks.work()[todo]))].tolist())
    try:
        threads = sum(client.nthreads().values())
    except Exception:  # a client that cannot say: a generous window
        threads = 64
    window = max(16, IN_FLIGHT_PER_THREAD * threads)
    futures = {}
    sent = [0]

    def submit_next() -> bool:
        index = next(order, None)
        if index is None:
            return False
        task = sweep.tasks[index]
        future = client.submit(run_task, task.scenario, str(runs / task.id) if sweep.outputs else None,
                               key=f"gridcov-task-{task.id}-{nonce}", priority=len(todo) - sent[0],
                               pure=False)
        sent[0] += 1
        futures[future] = task
        pending.add(future)
        return True

    pending = as_completed()
    while len(futures) < window and submit_next():
        pass
    try:
        for future in pending:
            task = futures.pop(future)
            if future.status == "finished":
                result = future.result()
            elif future.status == "error":     # the task killed its workers (KilledWorker) or could not start
                result = {"status": "failed", "error": one_line(future.exception()), "worker": None,
                          "gridcov": __version__, "finished": utc_now()}
            else:
                raise SweepError(f"task {task.id} was {future.status} by the cluster (lost the scheduler?); "
                                 f"finished rows are kept; run the sweep again to continue")
            future.release()
            submit_next()
            row = task.row(result)
            write_part(out, row)
            computed.append(task.id)
            if row["status"] == "failed":
                failed.append(task.id)
            if progress is not None:
                progress(SweepProgress(len(computed), len(todo), len(failed), skipped,
                                       time.perf_counter() - t0, row))
    finally:
        if futures:
            client.cancel(list(futures))
    return time.perf_counter() - t0


__all__ = ["run_sweep", "plan", "SweepProgress", "SweepResult", "SweepInterrupted"]
