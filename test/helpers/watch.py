"""Test helper: ``watch.py TOPIC=pkg/msg/Type ...`` subscribes (reliable, depth 1000) and prints ``ready``
once its subscriptions exist, then one line ``<topic> <n>`` per message (n = how many so far on that
topic): the observed events graph tests wait for instead of sleeping."""

import importlib
import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.qos import QoSProfile, ReliabilityPolicy


def main(specs):
    node = rclpy.create_node("test_watch")
    counts = {}
    for spec in specs:
        topic, type_name = spec.split("=")
        pkg, ns, name = type_name.split("/")
        cls = getattr(importlib.import_module(f"{pkg}.{ns}"), name)
        counts[topic] = 0

        def cb(msg, topic=topic):
            counts[topic] += 1
            print(f"{topic} {counts[topic]}", flush=True)

        node.create_subscription(cls, topic, cb, QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    print("ready", flush=True)
    rclpy.spin(node)


if __name__ == "__main__":
    rclpy.init()
    try:
        main(sys.argv[1:])
    except (KeyboardInterrupt, ExternalShutdownException, BrokenPipeError):
        pass
    finally:
        rclpy.try_shutdown()
