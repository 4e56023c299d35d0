"""Scenarios: everything one coverage run needs (map, density, robots, motion, outputs).

A scenario is a validated, immutable :class:`Scenario`, built from a TOML file
(:func:`load_scenario`), from a plain dict (:meth:`Scenario.from_dict`, the form
``summary.json`` stores) or for a bare map (:meth:`Scenario.for_map`), and changed with
:meth:`Scenario.with_overrides` (how command-line options override a file).

The file's sections and keys are listed, with their defaults, in README ("Scenario
files"); ``SCHEMA`` below checks them, key by key. Errors name the file, the section and
the key, what was expected and what was given:
``paper.toml: [motion] max_speed: expected a number > 0 or "unlimited", got 'fast'``.
"""

from __future__ import annotations

import dataclasses
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from .choices import CELL_KINDS, CENTROID_LAWS, COVERAGE_OBJECTIVES, DEFAULT_METHOD, FALLOFFS, FEEDFORWARDS, METHODS, \
    OBJECTIVES, PATH_MODES, method_for
from .errors import describe
from .scenario_checks import (UNLIMITED, Expected, Nested, ScenarioError, boolean, covariance, increasing_times,
                              integer, max_speed, number, one_of, path, paths_list, points, polylines,
                              positive_numbers, resize_mode, snapshot_times, speeds, start, text, weights_list)
from .scenario_team import TeamSpec, check_team, team_arrays, team_table

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

DENSITY_KINDS = ("uniform", "gaussian", "image", "moving_gaussian", "frames")
# the [density] keys each kind uses besides ``kind``
DENSITY_KEYS = {"uniform": (), "gaussian": ("means", "sigma", "cov", "weights", "baseline"),
                "image": ("image", "invert", "resize"),
                "moving_gaussian": ("paths", "sigma", "cov", "weights", "baseline", "speed", "mode"),
                "frames": ("frames", "times", "invert", "resize")}
#: [robots] cells: plain geodesic cells, or weighted ones (see gridcov.weighted)
CELLS = ("plain",) + CELL_KINDS


# -- the sections ---------------------------------------------------------------------------
@dataclass(frozen=True)
class MapSpec:
    path: Path
    resolution: float | None = None
    unknown: str = "obstacle"
    negate: bool | None = None
    largest_component: bool = True
    inflate: float = 0.0


@dataclass(frozen=True)
class DensitySpec:
    kind: str = "uniform"
    means: tuple | None = None
    sigma: float | tuple | None = None
    cov: tuple | None = None
    weights: tuple | None = None
    baseline: float = 0.0
    image: Path | None = None
    invert: bool = False
    resize: bool | str = False       # true: stretch any image; "aspect": resample one of the map's aspect
    paths: tuple | None = None      # moving_gaussian: one polyline per hotspot
    speed: float | tuple = 1.0      # moving_gaussian: m/s along each path
    mode: str = "stop"              # moving_gaussian: at a path's end
    frames: tuple | None = None     # frames: image or .npy files
    times: tuple | None = None      # frames: seconds of each


@dataclass(frozen=True)
class RobotsSpec:
    count: int = 16
    start: str | tuple = "random"
    seed: int = 0
    snap: bool = False
    team: tuple | None = None          # TeamSpec entries, in robot order
    cells: str = "plain"               # "power" or "multiplicative": weighted cells
    balance: bool = False              # adapt the weights so mass shares follow capacities
    balance_tol: float = 0.01
    radius: float | tuple | None = None     # range-limited cells, metres (None: no limit)


@dataclass(frozen=True)
class MotionSpec:
    method: str = DEFAULT_METHOD
    centroid: str = "projected"
    max_speed: float | None = 1.0
    dt: float = 1.0
    iterations: int = 300
    tol: float | None = None        # metres; None: 0.2 of a cell (gridcov.stepping.TOL_CELLS)
    patience: int = 3
    feedforward: str | None = None     # "tvd-d1": anticipate a moving density
    objective: str = "locational"     # or "detection", with [sensing]


@dataclass(frozen=True)
class SensingSpec:
    radius: float
    falloff: str = "exponential"
    scale: float | None = None


@dataclass(frozen=True)
class DeploySpec:
    """Present: compute a near-optimal deployment (gridcov.deploy) from the start, assign
    the robots to it (gridcov.assign_goals) and drive them there at max_speed."""
    starts: int = 1
    budget_steps: int = 4000
    objective: str = "total"


@dataclass(frozen=True)
class OutputSpec:
    dir: Path | None = None
    snapshots: tuple = ()
    animation: bool = True
    mp4: bool = True
    fps: float = 10.0
    max_frames: int = 301
    dpi: int = 150
    numbers: bool | None = None     # robot numbers on the pictures; None: up to 40 robots


