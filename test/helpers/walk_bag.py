"""Write a bag of an in-process closed-loop walk (no ROS graph): the sim's lockstep schedule with the
controller core, recorded as the sim node would publish it (foot_switches, valve_command, joint_states,
sim/heel_strike, sim/fall), with log times = simulation time. For pure tests of the bag analysis."""

from rclpy.serialization import serialize_message


def write_walk_bag(path, pressure_mpa=0.55, steps=40, floor_step_down=None, trial_end=None):
    """``trial_end``: a dict written as the experiment's /experiment/trial end record (event "end")."""
    from builtin_interfaces.msg import Time
    from sensor_msgs.msg import JointState

    from mike_ros.bag import BagWriter
    from mike_ros.control.valve_controller import ValveControllerCore
    from mike_ros.msg import Fall, FootSwitches, HeelStrike, ValveCommand
    from mike_ros.simulation import MikePlant, SimulationCore

    def stamp(t):
        ns = int(round(t * 1e9))
        return Time(sec=ns // 10**9, nanosec=ns % 10**9)

    plant = MikePlant(pressure_mpa=pressure_mpa)
    if floor_step_down:
        plant.inject_step_down(*floor_step_down)
    core = SimulationCore(plant, 0.05)
    ctl = ValveControllerCore()
    w = BagWriter(path)
    for topic, typ in (("/foot_switches", "mike_ros/msg/FootSwitches"), ("/valve_command", "mike_ros/msg/ValveCommand"),
                       ("/joint_states", "sensor_msgs/msg/JointState"), ("/sim/heel_strike", "mike_ros/msg/HeelStrike"),
                       ("/sim/fall", "mike_ros/msg/Fall")):
        w.add_topic(topic, typ)

    def put(topic, msg, t):
        ns = int(round(t * 1e9))
        w.write(topic, serialize_message(msg), ns, ns)

    def exchange(airborne=False):
        seq, t, inner, outer = core.next_sample(airborne)
        m = FootSwitches(inner=inner, outer=outer, seq=seq)
        m.header.stamp = stamp(t)
        put("/foot_switches", m, t)
        out = ctl.on_sample(t, inner, outer, seq)
        dl = ctl.next_deadline()
        core.apply(out.valves, dl)
        v = out.valves
        c = ValveCommand(hip_a=v.a, hip_b=v.b, knee_c=v.c, knee_d=v.d, foot_switch_seq=seq,
                         next_deadline=stamp(dl or 0.0), reason=str(out.reason))
        c.header.stamp = stamp(t)
        put("/valve_command", c, t)
        pos, vel = plant.joint_state()
        js = JointState(name=plant.joint_names, position=pos, velocity=vel, effort=[0.0] * len(pos))
        js.header.stamp = stamp(t)
        put("/joint_states", js, t)

    exchange(airborne=True)
    exchange()
    while core.fall is None and len(core.heel_strikes) < steps:
        n = len(core.heel_strikes)
        core.advance(core.next_stop())
        for hs in core.heel_strikes[n:]:
            m = HeelStrike(step=hs.step, stance_leg=hs.stance_leg, time=hs.time, model="mike",
                           section_names=hs.section_names, section=hs.section, step_length=hs.step_length,
                           step_period=hs.step_period, energy_before=hs.energy_before, energy_after=hs.energy_after)
            m.header.stamp = stamp(hs.time)
            put("/sim/heel_strike", m, hs.time)
        if core.fall is not None:
            mode, detail, tf, nsteps = core.fall
            fi = core.fall_info or dict(quantity="", value=float("nan"), margin=float("nan"))
            f = Fall(mode=mode, step=nsteps, time=tf, detail=detail, quantity=fi["quantity"], value=fi["value"],
                     margin=fi["margin"])
            f.header.stamp = stamp(tf)
            put("/sim/fall", f, tf)
        exchange()
    if trial_end is not None:
        import json

        from std_msgs.msg import String

        w.add_topic("/experiment/trial", "std_msgs/msg/String")
        t_end = plant.t
        put("/experiment/trial", String(data=json.dumps(dict(trial_end, event="end"))), t_end)
    w.close()
    return core
