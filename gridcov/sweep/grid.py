"""A sweep's grid of tasks, expanded lazily: a task is built (its scenario validated,
its row's inputs filled) only when asked for, so a grid of a million tasks costs its axes,
not a million scenarios.

Task ids (see :mod:`gridcov.sweep.spec`) are the SHA-256 of the task's computation as
canonical JSON. :meth:`TaskGrid.ids` computes them without building scenarios: each
section's JSON is assembled from the base scenario's normalised section and the axes'
normalised values (cached per combination of the axes touching that section); every
task that is built checks that both ways give the same id.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import GridcovError
from ..provenance import map_files, sha256_file
from ..scenario import RobotsSpec, Scenario, ScenarioError, check_value


@dataclass(frozen=True)
class Axis:
    column: str
    key: str                  # scenario key ("robots.count"), or "map" / "density" for whole sections
    values: tuple             # (label, value) pairs


@dataclass(frozen=True)
class Task:
    """One cell of the grid: its scenario, its id and the input columns of its row."""

    id: str
    index: int
    scenario: Scenario
    inputs: dict
    work: float        # free cells x iterations: bigger tasks are sent first

    def row(self, result: dict) -> dict:
        return {**self.inputs, **result, "map_path": str(self.scenario.map.path),
                "scenario": json.dumps(self.scenario.to_dict(), sort_keys=True)}


def as_text(value) -> str:
    """An axis value as text: strings as they are, the rest as JSON."""
    return value if isinstance(value, str) else json.dumps(value)


def map_key(table: dict) -> str:
    return json.dumps({k: table.get(k) for k in ("path", "resolution", "unknown", "negate")}, sort_keys=True)


def _file_digest(path: Path) -> str:
    digest = hashlib.sha256()
    for f in map_files(Path(path)):
        digest.update(sha256_file(f).encode())
    return digest.hexdigest()


def _canonical(data: dict) -> str:
    return json.dumps(data, sort_keys=True, separators=(",", ":"))


def _digest_paths(data: dict, digests: dict) -> dict:
    """The computation with the map and density image files replaced by their SHA-256."""
    for section, key in (("map", "path"), ("density", "image")):
        if key in data.get(section, {}):
            path = data[section][key]
            if path not in digests:
                digests[path] = _file_digest(Path(path))
            data[section][key] = {"sha256": digests[path]}
    return data


def task_id(scenario: Scenario, digests: dict) -> str:
    """A stable hash of what decides the task's result."""
    return hashlib.sha256(_canonical(_digest_paths(scenario.computation(), digests)).encode()).hexdigest()[:16]


def task_inputs(s: Scenario, task_id: str, labels: dict, axes: list[Axis]) -> dict:
    start = s.robots.start
    inputs = {"task_id": task_id, "map": labels["map"], "density": labels["density"], "robots": s.robots.count,
              "start": start if isinstance(start, str) else "listed", "method": s.motion.method,
              "centroid": s.motion.centroid, "iterations": s.motion.iterations, "seed": s.robots.seed,
              "max_speed": s.motion.max_speed, "dt": s.motion.dt, "tol": s.motion.tol,
              "patience": s.motion.patience, "sensing_radius": None if s.sensing is None else s.sensing.radius,
              "deploy": s.deploy is not None}
    for axis in axes:
        if axis.column not in inputs:
            section, key = axis.key.split(".")
            value = getattr(getattr(s, section), key)
            inputs[axis.column] = value if isinstance(value, (int, float, str, bool)) or value is None \
                else as_text(list(value) if isinstance(value, tuple) else str(value))
    return inputs


