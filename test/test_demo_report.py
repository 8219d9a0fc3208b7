"""The quick demo end to end: its report states only values of its summary.json, its verdicts follow from
the measured data, its pictures are real images, and the Foxglove layout's topics and fields exist in
its bags. One quick demo run (real sim, controller and experiment processes) serves every test here."""

import json
import os
import re
import subprocess

import pytest

from conftest import PYTHON, REPO

LAYOUT = os.path.join(REPO, "config", "foxglove", "mike_ros.json")


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory):
    runs = tmp_path_factory.mktemp("runs")
    env = dict(os.environ, PYTHONPATH=REPO, MPLBACKEND="Agg")
    # a hang guard only (the run takes one to three minutes on this machine), not a timing threshold
    p = subprocess.run([PYTHON, "-m", "mike_ros.cli", "demo", "--quick", "--runs", str(runs)], env=env,
                       capture_output=True, text=True, timeout=1800)
    assert p.returncode == 0, p.stderr[-3000:]
    run = os.path.realpath(os.path.join(runs, "latest"))
    with open(os.path.join(run, "summary.json"), encoding="utf-8") as f:
        summary = json.load(f)
    with open(os.path.join(run, "report.md"), encoding="utf-8") as f:
        report = f.read()
    return dict(dir=run, summary=summary, report=report)


# ------------------------------------------------------------------------------------------------
# the report tells the truth
# ------------------------------------------------------------------------------------------------
def test_every_claim_is_a_summary_value(demo_run):
    from mike_ros.analysis.report import FORMATS, demo_report, lookup

    s, report = demo_run["summary"], demo_run["report"]
    claims = s["report_claims"]
    assert len(claims) > 15
    base = {k: v for k, v in s.items() if k != "report_claims"}
    text, again = demo_report(base)
    assert text == report  # report.md is exactly what the generator makes of summary.json
    assert again == claims
    for c in claims:
        assert c["sentence"] in report, c["sentence"]
        for v in c["values"]:
            assert lookup(s, v["key"]) == v["value"], (v["key"], c["sentence"])
            assert FORMATS[v["format"]](v["value"]) == v["text"]
            assert v["text"] in c["sentence"]


def test_no_decimal_number_outside_a_claim(demo_run):
    """Every decimal number in the report's prose and tables is the text of a claimed value on that line."""
    claims = demo_run["summary"]["report_claims"]
    by_line = {}
    for line in demo_run["report"].splitlines():
        if line.startswith("![") or not re.search(r"\d\.\d", line):
            continue
        texts = " ".join(v["text"] for c in claims if c["sentence"] in line for v in c["values"])
        for num in re.findall(r"(?<![\w.])-?\d+\.\d+(?:e-?\d+)?", line):
            if num not in texts:
                by_line.setdefault(line, []).append(num)
    assert not by_line, by_line


def test_no_stale_hard_coded_claims(demo_run):
    r = demo_run["report"]
    for stale in ("~0.1 MPa", "about 1 mm", "about a millimetre", "swing-foot clearance"):
        assert stale not in r


def test_verdicts_follow_from_the_data(demo_run):
    s = demo_run["summary"]
    table = s["step_down_sweep"]
    pc = s["paper_comparison"]
    walking = [r for r in table if r["walks"]]
    assert pc["launch_walks_mpa"] == [r["pressure_mpa"] for r in walking]
    assert pc["launch_falls_mpa"] == [r["pressure_mpa"] for r in table if not r["walks"]]
    hs = [r["max_step_down_m"] for r in walking]
    assert pc["step_down_grows"] == (len(hs) >= 2 and all(b >= a for a, b in zip(hs, hs[1:])) and hs[-1] > hs[0])
    lo, hi = pc["launch_limit_interval_mpa"]
    paper = pc["paper_threshold_mpa"]
    assert paper == 0.35
    if lo is not None and hi is not None:
        inside = lo < paper <= hi
        assert (pc["paper_threshold_relation"] == "inside that interval") == inside
    n = s["launch"]["steps_to_converge"]
    assert pc["converges_within_ten"] == (n is not None and n <= pc["converge_steps_limit"])
    # the level gait's limit is below the lowest pressure tried if the gait exists there
    lg = s["level_gait_limit"]
    assert lg["threshold_mpa"] is not None and 0.1 <= lg["threshold_mpa"] <= 0.55
    assert lg["branch"] and all(b[1] < 1.0 for b in lg["branch"])  # stable along the continuation


