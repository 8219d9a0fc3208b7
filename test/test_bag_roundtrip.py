"""Write real rclpy-serialized messages with BagWriter; read them back with our BagReader and with the
independent ``rosbags`` reader; compression, splitting, filters, rosbag2-style files from elsewhere."""

import os
import sys
from pathlib import Path

import pytest
from builtin_interfaces.msg import Time
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from visualization_msgs.msg import Marker, MarkerArray

from mike_ros.bag import BagReader, BagWriter, QosProfile, message_definition
from mike_ros.errors import UserError

T0 = 1_765_000_000 * 10**9  # a 2025 epoch time in ns
N = 200  # joint states at 100 Hz -> 2 s


def joint_state(i):
    js = JointState()
    js.header.stamp = Time(sec=(T0 + i * 10**7) // 10**9, nanosec=(T0 + i * 10**7) % 10**9)
    js.header.frame_id = "base"
    js.name = ["hip", "knee_inner", "knee_outer"]
    js.position = [0.1 * i, -0.2, 0.3 + i]
    js.velocity = [1.0, 2.0, float(i)]
    js.effort = [0.0, 0.5, -0.5]  # all arrays non-empty: see test_empty_trailing_arrays_bytes
    return js


def markers(i):
    m = Marker()
    m.header.frame_id = "world"
    m.ns = "mike"
    m.id = i
    m.type = Marker.SPHERE
    m.pose.position.x = float(i)
    m.pose.orientation.w = 1.0
    m.scale.x = m.scale.y = m.scale.z = 0.1
    m.color.a = 1.0
    m.text = f"step {i}"
    return MarkerArray(markers=[m])


def write_demo(path, **kw):
    """4 topics, interleaved; returns list of (topic, msg, log, pub) in write order."""
    written = []
    with BagWriter(path, **kw) as w:
        w.add_topic("/joint_states", "sensor_msgs/msg/JointState")
        w.add_topic("/clock", "rosgraph_msgs/msg/Clock",
                    QosProfile(reliability="best_effort", depth=1))
        w.add_topic("/chatter", "std_msgs/msg/String")
        w.add_topic("/markers", "visualization_msgs/msg/MarkerArray",
                    [QosProfile(durability="transient_local", depth=1), QosProfile()])
        for i in range(N):
            t = T0 + i * 10**7
            items = [("/clock", Clock(clock=Time(sec=i // 100, nanosec=(i % 100) * 10**7))),
                     ("/joint_states", joint_state(i))]
            if i % 10 == 0:
                items.append(("/chatter", String(data=f"hello {i} \u00e9")))
            if i % 50 == 0:
                items.append(("/markers", markers(i)))
            for k, (topic, msg) in enumerate(items):
                log = t + k * 1000
                pub = log - 250_000  # sent 0.25 ms before received
                w.write(topic, serialize_message(msg), log, pub)
                written.append((topic, msg, log, pub))
        counts = w.counts
    assert counts == {"/joint_states": N, "/clock": N, "/chatter": N // 10, "/markers": N // 50}
    return written


TYPES = {"/joint_states": JointState, "/clock": Clock, "/chatter": String,
         "/markers": MarkerArray}


@pytest.mark.parametrize("compression", ["zstd", "lz4", None])
def test_round_trip_our_reader(tmp_path, compression):
    path = str(tmp_path / "run.mcap")
    written = write_demo(path, compression=compression, chunk_size=4096)
    with BagReader(path) as r:
        assert not r.warnings and not r.damaged
        assert {n: (t.type, t.count) for n, t in r.topics.items()} == {
            "/joint_states": ("sensor_msgs/msg/JointState", N),
            "/clock": ("rosgraph_msgs/msg/Clock", N),
            "/chatter": ("std_msgs/msg/String", N // 10),
            "/markers": ("visualization_msgs/msg/MarkerArray", N // 50)}
        assert r.message_count == len(written)
        assert r.start_ns == written[0][2] and r.end_ns == max(x[2] for x in written)
        assert r.topics["/clock"].qos == [QosProfile(reliability="best_effort", depth=1)]
        assert r.topics["/markers"].qos[0].durability == "transient_local"
        assert r.topics["/joint_states"].definition == message_definition(
            "sensor_msgs/msg/JointState")
        got = list(r.messages())
        assert [(m.topic, m.log_time_ns, m.publish_time_ns) for m in got] == [
            (t, log, pub) for t, _, log, pub in written]
        for m, (topic, msg, _, _) in zip(got, written):
            assert m.data == serialize_message(msg) or deserialize_message(
                m.data, TYPES[topic]) == msg
            assert m.type == r.topics[topic].type
        js = [deserialize_message(m.data, JointState) for m in got if m.topic == "/joint_states"]
        assert js[7].position.tolist() == pytest.approx([0.7, -0.2, 7.3])
        assert js[7].name == ["hip", "knee_inner", "knee_outer"]
        info = r.info()
        assert "Messages:          %d" % len(written) in info
        assert "Topic: /joint_states" in info and "sensor_msgs/msg/JointState" in info


def test_chunks_bounded_by_count_and_log_time(tmp_path):
    path = str(tmp_path / "b.mcap")
    with BagWriter(path, chunk_max_messages=7, chunk_interval_s=0.05) as w:
        w.add_topic("/chatter", "std_msgs/msg/String")
        for i in range(30):
            w.write("/chatter", serialize_message(String(data=str(i))), T0 + i)
        by_count = w.chunks_written
        for i in range(10):  # slow topic: one message per 20 ms of log time
            w.write("/chatter", serialize_message(String(data="slow")), T0 + 10**9 + i * 2 * 10**7)
    assert by_count == 4  # 30 messages, at most 7 each -> 4 closed (2 in the open one)
    with BagReader(path) as r:
        assert r.files[0].chunk_count >= 4 + 3  # 0.2 s of slow messages -> >= 3 more chunks
        assert r.message_count == 40


def test_independent_rosbags_reader(tmp_path):
    from rosbags.highlevel import AnyReader

    path = tmp_path / "run.mcap"
    written = write_demo(str(path))
    with AnyReader([path]) as r:
        assert {c.topic: c.msgtype for c in r.connections} == {
            "/joint_states": "sensor_msgs/msg/JointState", "/clock": "rosgraph_msgs/msg/Clock",
            "/chatter": "std_msgs/msg/String", "/markers": "visualization_msgs/msg/MarkerArray"}
        assert {c.topic: c.msgcount for c in r.connections} == {
            "/joint_states": N, "/clock": N, "/chatter": N // 10, "/markers": N // 50}
        assert r.message_count == len(written)
        assert r.start_time == written[0][2]
        qos = {c.topic: c.ext.offered_qos_profiles for c in r.connections}
        assert qos["/clock"][0].depth == 1 and qos["/clock"][0].reliability.name == "BEST_EFFORT"
        assert len(qos["/markers"]) == 2
        got = []
        for conn, t, raw in r.messages():
            got.append((conn.topic, t, r.deserialize(raw, conn.msgtype)))
    assert [(tp, t) for tp, t, _ in got] == [(tp, log) for tp, _, log, _ in written]
    js = [m for tp, _, m in got if tp == "/joint_states"]
    assert js[42].position.tolist() == pytest.approx([4.2, -0.2, 42.3])
    assert js[42].name == ["hip", "knee_inner", "knee_outer"] and js[42].header.frame_id == "base"
    assert js[42].header.stamp.sec == (T0 + 42 * 10**7) // 10**9
    chat = [m for tp, _, m in got if tp == "/chatter"]
    assert chat[3].data == "hello 30 \u00e9"
    clk = [m for tp, _, m in got if tp == "/clock"]
    assert clk[150].clock.sec == 1 and clk[150].clock.nanosec == 50 * 10**7
    mk = [m for tp, _, m in got if tp == "/markers"]
    assert mk[2].markers[0].id == 100 and mk[2].markers[0].text == "step 100"
    assert mk[2].markers[0].pose.position.x == 100.0


def test_type_hash_matches_rosbags_hash_of_our_schema(tmp_path):
    from rosbags.typesys import Stores, get_typestore, get_types_from_msg

    path = tmp_path / "h.mcap"
    write_demo(str(path))
    with BagReader(str(path)) as r:
        for name, t in r.topics.items():
            store = get_typestore(Stores.EMPTY)
            store.register(get_types_from_msg(t.definition, t.type))
            assert t.type_hash == store.hash_rihs01(t.type), name


def test_topic_filter_and_time_window(tmp_path):
    path = str(tmp_path / "f.mcap")
    written = write_demo(path, chunk_size=2048)
    with BagReader(path) as r:
        chat = list(r.messages(topics="/chatter"))
        assert [m.log_time_ns for m in chat] == [x[2] for x in written if x[0] == "/chatter"]
        lo, hi = T0 + 50 * 10**7, T0 + 120 * 10**7
        win = list(r.messages(topics=["/clock", "/joint_states"], start_ns=lo, end_ns=hi))
        assert [(m.topic, m.log_time_ns) for m in win] == [
            (x[0], x[2]) for x in written
            if x[0] in ("/clock", "/joint_states") and lo <= x[2] < hi]
        assert list(r.messages(topics="/missing")) == []


def test_split_by_size_and_duration(tmp_path):
    path = str(tmp_path / "s.mcap")
    written = write_demo(path, split_size_bytes=8 * 1024, chunk_size=2048)
    assert os.listdir(tmp_path) == ["s"]  # rosbag2 layout: the bag is the directory s/
    files = sorted((f for f in os.listdir(tmp_path / "s") if f.endswith(".mcap")), key=lambda f: int(f[2:-5]))
    assert len(files) >= 3 and files[0] == "s_0.mcap" and os.path.isfile(tmp_path / "s" / "metadata.yaml")
    per_file = []
    for f in files:
        with BagReader(str(tmp_path / "s" / f)) as r:  # each file complete in itself
            assert not r.warnings
            assert set(r.topics) == set(TYPES)
            per_file.append(r.message_count)
    assert sum(per_file) == len(written)
    for source in (path, str(tmp_path / "s")):  # the name given to the writer, or the bag directory
        with BagReader(source) as r:
            assert len(r.paths) == len(files)
            assert r.message_count == len(written)
            assert [(m.topic, m.log_time_ns) for m in r.messages()] == [
                (x[0], x[2]) for x in written]
    d = tmp_path / "dur"
    write_demo(str(d / "t.mcap"), split_duration_s=0.5)
    assert sorted(os.listdir(d / "t")) == ["metadata.yaml", "t_0.mcap", "t_1.mcap", "t_2.mcap", "t_3.mcap"]
    with BagReader(str(d / "t")) as r:
        assert r.message_count == len(written)


def test_file_written_by_rosbags_rosbag2_writer(tmp_path):
    """A rosbag2-layout MCAP from another implementation (schemas in chunks, its own QoS text)."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    out = tmp_path / "other"
    with Writer(out, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        c1 = w.add_connection("/joint_states", "sensor_msgs/msg/JointState", typestore=store)
        c2 = w.add_connection("/chatter", "std_msgs/msg/String", typestore=store)
        for i in range(50):
            w.write(c1, T0 + i * 100, serialize_message(joint_state(i)))
            if i % 5 == 0:
                w.write(c2, T0 + i * 100 + 1, serialize_message(String(data=f"x{i}")))
    (mcap_file,) = [p for p in out.iterdir() if p.suffix == ".mcap"]
    for source in (str(mcap_file), str(out)):
        with BagReader(source) as r:
            assert not r.warnings
            assert r.topics["/joint_states"].type == "sensor_msgs/msg/JointState"
            assert r.topics["/joint_states"].count == 50 and r.topics["/chatter"].count == 10
            msgs = list(r.messages())
            assert len(msgs) == 60
            assert all(a.log_time_ns <= b.log_time_ns for a, b in zip(msgs, msgs[1:]))
            assert deserialize_message(msgs[-1].data, JointState).position[0] == pytest.approx(4.9)


def test_writer_errors_are_user_errors(tmp_path):
    w = BagWriter(str(tmp_path / "e.mcap"))
    with pytest.raises(UserError):
        w.add_topic("/x", "nonexistent_msgs/msg/Nope")
    with pytest.raises(UserError):
        w.write("/never_added", b"\x00\x01\x00\x00", T0)
    w.add_topic("/chatter", "std_msgs/msg/String")
    with pytest.raises(UserError):
        w.add_topic("/chatter", "std_msgs/msg/Bool")
    w.close()
    with pytest.raises(UserError):
        w.write("/chatter", b"", T0)
    with pytest.raises(UserError):
        BagWriter(str(tmp_path / "e2.mcap"), compression="bz2")
    with BagReader(str(tmp_path / "e.mcap")) as r:
        assert r.message_count == 0 and r.start_ns is None and "/chatter" in r.topics


def test_empty_trailing_arrays_bytes_are_kept_exactly(tmp_path):
    """rclpy (Fast CDR) serializes a JointState whose last float64[] is empty with 8 extra bytes;
    the bag keeps the payload byte for byte (replay must be byte-identical)."""
    raw = serialize_message(JointState(name=["a"], position=[1.0]))
    path = str(tmp_path / "x.mcap")
    with BagWriter(path) as w:
        w.add_topic("/joint_states", "sensor_msgs/msg/JointState")
        w.write("/joint_states", raw, T0)
    with BagReader(path) as r:
        (m,) = list(r.messages())
    assert m.data == raw
    assert deserialize_message(m.data, JointState).position.tolist() == [1.0]


def test_header_profile_and_library(tmp_path):
    from mcap.reader import make_reader

    path = tmp_path / "h.mcap"
    write_demo(str(path))
    with open(path, "rb") as f:
        reader = make_reader(f)
        header = reader.get_header()
        summary = reader.get_summary()
        assert header.profile == "ros2" and header.library.startswith("mike_ros/")
        assert summary.statistics.message_count == 2 * N + N // 10 + N // 50
        assert len(summary.chunk_indexes) >= 1
        assert all(ci.message_index_offsets for ci in summary.chunk_indexes)
        schemas = {s.name: s for s in summary.schemas.values()}
        assert schemas["sensor_msgs/msg/JointState"].encoding == "ros2msg"
        share = os.path.join(sys.prefix, "share")

        def text(pkg, name):
            with open(os.path.join(share, pkg, "msg", name + ".msg"), "rb") as f:
                return f.read()

        sep = b"\n" + b"=" * 80 + b"\nMSG: "
        assert schemas["sensor_msgs/msg/JointState"].data == (
            text("sensor_msgs", "JointState") + sep + b"std_msgs/Header\n"
            + text("std_msgs", "Header") + sep + b"builtin_interfaces/Time\n"
            + text("builtin_interfaces", "Time"))
        for ch in summary.channels.values():
            assert ch.message_encoding == "cdr"
            assert set(ch.metadata) == {"offered_qos_profiles", "topic_type_hash"}
        n = sum(1 for _ in reader.iter_messages())
        assert n == summary.statistics.message_count
    assert Path(path).stat().st_size > 0


def test_copy_bag_strips_topics_and_keeps_bytes_times_schema_qos(tmp_path):
    from mike_ros.bag import copy_bag

    src, dst = str(tmp_path / "sim.mcap"), str(tmp_path / "hw.mcap")
    write_demo(src)
    counts = copy_bag(src, dst, topics=["/joint_states", "/markers"])
    assert counts == {"/joint_states": N, "/markers": N // 50}
    with BagReader(src) as a, BagReader(dst) as b:
        assert set(b.topics) == {"/joint_states", "/markers"}
        for name in b.topics:
            ta, tb = a.topics[name], b.topics[name]
            assert (tb.type, tb.definition, tb.qos_yaml, tb.type_hash) == (
                ta.type, ta.definition, ta.qos_yaml, ta.type_hash)
        assert list(b.messages()) == list(a.messages(topics=["/joint_states", "/markers"]))
    with pytest.raises(UserError):
        copy_bag(src, str(tmp_path / "x.mcap"), topics=["/joint_state"])
