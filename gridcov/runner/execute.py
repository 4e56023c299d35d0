"""Running a scenario into its folder, and resuming a partial run.

Invariants: bad inputs fail before anything is written; while the run goes,
``summary.json`` says ``"status": "partial"`` and the record is saved every
``CHECKPOINT_S`` seconds; an interruption (Ctrl-C, SIGTERM with ``catch_sigterm``)
saves what was computed and raises :class:`RunInterrupted`; a resumed run steps the
same team from the last saved positions through the same loop, so it ends exactly where
an uninterrupted run ends.
"""

from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from .. import __version__
from .._atomic import write_lines, write_npz, write_text
from .._signals import interruption, sigterm_as_interrupt
from ..coverage import CoverageRun
from .._lock import write_error
from ..errors import FolderBusyError, GridcovError, OutputExistsError, OutputWriteError, ResumeError
from ..provenance import utc_now, versions
from ..scenario import Scenario
from ..stepping import RunRecord, iter_steps
from .folder import (FILES, TRAJECTORY, RunFolder, checkpoint, claim_folder, inputs_from_folder, load_record,
                     new_record, open_folder, output_dir, prepare_pictures, save_inputs)
from .inputs import Inputs, prepare
from .pictures import Progress, finish, moving, replay, run_pictures

CHECKPOINT_S = 10.0


class RunInterrupted(KeyboardInterrupt):
    """A run stopped by Ctrl-C or SIGTERM after saving what it had."""

    def __init__(self, message: str, *, out_dir: Path, step: int, signal_name: str, exit_code: int):
        super().__init__(message)
        self.message = message
        self.out_dir = out_dir
        self.step = step
        self.signal_name = signal_name
        self.exit_code = exit_code

    def __str__(self) -> str:
        return self.message


@dataclass(frozen=True, eq=False, repr=False)
class RunResult:
    """A finished run.

    Attributes
    ----------
    out_dir : Path
        Its folder.
    summary : dict
        What ``summary.json`` holds.
    coverage : CoverageRun
        The trajectory.
    """

    out_dir: Path
    summary: dict
    coverage: CoverageRun

    def __repr__(self) -> str:
        s = self.summary
        return (f"RunResult({self.out_dir}: {s.get('status')}, {len(s.get('files', {}))} files, "
                f"{s.get('timings', {}).get('total_s', 0.0):.3g} s;\n    {self.coverage!r})")


def run_scenario(scenario: Scenario, out_dir=None, *, overwrite: bool = False, progress: Progress | None = None,
                 catch_sigterm: bool = False, command: list | None = None, source: str = "scenario") -> RunResult:
    """Run a scenario and write its output folder (see :func:`output_dir`).

    ``progress(event, done, total, detail)`` is called during a deployment's search
    (event ``"deploy"``: Lloyd steps used of the budget), after every step (``"step"``)
    and while drawing (``"render"``). Raises :class:`RunInterrupted` after
    saving a partial folder when interrupted (Ctrl-C; SIGTERM with ``catch_sigterm``,
    which needs the main thread), :class:`~gridcov.errors.FolderBusyError` when another
    process writes into the folder, and :class:`~gridcov.errors.OutputWriteError` (what
    was kept) when the disk is full or the folder cannot be written.
    """
    t0 = time.perf_counter()
    out = output_dir(scenario, out_dir)
    with sigterm_as_interrupt(catch_sigterm):
        try:
            inputs = prepare(scenario, source=source, progress=progress)   # bad inputs fail before anything is written
        except KeyboardInterrupt as exc:
            raise _interrupted(exc, out, 0, started=False) from None
        prepare_s = time.perf_counter() - t0
        summary = {
            "status": "partial", "note": "running", "name": scenario.name,
            "scenario": scenario.to_dict(), "seed": scenario.robots.seed, "versions": versions(),
            "command": command, "inputs": inputs.info, "start": inputs.start,
            "sessions": [{"started": utc_now(), "from_step": 0}],
            "timings": {"prepare_s": prepare_s},
        }
        try:
            folder = claim_folder(out, overwrite, summary)
        except KeyboardInterrupt as exc:
            raise _interrupted(exc, out, 0, started=False) from None
        with folder:
            try:
                folder.expect(*input_files(inputs))
                save_inputs(out, inputs)
                record = _new_record(folder, inputs)
            except KeyboardInterrupt as exc:
                summary["note"] = "interrupted before the first step; resuming starts it from the beginning"
                with contextlib.suppress(OSError):
                    folder.save()
                raise _interrupted(exc, out, 0) from None
            except OSError as exc:
                raise _write_failure(exc, folder, 0) from None
            try:
                return _execute(folder, inputs, record, progress, t0)
            finally:
                record.store.close()


