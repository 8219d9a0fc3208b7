"""Nodes in separate processes over DDS, through their life: a shared params file with keys a node does
not declare, SIGINT at observed points of a lockstep walk, a second simulator on the domain, and a
recorder that must see every heel strike (``wait_for_subscribers``). Every wait is on an observed event
(a log line, a message counted by helpers/watch.py, a file), never a sleep."""

import json
import os
import signal

import pytest

from conftest import MIKE_ROS, PYTHON, REPO
from observe import Lines, watch

HS = "/sim/heel_strike=mike_ros/msg/HeelStrike"
FALL = "/sim/fall=mike_ros/msg/Fall"
DIRTY = ("Traceback", "RCLError", "Failed to publish log message", "rcl_shutdown already called")
SIM_CLOCK = ["-p", "use_sim_time:=true"]


def _clean(text, who):
    for bad in DIRTY:
        assert bad not in text, f"{who}: {bad!r} in its output:\n{text[-3000:]}"


def _start(procs, argv, name):
    p = procs.start(argv)
    return p, Lines(p.stderr, name)


def _stop(p, lines, send=True):
    """SIGINT to the process group (unless already sent: ``send=False``); the escalation (SIGTERM,
    SIGKILL) only if it does not end within 30 s, and then the test fails."""
    import subprocess

    from mike_ros.procgroup import stop

    if send:
        used = stop(p, timeouts=(30.0, 5.0, 5.0))
    else:
        try:
            p.wait(timeout=30.0)
            used = signal.SIGINT
        except subprocess.TimeoutExpired:
            used = stop(p, timeouts=(None, 5.0, 5.0))
    text = lines.join()
    assert used in (signal.SIGINT, None), f"{lines.name} needed {used!r} to stop:\n{text[-2000:]}"
    return p.returncode, text


def _wait(p, lines, timeout=300):
    """The exit code of ``p``; the test fails with its output if it does not end in time."""
    import subprocess

    try:
        return p.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        raise AssertionError(f"{lines.name} still running after {timeout} s:\n{lines.text()[-3000:]}") from None


def _lockstep_sim(procs, tmp_path, name, *extra):
    stats = tmp_path / f"{name}.json"
    p, err = _start(procs, [MIKE_ROS, "sim", "--ros-args", "-p", "time_mode:=lockstep", "-p", f"stats_file:={stats}",
                            "-p", "marker_rate_hz:=0.0", *SIM_CLOCK, *extra], f"sim {name}")
    return p, err, stats


# ------------------------------------------------------------------------------------------ item 5
def test_shared_params_file_with_undeclared_keys_ignored_with_one_warning(procs, tmp_path):
    """One ``/**:`` file for both nodes, with the other node's keys and standard qos_overrides: each
    node warns once (one line naming what it ignores) and they walk."""
    shared = tmp_path / "shared.yaml"
    shared.write_text(
        "/**:\n"
        "  ros__parameters:\n"
        "    use_sim_time: true\n"
        "    qos_overrides:\n"
        "      /foot_switches:\n"
        "        publisher:\n"
        "          reliability: reliable\n"
        "    knee_release_s: 0.4\n"           # the controller's
        "    pressure_mpa: 0.55\n"            # the sim's
        "    time_mode: lockstep\n"
        "    stop_after_steps: 5\n")
    stats = tmp_path / "shared.json"
    ctl, ctl_err = _start(procs, [MIKE_ROS, "controller", "--ros-args", "--params-file", str(shared)], "controller")
    sim, sim_err = _start(procs, [MIKE_ROS, "sim", "--ros-args", "--params-file", str(shared), "-p",
                                  f"stats_file:={stats}"], "sim")
    assert _wait(sim, sim_err) == 0, sim_err.join()
    rc, ctl_text = _stop(ctl, ctl_err)
    sim_text = sim_err.join()
    assert rc == 0, ctl_text
    assert json.loads(stats.read_text())["steps"] == 5
    qos_key = "qos_overrides./foot_switches.publisher.reliability"
    for text, foreign in ((sim_text, "knee_release_s"), (ctl_text, "pressure_mpa")):
        warned = [ln for ln in text.splitlines() if "does not declare" in ln]
        assert len(warned) == 1 and qos_key in warned[0] and foreign in warned[0], text
        assert "WARN" in warned[0] and "error" not in text
    assert "clock sim" in ctl_text  # use_sim_time from the shared file reached the controller


