"""The controller alone on the hardware topic profile, driven by a scripted foot-switch stream as Mike's
I/O driver would send it (wall clock, 200 Hz, bouncing switches, one dropout): the exact valve timeline."""

import json
import os

from conftest import MIKE_ROS, PYTHON, REPO, run

HELPER = os.path.join(os.path.dirname(__file__), "helpers", "hw_stream.py")
HW_PROFILE = os.path.join(REPO, "config", "topics_hardware.yaml")


def _changes(cmds):
    out = []
    for c in cmds:
        if not out or c["valves"] != out[-1]["valves"]:
            out.append(c)
    return out


def test_hardware_profile_valve_timeline(procs):
    ctl = procs.start([MIKE_ROS, "controller", "--ros-args", "--params-file", HW_PROFILE])
    drv = procs.start([PYTHON, HELPER, "/mike/io/foot_switches", "/mike/io/valves"])
    out, err = drv.communicate(timeout=60)
    assert drv.returncode == 0, err
    cmds = json.loads(out.strip().splitlines()[-1])
    cout, cerr = procs.stop(ctl)
    ch = _changes(cmds)
    timeline = [(c["valves"], c["reason"].split(":")[0]) for c in ch]
    assert timeline == [
        ([False, False, True, True], "startup"),   # first sample: initialise, wait for a contact
        ([True, False, True, False], "outer contact"),  # A on, B off, inner knees D off
        ([True, False, True, True], "knee timer"),   # D back on 400 ms later
        ([False, True, False, True], "inner contact"),  # B on, A off, outer knees C off
        ([False, True, True, True], "knee timer"),   # C back on
        ([False, False, True, True], "watchdog"),  # dropout: safe state
        ([True, False, True, False], "outer contact"),  # resynchronised at the next contact
        ([True, False, True, True], "knee timer"),
    ], timeline
    # contact-triggered changes carry the stamp of the first closure (leading-edge debounce)
    for c, t in zip([ch[1], ch[3], ch[6]], [0.300, 0.900, 2.600]):
        assert abs(c["stamp"] - t) < 1e-6, (c, t)
    # the knee timer: 400 ms after the contact, on the wall clock. Never early; late only by the
    # transport/executor tail, which reaches tens of ms on this kind of machine (bench/dds_baseline.py)
    for c, t in zip([ch[2], ch[4], ch[7]], [0.700, 1.300, 3.000]):
        assert t - 1e-6 <= c["stamp"] < t + 0.15, (c, t)
    # the watchdog: 0.5 s after the last sample before the dropout (checked every 0.1 s), never early
    assert 1.495 + 0.5 - 1e-6 <= ch[5]["stamp"] < 1.495 + 0.5 + 0.3, ch[5]
    assert "silent" in ch[5]["reason"]
    assert "watchdog: valves to safe state" in cerr
    # one command per sample (the driver can use them as a heartbeat) and none lost
    assert len(cmds) >= 0.9 * (3.2 - 0.8) * 200


def test_malformed_controller_parameters_refused():
    for args, needle in [(["-p", "knee_release_s:=-0.4"], "knee_release_s"),
                         (["-p", "debounce_s:=abc"], "debounce_s"),
                         (["-p", "safe_valves:=[true]"], "safe_valves")]:
        r = run([MIKE_ROS, "controller", "--ros-args"] + args, timeout=30)
        assert r.returncode == 2, (args, r.stderr)
        lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
        assert len(lines) == 1 and needle in lines[0] and "Traceback" not in r.stderr, (args, r.stderr)