def resume_run(out_dir, *, scenario: Scenario | None = None, progress: Progress | None = None,
               catch_sigterm: bool = False, command: list | None = None) -> RunResult:
    """Continue a partial run from its last saved step and finish its folder.

    With ``scenario``, its computing parts must equal the run's (its ``[output]``
    settings replace the run's); otherwise the run's own scenario is used.
    """
    t0 = time.perf_counter()
    out = Path(out_dir)
    with open_folder(out) as folder:
        summary = folder.summary
        if summary.get("status") == "complete":
            raise ResumeError(f"{out}: the run is complete; nothing to resume (run it again with "
                              f"overwrite=True)")
        if summary.get("status") != "partial" or "scenario" not in summary:
            raise ResumeError(f"{out}: holds no run to resume (status {summary.get('status')!r})")
        saved = Scenario.from_dict(summary["scenario"], source=f"{out / 'summary.json'}")
        made_by = summary.get("versions", {}).get("gridcov")
        if made_by != __version__:
            raise ResumeError(f"{out}: made by gridcov {made_by}, this is gridcov {__version__}; a resumed run "
                              f"would not match an uninterrupted one; start a new run")
        if scenario is not None:
            _same_computation(out, saved, scenario)
            saved = replace(saved, output=scenario.output)
            summary["scenario"] = saved.to_dict()
        inputs = inputs_from_folder(out, saved, summary)
        if inputs is None:
            inputs = prepare(saved, source=str(out / "summary.json"))
            summary.update(inputs=inputs.info, start=inputs.start)
        motion = saved.motion
        try:
            record = load_record(out, summary, inputs.tol, motion.patience, writable=True,
                                     stages=inputs.stages) \
                if (out / TRAJECTORY / "positions.npy").exists() else _new_record(folder, inputs)
        except OSError as exc:
            raise _write_failure(exc, folder, 0) from None
        folder.saved_steps = record.steps
        summary.setdefault("sessions", []).append({"started": utc_now(), "from_step": record.steps})
        if command is not None:
            summary["command"] = command
        with sigterm_as_interrupt(catch_sigterm):
            if not (out / "map.yaml").exists():
                try:
                    folder.expect(*input_files(inputs))
                    save_inputs(out, inputs)
                except OSError as exc:
                    raise _write_failure(exc, folder, record.steps) from None
            try:
                return _execute(folder, inputs, record, progress, t0)
            finally:
                record.store.close()


def _same_computation(out: Path, saved: Scenario, given: Scenario) -> None:
    a, b = saved.computation(), given.computation()
    for section in sorted(set(a) | set(b)):
        sa, sb = a.get(section, {}), b.get(section, {})
        for key in sorted(set(sa) | set(sb)):
            if sa.get(key) != sb.get(key):
                raise ResumeError(f"{out}: cannot resume with other inputs: [{section}] {key} is "
                                  f"{sb.get(key)!r} here but {sa.get(key)!r} in the run; drop the option "
                                  f"or start a new run")


def _interrupted(exc: BaseException, out: Path, step: int, started: bool = True) -> RunInterrupted:
    name, code = interruption(exc)
    if not started:
        return RunInterrupted(f"interrupted by {name} while reading the inputs; nothing was written",
                              out_dir=out, step=0, signal_name=name, exit_code=code)
    return RunInterrupted(f"interrupted by {name} after {step} steps; partial results in {out}; "
                          f"continue with: gridcov run --resume --out {out}",
                          out_dir=out, step=step, signal_name=name, exit_code=code)


def _new_record(folder: RunFolder, inputs: Inputs) -> RunRecord:
    team = inputs.controller(inputs.start)
    rule = team.record().rule if hasattr(team, "record") else None   # knows the team's whole state
    return new_record(folder, inputs.start, inputs.tol, inputs.scenario.motion.patience, rule=rule)


