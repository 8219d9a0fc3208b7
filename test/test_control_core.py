"""The control law and the controller core, driven with scripted inputs (no ROS)."""

import pytest

from mike_ros.control.feet_forward import FeetForwardController, ValveState
from mike_ros.control.valve_controller import ControllerParams, ValveControllerCore


def test_feet_forward_law_section_IV_B():
    c = FeetForwardController(knee_release_s=0.4)
    # inner contact: B on, A off, outer knees C off; C back on 400 ms later
    assert c.on_foot_switch("inner", True, 1.0) == ValveState(a=False, b=True, c=False, d=True)
    assert c.next_deadline() == pytest.approx(1.4)
    assert c.on_time(1.399) is None
    assert c.on_time(1.4) == ValveState(a=False, b=True, c=True, d=True)
    assert c.next_deadline() is None
    # repeated contact of the same leg and a release change nothing
    assert c.on_foot_switch("inner", True, 1.5) is None
    assert c.on_foot_switch("inner", False, 1.6) is None
    # mirror image on the outer contact: A on, B off, inner knees D off
    assert c.on_foot_switch("outer", True, 2.0) == ValveState(a=True, b=False, c=True, d=False)
    assert c.on_time(2.4) == ValveState(a=True, b=False, c=True, d=True)
    assert c.steps == 2


def test_early_step_extends_previous_knee():
    c = FeetForwardController(knee_release_s=0.4)
    c.on_foot_switch("outer", True, 0.0)  # D off until 0.4
    v = c.on_foot_switch("inner", True, 0.3)  # inner becomes stance before D is back: D on now
    assert v == ValveState(a=False, b=True, c=False, d=True)
    assert c.next_deadline() == pytest.approx(0.7)


def _timeline(core, samples, until=None, dt=0.001):
    """Feed (t, inner, outer) samples; call on_time at every dt in between like a node timer."""
    changes = []
    last = None
    for t, inner, outer in samples:
        out = core.on_sample(t, inner, outer)
        if out.valves != last:
            changes.append((round(t, 6), out.valves.as_tuple(), out.reason))
            last = out.valves
    return changes


def test_bouncing_contact_is_debounced_leading_edge():
    core = ValveControllerCore(ControllerParams(debounce_s=0.010))
    s = [(0.000, False, True), (0.100, False, True)]
    # inner foot lands at 0.2 and bounces for 4 ms; the first closure counts, at once
    s += [(0.200, True, True), (0.201, False, True), (0.202, True, True), (0.203, False, True), (0.204, True, True)]
    s += [(0.205 + 0.005 * i, True, True) for i in range(4)]
    s += [(0.230, True, False)]  # outer foot lifts
    ch = _timeline(core, s)
    assert ch[0] == (0.0, (False, False, True, True), "startup")
    assert ch[1] == (0.2, (False, True, False, True), "inner contact")
    assert len(ch) == 2  # no other valve change from the bounce
    assert core.law.steps == 1


def test_lockout_end_accepts_latest_state():
    core = ValveControllerCore(ControllerParams(debounce_s=0.010))
    core.on_sample(0.0, False, False)
    core.on_sample(0.100, True, False)  # accepted, lockout until 0.110
    core.on_sample(0.105, False, False)  # ignored (locked)
    assert core.next_deadline() == pytest.approx(0.110)
    core.on_time(0.110)
    assert core.accepted == (False, False)


def test_watchdog_silence_and_resync():
    p = ControllerParams(watchdog_timeout_s=0.5)
    core = ValveControllerCore(p)
    core.on_sample(0.0, False, True)
    core.on_sample(0.2, True, True)  # inner contact -> B on
    assert core.valves.b
    assert core.on_time(0.61) is not None  # the knee timer at 0.6
    out = core.on_time(0.75)  # 0.55 s of silence
    assert out is not None and out.reason.startswith("watchdog: foot-switch stream silent")
    assert out.valves == ValveState(False, False, True, True)
    assert any(level == "warn" for level, _ in out.log)
    # stream resumes: nothing until the next foot contact, then normal control
    assert core.on_sample(0.9, True, False).valves == ValveState(False, False, True, True)
    out = core.on_sample(1.2, True, True)
    assert out.reason == "outer contact" and out.valves == ValveState(True, False, True, False)


def test_implausible_streams():
    core = ValveControllerCore(ControllerParams(min_step_period_s=0.15, debounce_s=0.0))
    core.on_sample(0.0, False, False)
    core.on_sample(0.1, True, False)
    out = core.on_sample(0.15, False, True)  # alternating contacts 50 ms apart
    assert out.reason.startswith("watchdog: implausible") and core.safe
    core = ValveControllerCore(ControllerParams(max_double_support_s=1.0))
    core.on_sample(0.0, True, True)
    assert not core.on_sample(0.9, True, True).reason.startswith("watchdog")
    assert core.on_sample(1.1, True, True).reason.startswith("watchdog: implausible")
    core = ValveControllerCore()
    core.on_sample(1.0, True, False)
    assert core.on_sample(0.5, True, False).reason == "watchdog: time went backwards"


@pytest.mark.parametrize("field,value", [("knee_release_s", -0.4), ("debounce_s", 0.2), ("watchdog_timeout_s", 0.0),
                                         ("safe_valves", (True, False)), ("knee_release_s", "fast")])
def test_bad_parameters_have_a_reason(field, value):
    p = ControllerParams(**{field: value})
    reason = p.validate()
    assert reason and field in reason
    core = ValveControllerCore()
    assert core.set_params(p) == reason
    assert core.params == ControllerParams()


@pytest.mark.parametrize("lift_after", [0.002, 0.05, 0.3])
def test_launch_after_any_history_equals_a_fresh_start(lift_after):
    """A lift (both feet up) re-arms the controller: the launch that follows gives the same valves and
    deadline as for a fresh controller, whatever step, lockout or knee timer was under way."""
    p = ControllerParams()
    fresh = ValveControllerCore(p)
    fresh.on_sample(10.0 - 0.1, False, False)
    a = fresh.on_sample(10.0, True, False)
    used = ValveControllerCore(p)
    used.on_sample(9.0, True, False)
    used.on_sample(9.5, True, True)  # outer contact: D off, timer to 9.9
    used.on_sample(9.5 + lift_after / 2, False, True)
    lift = 9.5 + lift_after
    used.on_sample(lift, False, False)  # lifted (possibly inside a lockout or the min step period)
    b = used.on_sample(lift + 0.1, True, False)  # put down on the inner pair
    assert (a.valves, a.reason) == (b.valves, b.reason) == (ValveState(False, True, False, True), "inner contact")
    assert used.next_deadline() - (lift + 0.1) == pytest.approx(fresh.next_deadline() - 10.0)
    assert not used.safe
