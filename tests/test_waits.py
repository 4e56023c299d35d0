"""Every wait has a bound and says what it waits for: the Dask scheduler handshake, and
robot processes that die, stop or lose their parent (real processes, real signals)."""

import http.server
import os
import signal
import socket
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

import gridcov
from gridcov import distributed
from gridcov.cli import main
from gridcov.errors import GridcovError, GridcovWarning, WaitTimeoutError

from conftest import MAPS, ROOT

dask_distributed = pytest.importorskip("distributed")

ENV = dict(os.environ, PYTHONPATH=str(ROOT))


# -- the scheduler handshake -----------------------------------------------------------------

@pytest.fixture
def silent_listener():
    """A port that accepts connections and never says a word."""
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(8)
    held, stop = [], threading.Event()

    def accept():
        server.settimeout(0.2)
        while not stop.is_set():
            try:
                held.append(server.accept()[0])
            except OSError:
                pass

    thread = threading.Thread(target=accept, daemon=True)
    thread.start()
    yield f"tcp://127.0.0.1:{server.getsockname()[1]}"
    stop.set()
    thread.join(timeout=5)
    for conn in held:
        conn.close()
    server.close()


@pytest.fixture
def http_server():
    """A plain HTTP server, as on a web port."""
    class Quiet(http.server.SimpleHTTPRequestHandler):
        def log_message(self, *args):
            pass

    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Quiet)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield f"tcp://127.0.0.1:{server.server_address[1]}"
    server.shutdown()
    server.server_close()
    thread.join(timeout=5)


DASHBOARD = """
import sys
import tornado.ioloop, tornado.web
class Page(tornado.web.RequestHandler):
    def get(self):
        self.write("<html>status</html>")
app = tornado.web.Application([(r"/.*", Page)])
server = app.listen(0, "127.0.0.1")
print(list(server._sockets.values())[0].getsockname()[1], flush=True)
tornado.ioloop.IOLoop.current().start()
"""


@pytest.fixture
def dashboard_port():
    """A Tornado web application, as Dask's dashboard is (bokeh, which Dask needs to
    serve its own, is not installed here)."""
    proc = subprocess.Popen([sys.executable, "-c", DASHBOARD], stdout=subprocess.PIPE, text=True)
    port = int(proc.stdout.readline())
    yield f"tcp://127.0.0.1:{port}"
    proc.kill()
    proc.wait(timeout=30)
    proc.stdout.close()


@pytest.mark.parametrize("server", ["silent_listener", "http_server", "dashboard_port"])
def test_a_port_that_is_not_a_scheduler_fails_in_one_line_within_the_timeout(server, request, tmp_path, capsys):
    """The issue's reproduction: each of these waited for ever with no output."""
    from gridcov._dask import check_scheduler

    address = request.getfixturevalue(server)
    with pytest.raises(WaitTimeoutError, match=rf"--scheduler {address}: no Dask scheduler answered the "
                                               rf"handshake within 1\.5 s"):
        check_scheduler(address, 1.5)
    sweep_file = tmp_path / "s.toml"
    sweep_file.write_text(f'[motion]\niterations = 2\n[sweep]\ndir = "out"\nmaps = ["{MAPS / "u_passage.yaml"}"]\n'
                          f'robots = [2]\n')
    status = main(["sweep", str(sweep_file), "--scheduler", address, "--connect-timeout", "1.5", "-q"])
    err = capsys.readouterr().err
    assert status == 2 and err.count("\n") == 1 and "Traceback" not in err
    assert "no Dask scheduler answered the handshake within 1.5 s" in err


def test_a_closed_port_and_a_worker_are_told_apart_from_a_scheduler():
    from gridcov._dask import check_scheduler

    probe = socket.socket()
    probe.bind(("127.0.0.1", 0))
    closed = f"tcp://127.0.0.1:{probe.getsockname()[1]}"
    probe.close()
    with pytest.raises(GridcovError, match=rf"--scheduler {closed}: cannot reach a Dask scheduler there"):
        check_scheduler(closed, 1.5)
    with dask_distributed.LocalCluster(n_workers=1, processes=False, dashboard_address=None) as cluster:
        assert check_scheduler(cluster.scheduler_address, 10)["type"] == "Scheduler"
        worker = next(iter(cluster.workers.values())).address
        with pytest.raises(GridcovError, match="a Dask Worker answered, not a scheduler"):
            check_scheduler(worker, 10)


# -- robot processes ---------------------------------------------------------------------------

