"""`record` and `replay` as separate processes over DDS (isolated domain, localhost discovery).

A publisher process streams FootSwitches, ValveCommand (transient_local) and sensor_msgs/JointState; the
recorder process records them and is stopped with SIGINT; the bag is checked with our reader and with the
independent ``rosbags`` reader; then ``replay`` plays it into a subscriber process that receives raw bytes.
Also: SIGKILL mid-run, ``--all`` with an unknown type / hidden / best-effort topic, damaged and foreign bags.
"""

import json
import os
import signal
import subprocess
import warnings
from types import SimpleNamespace

import pytest
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from conftest import PYTHON, REPO, Procs, run, wait_for
from observe import Lines
from mike_ros.bag import BagReader, BagWriter, message_definition
from mike_ros.msg import FootSwitches, ValveCommand

HELPER = os.path.join(os.path.dirname(__file__), "helpers", "recplay.py")
CLI = [PYTHON, "-m", "mike_ros.cli"]
ENV = {"PYTHONPATH": REPO}
# every topic under a per-session prefix: people run the simulator by hand in the same ROS domains, and it
# publishes /foot_switches, /joint_states and /clock too
NS = f"/rr{os.getpid()}"
FS, JS, VC, ODD, BE, CLOCK = (NS + t for t in ("/foot_switches", "/joint_states", "/valve_command", "/odd",
                                                "/chatter_be", "/clock"))
REPLAYED = NS + "/replayed/joint_states"
CLOCK_REMAP = ["--ros-args", "-r", f"/clock:={CLOCK}"]
CORE = [FS, JS, VC]
TYPES = {FS: "mike_ros/msg/FootSwitches", JS: "sensor_msgs/msg/JointState", VC: "mike_ros/msg/ValveCommand"}
PUB = [PYTHON, HELPER, "pub", "--ns", NS]
N = 100  # cycles at 100 Hz: 100 foot switches, 100 joint states, 20 valve commands
T0 = 1_765_000_000 * 10**9


def by_topic(items, key=lambda x: x):
    out = {}
    for it in items:
        out.setdefault(key(it), []).append(it)
    return out


def last_json(text):
    return json.loads(text.strip().splitlines()[-1])


def error_lines(err):
    return [ln for ln in err.splitlines() if ln.strip()]


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    d = tmp_path_factory.mktemp("rec")
    bag = str(d / "run.mcap")
    ps = Procs()
    try:
        rec = ps.start(CLI + ["record", "-o", bag, "--topics", FS, JS[1:], VC],
                       env=ENV)
        pub = ps.start(PUB + ["--count", str(N), "--rate", "100"], env=ENV)
        out, perr = pub.communicate(timeout=60)
        assert pub.returncode == 0, perr
        sent = last_json(out)["sent"]
        _, err = ps.stop(rec, signal.SIGINT)
        return SimpleNamespace(bag=bag, sent=sent, rc=rec.returncode, err=err, dir=d)
    finally:
        ps.stop_all()


def test_recorder_stops_cleanly_on_sigint_and_counts(recorded):
    assert recorded.rc == 0, recorded.err
    assert "Traceback" not in recorded.err
    summary = recorded.err.strip().splitlines()[-1]
    assert "wrote 220 messages" in summary
    for part in (f"{FS} 100/100", f"{JS} 100/100", f"{VC} 20/20"):
        assert part in summary


def test_bag_has_all_messages_types_schemas_qos_and_times(recorded):
    sent = by_topic(recorded.sent, key=lambda x: x[0])
    with BagReader(recorded.bag) as r:
        assert not r.warnings and not r.damaged
        assert {t: i.type for t, i in r.topics.items()} == TYPES
        assert {t: i.count for t, i in r.topics.items()} == {t: len(sent[t]) for t in CORE}
        for t, info in r.topics.items():
            assert info.definition == message_definition(info.type)  # full rosbag2-layout text
            assert "MSG: std_msgs/Header" in info.definition
            assert len(info.qos) == 1 and info.qos[0].reliability == "reliable"
            assert "reliability: reliable" in info.qos_yaml
        assert r.topics[VC].qos[0].durability == "transient_local"
        assert r.topics[FS].qos[0].durability == "volatile"
        msgs = list(r.messages())
    got = by_topic(msgs, key=lambda m: m.topic)
    for t in CORE:
        assert len(got[t]) == len(sent[t])
        for m, s in zip(got[t], sent[t]):
            # the CDR bytes as sent, in order; DDS pads the payload on the wire to a multiple of 4 bytes
            # with zeros, and a raw subscription (ours as rosbag2's) hands over the payload as received
            data, want = m.data, bytes.fromhex(s[1])
            assert data[:len(want)] == want and data[len(want):] == bytes(len(data) - len(want)), t
            assert len(data) - len(want) < 4 and len(data) % 4 == 0
            # publish_time = source timestamp (taken inside publish(), after the helper's clock read)
            assert 0 <= m.publish_time_ns - s[2] < 50 * 10**6
            assert 0 <= m.log_time_ns - m.publish_time_ns < 10**9  # log_time = receive time
    assert all(a.log_time_ns <= b.log_time_ns for a, b in zip(msgs, msgs[1:]))
    fs = deserialize_message(got[FS][41].data, FootSwitches)
    assert fs.seq == 42 and fs.inner and not fs.outer
    vc = deserialize_message(got[VC][3].data, ValveCommand)
    assert vc.reason == "cycle 15" and vc.foot_switch_seq == 16


