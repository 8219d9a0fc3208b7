"""Test helper: play a scripted foot-switch stream the way Mike's I/O driver would send it (wall-clock
stamps, 200 Hz, switch bounce, one dropout) on the hardware topics, and log every valve command.

Usage: hw_stream.py FOOT_TOPIC VALVE_TOPIC  -> prints one JSON line: list of received commands with
stamps relative to the start of the script."""

import json
import sys
import time

import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy

from mike_ros.msg import FootSwitches, ValveCommand

QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)

# (t, inner, outer): the raw switch state from time t on; bounce = a few fast toggles at a contact
SCRIPT = [
    (0.000, True, False),
    (0.300, True, True), (0.302, True, False), (0.304, True, True), (0.306, True, False), (0.308, True, True),
    (0.360, False, True),
    (0.900, True, True), (0.903, False, True), (0.905, True, True),
    (0.950, True, False),
    (2.600, True, True), (2.602, True, False), (2.604, True, True),
    (2.650, False, True),
]
DROPOUT = (1.5, 2.3)  # the driver sends nothing in this window
END = 3.2
RATE_HZ = 200.0


def state_at(t):
    s = SCRIPT[0][1:]
    for ts, inner, outer in SCRIPT:
        if ts <= t + 1e-12:
            s = (inner, outer)
    return s


def main(foot_topic, valve_topic):
    rclpy.init()
    node = rclpy.create_node("test_hw_driver")
    pub = node.create_publisher(FootSwitches, foot_topic, QOS)
    got = []

    def on_cmd(m):
        got.append(dict(stamp=m.header.stamp.sec + m.header.stamp.nanosec * 1e-9, recv=time.time(),
                        valves=[m.hip_a, m.hip_b, m.knee_c, m.knee_d], reason=m.reason, seq=m.foot_switch_seq))

    sub = node.create_subscription(ValveCommand, valve_topic, on_cmd, QOS)
    # both directions matched (the controller's reader is reliable: a sample it matches late is resent)
    deadline = time.monotonic() + 20
    while (pub.get_subscription_count() == 0 or sub.get_publisher_count() == 0) and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    times = sorted(set([round(i / RATE_HZ, 6) for i in range(int(END * RATE_HZ) + 1)] + [s[0] for s in SCRIPT]))
    times = [t for t in times if not (DROPOUT[0] <= t < DROPOUT[1])]
    t0 = time.time()
    seq = 0
    for t in times:
        while time.time() - t0 < t:
            rclpy.spin_once(node, timeout_sec=max(0.0, min(0.001, t - (time.time() - t0))))
        seq += 1
        inner, outer = state_at(t)
        msg = FootSwitches(inner=inner, outer=outer, seq=seq)
        ns = int(round((t0 + t) * 1e9))
        msg.header.stamp.sec, msg.header.stamp.nanosec = ns // 10**9, ns % 10**9
        pub.publish(msg)
    end = time.time() + 0.5
    while time.time() < end:
        rclpy.spin_once(node, timeout_sec=0.01)
    for g in got:
        g["stamp"] -= t0
        g["recv"] -= t0
    print(json.dumps(got), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
