"""rosbag2's bag layout (issue 12 item 7): a split bag is a directory with ``metadata.yaml`` as rosbag2
Jazzy writes and reads it (rosbag2_storage ``yaml.hpp``, ``metadata_io.cpp``, version 9), and every file
carries rosbag2_storage_mcap's ``rosbag2`` metadata record with the ROS distro. Checked against the keys
and types that rosbag2's decoder requires, and with the independent ``rosbags`` reader."""

import os

import yaml
from rclpy.serialization import serialize_message
from std_msgs.msg import String

from mike_ros.bag import BagReader, BagWriter, QosProfile

T0 = 1_765_000_000 * 10**9
QOS_KEYS = ["history", "depth", "reliability", "durability", "deadline", "lifespan", "liveliness",
            "liveliness_lease_duration", "avoid_ros_namespace_conventions"]


def write(path, n=300, **kw):
    with BagWriter(path, chunk_max_messages=20, **kw) as w:
        w.add_topic("/chatter", "std_msgs/msg/String", QosProfile(reliability="best_effort", depth=5))
        w.add_topic("/other", "std_msgs/msg/String")
        for i in range(n):
            w.write("/chatter" if i % 3 else "/other", serialize_message(String(data=f"m{i}" * 20)),
                    T0 + i * 10**7)
        return w


def check_bag_metadata(md, files_dir=None):
    """The map rosbag2 Jazzy's convert<BagMetadata>::decode reads (every key it requires, with its type)."""
    assert md["version"] == 9 and md["storage_identifier"] == "mcap"
    assert isinstance(md["duration"]["nanoseconds"], int)
    assert isinstance(md["starting_time"]["nanoseconds_since_epoch"], int)
    assert isinstance(md["message_count"], int)
    for t in md["topics_with_message_count"]:
        tm = t["topic_metadata"]
        assert set(tm) == {"name", "type", "serialization_format", "offered_qos_profiles",
                           "type_description_hash"}
        assert tm["serialization_format"] == "cdr" and tm["type_description_hash"].startswith("RIHS01_")
        assert isinstance(tm["offered_qos_profiles"], list)  # version 9: a sequence of maps, policy strings
        for q in tm["offered_qos_profiles"]:
            assert list(q) == QOS_KEYS and isinstance(q["history"], str) and set(q["deadline"]) == {"sec", "nsec"}
        assert isinstance(t["message_count"], int)
    assert md["compression_format"] == "" and md["compression_mode"] == ""
    assert md["relative_file_paths"] == [f["path"] for f in md["files"]]
    for f in md["files"]:
        assert set(f) == {"path", "starting_time", "duration", "message_count"}
        assert "/" not in f["path"]
        if files_dir:
            assert os.path.isfile(os.path.join(files_dir, f["path"]))
    assert sum(f["message_count"] for f in md["files"]) == md["message_count"] == \
        sum(t["message_count"] for t in md["topics_with_message_count"])
    assert isinstance(md["custom_data"], dict) and md["ros_distro"] == "jazzy"


def test_split_bag_is_a_rosbag2_directory_with_metadata_yaml(tmp_path):
    w = write(str(tmp_path / "run.mcap"), split_size_bytes=4096)
    d = tmp_path / "run"
    assert w.directory == str(d) and len(w.paths) >= 3
    with open(d / "metadata.yaml") as f:
        md = yaml.safe_load(f)["rosbag2_bagfile_information"]
    check_bag_metadata(md, str(d))
    assert md["relative_file_paths"] == [f"run_{i}.mcap" for i in range(len(w.paths))]
    assert md["message_count"] == 300
    assert {t["topic_metadata"]["name"]: t["message_count"] for t in md["topics_with_message_count"]} == \
        {"/chatter": 200, "/other": 100}
    chatter = next(t for t in md["topics_with_message_count"] if t["topic_metadata"]["name"] == "/chatter")
    assert chatter["topic_metadata"]["offered_qos_profiles"][0]["reliability"] == "best_effort"
    assert md["starting_time"]["nanoseconds_since_epoch"] == T0
    assert md["duration"]["nanoseconds"] == 299 * 10**7
    for f in md["files"]:  # each file's entry agrees with the file itself
        with BagReader(str(d / f["path"])) as r:
            assert not r.warnings and r.ros_distro == "jazzy"
            assert (r.message_count, r.start_ns, r.duration_ns) == (
                f["message_count"], f["starting_time"]["nanoseconds_since_epoch"], f["duration"]["nanoseconds"])
    with BagReader(str(d)) as r:
        assert r.message_count == 300 and len(r.paths) == len(w.paths)


def test_rosbags_reads_the_directory(tmp_path):
    from rosbags.rosbag2 import Reader

    write(str(tmp_path / "run.mcap"), split_duration_s=0.7)
    d = tmp_path / "run"
    with Reader(d) as rb, BagReader(str(d)) as ours:
        assert rb.message_count == ours.message_count == 300
        assert rb.ros_distro == "jazzy"
        assert {c.topic: c.msgcount for c in rb.connections} == {"/chatter": 200, "/other": 100}
        theirs = [(c.topic, t, bytes(raw)) for c, t, raw in rb.messages()]
        assert theirs == [(m.topic, m.log_time_ns, m.data) for m in ours.messages()]
        assert len(ours.paths) >= 3  # 3 s of log time in 0.7 s files


def test_metadata_yaml_lists_closed_files_while_recording(tmp_path):
    w = BagWriter(str(tmp_path / "live.mcap"), split_size_bytes=2048, chunk_max_messages=5)
    w.add_topic("/chatter", "std_msgs/msg/String")
    i = 0
    while len(w.paths) < 3:
        w.write("/chatter", serialize_message(String(data="x" * 100)), T0 + i)
        i += 1
    with open(tmp_path / "live" / "metadata.yaml") as f:
        md = yaml.safe_load(f)["rosbag2_bagfile_information"]
    # the two closed files and the one open (its count so far); a crash now leaves a readable listing
    assert md["relative_file_paths"][:2] == ["live_0.mcap", "live_1.mcap"]
    w.close()
    with open(tmp_path / "live" / "metadata.yaml") as f:
        md = yaml.safe_load(f)["rosbag2_bagfile_information"]
    assert len(md["files"]) == 3 and md["message_count"] == i


def test_single_file_carries_rosbag2_metadata_record_with_distro(tmp_path):
    from mcap.reader import make_reader

    path = str(tmp_path / "one.mcap")
    write(path)
    with open(path, "rb") as f:
        reader = make_reader(f)
        assert [m.name for m in reader.get_summary().metadata_indexes] == ["rosbag2"]  # indexed: rosbag2 reads it so
        (rec,) = list(reader.iter_metadata())
    md = yaml.safe_load(rec.metadata["serialized_metadata"])
    check_bag_metadata(md)
    assert md["relative_file_paths"] == ["one.mcap"] and md["message_count"] == 300
    with BagReader(path) as r:
        assert r.ros_distro == "jazzy" and "ROS Distro:        jazzy" in r.info()
