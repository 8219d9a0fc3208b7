"""Damage suite for `analyze` (issue 12 item 8): real bags of closed-loop walks (test/helpers/walk_bag.py,
written by the project's BagWriter), truncated at many offsets, with single bytes flipped at many
positions, concatenated, given twice, and empty. For every damaged variant `analyze` either flags the
damage (``damaged``, warnings, no verdict it cannot support) or gives exactly the undamaged answer; it
never turns a fall into "walks"."""

import json
import os
import random
import sys

import pytest

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "helpers"))

from conftest import PYTHON, REPO, run  # noqa: E402
from walk_bag import write_walk_bag  # noqa: E402

from mike_ros.analysis.bag_analysis import analyze_bags  # noqa: E402
from mike_ros.bag import BagReader, BagWriter  # noqa: E402
from mike_ros.errors import UserError  # noqa: E402

CLI = [PYTHON, "-m", "mike_ros.cli", "analyze"]
ENV = {"PYTHONPATH": REPO}


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    d = tmp_path_factory.mktemp("damage")
    walk = str(d / "launch_0.550MPa.mcap")
    core = write_walk_bag(walk, 0.55, steps=20)
    assert core.fall is None
    fall = str(d / "stepdown_0.550MPa_30mm.mcap")
    core = write_walk_bag(fall, 0.55, steps=30, floor_step_down=(1.5, 0.03))
    assert core.fall is not None and len(core.heel_strikes) >= 5  # falls mid-walk, after several steps
    return dict(walk=walk, fall=fall)


def answer(path):
    res, errors = analyze_bags([path])
    return res, errors


def essence(res):
    b = res["bags"][0]
    return (b["walked"], (b.get("fall") or {}).get("mode"), b.get("theta"),
            [f.get("fixed_point") for f in res["fits"]])


def check_variant(res, errors, base, what):
    """Flagged, or the undamaged answer; never the opposite verdict."""
    if errors and not res["bags"]:
        assert all("\n" not in e for e in errors), what
        return "refused"
    b = res["bags"][0]
    walked0 = base["bags"][0]["walked"]
    assert b["walked"] in (walked0, None), (what, b["walked"], res["warnings"])
    if res["damaged"]:
        assert res["warnings"] and b["warnings"], what
        return "flagged"
    assert essence(res) == essence(base), (what, res["warnings"])
    return "same"


def write_variant(tmp_path, data, name="v.mcap"):
    p = str(tmp_path / name)
    with open(p, "wb") as f:
        f.write(data)
    return p


@pytest.mark.parametrize("kind", ["walk", "fall"])
def test_truncated_at_many_offsets(bags, kind, tmp_path):
    base, _ = answer(bags[kind])
    assert not base["damaged"] and base["bags"][0]["walked"] is (kind == "walk")
    data = open(bags[kind], "rb").read()
    seen = {}
    for frac in [i / 16 for i in range(1, 16)] + [0.5, 0.7]:
        cut = int(len(data) * frac)
        res, errors = answer(write_variant(tmp_path, data[:cut]))
        outcome = check_variant(res, errors, base, f"cut at {cut}")
        if outcome == "refused":
            continue
        b = res["bags"][0]
        assert outcome == "flagged" and not b["complete"], cut
        # the end of the trial is missing: no "walks"; a fall already read still counts
        assert b["walked"] is not True, (cut, b["walked"])
        if b["walked"] is None and b["source"] == "truth":
            assert "end of the recording is missing" in b["verdict_refused"], b["verdict_refused"]
        elif b["walked"] is None and not b["source"]:
            assert any("nothing to analyse" in p for p in b["problems"]), b["problems"]
        seen[cut] = b["walked"]
    assert seen
    if kind == "walk":
        assert all(v is None for v in seen.values()), seen


