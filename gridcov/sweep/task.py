"""One task, in a worker: its scenario's inputs built as ``gridcov run`` builds them,
the same team stepped through the same loop and stop rule, and its result columns (or,
with outputs, its run folder written, resumed or read back). A failed task is a result,
never the end of the sweep."""

from __future__ import annotations

import os
import time
import traceback
from pathlib import Path

from .. import __version__
from ..errors import GridcovError, ResumeError
from ..provenance import utc_now
from ..runner import prepare, read_summary, resume_run, run_scenario
from ..scenario import Scenario
from ..stepping import RunRecord, iter_steps


def run_task(scenario: Scenario, out_dir=None) -> dict:
    """Run one task here and return its result columns (never raises for a failed task).

    Without ``out_dir`` only the numbers are computed; with it the run's folder is
    written (or resumed, or read back when it is complete).
    """
    t0 = time.perf_counter()
    result = {"worker": _worker_name(), "gridcov": __version__}
    try:
        if out_dir is None:
            result.update(_compute(scenario))
        else:
            result.update(_run_folder(scenario, Path(out_dir)))
        result.update(status="ok", error=None)
    except Exception as exc:        # a failed task is a result, not the end of the sweep
        result.update(status="failed", error=one_line(exc))
        if not isinstance(exc, GridcovError):
            result["traceback"] = traceback.format_exc()
    result.update(wall_s=time.perf_counter() - t0, finished=utc_now())
    return result


def one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def _worker_name() -> str:
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):
        import socket

        return f"{socket.gethostname()}:{os.getpid()}"


def _compute(scenario: Scenario) -> dict:
    """Step the scenario's controller under ``gridcov run``'s stopping rule; the numbers only."""
    inputs = prepare(scenario)
    motion = scenario.motion
    record = RunRecord(inputs.start, tol=inputs.tol, patience=motion.patience, keep=(), stages=inputs.stages)
    for _ in iter_steps(inputs.controller(inputs.start), record, motion.iterations, sensing=inputs.sensing):
        pass
    detection, covered = record.final[1:] if inputs.sensing is not None else (None, None)
    return _metrics(record.initial_cost, record.costs[-1], record.best_cost, record.steps, record.rule.converged_step,
                    covered, detection, record.distance_m, inputs.grid.free_count, record.rule.reason)


def _metrics(initial, final, best, steps, converged_step, covered, detection, distance, free_cells,
             stop_reason) -> dict:
    return {"initial_cost": float(initial), "final_cost": float(final),
            "improvement": 1.0 - final / initial if initial > 0 else None, "best_cost": float(best),
            "steps": int(steps), "converged": converged_step is not None, "converged_step": converged_step,
            "stop_reason": stop_reason,
            "covered_fraction": covered, "detection": detection, "distance_m": float(distance),
            "free_cells": int(free_cells)}


def _run_folder(scenario: Scenario, out: Path) -> dict:
    summary = None
    if (out / "summary.json").exists():
        try:
            summary = read_summary(out)
        except ResumeError:
            summary = None      # claim_folder below refuses what is not a run folder
    if summary is not None and summary.get("status") == "complete":
        pass                    # finished before its row was written (the folder is named by the task's id)
    elif summary is not None and summary.get("status") == "partial":
        try:
            summary = resume_run(out, scenario=scenario).summary
        except ResumeError:
            summary = run_scenario(scenario, out, overwrite=True).summary
    else:
        summary = run_scenario(scenario, out, overwrite=summary is not None).summary
    metrics = _metrics(summary["initial_cost"], summary["final_cost"], summary["best_cost"], summary["steps"],
                       summary["converged_step"], summary.get("final_covered_fraction"),
                       summary.get("final_detection"), summary["distance_travelled_m"],
                       summary["inputs"]["map"]["used"]["free_cells"], summary["stop_reason"])
    metrics["out_dir"] = f"runs/{out.name}"
    return metrics


__all__ = ["run_task", "one_line"]
