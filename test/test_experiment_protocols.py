"""The experiment protocols as pure code (mike_ros.experiments): the bisection and the trial sequence on a
scripted rig, and the in-process rig (plant + controller core) giving deterministic, order-independent
trials. No ROS."""

import math
import sys

import pytest

from mike_ros.errors import UserError
from mike_ros.experiments import (FallEvent, HeelStrikeEvent, Observation, Settings, bisect_step_down, edge_position,
                                  json_ready, run_protocol, step_down_sweep)


class ScriptedRig:
    """A rig whose walker survives step-downs up to ``limit_m`` and records the calls made to it."""

    def __init__(self, limit_m=0.0011, walks=True):
        self.limit_m, self.walks = limit_m, walks
        self.calls = []
        self.height = 0.0

    def begin_trial(self, name, meta):
        self.calls.append(("begin", name))

    def set_pressure(self, hip_mpa, knee_mpa=None):
        self.calls.append(("pressure", hip_mpa, knee_mpa))

    def reset(self, step_downs=()):
        self.calls.append(("reset",))
        self.height = 0.0
        for position_m, height_m in step_downs:
            self.calls.append(("step", position_m, height_m))
            self.height = height_m
        return 1.0

    def run(self, n_steps):
        self.calls.append(("run", n_steps))
        heel = [HeelStrikeEvent(time=1.0 + 0.5 * i, step=i, stance_leg="inner" if i % 2 else "outer",
                                section=[0.1, -0.5], step_length=0.13, step_period=0.5, hip_x=0.13 * i)
                for i in range(1, n_steps + 1)]
        if not self.walks:
            return Observation(1.0, heel[:2], FallEvent("knee buckle", 2, 2.2, "bent"))
        if self.height > self.limit_m:
            return Observation(1.0, heel[:13], FallEvent("forward", 13, 7.6, "fell"))
        return Observation(1.0, heel)

    def end_trial(self, result):
        self.calls.append(("end", result["walked"]))


def test_bisection_on_a_scripted_rig():
    rig = ScriptedRig(limit_m=0.0011)
    trials = []
    row = step_down_sweep(rig, 0.55, max_height_m=0.004, resolution_m=0.0001, steps_before=12, steps_after=10,
                          on_trial=trials.append)
    assert row["walks"] and not row["at_upper_bound"]
    assert row["max_step_down_m"] <= 0.0011 < row["first_fall_m"]
    assert row["first_fall_m"] - row["max_step_down_m"] <= 0.0001 * (1 + 1e-9)
    assert row["trials"] == len(trials)
    # the step-down sits mid-way through step 13: hip at heel strike 12 plus one step length
    assert row["step_down_x_m"] == pytest.approx(0.13 * 12 + 0.13)
    # every trial: begin, pressure, reset, (step-down), run, end -- in that order
    first = rig.calls[:5]
    assert [c[0] for c in first] == ["begin", "pressure", "reset", "run", "end"]
    assert [c[0] for c in rig.calls[5:11]] == ["begin", "pressure", "reset", "step", "run", "end"]
    assert trials[0]["step_down_m"] == 0.0 and trials[0]["bag"] == "step-down-sweep_0.550MPa_0.0000mm.mcap"


def test_the_sweep_returns_the_fall_of_the_smallest_failing_step_down():
    trials = []
    row = step_down_sweep(ScriptedRig(limit_m=0.0011), 0.55, max_height_m=0.004, resolution_m=0.0001,
                          on_trial=trials.append)
    failing = [t for t in trials if not t["walked"]]
    smallest = min(failing, key=lambda t: t["step_down_m"])
    assert smallest["step_down_m"] == row["first_fall_m"] and row["fall"] == smallest["fall"]
    assert row["fall"]["mode"] == "forward"
    up = step_down_sweep(ScriptedRig(limit_m=1.0), 0.55, max_height_m=0.004)
    assert up["at_upper_bound"] and up["fall"] is None and up["max_step_down_m"] == 0.004
    level = step_down_sweep(ScriptedRig(walks=False), 0.30)
    assert level["fall"]["mode"] == "knee buckle"  # no gait: the level-floor reference's fall


def test_bisect_step_down_is_the_plain_bisection():
    """The one bisection (also mike_gait.max_step_down's and the hip study's): largest survived height within
    the resolution of the smallest failing one, the fall of that one, every call counted."""
    calls = []

    def outcome(h):
        calls.append(h)
        return (h <= 0.00123), (None if h <= 0.00123 else {"mode": "knee collapse", "h": h})

    b = bisect_step_down(outcome, 0.02, 5e-5)
    assert b["max_step_down_m"] <= 0.00123 < b["first_fall_m"] <= b["max_step_down_m"] + 5e-5 * (1 + 1e-9)
    assert b["fall"] == {"mode": "knee collapse", "h": b["first_fall_m"]} and b["trials"] == len(calls)
    assert calls[0] == 0.02 and not b["at_upper_bound"]
    none = bisect_step_down(lambda h: (False, {"mode": "forward"}), 0.004, 0.001)
    assert none["max_step_down_m"] == 0.0 and none["first_fall_m"] == 0.001 and none["fall"] == {"mode": "forward"}


