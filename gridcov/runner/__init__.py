"""Run one scenario and write its output folder; resume a partial run; redraw a saved run.

This is what ``gridcov run`` and ``gridcov render`` call, and what a sweep calls per
scenario::

    from gridcov.runner import run_scenario
    from gridcov.scenario import load_scenario

    result = run_scenario(load_scenario("examples/paper_experiment.toml"), "runs/paper")
    result.coverage.costs[-1], result.summary["converged_step"]

The parts: :mod:`~gridcov.runner.inputs` (what a scenario becomes),
:mod:`~gridcov.runner.folder` (the folder's files, ``summary.json``),
:mod:`~gridcov.runner.trajectory` (the steps, in growing files under ``trajectory/``),
:mod:`~gridcov.runner.execute` (running and resuming, through the one step loop of
:mod:`gridcov.stepping`) and :mod:`~gridcov.runner.pictures`.

The folder keeps the map the team ran on (``map.yaml`` + ``map.pgm``, after
``largest_component`` and ``inflate``) and a non-uniform density (``density.npz``), so
resuming and redrawing need nothing outside it.
"""

from ..errors import ResumeError
from ..provenance import versions
from .execute import CHECKPOINT_S, RunInterrupted, RunResult, resume_run, run_scenario
from .folder import (FILES, SNAPSHOT_GLOB, TRAJECTORY, RunFolder, claim_folder, load_record, open_folder, output_dir,
                     read_summary)
from .trajectory import TrajectoryFiles
from .inputs import Inputs, geodesic_cost, prepare
from .pictures import Progress, read_run, render_outputs, render_run, snapshot_name

__all__ = ["run_scenario", "resume_run", "render_run", "read_run", "render_outputs", "prepare", "Inputs", "RunResult",
           "RunInterrupted", "ResumeError", "output_dir", "claim_folder", "open_folder", "RunFolder", "read_summary",
           "TRAJECTORY", "TrajectoryFiles", "load_record", "geodesic_cost", "snapshot_name", "FILES", "SNAPSHOT_GLOB", "CHECKPOINT_S",
           "Progress", "versions"]
