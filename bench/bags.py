#!/usr/bin/env python3
"""Bag throughput (JSON on stdout): BagWriter and BagReader messages per second, and the recorder's
messages per second without loss.

Payload: a serialized sensor_msgs/JointState with 6 joints (what the simulator publishes), plus one
std_msgs/String every 10 messages. Payloads are serialized once with rclpy when available (else a
fixed CDR-sized byte string), so the numbers measure the bag code, not serialization.

Recorder (``recorder_msgs_per_s_without_loss``): two processes over DDS on a private ROS_DOMAIN_ID
with localhost discovery -- ``mike-ros record --topics ...`` and a publisher that blasts the JointState, raw,
for ``--seconds`` at each rate of ``--rates`` in turn, each rate on its own topic (reliable, keep-last
1000, the recorder adopts reliable). Lost = sent - written to the bag. The figure is the largest
achieved publish rate up to which no trial lost anything (``recorder_highest_lossless_trial_hz``: the
largest lossless one, even above a lossy one; on a shared machine a stall of the recorder for more
than its queue's worth of messages loses some, so the numbers vary from run to run).
Usage: bench/bags.py [--messages N] [--dir DIR] [--rates HZ ...] [--seconds S] [--queue-depth N]
       [--no-recorder]
"""

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from mike_ros.bag import BagReader, BagWriter  # noqa: E402


def payloads():
    try:
        from rclpy.serialization import serialize_message
        from sensor_msgs.msg import JointState
        from std_msgs.msg import String

        js = JointState(name=[f"j{i}" for i in range(6)], position=[0.1] * 6,
                        velocity=[0.2] * 6, effort=[0.0] * 6)
        return serialize_message(js), serialize_message(String(data="heel strike")), "rclpy"
    except ImportError:
        return bytes(200), bytes(20), "synthetic"


def bench_write(path, n, compression, js, s):
    t = time.perf_counter()
    with BagWriter(path, compression=compression) as w:
        w.add_topic("/joint_states", "sensor_msgs/msg/JointState")
        w.add_topic("/events", "std_msgs/msg/String")
        t0 = 1_765_000_000 * 10**9
        for i in range(n):
            log = t0 + i * 10**6
            w.write("/joint_states", js, log, log - 1000)
            if i % 10 == 0:
                w.write("/events", s, log + 1)
        total = w.message_count
    dt = time.perf_counter() - t
    return total, dt, os.path.getsize(path)


def bench_read(path, **kw):
    t = time.perf_counter()
    with BagReader(path) as r:
        n = sum(1 for _ in r.messages(**kw))
    return n, time.perf_counter() - t


def _claim_domain():
    """A ROS_DOMAIN_ID no test session or other bench holds (same flock files as test/conftest.py)."""
    from mike_ros.rosenv import claim_domain

    return claim_domain()


def publisher_child(rates, seconds):
    """Child process: one raw JointState publisher per rate; blast each in turn; JSON of what was sent."""
    import rclpy
    from rclpy.duration import Duration
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    js, _, _ = payloads()
    rclpy.init()
    node = rclpy.create_node("bench_blaster")
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    pubs = [node.create_publisher(JointState, f"/bench/rate_{int(r)}", qos) for r in rates]
    deadline = time.monotonic() + 30
    while not all(p.get_subscription_count() for p in pubs) and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(0.5)
    trials = []
    for rate, pub in zip(rates, pubs):
        n_total = int(rate * seconds)
        t0 = time.monotonic()
        sent = 0
        while sent < n_total:
            due = min(n_total, int((time.monotonic() - t0) * rate) + 1)
            while sent < due:
                pub.publish(js)
                sent += 1
            if sent < n_total:
                time.sleep(0.0005)
        dt = time.monotonic() - t0
        pub.wait_for_all_acked(Duration(seconds=10))
        trials.append({"topic": f"/bench/rate_{int(rate)}", "target_hz": rate, "sent": sent,
                       "achieved_hz": round(sent / dt)})
        time.sleep(0.3)
    print(json.dumps(trials), flush=True)
    rclpy.try_shutdown()