@pytest.mark.parametrize("kind", ["walk", "fall"])
def test_flipped_bytes_at_many_positions(bags, kind, tmp_path):
    base, _ = answer(bags[kind])
    data = open(bags[kind], "rb").read()
    with BagReader(bags[kind]) as r:
        chunks = [(u.offset, u.length) for u in r.files[0].units]
    positions = set(random.Random(12).sample(range(len(data)), 40))
    for off, length in chunks:  # every chunk: its header fields and its compressed records
        positions |= {off + 1, off + 9, off + 17, off + 25, off + 33, off + length // 2, off + length - 1}
    positions |= {0, 9, len(data) - 1, len(data) - 12, len(data) - 30}  # magic, header, footer
    counts = {"refused": 0, "flagged": 0, "same": 0}
    for pos in sorted(positions):
        damaged = bytearray(data)
        damaged[pos] ^= 0x5A
        res, errors = answer(write_variant(tmp_path, bytes(damaged)))
        counts[check_variant(res, errors, base, f"byte {pos} flipped")] += 1
    # nearly every flip is detected (chunk CRCs, summary CRC, cross-checks); the rest change nothing
    assert counts["flagged"] + counts["refused"] >= 0.8 * len(positions), counts


def _fall_chunk(path):
    """Offset and length of the chunk holding /sim/fall, from the mcap library's own index."""
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        s = make_reader(f).get_summary()
    cid = next(c.id for c in s.channels.values() if c.topic == "/sim/fall")
    ci = next(c for c in s.chunk_indexes if cid in c.message_index_offsets)
    return ci.chunk_start_offset, ci.chunk_length


def test_flipped_byte_in_the_fall_chunk_with_intact_index_is_no_walk(bags, tmp_path):
    data = bytearray(open(bags["fall"], "rb").read())
    off, length = _fall_chunk(bags["fall"])
    data[off + length - 5] ^= 0x01  # one bit in the compressed records; the index stays intact
    p = write_variant(tmp_path, bytes(data), "stepdown_0.550MPa_30mm.mcap")
    r = run(CLI + [p, "--json"], env=ENV, cwd=REPO)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    b = out["bags"][0]
    assert out["damaged"] is True and out["warnings"] and out["messages_lost_estimate"] > 0
    assert b["damaged"] and b["walked"] is None and "lost" in b["verdict_refused"]
    assert "damaged chunk" in r.stderr and "Traceback" not in r.stderr
    text = run(CLI + [p], env=ENV, cwd=REPO)
    assert "DAMAGED" in text.stdout and "no verdict" in text.stdout and "walks" not in text.stdout, text.stdout


def test_concatenated_bags_are_both_analysed(bags, tmp_path):
    walk, fall = (open(bags[k], "rb").read() for k in ("walk", "fall"))
    p = write_variant(tmp_path, walk + fall, "launch_0.550MPa.mcap")
    res, errors = analyze_bags([p])
    assert not errors and len(res["bags"]) == 2
    assert [b["walked"] for b in res["bags"]] == [True, False]
    assert any("2 concatenated recordings" in n for n in res["notes"])
    # cut in the middle of the first, then the second appended: the second is still found and read
    p2 = write_variant(tmp_path, walk[: len(walk) // 2] + fall, "x.mcap")
    res, errors = analyze_bags([p2])
    assert [b["walked"] for b in res["bags"]] == [None, False] and res["damaged"]


def test_same_bag_twice_is_analysed_once(bags, tmp_path):
    single, _ = analyze_bags([bags["walk"]])
    copy = str(tmp_path / "copy_of_walk.mcap")
    with open(copy, "wb") as f:
        f.write(open(bags["walk"], "rb").read())
    r = run(CLI + [bags["walk"], copy, bags["walk"], "--json"], env=ENV, cwd=REPO)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert len(out["bags"]) == 1
    assert out["fits"][0]["n_pairs"] == single["fits"][0]["n_pairs"]
    assert "same recording" in r.stderr and "analysed once" in r.stderr
    # a file concatenated with itself: one recording, analysed once
    res, _ = analyze_bags([write_variant(tmp_path, open(bags["walk"], "rb").read() * 2, "twice.mcap")])
    assert len(res["bags"]) == 1 and any("same recording" in n for n in res["notes"])


def test_recorder_reported_gap_is_damage(tmp_path):
    """A bag whose recorder says it received nothing on a topic (the experiment's end record, e.g. a
    controller matched after the trial began) is damaged in analyze's output, though every byte reads."""
    p = str(tmp_path / "launch_0.550MPa.mcap")
    write_walk_bag(p, 0.55, steps=12, trial_end=dict(walked=True, steps=12, fall=None,
                                                     incomplete_topics=["/valve_command"]))
    res, errors = analyze_bags([p])
    assert not errors
    b = res["bags"][0]
    assert res["damaged"] and b["recording_incomplete"] == ["/valve_command"]
    assert any("/valve_command" in w for w in b["warnings"])
    clean = str(tmp_path / "clean.mcap")
    write_walk_bag(clean, 0.55, steps=12, trial_end=dict(walked=True, steps=12, fall=None, incomplete_topics=[]))
    res, _ = analyze_bags([clean])
    assert not res["damaged"] and "recording_incomplete" not in res["bags"][0]


def test_bag_without_messages_exits_2(tmp_path):
    p = str(tmp_path / "launch_0.550MPa.mcap")
    with BagWriter(p) as w:
        w.add_topic("/sim/heel_strike", "mike_ros/msg/HeelStrike")
        w.add_topic("/sim/fall", "mike_ros/msg/Fall")
        w.add_topic("/foot_switches", "mike_ros/msg/FootSwitches")
    r = run(CLI + [p], env=ENV, cwd=REPO)
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert "nothing to analyse" in r.stderr and "walks" not in r.stdout and "Traceback" not in r.stderr


def test_fifo_is_refused_not_read(tmp_path):
    fifo = str(tmp_path / "x.mcap")
    os.mkfifo(fifo)
    with pytest.raises(UserError, match="FIFO|not a regular file"):
        BagReader(fifo)
    r = run(CLI + [fifo], env=ENV, cwd=REPO, timeout=120)
    assert r.returncode == 2 and "FIFO" in r.stderr and "Traceback" not in r.stderr


def test_split_rosbag2_directory_is_one_bag(bags, tmp_path):
    from mike_ros.bag import copy_bag

    copy_bag(bags["walk"], str(tmp_path / "launch_0.550MPa.mcap"), split_size_bytes=16384)  # 25 files
    d = tmp_path / "launch_0.550MPa"
    assert (d / "metadata.yaml").is_file() and len(list(d.glob("*.mcap"))) >= 3
    r = run(CLI + [str(d), "--json"], env=ENV, cwd=REPO)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    single, _ = analyze_bags([bags["walk"]])
    assert len(out["bags"]) == 1 and not out["damaged"]
    b = out["bags"][0]
    assert b["walked"] is True and b["theta"] == single["bags"][0]["theta"] and b["pressure_mpa"] == 0.55
