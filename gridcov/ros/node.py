"""``gridcov ros``: the coverage controller as a ROS 2 node beside Nav2.

Inputs: the map (``/map``, nav_msgs/OccupancyGrid with map_server's QoS, or a file), each
robot's pose (``/<ns>/amcl_pose`` by default), optionally a density (a file, or an
OccupancyGrid-shaped topic of values 0..100). Outputs: each robot's goal on
``/<ns>/goal_pose`` (geometry_msgs/PoseStamped in frame ``map``, the topic Nav2's
bt_navigator takes goals from), ``/gridcov/markers`` and ``/gridcov/partition`` for RViz,
and ``/gridcov/status`` (std_msgs/String, JSON) with the cost and whether the team
has settled.

Threads: subscription callbacks only store the newest message (a few microseconds);
the partition and goals are computed in a timer callback at ``rate`` Hz in a callback
group of its own, so on the multi-threaded executor poses keep arriving while a big
map is being partitioned (gridcov's kernels release the GIL). Time is the node's
clock, so ``use_sim_time`` works.
"""

from __future__ import annotations

import array
import json
import math
import threading
from dataclasses import dataclass, field

import numpy as np
import rclpy
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped
from nav_msgs.msg import OccupancyGrid, Odometry
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from .. import density as densities
from ..errors import GridcovError, InputError
from ..grid import GridMap
from ..maps import load_map
from .controller import prepared_density
from .markers import MarkedRobot, coverage_markers
from .settings import NodeSettings, check_ros_name
from .convert import density_from_occupancy, grid_from_occupancy, occupancy_from_labels, pose_of, \
    quaternion_of_yaw

POSE_TYPES = {"PoseWithCovarianceStamped": PoseWithCovarianceStamped, "PoseStamped": PoseStamped,
              "Odometry": Odometry}
#: map_server's QoS: late subscribers get the newest map
MAP_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     history=HistoryPolicy.KEEP_LAST)
#: best effort, volatile: compatible with any publisher (AMCL's reliable transient-local
#: pose and a driver's best-effort odometry alike)
POSE_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE,
                      history=HistoryPolicy.KEEP_LAST)
TRAIL_POINTS = 300


@dataclass
class _Robot:
    name: str
    pose: tuple | None = None           # (x, y, yaw)
    heard_ns: int | None = None         # node clock when the newest pose arrived
    live: bool = False
    dropped: bool = False               # was dropped once (for the log)
    sent_goal: np.ndarray | None = None
    trail: list = field(default_factory=list)
    warned_frame: str | None = None
    warned_snap: bool = False