# key -> check, per section; the order is the order of the dataclass fields
SCHEMA: dict[str, tuple[type, dict[str, Callable]]] = {
    "map": (MapSpec, {"path": path, "resolution": number(), "unknown": one_of(("obstacle", "free")),
                      "negate": boolean, "largest_component": boolean,
                      "inflate": number(allow_equal=True)}),
    "density": (DensitySpec, {"kind": one_of(DENSITY_KINDS), "means": points, "sigma": positive_numbers,
                              "cov": covariance, "weights": weights_list,
                              "baseline": number(allow_equal=True), "image": path, "invert": boolean,
                              "resize": resize_mode, "paths": polylines, "speed": speeds,
                              "mode": one_of(PATH_MODES), "frames": paths_list, "times": increasing_times}),
    "robots": (RobotsSpec, {"count": integer(1), "start": start, "seed": integer(0), "snap": boolean,
                            "team": team_table, "cells": one_of(CELLS), "balance": boolean,
                            "balance_tol": number(), "radius": positive_numbers}),
    "motion": (MotionSpec, {"method": one_of(METHODS), "centroid": one_of(CENTROID_LAWS),
                            "max_speed": max_speed, "dt": number(), "iterations": integer(0),
                            "tol": number(allow_equal=True), "patience": integer(1),
                            "feedforward": one_of(FEEDFORWARDS), "objective": one_of(COVERAGE_OBJECTIVES)}),
    "sensing": (SensingSpec, {"radius": number(), "falloff": one_of(FALLOFFS), "scale": number()}),
    "deploy": (DeploySpec, {"starts": integer(0), "budget_steps": integer(1), "objective": one_of(OBJECTIVES)}),
    "output": (OutputSpec, {"dir": path, "snapshots": snapshot_times, "animation": boolean, "mp4": boolean,
                            "fps": number(), "max_frames": integer(2), "dpi": integer(20),
                            "numbers": boolean}),
}
TOP_LEVEL = {"name": text, "description": text}
PATH_KEYS = {("map", "path"), ("density", "image"), ("density", "frames"), ("output", "dir")}
# keys that change what is computed; the rest only change the pictures
OUTPUT_SECTION = "output"


