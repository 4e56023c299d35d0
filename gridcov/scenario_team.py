"""[[robots.team]] entries of a scenario: robots that differ (top speed, cells' weight,
capacity), one table per robot or per group with a count, and what a run takes from them."""

from __future__ import annotations

from dataclasses import dataclass

from .scenario_checks import Expected, Nested, ScenarioError, finite, integer, number, text


@dataclass(frozen=True)
class TeamSpec:
    """One [[robots.team]] entry: ``count`` robots alike (one by default)."""
    count: int = 1
    name: str = ""
    max_speed: float | None = None     # None: [motion] max_speed
    weight: float | None = None        # the cells' starting weight (None: 0 power, 1 multiplicative)
    capacity: float | None = None      # with balance: None takes the robot's top speed
    sensing_radius: float | None = None    # None: [sensing] radius (which a team entry needs)


TEAM_KEYS = {"count": integer(1), "name": text, "max_speed": number(), "weight": finite, "capacity": number(),
             "sensing_radius": number()}


def team_table(v):
    """[[robots.team]]: a list of tables, each of the keys of TeamSpec."""
    if not isinstance(v, (list, tuple)) or not v or not all(isinstance(e, dict) for e in v):
        raise Expected("a list of [[robots.team]] tables")
    entries = []
    for k, entry in enumerate(v):
        values = {}
        for key, raw in entry.items():
            if key not in TEAM_KEYS:
                raise Nested(f"team[{k}]", f"keys among {', '.join(TEAM_KEYS)}", key)
            if raw is None:
                continue
            try:
                values[key] = TEAM_KEYS[key](raw)
            except Expected as exc:
                raise Nested(f"team[{k}] {key}", str(exc), raw) from None
        entries.append(TeamSpec(**values))
    return tuple(entries)


def check_team(scenario, source: str) -> None:
    """The [robots] team, cells and balance keys against each other and [motion]."""
    r = scenario.robots
    entries = r.team or ()
    for k, entry in enumerate(entries):
        if entry.sensing_radius is not None and scenario.sensing is None:
            raise ScenarioError(f"{source}: [robots] team[{k}] sensing_radius: needs a [sensing] section "
                                f"(its falloff, and the radius of robots that give none)")
    if r.cells == "plain":
        for k, entry in enumerate(entries):
            if entry.weight is not None:
                raise ScenarioError(f"{source}: [robots] team[{k}] weight: weights need weighted cells; "
                                f"set [robots] cells = \"power\" or \"multiplicative\"")
        if r.balance:
            raise ScenarioError(f"{source}: [robots] balance: balancing adapts the cells' weights; "
                                f"set [robots] cells = \"power\" or \"multiplicative\"")
    if r.cells == "multiplicative":
        for k, entry in enumerate(entries):
            if entry.weight is not None and entry.weight <= 0:
                raise ScenarioError(f"{source}: [robots] team[{k}] weight: expected a number > 0 for "
                                f"cells = \"multiplicative\", got {entry.weight:g}")
    if r.balance:
        for k, entry in enumerate(entries or (TeamSpec(),)):
            if entry.capacity is None and (entry.max_speed or scenario.motion.max_speed) is None:
                where = f"team[{k}] capacity" if entries else "balance"
                raise ScenarioError(f"{source}: [robots] {where}: balancing needs each robot's capacity, "
                                f"or a top speed to take it from (max_speed is unlimited)")


def team_arrays(scenario) -> dict:
    """Per robot, from [[robots.team]] (in robot order) and [motion]: ``max_speed``
    (a number, None or an (N,) list), ``weights`` (None for plain cells or none given),
    ``capacity`` (with balance), ``names`` and ``sensing_radius`` (None when no entry
    gives one, else an (N,) list, [sensing] radius for the robots that give none)."""
    r, m = scenario.robots, scenario.motion
    entries = r.team or (TeamSpec(count=r.count),)
    per_robot = [e for e in entries for _ in range(e.count)]
    speeds = [m.max_speed if e.max_speed is None else e.max_speed for e in per_robot]
    speed = speeds[0] if len(set(speeds)) == 1 else (None if None in speeds else speeds)
    if speed is None and any(v is not None for v in speeds):
        speed = [float("inf") if v is None else v for v in speeds]
    default = 1.0 if r.cells == "multiplicative" else 0.0
    weights = None if r.cells == "plain" or all(e.weight is None for e in per_robot) else \
        [default if e.weight is None else e.weight for e in per_robot]
    capacity = None if not r.balance else \
        [e.capacity if e.capacity is not None else (m.max_speed if e.max_speed is None else e.max_speed)
         for e in per_robot]
    radii = None if all(e.sensing_radius is None for e in per_robot) else \
        [scenario.sensing.radius if e.sensing_radius is None else e.sensing_radius for e in per_robot]
    return {"max_speed": speed, "weights": weights, "capacity": capacity,
            "names": [e.name for e in per_robot], "sensing_radius": radii}


__all__ = ["TeamSpec", "TEAM_KEYS", "team_table", "check_team", "team_arrays"]
