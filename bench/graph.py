"""Benchmark of the node graph: sim + controller as separate processes over DDS (loopback).

- lockstep: real-time factor (simulated / wall seconds) of a walk of --lockstep-steps steps;
- realtime: foot-switch-to-valve-command latency (p50/p99/max) over --realtime-steps steps and the number
  of missed events (contacts whose answer took longer than the sim's latency_budget_s, or never came).

Prints one JSON line. Runs in an isolated ROS domain with localhost discovery. The realtime part is
paced by the wall clock: 1000 steps of Mike take about 10 minutes (use --realtime-steps to shorten).

The realtime walk runs the nodes as a real-time deployment would (realtime_priority 40, lock_memory; see
--realtime-priority) beside bench/host_jitter.py's hiccup meter: one real-time-priority process per CPU that
records when that CPU itself was not running anything (on a VM: host preemption of the vCPU). The required
figures (latency_ms_*, missed_events) are over every sample; the ``*_clear`` figures are over the samples
that no CPU hiccup overlapped, i.e. what the graph itself costs, and ``host`` says how much the machine
stalled during the walk.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

from host_jitter import HiccupMeter, percentile  # bench/ is on sys.path: this runs as a script

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MIKE_ROS = os.path.join(REPO, ".venv", "bin", "mike-ros")


# every node this bench starts is in its own process group and is stopped (SIGINT, SIGTERM, SIGKILL)
# when the walk ends, when the bench fails, exits, or gets SIGTERM/SIGHUP (mike_ros.procgroup)
sys.path.insert(0, REPO)
from mike_ros.procgroup import ProcessGroup  # noqa: E402

CHILDREN = None  # the ProcessGroup of main()


def walk(mode, steps, extra_sim=(), extra_ctl=()):
    with tempfile.TemporaryDirectory() as d:
        stats = os.path.join(d, "stats.json")
        ctl = CHILDREN.start([MIKE_ROS, "controller", "--ros-args", *extra_ctl], stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL)
        sim = CHILDREN.start([MIKE_ROS, "sim", "--ros-args", "-p", f"time_mode:={mode}", "-p", "exit_on_fall:=true",
                              "-p", f"stop_after_steps:={steps}", "-p", f"stats_file:={stats}", *extra_sim],
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        try:
            _, err = sim.communicate(timeout=steps * 2.0 + 120)
            if sim.returncode != 0:
                raise SystemExit(f"bench/graph.py: sim failed: {err[-500:]}")
        except subprocess.TimeoutExpired:
            raise SystemExit(f"bench/graph.py: the {mode} walk of {steps} steps did not end in time") from None
        finally:
            CHILDREN.stop(sim)
            CHILDREN.stop(ctl)
        with open(stats) as f:
            return json.load(f)


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--lockstep-steps", type=int, default=300)
    ap.add_argument("--realtime-steps", type=int, default=1000)
    ap.add_argument("--realtime-priority", type=int, default=40,
                    help="the nodes' realtime_priority in the realtime walk (SCHED_FIFO; 0 = ordinary scheduling)")
    ap.add_argument("--no-lock-memory", action="store_true", help="do not mlockall() the nodes in the realtime walk")
    args = ap.parse_args()
    global CHILDREN
    CHILDREN = ProcessGroup(timeouts=(10.0, 5.0, 5.0))
    from mike_ros.rosenv import isolate

    global _DOMAIN_LOCK
    _DOMAIN_LOCK = isolate(os.environ)  # held until exit
    ls = dict(real_time_factor=None, steps=0)
    if args.lockstep_steps:
        print(f"bench/graph.py: lockstep walk of {args.lockstep_steps} steps ...", file=sys.stderr)
        ls = walk("lockstep", args.lockstep_steps, extra_ctl=("-p", "use_sim_time:=true"))
    rt, meter = None, None
    if args.realtime_steps:
        print(f"bench/graph.py: realtime walk of {args.realtime_steps} steps (about "
              f"{args.realtime_steps * 0.58 / 60:.0f} min) ...", file=sys.stderr)
        t0 = time.monotonic()
        with HiccupMeter() as meter:
            rt_params = ("-p", f"realtime_priority:={args.realtime_priority}", "-p",
                         f"lock_memory:={'false' if args.no_lock_memory else 'true'}")
            rt = walk("realtime", args.realtime_steps, extra_sim=rt_params, extra_ctl=rt_params)
        rt_wall = time.monotonic() - t0
    out = {"lockstep_real_time_factor": ls["real_time_factor"], "lockstep_steps": ls["steps"]}
    if rt is None:
        print(json.dumps(out))
        return
    budget = rt["latency_budget_s"]
    clear_log, hit = [], []  # samples no hiccup overlapped / samples one did (or never answered)
    for t, lat, _seq in rt["latency_log"]:
        if lat is None or meter.overlaps(t, t + lat):
            hit.append(lat)
        else:
            clear_log.append((t, lat))
    clear = sorted(lat * 1e3 for _t, lat in clear_log)
    slow = [t for t, lat in clear_log if lat > 0.002]

    def pct(v, q):
        return round(percentile(v, q), 3) if v else None

    out.update({
        "latency_ms_p50": rt["latency_ms_p50"],
        "latency_ms_p99": rt["latency_ms_p99"],
        "latency_ms_max": rt["latency_ms_max"],
        "missed_events": rt["missed_events"],
        "realtime_steps": rt["steps"],
        "realtime_latency_samples": rt["latency_samples"],
        "realtime_fall": rt["fall"],
        "realtime_wall_s": rt_wall,
        "realtime_priority": args.realtime_priority,
        "lock_memory": not args.no_lock_memory,
        "slips": rt["slips"],
        "slipped_s": rt["slipped_s"],
        "latency_ms_p50_clear": pct(clear, 0.5),
        "latency_ms_p99_clear": pct(clear, 0.99),
        "latency_ms_max_clear": pct(clear, 1.0),
        "missed_events_clear": sum(1 for v in clear if v > budget * 1e3),
        "samples_overlapped_by_host_hiccups": len(hit),
        "missed_events_overlapped_by_host_hiccups": sum(1 for lat in hit if lat is None or lat > budget),
        "clear_samples_over_2ms": len(slow),
        "clear_samples_over_2ms_within_50ms_after_a_hiccup": sum(1 for t in slow if meter.since_last(t) < 0.05),
        "host": meter.summary(),
    })
    print(json.dumps(out))


if __name__ == "__main__":
    main()
