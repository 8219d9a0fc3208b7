"""Damaged bags: a writer killed with SIGKILL, truncated and corrupted files, a full disk, files that
are not MCAP. Readable data is still read; what was lost is a warning; hopeless input a UserError."""

import os
import signal
import subprocess
import sys
import textwrap
import time
import warnings

import pytest
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import String

from mike_ros.bag import BagReader, BagWarning, BagWriter
from mike_ros.errors import UserError

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ENV = {**os.environ, "PYTHONPATH": ROOT, "PYTHONDONTWRITEBYTECODE": "1"}
T0 = 1_765_000_000 * 10**9
CHILD = textwrap.dedent("""
    import sys, time
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String
    from mike_ros.bag import BagWriter
    path, total, per_chunk, compression = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
    T0 = int(sys.argv[5])
    w = BagWriter(path, compression=None if compression == "none" else compression,
                  chunk_max_messages=per_chunk)
    w.add_topic("/chatter", "std_msgs/msg/String")
    i = 0
    while total < 0 or i < total:
        w.write("/chatter", serialize_message(String(data="m" + str(i))), T0 + i * 1000)
        i += 1
        if total < 0:
            time.sleep(0.0005)
    print("ready", flush=True)
    time.sleep(60)
""")


def write_strings(path, n, **kw):
    with BagWriter(path, **kw) as w:
        w.add_topic("/chatter", "std_msgs/msg/String")
        for i in range(n):
            w.write("/chatter", serialize_message(String(data=f"m{i}")), T0 + i * 1000)


def read_all(path):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with BagReader(path) as r:
            msgs = [deserialize_message(m.data, String).data for m in r.messages()]
            info = (r.message_count, list(r.warnings), r.damaged, r.info())
    assert [str(c.message) for c in caught if c.category is BagWarning] == info[1]
    return msgs, info


@pytest.mark.parametrize("compression", ["zstd", "none"])
def test_sigkilled_writer_is_read_up_to_last_complete_chunk(tmp_path, compression):
    path = str(tmp_path / "killed.mcap")
    child = subprocess.Popen([sys.executable, "-c", CHILD, path, "25", "10", compression, str(T0)],
                             stdout=subprocess.PIPE, env=ENV, text=True)
    try:
        assert child.stdout.readline().strip() == "ready"
    finally:
        child.send_signal(signal.SIGKILL)
        child.wait()
    msgs, (count, warns, damaged, info) = read_all(path)
    assert msgs == [f"m{i}" for i in range(20)]  # 2 complete chunks; the open one (5) is lost
    assert count == 20 and damaged
    assert any("no summary" in w for w in warns)
    assert "Warning:" in info


def test_sigkilled_mid_run_gives_a_clean_prefix(tmp_path):
    path = str(tmp_path / "midrun.mcap")
    child = subprocess.Popen([sys.executable, "-c", CHILD, path, "-1", "50", "zstd", str(T0)],
                             stdout=subprocess.PIPE, env=ENV)
    deadline = time.time() + 20
    while time.time() < deadline and (not os.path.exists(path) or os.path.getsize(path) < 3000):
        time.sleep(0.02)
    child.send_signal(signal.SIGKILL)
    child.wait()
    msgs, (count, warns, damaged, _) = read_all(path)
    assert damaged and warns
    assert len(msgs) >= 50 and len(msgs) % 50 == 0
    assert msgs == [f"m{i}" for i in range(len(msgs))]


