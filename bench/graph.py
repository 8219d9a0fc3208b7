"""Benchmark of the node graph: sim + controller as separate processes over DDS (loopback).

- lockstep: real-time factor (simulated / wall seconds) of a walk of --lockstep-steps steps;
- realtime: foot-switch-to-valve-command latency (p50/p99/max) over --realtime-steps steps and the number
  of missed events (contacts whose answer took longer than the sim's latency_budget_s, or never came).

Prints one JSON line. Runs in an isolated ROS domain with localhost discovery. The realtime part is
paced by the wall clock: 1000 steps of Mike take about 10 minutes (use --realtime-steps to shorten).
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MIKE_ROS = os.path.join(REPO, ".venv", "bin", "mike-ros")


def walk(mode, steps, extra_sim=(), extra_ctl=()):
    with tempfile.TemporaryDirectory() as d:
        stats = os.path.join(d, "stats.json")
        ctl = subprocess.Popen([MIKE_ROS, "controller", "--ros-args", *extra_ctl], stderr=subprocess.DEVNULL,
                               start_new_session=True)
        try:
            sim = subprocess.run([MIKE_ROS, "sim", "--ros-args", "-p", f"time_mode:={mode}", "-p", "exit_on_fall:=true",
                                  "-p", f"stop_after_steps:={steps}", "-p", f"stats_file:={stats}", *extra_sim],
                                 stderr=subprocess.PIPE, text=True, timeout=steps * 2.0 + 120)
            if sim.returncode != 0:
                raise SystemExit(f"bench/graph.py: sim failed: {sim.stderr[-500:]}")
        finally:
            os.killpg(ctl.pid, 2)
            ctl.wait(timeout=10)
        with open(stats) as f:
            return json.load(f)


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--lockstep-steps", type=int, default=300)
    ap.add_argument("--realtime-steps", type=int, default=1000)
    args = ap.parse_args()
    sys.path.insert(0, REPO)
    from mike_ros.rosenv import isolate

    global _DOMAIN_LOCK
    _DOMAIN_LOCK = isolate(os.environ)  # held until exit
    print(f"bench/graph.py: lockstep walk of {args.lockstep_steps} steps ...", file=sys.stderr)
    ls = walk("lockstep", args.lockstep_steps, extra_ctl=("-p", "use_sim_time:=true"))
    print(f"bench/graph.py: realtime walk of {args.realtime_steps} steps (about "
          f"{args.realtime_steps * 0.58 / 60:.0f} min) ...", file=sys.stderr)
    t0 = time.monotonic()
    rt = walk("realtime", args.realtime_steps)
    out = {
        "lockstep_real_time_factor": ls["real_time_factor"],
        "lockstep_steps": ls["steps"],
        "latency_ms_p50": rt["latency_ms_p50"],
        "latency_ms_p99": rt["latency_ms_p99"],
        "latency_ms_max": rt["latency_ms_max"],
        "missed_events": rt["missed_events"],
        "realtime_steps": rt["steps"],
        "realtime_latency_samples": rt["latency_samples"],
        "realtime_fall": rt["fall"],
        "realtime_wall_s": time.monotonic() - t0,
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
