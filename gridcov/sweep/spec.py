"""The sweep file: a scenario plus a ``[sweep]`` table of axes, expanded lazily into
tasks (:class:`~gridcov.sweep.grid.TaskGrid`: a task is built when it is sent).

Every value is checked up front as the scenario file's key would be, each map is read
once, and the combinations whose keys are checked together are built (see
:meth:`TaskGrid.check`), so a bad file stops the sweep before anything runs; errors are
one line naming the file and the key. A grid of more than 10^5 tasks warns. A task's id is a hash of what decides its result (the
scenario without ``[output]`` or names, map and density images replaced by the SHA-256
of their files): reordered axes, an extended grid or moved maps keep the ids of the
tasks already done; a changed map file or setting is a new task.
"""

from __future__ import annotations

import dataclasses
import json
import warnings
from dataclasses import dataclass
from pathlib import Path

from ..errors import GridcovError, GridcovWarning, describe
from ..maps import load_map
from ..scenario import PATH_KEYS, SCHEMA, TOP_LEVEL, Scenario, ScenarioError, boolean, check_key, check_value, \
    load_scenario, read_toml
from ..scenario import path as path_check
from .grid import Axis, Task, TaskGrid, as_text, map_key

#: Above this many tasks a sweep file warns (each task is a run and a row file).
LARGE_GRID = 100_000

# [sweep] list key -> the scenario key each value sets and the result column that holds it;
# the order is the grid's (seeds vary fastest), [sweep.vary] keys go before the seeds
AXES = {
    "maps": ("map", "map"),
    "densities": ("density", "density"),
    "robots": ("robots.count", "robots"),
    "starts": ("robots.start", "start"),
    "methods": ("motion.method", "method"),
    "centroids": ("motion.centroid", "centroid"),
    "iterations": ("motion.iterations", "iterations"),
    "seeds": ("robots.seed", "seed"),
}


SWEEP_KEYS = ("dir", "outputs", *AXES, "vary")


# scenario keys that have a column of their own (a [sweep.vary] key that is not here gets
# a column named after it)
COLUMN_OF = {scenario_key: column for scenario_key, column in AXES.values()} | {
    "motion.max_speed": "max_speed", "motion.dt": "dt", "motion.tol": "tol",
    "motion.patience": "patience", "sensing.radius": "sensing_radius"}


INPUT_COLUMNS = ("task_id", "map", "density", "robots", "start", "method", "centroid", "iterations", "seed",
                 "max_speed", "dt", "tol", "patience", "sensing_radius", "deploy")


RESULT_COLUMNS = ("status", "error", "initial_cost", "final_cost", "improvement", "best_cost", "steps",
                  "converged", "converged_step", "covered_fraction", "detection", "distance_m", "free_cells",
                  "wall_s", "worker", "finished", "gridcov", "out_dir")


TRAILING_COLUMNS = ("map_path", "scenario")


AXIS_NOUNS = {"map": "maps", "density": "densities", "robots": "robot counts", "start": "starts",
              "method": "methods", "centroid": "centroids", "iterations": "iteration limits", "seed": "seeds"}


@dataclass(frozen=True)
class Sweep:
    """A validated sweep: its tasks in grid order and where its folder goes."""

    name: str
    tasks: TaskGrid     # a Sequence of Task, each built when asked for
    axes: dict          # result column -> the distinct values it takes, in grid order
    dir: Path | None
    outputs: bool
    source: str
    text: str = ""

    @property
    def varying(self) -> tuple:
        """The input columns that take more than one value, in grid order."""
        return tuple(column for column, values in self.axes.items() if len(values) > 1)

    @property
    def columns(self) -> tuple:
        extra = tuple(c for c in self.axes if c not in INPUT_COLUMNS)
        return INPUT_COLUMNS + extra + RESULT_COLUMNS + TRAILING_COLUMNS

    def describe(self) -> str:
        """``120 tasks: 5 maps x 3 robot counts x 2 starts x 4 seeds``."""
        sizes = " x ".join(f"{len(v)} {AXIS_NOUNS.get(c, f'values of {c}')}" for c, v in self.axes.items()
                           if len(v) > 1)
        return f"{len(self.tasks)} task{'s' if len(self.tasks) != 1 else ''}" + (f": {sizes}" if sizes else "")

    @classmethod
    def from_dict(cls, data: dict, *, source: str = "sweep", base_dir=None, text: str = "") -> "Sweep":
        """Validate a dict shaped like the sweep file and expand its grid; relative paths are
        taken from ``base_dir`` (the current folder when None)."""
        base_dir = Path.cwd() if base_dir is None else Path(base_dir)
        if not isinstance(data, dict):
            raise ScenarioError(f"{source}: expected a table of sections, got {describe(data)}")
        known = ("base", "sweep", *TOP_LEVEL, *SCHEMA)
        for key in data:
            if key not in known:
                raise ScenarioError(f"{source}: unknown key {key!r}; expected some of {', '.join(known)}")
        if "sweep" not in data:
            raise ScenarioError(f"{source}: [sweep]: missing; a sweep file needs a [sweep] table of axes "
                                f"(maps, robots, starts, methods, seeds, ...)")
        table = data["sweep"]
        if not isinstance(table, dict):
            raise ScenarioError(f"{source}: [sweep]: expected a table of axes, got {describe(table)}")
        for key in table:
            if key not in SWEEP_KEYS:
                raise ScenarioError(f"{source}: [sweep] unknown key {key!r}; expected one of {', '.join(SWEEP_KEYS)}")
        for key, check in TOP_LEVEL.items():
            if key in data:
                check_key(check, data[key], source, None, key)
        scenario = _base_scenario(data, source, base_dir)
        outputs = check_key(boolean, table.get("outputs", False), source, "sweep", "outputs")
        out = None
        if "dir" in table:
            out = check_key(path_check, table["dir"], source, "sweep", "dir")
            out = out if out.is_absolute() else (base_dir / out).resolve()
        free_cells: dict = {}       # each map is read once: to check it, and to size its tasks
        axes = _axes(table, scenario, source, base_dir, free_cells)
        tasks = TaskGrid(scenario, axes, source, free_cells)
        tasks.check()
        if len(tasks) > LARGE_GRID:
            warnings.warn(f"{source}: {len(tasks)} tasks (more than {LARGE_GRID}): every one is a run with a row "
                          f"file of its own; check the grid is what you mean (--dry-run says what would run)",
                          GridcovWarning, stacklevel=3)
        return cls(name=data.get("name", ""), tasks=tasks, axes=_axis_values(axes), dir=out, outputs=outputs,
                   source=source, text=text)


