"""An exclusive lock on an output folder, held by the one process writing into it.

The lock is an operating-system file lock (``flock``) on ``.gridcov.lock`` in the
folder: the kernel drops it when the process ends, however it ends (kill -9 included),
so a stale lock never blocks the next run. The file holds the holder's process id, for
the message the next writer gets. The holder removes it when done; a writer that locked
a file someone removed meanwhile sees that the name no longer leads to its file and
tries again, so two writers never hold two different files.
"""

from __future__ import annotations

import errno
import os
import socket
import time
from pathlib import Path

from .errors import FolderBusyError, OutputWriteError
from .provenance import utc_now

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX
    fcntl = None

LOCK_NAME = ".gridcov.lock"


class FolderLock:
    """The lock of ``folder`` for a ``what`` ("run", "sweep"), taken at construction
    (refused with :class:`FolderBusyError` naming the holder's process id), released by
    :meth:`release` or on leaving a ``with`` block."""

    def __init__(self, folder, what: str = "run"):
        self.folder = Path(folder)
        self.path = self.folder / LOCK_NAME
        self.what = what
        self._fd = None
        for _ in range(100):
            fd = self._open()
            if fcntl is None:  # pragma: no cover - not POSIX: no lock
                self._fd = fd
                return
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                os.close(fd)
                if exc.errno not in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                    raise write_error(self.path, exc, "nothing was written") from None
                raise FolderBusyError(f"{self.folder}: in use by {holder(self.path)}; wait until it ends or "
                                      f"choose another folder") from None
            try:
                same = os.stat(self.path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                self._fd = fd
                os.ftruncate(fd, 0)
                os.write(fd, f"{os.getpid()} {socket.gethostname()} {utc_now()} gridcov {what}\n".encode())
                return
            os.close(fd)           # the holder removed it as we opened it: take the new one
        raise FolderBusyError(f"{self.folder}: its lock changes hands too fast to take; try again")

    def _open(self) -> int:
        try:
            return os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        except OSError as exc:
            raise write_error(self.path, exc, "nothing was written") from None

    @property
    def held(self) -> bool:
        return self._fd is not None

    def release(self) -> None:
        if self._fd is not None:
            try:
                os.unlink(self.path)   # still ours: nobody else can hold it
            except OSError:
                pass
            os.close(self._fd)         # closing the descriptor drops the lock
            self._fd = None

    def __enter__(self) -> "FolderLock":
        return self

    def __exit__(self, *exc) -> None:
        self.release()

    def __del__(self):
        try:
            self.release()
        except Exception:  # pragma: no cover - interpreter shutdown
            pass


def holder(path: Path) -> str:
    """Who holds the lock file at ``path``, in words ("gridcov run, process 1234 on
    host, since ..."); the holder writes its line just after locking, so read twice."""
    for attempt in range(20):
        try:
            line = path.read_text(encoding="utf-8", errors="replace").strip()
        except OSError:
            line = ""
        parts = line.split(" ", 4)
        if len(parts) == 5 and parts[0].isdigit():
            pid, host, since, _, what = parts
            return f"gridcov {what}, process {pid} on {host}, since {since}"
        time.sleep(0.01)
    return "another gridcov process (its process id is not recorded yet)"


def write_error(path, exc: OSError, kept: str) -> OutputWriteError:
    """An OSError of writing ``path`` as one line: the path, the system's reason, and
    ``kept`` (what of the work is safe)."""
    reason = exc.strerror or type(exc).__name__
    where = exc.filename if exc.filename else path
    return OutputWriteError(f"{where}: cannot write ({reason}); {kept}")


__all__ = ["FolderLock", "LOCK_NAME", "holder", "write_error"]
