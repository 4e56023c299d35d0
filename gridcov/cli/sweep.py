"""``gridcov sweep SWEEP.toml``: a grid of scenarios as independent tasks on a Dask cluster."""

from __future__ import annotations

import click

from .options import ProgressLine, quiet_option, run_with_progress


def _duration(seconds: float) -> str:
    seconds = int(round(seconds))
    if seconds < 60:
        return f"{seconds}s"
    if seconds < 3600:
        return f"{seconds // 60}m{seconds % 60:02d}s"
    return f"{seconds // 3600}h{seconds % 3600 // 60:02d}m"


class _Progress:
    """Tasks done/total, failures, rate and ETA on one stderr line (see ProgressLine)."""

    def __init__(self):
        self.line = ProgressLine("gridcov sweep")

    def __call__(self, p) -> None:
        if p.total == 0:
            return
        parts = [f"{p.failed} failed"]
        if p.skipped:
            parts.append(f"{p.skipped} finished before")
        if p.rate:
            parts.append(f"{p.rate:.2g} tasks/s, ETA {_duration(p.eta_s)}")
        self.line("tasks", p.done, p.total, ", ".join(parts))

    def finish(self) -> None:
        self.line.finish()


@click.command()
@click.argument("sweep_file", metavar="SWEEP.toml", type=click.Path(dir_okay=False))
@click.option("--out", "-o", "out", type=click.Path(file_okay=False),
              help="Sweep folder (default: [sweep] dir of the file, else sweeps/NAME).")
@click.option("--scheduler", metavar="ADDRESS",
              help="Send the tasks to the Dask scheduler at ADDRESS (e.g. tcp://head-node:8786) instead of "
                   "starting a local cluster.")
@click.option("--connect-timeout", type=click.FloatRange(min=0, min_open=True), default=20.0, show_default=True,
              metavar="SECONDS", help="How long the scheduler has to answer before the sweep gives up.")
@click.option("--workers", type=click.IntRange(min=1), default=None,
              help="Worker processes of the local cluster (default: one per core).")
@click.option("--retry-failed", is_flag=True, help="Run the tasks that failed before again.")
@click.option("--dry-run", is_flag=True, help="Check the file and say what would run; start nothing.")
@quiet_option
@click.pass_context
def sweep(ctx, sweep_file, out, scheduler, connect_timeout, workers, retry_failed, dry_run, quiet):
    """Run every combination of the axes in SWEEP.toml (maps x densities x robots x starts x
    methods x seeds ...) as an independent task on Dask, and collect one row per task in
    results.csv (and results.parquet), with summary.md and plots, in the sweep folder.

    Running the same command again skips every finished task: a stopped sweep continues,
    an extended grid runs only its new tasks. Failed tasks are recorded with their error
    and do not stop the sweep.

    \b
    Examples:
      gridcov sweep examples/sweep_bundled_maps.toml
      gridcov sweep examples/sweep_bundled_maps.toml --dry-run
      gridcov sweep examples/sweep_bundled_maps.toml --scheduler tcp://head-node:8786
    """
    from ..sweep import SweepInterrupted, load_sweep, plan, run_sweep

    if workers is not None and scheduler is not None:
        raise click.UsageError("--workers sizes the local cluster; with --scheduler the cluster has its own "
                               "workers; give one of them")
    grid = load_sweep(sweep_file)
    if dry_run:
        state = plan(grid, out, retry_failed=retry_failed)
        failed = f" ({len(state['failed'])} failed)" if state["failed"] else ""
        click.echo(f"{sweep_file}: {grid.describe()}")
        click.echo(f"sweep folder {state['out_dir']}: {len(state['finished'])} finished{failed}, "
                   f"{len(state['todo'])} to run")
        return
    progress = None if quiet else _Progress()
    result = run_with_progress(ctx, "gridcov sweep", progress, SweepInterrupted,
                               lambda: run_sweep(grid, out, scheduler=scheduler, workers=workers,
                                                 retry_failed=retry_failed, progress=progress, catch_sigterm=True,
                                                 connect_timeout=connect_timeout))
    failed = sum(1 for r in result.rows if r["status"] == "failed")
    if failed:
        click.echo(f"gridcov sweep: warning: {failed} task{'s' if failed != 1 else ''} failed; their error is in "
                   f"the error column of {result.out_dir / 'results.csv'} (--retry-failed runs them again)",
                   err=True)
    if not quiet:
        ran = len(result.computed)
        rate = f", {ran / result.tasks_s:.2g} tasks/s" if ran and result.tasks_s > 0 else ""
        session = (f"ran {ran} on {result.cluster} in {_duration(result.tasks_s)}{rate} "
                   f"({_duration(result.seconds)} in all)") if ran else "nothing left to run"
        click.echo(f"{result.out_dir}: {len(result.rows) - failed} of {len(grid.tasks)} tasks ok, {failed} failed; "
                   f"{session}; wrote {', '.join(result.files)}")
        for note in result.notes.values():
            click.echo(f"  note: {note}")
