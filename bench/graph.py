"""Benchmark of the node graph: sim + controller as separate processes over DDS (loopback).

- lockstep: real-time factor (simulated / wall seconds) of a walk of --lockstep-steps steps; its round trips
  (samples) per simulated second (event-driven lockstep, README "Lockstep"; ``every_stop_*`` is the
  schedule before issue 13, counted in-process) and their wall cost; and, because a loaded machine dilutes
  every wall-clock figure, CPU-time figures: simulated seconds per CPU second of sim + controller
  (``lockstep_sim_s_per_cpu_s``) and the graph's CPU cost per round trip over the in-process rig running
  the same walk (``lockstep_overhead_cpu_ms_per_round_trip``);
- realtime: foot-switch-to-valve-command latency (p50/p99/max) over --realtime-steps steps and the number
  of missed events (contacts whose answer took longer than the sim's latency_budget_s, or never came).

Prints one JSON line. Runs in an isolated ROS domain with localhost discovery. The realtime part is
paced by the wall clock: 1000 steps of Mike take about 10 minutes (use --realtime-steps to shorten).

The realtime walk runs the nodes as a real-time deployment would (realtime_priority 40, lock_memory; see
--realtime-priority) beside bench/host_jitter.py's hiccup meter: one real-time-priority process per CPU that
records when that CPU itself was not running anything (on a VM: host preemption of the vCPU). The required
figures (latency_ms_*, missed_events) are over every sample; the ``*_clear`` figures are over the samples
that no CPU hiccup overlapped, i.e. what the graph itself costs, and ``host`` says how much the machine
stalled during the walk. In the same invocation, after the realtime walk, the bare rclpy ping-pong of
bench/dds_baseline.py runs (--baseline-seconds, same priority) and ``graph_overhead_ms_p50`` /
``graph_overhead_ms_p99_clear`` are the graph's latency minus the baseline's (p50 over all samples, p99
over the samples no hiccup overlapped, each run classified by its own hiccup meter).

A hiccup is a meter wake-up more than --hiccup-threshold-ms late (default 0.2 ms; it was 0.5 ms before,
which left the host's 0.2-0.5 ms stalls, ~2 a second per vCPU here, inside the "clear" samples, where they
made much of the p99: ``*_clear_0.5ms`` still give that filter's figures). The graph gives about one
latency sample per step, so its p99 over 200 steps is its third-largest value: ``*_ci95`` say how far the
p99s are known (order statistics), and the default 1000 steps (~1000 samples) are what a p99 needs.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time

from host_jitter import HiccupMeter, percentile, quantile_ci  # bench/ is on sys.path: this runs as a script

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MIKE_ROS = os.path.join(REPO, ".venv", "bin", "mike-ros")


# every node this bench starts is in its own process group and is stopped (SIGINT, SIGTERM, SIGKILL)
# when the walk ends, when the bench fails, exits, or gets SIGTERM/SIGHUP (mike_ros.procgroup)
sys.path.insert(0, REPO)
from mike_ros.procgroup import ProcessGroup  # noqa: E402

CHILDREN = None  # the ProcessGroup of main()


def cpu_s(pid):
    """User + system CPU time [s] a running process has used (/proc/PID/stat, clock-tick resolution)."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def started_controller(extra_ctl):
    """The controller, once it has logged that it is ready (its start-up CPU then is behind it); its
    stderr is drained from then on. Returns (process, CPU seconds used so far)."""
    ctl = CHILDREN.start([MIKE_ROS, "controller", "--ros-args", *extra_ctl], stdout=subprocess.DEVNULL,
                         stderr=subprocess.PIPE, text=True)
    seen = []
    for line in ctl.stderr:
        seen.append(line)
        if "feet-forward controller" in line:
            break
    else:
        raise SystemExit("bench/graph.py: the controller did not start: " + "".join(seen)[-500:])
    threading.Thread(target=lambda: [None for _ in ctl.stderr], daemon=True).start()
    return ctl, cpu_s(ctl.pid)