def test_misspelt_parameter_is_a_warning_and_the_node_runs(procs):
    """ROS convention (issue 12 item 5): a parameter a node does not declare, even a typo given with -p,
    is ignored with one warning line naming it; the node runs on."""
    ctl, err = _start(procs, [MIKE_ROS, "controller", "--ros-args", "-p", "knee_relase_s:=0.4"], "controller")
    line = err.wait("does not declare", timeout=300)
    assert "knee_relase_s" in line and "WARN" in line
    err.wait("feet-forward controller", timeout=60)  # it started
    rc, text = _stop(ctl, err)
    assert rc == 0 and text.count("does not declare") == 1, text
    _clean(text, "controller")


# ------------------------------------------------------------------------------------------ item 6
@pytest.mark.parametrize("point,order", [
    ("holding", "sim"),          # sim waiting for a controller (before any sample)
    ("step 1", "both"),          # right after the launch
    ("step 6", "sim"),           # mid-walk, the sim first
    ("step 12", "controller"),   # mid-walk, the controller first: the sim waits for an answer that never comes
    ("step 20", "both"),         # both at once, as a terminal's Ctrl-C does
    ("fallen", "both"),          # a fallen walker (frozen until a reset)
])
def test_sigint_during_lockstep_exits_cleanly(procs, tmp_path, point, order):
    """SIGINT at an observed point of a lockstep walk: both nodes exit 0, with no traceback, no RCLError
    and no 'Failed to publish log message to rosout'; the sim's stats are written."""
    extra = ["-p", "pressure_mpa:=0.2"] if point == "fallen" else []
    if point != "holding":  # the watcher must see every heel strike from the first
        extra += ["-p", "wait_for_subscribers:=[sim/heel_strike]"]
    sim, sim_err, stats = _lockstep_sim(procs, tmp_path, "sigint", *extra)
    if point == "holding":
        sim_err.wait("simulating 'mike' in lockstep mode", timeout=300)
        rc, text = _stop(sim, sim_err)
        assert rc == 0, text
        _clean(text, "sim")
        assert "stopped at t = " in text and json.loads(stats.read_text())["steps"] == 0
        return
    _, seen = watch(procs, HS, FALL)
    ctl, ctl_err = _start(procs, [MIKE_ROS, "controller", "--ros-args", *SIM_CLOCK], "controller")
    if point == "fallen":
        seen.wait("/sim/fall 1", timeout=300)
    else:
        seen.wait(f"/sim/heel_strike {int(point.split()[1])}", timeout=300)
    both = order == "both"
    if both:
        os.killpg(sim.pid, signal.SIGINT)
        os.killpg(ctl.pid, signal.SIGINT)
    first, second = ((ctl, ctl_err), (sim, sim_err)) if order == "controller" else ((sim, sim_err), (ctl, ctl_err))
    rc1, text1 = _stop(*first, send=not both)
    rc2, text2 = _stop(*second, send=not both)
    assert rc1 == 0 and rc2 == 0, (text1[-2000:], text2[-2000:])
    sim_text = text1 if first[0] is sim else text2
    _clean(text1, first[1].name)
    _clean(text2, second[1].name)
    assert "stopped at t = " in sim_text
    s = json.loads(stats.read_text())
    if point == "fallen":
        assert s["fall"] is not None
    else:
        assert s["steps"] >= int(point.split()[1])