def load_sweep(path) -> Sweep:
    """Read and validate a sweep TOML file; relative paths inside are relative to it."""
    path = Path(path)
    text, data = read_toml(path, "sweep")
    sweep = Sweep.from_dict(data, source=str(path), base_dir=path.resolve().parent, text=text)
    return sweep if sweep.name else dataclasses.replace(sweep, name=path.stem)


def _checked_value(section: str, key: str, raw, where: str):
    try:
        return check_value(section, key, raw)
    except ValueError as exc:
        raise ScenarioError(f"{where}: {exc}") from None


def _base_scenario(data: dict, source: str, base_dir: Path) -> dict:
    """The scenario sections every task starts from, as a dict: the base file's (paths made
    absolute), with the sweep file's sections laid over it."""
    merged: dict = {}
    if "base" in data:
        raw = data["base"]
        if not isinstance(raw, str) or not raw:
            raise ScenarioError(f"{source}: base: expected the path of a scenario file (a string), "
                                f"got {describe(raw)}")
        path = Path(raw) if Path(raw).is_absolute() else base_dir / raw
        if not path.is_file():
            raise ScenarioError(f"{source}: base: {path}: no such scenario file")
        merged = load_scenario(path).to_dict()
        merged.pop("description", None)
        merged.get("output", {}).pop("dir", None)   # the sweep decides where runs go
    for key in TOP_LEVEL:
        if key in data:
            merged[key] = data[key]
    for section in SCHEMA:
        if section not in data:
            continue
        given = data[section]
        if not isinstance(given, dict):
            raise ScenarioError(f"{source}: [{section}]: expected a table of keys, got {describe(given)}")
        given = {k: _absolute(section, k, v, base_dir) for k, v in given.items()}
        merged[section] = dict(given) if section == "density" else {**merged.get(section, {}), **given}
    return merged


def _absolute(section: str, key: str, value, base_dir: Path):
    """Relative paths of the sweep file, taken from its folder (a base file's are absolute)."""
    if (section, key) in PATH_KEYS and isinstance(value, str) and value and not Path(value).is_absolute():
        return str((base_dir / value).resolve())
    return value


def _axes(table: dict, scenario: dict, source: str, base_dir: Path, free_cells: dict) -> list[Axis]:
    axes = []
    for name, (key, column) in AXES.items():
        if name == "seeds":
            axes.extend(_vary(table.get("vary"), source))
        if name not in table:
            continue
        raw = table[name]
        where = f"{source}: [sweep.densities]" if name == "densities" else f"{source}: [sweep] {name}"
        if name == "densities":
            values = _densities(raw, where, base_dir)
        else:
            if not isinstance(raw, list) or not raw:
                raise ScenarioError(f"{where}: expected a non-empty list of values, got {describe(raw)}")
            if name == "maps":
                values = [_map_entry(item, f"{where}[{i}]", scenario.get("map", {}), base_dir, free_cells)
                          for i, item in enumerate(raw)]
                _distinct_names(values, where)
            else:
                section, k = key.split(".")
                values = [(item, _checked_value(section, k, item, f"{where}[{i}]")) for i, item in enumerate(raw)]
        _no_repeats(values, where)
        axes.append(Axis(column, key, tuple(values)))
    if not any(a.column == "map" for a in axes):
        if "path" not in scenario.get("map", {}):
            raise ScenarioError(f"{source}: [sweep] maps: missing; give the maps to cover (or [map] path, "
                                f"or a base scenario)")
        entry = scenario["map"]
        axes.insert(0, Axis("map", "map", (_map_entry(entry, f"{source}: [map]", {}, base_dir, free_cells),)))
    if not any(a.column == "density" for a in axes):
        density = scenario.get("density", {"kind": "uniform"})
        axes.insert(1, Axis("density", "density", ((str(density.get("kind", "uniform")), density),)))
    return axes