class CoverageNode(Node):
    """The coverage controller as a ROS 2 node; see the module's doc. Spin it on a
    :class:`rclpy.executors.MultiThreadedExecutor` (two threads or more), as
    :func:`spin_node` does."""

    def __init__(self, settings: NodeSettings, *, node_name: str = "gridcov", **node_kwargs):
        if not isinstance(settings, NodeSettings):
            raise InputError(f"settings: expected a gridcov.ros.NodeSettings, got {type(settings).__name__}")
        super().__init__(node_name, **node_kwargs)
        self.settings = settings
        self.law = settings.law()
        self._lock = threading.Lock()
        self.robots = {name: _Robot(name) for name in settings.robots}
        self._map_msg = None
        self._density_msg = None
        self._inputs_changed = False
        self.grid: GridMap | None = None
        self.density = None
        self.tick = 0
        self.settled = False
        self._ascending = False    # objective="detection": once settled, the team ascends
        self._still = 0
        self._last_goals: dict = {}
        self._last_labels = None
        self.last_status: dict | None = None
        self.goals_sent = 0
        self._density_ready = False
        self._last_tick_ns = None

        inputs = ReentrantCallbackGroup()
        self._compute_group = MutuallyExclusiveCallbackGroup()
        pose_type = POSE_TYPES[settings.pose_type]
        self._goal_pubs = {}
        for name in settings.robots:
            self.create_subscription(pose_type, settings.topic(name, settings.pose_topic),
                                     lambda msg, name=name: self._on_pose(name, msg), POSE_QOS,
                                     callback_group=inputs)
            self._goal_pubs[name] = self.create_publisher(PoseStamped, settings.topic(name, settings.goal_topic), 10)
        if settings.map_path is None:
            self.create_subscription(OccupancyGrid, settings.map_topic, self._on_map, MAP_QOS, callback_group=inputs)
        if settings.density_topic is not None:
            self.create_subscription(OccupancyGrid, settings.density_topic, self._on_density, MAP_QOS,
                                     callback_group=inputs)
        self._markers = self.create_publisher(MarkerArray, "/gridcov/markers", 1)
        self._partition = self.create_publisher(OccupancyGrid, "/gridcov/partition", MAP_QOS)
        self._status = self.create_publisher(String, "/gridcov/status", 10)

        if settings.map_path is not None:
            self._set_map(load_map(settings.map_path, unknown=settings.unknown))
        self._timer = self.create_timer(1.0 / settings.rate, self._tick, callback_group=self._compute_group)
        where = settings.map_path or settings.map_topic
        self.get_logger().info(
            f"gridcov: {len(settings.robots)} robots ({', '.join(settings.robots)}), map from {where}, poses "
            f"from /<ns>/{settings.pose_topic.lstrip('/')} ({settings.pose_type}), goals to "
            f"/<ns>/{settings.goal_topic.lstrip('/')} at {settings.rate:g} Hz, method {settings.method}, "
            f"centroid {settings.centroid}")

    # -- inputs: store the newest message, nothing more --------------------------------------
    def _on_pose(self, name: str, msg) -> None:
        frame = msg.header.frame_id
        robot = self.robots[name]
        if frame.lstrip("/") != self.settings.frame_id:
            if robot.warned_frame != frame:
                robot.warned_frame = frame
                self.get_logger().warning(f"{name}: pose in frame {frame!r}, expected {self.settings.frame_id!r} "
                                          f"(--frame); ignored")
            return
        pose = pose_of(msg)
        if not all(math.isfinite(v) for v in pose):
            return
        now = self.get_clock().now().nanoseconds
        with self._lock:
            robot.pose = pose
            robot.heard_ns = now

    def _on_map(self, msg) -> None:
        with self._lock:
            self._map_msg = msg
            self._inputs_changed = True

    def _on_density(self, msg) -> None:
        with self._lock:
            self._density_msg = msg
            self._inputs_changed = True

    # -- the map and the density ---------------------------------------------------------------
    def _set_map(self, grid: GridMap) -> None:
        if self.settings.largest_component:
            grid = grid.largest_component()
        if grid.free_count == 0:
            raise InputError(f"map {grid.name or ''}: no free cell")
        self.grid = grid
        self.density = None
        self._density_ready = False
        self._last_labels = None
        for robot in self.robots.values():
            robot.sent_goal = None         # every robot gets a goal on the new map
        self.settled = self._ascending = False
        self._still = 0
        h, w = grid.shape
        self.get_logger().info(f"map {h} x {w} cells at {grid.resolution:g} m, {grid.free_area:.1f} m^2 free")

    def _update_density(self) -> None:
        s = self.settings
        if s.density_topic is not None:
            if self._density_msg is None:
                self.density = None
                return
            field_ = density_from_occupancy(self._density_msg, self.grid, name=s.density_topic)
        elif s.density is None or s.density == "uniform":
            self.density = None
            return
        else:
            field_ = densities.from_image(self.grid, s.density, resize=True)
        try:
            self.density = prepared_density(self.grid, field_)
        except GridcovError as exc:
            self.get_logger().error(f"density: {exc}; using a uniform density until a usable one arrives")
            self.density = None

    def _refresh_inputs(self) -> bool:
        """Turn newly arrived map and density messages into arrays (in the timer's thread)."""
        with self._lock:
            changed, self._inputs_changed = self._inputs_changed, False
            map_msg, self._map_msg = self._map_msg, None
        if map_msg is not None:
            try:
                grid = grid_from_occupancy(map_msg, unknown=self.settings.unknown, name=self.settings.map_topic)
                self._set_map(grid)
            except GridcovError as exc:
                self.get_logger().error(f"{self.settings.map_topic}: {exc}; keeping the previous map")
        if self.grid is not None and (changed or not self._density_ready):
            self._update_density()
            self._density_ready = True
        return self.grid is not None

    # -- the computation, at --rate ------------------------------------------------------------
    def _live_robots(self, now_ns: int) -> list:
        timeout_ns = self.settings.timeout * 1e9
        live = []
        with self._lock:
            for robot in self.robots.values():
                heard = robot.pose is not None and (
                    self.settings.timeout == 0 or now_ns - robot.heard_ns <= timeout_ns)
                if heard and not robot.live:
                    self.get_logger().info(f"{robot.name}: heard again, back in the team" if robot.dropped
                                           else f"{robot.name}: first pose at ({robot.pose[0]:.2f}, "
                                                f"{robot.pose[1]:.2f})")
                    robot.live = True
                elif not heard and robot.live:
                    age = (now_ns - robot.heard_ns) / 1e9
                    self.get_logger().warning(f"{robot.name}: no pose for {age:.1f} s (--timeout "
                                              f"{self.settings.timeout:g}); dropped, its neighbours take its cell")
                    robot.live = False
                    robot.dropped = True
                    robot.sent_goal = None
                if robot.live:
                    live.append((robot, robot.pose))
        return live

    def _tick(self) -> None:
        try:
            self._compute()
        except Exception as exc:  # a bad message must not kill the node: say it and go on
            self.get_logger().error(f"tick {self.tick}: {type(exc).__name__}: {exc}")

    def _compute(self) -> None:
        if not self._refresh_inputs():
            if self.tick == 0:
                self.get_logger().info(f"waiting for a map on {self.settings.map_topic}",
                                       throttle_duration_sec=10.0)
            return
        now = self.get_clock().now()
        live = self._live_robots(now.nanoseconds)
        if not live:
            self.get_logger().info("waiting for robot poses", throttle_duration_sec=10.0)
            return
        grid = self.grid
        xy = np.array([pose[:2] for _, pose in live])
        self._ascending = self._ascending or self.settled
        result = self.law.evaluate(grid, self.density, xy, ascending=self._ascending)
        for (robot, _), snapped in zip(live, result.snapped):
            if snapped and not robot.warned_snap:
                self.get_logger().warning(f"{robot.name}: pose off the map or on an obstacle; taken at the "
                                          f"nearest free cell")
            robot.warned_snap = bool(snapped)
        self.tick += 1
        stamp = now.to_msg()
        goal_moves, to_goal, pending, arrived = [], [], [], []
        for k, (robot, pose) in enumerate(live):
            goal = result.goals[k]
            previous = self._last_goals.get(robot.name)
            goal_moves.append(np.inf if previous is None else float(np.hypot(*(goal - previous))))
            self._last_goals[robot.name] = goal
            to_goal.append(float(np.hypot(*(goal - xy[k]))))
            self._trail(robot, xy[k])
            # measured before sending: a goal sent now is a goal that moved
            sent = robot.sent_goal
            pending.append(np.inf if sent is None else float(np.hypot(*(goal - sent))))
            arrived.append(sent is not None and float(np.hypot(*(xy[k] - sent))) <= self.settings.min_move)
            if self._goal_due(robot, goal, xy[k]):
                self._publish_goal(robot, goal, pose, stamp)
        # only news counts: a tick whose poses are not all newer than the last tick's says
        # nothing about whether the robots still move (unless --timeout 0 said poses may be rare)
        fresh = self._last_tick_ns is None or all(r.heard_ns > self._last_tick_ns for r, _ in live)
        self._last_tick_ns = now.nanoseconds
        self._update_settled(all(arrived) and max(pending) <= self.settings.tol
                             and (fresh or self.settings.timeout == 0))
        self._publish_partition(result, live, stamp)
        if self._markers.get_subscription_count() > 0:
            self._markers.publish(self._marker_array(result, live, stamp))
        status = {"tick": self.tick, "time_s": now.nanoseconds / 1e9, "robots": [r.name for r, _ in live],
                  "dropped": [r.name for r in self.robots.values() if not r.live],
                  "cost": result.cost, "max_goal_move_m": max(goal_moves) if self.tick > 1 else None,
                  "max_to_goal_m": max(to_goal), "settled": self.settled, "goals_sent": self.goals_sent,
                  "map": {"rows": grid.shape[0], "cols": grid.shape[1], "resolution_m": grid.resolution},
                  "positions": xy.tolist(), "goals": result.goals.tolist()}
        if self.settings.sensing is not None:
            status["detection"] = self.settings.sensing.detection(result.partition)
            status["covered_fraction"] = self.settings.sensing.covered_fraction(result.partition)
        status = {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in status.items()}
        self.last_status = status
        self._status.publish(String(data=json.dumps(status)))

    def _goal_due(self, robot: _Robot, goal, xy) -> bool:
        """A goal is sent when it moved more than min_move from the one last sent, or, once
        the robot has arrived (within min_move of it), when it moved more than tol: moving
        robots are not flooded with goals, and arrived ones still follow Lloyd's last,
        small steps."""
        if robot.sent_goal is None:
            return True
        change = np.hypot(*(goal - robot.sent_goal))
        if change > self.settings.min_move:
            return True
        return change > self.settings.tol and np.hypot(*(xy - robot.sent_goal)) <= self.settings.min_move

    def _update_settled(self, still: bool) -> None:
        """Settled: for ``patience`` ticks in a row, with a new pose from every robot, every
        robot has arrived at its goal and no goal moved more than tol from the one sent."""
        self._still = self._still + 1 if still else 0
        settled = self._still >= self.settings.patience
        if settled and not self.settled:
            self.get_logger().info(f"settled at tick {self.tick}")
        elif self.settled and not settled:
            self.get_logger().info(f"moving again at tick {self.tick}")
        self.settled = settled

    def _trail(self, robot: _Robot, xy) -> None:
        if not robot.trail or np.hypot(*(xy - robot.trail[-1])) >= 2 * self.grid.resolution:
            robot.trail.append(np.array(xy))
            del robot.trail[:-TRAIL_POINTS]

    # -- outputs -----------------------------------------------------------------------------
    def _publish_goal(self, robot: _Robot, goal, pose, stamp) -> None:
        msg = PoseStamped()
        msg.header.stamp = stamp
        msg.header.frame_id = self.settings.frame_id
        msg.pose.position.x, msg.pose.position.y = float(goal[0]), float(goal[1])
        d = goal - np.asarray(pose[:2])
        # face the way to the goal; keep the robot's heading when it is already there
        yaw = math.atan2(d[1], d[0]) if np.hypot(*d) > self.settings.min_move else pose[2]
        q = msg.pose.orientation
        q.x, q.y, q.z, q.w = quaternion_of_yaw(yaw)
        self._goal_pubs[robot.name].publish(msg)
        robot.sent_goal = np.array(goal, dtype=np.float64)
        self.goals_sent += 1

    def _labels_by_robot(self, result, live) -> np.ndarray:
        index = np.array([self.settings.robots.index(r.name) for r, _ in live], dtype=np.int32)
        labels = result.partition.labels
        return np.where(labels >= 0, index[np.maximum(labels, 0)], -1)

    def _publish_partition(self, result, live, stamp) -> None:
        labels = self._labels_by_robot(result, live)
        if self._last_labels is not None and np.array_equal(labels, self._last_labels):
            return
        self._last_labels = labels
        grid = self.grid
        msg = OccupancyGrid()
        msg.header.stamp = stamp
        msg.header.frame_id = self.settings.frame_id
        msg.info.map_load_time = stamp
        msg.info.resolution = float(grid.resolution)
        msg.info.height, msg.info.width = grid.shape
        msg.info.origin.position.x, msg.info.origin.position.y = grid.origin
        msg.info.origin.orientation.w = 1.0
        msg.data = array.array("b", occupancy_from_labels(labels).tobytes())   # no per-cell Python ints
        self._partition.publish(msg)

    def _marker_array(self, result, live, stamp) -> MarkerArray:
        robots = [MarkedRobot(self.settings.robots.index(r.name), r.name, result.positions[k], result.goals[k],
                              list(r.trail)) for k, (r, _) in enumerate(live)]
        return coverage_markers(self.grid, self._labels_by_robot(result, live), robots, len(self.settings.robots),
                                self.settings.frame_id, stamp)