def bench_recorder(directory, rates, seconds, queue_depth=None):
    domain, lock = _claim_domain()
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
    env.pop("ROS_LOCALHOST_ONLY", None)
    bag = os.path.join(directory, "recorder.mcap")
    extra = [] if queue_depth is None else ["--queue-depth", str(queue_depth)]
    topics = [f"/bench/rate_{int(r)}" for r in rates]
    rec = subprocess.Popen([sys.executable, "-m", "mike_ros.cli", "record", "-q", "-o", bag, *extra,
                            "--topics", *topics],
                           env=env, stderr=subprocess.PIPE, text=True, start_new_session=True)
    pub = subprocess.Popen([sys.executable, os.path.abspath(__file__), "--publisher-child",
                            "--rates", *map(str, rates), "--seconds", str(seconds)],
                           env=env, stdout=subprocess.PIPE, text=True, start_new_session=True)
    try:
        out, _ = pub.communicate(timeout=120 + len(rates) * seconds * 3)
        trials = json.loads(out.strip().splitlines()[-1])
        time.sleep(0.5)
        os.killpg(rec.pid, signal.SIGINT)
        _, err = rec.communicate(timeout=60)
    finally:
        for p in (pub, rec):
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()
        lock.close()
    with BagReader(bag) as r:
        counts = {t: info.count for t, info in r.topics.items()}
    best = highest = 0
    clean = True
    for t in sorted(trials, key=lambda t: t["target_hz"]):
        t["recorded"] = counts.get(t["topic"], 0)
        t["lost"] = t["sent"] - t["recorded"]
        clean = clean and t["lost"] == 0
        if clean:
            best = t["achieved_hz"]
        if t["lost"] == 0:
            highest = max(highest, t["achieved_hz"])
    return {"recorder_msgs_per_s_without_loss": best, "recorder_highest_lossless_trial_hz": highest,
            "recorder_trials": trials,
            "recorder_queue_depth": queue_depth or "default (1000)",
            "recorder_seconds_per_rate": seconds, "recorder_exit_code": rec.returncode,
            "recorder_summary": err.strip().splitlines()[-1] if err.strip() else ""}


def bench_analyze(directory, steps=200):
    """``analyze_s_per_hour_walking``: wall seconds ``mike-ros analyze`` (the bag analysis, truth and
    hardware-only paths) takes per hour of recorded walking. The bag: an in-process closed-loop walk of
    Mike at 0.55 MPa (test/helpers/walk_bag.py: foot_switches, valve_command, joint_states,
    sim/heel_strike, as the sim node publishes them), ``steps`` steps (~0.55 s each)."""
    sys.path.insert(0, os.path.join(ROOT, "test", "helpers"))
    from walk_bag import write_walk_bag

    from mike_ros.analysis.bag_analysis import analyze_bags

    path = os.path.join(directory, "walk_0.550MPa.mcap")
    core = write_walk_bag(path, 0.55, steps=steps)
    walked_s = core.heel_strikes[-1].time - core.heel_strikes[0].time
    res = {}
    for prefer in ("truth", "hardware"):
        t = time.perf_counter()
        r, _ = analyze_bags([path], prefer=prefer)
        dt = time.perf_counter() - t
        assert r["fits"] and "fixed_point" in r["fits"][0]
        res[prefer] = dt * 3600.0 / walked_s
    return {"analyze_s_per_hour_walking": round(max(res.values()), 3),
            "analyze_s_per_hour_walking_detail": {"truth_topics": round(res["truth"], 3),
                                                  "hardware_topics_only": round(res["hardware"], 3),
                                                  "recorded_walking_s": round(walked_s, 1), "steps": steps,
                                                  "bag_mib": round(os.path.getsize(path) / 2**20, 3)}}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--messages", type=int, default=100_000)
    ap.add_argument("--dir", default=None)
    ap.add_argument("--rates", type=float, nargs="+", default=[1000, 2000, 4000, 8000, 12000, 16000, 24000, 32000])
    ap.add_argument("--seconds", type=float, default=3.0)
    ap.add_argument("--queue-depth", type=int, default=None, help="recorder --queue-depth (default: its own)")
    ap.add_argument("--no-recorder", action="store_true", help="skip the two-process recorder measurement")
    ap.add_argument("--publisher-child", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.publisher_child:
        return publisher_child(a.rates, a.seconds)
    js, s, source = payloads()
    out = {"payload": source, "joint_state_bytes": len(js), "results": {}}
    with tempfile.TemporaryDirectory(dir=a.dir) as d:
        for comp in ("zstd", "lz4", None):
            path = os.path.join(d, f"b_{comp}.mcap")
            n, wdt, size = bench_write(path, a.messages, comp, js, s)
            rn, rdt = bench_read(path)
            fn, fdt = bench_read(path, topics="/events")
            out["results"][comp or "none"] = {
                "messages": n,
                "writer_msgs_per_s": round(n / wdt),
                "reader_msgs_per_s": round(rn / rdt),
                "reader_one_topic_msgs_per_s": round(fn / fdt),
                "bytes_per_message": round(size / n, 1),
                "file_mib": round(size / 2**20, 2),
            }
            assert rn == n
        if not a.no_recorder:
            out.update(bench_recorder(d, a.rates, a.seconds, a.queue_depth))
        out.update(bench_analyze(d))
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
