"""A long-lived process that runs ``mike_ros.cli.run_command`` cases for the hostile-input suite.

Protocol: one JSON object per line on stdin ``{"cmd": ..., "argv": [...], "cwd": ...}``; one JSON line per
case on the file descriptor that was stdout at start: ``{"rc": int, "out": str, "err": str, "exc": str|null}``.
During a case, file descriptors 1 and 2 go to temporary files, so that everything the command prints, rclpy's
C-level logging included, is captured. ``exc`` is the traceback of any exception that escaped
``run_command`` (a failure of the suite: the user would have seen it). The parent kills this process (its
whole group) when a case takes longer than its timeout: that is a hang.

Running many cases in one process keeps the suite fast (Python, numpy, rclpy are imported once); each case
still gets the real entry point and real ROS initialisation (rclpy.init / shutdown per node case).
"""

import json
import os
import sys
import tempfile
import traceback


def run_case(case):
    from mike_ros.cli import run_command

    out_f = tempfile.TemporaryFile()
    err_f = tempfile.TemporaryFile()
    sys.stdout.flush()
    sys.stderr.flush()
    saved = os.dup(1), os.dup(2)
    os.dup2(out_f.fileno(), 1)
    os.dup2(err_f.fileno(), 2)
    exc = None
    old_cwd = os.getcwd()
    try:
        os.chdir(case.get("cwd") or old_cwd)
        try:
            rc = run_command(case["cmd"], case["argv"])
        except SystemExit as e:  # --help and the like
            rc = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
        except BaseException:
            rc = 1
            exc = traceback.format_exc()
    finally:
        os.chdir(old_cwd)
        sys.stdout.flush()
        sys.stderr.flush()
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        os.close(saved[0])
        os.close(saved[1])
    out_f.seek(0)
    err_f.seek(0)
    res = {"rc": rc, "out": out_f.read().decode("utf-8", "replace"), "err": err_f.read().decode("utf-8", "replace"),
           "exc": exc}
    out_f.close()
    err_f.close()
    return res


def main():
    proto = os.fdopen(os.dup(1), "w", buffering=1)
    # anything printed outside a case must not corrupt the protocol
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    for line in sys.stdin:
        if not line.strip():
            continue
        res = run_case(json.loads(line))
        proto.write(json.dumps(res) + "\n")
        proto.flush()


if __name__ == "__main__":
    main()
