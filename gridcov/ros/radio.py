"""The team's radio over ROS 2: frames on one topic, filtered at the receiver.

A frame is a message of :mod:`gridcov.distributed.messages`, byte for byte, or a control
frame of this transport: kind 0, then sender, recipient (broadcast), step and phase, for
"sender finished phase p of step t" or, with phase 255 and the ids it hears, a hello.
"""

from __future__ import annotations

import math
import struct
import time
from typing import TYPE_CHECKING

import numpy as np

from ..distributed import messages as msg

if TYPE_CHECKING:
    from .settings import AgentOptions

CONTROL = 0
_CONTROL = struct.Struct("<BIIiB")        # kind 0, sender, BROADCAST, step, phase
HELLO_PHASE = 255


def done_frame(sender: int, step: int, phase: int) -> bytes:
    return _CONTROL.pack(CONTROL, sender, msg.BROADCAST, step, phase)


def hello_frame(sender: int, heard) -> bytes:
    ids = sorted(heard)
    return _CONTROL.pack(CONTROL, sender, msg.BROADCAST, -1, HELLO_PHASE) + struct.pack(f"<I{len(ids)}I", len(ids), *ids)


def parse_control(frame: bytes):
    """(sender, step, phase, heard ids or None) of a control frame."""
    _, sender, _, step, phase = _CONTROL.unpack_from(frame, 0)
    heard = None
    if phase == HELLO_PHASE:
        (n,) = struct.unpack_from("<I", frame, _CONTROL.size)
        heard = set(struct.unpack_from(f"<{n}I", frame, _CONTROL.size + 4))
    return sender, step, phase, heard


class Radio:
    """The ROS side of one robot: frames out, frames in, filtered."""

    def __init__(self, node, options: AgentOptions):
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
        from std_msgs.msg import UInt8MultiArray

        self._Msg = UInt8MultiArray
        self.me = options.robot_id
        self.comm_range = options.comm_range
        qos = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
        self._pub = node.create_publisher(UInt8MultiArray, options.radio_topic, qos)
        node.create_subscription(UInt8MultiArray, options.radio_topic, self._on_frame, qos)
        self.frames = []                   # (sender, bytes) in arrival order, not yet taken
        self.done = {}                     # sender -> newest (step, phase) finished
        self.heard_at = {}                 # sender -> monotonic time last heard
        self.hellos = {}                   # sender -> ids it hears
        self.where = {}                    # (sender, step) -> position it said it had
        self.sent_messages = self.sent_bytes = self.received_messages = self.received_bytes = 0

    def subscribers(self) -> int:
        """Radio subscriptions this robot's publisher has matched (its own included)."""
        return self._pub.get_subscription_count()

    def all_acked(self, timeout: float) -> bool:
        """Whether every subscriber this publisher matched acknowledged every frame it sent,
        waiting at most ``timeout`` s. A subscriber acknowledges only a publisher it has
        matched in turn, so this is discovery done in both directions (which runs in each
        on its own; :meth:`subscribers` sees this publisher's side only)."""
        from rclpy.duration import Duration

        return self._pub.wait_for_all_acked(Duration(nanoseconds=int(timeout * 1e9)))

    def send(self, frame: bytes) -> None:
        self._pub.publish(self._Msg(data=frame))
        if frame[0] != CONTROL:
            self.sent_messages += 1
            self.sent_bytes += len(frame)

    def _on_frame(self, message) -> None:
        frame = bytes(message.data)
        sender = struct.unpack_from("<I", frame, 1)[0]
        if sender == self.me:
            return
        self.heard_at[sender] = time.monotonic()
        if frame[0] == CONTROL:
            sender, step, phase, heard = parse_control(frame)
            if heard is not None:
                self.hellos[sender] = heard
            else:
                self.done[sender] = max(self.done.get(sender, (-1, -1)), (step, phase))
            return
        self.frames.append((sender, frame))

    def take(self, my_positions: dict, upto=None) -> list:
        """The frames for this robot, sent at (step, phase) <= ``upto`` (all when None), in
        the medium's order (by sender, then as sent), each as (sender, step, bytes).
        ``my_positions``: step -> where this robot stood then, for the range filter."""
        keep, rest = [], []
        for sender, frame in self.frames:
            _, _, recipient, step = struct.unpack_from("<BIIi", frame, 0)
            phase = phase_of(frame[0])
            if upto is not None and (step, phase) > upto:
                rest.append((sender, frame))
                continue
            m = msg.decode(frame)
            if m.position is not None:
                self.where[(sender, step)] = np.array(m.position)
            if recipient not in (msg.BROADCAST, self.me):
                continue
            if self.comm_range != math.inf:
                theirs = self.where.get((sender, step))
                mine = my_positions.get(step)
                if theirs is None or mine is None or np.hypot(*(mine - theirs)) > self.comm_range:
                    continue
            keep.append((sender, step, frame))
            self.received_messages += 1
            self.received_bytes += len(frame)
        self.frames = rest
        keep.sort(key=lambda item: item[0])       # stable: a sender's frames stay in sending order
        return keep


def phase_of(kind: int) -> int:
    """The phase a message kind is sent in."""
    return {msg.POSITION: 0, msg.CELL: 1, msg.HANDOVER: 2}[kind]


__all__ = ["Radio", "done_frame", "hello_frame", "parse_control", "phase_of", "CONTROL", "HELLO_PHASE"]