def test_recorded_bag_read_by_rosbags(recorded):
    from rosbags.highlevel import AnyReader
    from pathlib import Path

    with BagReader(recorded.bag) as ours:
        expect = [(m.topic, m.log_time_ns) for m in ours.messages()]
    with AnyReader([Path(recorded.bag)]) as r:
        assert {c.topic: c.msgtype for c in r.connections} == TYPES
        assert {c.topic: c.msgcount for c in r.connections} == {
            FS: N, JS: N, VC: N // 5}
        qos = {c.topic: c.ext.offered_qos_profiles for c in r.connections}
        assert qos[VC][0].durability.name == "TRANSIENT_LOCAL"
        seen = []
        for conn, t, raw in r.messages():
            seen.append((conn.topic, t))
            if conn.topic == JS and len(seen) < 20:
                js = r.deserialize(raw, conn.msgtype)
                assert js.name == ["hip", "knee_inner", "knee_outer"] and js.header.frame_id == "mike"
            if conn.topic == FS:
                last_fs = r.deserialize(raw, conn.msgtype)
    assert seen == expect
    assert last_fs.seq == N


def _replay_into_sub(procs, replay_args, sub_topics, expect, timeout=30):
    sub = procs.start([PYTHON, HELPER, "sub", *sub_topics, "--expect", str(expect), "--timeout", "20"], env=ENV)
    assert sub.stdout.readline().strip() == "ready"
    rep = run(CLI + ["replay", "--wait-for-subscribers", "15", *replay_args], env=ENV, timeout=timeout)
    out, _ = sub.communicate(timeout=30)
    return rep, last_json(out)["got"]


def test_round_trip_byte_identical_in_log_time_order(recorded, procs):
    rep, got = _replay_into_sub(procs, [recorded.bag], [f"{t}={TYPES[t]}" for t in CORE], 2 * N + N // 5)
    assert rep.returncode == 0, rep.stderr
    assert "played 220 messages" in rep.stderr
    with BagReader(recorded.bag) as r:
        msgs = list(r.messages())
    got.sort(key=lambda g: g[2])  # replay's source timestamps = its publish order
    assert [(g[0], g[1]) for g in got] == [(m.topic, m.data.hex()) for m in msgs]
    span_bag = (msgs[-1].log_time_ns - msgs[0].log_time_ns) / 1e9
    span = (got[-1][2] - got[0][2]) / 1e9
    assert span == pytest.approx(span_bag, abs=0.15)


def test_replay_rate_topics_remap_and_clock(recorded, procs):
    subs = [f"{FS}=mike_ros/msg/FootSwitches", f"{JS}=sensor_msgs/msg/JointState",
            f"{REPLAYED}=sensor_msgs/msg/JointState", f"{VC}=mike_ros/msg/ValveCommand",
            f"{CLOCK}=rosgraph_msgs/msg/Clock"]
    rep, got = _replay_into_sub(procs, [recorded.bag, "--rate", "2", "--topics", FS[1:], JS,
                                        "--remap", f"{JS}:={REPLAYED}", "--clock", "20", *CLOCK_REMAP],
                                subs, 2 * N)
    assert rep.returncode == 0, rep.stderr
    assert f"{JS} as {REPLAYED} 100" in rep.stderr
    seen = by_topic(got, key=lambda g: g[0])
    assert set(seen) == {FS, REPLAYED, CLOCK}  # filtered and remapped
    with BagReader(recorded.bag) as r:
        msgs = list(r.messages(topics=[FS, JS]))
        start, end = r.start_ns, r.end_ns
    data = sorted((g for g in got if g[0] != CLOCK), key=lambda g: g[2])
    rename = {REPLAYED: JS}
    assert [(rename.get(g[0], g[0]), g[1]) for g in data] == [(m.topic, m.data.hex()) for m in msgs]
    span_bag = (msgs[-1].log_time_ns - msgs[0].log_time_ns) / 1e9
    assert (data[-1][2] - data[0][2]) / 1e9 == pytest.approx(span_bag / 2, abs=0.12)
    from rosgraph_msgs.msg import Clock

    clock = [deserialize_message(bytes.fromhex(g[1]), Clock).clock for g in seen[CLOCK]]
    ns = [c.sec * 10**9 + c.nanosec for c in clock]
    assert len(ns) >= 5 and all(start <= t <= end for t in ns) and ns == sorted(ns)


def test_sigkilled_recorder_leaves_a_clean_prefix(tmp_path, procs):
    bag = str(tmp_path / "killed.mcap")
    rec = procs.start(CLI + ["record", "-q", "-o", bag, "--topics", *CORE], env=ENV)
    pub = procs.start(PUB + ["--count", "400", "--rate", "100"], env=ENV)
    assert pub.stdout.readline().strip() == "publishing"

    def foot_switches_on_disk():
        with warnings.catch_warnings():  # a bag being written has no summary yet
            warnings.simplefilter("ignore")
            try:
                with BagReader(bag) as r:
                    return sum(1 for m in r.messages() if m.topic == FS)
            except Exception:
                return 0

    assert wait_for(lambda: foot_switches_on_disk() >= 50, timeout=60)  # chunks closed and on disk
    os.killpg(rec.pid, signal.SIGKILL)
    rec.wait(timeout=10)
    procs.stop(pub, signal.SIGKILL)
    with pytest.warns(Warning):
        r = BagReader(bag)
    with r:
        assert r.damaged and any("summary" in w for w in r.warnings)
        msgs = list(r.messages())
    seqs = [deserialize_message(m.data, FootSwitches).seq for m in msgs if m.topic == FS]
    assert len(seqs) >= 50  # at least one chunk: one is closed every second
    assert seqs == list(range(1, len(seqs) + 1))  # a clean prefix, nothing damaged inside
    js = [deserialize_message(m.data, JointState) for m in msgs if m.topic == JS]
    assert abs(len(js) - len(seqs)) <= 1 and js[0].header.frame_id == "mike"


def test_record_all_skips_unknown_type_and_hidden_keeps_the_rest(tmp_path, procs):
    bag = str(tmp_path / "all.mcap")
    only = str(tmp_path / "odd.mcap")
    rec = procs.start(CLI + ["record", "-o", bag, "--all", "--max-bag-duration", "0.15"], env=ENV)
    rec_err = Lines(rec.stderr, "record --all")
    odd = procs.start(CLI + ["record", "-q", "-o", only, "--topics", ODD], env=ENV)
    pub = procs.start(PUB + ["--count", "30", "--extra", "--hold"], env=ENV, stdin=subprocess.PIPE)
    assert pub.stdout.readline().strip() == "publishing"
    pub.stdout.readline()  # everything sent and acknowledged
    # the publishers stay until both recorders have seen /odd (its type is unknown): observed, not timed
    _, oerr = odd.communicate(timeout=60)
    rec_err.wait(lambda ln: ODD in ln and "warning" in ln, timeout=60)
    _, perr = pub.communicate(input="", timeout=60)  # closes its stdin: it may go
    assert pub.returncode == 0, perr
    from mike_ros.procgroup import stop

    stop(rec, timeouts=(30.0, 5.0, 5.0))
    err = rec_err.join()
    assert rec.returncode == 0, err
    warned = [ln for ln in err.splitlines() if ODD in ln and "warning" in ln]
    assert len(warned) == 1 and "unknown message type" in warned[0] and "std_srvs/srv/SetBool_Event" in warned[0]
    assert "files)" in err.strip().splitlines()[-1]
    # split: rosbag2's layout, the directory all/ with all_0.mcap, all_1.mcap, ... and metadata.yaml
    from rosbags.rosbag2 import Reader

    with Reader(tmp_path / "all") as rb:
        assert rb.ros_distro == "jazzy" and {c.topic for c in rb.connections} >= set(CORE)
    with BagReader(bag) as r:  # the split files read as one bag
        assert len(r.paths) >= 2 and not r.warnings
        assert all(os.path.dirname(p) == str(tmp_path / "all") for p in r.paths)
        assert set(CORE) | {BE} <= set(r.topics)
        assert ODD not in r.topics and not any("/_" in t for t in r.topics)
        assert r.topics[FS].count == 30 and r.topics[VC].count == 6
        assert r.topics[BE].qos[0].reliability == "best_effort"
        assert r.topics[BE].count >= 1
    # only an unknown type requested: nothing to record -> exit 2, the warning and one error line
    assert odd.returncode == 2, oerr
    lines = error_lines(oerr)
    assert "Traceback" not in oerr and len(lines) == 2
    assert f"warning: skipping topic {ODD}" in lines[0]
    assert lines[1].startswith("mike-ros record: error: nothing to record")
    assert not os.path.exists(only)


def test_record_refuses_to_overwrite_and_bad_arguments(tmp_path, recorded):
    r = run(CLI + ["record", "-o", recorded.bag, "--all"], env=ENV)
    assert r.returncode == 2 and len(error_lines(r.stderr)) == 1 and "already exists" in r.stderr
    r = run(CLI + ["record", "-o", str(tmp_path / "x.mcap")], env=ENV)
    assert r.returncode == 2 and "--topics" in r.stderr and len(error_lines(r.stderr)) == 1
    r = run(CLI + ["record", "--all", "--max-bag-size", "10", "-o", str(tmp_path / "y.mcap")], env=ENV)
    assert r.returncode == 2 and "--max-bag-size" in r.stderr and len(error_lines(r.stderr)) == 1


def _write_chunked_bag(path, n=60, extra_unknown=False):
    with BagWriter(path, chunk_max_messages=10) as w:
        w.add_topic("/chatter", "std_msgs/msg/String")
        if extra_unknown:
            w.add_topic("/x", "nonexistent_msgs/msg/Nope", definition="int32 a\n")
        for i in range(n):
            w.write("/chatter", serialize_message(String(data=f"m{i:03d}")), T0 + i * 10**7)
            if extra_unknown:
                w.write("/x", b"\x00\x01\x00\x00\x07\x00\x00\x00", T0 + i * 10**7 + 1)


def test_replay_bad_input_one_line(tmp_path, recorded):
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"this is not an mcap file at all\n" * 10)
    for argv in ([str(junk)], [str(tmp_path / "missing.mcap")], [recorded.bag, "--topics", "/nope"],
                 [recorded.bag, "--rate", "0"], [recorded.bag, "--start-offset", "99"],
                 [recorded.bag, "--remap", "nonsense"]):
        r = run(CLI + ["replay", *argv], env=ENV, timeout=60)
        assert r.returncode == 2, (argv, r.stderr)
        assert len(error_lines(r.stderr)) == 1 and "error:" in r.stderr and "Traceback" not in r.stderr, argv
    only = str(tmp_path / "unknown.mcap")
    with BagWriter(only) as w:
        w.add_topic("/x", "nonexistent_msgs/msg/Nope", definition="int32 a\n")
        w.write("/x", b"\x00\x01\x00\x00\x07\x00\x00\x00", T0)
    r = run(CLI + ["replay", only], env=ENV)
    assert r.returncode == 2 and len(error_lines(r.stderr)) == 1 and "nonexistent_msgs" in r.stderr


def test_replay_damaged_and_unknown_type_plays_what_is_readable(tmp_path):
    good = str(tmp_path / "good.mcap")
    _write_chunked_bag(good, extra_unknown=True)
    data = open(good, "rb").read()
    truncated = tmp_path / "truncated.mcap"
    truncated.write_bytes(data[: len(data) // 2])
    corrupt = tmp_path / "corrupt.mcap"
    with BagReader(good) as r:
        assert r.message_count == 120
    damaged = bytearray(data)
    mid = len(data) // 2
    damaged[mid:mid + 16] = b"\xff" * 16
    corrupt.write_bytes(bytes(damaged))
    for path in (good, str(truncated), str(corrupt)):
        r = run(CLI + ["replay", path, "--rate", "20", "-q"], env=ENV, timeout=60)
        assert r.returncode == 0, (path, r.stderr)
        assert "Traceback" not in r.stderr
        skip = [ln for ln in r.stderr.splitlines() if "skipping topic /x" in ln]
        assert len(skip) == 1 and "nonexistent_msgs/msg/Nope" in skip[0]
        played = int(r.stderr.split("/chatter ")[-1].split()[0].rstrip(","))
        if path == good:
            assert played == 60 and r.stderr.count("warning") == 1
        else:
            assert 0 < played < 60 and r.stderr.count("warning") >= 2, r.stderr


def test_replay_bag_from_another_writer_loop_and_start_offset(tmp_path, procs):
    """A rosbag2-layout MCAP written by the ``rosbags`` package stands in for ``ros2 bag record -s mcap``."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    out = tmp_path / "other"
    payloads = []
    with Writer(out, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        c = w.add_connection(JS, "sensor_msgs/msg/JointState", typestore=store)
        for i in range(20):
            js = JointState(name=["hip"], position=[0.1 * i], velocity=[], effort=[])
            data = serialize_message(js)
            payloads.append(data.hex())
            w.write(c, T0 + i * 10**7, data)
    (mcap_file,) = [p for p in out.iterdir() if p.suffix == ".mcap"]
    sub = procs.start([PYTHON, HELPER, "sub", f"{JS}=sensor_msgs/msg/JointState", "--expect", "30",
                       "--quiet", "0", "--timeout", "20"], env=ENV)
    assert sub.stdout.readline().strip() == "ready"
    rep = procs.start(CLI + ["replay", str(mcap_file), "--loop", "--start-offset", "0.1", "--wait-for-subscribers",
                             "15", "-q"], env=ENV)
    sout, _ = sub.communicate(timeout=40)
    _, rerr = procs.stop(rep, signal.SIGINT)
    assert rep.returncode == 0 and "Traceback" not in rerr, rerr
    assert "loops" in rerr.strip().splitlines()[-1]
    got = sorted(last_json(sout)["got"], key=lambda g: g[2])
    assert len(got) >= 30
    assert [g[1] for g in got[:30]] == payloads[10:] * 3  # from 0.1 s on, byte-identical, looped


def test_record_with_sim_time_follows_replayed_clock(recorded, tmp_path, procs):
    """replay --clock drives a recorder with use_sim_time: its log times are the original bag's."""
    bag = str(tmp_path / "sim.mcap")
    rec = procs.start(CLI + ["record", "-q", "-o", bag, "--topics", FS, *CLOCK_REMAP, "-p",
                             "use_sim_time:=true"], env=ENV)
    rep = run(CLI + ["replay", recorded.bag, "--topics", FS, "--clock", "200",
                     "--wait-for-subscribers", "15", "-q", *CLOCK_REMAP], env=ENV, timeout=60)
    assert rep.returncode == 0, rep.stderr
    # replay exits after its reliable publishers were acked, i.e. the recorder's middleware holds every
    # message; on SIGINT the recorder takes what is queued before it closes the bag
    _, err = procs.stop(rec, signal.SIGINT)
    assert rec.returncode == 0, (rec.returncode, err)
    with BagReader(recorded.bag) as a, BagReader(bag) as b:
        orig = list(a.messages(FS))
        sim = list(b.messages(FS))
    assert [m.data for m in sim] == [m.data for m in orig]
    diffs = [(y.log_time_ns - x.log_time_ns) // 10**6 for x, y in zip(orig, sim)]
    assert max(map(abs, diffs)) < 50, str(diffs)


def test_recorder_disk_full_one_line_and_bag_readable(tmp_path, procs):
    """A file size limit (RLIMIT_FSIZE: EFBIG, as a full disk gives ENOSPC) stops the recorder with one
    error line saying how much stays readable; exit 2; the bag reads back to its last complete chunk."""
    import resource

    bag = str(tmp_path / "full.mcap")
    limit = 48 * 1024

    def small_disk():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    rec = procs.start(CLI + ["record", "-q", "--compression", "none", "-o", bag, "--topics", *CORE], env=ENV,
                      preexec_fn=small_disk)
    pub = procs.start(PUB + ["--count", "300", "--rate", "100"], env=ENV)
    assert pub.stdout.readline().strip() == "publishing"
    assert wait_for(lambda: rec.poll() is not None, timeout=20)
    _, err = rec.communicate()
    procs.stop(pub, signal.SIGKILL)
    assert rec.returncode == 2, err
    lines = error_lines(err)
    assert "Traceback" not in err and lines[-1].startswith("mike-ros record: error: cannot write bag")
    assert "file size limit" in lines[-1] and "stay readable" in lines[-1]
    at_least = int(lines[-1].split("at least ")[1].split(" of ")[0])
    assert os.path.getsize(bag) <= limit
    with pytest.warns(Warning):
        r = BagReader(bag)
    with r:
        msgs = list(r.messages())
    assert len(msgs) >= at_least > 0
    seqs = [deserialize_message(m.data, FootSwitches).seq for m in msgs if m.topic == FS]
    assert seqs == list(range(1, len(seqs) + 1))
