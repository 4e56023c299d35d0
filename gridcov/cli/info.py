"""``gridcov info MAP``: what a map holds."""

from __future__ import annotations

import json

import click

from .options import map_argument, map_options, open_map


@click.command()
@map_argument
@map_options
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON.")
def info(map_path, as_json, **map_kwargs):
    """Print a map's size, resolution, free area, unknown cells and components.

    \b
    Example:
      gridcov info maps/slam/intel.yaml
      gridcov info maps/movingai/64room_000.map --resolution 0.1 --json
    """
    grid = open_map(map_path, map_kwargs)
    if as_json:
        click.echo(json.dumps(grid.summary(), indent=2))
    else:
        click.echo(grid.describe())
