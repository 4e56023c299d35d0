"""Options shared by several commands, defined once."""

from __future__ import annotations

import sys
import time

import click

from ..maps import load_map
from ..scenario import check_value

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


def checked(section: str, key: str):
    """An option callback that checks a value as a scenario file's ``[section] key`` is
    checked, and names the option when it is wrong."""
    def callback(ctx, param, value):
        if value is None:
            return None
        try:
            return check_value(section, key, value)
        except ValueError as exc:
            raise click.BadParameter(str(exc), ctx=ctx, param=param) from None
    return callback


def parse_times(ctx, param, value):
    """``3,6,15,30`` -> (3.0, 6.0, 15.0, 30.0)."""
    if value is None:
        return None
    try:
        times = [float(v) for v in value.split(",") if v.strip()]
    except ValueError:
        raise click.BadParameter(f"expected times in seconds separated by commas, e.g. 3,6,15,30; "
                                 f"got {value!r}", ctx=ctx, param=param) from None
    try:
        return check_value("output", "snapshots", times)
    except ValueError as exc:
        raise click.BadParameter(str(exc), ctx=ctx, param=param) from None


overwrite_option = click.option("--overwrite", is_flag=True,
                                help="Replace existing outputs (never anything gridcov did not write).")
quiet_option = click.option("--quiet", "-q", is_flag=True, help="No progress output.")


class ProgressLine:
    """A progress line on stderr: rewritten in place on a terminal, a line per tenth of
    the work otherwise (logs), and one when a deployment turns to its next start."""

    def __init__(self, label: str, stream=None):
        self.label = label
        self.stream = sys.stderr if stream is None else stream
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.t0 = time.perf_counter()
        self.event = None
        self.tenth = -1
        self.start = None
        self.open = False

    def __call__(self, event: str, done: int, total: int, detail: str) -> None:
        if event != self.event:
            self.finish()
            self.event = event
            self.tenth = -1
        what = {"step": "step", "render": "drawing", "deploy": "deployment, Lloyd steps"}.get(event, event)
        text = f"{self.label}: {what} {done}/{total}  {detail}  {time.perf_counter() - self.t0:.1f} s"
        if self.tty:
            self.stream.write("\r" + text.ljust(78)[:200])
            self.stream.flush()
            self.open = True
        else:
            # a line when the work enters another tenth (counters may jump: Lloyd steps of a search)
            tenth = 10 * done // max(total, 1)
            start = detail.split(",", 1)[0] if event == "deploy" else None
            if tenth > self.tenth or done == total or start != self.start:
                self.tenth, self.start = tenth, start
                self.stream.write(text + "\n")
                self.stream.flush()

    def finish(self) -> None:
        if self.open:
            self.stream.write("\n")
            self.stream.flush()
            self.open = False


def run_with_progress(ctx, command: str, progress, interrupted, work):
    """``work()``, closing the progress line however it ends. ``interrupted`` (a run or
    sweep stopped by Ctrl-C or SIGTERM after saving what it had) is reported in one line
    and exits with its code (130 or 143)."""
    try:
        result = work()
    except BaseException as exc:
        if progress is not None:
            progress.finish()
        if isinstance(exc, interrupted):
            click.echo(f"{command}: {exc}", err=True)
            ctx.exit(exc.exit_code)
        raise
    if progress is not None:
        progress.finish()
    return result
