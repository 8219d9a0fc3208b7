"""Schema text (rosbag2 ros2msg layout) and QoS metadata (rosbag2 Jazzy YAML) of mike_ros.bag."""

import os
import sys

import pytest
import yaml

from mike_ros.bag import DefinitionLibrary, QosProfile, message_definition
from mike_ros.bag.qos import (
    DURATION_INFINITE_NS,
    as_profiles,
    dump_offered_qos_profiles,
    parse_offered_qos_profiles,
)
from mike_ros.bag.schema import parse_dependencies
from mike_ros.errors import UserError

SEP = "=" * 80
SHARE = os.path.join(sys.prefix, "share")


def msg_file(pkg, name):
    with open(os.path.join(SHARE, pkg, "msg", name + ".msg"), "rb") as f:
        return f.read().decode("utf-8")


def test_joint_state_schema_is_byte_identical_to_rosbag2():
    # rosbag2: the type's text, then per dependency "\n" + 80 '=' + "\nMSG: <as written>\n" + text.
    expected = (msg_file("sensor_msgs", "JointState")
                + "\n" + SEP + "\nMSG: std_msgs/Header\n" + msg_file("std_msgs", "Header")
                + "\n" + SEP + "\nMSG: builtin_interfaces/Time\n"
                + msg_file("builtin_interfaces", "Time"))
    got = message_definition("sensor_msgs/msg/JointState")
    assert got.encode() == expected.encode()
    assert message_definition("sensor_msgs/JointState") == got  # short form accepted


def test_nested_dependencies_depth_first_sorted_deduplicated():
    text = message_definition("visualization_msgs/msg/MarkerArray")
    names = [line[5:] for line in text.split("\n") if line.startswith("MSG: ")]
    # Marker's deps in sorted order, each expanded depth first where first seen:
    # Pose -> Quaternion (Point already seen); CompressedImage -> std_msgs/Header -> Time.
    assert names == [
        "visualization_msgs/Marker", "builtin_interfaces/Duration", "geometry_msgs/Point",
        "geometry_msgs/Pose", "geometry_msgs/Quaternion", "geometry_msgs/Vector3",
        "sensor_msgs/CompressedImage", "std_msgs/Header", "builtin_interfaces/Time",
        "std_msgs/ColorRGBA", "visualization_msgs/MeshFile", "visualization_msgs/UVCoordinate",
    ]
    assert text.count("\n" + SEP + "\n") == len(names)
    assert text.startswith(msg_file("visualization_msgs", "MarkerArray"))


def test_schema_parses_with_independent_rosbags_parser():
    from rosbags.typesys import get_types_from_msg

    types = get_types_from_msg(message_definition("visualization_msgs/msg/MarkerArray"),
                               "visualization_msgs/msg/MarkerArray")
    for t in ("visualization_msgs/msg/Marker", "geometry_msgs/msg/Quaternion",
              "builtin_interfaces/msg/Time", "sensor_msgs/msg/CompressedImage"):
        assert t in types


def test_primitives_arrays_bounded_constants_comments_and_header_shorthand(tmp_path):
    d = tmp_path / "demo_msgs"
    d.mkdir()
    (d / "Thing.msg").write_bytes(
        b"# comment with std_msgs/Fake words\n"
        b"Header header   # shorthand for std_msgs/Header\n"
        b"uint8 MODE_A=1\n"
        b"string NAME=\"x y\"\n"
        b"string<=10 label\n"
        b"wstring wide\n"
        b"float64[3] fixed\n"
        b"int32[<=5] bounded\n"
        b"Part[] parts\n"
        b"  builtin_interfaces/Duration  dt\n"
        b"geometry_msgs/Point[] points\n")
    (d / "Part.msg").write_bytes(b"builtin_interfaces/Time t\nbyte b\nchar c\nbool ok\n")
    lib = DefinitionLibrary(extra_dirs={"demo_msgs": str(d)})
    text = lib.full_text("demo_msgs/msg/Thing")
    names = [line[5:] for line in text.split("\n") if line.startswith("MSG: ")]
    assert names == ["builtin_interfaces/Duration", "demo_msgs/Part", "builtin_interfaces/Time",
                     "geometry_msgs/Point", "std_msgs/Header"]
    assert text.startswith((d / "Thing.msg").read_text())
    assert parse_dependencies("uint8 X=1\n# a/B c\nstring<=3 s\n", "p") == []


