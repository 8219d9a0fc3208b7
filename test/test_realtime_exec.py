"""Realtime mode against a stalling machine, and the real-time execution parameters of the nodes.

A virtual machine's vCPUs stop now and then (bench/host_jitter.py measures it); the simulator must not
run the walker blind through a long stall, and the nodes' SCHED_FIFO / mlockall knobs must either work
or refuse with one line."""

import json
import os
import signal
import sys
import time

import pytest

from conftest import MIKE_ROS, REPO, run, wait_for
from observe import Lines, watch

sys.path.insert(0, os.path.join(REPO, "bench"))
from host_jitter import HiccupMeter, _intersection, _union, quantile_ci  # noqa: E402


def test_machine_stall_slips_simulated_time_instead_of_running_blind(procs, tmp_path):
    """Both nodes frozen at once for 0.4 s (as a stalled VM freezes them): the sim does not integrate the
    backlog without the controller's answers but slips simulated time, and the walker keeps walking."""
    stats = tmp_path / "stall.json"
    ctl = procs.start([MIKE_ROS, "controller"])
    sim = procs.start([MIKE_ROS, "sim", "--ros-args", "-p", "stop_after_s:=8.0", "-p", f"stats_file:={stats}",
                       "-p", "wait_for_subscribers:=[sim/heel_strike]"])
    _, seen = watch(procs, "/sim/heel_strike=mike_ros/msg/HeelStrike")
    seen.wait("/sim/heel_strike 3", timeout=300)  # walking: launched and a few steps made
    for p in (sim, ctl):
        os.killpg(p.pid, signal.SIGSTOP)
    time.sleep(0.4)  # the stall itself (the fault injected), not a wait for anything
    for p in (ctl, sim):
        os.killpg(p.pid, signal.SIGCONT)
    out, err = sim.communicate(timeout=60)
    procs.stop(ctl)
    assert sim.returncode == 0, err[-2000:]
    s = json.loads(stats.read_text())
    assert s["fall"] is None, s["fall"]
    assert s["slips"] >= 1 and 0.3 < s["slipped_s"] < 2.0, (s["slips"], s["slipped_s"])
    assert "simulated time slips" in err
    # the rest of the walk stayed paced by the wall clock
    assert 0.9 < s["sim_time_s"] / (s["wall_time_s"] - s["slipped_s"]) < 1.1


@pytest.mark.parametrize("node,param,needle", [
    ("sim", "realtime_priority:=120", "realtime_priority"),
    ("controller", "realtime_priority:=-3", "realtime_priority"),
    ("controller", "realtime_priority:=fast", "realtime_priority"),
    ("sim", "lock_memory:=maybe", "lock_memory"),
])
def test_bad_realtime_parameters_refused(node, param, needle):
    r = run([MIKE_ROS, node, "--ros-args", "-p", param], timeout=60)
    assert r.returncode == 2, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and needle in lines[0] and "Traceback" not in r.stderr, r.stderr


@pytest.mark.skipif(os.geteuid() != 0, reason="SCHED_FIFO and mlockall need root here")
def test_realtime_priority_puts_every_thread_on_sched_fifo(procs):
    ctl = procs.start([MIKE_ROS, "controller", "--ros-args", "-p", "realtime_priority:=10",
                       "-p", "lock_memory:=true"])

    def locked_kb():
        status = open(f"/proc/{ctl.pid}/status").read()
        return int(status.split("VmLck:")[1].split()[0])

    # the node locks its memory once rclpy and DDS are up, after the scheduling policy is applied
    assert wait_for(lambda: ctl.poll() is not None or locked_kb() > 0, timeout=30)
    assert ctl.poll() is None, ctl.communicate()
    tids = [int(t) for t in os.listdir(f"/proc/{ctl.pid}/task")]
    assert len(tids) > 3  # rclpy and the DDS threads
    assert all(os.sched_getscheduler(t) == os.SCHED_FIFO for t in tids)
    assert all(os.sched_getparam(t).sched_priority == 10 for t in tids)
    err = Lines(ctl.stderr, "controller")
    err.wait("SCHED_FIFO priority 10, memory locked", timeout=60)  # logged right after mlockall()
    procs.stop(ctl)


def test_hiccup_meter_interval_arithmetic_and_a_real_run():
    a = {"hiccups": [[1.0, 3.0], [5.0, 8.0]]}
    b = {"hiccups": [[2.0, 6.0], [7.0, 9.0]]}
    assert _intersection([a, b]) == [[2.0, 3.0], [5.0, 6.0], [7.0, 8.0]]
    assert _union([a, b]) == [[1.0, 9.0]]
    with HiccupMeter(threshold_ms=0.5) as m:
        time.sleep(0.5)
    s = m.summary()
    assert set(s["cpus"]) == {str(c) for c in os.sched_getaffinity(0)}
    assert 0.4 < s["wall_s"] < 5.0 and 0.0 <= s["all_cpus_frozen_fraction"] <= s["some_cpu_frozen_fraction"] <= 1.0
    m.hiccups, m._starts = [[10.0, 11.0]], [10.0]
    assert m.overlaps(10.5, 12.0) and m.overlaps(9.0, 10.1) and not m.overlaps(11.5, 12.0)


def test_hiccup_meter_coarser_threshold_and_the_p99_interval():
    """bench/graph.py's clear filters (issue 13): a record taken at 0.2 ms, cut at 0.5 ms, is what a 0.5 ms meter
    would have recorded (a hiccup's length is the wake-up's lateness); the p99's interval from order statistics."""
    m = HiccupMeter(threshold_ms=0.2)
    m.per_cpu = [{"cpu": 0, "policy": "SCHED_FIFO", "start": 0.0, "end": 10.0, "threshold_s": 2e-4,
                  "hiccups": [[1.0, 1.0003], [2.0, 2.0008], [3.0, 3.0006]]},
                 {"cpu": 1, "policy": "SCHED_FIFO", "start": 0.0, "end": 10.0, "threshold_s": 2e-4,
                  "hiccups": [[2.0004, 2.0010], [4.0, 4.0004]]}]
    c = m.coarser(0.5)
    assert [r["hiccups"] for r in c.per_cpu] == [[[2.0, 2.0008], [3.0, 3.0006]], [[2.0004, 2.0010]]]
    assert c.hiccups == [[2.0, 2.0010], [3.0, 3.0006]]
    assert c.overlaps(2.0009, 2.5) and not c.overlaps(1.0, 1.5) and not c.overlaps(3.0007, 3.9)
    assert c.summary()["threshold_ms"] == 0.5
    v = list(range(1000))
    lo, hi = quantile_ci(v, 0.99)
    assert (lo, hi) == (983, 997)  # ranks 990 -/+ 1.96 sqrt(9.9)
    assert quantile_ci(list(range(200)), 0.99) == (195, 199) and quantile_ci([], 0.99) == (None, None)
