"""``gridcov ros agent``: one robot of the distributed controller in its own process,
talking to its team over ROS 2.

The robot is the same :class:`gridcov.distributed.RobotAgent` as in
:func:`gridcov.distributed.run`; what changes is the radio. Every frame on the radio
topic (``/gridcov/radio``, std_msgs/UInt8MultiArray, reliable, keep-all) is either a
message of :mod:`gridcov.distributed.messages`, byte for byte, or a control frame of
this transport (kind 0: "sender finished phase p of step t", or a hello). A robot keeps
what is addressed to it (a broadcast, or a handover with its id) and comes from a
teammate within ``comm_range`` metres of where it stood at that step: the communication
range is a filter at the receiver, as the simulated medium applies it at the sender.

Two ways to step:

* **lock-step** (``--lockstep``): the team first says hello until everyone hears
  everyone and every radio subscriber (the team's and ``--listeners`` more) has
  acknowledged this robot's hello; then phase k of step t starts when every live
  teammate has finished phase k - 1. The robot moves itself as the simulated robots
  do. With every teammate in the same run, positions and messages equal those of the
  in-process distributed run. A teammate silent for ``--timeout`` seconds is left out
  of the barrier until heard.
* **live** (default): step t runs at wall-clock time t / rate (robots with synchronised
  clocks step together without a barrier), the robot's position is its pose topic, and
  its goal goes to ``/<name>/goal_pose`` for Nav2 when it moved more than ``min_move``.
"""

from __future__ import annotations

import math
import time

import numpy as np

from ..density import as_density
from ..distributed.agent import RobotAgent
from ..distributed.knowledge import KnownDensity
from ..errors import GridcovError
from ..maps import load_map
from .radio import Radio, done_frame, hello_frame
from .settings import LIVE_EPOCH, AgentOptions

def _spin_until(executor, condition, timeout: float, what: str, stop=None):
    deadline = time.monotonic() + timeout
    while not condition():
        if stop is not None and stop.is_set():
            raise KeyboardInterrupt
        if time.monotonic() > deadline:
            raise GridcovError(f"{what}: nothing within {timeout:g} s")
        executor.spin_once(timeout_sec=0.05)