def test_fall_modes_and_co2_are_the_bags(demo_run):
    """The table's 'how it fell' and the CO2 rate, recomputed from the bags with the bag reader."""
    from mike_ros.analysis.bag_analysis import read_bag

    s, run = demo_run["summary"], demo_run["dir"]
    bags = [read_bag(os.path.join(run, "bags", f)) for f in sorted(os.listdir(os.path.join(run, "bags")))
            if f.endswith(".mcap")]
    for row in s["step_down_sweep"]:
        h = 0.0 if not row["walks"] else row["first_fall_m"]
        if h is None:
            assert row["fall_mode"] == "-"
            continue
        b = next(b for b in bags if b["pressure_mpa"] == row["pressure_mpa"] and abs(b["step_down_m"] - h) < 1e-9
                 and b["meta"].get("protocol") != "launch")
        assert b["fall"] and b["fall"]["mode"] == row["fall_mode"]
    from mike_ros.analysis.animation import _read_topics, _stamp_s

    d, _, _ = _read_topics(os.path.join(run, s["launch"]["bag"]), dict(mus="sim/muscles"))
    m = sorted(d["mus"], key=_stamp_s)
    rate = (m[-1].co2_used - m[0].co2_used) * 1e3 / (_stamp_s(m[-1]) - _stamp_s(m[0]))
    assert abs(rate - s["co2"]["g_per_s"]) < 1e-12


def test_optional_sections_omitted_with_a_reason(demo_run):
    from mike_ros.analysis.report import OPTIONAL_SECTIONS, demo_report

    s = {k: v for k, v in demo_run["summary"].items() if k != "report_claims"}
    for key, title in OPTIONAL_SECTIONS:
        if key not in s:
            assert f"- {title}: omitted, " in demo_run["report"]
    # an entry, when present, becomes a section whose values are claims
    s2 = dict(s, energy_ledger={"heel_strike_loss_j": 0.123456, "balanced": True})
    text, claims = demo_report(s2)
    assert "### Energy ledger" in text and "0.123456" in text
    assert any(v["key"] == "energy_ledger.heel_strike_loss_j" for c in claims for v in c["values"])


def test_studies_in_the_report_are_this_run_s_or_the_stored_file_s(demo_run):
    """The basin and the hip study are computed in the run (their stores exist, the walking fraction is
    the basin store's); the uncertainty bands are the stored file's, and the report says so."""
    import json as _json

    import pyarrow.parquet as pq

    from mike_ros.studies import mike_basin as mb

    s, report, run = demo_run["summary"], demo_run["report"], demo_run["dir"]
    b = s["mike_basin"]
    t = pq.read_table(os.path.join(run, "studies", "mike_basin"))
    code = t.column("outcome").to_numpy()
    assert t.num_rows == b["grid"] ** 2 == b["cells"]
    assert b["walk_fraction"] == float((code == mb.WALKS).sum() / b["cells"])
    assert f"It walks from {100 * b['walk_fraction']:.1f} % of the slice" in report
    h = s["hip_study"]
    assert len(h["rows"]) == len(h["pressures_mpa"]) * 2 and h["engine"]["trials"] == len(h["rows"])
    table = [ln for ln in report.splitlines() if ln.startswith("| fixed ") or ln.startswith("| equal ")]
    assert len(table) == len(h["rows"])
    for k in ("fixed", "equal"):
        v = h["verdicts"][k]
        assert f"Knee {k}: " in report and v["paper_threshold_relation"] in report
        walking = [r["hip_pressure_mpa"] for r in h["rows"] if r["knee_study"] == k and r["gait"]]
        assert v["lowest_stable_mpa"] == (min(walking) if walking else None)
    u = s["uncertainty"]
    with open(os.path.join(REPO, "docs", "mike_uncertainty_200.json"), encoding="utf-8") as f:
        d = _json.load(f)
    assert u["source"] == "stored" and u["samples"] == d["samples"] and u["threshold"]["p5"] == d["outputs"]["threshold_mpa"]["p5"]
    assert u["step_down"]["p95"] == d["outputs"]["max_step_down_m"]["p95"] * 1e3
    assert "Not computed in this run: these bands come from the stored study file" in report
    assert u["config_sha256"] == d["provenance"]["config_sha256"]
    # after a change of config/mike.yaml the report says that the stored bands are of another model
    from mike_ros.analysis.report import demo_report

    s2 = {k: v for k, v in s.items() if k != "report_claims"}
    s2["uncertainty"] = dict(u, same_config=False, config_sha256_now="0" * 64)
    assert "The config has changed since that study" in demo_report(s2)[0]
    assert ("The config has changed since that study" in report) == (not u["same_config"])


# ------------------------------------------------------------------------------------------------
# the pictures
# ------------------------------------------------------------------------------------------------
def test_report_pictures_are_real_images(demo_run):
    from PIL import Image

    run, report = demo_run["dir"], demo_run["report"]
    shown = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", report)
    for name in ("launch.gif", "step_down.gif", "fig9_joint_angles.png", "fig10_step_down_strip.png",
                 "step_down.png", "convergence.png", "mike_basin.png"):
        assert name in shown, name
    for name in shown:
        with Image.open(os.path.join(run, name)) as im:
            assert im.size[0] >= 400 and im.size[1] >= 200
            if name.endswith(".gif"):
                assert im.n_frames >= 20
                # the walker moves: first and last frames differ
                im.seek(0)
                a = im.convert("RGB").tobytes()
                im.seek(im.n_frames - 1)
                assert im.convert("RGB").tobytes() != a


def _by_stamp(frames):
    return {round(f["t"], 6): f for f in frames}


def _max_diff(a, b):
    import numpy as np

    common = [(f, b[k]) for k, f in a.items() if k in b]
    assert len(common) > 50, len(common)
    return max(float(np.max(np.abs(np.array(x["segments"]) - np.array(y["segments"])))) for x, y in common)


