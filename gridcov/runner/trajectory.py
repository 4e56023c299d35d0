"""A run's trajectory in growing files, so that a long run keeps it on disk, not in
memory, and a checkpoint appends what is new instead of rewriting the whole.

``trajectory/`` in the run folder holds one ``.npy`` file per series, readable with
``numpy.load`` (``mmap_mode="r"`` for big ones)::

    positions.npy         (T + 1, N, 2)  positions after t steps (row 0: the start)
    cost.npy              (T,)           H at the positions before each step
    moved.npy             (T, N)         metres each robot travelled in each step
    goals.npy             (T, N, 2)      each robot's goal in each step
    detection.npy         (T,)           the sensing model's values (NaN without one)
    covered_fraction.npy  (T,)
    step_seconds.npy      (T,)           the team's time for each step
    path_ends.npy         (T, N)         end of each robot's travelled polyline in path_points
    path_points.npy       (P, 2)         the polylines, one after the other

Each file has a fixed 256-byte header whose shape is rewritten in place at a checkpoint
(:meth:`TrajectoryFiles.commit`), after the new rows are on disk; ``summary.json`` then
says how many steps are committed. Rows written after the last commit (a killed run)
are cut off when the run is resumed, so the files always hold whole steps.
"""

from __future__ import annotations

import ast
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .. import config
from ..errors import ResumeError

HEADER = 256
_MAGIC = b"\x93NUMPY\x01\x00"

#: file -> (dtype, row shape: "n" is the team size), in the order written
SERIES_FILES = {
    "cost.npy": ("<f8", ()), "moved.npy": ("<f8", ("n",)), "goals.npy": ("<f8", ("n", 2)),
    "detection.npy": ("<f8", ()), "covered_fraction.npy": ("<f8", ()), "step_seconds.npy": ("<f8", ()),
    "path_ends.npy": ("<i8", ("n",)), "path_points.npy": ("<f8", (2,)), "positions.npy": ("<f8", ("n", 2)),
}
#: a record's series name -> its file
OF_SERIES = {"cost": "cost.npy", "moved": "moved.npy", "goals": "goals.npy", "detection": "detection.npy",
             "covered_fraction": "covered_fraction.npy", "seconds": "step_seconds.npy"}


def _header(dtype: str, shape: tuple) -> bytes:
    text = repr({"descr": dtype, "fortran_order": False, "shape": tuple(int(s) for s in shape)})
    body = (text + " " * (HEADER - len(_MAGIC) - 2 - len(text) - 1) + "\n").encode("latin1")
    return _MAGIC + (HEADER - len(_MAGIC) - 2).to_bytes(2, "little") + body


def _read_header(f) -> tuple[str, tuple]:
    head = f.read(HEADER)
    if len(head) < HEADER or head[:len(_MAGIC)] != _MAGIC:
        raise ValueError("not a gridcov trajectory file (header)")
    meta = ast.literal_eval(head[len(_MAGIC) + 2:].decode("latin1").strip())
    return meta["descr"], tuple(meta["shape"])


class _Growing:
    """One growing .npy file: rows appended through a buffer, the header's row count
    rewritten at commit."""

    def __init__(self, path: Path, dtype: str, row: tuple, *, rows: int | None, writable: bool):
        self.path, self.dtype, self.row = path, np.dtype(dtype), row
        self.row_bytes = int(self.dtype.itemsize * np.prod(row, dtype=np.int64))
        if rows is None:                                   # a new file
            with open(path, "wb") as f:
                f.write(_header(dtype, (0, *row)))
            rows = 0
        else:
            with open(path, "rb") as f:
                descr, shape = _read_header(f)
            size = path.stat().st_size - HEADER
            if np.dtype(descr) != self.dtype or tuple(shape[1:]) != row or size < rows * self.row_bytes:
                raise ValueError(f"holds {size // max(1, self.row_bytes)} rows of {descr} {shape[1:]}, "
                                 f"not {rows} of {dtype} {row}")
        self.rows = rows
        self._file = None
        if writable:
            self._file = open(path, "r+b")
            self.truncate(rows)

    def append(self, values) -> None:
        data = np.ascontiguousarray(values, dtype=self.dtype)
        self._file.write(data.tobytes())
        self.rows += data.size * self.dtype.itemsize // self.row_bytes if self.row_bytes else 0

    def truncate(self, rows: int) -> None:
        self._file.flush()
        self._file.truncate(HEADER + rows * self.row_bytes)
        self._file.seek(HEADER + rows * self.row_bytes)
        self.rows = rows

    def commit(self) -> None:
        self._file.flush()
        if config.FSYNC:             # the rows reach the disk before the header that counts them
            os.fsync(self._file.fileno())
        end = self._file.tell()
        self._file.seek(0)
        self._file.write(_header(self.dtype.str, (self.rows, *self.row)))
        self._file.flush()
        if config.FSYNC:
            os.fsync(self._file.fileno())
        self._file.seek(end)

    def array(self, rows: int | None = None) -> np.ndarray:
        """The first ``rows`` rows (all by default), mapped read-only from the file."""
        rows = self.rows if rows is None else rows
        if self._file is not None:
            self._file.flush()
        if rows == 0:
            return np.empty((0, *self.row), dtype=self.dtype)
        return np.memmap(self.path, dtype=self.dtype, mode="r", offset=HEADER, shape=(rows, *self.row))

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None