def spin_node(settings: NodeSettings, *, args=None, node_name: str = "gridcov", stop=None, log=None) -> int:
    """Run a CoverageNode until SIGINT or SIGTERM (or until ``stop``, a threading.Event,
    is set); returns the exit status, 0. The executor spins in a thread of its own and
    the main thread waits for the signal, so that a tick in progress ends before the
    node is destroyed."""
    import signal

    from rclpy.executors import MultiThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    stop = threading.Event() if stop is None else stop
    log = log or (lambda text: None)
    main_thread = threading.current_thread() is threading.main_thread()
    previous = {}
    if main_thread:
        for sig in (signal.SIGINT, signal.SIGTERM):
            previous[sig] = signal.signal(sig, lambda signum, frame: stop.set())
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    node = executor = spinner = None
    try:
        node = CoverageNode(settings, node_name=node_name)
        executor = MultiThreadedExecutor(num_threads=2)
        executor.add_node(node)
        spinner = threading.Thread(target=executor.spin, name="gridcov-ros-executor", daemon=True)
        spinner.start()
        while not stop.wait(0.2):
            if not spinner.is_alive():
                break
        log(f"stopped after {node.tick} ticks, {node.goals_sent} goals sent")
        return 0
    finally:
        if executor is not None:
            executor.shutdown(timeout_sec=10.0)
        if spinner is not None:
            spinner.join(timeout=10.0)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)


__all__ = ["CoverageNode", "NodeSettings", "spin_node", "check_ros_name", "POSE_TYPES", "MAP_QOS", "POSE_QOS"]