def test_truncated_at_every_kind_of_point(tmp_path):
    path = str(tmp_path / "full.mcap")
    write_strings(path, 100, chunk_max_messages=10)
    data = open(path, "rb").read()
    with BagReader(path) as r:
        offsets = sorted((u.offset, u.length) for u in r.files[0].units)
    assert len(offsets) == 10
    cases = {
        "inside 4th chunk": offsets[3][0] + offsets[3][1] // 2,
        "right after 4th chunk": offsets[3][0] + offsets[3][1],
        "inside a record header": offsets[5][0] + 4,
        "summary cut off": len(data) - 40,
        "footer magic missing": len(data) - 3,
    }
    expected = {"inside 4th chunk": 30, "right after 4th chunk": 40,
                "inside a record header": 50, "summary cut off": 100, "footer magic missing": 100}
    for name, cut in cases.items():
        p = str(tmp_path / "cut.mcap")
        with open(p, "wb") as f:
            f.write(data[:cut])
        msgs, (count, warns, damaged, _) = read_all(p)
        assert msgs == [f"m{i}" for i in range(expected[name])], name
        assert count == expected[name] and damaged and warns, name
    p = str(tmp_path / "magic_only.mcap")
    with open(p, "wb") as f:
        f.write(data[:8])
    msgs, (count, warns, _, _) = read_all(p)
    assert msgs == [] and count == 0 and warns


def test_corrupt_chunk_in_complete_file_is_skipped_with_warning(tmp_path):
    path = str(tmp_path / "c.mcap")
    write_strings(path, 100, chunk_max_messages=10, compression="zstd")
    with BagReader(path) as r:
        units = sorted((u.offset, u.length) for u in r.files[0].units)
    data = bytearray(open(path, "rb").read())
    off, length = units[4]
    for k in range(off + length - 20, off + length - 10):  # inside the compressed records
        data[k] ^= 0xFF
    with open(path, "wb") as f:
        f.write(data)
    msgs, (count, warns, damaged, _) = read_all(path)
    assert msgs == [f"m{i}" for i in range(100) if not 40 <= i < 50]
    # found at open (every chunk is decoded and CRC-checked then), and the bag says it is damaged
    assert len(warns) == 1 and "damaged chunk" in warns[0] and damaged
    assert count == 90  # readable; the summary's statistics claimed 100
    with BagReader(path, warn=False) as r:
        assert r.messages_lost_estimate == 10  # from the message indexes after the lost chunk
        assert r.complete


def test_corrupt_chunk_in_truncated_file_and_garbage_framing(tmp_path):
    path = str(tmp_path / "full.mcap")
    write_strings(path, 100, chunk_max_messages=10, compression=None)
    with BagReader(path) as r:
        units = sorted((u.offset, u.length) for u in r.files[0].units)
    data = bytearray(open(path, "rb").read())
    cut = units[8][0] + 30  # the 9th chunk is incomplete
    damaged = bytearray(data[:cut])
    off, length = units[2]
    damaged[off + length - 8] ^= 0x55  # payload byte of chunk 3: CRC mismatch
    off, _ = units[5]
    damaged[off:off + 9] = b"\xee" * 9  # chunk 6: framing destroyed -> resync at chunk 7
    p = str(tmp_path / "bad.mcap")
    with open(p, "wb") as f:
        f.write(damaged)
    msgs, (count, warns, dmg, _) = read_all(p)
    keep = [i for i in range(80) if not (20 <= i < 30 or 50 <= i < 60)]
    assert msgs == [f"m{i}" for i in keep]
    assert count == len(keep) and dmg
    text = " | ".join(warns)
    assert "CRC mismatch" in text and "unreadable bytes" in text and "truncated" in text


def test_not_mcap_empty_missing_are_one_line_errors(tmp_path):
    cases = {"empty.mcap": b"", "text.mcap": b"hello, this is not a bag\n" * 10,
             "sqlite.db3": b"SQLite format 3\x00" + b"\x00" * 100}
    for name, content in cases.items():
        p = tmp_path / name
        p.write_bytes(content)
        with pytest.raises(UserError) as e:
            BagReader(str(p))
        assert "\n" not in str(e.value) and str(p) in str(e.value)
    with pytest.raises(UserError):
        BagReader(str(tmp_path / "nope.mcap"))
    (tmp_path / "emptydir").mkdir()
    with pytest.raises(UserError):
        BagReader(str(tmp_path / "emptydir"))