def _execute(folder: RunFolder, inputs: Inputs, record: RunRecord, progress: Progress | None,
             t0: float) -> RunResult:
    out, summary = folder.path, folder.summary
    scenario = inputs.scenario
    motion = scenario.motion
    phase = "stepping"
    pictures = None
    try:
        weights = record.extra("next_weights")
        team = inputs.controller(record.position_at(-1), step=record.steps,
                                 weights=weights[-1] if weights else None)
        team.index = record.steps
        # drawn on a second thread while the team steps; a resumed run first redraws its steps
        prepare_pictures(folder, scenario.output)
        pictures = run_pictures(out, inputs, scenario.output)
        replay(pictures, inputs, record, record.steps, progress)
        last_save = time.perf_counter()
        for step in iter_steps(team, record, motion.iterations, sensing=inputs.sensing):
            pictures.state(record.steps - 1, step.partition, step.positions, step.goals, step.cost,
                           density=step.partition.density if moving(inputs) else None)
            pictures.moved(step.paths)
            if progress is not None:
                progress("step", record.steps, motion.iterations,
                         f"H {step.cost:.4g}, max move {step.moved.max(initial=0.0):.3g} m")
            if time.perf_counter() - last_save > CHECKPOINT_S:
                _checkpoint(folder, record, f"running; saved after {record.steps} steps")
                last_save = time.perf_counter()
        phase = "writing"
        final = record.final_partition
        goals = team.goals(final)
        converged_step = record.rule.converged_step
        run = CoverageRun.from_record(record, inputs.grid, motion.dt, sensing=inputs.sensing is not None,
                                      settings=team.settings(), timings=record.timings(),
                                      final_weights=getattr(team, "weights", None),
                                      balancer=getattr(team, "balancer", None))
        tw = time.perf_counter()
        _checkpoint(folder, record, "all steps done; writing outputs")
        folder.expect(*DATA_FILES)
        _write_data(out, inputs, record, final, goals)
        if run.shares is not None:
            folder.expect("shares.csv")
            _write_shares(out, run)
        write_s = time.perf_counter() - tw
        phase = "drawing"
        if progress is not None:
            progress("render", 0, 1, "the last pictures")
        drawn = finish(pictures, out, inputs, record, final, goals, targets=run.targets)
        if progress is not None:
            progress("render", 1, 1, "the last pictures")
    except KeyboardInterrupt as exc:
        if pictures is not None:
            pictures.abort()
        record.consistent()
        note = {"stepping": f"interrupted after {record.steps} steps",
                "writing": "interrupted while writing the data after the last step",
                "drawing": "interrupted while drawing the pictures after the last step"}[phase]
        if phase == "stepping":
            record.final = None
        summary["sessions"][-1].update(stopped=utc_now(), to_step=record.steps, seconds=time.perf_counter() - t0)
        with contextlib.suppress(OSError):
            _checkpoint(folder, record, f"{note}; `gridcov run --resume --out {out}` continues it")
        raise _interrupted(exc, out, record.steps) from None
    except BaseException as exc:
        if pictures is not None:
            pictures.abort()
        record.consistent()
        if phase == "stepping":
            record.final = None
        summary["sessions"][-1].update(stopped=utc_now(), to_step=record.steps, seconds=time.perf_counter() - t0)
        failed = f"failed after {record.steps} steps: {type(exc).__name__}: {' '.join(str(exc).split())}"
        with contextlib.suppress(Exception):
            _checkpoint(folder, record, failed)
        if isinstance(exc, OSError) and not isinstance(exc, (OutputExistsError, FolderBusyError)):
            raise _write_failure(exc, folder, record.steps, phase) from None
        raise
    step_times = record.step_seconds
    session = summary["sessions"][-1]
    session.update(finished=utc_now(), to_step=record.steps, seconds=time.perf_counter() - t0)
    sensing = inputs.sensing
    summary.update({
        "status": "complete",
        "note": f"complete: {record.steps} steps, {record.rule.words}",
        "steps": record.steps, "iterations": motion.iterations, "dt_s": motion.dt,
        "duration_s": record.steps * motion.dt,
        "converged": converged_step is not None, "converged_step": converged_step,
        "stop_reason": run.stop_reason, "cycle": None if run.cycle is None else
        {"returned_to_step": run.cycle[0], "period": run.cycle[1]},
        "initial_cost": run.initial_cost, "final_cost": run.final_cost,
        "best_cost": run.best_cost, "best_step": run.best_step,
        "distance_travelled_m": float(run.moved.sum()),
        "unreachable_fraction": final.unreachable_fraction,
        "empty_cells": int(len(final.empty_sites)),
    })
    if sensing is not None:
        summary.update(final_detection=float(run.detection[-1]), final_covered_fraction=float(run.covered_fraction[-1]))
    if run.shares is not None:
        summary.update(cells=scenario.robots.cells, final_weights=run.weights[-1], final_shares=run.shares[-1])
        if run.targets is not None:
            summary.update(targets=run.targets, balanced_step=run.balanced_step,
                           balance_error=float(np.abs(run.shares[-1] / run.targets - 1).max()))
    if final.radius is not None:     # range-limited cells: final_cost is H_r
        summary.update(final_uncovered_area_m2=final.uncovered_area, final_uncovered_mass=final.uncovered_mass)
    summary["timings"].update({
        "steps_s": float(step_times.sum()), "step_median_s": float(np.median(step_times)) if len(step_times) else 0.0,
        "write_s": write_s, "render_s": sum(drawn["timings"].values()), "render_wait_s": drawn["wait_s"],
        "render": drawn["timings"],
        "total_s": float(sum(s.get("seconds", 0.0) for s in summary["sessions"])),
    })
    summary["files"] = {name: FILES.get(name, "snapshot at that time") for name in sorted(drawn["files"])}
    summary["notes"] = drawn["notes"]
    folder.settle_manifest()
    try:
        folder.save()
    except OSError as exc:
        raise _write_failure(exc, folder, record.steps, "drawing") from None
    return RunResult(out, summary, run)


