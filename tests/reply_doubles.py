"""Robot processes' ways of answering, for test_waits (a module of their own, so a spawned
child imports nothing else)."""

import os
import signal
import struct


def answer(sender, robot):
    sender.send(("phase", robot))


def half_answer_then_stop(sender):
    """A robot stopped halfway through sending: the length of a 1 MiB answer, a little of
    it (multiprocessing's framing), then SIGSTOP."""
    os.write(sender.fileno(), struct.pack("!i", 1 << 20) + bytes(1000))
    os.kill(os.getpid(), signal.SIGSTOP)
