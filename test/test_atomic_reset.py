"""A trial's step-down comes with its reset, in one call (issue 12, the flaky step-down trials).

A lockstep sim walks as soon as ``sim/reset`` has answered. The experiment used to send the step-down in
a second call, ``sim/inject_step_down``, which on a loaded machine reached the sim after the walker had
passed the edge ("step-down position 1.837 m is behind the walker (hip at 1.912 m)" in CI, and a NaN hip
position in the rig-equivalence test). The reset now carries the new floor: the plant validates it on a
scratch model before anything changes, and the experiment rig sends it in the ``Reset`` request."""

import pytest

from mike_ros.errors import UserError


@pytest.fixture(scope="module")
def plant():
    from mike_ros.simulation import MikePlant

    return MikePlant()


def test_reset_carries_the_floor_and_a_new_reset_levels_it(plant):
    plant.reset(t=0.1, step_downs=[(1.5, 0.002)])
    assert plant.model.floor.step_downs == ((1.5, 0.002),)
    assert plant.model.floor.height(1.6) == pytest.approx(-0.002)
    plant.reset(t=0.1)
    assert plant.model.floor.step_downs == ()


def test_a_step_down_behind_the_launched_walker_is_refused_and_nothing_changes(plant):
    plant.reset(t=0.1, step_downs=[(1.5, 0.001)])
    y, t, floor = plant.model.y.copy(), plant.t, plant.model.floor
    with pytest.raises(UserError, match="behind the launched walker"):
        plant.reset(t=5.0, step_downs=[(-0.5, 0.002)])
    with pytest.raises(UserError, match="negative"):
        plant.reset(t=5.0, step_downs=[(1.0, -0.002)])
    with pytest.raises(UserError, match="pairs"):
        plant.reset(t=5.0, step_downs=[("far", 0.002)])
    assert plant.t == t and plant.model.floor is floor and (plant.model.y == y).all()


def test_simplest_walker_refuses_step_downs_at_reset():
    from mike_ros.simulation import SimplestPlant

    with pytest.raises(UserError, match="simplest walker"):
        SimplestPlant().reset(step_downs=[(1.0, 0.001)])


def test_the_floor_at_reset_walks_as_a_step_down_injected_before_the_edge():
    """Same physics as before: resetting onto the lowered floor gives the heel strikes of a level reset
    followed by an injection ahead of the walker, bit for bit."""
    from mike_ros.control.valve_controller import ValveControllerCore
    from mike_ros.simulation import MikePlant, run_closed_loop

    def walk(atomic):
        plant = MikePlant()
        if atomic:
            plant.reset(t=0.1, step_downs=[(1.2, 0.001)])
        else:
            plant.reset(t=0.1)
            plant.inject_step_down(1.2, 0.001)
        heel = []
        run_closed_loop(plant, ValveControllerCore(), steps=14, launch_hold_s=0.1,
                        on_heel_strike=lambda hs: heel.append((hs.time, tuple(hs.section))))
        return heel

    a, b = walk(True), walk(False)
    assert len(a) >= 10 and a == b


def test_the_ros_rig_sends_the_step_down_inside_the_reset_request():
    """The graph rig makes one service call per reset, the step-down in it (no inject_step_down call)."""
    from types import SimpleNamespace

    from mike_ros.nodes.experiment_rig import RosRig

    sent = []

    class Req:
        def __init__(self, **kw):
            self.__dict__.update(kw)

    rig = RosRig.__new__(RosRig)
    rig.opened = SimpleNamespace(t_start_ns=None, pending=[], meta={}, t_launch=None, last_event_wall=None)
    rig.srv = dict(Reset=SimpleNamespace(Request=Req))
    rig.cli_reset = "reset-client"
    rig._call = lambda client, req, name: (sent.append((client, name, req)),
                                           SimpleNamespace(message="reset: launched at t = 3.5 s (lifted at 3.4 s)"))[1]
    rig._write_trial_msg = lambda *a, **k: None
    assert rig.reset(((1.837, 0.0015),)) == 3.5
    assert len(sent) == 1 and sent[0][1] == "sim/reset"
    assert sent[0][2].step_down_positions == [1.837] and sent[0][2].step_down_heights == [0.0015]
    assert not hasattr(RosRig, "inject_step_down")
