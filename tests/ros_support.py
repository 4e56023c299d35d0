"""What the ROS tests share: the extra's imports (a failure in CI, a skip elsewhere), a
ROS_DOMAIN_ID per test, and bounded waits."""

from __future__ import annotations

import contextlib
import fcntl
import os
import tempfile
import time
from pathlib import Path

import pytest


def require(module: str):
    """Import ``module`` from the ros extra. CI installs the extra, so there a missing
    module fails the test; on a developer's machine without it the test is skipped."""
    try:
        return __import__(module)
    except ImportError as exc:
        if os.environ.get("CI"):
            pytest.fail(f"the ros extra is not installed ({exc}); CI must run the ROS tests")
        pytest.skip(f"needs the ros extra: pip install -e '.[ros]' ({exc})")


def wait_for(condition, timeout: float, what: str, poll: float = 0.05):
    """Poll ``condition()`` until it returns something truthy, at most ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while True:
        value = condition()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout:g} s waiting for {what}")
        time.sleep(poll)


#: ROS domains the tests take (0, the default, is left to the user's own robots).
DOMAINS = range(1, 102)
_LOCKS = Path(tempfile.gettempdir()) / "gridcov-ros-domains"
_last = [0]        # the domain this process took last: the next test takes a later one


@contextlib.contextmanager
def own_domain():
    """A ROS domain id no other process on this machine holds while the block runs: an
    exclusive lock on a file per domain. Tests of two pytest runs at once (two CI jobs,
    two checkouts) in one domain hear each other: another run's recorder counts as a
    subscriber, and a robot waiting for a listener may then start before the test's own
    recorder is matched (which then misses its first frames)."""
    _LOCKS.mkdir(exist_ok=True)
    for domain in sorted(DOMAINS, key=lambda d: (d <= _last[0], d)):
        with open(_LOCKS / f"{domain}.lock", "a") as lock:
            try:
                fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                continue
            _last[0] = domain
            try:
                yield domain
            finally:
                fcntl.flock(lock, fcntl.LOCK_UN)
            return
    raise AssertionError(f"every ROS domain {DOMAINS.start}-{DOMAINS.stop - 1} is held by another process")


@pytest.fixture
def ros_env(monkeypatch, tmp_path):
    """A ROS_DOMAIN_ID of this test's own, on this machine only, logs in tmp_path; yields
    the domain id. Subprocesses inherit it."""
    require("rclpy")
    with own_domain() as domain:
        monkeypatch.setenv("ROS_DOMAIN_ID", str(domain))
        monkeypatch.setenv("ROS_LOCALHOST_ONLY", "1")
        monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        monkeypatch.setenv("ROS_LOG_DIR", str(tmp_path / "ros_log"))
        monkeypatch.setenv("PYTHONUNBUFFERED", "1")
        yield domain


class Spinner:
    """A context of its own and a multi-threaded executor spinning in a thread."""

    def __init__(self, domain: int):
        import rclpy
        from rclpy.executors import MultiThreadedExecutor

        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.executor = MultiThreadedExecutor(num_threads=2, context=self.context)
        self.nodes = []
        import threading

        self.thread = threading.Thread(target=self.executor.spin, daemon=True)

    def add(self, node):
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def start(self):
        self.thread.start()
        return self

    def close(self):
        import rclpy

        self.executor.shutdown(timeout_sec=5.0)
        if self.thread.is_alive():
            self.thread.join(timeout=5.0)
        for node in self.nodes:
            node.destroy_node()
        rclpy.try_shutdown(context=self.context)
