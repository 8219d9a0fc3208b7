"""Test helper processes: `pubsub.py pub N` publishes N FootSwitches; `pubsub.py echo` answers each
with a ValveCommand echoing its seq; `pubsub.py sub N` waits for N ValveCommands and prints them."""

import json
import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.qos import QoSProfile, ReliabilityPolicy

from mike_ros.msg import FootSwitches, ValveCommand

QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)


def pub(n):
    node = rclpy.create_node("test_foot_switch_pub")
    pub = node.create_publisher(FootSwitches, "foot_switches", QOS)
    got = []
    node.create_subscription(ValveCommand, "valve_command", lambda m: got.append(m), QOS)
    deadline = time.monotonic() + 20
    while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    for i in range(1, n + 1):
        msg = FootSwitches(inner=bool(i % 2), outer=not bool(i % 2), seq=i)
        msg.header.stamp = node.get_clock().now().to_msg()
        pub.publish(msg)
        t_end = time.monotonic() + 5
        while len(got) < i and time.monotonic() < t_end:
            rclpy.spin_once(node, timeout_sec=0.05)
    print(json.dumps([{"seq": m.foot_switch_seq, "hip_a": m.hip_a, "hip_b": m.hip_b, "reason": m.reason}
                      for m in got]), flush=True)


def echo():
    node = rclpy.create_node("test_valve_echo")
    out = node.create_publisher(ValveCommand, "valve_command", QOS)

    def on_switch(m):
        cmd = ValveCommand(hip_a=m.outer, hip_b=m.inner, knee_c=True, knee_d=True,
                           foot_switch_seq=m.seq, reason="inner contact" if m.inner else "outer contact")
        cmd.header.stamp = m.header.stamp
        out.publish(cmd)

    node.create_subscription(FootSwitches, "foot_switches", on_switch, QOS)
    print("ready", flush=True)
    rclpy.spin(node)


if __name__ == "__main__":
    rclpy.init()
    try:
        if sys.argv[1] == "pub":
            pub(int(sys.argv[2]))
        else:
            echo()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        rclpy.try_shutdown()
