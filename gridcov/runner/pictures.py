"""A run's pictures: the final partition, snapshots, the cost plot and the animation.

A run draws them while it steps (:func:`run_pictures` is fed each state by
:mod:`~gridcov.runner.execute`, and draws on a second thread); a resumed run first feeds
the steps it already had, and a saved folder is redrawn (:func:`render_run`) the same
way, from its record, with the partitions recomputed from the saved positions (which is
deterministic). So a run and a redraw of its folder draw the same pictures.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Callable

import numpy as np

from .._parallel import worker_count
from ..balance import balanced_from
from ..errors import ResumeError
from ..incremental import IncrementalPartition
from ..moving import MovingDensity
from ..partition import geodesic_voronoi
from ..run_pictures import RunPictures, snapshot_name
from ..scenario import OutputSpec, Scenario
from ..stepping import RunRecord
from .folder import (FILES, TRAJECTORY, claim_folder, default_name, inputs_from_folder, load_record, open_folder,
                     prepare_pictures, read_summary, trajectory_files)
from .inputs import Inputs

Progress = Callable[[str, int, int, str], None]


def picture_text(text: str) -> str:
    """A name as it can be drawn: bytes of a file name that are not UTF-8 as U+FFFD, and
    ``$`` literal (matplotlib would read math between two)."""
    text = text.encode("utf-8", "surrogateescape").decode("utf-8", "replace")
    return text.replace("$", r"\$")


def run_pictures(out: Path, inputs: Inputs, output: OutputSpec, *, threaded: bool | None = None) -> RunPictures:
    """The pictures of a run of ``inputs`` into ``out``, as ``output`` says; drawn on a
    second thread unless gridcov is to use one core (``config.THREADS = 1``, as sweep
    workers do: the cluster gives the parallelism)."""
    if threaded is None:
        threaded = worker_count() > 1
    scenario = inputs.scenario
    return RunPictures(out, inputs.grid, inputs.start, name=picture_text(default_name(scenario)), dt=scenario.motion.dt,
                       iterations=scenario.motion.iterations, snapshots=output.snapshots,
                       animation=output.animation, mp4=output.mp4, fps=output.fps, max_frames=output.max_frames,
                       dpi=output.dpi, density=inputs.field_at(0.0), dropped=inputs.dropped, numbers=output.numbers,
                       threaded=threaded, clear_snapshots=False, show_density=True if moving(inputs) else None,
                       kinds=None if inputs.plan is not None else scenario.team_arrays()["names"])


def moving(inputs: Inputs) -> bool:
    return isinstance(inputs.density, MovingDensity)


def partitions(inputs: Inputs, record: RunRecord, steps):
    """The partition at each of the record's states ``steps`` in turn, as the run's
    controller computed it: Dijkstra cells updated from the one before (the same, faster),
    or, for weighted cells or a moving density, the controller at that state (its
    weights as the record says, the density at that time)."""
    m = inputs.scenario.motion
    used = record.extra("weights") + record.extra("next_weights")[-1:]
    if used or isinstance(inputs.density, MovingDensity):
        for t in steps:
            yield inputs.controller(record.position_at(t), step=t, weights=used[t] if used else None).partition
    elif m.method == "dijkstra":
        parts = IncrementalPartition(inputs.grid, density=inputs.density)
        for t in steps:
            yield parts.update(record.position_at(t))
    else:
        for t in steps:
            yield geodesic_voronoi(inputs.grid, record.position_at(t), method=m.method, density=inputs.density)


def replay(pictures: RunPictures, inputs: Inputs, record: RunRecord, upto: int,
           progress: Progress | None = None) -> None:
    """Feed ``pictures`` the first ``upto`` states of ``record`` and the steps after them."""
    goals, paths, costs = record.goals, record.paths, record.costs
    for t, part in enumerate(partitions(inputs, record, range(upto))):
        pictures.state(t, part, record.position_at(t), goals[t], costs[t],
                       density=part.density if moving(inputs) else None)
        pictures.moved(paths[t])
        if progress is not None:
            progress("render", t + 1, upto, "steps redrawn")


def finish(pictures: RunPictures, out: Path, inputs: Inputs, record: RunRecord, final, goals,
           targets=None) -> dict:
    """Draw the final state and the plots, wait for the drawing; returns {"files": all
    of the run's files in ``out``, "drawn": the pictures, "notes": {what: why},
    "timings": the drawing's CPU seconds, "wait_s": how long the run waited for it}.
    ``targets``: a balanced team's target shares (its mass shares are drawn against them)."""
    rule = record.rule
    costs = record.costs
    if len(costs) < record.steps + 1:              # a partial run: the cost at its last positions
        costs = np.append(costs, final.cost)
    sensing = inputs.sensing is not None and record.finished
    balance = {}
    if targets is not None and record.extra("shares"):
        shares = np.array(record.extra("shares") + [final.mass / final.mass.sum()])
        tol = inputs.scenario.robots.balance_tol
        balance = dict(shares=shares, targets=targets, balance_tol=tol,
                       balanced_step=balanced_from(shares, targets, tol))
    result = pictures.finish(final, record.position_at(-1), goals, costs, reason=rule.reason,
                             converged_step=rule.converged_step, cycle=rule.cycle,
                             detection=record.detection if sensing else None,
                             covered=record.covered_fraction if sensing else None,
                             density=final.density if moving(inputs) else None, **balance)
    files = {name for name in ("summary.json", *trajectory_files(), "positions.csv", "cost.csv", "labels.npz",
                               "labels.png", "shares.csv", "map.yaml", "map.pgm", "dropped.npz") if (out / name).exists()}
    if inputs.density is not None:
        files.add("density.npz")
    if inputs.plan is not None:
        files.add("deploy.npz")
    result["files"] = sorted(files | set(result["drawn"]))
    return result


def render_outputs(out: Path, inputs: Inputs, record: RunRecord, output: OutputSpec,
                   progress: Progress | None = None) -> dict:
    """Draw a saved run's pictures into ``out`` (see :func:`finish` for what it returns)."""
    pictures = run_pictures(out, inputs, output)
    try:
        replay(pictures, inputs, record, record.steps, progress)
        final = next(partitions(inputs, record, [record.steps]))
        used = record.extra("next_weights")
        team = inputs.controller(record.position_at(-1), step=record.steps, weights=used[-1] if used else None)
        balancer = getattr(team, "balancer", None)
        targets = None if balancer is None else balancer.target_mass(final) / final.mass.sum()
        return finish(pictures, out, inputs, record, final, team.goals(final), targets=targets)
    except BaseException:
        pictures.abort()
        raise


def read_run(run_dir) -> tuple[Inputs, RunRecord, dict]:
    """A saved run's inputs, trajectory and summary."""
    out = Path(run_dir)
    summary = read_summary(out)
    if "scenario" not in summary:
        raise ResumeError(f"{out}: holds pictures of another run, not a run")
    scenario = Scenario.from_dict(summary["scenario"], source=str(out / "summary.json"))
    inputs = inputs_from_folder(out, scenario, summary)
    if inputs is None or not (out / TRAJECTORY / "positions.npy").exists():
        raise ResumeError(f"{out}: the run stopped before its first step; nothing to draw")
    motion = scenario.motion
    return inputs, load_record(out, summary, inputs.tol, motion.patience, stages=inputs.stages), summary


def render_run(run_dir, out_dir=None, *, output: OutputSpec | None = None, overwrite: bool = False,
               progress: Progress | None = None) -> dict:
    """Redraw a saved run's pictures, into its own folder or ``out_dir``; a partial run is
    drawn as far as it got. ``output`` replaces the run's ``[output]`` settings."""
    inputs, record, summary = read_run(run_dir)
    spec = output or inputs.scenario.output
    own = out_dir is None or Path(out_dir) == Path(run_dir)
    folder = open_folder(Path(run_dir)) if own else claim_folder(
        Path(out_dir), overwrite, {"status": "pictures", "note": f"pictures of the run in {run_dir}",
                                   "source_run": str(run_dir)})
    with folder:
        prepare_pictures(folder, spec)
        drawn = render_outputs(folder.path, inputs, record, spec, progress)
        if own and folder.summary.get("status") == "complete":
            folder.summary["files"] = {name: FILES.get(name, "snapshot at that time") for name in drawn["files"]}
            folder.summary["notes"] = drawn["notes"]
            folder.summary["scenario"]["output"] = replace(inputs.scenario, output=spec).to_dict()["output"]
        folder.settle_manifest()
        folder.save()
    return drawn


__all__ = ["render_outputs", "read_run", "render_run", "run_pictures", "replay", "finish", "partitions",
           "snapshot_name", "moving", "Progress"]
