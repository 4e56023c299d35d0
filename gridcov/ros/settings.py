"""What ``gridcov ros`` and ``gridcov ros agent`` take, checked when made. Nothing here
imports ROS or the kernels, so a bad argument is refused before rclpy loads, and
``load_map`` on a bag stays light."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from .._validate import positive_int, positive_number
from ..choices import CENTROID_LAWS, DEFAULT_METHOD, METHODS
from ..errors import InputError

POSE_TYPE_NAMES = ("PoseWithCovarianceStamped", "PoseStamped", "Odometry")
RADIO_TOPIC = "/gridcov/radio"
#: live steps are counted from 2025-01-01 00:00 UTC (a message's step is an int32: at the
#: highest live rate, 10 Hz, that lasts until 2031)
LIVE_EPOCH = 1735689600.0
MAX_LIVE_RATE = 10.0


def check_topic_name(value: str, what: str) -> str:
    if not isinstance(value, str) or not value or any(c.isspace() for c in value) or "//" in value \
            or value.endswith("/"):
        raise InputError(f"{what}: expected a ROS topic name such as /map or amcl_pose, got {value!r}")
    return value


def check_ros_name(value: str, what: str) -> str:
    ok = isinstance(value, str) and value and (value[0].isalpha() or value[0] == "_") and \
        all(c.isalnum() or c == "_" for c in value)
    if not ok:
        raise InputError(f"{what}: expected a ROS name (letters, digits, '_', not starting with a digit), "
                         f"got {value!r}")
    return value


def _is_sensing(value) -> bool:
    from ..sensing import Sensing      # only when one is given: it loads the kernels

    return isinstance(value, Sensing)


@dataclass(frozen=True)
class NodeSettings:
    """What ``gridcov ros`` takes; every value is checked when the settings are made.

    ``robots``: namespaces; robot i's pose comes from ``/<ns>/<pose_topic>`` and its goal
    goes to ``/<ns>/<goal_topic>``. A pose older than ``timeout`` seconds drops the robot
    (0: never); it comes back when heard again. A goal is published when it moved by more
    than ``min_move`` metres from the one last sent. ``density``: "uniform" or an image
    over the map's extent; ``density_topic``: an OccupancyGrid of values 0..100.
    """

    robots: tuple
    map_path: str | None = None
    map_topic: str = "/map"
    pose_topic: str = "amcl_pose"
    pose_type: str = "PoseWithCovarianceStamped"
    goal_topic: str = "goal_pose"
    frame_id: str = "map"
    rate: float = 2.0
    min_move: float = 0.1
    timeout: float = 10.0
    tol: float = 0.01
    patience: int = 3
    density: str | None = None
    density_topic: str | None = None
    method: str = DEFAULT_METHOD
    centroid: str = "projected"
    sensing: object = None                  # a gridcov.Sensing
    unknown: str = "obstacle"
    largest_component: bool = False
    extra: dict = field(default_factory=dict)

    def __post_init__(self):
        robots = self.robots.split(",") if isinstance(self.robots, str) else list(self.robots)
        robots = [r.strip().strip("/") for r in robots if r.strip()]
        if not robots:
            raise InputError("robots: expected robot namespaces such as robot_0,robot_1, got none")
        for r in robots:
            for part in r.split("/"):
                check_ros_name(part, "robots")
        if len(set(robots)) != len(robots):
            dup = sorted({r for r in robots if robots.count(r) > 1})
            raise InputError(f"robots: each namespace once, got {', '.join(dup)} more than once")
        object.__setattr__(self, "robots", tuple(robots))
        if self.map_path is not None and not Path(self.map_path).exists():
            raise InputError(f"map: {self.map_path}: no such map file")
        for name in ("map_topic", "pose_topic", "goal_topic"):
            check_topic_name(getattr(self, name), name.replace("_", "-"))
        if self.density_topic is not None:
            check_topic_name(self.density_topic, "density-topic")
            if self.density is not None:
                raise InputError("density: give a density file or a density topic, not both")
        if self.pose_type not in POSE_TYPE_NAMES:
            raise InputError(f"pose-type: expected one of {', '.join(POSE_TYPE_NAMES)}, got {self.pose_type!r}")
        if not self.frame_id or not isinstance(self.frame_id, str):
            raise InputError(f"frame: expected a frame name such as map, got {self.frame_id!r}")
        rate = positive_number(self.rate, "rate")
        if rate > 100:
            raise InputError(f"rate: expected at most 100 Hz, got {rate:g}")
        object.__setattr__(self, "rate", rate)
        object.__setattr__(self, "min_move", positive_number(self.min_move, "min-move", allow_zero=True))
        object.__setattr__(self, "timeout", positive_number(self.timeout, "timeout", allow_zero=True))
        object.__setattr__(self, "tol", positive_number(self.tol, "tol", allow_zero=True))
        if isinstance(self.patience, bool) or not isinstance(self.patience, int) or self.patience < 1:
            raise InputError(f"patience: expected a positive whole number of ticks, got {self.patience!r}")
        if self.density not in (None, "uniform") and not Path(self.density).is_file():
            raise InputError(f"density: expected \"uniform\" or an image file, got {self.density!r} (no such file)")
        if self.method not in METHODS:
            raise InputError(f"method: expected one of {', '.join(METHODS)}, got {self.method!r}")
        if self.centroid not in CENTROID_LAWS:
            raise InputError(f"centroid: expected one of {', '.join(CENTROID_LAWS)}, got {self.centroid!r}")
        if self.sensing is not None and not _is_sensing(self.sensing):
            raise InputError(f"sensing: expected a gridcov.Sensing, got {type(self.sensing).__name__}")
        if self.unknown not in ("obstacle", "free"):
            raise InputError(f"unknown: expected obstacle or free, got {self.unknown!r}")

    def law(self):
        """The coverage law (a :class:`gridcov.ros.controller.CoverageLaw`) these settings ask for."""
        from .controller import CoverageLaw

        return CoverageLaw(method=self.method, centroid=self.centroid, sensing=self.sensing, extra=dict(self.extra))

    def topic(self, robot: str, name: str) -> str:
        return name if name.startswith("/") else f"/{robot}/{name}"


@dataclass(frozen=True)
class AgentOptions:
    name: str
    team: tuple
    map_path: str | None = None
    map_topic: str = "/map"
    start: tuple | None = None
    lockstep: bool = False
    steps: int = 0                      # 0: until stopped (live) / settled (lock-step)
    rate: float = 1.0
    comm_range: float = math.inf
    centroid: str = "projected"
    max_speed: float | None = None
    dt: float = 1.0
    neighbour_timeout: int = 3          # steps after which a silent neighbour is forgotten
    timeout: float = 10.0               # seconds before a silent teammate leaves the barrier
    wait: float = 60.0                  # seconds to wait for the team (hello) and the map
    tol: float = 0.01
    patience: int = 3
    density: str | None = None
    radio_topic: str = RADIO_TOPIC
    pose_topic: str = "amcl_pose"
    pose_type: str = "PoseWithCovarianceStamped"
    goal_topic: str = "goal_pose"
    frame_id: str = "map"
    min_move: float = 0.1
    listeners: int = 0                  # lock-step: more radio subscribers to wait for (a recorder)
    extra: dict = field(default_factory=dict)

    def __post_init__(self):
        team = self.team.split(",") if isinstance(self.team, str) else list(self.team)
        team = [t.strip() for t in team if t.strip()]
        for t in team:
            check_ros_name(t, "team")
        if len(set(team)) != len(team):
            raise InputError(f"team: each robot once, got {', '.join(sorted({t for t in team if team.count(t) > 1}))} "
                             f"more than once")
        check_ros_name(self.name, "name")
        if self.name not in team:
            raise InputError(f"name: {self.name!r} is not in the team ({', '.join(team)})")
        object.__setattr__(self, "team", tuple(team))
        if self.map_path is not None and not Path(self.map_path).exists():
            raise InputError(f"map: {self.map_path}: no such map file")
        for name in ("map_topic", "radio_topic", "pose_topic", "goal_topic"):
            check_topic_name(getattr(self, name), name.replace("_", "-"))
        if self.pose_type not in POSE_TYPE_NAMES:
            raise InputError(f"pose-type: expected one of {', '.join(POSE_TYPE_NAMES)}, got {self.pose_type!r}")
        if self.lockstep and self.start is None:
            raise InputError("start: lock-step robots move themselves; give --start X,Y")
        if self.start is not None:
            start = tuple(float(v) for v in self.start)
            if len(start) != 2 or not all(math.isfinite(v) for v in start):
                raise InputError(f"start: expected X,Y in metres, got {self.start!r}")
            object.__setattr__(self, "start", start)
        object.__setattr__(self, "steps", positive_int(self.steps, "steps", allow_zero=True))
        object.__setattr__(self, "listeners", positive_int(self.listeners, "listeners", allow_zero=True))
        object.__setattr__(self, "rate", positive_number(self.rate, "rate"))
        if self.rate > MAX_LIVE_RATE:
            raise InputError(f"rate: expected at most {MAX_LIVE_RATE:g} steps per second, got {self.rate:g}")
        if self.comm_range != math.inf:
            object.__setattr__(self, "comm_range", positive_number(self.comm_range, "comm-range"))
        if self.centroid not in CENTROID_LAWS:
            raise InputError(f"centroid: expected one of {', '.join(CENTROID_LAWS)}, got {self.centroid!r}")
        if self.max_speed is not None:
            object.__setattr__(self, "max_speed", positive_number(self.max_speed, "max-speed"))
        object.__setattr__(self, "dt", positive_number(self.dt, "dt"))
        object.__setattr__(self, "neighbour_timeout",
                           positive_int(self.neighbour_timeout, "neighbour-timeout", allow_zero=True))
        for name in ("timeout", "wait", "min_move", "tol"):
            object.__setattr__(self, name, positive_number(getattr(self, name), name.replace("_", "-"),
                                                           allow_zero=name in ("min_move", "tol")))
        if self.density not in (None, "uniform") and not Path(self.density).is_file():
            raise InputError(f"density: expected \"uniform\" or an image file, got {self.density!r} (no such file)")

    @property
    def robot_id(self) -> int:
        return self.team.index(self.name)

    def settings(self):
        """The :class:`gridcov.distributed.AgentSettings` of this robot."""
        from ..distributed.agent import AgentSettings

        return AgentSettings(centroid=self.centroid, max_speed=self.max_speed, dt=self.dt,
                             timeout=self.neighbour_timeout, **self.extra)




__all__ = ["NodeSettings", "AgentOptions", "check_ros_name", "check_topic_name", "POSE_TYPE_NAMES", "RADIO_TOPIC",
           "LIVE_EPOCH", "MAX_LIVE_RATE"]