def team_specs(n=3):
    from gridcov._kernels.common import padded_state  # noqa: F401  (the agents build their own)
    from gridcov.distributed.agent import AgentSettings

    grid = gridcov.load_map(MAPS / "u_passage.yaml")
    start = gridcov.start_positions(grid, n, "random", seed=1)
    phi = gridcov.density.as_density(grid, None)
    settings = AgentSettings(centroid="projected", max_speed=0.5, dt=1.0, timeout=3, min_margin=8)
    return [{"robot_id": i, "position": start[i], "grid": grid, "knowledge": "known", "phi": phi, "prior": None,
             "sensing_radius": None, "settings": settings, "record": False, "state": None} for i in range(n)]


def alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:   # a zombie is dead, only not reaped yet
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


@pytest.mark.parametrize("how", [signal.SIGKILL, signal.SIGSTOP])
def test_a_dead_or_stopped_robot_is_reported_by_id_within_the_phase_deadline(how):
    from gridcov.distributed.processes import ProcessTeam, RobotLost

    team = ProcessTeam(team_specs(), phase_timeout=3.0)
    try:
        for k in range(4):              # one whole step: each phase's kernels compiled (the start's bound)
            team.phase(k, 0, {0: [], 1: [], 2: []})
        victim = team.pids[1]
        os.kill(victim, how)
        with pytest.raises(RobotLost) as lost:
            team.phase(0, 1, {0: [], 1: [], 2: []})
        assert lost.value.robots == {1} and set(lost.value.replies) == {0, 2}
        word = "was killed by SIGKILL" if how == signal.SIGKILL else "is stopped (SIGSTOP?)"
        assert f"robot 1 (process {victim}) {word}" in str(lost.value)
        if how == signal.SIGSTOP:
            assert "did not answer phase 0 of step 1 within 3 s" in str(lost.value)
        assert not str(lost.value).count("__main__")
        # the others go on
        assert set(team.phase(1, 1, {0: [], 2: []})) == {0, 2}
    finally:
        team.close()
    assert not alive(victim)                                   # a stopped robot is killed, not left behind


def test_a_robot_stopped_halfway_through_an_answer_holds_up_nobody_else():
    """With one reply queue for all, a robot stopped while it sends holds the queue's write
    lock (or leaves the reader inside its half message) and the others' answers never
    arrive: the whole team was reported lost."""
    import multiprocessing as mp
    import queue

    from gridcov.distributed.processes import Replies
    from reply_doubles import answer, half_answer_then_stop

    ctx = mp.get_context("spawn")
    replies = Replies(ctx)
    stopped = ctx.Process(target=half_answer_then_stop, args=(replies.add(1),), daemon=True)
    stopped.start()
    replies.started(1)
    others = []
    try:
        for _ in range(600):                                   # a bounded wait for the stop, not a timing check
            with open(f"/proc/{stopped.pid}/stat") as f:
                if f.read().rsplit(")", 1)[1].split()[0] in ("T", "t"):
                    break
            time.sleep(0.1)
        else:
            pytest.fail("the robot did not stop itself")
        for i in (0, 2):
            others.append(ctx.Process(target=answer, args=(replies.add(i), i), daemon=True))
            others[-1].start()
            replies.started(i)
        got = sorted(replies.get(timeout=60) for _ in others)
        assert got == [(0, "phase", 0), (2, "phase", 2)]
        with pytest.raises(queue.Empty):
            replies.get(timeout=0.5)
    finally:
        stopped.kill()
        for proc in [stopped, *others]:
            proc.join(timeout=10)
        replies.close()
    assert not [t for t in threading.enumerate() if t.name.startswith("gridcov-robot-")]   # every reader ended