class TaskGrid(Sequence):
    """Every combination of the axes (the last axis fastest, as ``itertools.product``),
    as a sequence of :class:`Task`, each built when it is asked for."""

    def __init__(self, scenario: dict, axes: list[Axis], source: str, free_cells: dict):
        self._scenario = scenario
        self._axes = axes
        self._source = source
        self._free_cells = free_cells
        self._sizes = tuple(len(a.values) for a in axes)
        self._strides = tuple(math.prod(self._sizes[k + 1:]) for k in range(len(axes)))
        self._len = math.prod(self._sizes)
        self._varying = [a.column for a in axes if len(a.values) > 1]
        self._digests: dict = {}
        self._ids: np.ndarray | None = None
        self._fragments = None

    def __len__(self) -> int:
        return self._len

    def __getitem__(self, index):
        if isinstance(index, slice):
            return [self.task(i) for i in range(*index.indices(self._len))]
        return self.task(index)

    def __iter__(self):
        for i in range(self._len):
            yield self.task(i)

    @property
    def axes(self) -> list[Axis]:
        return self._axes

    def combo(self, index: int) -> tuple:
        """The value index of each axis for task ``index``."""
        return tuple((index // s) % n for s, n in zip(self._strides, self._sizes))

    def data(self, combo) -> dict:
        """The scenario dict of a combination, as the sweep file would write it."""
        data = copy.deepcopy(self._scenario)
        labels = {}
        for axis, j in zip(self._axes, combo):
            label, value = axis.values[j]
            labels[axis.column] = label
            if axis.key in ("map", "density"):
                data[axis.key] = copy.deepcopy(value)
            else:
                section, key = axis.key.split(".")
                data.setdefault(section, {})[key] = label      # as written: from_dict checks it again
        # the task's name, for its pictures: what sets it apart
        data["name"] = ", ".join(f"{c} {as_text(labels[c])}" for c in self._varying) or \
            self._scenario.get("name") or str(labels["map"])
        return data, labels

    def build(self, combo) -> Scenario:
        data, _ = self.data(combo)
        index = sum(j * s for j, s in zip(combo, self._strides))
        return Scenario.from_dict(data, source=f"{self._source}: [sweep] task {index} ({data['name']})")

    def check(self) -> None:
        """Validate the grid up front without building every task: every value of each
        axis (up to a thousand) with the others at their first, and together the
        values of axes that set keys of one section (which are checked together, such
        as a start list and the robot count), where they are few."""
        self._prepared()
        zero = [0] * len(self._axes)
        for k, axis in enumerate(self._axes):
            if len(axis.values) <= 1000:
                for j in range(1, len(axis.values)):
                    self.build(tuple(zero[:k] + [j] + zero[k + 1:]))
        for ks in self._prepared()["sections"].values():
            small = [k for k in ks if len(self._axes[k].values) <= 100]
            if len(small) < 2 or math.prod(len(self._axes[k].values) for k in small) > 10_000:
                continue
            for js in itertools.product(*(range(len(self._axes[k].values)) for k in small)):
                combo = list(zero)
                for k, j in zip(small, js):
                    combo[k] = j
                self.build(tuple(combo))

    def task(self, index: int) -> Task:
        """Task ``index``, built now (its scenario validated; its id checked against
        :meth:`id`)."""
        if index < 0:
            index += self._len
        if not 0 <= index < self._len:
            raise IndexError(f"task {index} of a grid of {self._len}")
        combo = self.combo(index)
        data, labels = self.data(combo)
        built = Scenario.from_dict(data, source=f"{self._source}: [sweep] task {index} ({data['name']})")
        tid = task_id(built, self._digests)
        if tid != self.id(index):
            raise GridcovError(f"{self._source}: [sweep] task {index}: its id {tid} differs from the grid's "
                               f"{self.id(index)}; this is a gridcov bug, please report it")
        work = float(self._free_cells[map_key(data["map"])]) * max(1, built.motion.iterations)
        return Task(tid, index, built, task_inputs(built, tid, labels, self._axes), work)

    # -- ids without building ---------------------------------------------------------------
    def id(self, index: int) -> str:
        return self._id_of(self.combo(index))

    def ids(self) -> np.ndarray:
        """(len,) the task ids in grid order, as 16-byte ASCII (``np.bytes_``).

        The canonical text is the sections' texts in name order, so the hash is fed one
        section at a time, a copy of the state taken at each level: each section's text
        is made once per combination of its axes, and each task costs one copy and one
        update of the hash."""
        if self._ids is not None:
            return self._ids
        frag = self._prepared()
        names = sorted(frag["base"])
        levels = []
        for depth, name in enumerate(names):
            ks = frag["sections"].get(name, ())
            combos = list(itertools.product(*(range(self._sizes[k]) for k in ks)))
            opening, closing = ("{" if depth == 0 else ","), ("}" if depth == len(names) - 1 else "")
            texts = [f"{opening}{json.dumps(name)}:{self._make_section(name, dict(zip(ks, js)))}{closing}".encode()
                     for js in combos]
            offsets = [sum(j * self._strides[k] for k, j in zip(ks, js)) for js in combos]
            levels.append((texts, offsets))
        ids = np.empty(self._len, dtype="S16")

        def walk(depth: int, state, offset: int) -> None:
            texts, offsets = levels[depth]
            if depth == len(levels) - 1:
                for text, off in zip(texts, offsets):
                    h = state.copy()
                    h.update(text)
                    ids[offset + off] = h.hexdigest()[:16]
                return
            for text, off in zip(texts, offsets):
                h = state.copy()
                h.update(text)
                walk(depth + 1, h, offset + off)

        walk(0, hashlib.sha256(), 0)
        self._ids = ids
        return ids

    def work(self) -> np.ndarray:
        """(len,) free cells x iterations of every task, without building any."""
        index = np.arange(self._len, dtype=np.int64)
        frag = self._prepared()
        cells = np.full(self._len, float(self._free_cells[map_key(frag["map_table"])]))
        iterations = np.full(self._len, float(max(1, frag["base"]["motion"].get("iterations", 300))))
        for k, axis in enumerate(self._axes):
            j = (index // self._strides[k]) % self._sizes[k]
            if axis.key == "map":
                cells = np.array([float(self._free_cells[map_key(v)]) for _, v in axis.values])[j]
            elif axis.key == "motion.iterations":
                iterations = np.array([float(max(1, check_value("motion", "iterations", lab)))
                                       for lab, _ in axis.values])[j]
        return cells * iterations

    def _prepared(self) -> dict:
        if self._fragments is not None:
            return self._fragments
        first = self.build(tuple(0 for _ in self._axes))
        base = _digest_paths(first.computation(), self._digests)
        per_axis = []          # (section, key or None, [normalised value per axis value])
        for axis in self._axes:
            if axis.key in ("map", "density"):
                values = [_normal_section(axis.key, value, self._digests) for _, value in axis.values]
                per_axis.append((axis.key, None, values))
            else:
                section, key = axis.key.split(".")
                values = [_normal_value(section, key, label) for label, _ in axis.values]
                per_axis.append((section, key, values))
            texts = [_canonical(v) if not isinstance(v, _Dropped) else "" for v in per_axis[-1][2]]
            if len(set(texts)) < len(texts):
                a, b = _first_repeat(texts)
                raise ScenarioError(f"{self._source}: [sweep] {axis.column}: values {a} and {b} are the same "
                                    f"computation once read (1 and 1.0? two map files with the same content?)")
        robots = self._scenario.get("robots", {})
        count_given = "count" in robots or any(a.key == "robots.count" for a in self._axes)
        sections = {}
        for k, (section, _, _) in enumerate(per_axis):
            sections.setdefault(section, []).append(k)
        map_table = self._axes[0].values[0][1] if self._axes and self._axes[0].key == "map" else \
            self._scenario["map"]
        self._fragments = {"base": base, "per_axis": per_axis, "sections": sections, "count_given": count_given,
                           "map_table": map_table}
        return self._fragments

    def _make_section(self, name: str, picks: dict) -> str:
        """The canonical text of section ``name`` with axis k at value ``picks[k]``."""
        frag = self._prepared()
        section = dict(frag["base"][name])
        for k, j in picks.items():
            _, field, values = frag["per_axis"][k]
            value = values[j]
            if field is None:
                section = dict(value)
            elif isinstance(value, _Dropped):
                section.pop(field, None)
            else:
                section[field] = value
        if name == "robots" and not frag["count_given"]:
            start = section.get("start")
            section["count"] = len(start) if isinstance(start, list) else RobotsSpec().count
        return _canonical(section)

    def _id_of(self, combo) -> str:
        frag = self._prepared()
        text = "{" + ",".join(f"{json.dumps(name)}:"
                              f"{self._make_section(name, {k: combo[k] for k in frag['sections'].get(name, ())})}"
                              for name in sorted(frag["base"])) + "}"
        return hashlib.sha256(text.encode()).hexdigest()[:16]


class _Dropped:
    """A value that to_dict leaves out (None)."""


def _normal_value(section: str, key: str, raw):
    """A scenario value as ``Scenario.to_dict`` writes it."""
    value = check_value(section, key, raw)
    if section == "motion" and key == "max_speed" and value is None:
        return "unlimited"
    if value is None:
        return _Dropped()
    return json.loads(json.dumps(value, default=str))      # tuples as lists, paths as text: to_dict's form


def _normal_section(name: str, table: dict, digests: dict) -> dict:
    """A whole [map] or [density] table as the task's computation holds it."""
    data = {"map": table} if name == "map" else {"map": {"path": "."}, "density": table}
    section = Scenario.from_dict(data, source="sweep").computation()[name]
    return _digest_paths({name: section}, digests)[name]


def _first_repeat(texts: list) -> tuple:
    seen = {}
    for i, text in enumerate(texts):
        if text in seen:
            return seen[text], i
        seen[text] = i
    raise AssertionError


__all__ = ["Axis", "Task", "TaskGrid", "task_id", "task_inputs", "as_text", "map_key"]
