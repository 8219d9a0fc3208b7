"""`mike-ros analyze` on bags written in-process (no ROS graph): the least-squares fixed point of the
recorded steps reproduces mike_ros.analysis.mike_gait's Newton fixed point; a bag stripped to the
hardware-contract topics is analysed from foot switches and joint states and says what it reconstructed;
damaged and foreign input gives one clear line."""

import json
import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "helpers"))

from conftest import PYTHON, REPO, run  # noqa: E402
from walk_bag import write_walk_bag  # noqa: E402

from mike_ros.analysis.bag_analysis import analyze_bags  # noqa: E402
from mike_ros.bag import BagWriter, copy_bag  # noqa: E402

CLI = [PYTHON, "-m", "mike_ros.cli", "analyze"]
ENV = {"PYTHONPATH": REPO}


@pytest.fixture(scope="module")
def walk(tmp_path_factory):
    d = tmp_path_factory.mktemp("walk")
    path = str(d / "launch_0.550MPa.mcap")
    core = write_walk_bag(path, 0.55, steps=40)
    assert core.fall is None and len(core.heel_strikes) == 40
    return path


@pytest.fixture(scope="module")
def newton():
    from mike_ros.analysis.mike_gait import fixed_point
    from mike_ros.models.mike import load_params

    return fixed_point(load_params(), 0.55)


def test_fixed_point_from_recorded_steps_matches_newton(walk, newton):
    res, errors = analyze_bags([walk])
    assert not errors
    fit = next(f for f in res["fits"] if f["source"] == "truth")
    assert fit["coordinates"] == ["theta", "theta_dot", "swing_rate"]
    assert fit["n_pairs"] == 40 - 1 - 2  # launch transient (2 steps) left out
    diff = np.abs(np.array(fit["fixed_point"]) - newton["x"][:3])
    # stated tolerance: the fit's residual propagated to x* plus the recorded walk's distance to x*
    assert np.all(diff <= np.array(fit["tolerance"]) + 1e-6), (diff, fit["tolerance"])
    assert np.all(diff < 1e-4)
    assert abs(fit["max_abs_eig"] - newton["max_abs_eig"]) < 0.02  # 0.80 at 0.55 MPa
    bag = res["bags"][0]
    assert bag["source"] == "truth" and bag["walked"] is True
    assert 3 <= bag["steps_to_converge"] <= 12  # paper: convergence within about ten steps


def test_hardware_only_bag_reconstructs_theta_and_periods(walk, newton, tmp_path):
    hw = str(tmp_path / "launch_0.550MPa.mcap")
    copy_bag(walk, hw, topics=["/foot_switches", "/joint_states", "/valve_command"])
    r = run(CLI + [hw, "--json"], env=ENV, cwd=REPO)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    b = out["bags"][0]
    assert b["source"] == "hardware"
    assert len(b["times"]) == 40  # every heel strike found from the contact edges (the launch is not one)
    assert any("theta_hw" in s for s in b["reconstructed"])
    assert any("theta_dot" in s for s in b["not_reconstructed"])
    assert any("pressure" in s for s in b["not_reconstructed"])
    truth, _ = analyze_bags([walk])
    th_true = np.array(truth["bags"][0]["theta"])
    assert np.max(np.abs(np.array(b["theta"]) - th_true)) < 1e-5  # hip angle / 2 = theta on a level floor
    per_true = np.array(truth["bags"][0]["step_periods"])
    assert np.max(np.abs(np.array(b["step_periods"][1:]) - per_true[1:])) < 1e-6
    fit = next(f for f in out["fits"] if f["source"] == "hardware")
    assert fit["coordinates"] == ["theta_hw", "step_period"]
    assert abs(fit["fixed_point"][0] - newton["theta"]) < 1e-4
    assert abs(fit["fixed_point"][1] - newton["step_time"]) < 5e-3
    r2 = run(CLI + [hw], env=ENV, cwd=REPO)
    assert "not reconstructed" in r2.stdout and "reconstructed" in r2.stdout


def test_truncated_bag_is_analysed_with_a_warning(walk, tmp_path):
    data = open(walk, "rb").read()
    cut = str(tmp_path / "cut.mcap")
    with open(cut, "wb") as f:
        f.write(data[: int(len(data) * 0.6)])
    r = run(CLI + [cut, "--json"], env=ENV, cwd=REPO)
    assert r.returncode == 0, r.stderr
    assert "warning" in r.stderr
    out = json.loads(r.stdout)
    assert 5 <= len(out["bags"][0]["theta"]) < 40


def test_not_mcap_is_one_line_exit_2(tmp_path):
    p = tmp_path / "notes.mcap"
    p.write_text("this is not a bag\n")
    r = run(CLI + [str(p)], env=ENV, cwd=REPO)
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr


def test_missing_topics_and_unknown_type(tmp_path, walk):
    from rclpy.serialization import serialize_message
    from std_msgs.msg import String

    p = str(tmp_path / "other.mcap")
    with BagWriter(p) as w:
        w.add_topic("/chatter", "std_msgs/msg/String")
        w.add_topic("/foot_switches", "acme_msgs/msg/Switches", definition="bool left\nbool right\n")
        w.write("/chatter", serialize_message(String(data="hi")), 1, 1)
        w.write("/foot_switches", b"\x00\x01\x00\x00\x01\x00", 2, 2)
    r = run(CLI + [p], env=ENV, cwd=REPO)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr
    assert "acme_msgs/msg/Switches" in r.stderr or "nothing to analyse" in r.stderr
    # together with a good bag: the good one is analysed, the bad one named, exit 0
    r = run(CLI + [p, walk], env=ENV, cwd=REPO)
    assert r.returncode == 0, r.stderr
    assert "other.mcap" in r.stderr and "launch_0.550MPa.mcap" in r.stdout


def test_plots_are_written(walk, tmp_path):
    r = run(CLI + [walk, "--plot", str(tmp_path / "fig")], env=ENV, cwd=REPO)
    assert r.returncode == 0, r.stderr
    for name in ("convergence.png", "return_map.png"):
        assert os.path.getsize(tmp_path / "fig" / name) > 5000