def test_unknown_type_is_one_line_user_error():
    with pytest.raises(UserError) as e:
        message_definition("nonexistent_msgs/msg/Nope")
    assert "\n" not in str(e.value) and "nonexistent_msgs/msg/Nope" in str(e.value)
    with pytest.raises(UserError):
        message_definition("not a type")
    with pytest.raises(UserError) as e:  # dependency missing
        DefinitionLibrary(extra_dirs={}).full_text("std_msgs/msg/Nope")
    assert "\n" not in str(e.value)


def test_type_hash_from_installed_json():
    lib = DefinitionLibrary()
    h = lib.type_hash("sensor_msgs/msg/JointState")
    assert h.startswith("RIHS01_") and len(h) == 7 + 64


# ---------------------------------------------------------------------------------------- QoS
ROSBAG2_DEFAULT = """- history: keep_last
  depth: 10
  reliability: reliable
  durability: volatile
  deadline:
    sec: 0
    nsec: 0
  lifespan:
    sec: 0
    nsec: 0
  liveliness: automatic
  liveliness_lease_duration:
    sec: 0
    nsec: 0
  avoid_ros_namespace_conventions: false"""


def test_qos_yaml_matches_rosbag2_layout():
    assert dump_offered_qos_profiles([QosProfile()]) == ROSBAG2_DEFAULT
    assert dump_offered_qos_profiles([]) == "[]"
    text = dump_offered_qos_profiles([
        QosProfile(reliability="best_effort", depth=1, deadline_ns=DURATION_INFINITE_NS),
        QosProfile(durability="transient_local", history="keep_all")])
    data = yaml.safe_load(text)
    assert len(data) == 2
    keys = ["history", "depth", "reliability", "durability", "deadline", "lifespan", "liveliness",
            "liveliness_lease_duration", "avoid_ros_namespace_conventions"]
    assert all(list(m) == keys for m in data)
    assert data[0]["deadline"] == {"sec": 9223372036, "nsec": 854775807}
    assert data[1]["durability"] == "transient_local" and data[1]["history"] == "keep_all"


def test_qos_round_trip_old_integer_format_and_rosbags():
    profiles = [QosProfile(reliability="best_effort", liveliness="manual_by_topic", depth=3,
                           lifespan_ns=1_500_000_000, avoid_ros_namespace_conventions=True)]
    assert parse_offered_qos_profiles(dump_offered_qos_profiles(profiles)) == profiles
    old = ("- history: 1\n  depth: 5\n  reliability: 2\n  durability: 1\n"
           "  deadline: {sec: 2147483647, nsec: 4294967295}\n  lifespan: {sec: 0, nsec: 0}\n"
           "  liveliness: 1\n  liveliness_lease_duration: {sec: 0, nsec: 0}\n"
           "  avoid_ros_namespace_conventions: false\n")
    (p,) = parse_offered_qos_profiles(old)
    assert (p.reliability, p.durability, p.deadline_ns) == (
        "best_effort", "transient_local", DURATION_INFINITE_NS)
    from rosbags.rosbag2.metadata import parse_qos  # independent parser

    (q,) = parse_qos(dump_offered_qos_profiles(profiles))
    assert q.depth == 3 and q.lifespan.sec == 1 and q.lifespan.nsec == 500_000_000
    assert q.reliability.name.lower() == "best_effort"


def test_qos_from_rclpy_profile_without_importing_rclpy_in_module():
    from rclpy.duration import Duration
    from rclpy.qos import DurabilityPolicy, QoSProfile, qos_profile_sensor_data

    q = QosProfile.from_profile(qos_profile_sensor_data)
    assert (q.reliability, q.depth, q.history) == ("best_effort", 5, "keep_last")
    latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                         deadline=Duration(seconds=2))
    (q,) = as_profiles(latched)
    assert q.durability == "transient_local" and q.deadline_ns == 2 * 10**9
    with pytest.raises(UserError):
        QosProfile(reliability="sometimes")
    import subprocess

    code = "import sys, mike_ros.bag; print('rclpy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                         env={**os.environ, "PYTHONPATH": os.path.dirname(os.path.dirname(
                             os.path.abspath(__file__)))})
    assert out.stdout.strip() == "False", out.stderr