def test_walker_reconstruction_and_replay_match_markers(demo_run):
    """The two fallbacks give the stick figure sim/markers gives: the in-process re-simulation of the launch
    trial, and sim/walker + joint_states reconstructed, on every complete record of a trial that walked
    (level floor and step-downs; a record with gaps is never reconstructed, frames_from_bag re-simulates it)."""
    from mike_ros.analysis import animation as an

    path = os.path.join(demo_run["dir"], demo_run["summary"]["launch"]["bag"])
    d, _, _ = an._read_topics(path, dict(markers="sim/markers"))
    rep = an.frames_from_replay(path, fps=1000.0)
    assert rep["replay_section_diff"] < 1e-6
    assert _max_diff(_by_stamp(an.marker_frames(d["markers"])), _by_stamp(rep["frames"])) < 1e-6
    bags = os.path.join(demo_run["dir"], "bags")
    checked = []
    for name in sorted(os.listdir(bags)):
        if not name.endswith(".mcap"):
            continue
        d, _, _ = an._read_topics(os.path.join(bags, name), dict(markers="sim/markers", walker="sim/walker",
                                                                 js="joint_states", trial="experiment/trial",
                                                                 hs="sim/heel_strike"))
        if '"walked": false' in " ".join(m.data for m in d["trial"]) or not d["hs"]:
            continue  # a fall's last frames: the reconstruction assumes a locked stance knee (module doc)
        t_last = max(h.time for h in d["hs"])
        if not (an._covered(d["walker"], an._stamp_s, t_last) and an._covered(d["js"], an._stamp_s, t_last)):
            continue
        floor, _ = an.bag_floor(d["trial"])
        m, w = _by_stamp(an.marker_frames(d["markers"])), _by_stamp(an.reconstruct_from_walker(
            d["walker"], d["js"], an.geometry(), floor))
        if sum(k in w for k in m) > 50:
            assert _max_diff(m, w) < 1e-6, name
            checked.append(name)
    assert checked


# ------------------------------------------------------------------------------------------------
# the Foxglove layout
# ------------------------------------------------------------------------------------------------
def _layout_paths(layout):
    """(panel id, kind, message path) of every topic or field the layout references."""
    out = []
    for pid, cfg in layout["configById"].items():
        kind = pid.split("!")[0]
        if kind == "3D":
            out += [(pid, "topic", t) for t in cfg.get("topics", {})]
        elif kind in ("Plot", "StateTransitions"):
            out += [(pid, "field", p["value"]) for p in cfg.get("paths", [])]
        elif kind in ("Table", "RawMessages"):
            out.append((pid, "topic", cfg["topicPath"]))
        else:
            raise AssertionError(f"panel {pid}: no check for this panel kind")
    return out


def _resolve(msg, fields):
    """Follow Foxglove message-path fields (``a.b[2].c``) through a decoded message."""
    v = msg
    for part in fields:
        m = re.fullmatch(r"([A-Za-z_]\w*)((?:\[\d+\])*)", part)
        assert m, f"unsupported message-path part {part!r}"
        v = getattr(v, m.group(1))
        for idx in re.findall(r"\[(\d+)\]", m.group(2)):
            v = v[int(idx)]
    return v


def _panel_ids(node):
    if isinstance(node, str):
        return [node]
    return _panel_ids(node["first"]) + _panel_ids(node["second"])


def test_foxglove_layout_refers_to_what_the_demo_records(demo_run):
    from mike_ros.analysis.animation import _read_topics

    with open(LAYOUT, encoding="utf-8") as f:
        layout = json.load(f)
    assert sorted(_panel_ids(layout["layout"])) == sorted(layout["configById"])
    bag = os.path.join(demo_run["dir"], demo_run["summary"]["launch"]["bag"])
    refs = _layout_paths(layout)
    topics = sorted({r[2].split(".")[0] for r in refs})
    for need in ("/sim/markers", "/joint_states", "/valve_command", "/foot_switches", "/sim/heel_strike"):
        assert need in topics
    data, bag_topics, _ = _read_topics(bag, {t: t.lstrip("/") for t in topics})
    for t in topics:
        assert t in bag_topics, f"{t} is not a topic of {bag}: {bag_topics}"
        assert data[t], f"no decodable message on {t}"
    for pid, kind, path in refs:
        topic, *fields = path.split(".")
        for msg in data[topic][:5] + data[topic][-5:]:
            v = _resolve(msg, fields)
            if kind == "field":
                assert isinstance(v, (bool, int, float)), (pid, path, type(v))
    # the joint indices the plot uses are the joints it names
    js = data["/joint_states"][0]
    assert list(js.name) == ["hip", "knee_inner", "knee_outer"]
    # the 3D panel shows sim/markers in its display frame
    d3 = next(c for p, c in layout["configById"].items() if p.startswith("3D!"))
    assert d3["followTf"] == "world"
    frames = {mk.header.frame_id for ma in data["/sim/markers"] for mk in ma.markers}
    assert frames == {"world"}