def test_a_robot_killed_mid_run_is_a_fault_when_faults_are_allowed(monkeypatch):
    """kill -9 of a real robot process at step 4: with robot_loss="fault" the team goes on
    without it, as with a scheduled fault; by default the run stops naming it, keeping
    the finished steps."""
    from gridcov.distributed import processes

    grid = gridcov.load_map(MAPS / "u_passage.yaml")
    start = gridcov.start_positions(grid, 4, "random", seed=1)
    real_phase = processes.ProcessTeam.phase
    killed = {}

    def phase(self, k, t, inboxes):
        if t == 4 and k == 1 and not killed:
            killed["pid"] = self.pids[2]
            os.kill(self.pids[2], signal.SIGKILL)
            time.sleep(0.5)
        return real_phase(self, k, t, inboxes)

    monkeypatch.setattr(processes.ProcessTeam, "phase", phase)
    with pytest.warns(GridcovWarning, match=r"robot 2 \(process \d+\) was killed by SIGKILL in phase 1 of step "
                                            r"4; the team goes on without it"):
        run = distributed.run(grid, start, iterations=20, max_speed=0.5, processes=True, robot_loss="fault",
                              robot_timeout=30.0)
    assert run.lost == {2: (4, f"robot 2 (process {killed['pid']}) was killed by SIGKILL")}
    assert run.alive[:5, 2].all() and not run.alive[5:, 2].any()
    assert run.steps == 20 or run.converged
    np.testing.assert_array_equal(run.positions[5:, 2], np.repeat(run.positions[4:5, 2], run.steps - 4, axis=0))

    killed.clear()
    with pytest.raises(distributed.RobotLost, match=r"robot 2 \(process \d+\) was killed by SIGKILL in phase 1 of "
                                                    r"step 4; the 4 finished steps are in the error's \.run") as lost:
        distributed.run(grid, start, iterations=20, max_speed=0.5, processes=True)
    assert lost.value.run.steps == 4
    np.testing.assert_array_equal(lost.value.run.positions, run.positions[:5])


def test_a_robot_stopped_mid_run_is_named_at_the_phase_deadline_and_the_steps_kept(monkeypatch):
    """SIGSTOP of a real robot process at step 3: the parent waited up to 300 s in
    silence; now it names the robot at the phase deadline (robot_timeout), kills it and
    keeps the finished steps (robot_loss="fault" going on without it is the SIGKILL
    test's: the same path once the robot is given up)."""
    from gridcov.distributed import processes

    grid = gridcov.load_map(MAPS / "u_passage.yaml")
    start = gridcov.start_positions(grid, 4, "random", seed=1)
    real_phase = processes.ProcessTeam.phase
    stopped = {}

    def phase(self, k, t, inboxes):
        if t == 3 and k == 1 and "pid" not in stopped:
            stopped["pid"] = self.pids[1]
            os.kill(self.pids[1], signal.SIGSTOP)
        return real_phase(self, k, t, inboxes)

    monkeypatch.setattr(processes.ProcessTeam, "phase", phase)
    with pytest.raises(distributed.RobotLost, match=r"robot 1 \(process \d+\) is stopped \(SIGSTOP\?\): it did not "
                                                    r"answer phase 1 of step 3 within 3 s; the 3 finished steps") as lost:
        distributed.run(grid, start, iterations=8, max_speed=0.5, processes=True, robot_timeout=3.0)
    assert lost.value.robots == {1} and lost.value.run.steps == 3
    assert not alive(stopped["pid"])                           # killed, not left stopped


PARENT = """
import sys, time
import gridcov
from gridcov import distributed
from gridcov.distributed import processes

real = processes.ProcessTeam.phase
def phase(self, k, t, inboxes):
    if t == 1 and k == 0:
        from multiprocessing import resource_tracker
        print(" ".join(map(str, self.pids + [resource_tracker._resource_tracker._pid or 0])), flush=True)
        time.sleep(600)                       # the parent is killed here
    return real(self, k, t, inboxes)
processes.ProcessTeam.phase = phase

if __name__ == "__main__":
    grid = gridcov.load_map(sys.argv[1])
    distributed.run(grid, gridcov.start_positions(grid, 3, "random", seed=1), iterations=5, processes=True)
"""


@pytest.mark.parametrize("how", [signal.SIGKILL, signal.SIGTERM])
def test_robot_processes_and_the_resource_tracker_exit_when_the_parent_dies(tmp_path, how):
    """The issue's reproduction: after kill -9 of the parent, every robot process (and the
    resource tracker) stayed alive for good."""
    script = tmp_path / "parent.py"
    script.write_text(PARENT)
    parent = subprocess.Popen([sys.executable, str(script), str(MAPS / "u_passage.yaml")], stdout=subprocess.PIPE,
                              text=True, env=ENV)
    try:
        pids = [int(p) for p in parent.stdout.readline().split()]
        robots, tracker = pids[:-1], pids[-1]
        assert len(robots) == 3 and all(map(alive, robots))
        parent.send_signal(how)
        parent.wait(timeout=60)
        deadline = time.monotonic() + 30
        while any(map(alive, robots + ([tracker] if tracker else []))) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not any(map(alive, robots)), "robot processes outlived their parent"
        if tracker:
            assert not alive(tracker), "the resource tracker outlived the team"
    finally:
        parent.kill()
        parent.wait(timeout=30)
        parent.stdout.close()
