"""Two processes exchange mike_ros messages over DDS: the generated typesupport works across processes."""

import json
import os

from conftest import PYTHON

HELPER = os.path.join(os.path.dirname(__file__), "helpers", "pubsub.py")


def test_foot_switches_and_valve_commands_cross_process(procs):
    echo = procs.start([PYTHON, HELPER, "echo"])
    assert echo.stdout.readline().strip() == "ready"
    pub = procs.start([PYTHON, HELPER, "pub", "20"])
    out, err = pub.communicate(timeout=60)
    assert pub.returncode == 0, err
    got = json.loads(out.strip().splitlines()[-1])
    assert [m["seq"] for m in got] == list(range(1, 21))
    # odd seq = inner contact -> B on, A off (the echo maps switches to valves like the control law)
    assert all(m["hip_b"] == (m["seq"] % 2 == 1) and m["hip_a"] == (m["seq"] % 2 == 0) for m in got)
    assert {m["reason"] for m in got} == {"inner contact", "outer contact"}
    out, err = procs.stop(echo)
    assert echo.returncode is not None


def test_domain_isolated():
    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert 1 <= int(os.environ["ROS_DOMAIN_ID"]) <= 100
