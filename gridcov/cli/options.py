"""Options shared by several commands, defined once."""

from __future__ import annotations

import sys
import threading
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
    """A progress line on stderr: rewritten in place on a terminal, otherwise (logs) a
    line per tenth of the work and one when a deployment turns to its next start; either
    way at least every :attr:`EVERY_S` seconds while work goes on, even within one long
    step (a heartbeat thread says the elapsed time)."""

    EVERY_S = 2.0

    def __init__(self, label: str, stream=None, *, clock=time.perf_counter, heartbeat: bool = True):
        self.label = label
        self.stream = sys.stderr if stream is None else stream
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.clock = clock
        self.t0 = clock()
        self.event = None
        self.tenth = -1
        self.start = None
        self.open = False
        self.last = None                  # (what, done, total, detail) of the latest call
        self.written_at = self.t0
        self._lock = threading.Lock()
        self._stop = None
        self.heartbeat = heartbeat

    def __call__(self, event: str, done: int, total: int, detail: str) -> None:
        if event != self.event:
            self.finish()
            self.event = event
            self.tenth = -1
        what = {"step": "step", "render": "drawing", "deploy": "deployment, Lloyd steps"}.get(event, event)
        with self._lock:
            self.last = (what, done, total, detail)
            now = self.clock()
            # off a terminal: a line when the work enters another tenth (counters may jump:
            # Lloyd steps of a search), or when the last line is EVERY_S old
            tenth = 10 * done // max(total, 1)
            start = detail.split(",", 1)[0] if event == "deploy" else None
            if self.tty or tenth > self.tenth or done == total or start != self.start or \
                    now - self.written_at >= self.EVERY_S:
                self.tenth, self.start = max(self.tenth, tenth), start
                self._write(now)
        if self._stop is None and self.heartbeat:
            self._start_heartbeat()

    def _write(self, now: float) -> None:
        what, done, total, detail = self.last
        text = f"{self.label}: {what} {done}/{total}  {detail}  {now - self.t0:.1f} s"
        if self.tty:
            self.stream.write("\r" + text.ljust(78)[:200])
            self.open = True
        else:
            self.stream.write(text + "\n")
        self.stream.flush()
        self.written_at = now

    def beat(self) -> None:
        """Say the line again, with the time, if it is :attr:`EVERY_S` old (the heartbeat)."""
        with self._lock:
            now = self.clock()
            if self.last is not None and now - self.written_at >= self.EVERY_S:
                self._write(now)

    def _start_heartbeat(self) -> None:
        stop = self._stop = threading.Event()

        def heartbeat():
            while not stop.wait(self.EVERY_S / 4):
                self.beat()

        threading.Thread(target=heartbeat, name=f"gridcov-progress-{id(self):x}", daemon=True).start()

    def finish(self) -> None:
        if self._stop is not None:
            self._stop.set()
            self._stop = None
        with self._lock:
            self.last = None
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
