"""The per-step API for the simulator node (issue 5): SimplestWalker."""


import pytest

from mike_ros.analysis.fixed_point import find_fixed_point
from mike_ros.analysis.stepmap import step_map
from mike_ros.errors import UserError
from mike_ros.models.simplest import SimplestParams, SimplestWalker


def run_steps(w, n, dt=0.01, t_max=200.0):
    events = []
    while len(events) < n and w.t < t_max:
        ev = w.advance(dt)
        if ev.kind == "heel_strike":
            events.append(ev)
        elif ev.kind != "none":
            return events, ev
    return events, None


def test_walker_steps_agree_with_the_step_map():
    w = SimplestWalker(gamma=0.004).reset(0.16, -0.16)
    ev = None
    while ev is None or ev.kind == "none":
        ev = w.advance(0.05)
    assert ev.kind == "heel_strike" and ev.stance_leg == 1
    r = step_map(0.16, -0.16, SimplestParams(gamma=0.004))
    assert abs(ev.theta - r.theta) < 1e-8 and abs(ev.theta_dot - r.theta_dot) < 1e-8
    assert abs(ev.time - r.step_time) < 1e-8


def test_passive_walker_keeps_walking_at_its_fixed_point():
    fp = find_fixed_point(SimplestParams(gamma=0.004))
    w = SimplestWalker(gamma=0.004).reset(fp.theta, fp.theta_dot)
    events, fail = run_steps(w, 20)
    assert fail is None and len(events) == 20
    assert abs(events[-1].theta - fp.theta) < 1e-6
    assert [e.stance_leg for e in events[:4]] == [1, 0, 1, 0]


def test_external_setpoint_selection_feet_forward():
    """Valve logic from outside: at each heel strike select the side that puts the new swing leg in front."""
    w = SimplestWalker(gamma=0.004, k=100, auto_setpoint=False).reset(0.2, -0.45)  # passive would fall forward
    w.set_setpoint_side(+1)  # stance A: B (swing) in front
    n = 0
    while n < 15 and w.t < 200:
        ev = w.advance(0.01)
        if ev.kind == "heel_strike":
            n += 1
            w.set_setpoint_side(+1 if ev.stance_leg == 0 else -1)
        else:
            assert ev.kind == "none", ev
    assert n == 15
    fp = find_fixed_point(SimplestParams(gamma=0.004, k=100))
    assert abs(ev.theta - fp.theta) < 1e-3


def test_wrong_side_or_passive_falls_forward():
    w = SimplestWalker(gamma=0.004, k=100, auto_setpoint=False).reset(0.2, -0.45)
    w.set_setpoint_side(-1)  # pulls the swing leg backwards
    _, fail = run_steps(w, 5)
    assert fail is not None and fail.kind in ("fall_forward", "running")
    w = SimplestWalker(gamma=0.004, k=0).reset(0.2, -0.45)
    _, fail = run_steps(w, 5)
    assert fail is not None and fail.kind in ("fall_forward", "running")
    assert w.advance(0.1).kind == fail.kind  # stays fallen


def test_fall_backward_and_bad_side():
    w = SimplestWalker(gamma=0.004).reset(0.4, -0.1)
    _, fail = run_steps(w, 1)
    assert fail.kind == "fall_backward"
    with pytest.raises(UserError):
        w.set_setpoint_side(2)


def test_hip_angle_body_frame():
    w = SimplestWalker(gamma=0.004, k=100).reset(0.15, -0.16)
    for _ in range(1000):
        if w.advance(0.01).kind == "heel_strike":
            break
    # right after a heel strike on leg B, the new swing leg A is behind: B in front of A
    assert w.stance_leg == 1 and w.hip_angle() > 0


def test_leg_angles_and_state_snapshot():
    w = SimplestWalker(gamma=0.004).reset(0.15, -0.16)
    a, b = w.leg_angles()
    assert a == pytest.approx(0.15) and b == pytest.approx(-0.15)  # A stance in front, B behind (phi = 2 theta)
    st = w.state()
    assert st["stance_leg"] == 0 and st["contact_force"] > 0 and st["fallen"] is None