def test_reference_that_falls_and_settings_validation():
    row = step_down_sweep(ScriptedRig(walks=False), 0.30)
    assert row["walks"] is False and row["max_step_down_m"] is None and row["trials"] == 1
    with pytest.raises(UserError, match="protocol"):
        Settings(protocol="jump").validate()
    with pytest.raises(UserError, match="resolution"):
        Settings(resolution_m=0.01, max_height_m=0.004).validate()
    lines = []
    res = run_protocol(ScriptedRig(), Settings(protocol="step-down", pressures_mpa=(0.4, 0.55)), progress=lines.append)
    assert [r["survived"] for r in res["sweep"]] == [True, True]
    assert len(res["trials"]) == 4 and len(lines) == 4 and "0.400 MPa" in lines[0]
    js = json_ready(res)
    assert js["trials"][0]["heel_strikes"][0]["hip_x"] == pytest.approx(0.13)


def test_edge_position_without_hip_positions_uses_step_lengths():
    heel = [HeelStrikeEvent(time=i, step=i, stance_leg="inner", section=[0.1], step_length=0.1, step_period=0.5)
            for i in range(1, 4)]
    assert edge_position(dict(heel_strikes=heel), 2) == pytest.approx(0.25)
    with pytest.raises(UserError):
        edge_position(dict(heel_strikes=heel), 5)


@pytest.fixture(scope="module")
def rig():
    from mike_ros.experiments import InProcessRig

    return InProcessRig("mike", pressure_mpa=0.55)


def test_in_process_sweep_is_deterministic_and_order_independent(rig):
    s = Settings(protocol="step-down-sweep", pressures_mpa=(0.55,), resolution_m=0.0005, max_height_m=0.002)
    a = run_protocol(rig, s)
    row = a["sweep"][0]
    # the ROS graph gives ~1.2 mm at 0.55 MPa (test_experiment.py); bisection 0..2 mm to 0.5 mm
    assert row["walks"] and 0.5e-3 <= row["max_step_down_m"] <= 1.5e-3
    assert row["trials"] == len(a["trials"])
    falls = [t for t in a["trials"] if not t["walked"]]
    assert falls and all(t["fall"]["mode"] for t in falls)
    # every trial launches the same way: identical heel strikes before the step-down, bit for bit
    firsts = {tuple(t["heel_strikes"][0].section) for t in a["trials"]}
    assert len(firsts) == 1
    # a trial does not depend on what ran before it in the same rig
    b = run_protocol(rig, s)
    assert [t["theta"] for t in a["trials"]] == [t["theta"] for t in b["trials"]]
    assert a["sweep"] == b["sweep"]
    hs = a["trials"][0]["heel_strikes"]
    assert all(math.isfinite(h.hip_x) for h in hs)
    assert all(h2.hip_x > h1.hip_x for h1, h2 in zip(hs, hs[1:]))  # walking forward


def test_in_process_rig_sets_both_regulators(rig):
    """Fig. 11's axis is the hip regulator: the knee's can be held while the hip's is swept."""
    rig.set_pressure(0.45, knee_mpa=0.55)
    assert rig.plant.pressure_pa == pytest.approx(0.45e6) and rig.plant.knee_pressure_pa == pytest.approx(0.55e6)
    rig.set_pressure(0.35)  # no knee pressure given: the knee regulator follows the hip's
    assert rig.plant.knee_pressure_pa == pytest.approx(0.35e6)
    with pytest.raises(UserError):
        rig.set_pressure(0.55, knee_mpa=0.9)  # beyond the regulator (0.1-0.6 MPa): one-line refusal


def test_step_down_sweep_holds_the_knee_regulator(rig):
    """The protocol passes the knee pressure to the rig for every trial of the sweep."""
    seen = []
    real = rig.set_pressure

    def spy(hip_mpa, knee_mpa=None):
        seen.append((hip_mpa, knee_mpa))
        real(hip_mpa, knee_mpa)

    rig.set_pressure = spy
    from mike_ros.experiments import protocols

    try:
        protocols.step_down_sweep(rig, 0.45, max_height_m=0.002, resolution_m=0.001, steps_before=3, steps_after=3,
                                  knee_mpa=0.55)
    finally:
        del rig.set_pressure  # the module's shared rig gets its own method back
    assert seen and all(s == (0.45, 0.55) for s in seen)


def test_protocols_never_import_rclpy():
    import os
    import subprocess

    from conftest import REPO

    code = ("import sys, mike_ros.experiments, mike_ros.experiments.rigs, mike_ros.experiments.protocols; "
            "assert 'rclpy' not in sys.modules, 'rclpy imported'")
    subprocess.run([sys.executable, "-c", code], check=True, env=dict(os.environ, PYTHONPATH=REPO))