def run_agent(options: AgentOptions, *, args=None, stop=None, log=None) -> dict:
    """Run one robot until its steps are done or it is stopped (SIGINT, SIGTERM or
    ``stop``); returns a summary (steps, final position, messages and bytes)."""
    import signal
    import threading

    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.signals import SignalHandlerOptions

    log = log or (lambda text: None)
    stop = threading.Event() if stop is None else stop
    previous = {}
    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            previous[sig] = signal.signal(sig, lambda signum, frame: stop.set())
    context = rclpy.Context()
    rclpy.init(args=args, context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    executor = SingleThreadedExecutor(context=context)
    try:
        node = Node(f"gridcov_agent_{options.name}", context=context)
        executor.add_node(node)
        robot = _Robot(node, executor, options, stop)
        try:
            summary = robot.run()
        except KeyboardInterrupt:
            summary = robot.summary()
            summary["stopped"] = True
        log(f"{options.name}: {summary['steps']} steps, at ({summary['position'][0]:.3f}, "
            f"{summary['position'][1]:.3f}), sent {summary['sent_messages']} messages "
            f"({summary['sent_bytes']} bytes), received {summary['received_messages']} "
            f"({summary['received_bytes']} bytes)")
        return summary
    finally:
        executor.shutdown(timeout_sec=5.0)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown(context=context)
        for sig, handler in previous.items():
            signal.signal(sig, handler)


class _Robot:
    def __init__(self, node, executor, options: AgentOptions, stop):
        self.node = node
        self.executor = executor
        self.options = options
        self.stop = stop
        self.logger = node.get_logger()
        self._warned_snap = False
        self.me = options.robot_id
        self.team_ids = set(range(len(options.team)))
        self.radio = Radio(node, options)
        self.grid = self._map()
        phi = as_density(self.grid, None if options.density in (None, "uniform") else _image_density(
            self.grid, options.density))
        start = options.start
        self.pose = None
        if not options.lockstep:
            self._subscribe_pose()
            if start is None:
                _spin_until(executor, lambda: self.pose is not None, options.wait,
                            f"{options.name}'s pose on {self._pose_topic}", stop)
                start = self.pose
        if not options.lockstep:
            start = self._usable(start)
        self.agent = RobotAgent(self.me, start, self.grid, KnownDensity(phi), options.settings())
        self.steps = 0
        self.deliveries = 0
        self.my_positions = {}
        self.sent_goal = None
        if not options.lockstep:
            from geometry_msgs.msg import PoseStamped

            self._goal_pub = node.create_publisher(PoseStamped, f"/{options.name}/{options.goal_topic}", 10)

    # -- inputs --------------------------------------------------------------------------------
    def _map(self):
        o = self.options
        if o.map_path is not None:
            return load_map(o.map_path)
        from nav_msgs.msg import OccupancyGrid

        from .convert import grid_from_occupancy
        from .node import MAP_QOS

        got = []
        self.node.create_subscription(OccupancyGrid, o.map_topic, got.append, MAP_QOS)
        _spin_until(self.executor, lambda: got, o.wait, f"a map on {o.map_topic}", self.stop)
        return grid_from_occupancy(got[-1], name=o.map_topic)

    def _subscribe_pose(self):
        from .convert import pose_of
        from .node import POSE_QOS, POSE_TYPES

        o = self.options
        self._pose_topic = o.pose_topic if o.pose_topic.startswith("/") else f"/{o.name}/{o.pose_topic}"

        def on_pose(message):
            if message.header.frame_id.lstrip("/") == o.frame_id:
                self.pose = pose_of(message)[:2]

        self.node.create_subscription(POSE_TYPES[o.pose_type], self._pose_topic, on_pose, POSE_QOS)

    # -- stepping ------------------------------------------------------------------------------
    def run(self) -> dict:
        o = self.options
        self.logger.info(f"{o.name} (robot {self.me} of {len(o.team)}), {'lock-step' if o.lockstep else 'live'}, "
                         f"range {o.comm_range:g} m, map {self.grid.shape[0]} x {self.grid.shape[1]}")
        if o.lockstep:
            self._hello()
        from ..stepping import StopRule

        rule = StopRule(o.tol, o.patience, self.agent.position[None, :])
        t = 0 if o.lockstep else int(math.floor((time.time() - LIVE_EPOCH) * o.rate)) + 1
        first = t
        while not self.stop.is_set() and (o.steps == 0 or t - first < o.steps):
            moved = self._step(t)
            self.steps += 1
            if o.lockstep and o.steps == 0 and rule.update(moved, self.agent.position[None, :]):
                self.logger.info(f"{o.name}: settled at step {t}")
                break
            t += 1
        if o.lockstep:   # let the team take this robot's last frames before it leaves
            last = (t - 1, 3)
            try:
                _spin_until(self.executor, lambda: all(self.radio.done.get(j, (-1, -1)) >= last
                                                       for j in self._live_teammates()), 5.0, "the team's end")
            except GridcovError:
                pass
        return self.summary()

    def summary(self) -> dict:
        r = self.radio
        return {"name": self.options.name, "steps": self.steps, "position": self.agent.position.tolist(),
                "sent_messages": r.sent_messages, "sent_bytes": r.sent_bytes,
                "received_messages": r.received_messages, "received_bytes": r.received_bytes}

    def _hello(self):
        o = self.options
        others = self.team_ids - {self.me}
        deadline = time.monotonic() + o.wait
        last_sent, final = 0.0, False
        while True:
            heard = set(self.radio.hellos) | {self.me}
            full = all(self.radio.hellos.get(j, set()) >= self.team_ids for j in others)
            # the team's subscriptions (this robot's own included) and any listeners matched
            full = full and self.radio.subscribers() >= len(self.team_ids) + o.listeners
            if heard >= self.team_ids and full and not final:
                self.radio.send(hello_frame(self.me, heard))
                final = True
            elif not final and time.monotonic() - last_sent > 0.2:
                self.radio.send(hello_frame(self.me, heard))
                last_sent = time.monotonic()
            # and every subscriber matched (the listeners too) has matched this publisher
            if final and self.radio.all_acked(0.05):
                return
            if self.stop.is_set():
                raise KeyboardInterrupt
            if time.monotonic() > deadline:
                missing = sorted(o.team[j] for j in others if j not in self.radio.hellos)
                acked = "; not every radio subscriber acknowledged this robot's hello" if final else ""
                raise GridcovError(f"team: not every robot heard every other within {o.wait:g} s "
                                   f"(not heard: {', '.join(missing) or 'none'}; radio subscribers "
                                   f"{self.radio.subscribers()} of {len(self.team_ids) + o.listeners}{acked})")
            self.executor.spin_once(timeout_sec=0.05)

    def _live_teammates(self):
        now = time.monotonic()
        return [j for j in self.team_ids - {self.me}
                if now - self.radio.heard_at.get(j, now) <= self.options.timeout]

    def _barrier(self, step: int, phase: int) -> None:
        """Wait until every live teammate finished (step, phase)."""
        o = self.options

        def ready():
            return all(self.radio.done.get(j, (-1, -1)) >= (step, phase) for j in self._live_teammates())

        while not ready():
            if self.stop.is_set():
                raise KeyboardInterrupt
            self.executor.spin_once(timeout_sec=0.05)
        late = [o.team[j] for j in self.team_ids - {self.me} if j not in self._live_teammates()]
        if late and late != getattr(self, "_late", None):
            self.logger.warning(f"{o.name}: no word from {', '.join(late)} for {o.timeout:g} s; stepping without them")
        self._late = late

    def _wait_until(self, when: float) -> None:
        while True:
            if self.stop.is_set():
                raise KeyboardInterrupt
            left = when - time.time()
            if left <= 0:
                return
            self.executor.spin_once(timeout_sec=min(left, 0.05))

    def _step(self, t: int) -> float:
        o = self.options
        if not o.lockstep:
            self.executor.spin_once(timeout_sec=0)
            if self.pose is not None:
                self.agent.position = self._usable(self.pose)
        self.my_positions[t] = self.agent.position.copy()
        self.my_positions.pop(t - 3, None)
        self.radio.where = {key: xy for key, xy in self.radio.where.items() if key[1] >= t - 3}
        moved = 0.0
        for k in range(4):
            if o.lockstep:
                if k > 0:
                    self._barrier(t, k - 1)
                inbox = self.radio.take(self.my_positions, upto=(t, k - 1) if k > 0 else (t - 1, 3))
            else:
                self._wait_until(LIVE_EPOCH + (t + k / 4) / o.rate)
                inbox = self.radio.take(self.my_positions)
            delivered = []
            for _, _, frame in inbox:
                self.deliveries += 1
                delivered.append((self.deliveries, frame))
            out, info = self.agent.phase(k, t, delivered)
            for _, payload in out:
                self.radio.send(payload)
            if o.lockstep:
                self.radio.send(done_frame(self.me, t, k))
            if k == 3:
                moved = float(info["moved"])
                if not o.lockstep:
                    self._publish_goal(info["goal"])
        return moved

    def _usable(self, pose) -> np.ndarray:
        """The pose, or where it is off the map or on an obstacle (localisation noise, an
        inflated wall) the centre of the nearest free cell."""
        import warnings

        from ..sites import prepare_sites

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            used, _, snapped = prepare_sites(self.grid, [pose], snap=True, name="pose")
        if snapped[0] and not self._warned_snap:
            self.logger.warning(f"{self.options.name}: pose off the map or on an obstacle; taken at the nearest "
                                f"free cell")
        self._warned_snap = bool(snapped[0])
        return used[0].copy()

    def _publish_goal(self, goal) -> None:
        from geometry_msgs.msg import PoseStamped

        from .convert import quaternion_of_yaw

        o = self.options
        if self.sent_goal is not None and np.hypot(*(goal - self.sent_goal)) <= o.min_move:
            return
        message = PoseStamped()
        message.header.stamp = self.node.get_clock().now().to_msg()
        message.header.frame_id = o.frame_id
        message.pose.position.x, message.pose.position.y = float(goal[0]), float(goal[1])
        d = goal - self.agent.position
        q = message.pose.orientation
        q.x, q.y, q.z, q.w = quaternion_of_yaw(math.atan2(d[1], d[0]) if np.hypot(*d) > 0 else 0.0)
        self._goal_pub.publish(message)
        self.sent_goal = np.array(goal, dtype=np.float64)


def _image_density(grid, path):
    from .. import density as densities

    return densities.from_image(grid, path, resize=True)


__all__ = ["run_agent", "AgentOptions"]
