"""Test helper processes for the record/replay tests.

``recplay.py pub --count N --rate HZ [--extra] [--ns /PREFIX]``: publishes an interleaved stream -- /foot_switches
(mike_ros/FootSwitches, reliable, volatile), /joint_states (sensor_msgs/JointState, reliable, volatile) every
cycle and /valve_command (mike_ros/ValveCommand, reliable, transient_local, depth 5) every 5th cycle --
once every publisher has a subscriber. ``--extra`` adds /odd (std_srvs/srv/SetBool_Event: a type with no
.msg file), /chatter_be (std_msgs/String, best effort) and the hidden /_hidden/chatter. Prints
``publishing`` when it starts, then one JSON line: ``{"sent": [[topic, hex, t_ns], ...]}``; with ``--hold``
it then keeps its publishers until its stdin is closed. ``--ns``
prefixes every topic name (tests use a per-session prefix: people run the simulator by hand in the
same ROS domains, and it publishes /foot_switches and /joint_states too).

``recplay.py sub TOPIC=TYPE ... [--expect N] [--quiet S] [--timeout S]``: raw subscriptions (reliable;
.../clock best effort); prints ``ready``, then after N messages (not counting .../clock) and S s of quiet
(default 0.5), or the timeout, one JSON line ``{"got": [[topic, hex, source_ns, received_ns], ...]}``.
"""

import argparse
import json
import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message

RELIABLE = QoSProfile(depth=200, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(depth=5, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
BEST_EFFORT = QoSProfile(depth=50, reliability=ReliabilityPolicy.BEST_EFFORT)


def pub(a):
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String

    from mike_ros.msg import FootSwitches, ValveCommand

    node = rclpy.create_node("test_recplay_pub")
    ns = a.ns
    pubs = {"/foot_switches": node.create_publisher(FootSwitches, ns + "/foot_switches", RELIABLE),
            "/joint_states": node.create_publisher(JointState, ns + "/joint_states", RELIABLE),
            "/valve_command": node.create_publisher(ValveCommand, ns + "/valve_command", LATCHED)}
    if a.extra:
        from std_srvs.srv import SetBool

        pubs["/odd"] = node.create_publisher(SetBool.Event, ns + "/odd", RELIABLE)
        pubs["/chatter_be"] = node.create_publisher(String, ns + "/chatter_be", BEST_EFFORT)
        pubs["/_hidden/chatter"] = node.create_publisher(String, ns + "/_hidden/chatter", RELIABLE)
    # a recorder subscribes once it has discovered these publishers, so its readers match them as they
    # are created: once every watched publisher has matched a subscription, nothing sent is missed
    watched = [p for t, p in pubs.items() if t in ("/foot_switches", "/joint_states", "/valve_command", "/chatter_be")]
    deadline = time.monotonic() + 30
    while not all(p.get_subscription_count() for p in watched) and time.monotonic() < deadline:
        time.sleep(0.05)
    print("publishing", flush=True)
    sent = []

    def send(topic, msg):
        data = serialize_message(msg)
        t = time.time_ns()
        pubs[topic].publish(data)
        sent.append([ns + topic, data.hex(), t])

    period = 1.0 / a.rate
    t0 = time.monotonic()
    for i in range(a.count):
        while time.monotonic() < t0 + i * period:
            time.sleep(0.0005)
        now = node.get_clock().now().to_msg()
        fs = FootSwitches(inner=bool(i % 2), outer=not i % 2, seq=i + 1)
        fs.header.stamp = now
        send("/foot_switches", fs)
        js = JointState(name=["hip", "knee_inner", "knee_outer"], position=[0.01 * i, -0.2, 0.3],
                        velocity=[1.0, float(i), 0.0], effort=[0.5, 0.0, -0.5])
        js.header.stamp = now
        js.header.frame_id = "mike"
        send("/joint_states", js)
        if i % 5 == 0:
            vc = ValveCommand(hip_a=bool(i % 2), hip_b=not i % 2, knee_c=True, knee_d=False,
                              foot_switch_seq=i + 1, reason=f"cycle {i}")
            vc.header.stamp = now
            send("/valve_command", vc)
        if a.extra and i % 10 == 0:
            send("/odd", SetBool.Event())
            send("/chatter_be", String(data=f"be {i}"))
            send("/_hidden/chatter", String(data=f"hidden {i}"))
    for p in pubs.values():
        p.wait_for_all_acked(rclpy.duration.Duration(seconds=3))
    print(json.dumps({"sent": sent}), flush=True)
    if a.hold:
        sys.stdin.read()  # keep the publishers until the test closes our stdin


def sub(a):
    import importlib

    node = rclpy.create_node("test_recplay_sub")
    got = []
    last = [time.monotonic()]
    for spec in a.topics:
        topic, type_name = spec.split("=")
        pkg, ns, name = type_name.split("/")
        cls = getattr(importlib.import_module(f"{pkg}.{ns}"), name)
        qos = BEST_EFFORT if topic.endswith("/clock") else QoSProfile(depth=1000,
                                                                        reliability=ReliabilityPolicy.RELIABLE)

        def cb(data, info, topic=topic):
            got.append([topic, data.hex(), info["source_timestamp"], info["received_timestamp"]])
            last[0] = time.monotonic()

        node.create_subscription(cls, topic, cb, qos, raw=True)
    print("ready", flush=True)
    deadline = time.monotonic() + a.timeout
    while time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
        n = sum(1 for g in got if not g[0].endswith("/clock"))
        if a.expect and n >= a.expect and time.monotonic() - last[0] >= a.quiet:
            break
    print(json.dumps({"got": got}), flush=True)


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    sp = ap.add_subparsers(dest="mode", required=True)
    p = sp.add_parser("pub")
    p.add_argument("--count", type=int, default=50)
    p.add_argument("--rate", type=float, default=100.0)
    p.add_argument("--extra", action="store_true")
    p.add_argument("--hold", action="store_true", help="after sending, keep the publishers until stdin closes")
    p.add_argument("--ns", default="", help="prefix of every topic name, e.g. /rr123")
    s = sp.add_parser("sub")
    s.add_argument("topics", nargs="+")
    s.add_argument("--expect", type=int, default=0)
    s.add_argument("--timeout", type=float, default=20.0)
    s.add_argument("--quiet", type=float, default=0.5, help="seconds without messages after --expect is reached")
    a = ap.parse_args()
    rclpy.init()
    try:
        pub(a) if a.mode == "pub" else sub(a)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        rclpy.try_shutdown()
