"""The ``gridcov`` command line: a thin layer over the API.

One module per subcommand; options shared by several are defined once in
:mod:`gridcov.cli.options`. Every user error ends in one line on stderr and exit
status 2, never a traceback; an output that cannot be written (disk full, read-only
folder) ends in one line naming the path and what was kept, and exit status 1. A run interrupted by Ctrl-C or SIGTERM exits 130 or 143
after saving what it computed.
"""

from __future__ import annotations

import contextlib
import io
import sys
import warnings

import click

from ..errors import GridcovError, OutputWriteError
from .compile import compile_
from .info import info
from .partition import partition
from .render import render
from .ros import ros
from .run import run
from .sweep import sweep


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="gridcov")
def cli():
    """Geodesic multi-robot coverage control on occupancy-grid maps.

    \b
    Examples:
      gridcov info maps/ros/willow_2010/willow-2010-02-18-0.10.yaml
      gridcov run maps/ros/willow_2010/willow-2010-02-18-0.10.yaml --robots 12 --out runs/willow
      gridcov run examples/paper_experiment.toml
      gridcov sweep examples/sweep_bundled_maps.toml
    """


for command in (run, sweep, partition, info, render, ros, compile_):
    cli.add_command(command)


# How the command line spells what the library's messages say in Python.
COMMAND_LINE_WORDS = (
    ("overwrite=True", "--overwrite"),
    ("with resume_run()", "with --resume"),
    ("snap=True", "--snap"),
    ("resize=True", "--density-resize"),
    ("resolution=M", "--resolution M"),
)


def command_line_words(text: str) -> str:
    """A library message as the command line says it: ``--overwrite`` for ``overwrite=True``."""
    for python, option in COMMAND_LINE_WORDS:
        text = text.replace(python, option)
    return text


def _command_of(argv: list) -> str:
    """``gridcov run`` for ``gridcov run ...``: the prefix of every line a command prints."""
    for arg in argv:
        if not arg.startswith("-"):
            return f"gridcov {arg}" if arg in cli.commands else "gridcov"
    return "gridcov"


def main(argv=None) -> int:
    """Entry point of the console script; returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    prefix = _command_of(argv)

    def one_line_warning(message, category, filename, lineno, file=None, line=None):
        click.echo(f"{prefix}: warning: {command_line_words(str(message))}", err=True)

    for stream in (sys.stdout, sys.stderr):
        # a file name that is not UTF-8 (a surrogate escape) is printed escaped, never a crash
        with contextlib.suppress(AttributeError, ValueError, io.UnsupportedOperation):
            stream.reconfigure(errors="backslashreplace")
    with warnings.catch_warnings():
        warnings.simplefilter("default")
        warnings.showwarning = one_line_warning
        try:
            # without standalone mode click returns ctx.exit()'s status (commands return None)
            status = cli.main(args=argv, prog_name="gridcov", standalone_mode=False, obj={"argv": argv})
        except click.exceptions.Exit as exc:
            return exc.exit_code
        except click.exceptions.Abort:
            click.echo("gridcov: interrupted", err=True)
            return 130
        except click.UsageError as exc:
            name = exc.ctx.command_path if exc.ctx is not None else prefix
            click.echo(f"{name}: error: {command_line_words(exc.format_message())}", err=True)
            return 2
        except click.ClickException as exc:
            click.echo(f"{prefix}: error: {command_line_words(exc.format_message())}", err=True)
            return 2
        except OutputWriteError as exc:       # not the input's fault: the disk's or the folder's
            click.echo(f"{prefix}: error: {command_line_words(str(exc))}", err=True)
            return 1
        except GridcovError as exc:
            click.echo(f"{prefix}: error: {command_line_words(str(exc))}", err=True)
            return 2
    return status if isinstance(status, int) else 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
