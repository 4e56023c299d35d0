"""Robots as ROS 2 processes: ``gridcov ros agent`` in lock-step equals the in-process
distributed run, message for message and position for position; live agents drive a
fake fleet."""

from __future__ import annotations

import signal
import subprocess
import sys
import threading
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

import gridcov
from gridcov.distributed import messages as msg
from gridcov.ros.radio import CONTROL

from ros_fleet import FakeFleet
from ros_support import Spinner, ros_env, wait_for  # noqa: F401

ROOT = Path(__file__).resolve().parent.parent


def small_map(tmp_path):
    free = np.ones((40, 60), bool)          # 3 m x 2 m at 0.05 m, a wall with a door
    free[5:40, 30] = False
    grid = gridcov.GridMap(free, 0.05, (0.0, 0.0), name="small")
    path = tmp_path / "small.yaml"
    gridcov.save_map(grid, path)
    return gridcov.load_map(path), path


class RadioLog:
    """Every frame on /gridcov/radio, decoded."""

    def __init__(self, node):
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
        from std_msgs.msg import UInt8MultiArray

        self.frames = []
        self.lock = threading.Lock()
        qos = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
        node.create_subscription(UInt8MultiArray, "/gridcov/radio", self._on, qos)

    def _on(self, m):
        with self.lock:
            self.frames.append(bytes(m.data))

    def messages(self):
        with self.lock:
            return [f for f in self.frames if f[0] != CONTROL]


def agent(name, team, *args, log):
    command = [sys.executable, "-m", "gridcov", "ros", "agent", "--name", name, "--team", ",".join(team),
               *map(str, args)]
    with open(log, "w") as err:
        return subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=err, cwd=ROOT)


def test_two_test_runs_at_once_take_different_ros_domains():
    from ros_support import own_domain

    child = ("import sys; sys.path.insert(0, sys.argv[1]); from ros_support import own_domain\n"
             "with own_domain() as d: print(d)")
    with own_domain() as mine:
        theirs = subprocess.run([sys.executable, "-c", child, str(Path(__file__).parent)], capture_output=True,
                                text=True, timeout=120, check=True).stdout
    assert int(theirs) != mine


def test_lockstep_agents_equal_the_in_process_run(ros_env, tmp_path):
    grid, path = small_map(tmp_path)
    start = np.array([[0.325, 0.225], [0.525, 0.275], [0.275, 0.675], [0.725, 0.475]])
    team = [f"robot_{i}" for i in range(len(start))]
    steps, comm_range, speed = 12, 1.0, 0.4
    # the ROS agents forget a silent neighbour after 3 steps (--neighbour-timeout), as a
    # robot on a real radio would; the simulated perfect radio's default is 0
    reference = gridcov.distributed.run(grid, start, iterations=steps, comm_range=comm_range, max_speed=speed,
                                        record=True, tol=0.0, timeout=3)
    spin = Spinner(ros_env)
    from rclpy.node import Node

    radio = RadioLog(spin.add(Node("radio_log", context=spin.context)))
    spin.start()
    time.sleep(0.5)
    logs = [tmp_path / f"{name}.log" for name in team]
    # equal runs need every teammate in every barrier: on a loaded machine a robot's first
    # phase (its kernels loaded) can be silent for longer than the 10 s after which a real
    # radio's barrier steps without it (seen: every robot "stepping without" the others)
    procs = [agent(name, team, "--map", path, "--lockstep", "--start", f"{x!r},{y!r}", "--steps", steps,
                   "--comm-range", comm_range, "--max-speed", speed, "--listeners", 1, "--timeout", 150, log=log)
             for name, (x, y), log in zip(team, start.tolist(), logs)]
    t0 = time.monotonic()
    try:
        for proc in procs:
            assert proc.wait(timeout=180) == 0
    finally:
        for proc in procs:
            if proc.poll() is None:
                proc.kill()
        time.sleep(0.5)
        spin.close()
    elapsed = time.monotonic() - t0
    texts = [log.read_text() for log in logs]
    assert all("Traceback" not in t for t in texts), texts
    frames = radio.messages()
    sent = {}
    for f in frames:
        m = msg.decode(f)
        sent.setdefault((m.sender, m.step, m.kind, m.recipient), []).append(f)
    # positions: every robot's POSITION of step t is the in-process run's position after t steps
    n_steps = reference.steps
    assert n_steps == steps
    for t in range(n_steps):
        for i in range(len(team)):
            (frame,) = sent[(i, t, msg.POSITION, msg.BROADCAST)]
            assert msg.decode(frame).position == tuple(reference.positions[t, i])
    # bytes: every copy the simulated medium delivered was on the ROS radio, byte for byte
    delivered = reference.deliveries.values()
    assert len(delivered) > 0
    for d in delivered:
        m = msg.decode(d.payload)
        assert d.payload in sent[(m.sender, m.step, m.kind, m.recipient)]
    # and nothing more: the ROS robots sent what the simulated ones sent (the medium logs
    # only delivered copies, so messages nobody was in range of are counted from the run)
    counts = reference.messages["sent_messages"]
    assert len(frames) == int(counts.sum())
    # the range filter took effect: some robots were out of each other's range
    received = reference.messages["received_messages"].sum()
    assert received < (len(team) - 1) * counts.sum()
    finals = [tuple(float(v) for v in t.split(" at (")[1].split(")")[0].split(", ")) for t in texts]
    assert np.allclose(finals, reference.positions[-1], atol=5e-4)
    print(f"\nlock-step: {len(team)} agents, {steps} steps in {elapsed:.1f} s (startup included); "
          f"{len(frames)} messages, {sum(map(len, frames))} bytes on the radio")


def test_live_agents_drive_a_fleet_and_stop_on_sigint(ros_env, tmp_path):
    grid, path = small_map(tmp_path)
    start = np.array([[0.325, 0.225], [0.525, 0.275], [0.275, 0.675]])
    team = [f"robot_{i}" for i in range(len(start))]
    spin = Spinner(ros_env)
    fleet = FakeFleet(team, start, context=spin.context)
    spin.add(fleet.node)
    spin.start()
    logs = [tmp_path / f"{name}.log" for name in team]
    procs = [agent(name, team, "--map", path, "--rate", 4, log=log) for name, log in zip(team, logs)]
    try:
        cost0 = gridcov.geodesic_voronoi(grid, start).cost
        wait_for(lambda: all(c > 0 for c in fleet.goal_counts), 60, "goals from every agent")
        # the fake robots drive straight, through the wall too: their poses are snapped as the agents do
        def cost_now():
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", gridcov.GridcovWarning)
                return gridcov.geodesic_voronoi(grid, fleet.snapshot(), snap=True).cost

        wait_for(lambda: cost_now() < 0.6 * cost0, 60,
                 "the fleet to spread out")
    finally:
        for k, proc in enumerate(procs):      # Ctrl-C, and SIGTERM as a service manager sends
            proc.send_signal(signal.SIGTERM if k == 0 else signal.SIGINT)
        codes = [proc.wait(timeout=30) for proc in procs]
        spin.close()
    texts = [log.read_text() for log in logs]
    assert codes == [0, 0, 0], texts
    assert all("Traceback" not in t and "gridcov ros agent: robot_" in t for t in texts), texts