# ------------------------------------------------------------------------------------------ item 13
def test_second_lockstep_sim_on_the_domain_is_refused(procs, tmp_path):
    """Rule: a lockstep sim refuses to run beside another sim (one error line, exit 2). The second one
    refuses as it starts; the first refuses as soon as it sees the second (a matched event)."""
    a, a_err, _ = _lockstep_sim(procs, tmp_path, "a")
    _, seen = watch(procs, HS)  # (it may miss the first heel strikes: it only has to see A walking)
    ctl, ctl_err = _start(procs, [MIKE_ROS, "controller", "--ros-args", *SIM_CLOCK], "controller")
    seen.wait("/sim/heel_strike 3", timeout=300)
    b, b_err, _ = _lockstep_sim(procs, tmp_path, "b")
    for p, err in ((b, b_err), (a, a_err)):
        assert _wait(p, err) == 2, err.join()
        text = err.join()
        errors = [ln for ln in text.splitlines() if "error:" in ln]
        assert len(errors) == 1 and errors[0].startswith("mike-ros sim: error: ") and "publishers on /" in errors[0] \
            and "lockstep simulation must be the only one" in errors[0], text
        _clean(text, err.name)
    _stop(ctl, ctl_err)


def test_second_realtime_sim_is_warned_about(procs, tmp_path):
    """Realtime mode: the sim runs on but says, in one warning line, that it is not alone."""
    a, a_err = _start(procs, [MIKE_ROS, "sim", "--ros-args", "-p", "marker_rate_hz:=0.0"], "sim a")
    a_err.wait("simulating 'mike' in realtime mode", timeout=300)
    b, b_err = _start(procs, [MIKE_ROS, "sim", "--ros-args", "-p", "marker_rate_hz:=0.0"], "sim b")
    line = b_err.wait("publishers on /", timeout=300)
    assert "WARN" in line and "not this walker's alone" in line
    a_err.wait("publishers on /", timeout=60)
    for p, err in ((b, b_err), (a, a_err)):
        rc, text = _stop(p, err)
        assert rc == 0, text
        _clean(text, err.name)


# ------------------------------------------------------------------------------------------ item 14
def test_recorder_started_first_gets_every_heel_strike_of_a_lockstep_walk(procs, tmp_path):
    """A recorder started before the sim: with wait_for_subscribers the sim holds the walker until the
    recorder's subscriptions are matched, so the bag has every heel strike from step 1 (issue 12 item 14:
    without it, recorders missed the first 1-17)."""
    from rclpy.serialization import deserialize_message

    from mike_ros.bag import BagReader
    from mike_ros.msg import HeelStrike

    bag = str(tmp_path / "walk.mcap")
    rec, rec_err = _start(procs, [PYTHON, "-m", "mike_ros.cli", "record", "-o", bag, "--topics", "/sim/heel_strike",
                                  "/foot_switches"], "record")
    rec_err.wait("recording /sim/heel_strike /foot_switches", timeout=300)
    ctl, ctl_err = _start(procs, [MIKE_ROS, "controller", "--ros-args", *SIM_CLOCK], "controller")
    sim, sim_err, stats = _lockstep_sim(procs, tmp_path, "rec", "-p", "stop_after_steps:=15", "-p",
                                        "wait_for_subscribers:=[sim/heel_strike,foot_switches=2]")
    assert _wait(sim, sim_err) == 0, sim_err.join()
    assert "subscribers matched: /sim/heel_strike (1), /foot_switches (2)" in sim_err.join()
    rc, rec_text = _stop(rec, rec_err)
    assert rc == 0, rec_text
    _stop(ctl, ctl_err)
    with BagReader(bag) as r:
        steps = [deserialize_message(m.data, HeelStrike).step for m in r.messages(["/sim/heel_strike"])]
        fs = r.topics["/foot_switches"].count
    s = json.loads(stats.read_text())
    assert steps == list(range(1, 16)) == [h["step"] for h in s["heel_strikes"]]
    assert fs > 15


def test_wait_for_subscribers_refuses_a_topic_the_sim_does_not_publish():
    from conftest import run

    r = run([MIKE_ROS, "sim", "--ros-args", "-p", "wait_for_subscribers:=[valve_command]"], timeout=300)
    lines = [ln for ln in r.stderr.splitlines() if "error:" in ln]
    assert r.returncode == 2 and len(lines) == 1 and "does not publish" in lines[0], r.stderr
    assert "Traceback" not in r.stderr
    r = run([MIKE_ROS, "sim", "--ros-args", "-p", "wait_for_subscribers:=[sim/heel_strike=0]"], timeout=300)
    assert r.returncode == 2 and "TOPIC=N" in r.stderr and "Traceback" not in r.stderr, r.stderr
