"""Child processes that never outlive their parent: the demo, the benches and the tests start nodes with it.

Every child runs in its own session (its own process group, so its children go with it). Stopping is an
escalation, as ``ros2 launch`` does it: SIGINT, then SIGTERM, then SIGKILL, each to the whole group, each
after the previous one had its time. :class:`ProcessGroup` also stops everything it started when the
parent exits: at normal exit (``atexit``) and on SIGTERM/SIGHUP (a handler that stops the children and
then exits with status 128 + signal, running the program's ``finally`` blocks). No ROS import here.
"""

import atexit
import os
import signal
import subprocess

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGKILL)


def _signal_group(pid, sig):
    if pid <= 1 or pid == os.getpgrp():  # never our own group (a child not started in its own session)
        return
    try:
        os.killpg(pid, sig)
    except (ProcessLookupError, PermissionError):
        pass


def group_alive(pgid):
    """True while any process of process group ``pgid`` exists (zombies included, not reaped ones)."""
    if pgid <= 1:
        return False
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def stop(p, timeouts=(10.0, 5.0, 5.0), communicate=False):
    """Stop ``p`` (a Popen started with ``start_new_session=True``) and its whole process group:
    SIGINT, wait ``timeouts[0]`` s; SIGTERM, wait ``timeouts[1]``; SIGKILL, wait ``timeouts[2]`` (a
    timeout of None skips that signal). Each wait ends as soon as the group leader has exited; whatever
    is left in its group gets SIGKILL then, so nothing it started lingers.

    Returns the last signal sent (None if it had exited by itself); with ``communicate=True`` it reads
    the pipes while waiting (a chatty child cannot block on a full pipe) and returns (out, err)."""
    used = None
    out = err = None
    for sig, timeout in zip(STOP_SIGNALS, timeouts):
        if timeout is None:
            continue
        if p.poll() is not None:
            break
        used = sig
        _signal_group(p.pid, sig)
        try:
            if communicate:
                out, err = p.communicate(timeout=timeout)
            else:
                p.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            continue
        except ValueError:  # the pipes were closed by another reader
            communicate = False
            p.wait(timeout=timeout)
    if p.poll() is None:  # SIGKILL did not end it within its time (an uninterruptible sleep): wait on
        p.wait()
    if group_alive(p.pid):  # the leader is gone; whatever it left in its group goes too
        _signal_group(p.pid, signal.SIGKILL)
    if communicate:
        if out is None and err is None:
            try:
                out, err = p.communicate(timeout=10)
            except (ValueError, subprocess.TimeoutExpired):
                pass
        return out, err
    return used


class ProcessGroup:
    """Children started with :meth:`start` are stopped by :meth:`stop_all`, at exit, and when this
    process gets SIGTERM or SIGHUP (``handle_signals=True``). Use as a context manager or keep one for
    the life of a program."""

    def __init__(self, timeouts=(10.0, 5.0, 5.0), handle_signals=True):
        self.timeouts = timeouts
        self.procs = []
        self._closed = False
        atexit.register(self.stop_all)
        self._old = {}
        if handle_signals:
            for sig in (signal.SIGTERM, signal.SIGHUP):
                try:
                    self._old[sig] = signal.signal(sig, self._on_signal)
                except ValueError:  # not the main thread: atexit still covers a normal exit
                    pass

    def _on_signal(self, signum, frame):
        """Stop the children, then unwind this program (``finally`` blocks and ``with`` exits run) with
        the exit status a shell gives for that signal."""
        self.stop_all()
        raise SystemExit(128 + signum)

    def start(self, argv, **kw):
        kw["start_new_session"] = True
        p = subprocess.Popen(argv, **kw)
        self.procs.append(p)
        return p

    def stop(self, p, timeouts=None):
        return stop(p, timeouts or self.timeouts)

    def stop_all(self, timeouts=None):
        """Stop every child, the last started first (a recorder outlives what it records)."""
        for p in reversed(self.procs):
            try:
                stop(p, timeouts or self.timeouts)
            except Exception:
                _signal_group(p.pid, signal.SIGKILL)
        self.procs = [p for p in self.procs if p.poll() is None]

    def close(self):
        if self._closed:
            return
        self._closed = True
        self.stop_all()
        atexit.unregister(self.stop_all)
        for sig, old in self._old.items():
            try:
                if signal.getsignal(sig) == self._on_signal:
                    signal.signal(sig, old)
            except ValueError:
                pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False
