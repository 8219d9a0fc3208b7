"""Parent side of the hostile-input suite: run cases in :mod:`hostile_worker` processes with a timeout each.

A case that does not answer within its timeout is a hang: the worker's whole process group is killed and a
fresh worker takes the next case. Every case is tallied in :data:`TALLY` (cases, refusals, tracebacks, hangs,
time), which the suite reports at its end.
"""

import json
import os
import select
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))


@dataclass
class Result:
    cmd: str
    argv: list
    rc: int = None
    out: str = ""
    err: str = ""
    exc: str = None
    hang: bool = False
    seconds: float = 0.0
    generated: bool = False

    def lines(self):
        return [ln for ln in self.err.splitlines() if ln.strip()]

    def problem(self):
        """None if this is a proper refusal (exit 2, one stderr line ``mike-ros <cmd>: error: ...``,
        no traceback, no hang), else what is wrong."""
        what = f"mike-ros {self.cmd} {' '.join(self.argv)!r}"
        if self.hang:
            return f"{what}: no answer within the timeout (a hang, or a bad value accepted and run)"
        if self.exc:
            return f"{what}: traceback:\n{self.exc}"
        if "Traceback (most recent call last)" in self.err:
            return f"{what}: traceback on stderr:\n{self.err}"
        if self.rc != 2:
            return f"{what}: exit {self.rc}, expected 2; stderr:\n{self.err}"
        lines = self.lines()
        if len(lines) != 1 or not lines[0].startswith(f"mike-ros {self.cmd}: error: "):
            return f"{what}: expected one line 'mike-ros {self.cmd}: error: ...' on stderr, got:\n{self.err}"
        return None


@dataclass
class Tally:
    cases: int = 0
    generated: int = 0  # of which Hypothesis generated
    refused: int = 0
    tracebacks: int = 0
    hangs: int = 0
    other: int = 0
    seconds: float = 0.0
    by_command: dict = field(default_factory=dict)
    lines: list = field(default_factory=list)  # (command, argv, the one stderr line) of every case

    def add(self, res):
        self.generated += res.generated
        self.lines.append((res.cmd, res.argv, res.lines()[0] if res.lines() else None))
        self.cases += 1
        self.seconds += res.seconds
        self.by_command[res.cmd] = self.by_command.get(res.cmd, 0) + 1
        if res.hang:
            self.hangs += 1
        elif res.exc or "Traceback (most recent call last)" in res.err:
            self.tracebacks += 1
        elif res.problem() is None:
            self.refused += 1
        else:
            self.other += 1

    def as_dict(self):
        return dict(cases=self.cases, generated_cases=self.generated, refused=self.refused, tracebacks=self.tracebacks, hangs=self.hangs,
                    other_failures=self.other, case_seconds=round(self.seconds, 1), by_command=self.by_command,
                    lines=self.lines)


TALLY = Tally()


class Runner:
    """One worker process at a time; restarted after a hang or a crash."""

    def __init__(self, python=sys.executable, env=None):
        self.python = python
        self.env = dict(os.environ if env is None else env)
        self.env["PYTHONPATH"] = REPO + (os.pathsep + self.env["PYTHONPATH"] if self.env.get("PYTHONPATH") else "")
        self.env.setdefault("MPLBACKEND", "Agg")
        self.proc = None

    def _start(self):
        self.proc = subprocess.Popen([self.python, os.path.join(HERE, "hostile_worker.py")], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, env=self.env, text=True,
                                     start_new_session=True, bufsize=1)

    def _kill(self):
        if self.proc is None:
            return
        try:
            os.killpg(self.proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            pass
        for f in (self.proc.stdin, self.proc.stdout):
            try:
                f.close()
            except OSError:
                pass
        self.proc = None

    def run(self, cmd, argv, cwd=None, timeout=60.0, generated=False):
        if self.proc is None or self.proc.poll() is not None:
            self._kill()
            self._start()
        res = Result(cmd, list(argv), generated=generated)
        t0 = time.monotonic()
        try:
            self.proc.stdin.write(json.dumps({"cmd": cmd, "argv": list(argv), "cwd": cwd}) + "\n")
            self.proc.stdin.flush()
        except (BrokenPipeError, OSError):
            self._kill()
            res.rc, res.exc = -1, "worker died before the case"
            return self._done(res, t0)
        ready, _, _ = select.select([self.proc.stdout], [], [], timeout)
        line = self.proc.stdout.readline() if ready else ""
        if not ready:
            res.hang = True
            self._kill()
        elif not line:  # the worker died (a crash in C, os._exit, ...): as bad as a traceback
            code = self.proc.wait()
            res.rc, res.exc = code, f"worker process died with status {code}"
            self._kill()
        else:
            d = json.loads(line)
            res.rc, res.out, res.err, res.exc = d["rc"], d["out"], d["err"], d["exc"]
        return self._done(res, t0)

    def _done(self, res, t0):
        res.seconds = time.monotonic() - t0
        TALLY.add(res)
        return res

    def close(self):
        if self.proc is not None and self.proc.poll() is None:
            try:
                self.proc.stdin.close()
                self.proc.wait(timeout=10)
            except (OSError, subprocess.TimeoutExpired):
                pass
        self._kill()