def _vary(raw, source: str) -> list[Axis]:
    if raw is None:
        return []
    where = f"{source}: [sweep.vary]"
    if not isinstance(raw, dict):
        raise ScenarioError(f"{where}: expected a table of \"section.key\" = [values], got {describe(raw)}")
    axes = []
    named = {key: name for name, (key, _) in AXES.items()}
    for dotted, values in raw.items():
        section, _, key = dotted.partition(".")
        if dotted in named or section in ("map", "density"):
            axis = named.get(dotted, "maps" if section == "map" else "densities")
            raise ScenarioError(f"{where} {dotted!r}: sweep it with [sweep] {axis}")
        if section == "output":
            raise ScenarioError(f"{where} {dotted!r}: [output] keys change only the pictures, not a result")
        if section not in SCHEMA or key not in SCHEMA[section][1]:
            keys = ", ".join(f"{s}.{k}" for s, (_, checks) in SCHEMA.items() if s not in ("map", "density", "output")
                             for k in checks if f"{s}.{k}" not in named)
            raise ScenarioError(f"{where}: unknown key {dotted!r}; expected one of {keys}")
        if not isinstance(values, list) or not values:
            raise ScenarioError(f"{where} {dotted!r}: expected a non-empty list of values, got {describe(values)}")
        checked = [(v, _checked_value(section, key, v, f"{where} {dotted!r}[{i}]")) for i, v in enumerate(values)]
        _no_repeats(checked, f"{where} {dotted!r}")
        axes.append(Axis(COLUMN_OF.get(dotted, dotted), dotted, tuple(checked)))
    return axes


def _no_repeats(values, where: str) -> None:
    seen = set()
    for label, _ in values:
        marker = json.dumps(label, sort_keys=True, default=str)
        if marker in seen:
            raise ScenarioError(f"{where}: {describe(label)} is listed twice")
        seen.add(marker)


def _distinct_names(values, where: str) -> None:
    first = {}
    for i, (name, _) in enumerate(values):
        if name in first:
            raise ScenarioError(f"{where}[{i}]: the name {name!r} is taken by {where.rsplit(' ', 1)[-1]}"
                                f"[{first[name]}]; give the entry a name = \"...\"")
        first[name] = i


def _map_entry(item, where: str, base_map: dict, base_dir: Path, free_cells: dict):
    """(name, [map] table) of one ``maps`` entry; the file is read to check it."""
    if isinstance(item, str):
        item = {"path": item}
    if not isinstance(item, dict):
        raise ScenarioError(f"{where}: expected a map file path or a table of [map] keys, got {describe(item)}")
    checks = SCHEMA["map"][1]
    entry = {}
    for key, value in item.items():
        if key == "name":
            check_key(TOP_LEVEL["name"], value, where, None, "name")
            continue
        if key not in checks:
            raise ScenarioError(f"{where}: unknown key {key!r}; expected one of name, {', '.join(checks)}")
        _checked_value("map", key, value, f"{where} {key}")
        entry[key] = _absolute("map", key, value, base_dir)
    if "path" not in entry:
        raise ScenarioError(f"{where}: path: missing; a map entry needs the map file's path")
    table = {**{k: v for k, v in base_map.items() if k != "path"}, **entry}
    path = Path(table["path"])
    key = map_key(table)
    if key not in free_cells:
        try:
            overrides = {k: table[k] for k in ("resolution", "unknown", "negate") if table.get(k) is not None}
            free_cells[key] = load_map(path, **overrides).free_count
        except GridcovError as exc:
            raise type(exc)(f"{where}: {exc}") from None
    return item.get("name", path.stem), table


def _densities(raw, where: str, base_dir: Path):
    if not isinstance(raw, dict) or not raw:
        raise ScenarioError(f"{where}: expected a table of named [density] tables, e.g. "
                            f"uniform = {{kind = \"uniform\"}}, got {describe(raw)}")
    values = []
    for name, table in raw.items():
        if not isinstance(table, dict):
            raise ScenarioError(f"{where} {name}: expected a [density] table, got {describe(table)}")
        table = {k: _absolute("density", k, v, base_dir) for k, v in table.items()}
        # the density's own checks, on a placeholder map (no file is read)
        Scenario.from_dict({"map": {"path": "."}, "density": table}, source=f"{where} {name}")
        values.append((name, table))
    return values


def hashable(value):
    """A row's value as a dict key: lists and tables as JSON."""
    return json.dumps(value) if isinstance(value, (list, dict)) else value


def _axis_values(axes: list[Axis]) -> dict:
    return {a.column: [as_text(label) if not isinstance(label, (int, float)) else label for label, _ in a.values]
            for a in axes}


__all__ = ["Sweep", "Task", "load_sweep", "as_text", "hashable", "AXES", "INPUT_COLUMNS", "RESULT_COLUMNS",
           "TRAILING_COLUMNS"]
