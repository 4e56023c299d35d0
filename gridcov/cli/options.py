"""Options shared by several commands, defined once."""

from __future__ import annotations


import click

from ..maps import load_map

map_argument = click.argument("map_path", metavar="MAP", type=click.Path(dir_okay=False))


def map_options(func):
    """Options that change how a map file is read, stacked on a command."""
    options = [
        click.option("--resolution", type=float, default=None,
                     help="Metres per cell (overrides the file; default 0.05 where the file has none)."),
        click.option("--unknown", type=click.Choice(["obstacle", "free"]), default=None,
                     help="What unknown cells become (default: obstacle)."),
        click.option("--negate", is_flag=True, default=None, help="Swap black and white in images."),
    ]
    for option in reversed(options):
        func = option(func)
    return func


def open_map(path: str, kwargs: dict):
    """Load MAP with the map options the user gave."""
    overrides = {k: kwargs.pop(k) for k in ("resolution", "unknown", "negate") if k in kwargs}
    return load_map(path, **{k: v for k, v in overrides.items() if v is not None})