_checkpoint = checkpoint


def _write_failure(exc: OSError, folder: RunFolder, steps: int, phase: str = "stepping") -> OutputWriteError:
    """A failed write as one line: the path, the reason, what the folder keeps."""
    out = folder.path
    saved = getattr(folder, "saved_steps", 0)
    if phase == "drawing":
        kept = f"kept: the whole run of {steps} steps and its data in {out}; "
    elif saved:
        kept = f"kept: the first {saved} steps in {out}; "
    else:
        kept = f"kept: the run's inputs and summary in {out}; "
    kept += f"`gridcov run --resume --out {out}` continues it once the folder can be written"
    if isinstance(exc, GridcovError):
        return OutputWriteError(f"{exc}; {kept}")
    return write_error(out, exc, kept)


def input_files(inputs: Inputs) -> list[str]:
    """The files of a run's inputs (:func:`save_inputs` writes them)."""
    return ["map.yaml", "map.pgm"] + (["density.npz"] if inputs.density is not None else []) + \
        (["deploy.npz"] if inputs.plan is not None else []) + (["dropped.npz"] if inputs.dropped is not None else [])


DATA_FILES = ("positions.csv", "cost.csv", "labels.npz", "labels.png")


def _write_shares(out: Path, run: CoverageRun) -> None:
    rows = ["step,time_s,robot,weight,share,target"]
    targets = run.targets
    for t, (weights, shares) in enumerate(zip(run.weights.tolist(), run.shares.tolist())):
        rows.extend(f"{t},{t * run.dt!r},{i},{w!r},{sh!r}," + ("" if targets is None else repr(float(targets[i])))
                    for i, (w, sh) in enumerate(zip(weights, shares)))
    write_text(out / "shares.csv", "\n".join(rows) + "\n", overwrite=True)


def _write_data(out: Path, inputs: Inputs, record: RunRecord, final, goals) -> None:
    from ..render import label_image, save_png

    dt = inputs.scenario.motion.dt
    positions = record.positions

    def position_rows(block=4096):
        yield "step,time_s,robot,x_m,y_m\n"
        for a in range(0, len(positions), block):        # a block at a time: a long run is not a list
            yield "".join(f"{t},{t * dt!r},{i},{x!r},{y!r}\n" for t, pos in
                          enumerate(positions[a:a + block].tolist(), start=a) for i, (x, y) in enumerate(pos))

    write_lines(out / "positions.csv", position_rows())
    cost, steps = record.costs, record.steps
    max_moved = record.moved.max(axis=1, initial=0.0)
    sensing = inputs.sensing is not None
    det, cov = record.detection, record.covered_fraction

    def cost_rows(block=65536):
        yield "step,time_s,cost,max_moved_m" + (",detection,covered_fraction" if sensing else "") + "\n"
        for a in range(0, len(cost), block):
            rows = []
            for t, c, m, d, v in zip(range(a, a + block), cost[a:a + block].tolist(),
                                     max_moved[a:a + block].tolist() + [None] * block,
                                     det[a:a + block].tolist(), cov[a:a + block].tolist()):
                rows.append(f"{t},{t * dt!r},{c!r}," + (repr(m) if t < steps else "") +
                            (f",{d!r},{v!r}" if sensing else "") + "\n")
            yield "".join(rows)

    write_lines(out / "cost.csv", cost_rows())
    write_npz(out / "labels.npz", {
        "labels": final.labels, "distance": final.distance, "sites": final.sites, "goals": goals,
        "centroids": final.centroids, "area": final.area, "mass": final.mass, "cell_cost": final.cell_cost,
        "neighbors": final.neighbors, "resolution": np.float64(inputs.grid.resolution),
        "origin": np.array(inputs.grid.origin)}, compressed=True, overwrite=True)
    save_png(label_image(inputs.grid.free, final.labels), out / "labels.png")


__all__ = ["run_scenario", "resume_run", "RunInterrupted", "RunResult", "CHECKPOINT_S"]