@dataclass(frozen=True)
class Scenario:
    """One coverage run's inputs, validated. Paths are absolute."""

    map: MapSpec
    density: DensitySpec = field(default_factory=DensitySpec)
    robots: RobotsSpec = field(default_factory=RobotsSpec)
    motion: MotionSpec = field(default_factory=MotionSpec)
    sensing: SensingSpec | None = None
    deploy: DeploySpec | None = None
    output: OutputSpec = field(default_factory=OutputSpec)
    name: str = ""
    description: str = ""

    # -- building ---------------------------------------------------------------------------
    @classmethod
    def from_dict(cls, data: dict, *, source: str = "scenario", base_dir=None) -> "Scenario":
        """Validate a dict shaped like the TOML file; relative paths are taken from ``base_dir``
        (the current folder when None). Errors name ``source``, the section and the key."""
        base = Path.cwd() if base_dir is None else Path(base_dir)
        if not isinstance(data, dict):
            raise ScenarioError(f"{source}: expected a table of sections, got {describe(data)}")
        known = set(SCHEMA) | set(TOP_LEVEL)
        for key in data:
            if key not in known:
                raise ScenarioError(f"{source}: unknown key {key!r}; expected some of {', '.join(sorted(known))}")
        top = {}
        for key, check in TOP_LEVEL.items():
            if key in data:
                top[key] = check_key(check, data[key], source, None, key)
        if "map" not in data:
            raise ScenarioError(f"{source}: [map] path: missing; a scenario needs the map to cover")
        sections = {}
        for name, (spec_type, checks) in SCHEMA.items():
            if name not in data:
                continue
            table = data[name]
            if not isinstance(table, dict):
                raise ScenarioError(f"{source}: [{name}]: expected a table of keys, got {describe(table)}")
            values = {}
            for key, raw in table.items():
                if key not in checks:
                    raise ScenarioError(f"{source}: [{name}] unknown key {key!r}; expected one of {', '.join(checks)}")
                if raw is None:     # JSON null from summary.json: the default
                    continue
                value = check_key(checks[key], raw, source, name, key)
                if (name, key) in PATH_KEYS:
                    value = tuple(map(_under(base), value)) if isinstance(value, tuple) else _under(base)(value)
                values[key] = value
            sections[name] = values
        if "path" not in sections["map"]:
            raise ScenarioError(f"{source}: [map] path: missing; a scenario needs the map to cover")
        if "sensing" in sections and "radius" not in sections["sensing"]:
            raise ScenarioError(f"{source}: [sensing] radius: missing; the sensing model needs a radius in metres")
        robots = sections.get("robots", {})
        if robots.get("team") is not None:
            total = sum(entry.count for entry in robots["team"])
            if "count" in robots and robots["count"] != total:
                raise ScenarioError(f"{source}: [robots] count: {robots['count']} robots but [[robots.team]] "
                                    f"lists {total}")
            robots["count"] = total
        if isinstance(robots.get("start"), tuple) and "count" not in robots:
            robots["count"] = len(robots["start"])
        motion = sections.get("motion", {})
        if "method" not in motion and motion.get("objective") == "detection":
            motion["method"] = method_for(None, "detection")      # the detection objective's cells
        built = {name: SCHEMA[name][0](**values) for name, values in sections.items()}
        scenario = cls(**built, **top)
        scenario._check_together(source)
        return scenario

    @classmethod
    def for_map(cls, map_path, **sections) -> "Scenario":
        """A scenario with the defaults for a map file; ``sections`` as in :meth:`from_dict`,
        e.g. ``Scenario.for_map("maps/office.yaml", robots={"count": 8})``."""
        data = {"map": {"path": str(map_path)}, **sections}
        data["map"] = {"path": str(map_path), **sections.get("map", {})}
        return cls.from_dict(data, source="scenario")

    def with_overrides(self, overrides: dict, *, source: str = "command line",
                       base_dir=None) -> "Scenario":
        """A new scenario with ``{"section.key": value}`` replaced, checked as in a file.
        ``None`` values are skipped (an option that was not given). An objective of
        "detection" given without a method takes Dijkstra cells, as in a file, unless the
        scenario's method is other than the default."""
        data = self.to_dict()
        if overrides.get("motion.objective") == "detection" and overrides.get("motion.method") is None \
                and data.get("motion", {}).get("method") == DEFAULT_METHOD:
            del data["motion"]["method"]
        for dotted, value in overrides.items():
            if value is None:
                continue
            if "." in dotted:
                section, key = dotted.split(".", 1)
                data.setdefault(section, {})[key] = value
            else:
                data[dotted] = value
        base = Path.cwd() if base_dir is None else Path(base_dir)
        return Scenario.from_dict(data, source=source, base_dir=base)

    def _check_together(self, source: str) -> None:
        d = self.density
        if d.kind in ("gaussian", "moving_gaussian"):
            centres = "means" if d.kind == "gaussian" else "paths"
            if getattr(d, centres) is None:
                raise ScenarioError(f"{source}: [density] {centres}: missing; kind = \"{d.kind}\" needs "
                                    + ("the means [[x, y], ...] in metres" if centres == "means" else
                                       "the hotspots' paths [[[x, y], ...], ...] in metres"))
            if (d.sigma is None) == (d.cov is None):
                raise ScenarioError(f"{source}: [density] sigma: give exactly one of sigma (metres) "
                                    f"or cov (m^2) for kind = \"{d.kind}\"")
            k = len(getattr(d, centres))
            if isinstance(d.speed, tuple) and len(d.speed) != k:
                raise ScenarioError(f"{source}: [density] speed: expected one value per path ({k}), "
                                    f"got {len(d.speed)}")
            one_cov = d.cov is not None and isinstance(d.cov[0][0], float)
            for key, value in (("sigma", d.sigma), ("weights", d.weights), ("cov", None if one_cov else d.cov)):
                if isinstance(value, tuple) and len(value) != k:
                    raise ScenarioError(f"{source}: [density] {key}: expected one value per "
                                        f"{centres[:-1]} ({k}), got {len(value)}")
        elif d.kind == "image" and d.image is None:
            raise ScenarioError(f"{source}: [density] image: missing; kind = \"image\" needs an image file")
        elif d.kind == "frames":
            if d.frames is None or d.times is None:
                raise ScenarioError(f"{source}: [density] {'frames' if d.frames is None else 'times'}: missing; "
                                    f"kind = \"frames\" needs frames (image or .npy files) and their times")
            if len(d.frames) != len(d.times):
                raise ScenarioError(f"{source}: [density] times: expected one time per frame ({len(d.frames)}), "
                                    f"got {len(d.times)}")
        allowed = DENSITY_KEYS[d.kind]
        defaults = DensitySpec()
        for f in dataclasses.fields(DensitySpec):
            if f.name != "kind" and f.name not in allowed and getattr(d, f.name) != getattr(defaults, f.name):
                raise ScenarioError(f"{source}: [density] {f.name}: not used with kind = \"{d.kind}\"")
        r = self.robots
        if isinstance(r.start, tuple) and len(r.start) != r.count:
            raise ScenarioError(f"{source}: [robots] count: {r.count} robots but start lists {len(r.start)} positions")
        check_team(self, source)
        m = self.motion
        if m.objective == "detection" and (self.sensing is None or m.method != "dijkstra" or r.radius
                                           or r.cells != "plain" or r.balance):
            raise ScenarioError(f'{source}: [motion] objective: "detection" needs [sensing], method = "dijkstra" '
                                f'(or no method), plain cells and no radius')
        if isinstance(r.radius, tuple) and len(r.radius) != r.count:
            raise ScenarioError(f"{source}: [robots] radius: expected one radius per robot ({r.count}), "
                                f"got {len(r.radius)}")
        for t in self.output.snapshots:
            steps = t / self.motion.dt
            if abs(steps - round(steps)) > 1e-9 * max(1.0, steps):
                raise ScenarioError(f"{source}: [output] snapshots: {t:g} s is not a whole number of "
                                    f"steps of dt = {self.motion.dt:g} s")

    def team_arrays(self) -> dict:
        """Per robot, from [[robots.team]] and [motion]: see gridcov.scenario_team.team_arrays."""
        return team_arrays(self)

    # -- reading back --------------------------------------------------------------------------
    def to_dict(self) -> dict:
        """A plain, JSON-ready dict that :meth:`from_dict` turns back into this scenario."""
        out: dict[str, Any] = {}
        if self.name:
            out["name"] = self.name
        if self.description:
            out["description"] = self.description
        for name in SCHEMA:
            spec = getattr(self, name)
            if spec is None:
                continue
            out[name] = {k: _plain(v) for k, v in dataclasses.asdict(spec).items() if v is not None}
            if name == "density":
                out[name] = {k: v for k, v in out[name].items() if k == "kind" or k in DENSITY_KEYS[spec.kind]}
            if name == "robots":     # the keys of robots that differ, only when used
                defaults = RobotsSpec()
                out[name] = {k: v for k, v in out[name].items()
                             if k not in ("cells", "balance", "balance_tol") or v != getattr(defaults, k)}
            if name == "motion" and spec.max_speed is None:
                out[name]["max_speed"] = UNLIMITED
        return out

    def computation(self) -> dict:
        """The parts that decide the result (everything but ``[output]``, names and text)."""
        return {k: v for k, v in self.to_dict().items() if k not in (OUTPUT_SECTION, "name", "description")}

    def step_of(self, time_s: float) -> int:
        """The step index at a time in seconds."""
        return int(round(time_s / self.motion.dt))


