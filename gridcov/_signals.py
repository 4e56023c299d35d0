"""SIGTERM as an interruption, so that runs and sweeps save what they have and exit 143."""

from __future__ import annotations

import contextlib
import signal
import threading


class Terminated(KeyboardInterrupt):
    """SIGTERM, turned into an exception so that the run saves what it has."""


class _Held:
    """Interrupts held back on the main thread (signal handlers only run there)."""
    depth = 0
    pending: BaseException | None = None


def _interrupt(exc: BaseException) -> None:
    if _Held.depth:
        _Held.pending = _Held.pending or exc
        return
    raise exc


@contextlib.contextmanager
def interrupts_held():
    """SIGTERM and Ctrl-C that come inside are raised when the block ends, not inside it.

    An exception raised asynchronously inside a lock's critical section (``queue.Queue``'s
    mutex, taken in ``Condition.__enter__``) can leave the lock held, and the next use of
    the queue on the way out then waits forever. Off the main thread nothing changes."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _Held.depth += 1
    try:
        yield
    finally:
        _Held.depth -= 1
        if not _Held.depth and _Held.pending is not None:
            exc, _Held.pending = _Held.pending, None
            raise exc


@contextlib.contextmanager
def sigterm_as_interrupt(enabled: bool):
    """While inside, SIGTERM raises :class:`Terminated` (only on the main thread, the only
    one a signal handler can be set on; elsewhere, and with ``enabled`` false, nothing
    changes)."""
    if not enabled or threading.current_thread() is not threading.main_thread():
        yield
        return

    def on_sigterm(signum, frame):
        _interrupt(Terminated())

    def on_sigint(signum, frame):
        _interrupt(KeyboardInterrupt())

    previous = signal.signal(signal.SIGTERM, on_sigterm)
    # Ctrl-C is held back the same way, unless someone installed a handler of their own
    previous_int = signal.getsignal(signal.SIGINT)
    if previous_int is signal.default_int_handler:
        signal.signal(signal.SIGINT, on_sigint)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
        if previous_int is signal.default_int_handler:
            signal.signal(signal.SIGINT, previous_int)


def interruption(exc: BaseException) -> tuple[str, int]:
    """(what interrupted, exit status): ("SIGTERM", 143) or ("Ctrl-C", 130)."""
    return ("SIGTERM", 143) if isinstance(exc, Terminated) else ("Ctrl-C", 130)


__all__ = ["Terminated", "sigterm_as_interrupt", "interrupts_held", "interruption"]