def walk(mode, steps, extra_sim=(), extra_ctl=()):
    with tempfile.TemporaryDirectory() as d:
        stats = os.path.join(d, "stats.json")
        ctl, ctl_cpu0 = started_controller(extra_ctl)
        sim = CHILDREN.start([MIKE_ROS, "sim", "--ros-args", "-p", f"time_mode:={mode}", "-p", "exit_on_fall:=true",
                              "-p", f"stop_after_steps:={steps}", "-p", f"stats_file:={stats}", *extra_sim],
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        try:
            _, err = sim.communicate(timeout=steps * 2.0 + 120)
            if sim.returncode != 0:
                raise SystemExit(f"bench/graph.py: sim failed: {err[-500:]}")
            ctl_cpu = cpu_s(ctl.pid) - ctl_cpu0  # the walk's share (and the idle wait while the sim started)
        except subprocess.TimeoutExpired:
            raise SystemExit(f"bench/graph.py: the {mode} walk of {steps} steps did not end in time") from None
        finally:
            CHILDREN.stop(sim)
            CHILDREN.stop(ctl)
        with open(stats) as f:
            out = json.load(f)
        out["controller_cpu_s"] = ctl_cpu
        return out


def in_process(steps, exchange_every_stop=False):
    """The same walk on the in-process rig (plant + controller core, no ROS): (core, CPU s, sim s)."""
    from mike_ros.control.valve_controller import ValveControllerCore
    from mike_ros.experiments.rigs import stamp_round_trip
    from mike_ros.simulation import make_plant, run_closed_loop

    plant = make_plant("mike")
    plant.reset(t=0.1)  # the sim node's launch: lifted at 0, put down launch_hold_s later
    c0 = time.process_time()
    core = run_closed_loop(plant, ValveControllerCore(), steps=steps, wire_time=stamp_round_trip,
                           exchange_every_stop=exchange_every_stop)
    return core, time.process_time() - c0, plant.t - 0.1


def baseline(seconds, priority, hiccup_threshold_ms):
    """bench/dds_baseline.py in this invocation: the bare rclpy ping-pong's JSON line."""
    r = subprocess.run([sys.executable, os.path.join(REPO, "bench", "dds_baseline.py"), "--seconds", str(seconds),
                        "--realtime-priority", str(priority), "--hiccup-threshold-ms", str(hiccup_threshold_ms)],
                       capture_output=True, text=True,
                       timeout=seconds + 180)
    if r.returncode != 0:
        raise SystemExit(f"bench/graph.py: bench/dds_baseline.py failed: {r.stderr[-500:]}")
    return json.loads(r.stdout.strip().splitlines()[-1])


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--lockstep-steps", type=int, default=300)
    ap.add_argument("--realtime-steps", type=int, default=1000)
    ap.add_argument("--realtime-priority", type=int, default=40,
                    help="the nodes' realtime_priority in the realtime walk (SCHED_FIFO; 0 = ordinary scheduling)")
    ap.add_argument("--no-lock-memory", action="store_true", help="do not mlockall() the nodes in the realtime walk")
    ap.add_argument("--baseline-seconds", type=float, default=30.0,
                    help="length of the bare rclpy ping-pong run after the realtime walk (0 = none)")
    ap.add_argument("--hiccup-threshold-ms", type=float, default=0.2,
                    help="a hiccup meter wake-up later than this is a host stall; the *_clear figures leave out "
                         "the samples such a stall overlapped (the *_clear_0.5ms ones: only stalls over 0.5 ms)")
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
        ls["inprocess"] = in_process(args.lockstep_steps)
        ls["every_stop"] = in_process(args.lockstep_steps, exchange_every_stop=True)
    rt, meter = None, None
    if args.realtime_steps:
        print(f"bench/graph.py: realtime walk of {args.realtime_steps} steps (about "
              f"{args.realtime_steps * 0.58 / 60:.0f} min) ...", file=sys.stderr)
        t0 = time.monotonic()
        with HiccupMeter(args.hiccup_threshold_ms) as meter:
            rt_params = ("-p", f"realtime_priority:={args.realtime_priority}", "-p",
                         f"lock_memory:={'false' if args.no_lock_memory else 'true'}")
            rt = walk("realtime", args.realtime_steps, extra_sim=rt_params, extra_ctl=rt_params)
        rt_wall = time.monotonic() - t0
        base = None
        if args.baseline_seconds > 0:
            print(f"bench/graph.py: bare rclpy ping-pong for {args.baseline_seconds:.0f} s (bench/dds_baseline.py) ...",
                  file=sys.stderr)
            base = baseline(args.baseline_seconds, args.realtime_priority, args.hiccup_threshold_ms)
    out = {"lockstep_real_time_factor": ls["real_time_factor"], "lockstep_steps": ls["steps"]}
    if args.lockstep_steps:
        core, ip_cpu, ip_sim = ls["inprocess"]
        every, _cpu, every_sim = ls["every_stop"]
        cpu = ls["cpu_time_s"] + ls["controller_cpu_s"]
        n = ls["samples"]
        out.update({
            "lockstep_sim_time_s": ls["sim_time_s"],
            "lockstep_wall_time_s": ls["wall_time_s"],
            "lockstep_round_trips": n,
            "lockstep_round_trips_per_sim_s": ls["samples_per_sim_s"],
            "lockstep_stops": ls["stops"],
            "lockstep_max_sample_gap_s": ls["max_sample_gap_s"],
            "every_stop_round_trips_per_sim_s": every.seq / every_sim,  # the schedule before issue 13
            "lockstep_round_trip_ms_p50": ls["round_trip_ms_p50"],
            "lockstep_round_trip_ms_mean": ls["round_trip_ms_mean"],
            "lockstep_round_trip_ms_p99": ls["round_trip_ms_p99"],
            "lockstep_sim_cpu_s": ls["cpu_time_s"],
            "lockstep_controller_cpu_s": ls["controller_cpu_s"],
            "lockstep_sim_s_per_cpu_s": ls["sim_time_s"] / cpu if cpu > 0 else None,
            "inprocess_sim_s_per_cpu_s": ip_sim / ip_cpu if ip_cpu > 0 else None,
            "inprocess_round_trips": core.seq,
            "lockstep_overhead_cpu_ms_per_round_trip":
                ((cpu - ip_cpu * ls["sim_time_s"] / ip_sim) / n * 1e3) if n and ip_sim > 0 else None,
            # the graph's heel strikes (times and sections) equal the in-process rig's, bit for bit
            "lockstep_heel_strikes_match_inprocess":
                [h["hex"] for h in ls["heel_strikes"]] == [[h.time.hex()] + [x.hex() for x in h.section]
                                                           for h in core.heel_strikes],
        })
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
    coarse = meter.coarser(max(0.5, args.hiccup_threshold_ms))  # the filter before issue 13's follow-up
    clear_05 = sorted(lat * 1e3 for t, lat, _seq in rt["latency_log"] if lat is not None and not coarse.overlaps(t, t + lat))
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
        "latency_ms_p99_clear_ci95": [round(x, 3) for x in quantile_ci(clear, 0.99)] if clear else None,
        "latency_samples_clear": len(clear),
        "latency_ms_p99_clear_0.5ms": pct(clear_05, 0.99),
        "latency_samples_clear_0.5ms": len(clear_05),
        "latency_ms_max_clear": pct(clear, 1.0),
        "missed_events_clear": sum(1 for v in clear if v > budget * 1e3),
        "samples_overlapped_by_host_hiccups": len(hit),
        "missed_events_overlapped_by_host_hiccups": sum(1 for lat in hit if lat is None or lat > budget),
        "clear_samples_over_2ms": len(slow),
        "clear_samples_over_2ms_within_50ms_after_a_hiccup": sum(1 for t in slow if meter.since_last(t) < 0.05),
        "host": meter.summary(),
    })
    if base is not None:
        b, bc = base["rclpy"], base["rclpy_clear"]
        p50, p99c = out["latency_ms_p50"], out["latency_ms_p99_clear"]
        out.update({
            "baseline_ms_p50": b["p50_ms"], "baseline_ms_p99": b["p99_ms"], "baseline_samples": b["n"],
            "baseline_ms_p50_clear": bc["p50_ms"], "baseline_ms_p99_clear": bc["p99_ms"],
            "baseline_samples_clear": bc["n"],
            "graph_overhead_ms_p50": None if p50 is None else round(p50 - b["p50_ms"], 3),
            "graph_overhead_ms_p99_clear": None if p99c is None else round(p99c - bc["p99_ms"], 3),
            # how far the p99s themselves are known (the graph's from ~1 sample per step, the baseline's
            # from 200 per second): the overhead's interval from both intervals' ends
            "graph_overhead_ms_p99_clear_ci95": None if p99c is None or not bc.get("p99_ci95_ms") else [
                round(out["latency_ms_p99_clear_ci95"][0] - bc["p99_ci95_ms"][1], 3),
                round(out["latency_ms_p99_clear_ci95"][1] - bc["p99_ci95_ms"][0], 3)],
            "graph_overhead_ms_p99_clear_0.5ms": None if not clear_05 or "rclpy_clear_0.5ms" not in base else round(
                out["latency_ms_p99_clear_0.5ms"] - base["rclpy_clear_0.5ms"]["p99_ms"], 3),
            "baseline_host": base["host"],
        })
    print(json.dumps(out))


if __name__ == "__main__":
    main()
