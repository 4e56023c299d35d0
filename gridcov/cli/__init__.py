"""The ``gridcov`` command line: a thin layer over the API.

Every user error ends in one line on stderr and exit status 2, never a traceback.
"""

from __future__ import annotations

import sys

import click

from ..errors import GridcovError
from .info import info


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="gridcov")
def cli():
    """Geodesic multi-robot coverage control on occupancy-grid maps.

    \b
    Example:
      gridcov info maps/ros/willow_2010/willow-2010-02-18-0.10.yaml
    """


cli.add_command(info)


def main(argv=None) -> int:
    """Entry point of the console script; returns the exit status."""
    try:
        cli.main(args=argv, prog_name="gridcov", standalone_mode=False)
    except click.exceptions.Exit as exc:
        return exc.exit_code
    except click.exceptions.Abort:
        click.echo("gridcov: interrupted", err=True)
        return 130
    except click.UsageError as exc:
        name = exc.ctx.command_path if exc.ctx is not None else "gridcov"
        click.echo(f"{name}: error: {exc.format_message()}", err=True)
        return 2
    except click.ClickException as exc:
        click.echo(f"gridcov: error: {exc.format_message()}", err=True)
        return 2
    except GridcovError as exc:
        click.echo(f"gridcov: error: {exc}", err=True)
        return 2
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