def _plain(value):
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    return str(value) if isinstance(value, Path) else value


def check_key(check, raw, source, section, key):
    """``check(raw)``, its ValueError turned into a ScenarioError naming the file, section and key."""
    where = f"[{section}] {key}" if section else key
    try:
        return check(raw)
    except Nested as exc:
        raise ScenarioError(f"{source}: [{section}] {exc.where}: expected {exc}, got {describe(exc.given)}") from None
    except Expected as exc:
        raise ScenarioError(f"{source}: {where}: expected {exc}, got {describe(raw)}") from None


def _under(base: Path):
    return lambda value: (base / value).resolve() if not value.is_absolute() else value


def read_toml(path: Path, what: str) -> tuple[str, dict]:
    """The text of a ``what`` TOML file (scenario, sweep) and the table it holds; a
    one-line ScenarioError when it is missing, a folder, not text or not TOML."""
    if not path.exists():
        raise ScenarioError(f"{path}: no such {what} file")
    if path.is_dir():
        raise ScenarioError(f"{path}: expected a {what} file, got a folder")
    try:
        text = path.read_text(encoding="utf-8")
        return text, tomllib.loads(text)
    except UnicodeDecodeError:
        raise ScenarioError(f"{path}: not a text file (expected TOML)") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from None


def load_scenario(path) -> Scenario:
    """Read and validate a scenario TOML file; relative paths inside are relative to it."""
    path = Path(path)
    _, data = read_toml(path, "scenario")
    scenario = Scenario.from_dict(data, source=str(path), base_dir=path.resolve().parent)
    if not scenario.name:
        scenario = dataclasses.replace(scenario, name=path.stem)
    return scenario


def check_value(section: str, key: str, raw):
    """Check one value as the file would (command-line options); ValueError says what was expected."""
    try:
        return SCHEMA[section][1][key](raw)
    except Expected as exc:
        raise ValueError(f"expected {exc}, got {describe(raw)}") from None


__all__ = ["Scenario", "MapSpec", "DensitySpec", "RobotsSpec", "TeamSpec", "MotionSpec", "SensingSpec", "OutputSpec",
           "ScenarioError", "load_scenario", "check_value", "SCHEMA", "DENSITY_KINDS", "UNLIMITED"]
