"""The node graph in separate processes: sim + controller over DDS walk Mike; lockstep determinism;
controller crash and restart mid-walk; malformed parameters refused at start-up. Tests wait for observed
events (heel strikes counted by helpers/watch.py, log lines), never for a guessed time."""

import json
import os
import signal
import sys
import time

import pytest

from conftest import MIKE_ROS, run
from observe import Lines, watch

# a lockstep sim is the graph's clock: its controller runs on it (mike_ros.launch_config's rule)
SIM_CLOCK = ("--ros-args", "-p", "use_sim_time:=true")


def _sim_args(tmp_path, name, *extra):
    stats = str(tmp_path / f"{name}.json")
    return [MIKE_ROS, "sim", "--ros-args", "-p", "time_mode:=lockstep", "-p", "exit_on_fall:=true",
            "-p", f"stats_file:={stats}", *extra], stats


def _walk(procs, tmp_path, name, steps, *extra, timeout=120, controller_args=SIM_CLOCK):
    ctl = procs.start([MIKE_ROS, "controller", *controller_args])
    args, stats = _sim_args(tmp_path, name, "-p", f"stop_after_steps:={steps}", *extra)
    sim = procs.start(args)
    out, err = sim.communicate(timeout=timeout)
    assert sim.returncode == 0, err[-2000:]
    procs.stop(ctl)
    with open(stats) as f:
        return json.load(f)


def test_lockstep_walks_100_steps_on_level_floor(procs, tmp_path):
    s = _walk(procs, tmp_path, "walk", 100)
    assert s["fall"] is None, s["fall"]
    assert s["steps"] == 100
    # a steady period-1 gait: the last steps repeat
    last = [h["section"][0] for h in s["heel_strikes"][-10:]]
    assert max(last) - min(last) < 1e-3
    periods = [h["step_period"] for h in s["heel_strikes"][-10:]]
    assert 0.3 < sum(periods) / 10 < 1.0
    assert s["missed_events"] is None  # lockstep: every sample is answered before time goes on


def test_lockstep_is_bit_for_bit_reproducible_under_load(procs, tmp_path):
    # on the simulation clock the controller's watchdog measures silence in simulated time, so no
    # wall-clock stall of a loaded machine can change what it commands
    a = _walk(procs, tmp_path, "a", 30)
    # the second run shares the machine with a CPU hog on each core
    hogs = [procs.start([sys.executable, "-c", "while True: pass"]) for _ in range(2)]
    b = _walk(procs, tmp_path, "b", 30)
    for h in hogs:
        procs.stop(h, signal.SIGKILL)
    assert a["steps"] == b["steps"] == 30
    assert [h["hex"] for h in a["heel_strikes"]] == [h["hex"] for h in b["heel_strikes"]]


def test_controller_killed_and_restarted_mid_walk(procs, tmp_path):
    """SIGKILL the controller once 20 heel strikes have been seen (not after a guessed time: on a loaded
    machine a fixed sleep saw 0 steps), restart it once the sim says it is waiting, and the walk goes on."""
    ctl = procs.start([MIKE_ROS, "controller", *SIM_CLOCK])
    args, stats = _sim_args(tmp_path, "restart", "-p", "stop_after_steps:=300",
                            "-p", "wait_for_subscribers:=[sim/heel_strike]")
    sim = procs.start(args)
    sim_err = Lines(sim.stderr, "sim")
    _, seen = watch(procs, "/sim/heel_strike=mike_ros/msg/HeelStrike")
    seen.wait("/sim/heel_strike 20", timeout=300)
    os.killpg(ctl.pid, signal.SIGKILL)
    ctl.wait()
    sim_err.wait("waiting for a ValveCommand", timeout=120)  # lockstep: the sim holds time, and says so
    ctl2 = procs.start([MIKE_ROS, "controller", *SIM_CLOCK])
    assert sim.wait(timeout=300) == 0, sim_err.join()[-2000:]
    c_out, c_err = procs.stop(ctl2)
    sim_err.join()
    with open(stats) as f:
        s = json.load(f)
    assert "waiting for the next foot contact" in c_err  # the new controller resynchronises
    # the physics decides: either it recovered and finished, or it fell, with the steps it made
    if s["fall"] is None:
        assert s["steps"] == 300
    else:
        assert s["fall"]["mode"] and 20 <= s["fall"]["steps"] < 300
    assert s["steps"] >= 20


@pytest.mark.parametrize("param,needle", [
    ("time_mode:=fast", "time_mode"),
    ("pressure_mpa:=0.9", "pressure"),
    ("model:=quadruped", "model"),
    ("sample_period_s:=-1", "sample_period_s"),
    ("config:=no_such_file.yaml", "no_such_file.yaml"),
])
def test_malformed_sim_parameters_refused(param, needle):
    r = run([MIKE_ROS, "sim", "--ros-args", "-p", param], timeout=60)
    assert r.returncode == 2, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and needle in lines[0] and "Traceback" not in r.stderr, r.stderr


def test_first_try_realtime_defaults(procs, tmp_path):
    """`mike-ros controller` and `mike-ros sim` with no arguments walk together in real time."""
    stats = tmp_path / "rt.json"
    ctl = procs.start([MIKE_ROS, "controller"])
    sim = procs.start([MIKE_ROS, "sim", "--ros-args", "-p", "stop_after_s:=6.0", "-p", f"stats_file:={stats}"])
    t0 = time.monotonic()
    out, err = sim.communicate(timeout=60)
    wall = time.monotonic() - t0
    procs.stop(ctl)
    assert sim.returncode == 0, err[-2000:]
    s = json.loads(stats.read_text())
    assert s["time_mode"] == "realtime" and s["fall"] is None
    assert s["steps"] >= 6  # about 0.55-1.2 s per step after the launch
    assert wall >= 6.0  # paced by the wall clock
    # paced by the wall clock, except for stalls of the machine, which slip (test_realtime_exec.py)
    assert 0.9 < s["sim_time_s"] / (s["wall_time_s"] - s["slipped_s"]) < 1.1


def test_simplest_walker_behind_the_same_contract(procs, tmp_path):
    """model:=simplest: the valve commands select the hip-spring setpoint side (Section III-C)."""
    s = _walk(procs, tmp_path, "simplest", 40, "-p", "model:=simplest", "-p", "k:=25.0")
    assert s["fall"] is None and s["steps"] == 40
    theta, theta_dot = s["heel_strikes"][-1]["section"]
    # the controlled gait stays close to the passive fixed point (0.1534, -0.1561), as Fig. 7 says
    assert abs(theta - 0.1534) < 0.02 and abs(theta_dot + 0.1561) < 0.02
