#!/usr/bin/env python3
"""Bag core throughput (JSON on stdout): BagWriter and BagReader messages per second.

Payload: a serialized sensor_msgs/JointState with 6 joints (what the simulator publishes), plus one
std_msgs/String every 10 messages. Payloads are serialized once with rclpy when available (else a
fixed CDR-sized byte string), so the numbers measure the bag code, not serialization.
Usage: bench/bags.py [--messages N] [--dir DIR]
"""

import argparse
import json
import os
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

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


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--messages", type=int, default=100_000)
    ap.add_argument("--dir", default=None)
    a = ap.parse_args()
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
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
