"""Shared test fixtures.

ROS isolation (DEVELOPERS.md): every test session takes a ROS_DOMAIN_ID no other running session on
this machine holds (an flock on /tmp/mike_ros_domain_<id>.lock), restricts discovery to localhost, and
every process a test starts is killed (whole process group) when the test ends.
"""

import os
import signal
import subprocess
import sys
import time

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
VENV_BIN = os.path.join(REPO, ".venv", "bin")
PYTHON = os.path.join(VENV_BIN, "python") if os.path.exists(os.path.join(VENV_BIN, "python")) else sys.executable
MIKE_ROS = os.path.join(VENV_BIN, "mike-ros")

_domain_lock = None


def pytest_configure(config):
    global _domain_lock
    from mike_ros.rosenv import isolate

    _domain_lock = isolate(os.environ)
    # a SIGTERM to the test session (CI cancelling, make's trap, kill) runs the fixtures' teardown like
    # Ctrl-C does, so the processes the tests started are stopped too
    signal.signal(signal.SIGTERM, lambda *_: (_ for _ in ()).throw(KeyboardInterrupt()))
    os.environ.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    os.environ.setdefault("MPLBACKEND", "Agg")


def pytest_unconfigure(config):
    if _domain_lock is not None:
        _domain_lock.close()  # releases the ROS domain for the next session


class Procs:
    """Start processes for one test; all of them (and their children) are killed at teardown."""

    def __init__(self):
        self.procs = []

    def start(self, argv, env=None, **kw):
        full_env = dict(os.environ)
        full_env.update(env or {})
        kw.setdefault("stdout", subprocess.PIPE)
        kw.setdefault("stderr", subprocess.PIPE)
        p = subprocess.Popen(argv, env=full_env, start_new_session=True, text=True, **kw)
        self.procs.append(p)
        return p

    def stop(self, p, sig=signal.SIGINT, timeout=10.0):
        """Ask ``p`` to stop with ``sig``; then SIGTERM and SIGKILL to its process group if it does not
        (mike_ros.procgroup's escalation); returns (out, err)."""
        from mike_ros.procgroup import stop

        timeouts = {signal.SIGINT: (timeout, 3.0, 5.0), signal.SIGTERM: (None, timeout, 5.0),
                    signal.SIGKILL: (None, None, timeout)}.get(sig)
        if timeouts is None:  # another signal: send it, then the usual escalation
            try:
                os.killpg(p.pid, sig)
            except ProcessLookupError:
                pass
            timeouts = (timeout, 3.0, 5.0)
        out, err = stop(p, timeouts, communicate=True)
        return out or "", err or ""

    def stop_all(self):
        """Every process still running: SIGINT, SIGTERM, SIGKILL to its group (the last started first),
        so that nodes close cleanly and nothing is left behind whatever the test did."""
        from mike_ros.procgroup import stop

        for p in reversed(self.procs):
            try:
                stop(p, timeouts=(5.0, 3.0, 5.0), communicate=True)
            except Exception:
                pass


@pytest.fixture
def procs():
    ps = Procs()
    yield ps
    ps.stop_all()


@pytest.fixture(scope="session")
def params():
    """Mike's parameters from config/mike.yaml (the Mike-model tests share one copy)."""
    from mike_ros.models.mike import load_params

    return load_params()


@pytest.fixture(scope="session")
def fp55(params):
    """Mike's closed-loop level-floor fixed point at 0.55 MPa (solved once per test session)."""
    from mike_ros.analysis.mike_gait import fixed_point

    return fixed_point(params, 0.55)


def run(argv, timeout=120, env=None, reap_group=True, **kw):
    """Run a command to completion (text mode, captured); a test helper. The command runs in its own
    process group, and whatever way this returns (its end, the hang guard ``timeout``, an interrupted
    test session) nothing it started is left running: subprocess.run would kill only the command itself,
    not a node that a shell or a launcher started. ``reap_group=False``: after a normal end, leave what
    the command left in its group (a test of the command's own cleanup looks for it)."""
    from mike_ros.procgroup import stop

    full_env = dict(os.environ)
    full_env.update(env or {})
    kw.setdefault("stdin", subprocess.DEVNULL)
    p = subprocess.Popen(argv, env=full_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         start_new_session=True, **kw)
    try:
        out, err = p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        stop(p, timeouts=(5.0, 3.0, 5.0), communicate=True)
        raise
    except BaseException:
        stop(p, timeouts=(5.0, 3.0, 5.0), communicate=True)
        raise
    else:
        if reap_group:
            stop(p, timeouts=(None, None, 5.0))  # its group: anything the command left behind
    return subprocess.CompletedProcess(argv, p.returncode, out, err)


def wait_for(predicate, timeout=10.0, interval=0.05):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(interval)
    return False