class TrajectoryFiles:
    """A :class:`gridcov.stepping.RunRecord` store on disk (see the module docstring):
    :meth:`create` for a new run, :meth:`open` for a saved one (cut to its committed
    steps when ``writable``)."""

    NAMES = tuple(SERIES_FILES)

    def __init__(self, folder: Path, n: int, files: dict, last: np.ndarray):
        self.folder = folder
        self._n = n
        self._files = files
        self._last = last

    @classmethod
    def create(cls, folder, start) -> "TrajectoryFiles":
        folder = Path(folder)
        folder.mkdir(exist_ok=True)
        start = np.array(start, dtype=np.float64)
        n = len(start)
        files = {name: _Growing(folder / name, dtype, _rows(shape, n), rows=None, writable=True)
                 for name, (dtype, shape) in SERIES_FILES.items()}
        files["positions.npy"].append(start)
        store = cls(folder, n, files, start)
        store.commit()
        if config.FSYNC:             # the new files' names, too
            fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
        return store

    @classmethod
    def open(cls, folder, steps: int, *, writable: bool) -> "TrajectoryFiles":
        """The first ``steps`` steps saved in ``folder``."""
        folder = Path(folder)
        try:
            with open(folder / "positions.npy", "rb") as f:
                n = _read_header(f)[1][1]
            ends = _Growing(folder / "path_ends.npy", "<i8", (n,), rows=steps, writable=False).array(steps)
            points = int(ends[-1].max(initial=0)) if steps else 0
            rows = {name: steps + 1 if name == "positions.npy" else points if name == "path_points.npy" else steps
                    for name in SERIES_FILES}
            files = {name: _Growing(folder / name, dtype, _rows(shape, n), rows=rows[name], writable=writable)
                     for name, (dtype, shape) in SERIES_FILES.items()}
        except (OSError, ValueError, SyntaxError, KeyError, IndexError) as exc:
            raise ResumeError(f"{folder}: the trajectory cannot be read back ({exc})") from None
        last = np.array(files["positions.npy"].array(steps + 1)[steps])
        return cls(folder, n, files, last)

    # -- the store ---------------------------------------------------------------------------
    @property
    def steps(self) -> int:
        return self._files["positions.npy"].rows - 1

    @property
    def n_robots(self) -> int:
        return self._n

    def append(self, values: dict, paths: tuple | None, positions: np.ndarray) -> None:
        n = self._n
        for name, file in OF_SERIES.items():
            shape = _rows(SERIES_FILES[file][1], n)
            self._files[file].append(values.get(name, np.full(shape, np.nan)))
        points = self._files["path_points.npy"]
        if paths is None:
            paths = tuple(np.array([positions[i]]) for i in range(n))
        self._files["path_ends.npy"].append(points.rows + np.cumsum([len(p) for p in paths]))
        for p in paths:
            points.append(p)
        self._files["positions.npy"].append(positions)
        self._last = positions

    def truncate(self, steps: int) -> None:
        ends = self._files["path_ends.npy"].array(steps)
        points = int(ends[-1].max(initial=0)) if steps else 0
        for name, file in self._files.items():
            file.truncate(steps + 1 if name == "positions.npy" else points if name == "path_points.npy" else
                          min(steps, file.rows))
        self._last = np.array(self._files["positions.npy"].array()[steps])

    def commit(self) -> None:
        """Make the rows written so far part of the files (their headers): what a
        checkpoint costs is the rows written since the last one."""
        for file in self._files.values():
            file.commit()

    def position_at(self, t: int) -> np.ndarray:
        if t == self.steps:
            return self._last
        return np.array(self._files["positions.npy"].array()[t])

    def positions(self) -> np.ndarray:
        return self._files["positions.npy"].array()

    def series(self, name: str) -> np.ndarray:
        return self._files[OF_SERIES[name]].array(self.steps)

    def paths(self) -> "PathSteps":
        return PathSteps(self._files["path_ends.npy"].array(self.steps), self._files["path_points.npy"].array())

    def trail(self, robot: int, upto: int) -> np.ndarray:
        start = self._files["positions.npy"].array()[0, robot:robot + 1]
        ends = self._files["path_ends.npy"].array(self.steps)[:upto]
        if len(ends) == 0:
            return np.array(start)
        flat = np.asarray(ends, dtype=np.int64).reshape(-1)
        starts = np.concatenate([[0], flat[:-1]]).reshape(-1, self._n)[:, robot] + 1     # skip each first point
        stops = ends[:, robot]
        lengths = np.maximum(stops - starts, 0)
        index = np.repeat(starts - np.concatenate([[0], np.cumsum(lengths)[:-1]]), lengths) + \
            np.arange(int(lengths.sum()))
        points = self._files["path_points.npy"].array()
        return np.concatenate([start, points[index]])

    def close(self) -> None:
        for file in self._files.values():
            file.close()


class PathSteps(Sequence):
    """The travelled polylines of every step, read from the files when asked for:
    ``paths[t][i]`` is robot i's (k, 2) polyline in step t."""

    def __init__(self, ends: np.ndarray, points: np.ndarray):
        self._ends = ends
        self._points = points
        self._n = ends.shape[1] if ends.ndim == 2 else 0

    def __len__(self) -> int:
        return len(self._ends)

    def __getitem__(self, t):
        if isinstance(t, slice):
            return [self[i] for i in range(*t.indices(len(self)))]
        t = t + len(self) if t < 0 else t
        if not 0 <= t < len(self):
            raise IndexError(f"step {t} of {len(self)}")
        ends = self._ends[t]
        first = int(self._ends[t - 1][-1]) if t > 0 else 0
        bounds = [first, *map(int, ends)]
        return tuple(np.array(self._points[a:b]) for a, b in zip(bounds[:-1], bounds[1:]))


def _rows(shape: tuple, n: int) -> tuple:
    return tuple(n if s == "n" else s for s in shape)


__all__ = ["TrajectoryFiles", "PathSteps", "SERIES_FILES", "HEADER"]
