"""Files are written to a temporary name beside their target and renamed into place.

Invariants: a reader sees the old file or the new one, whole, never a mix; on any error
the target is left as it was and the temporary file removed; with ``config.FSYNC`` the
file's bytes reach the disk before the rename and the rename before the write returns,
so a crash of the machine (power, kernel) too leaves the old file or the new one. While
a run or sweep writes into its folder, temporary names carry its id
(:func:`temporary_names`): ``.summary.json.<id>.k2x9.tmp``; a temporary file left by a
killed process is then known to be that run's, and only that run removes it.
"""

from __future__ import annotations

import contextlib
import contextvars
import json
import math
import os
import tempfile
from pathlib import Path

import numpy as np

from . import config
from .errors import OutputExistsError

_UMASK = os.umask(0)
os.umask(_UMASK)


_OWNER: contextvars.ContextVar[str | None] = contextvars.ContextVar("gridcov_temporary_owner", default=None)


@contextlib.contextmanager
def temporary_names(owner: str):
    """While inside, temporary files are named ``.<name>.<owner>.<random>.tmp`` (in this
    thread or task only)."""
    token = _OWNER.set(owner)
    try:
        yield
    finally:
        _OWNER.reset(token)


def temporary_prefix(path: Path) -> str:
    """The start of a temporary name for ``path``: ``.<name>.`` plus the owner's id."""
    owner = _OWNER.get()
    return f".{path.name}." + (f"{owner}." if owner else "")


def temporaries_of(folder: Path, owner: str) -> list[Path]:
    """The temporary files that ``owner`` left in ``folder``."""
    return sorted(p for p in Path(folder).glob(f".*.{owner}.*") if p.is_file() and not p.is_symlink())


def refuse_existing(path: Path, overwrite: bool, what: str = "output file") -> None:
    if path.exists() and not overwrite:
        raise OutputExistsError(f"{path}: {what} exists; pass overwrite=True to replace it")


def temporary_beside(path: Path, suffix: str = ".tmp") -> Path:
    """A new empty file in ``path``'s folder, hidden, with the usual mode of an output
    (mkstemp makes 0600): what a file is written to before it is renamed onto ``path``.
    The suffix matters to writers that pick a format by name (OpenCV's ``.mp4``)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        fd, tmp = tempfile.mkstemp(prefix=temporary_prefix(path), suffix=suffix, dir=path.parent)
    except OSError as exc:
        exc.filename = str(path)        # name the target, not a random temporary name
        raise
    os.close(fd)
    os.chmod(tmp, 0o666 & ~_UMASK)
    return Path(tmp)


@contextlib.contextmanager
def atomic_path(path, *, overwrite: bool = False):
    """Yield a temporary path in the target's folder; rename it onto ``path`` on success.

    On any error the temporary file is removed and ``path`` is left as it was.
    """
    path = Path(path)
    refuse_existing(path, overwrite)
    tmp_path = temporary_beside(path)
    try:
        yield tmp_path
        if config.FSYNC:
            _fsync(tmp_path)
        os.replace(tmp_path, path)
        if config.FSYNC:
            _fsync(path.parent, folder=True)
    except OSError as exc:
        if exc.filename in (None, str(tmp_path)):   # name the file the user knows, not our temporary
            exc.filename = str(path)
        raise
    finally:
        if tmp_path.exists():
            tmp_path.unlink()


def _fsync(path: Path, folder: bool = False) -> None:
    """Flush a file's bytes, or a folder's entries (the rename), to the disk."""
    fd = os.open(path, os.O_RDONLY | (os.O_DIRECTORY if folder else 0))
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def write_bytes(path, data: bytes, *, overwrite: bool = False) -> None:
    with atomic_path(path, overwrite=overwrite) as tmp:
        tmp.write_bytes(data)


def write_lines(path, chunks, *, overwrite: bool = True) -> None:
    """Text written chunk by chunk (an iterable of str), atomically: a big table is
    never one string in memory."""
    with atomic_path(path, overwrite=overwrite) as tmp:
        with open(tmp, "w", encoding="utf-8", newline="") as f:
            for chunk in chunks:
                f.write(chunk)


def write_text(path, text: str, *, overwrite: bool = False) -> None:
    write_bytes(path, text.encode("utf-8"), overwrite=overwrite)


def write_npz(path, arrays: dict, *, compressed: bool = False, overwrite: bool = False) -> None:
    """``arrays`` as a numpy .npz archive, written atomically."""
    import io

    buf = io.BytesIO()
    (np.savez_compressed if compressed else np.savez)(buf, **arrays)
    write_bytes(path, buf.getvalue(), overwrite=overwrite)


def json_ready(value):
    """Plain JSON values for numpy scalars and arrays, paths and tuples; NaN and inf become
    null (strict JSON has neither)."""
    if isinstance(value, dict):
        return {str(k): json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, np.ndarray):
        return json_ready(value.tolist())
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, (float, np.floating)):
        value = float(value)
        return value if math.isfinite(value) else None
    if isinstance(value, np.bool_):
        return bool(value)
    return value


def write_json(path, value, *, indent: int | None = 2, overwrite: bool = False) -> None:
    """``value`` as strict JSON (see ``json_ready``), written atomically."""
    write_text(path, json.dumps(json_ready(value), indent=indent, allow_nan=False) + "\n", overwrite=overwrite)
