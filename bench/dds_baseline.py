"""Baseline for bench/graph.py's latency: the round trip of a trivial rclpy ping-pong (FootSwitches out,
ValveCommand back, 200 Hz, reliable) between two processes, and of a raw UDP ping-pong, on loopback.
Tells how much of the graph's latency tail is the transport and executor rather than the nodes.
Both rclpy processes run as bench/graph.py runs the nodes (SCHED_FIFO 40, --realtime-priority 0 for
ordinary scheduling), beside bench/host_jitter.py's per-CPU hiccup meter; ``rclpy_clear`` are the round
trips that no CPU hiccup (a meter wake-up more than --hiccup-threshold-ms late, default 0.2 ms) overlapped,
``rclpy_clear_0.5ms`` the same with only the hiccups over 0.5 ms (the filter before issue 13's follow-up).
Prints one JSON line: {"rclpy": {...}, "rclpy_clear": {...}, "udp": {...}, "host": {...}} with
p50/p99/p999/max in ms."""

import argparse
import json
import os
import socket
import subprocess
import sys
import time

from host_jitter import HiccupMeter, percentile, quantile_ci  # bench/ is on sys.path: this runs as a script

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PY = os.path.join(REPO, ".venv", "bin", "python")


def stats(lat):
    lat = sorted(lat)
    lo, hi = quantile_ci(lat, 0.99)
    return dict(n=len(lat), **{f"{k}_ms": percentile(lat, q) * 1e3
                               for k, q in (("p50", 0.5), ("p99", 0.99), ("p999", 0.999), ("max", 1.0))},
                p99_ci95_ms=[lo * 1e3, hi * 1e3] if lat else None)


def rclpy_child(mode, seconds, priority):
    import gc

    if priority:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))  # before rclpy starts its threads

    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from mike_ros.msg import FootSwitches, ValveCommand

    q = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    rclpy.init()
    node = rclpy.create_node(f"dds_baseline_{mode}")
    if mode == "echo":
        pub = node.create_publisher(ValveCommand, "baseline/vc", q)
        node.create_subscription(FootSwitches, "baseline/fs", lambda m: pub.publish(ValveCommand(foot_switch_seq=m.seq)), q)
        gc.collect()
        gc.freeze()
        # rclpy.spin (SingleThreadedExecutor): rclpy's EventsExecutor spun one CPU at 95 % here at
        # SCHED_FIFO 40, starving the machine
        try:
            rclpy.spin(node)
        except Exception:
            pass
        return
    pub = node.create_publisher(FootSwitches, "baseline/fs", q)
    sent, lat, log = {}, [], []

    def on(m):
        t = sent.pop(m.foot_switch_seq, None)
        if t is not None:
            lat.append(time.monotonic() - t)
            log.append((t, lat[-1]))

    sub = node.create_subscription(ValveCommand, "baseline/vc", on, q)
    # the answer is taken straight from its subscription, waiting on it alone, as the sim node takes the
    # controller's (SimNode.take_command): the baseline is the best bare rclpy does, so the graph's
    # overhead over it is our code's, not a difference in how the two wait
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

    ws = _rclpy.WaitSet(1, 0, 0, 0, 0, 0, node.context.handle)

    def take(timeout_s):
        info = sub.handle.take_message(sub.msg_type, sub.raw)
        if info is None:
            ws.clear_entities()
            ws.add_subscription(sub.handle)
            ws.wait(int(timeout_s * 1e9))
            info = sub.handle.take_message(sub.msg_type, sub.raw)
        if info is not None:
            on(info[0])

    while pub.get_subscription_count() == 0 or node.count_publishers("baseline/vc") == 0:
        rclpy.spin_once(node, timeout_sec=0.05)
    time.sleep(0.5)
    gc.collect()
    gc.freeze()
    seq, nxt, t_end = 0, time.monotonic(), time.monotonic() + seconds
    while time.monotonic() < t_end:
        seq += 1
        sent[seq] = time.monotonic()
        pub.publish(FootSwitches(seq=seq))
        # a slot missed while the machine stalled is skipped, not sent in a burst afterwards
        nxt = max(nxt + 0.005, time.monotonic() + 0.001)
        while time.monotonic() < nxt:
            take(max(0.0, nxt - time.monotonic()))
    print(json.dumps(dict(stats(lat), lost=len(sent), log=log)))


def udp(seconds):
    srv = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    srv.bind(("127.0.0.1", 0))
    port = srv.getsockname()[1]
    child = subprocess.Popen([sys.executable, "-c", (
        "import socket,sys; s=socket.socket(socket.AF_INET, socket.SOCK_DGRAM); s.bind(('127.0.0.1', 0));"
        "print(s.getsockname()[1], flush=True)\nwhile True:\n d,a=s.recvfrom(64); s.sendto(d,a)")],
        stdout=subprocess.PIPE, text=True)
    echo_port = int(child.stdout.readline())
    lat, nxt, t_end = [], time.monotonic(), time.monotonic() + seconds
    try:
        while time.monotonic() < t_end:
            t = time.monotonic()
            srv.sendto(b"x" * 32, ("127.0.0.1", echo_port))
            srv.recvfrom(64)
            lat.append(time.monotonic() - t)
            nxt += 0.005
            time.sleep(max(0.0, nxt - time.monotonic()))
    finally:
        child.kill()
    del port
    return stats(lat)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--child", choices=["echo", "ping"])
    ap.add_argument("--realtime-priority", type=int, default=40)
    ap.add_argument("--hiccup-threshold-ms", type=float, default=0.2,
                    help="a meter wake-up later than this is a host stall (bench/host_jitter.py)")
    a = ap.parse_args()
    if a.child:
        return rclpy_child(a.child, a.seconds, a.realtime_priority)
    sys.path.insert(0, REPO)
    from mike_ros.rosenv import isolate

    env = dict(os.environ)
    lock = isolate(env)
    prio = ["--realtime-priority", str(a.realtime_priority)]
    with HiccupMeter(a.hiccup_threshold_ms) as meter:
        echo = subprocess.Popen([PY, __file__, "--child", "echo", *prio], env=env, stderr=subprocess.DEVNULL,
                                start_new_session=True)
        try:
            out = subprocess.run([PY, __file__, "--child", "ping", "--seconds", str(a.seconds), *prio], env=env,
                                 capture_output=True, text=True, timeout=a.seconds + 60).stdout
        finally:
            os.killpg(echo.pid, 9)
            lock.close()
    r = json.loads(out.strip().splitlines()[-1])
    log = r.pop("log")
    clear = [lat for t, lat in log if not meter.overlaps(t, t + lat)]
    coarse = meter.coarser(max(0.5, a.hiccup_threshold_ms))  # the filter before issue 13's follow-up
    clear_05 = [lat for t, lat in log if not coarse.overlaps(t, t + lat)]
    print(json.dumps({"rclpy": r, "rclpy_clear": stats(clear), "rclpy_clear_0.5ms": stats(clear_05),
                      "realtime_priority": a.realtime_priority,
                      "udp": udp(a.seconds), "host": meter.summary()}))


if __name__ == "__main__":
    main()
