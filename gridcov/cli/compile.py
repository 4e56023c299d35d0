"""``gridcov compile``: build the compiled kernels' cache (see gridcov.warmup)."""

from __future__ import annotations

import click


@click.command(name="compile")
@click.option("--processes", type=click.IntRange(min=1), default=None,
              help="Worker processes (default: one per core).")
def compile_(processes):
    """Compile gridcov's numba kernels into their on-disk cache, so that no later
    command waits for the compiler. README's set-up runs it once after installing.

    \b
    Example:
      gridcov compile
    """
    from ..warmup import cache_location, compile_kernels

    seconds = compile_kernels(processes)
    click.echo(f"compiled gridcov's kernels in {seconds:.1f} s into {cache_location()}")
