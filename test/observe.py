"""Waiting on observed events in graph tests (never on sleeps): the lines a process writes, as they come.

``Lines(p.stderr)`` reads a text stream in a thread; ``wait(needle, timeout)`` returns the first line
containing ``needle`` (a string, or a predicate on the line) and fails the test with everything read so
far if none comes in time. ``watch(procs, topics)`` starts ``helpers/watch.py``, which prints a line per
message received on each topic.
"""

import os
import threading

from conftest import PYTHON, REPO

WATCH = os.path.join(os.path.dirname(os.path.abspath(__file__)), "helpers", "watch.py")


class Lines:
    def __init__(self, stream, name="process"):
        self.name = name
        self.lines = []
        self.closed = False
        self._cond = threading.Condition()
        self._thread = threading.Thread(target=self._read, args=(stream,), daemon=True)
        self._thread.start()

    def _read(self, stream):
        try:
            for line in stream:
                with self._cond:
                    self.lines.append(line.rstrip("\n"))
                    self._cond.notify_all()
        except (ValueError, OSError):
            pass
        with self._cond:
            self.closed = True
            self._cond.notify_all()

    def wait(self, needle, timeout=60.0, start=0):
        """The first line from index ``start`` on that contains ``needle`` (or satisfies it)."""
        match = needle if callable(needle) else (lambda ln: needle in ln)
        with self._cond:
            i = start
            ok = self._cond.wait_for(lambda: any(match(ln) for ln in self.lines[i:]) or self.closed,
                                     timeout=timeout)
            for ln in self.lines[i:]:
                if match(ln):
                    return ln
        raise AssertionError(f"{self.name}: no line matching {needle!r} "
                             f"({'stream closed' if ok else f'{timeout:.0f} s passed'}); got:\n" + self.text()[-3000:])

    def count(self, needle):
        with self._cond:
            return sum(1 for ln in self.lines if needle in ln)

    def text(self):
        with self._cond:
            return "\n".join(self.lines)

    def join(self, timeout=30.0):
        self._thread.join(timeout)
        return self.text()


def watch(procs, *specs):
    """Start the watcher on ``TOPIC=pkg/msg/Type`` specs; returns (process, Lines of its stdout) once it
    has subscribed."""
    p = procs.start([PYTHON, WATCH, *specs], env={"PYTHONPATH": REPO})
    out = Lines(p.stdout, "watch.py")
    out.wait("ready", timeout=60)
    return p, out