DISK_FULL = textwrap.dedent("""
    import resource, signal, sys
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String
    from mike_ros.bag import BagWriter
    from mike_ros.errors import UserError
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    w = BagWriter(sys.argv[1], compression=None, chunk_max_messages=10)
    w.add_topic("/chatter", "std_msgs/msg/String")
    resource.setrlimit(resource.RLIMIT_FSIZE, (6000, 6000))
    try:
        for i in range(100000):
            w.write("/chatter", serialize_message(String(data="m%d" % i)), i * 1000)
    except UserError as e:
        print("ERROR", e)
        try:
            w.write("/chatter", b"", 0)
        except UserError as e2:
            print("AGAIN", e2 == e or str(e2) == str(e))
        w.close()
        print("CLOSED")
""")


def test_disk_full_is_user_error_and_bag_stays_readable(tmp_path):
    path = str(tmp_path / "full_disk.mcap")
    out = subprocess.run([sys.executable, "-c", DISK_FULL, path], capture_output=True, text=True,
                         env=ENV, timeout=60)
    lines = out.stdout.splitlines()
    assert lines and lines[0].startswith("ERROR cannot write bag"), out.stdout + out.stderr
    assert "disk full" in lines[0] and lines[1:] == ["AGAIN True", "CLOSED"]
    assert os.path.getsize(path) <= 6000
    msgs, (count, warns, damaged, _) = read_all(path)
    assert len(msgs) >= 10 and len(msgs) % 10 == 0 and damaged and warns
    assert msgs == [f"m{i}" for i in range(len(msgs))]
    at_least = int(lines[0].split("; at least ")[1].split(" of ")[0])
    assert at_least <= len(msgs) <= at_least + 10


def test_valid_unindexed_and_unchunked_files_read_without_warnings(tmp_path):
    """MCAP files without summary (footer says so) or without chunks are valid: no warnings."""
    from mcap.writer import CompressionType, IndexType, Writer

    for name, kw in {"nosummary": dict(repeat_channels=False, repeat_schemas=False,
                                       use_statistics=False, use_summary_offsets=False,
                                       index_types=IndexType.NONE),
                     "unchunked": dict(use_chunking=False)}.items():
        path = tmp_path / f"{name}.mcap"
        with open(path, "wb") as f:
            w = Writer(f, compression=CompressionType.NONE, **kw)
            w.start("ros2", "test")
            sid = w.register_schema("std_msgs/msg/String", "ros2msg", b"string data\n")
            cid = w.register_channel("/chatter", "cdr", sid, {})
            for i in (3, 1, 2):  # out of log-time order in the file
                w.add_message(cid, T0 + i, serialize_message(String(data=f"m{i}")), T0 + i)
            w.finish()
        msgs, (count, warns, damaged, _) = read_all(str(path))
        assert msgs == ["m1", "m2", "m3"] and count == 3, name
        assert not warns and not damaged, name


def test_damaged_length_field_mid_file_resyncs(tmp_path):
    path = str(tmp_path / "len.mcap")
    write_strings(path, 60, chunk_max_messages=10, compression="lz4")
    with BagReader(path) as r:
        units = sorted((u.offset, u.length) for u in r.files[0].units)
    data = bytearray(open(path, "rb").read())
    off, _ = units[1]
    data[off + 1:off + 9] = (2**40).to_bytes(8, "little")  # chunk 2 claims 1 TiB
    data = data[:-30]  # and the footer is gone
    p = str(tmp_path / "len2.mcap")
    with open(p, "wb") as f:
        f.write(data)
    msgs, (count, warns, damaged, _) = read_all(p)
    assert msgs == [f"m{i}" for i in range(60) if not 10 <= i < 20]
    assert damaged and any("unreadable bytes" in w for w in warns)
