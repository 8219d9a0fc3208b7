"""`ros2 run mike_ros sim`: the simulator node, a thin shell over :mod:`mike_ros.simulation`.

Publishes (default names; see README's interface table) ``foot_switches`` (mike_ros/FootSwitches, on
every change and every sample), ``joint_states`` (sensor_msgs/JointState: hip, knee_inner, knee_outer),
``/clock``, ``sim/heel_strike``, ``sim/muscles``, ``sim/walker``, ``sim/fall`` and ``sim/markers``
(visualization_msgs/MarkerArray, frame ``world``: x forward, z up). Subscribes ``valve_command``.
Services ``sim/reset``, ``sim/inject_step_down``, ``sim/set_pressure``.

Time modes (parameter ``time_mode``):
- ``realtime``: paced by the wall clock (times ``real_time_factor``); valve commands act when they
  arrive; foot switches are published at ``foot_switch_rate_hz`` and at once on every change.
- ``lockstep``: as fast as possible and deterministic. The sim integrates to the next foot-switch change,
  the controller's declared ``next_deadline`` or the next stop (``sample_period_s``) and publishes its
  outputs there. Only where the controller could act (a foot-switch change, a fall, ``next_deadline``, the
  ``sample_due`` its watchdog declared; README "Lockstep") it publishes ``/clock`` and a sample and waits
  for the ValveCommand that echoes the sample's ``seq``; only that command is applied. So ``/clock``
  advances from sample to sample (4-6 per simulated second for Mike), the outputs carry exact stamps. Two runs with
  the same parameters give the same heel strikes, bit for bit, and the same as the in-process rig.

Start: the sim holds the walker until a controller subscribes and, with ``wait_for_subscribers``, until
the named outputs have matched subscribers (a recorder misses no heel strike). Alone: a second publisher
on ``foot_switches`` or ``sim/heel_strike`` (another simulator, a replayed bag) stops a lockstep sim with
one error line, exit 2; a realtime sim warns once per new publisher. Stop: SIGINT or SIGTERM ends the
loop at the next step, the stats are written and the node closes with a live context (exit 0).

Header stamps are simulation time [s] in both modes. ``stats_file`` (JSON, written at exit) holds the
heel strikes (floats as exact hex too), the fall, foot-switch-to-valve latencies and the real-time
factor: what the tests and ``bench/graph.py`` read.
"""

import json
import math
import os
import sys
import time

from geometry_msgs.msg import Point
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from visualization_msgs.msg import Marker, MarkerArray

from mike_ros.config import find_config
from mike_ros.control.feet_forward import ValveState
from mike_ros.errors import UserError
from mike_ros.msg import Fall, FootSwitches, HeelStrike, MuscleState, ValveCommand, WalkerState
from mike_ros.nodes._common import REALTIME_PARAMS, REALTIME_RULES, OneOf, OutputFile, Range, StoppableNode, \
    TopicName, apply_realtime, check_params, declare, parse_cli, reliable_qos, run_node, s_to_stamp, \
    warn_unknown_parameters
from mike_ros.simulation import SimulationCore, make_plant
from mike_ros.srv import InjectStepDown, Reset, SetPressure

PARAMS = {
    "model": ("mike", "walker model: 'mike' (SI, kneed, arc feet) or 'simplest' (paper eqs. (1)-(11))"),
    "config": ("mike.yaml", "model parameter file (config/ name or path) for model 'mike'"),
    "pressure_mpa": (0.55, "both regulators' pressure [MPa] (paper: 0.1-0.6 MPa; Fig. 9 at 0.55)"),
    "hip_pressure_mpa": (0.0, "hip regulator (groups A, B) [MPa], Fig. 11's axis; 0 = pressure_mpa"),
    "knee_pressure_mpa": (0.0, "knee regulator (extensors C, D) [MPa]; 0 = pressure_mpa"),
    "gamma": (0.004, "slope of the simplest walker [rad] (paper: 0.004)"),
    "k": (25.0, "hip stiffness of the simplest walker (dimensionless, eq. (10); paper: 25, 50, 100)"),
    "phi_sp": (0.3, "hip setpoint of the simplest walker [rad] (paper Section III-C: 0.3)"),
    "simplest_leg_length_m": (1.0, "leg length that sets the simplest walker's time unit sqrt(l/g) [m]"),
    "time_mode": ("realtime", "'realtime' (wall-clock paced) or 'lockstep' (deterministic, fast)"),
    "real_time_factor": (1.0, "realtime mode: simulated seconds per wall second"),
    "sample_period_s": (0.05, "lockstep mode: longest simulated time between two stops [s] (outputs published); a "
                              "stop is also a sample (a round trip) only where the controller could act on it: a "
                              "foot-switch change, its next_deadline or sample_due (at every stop if it declares none)"),
    "foot_switch_rate_hz": (200.0, "realtime mode: foot-switch sample rate [Hz] (plus every change)"),
    "joint_state_rate_hz": (100.0, "joint_states rate [Hz] of simulated time"),
    "marker_rate_hz": (25.0, "sim/markers rate [Hz] of simulated time (0 = off)"),
    "truth_rate_hz": (20.0, "sim/muscles and sim/walker rate [Hz] of simulated time"),
    "realtime_tick_s": (0.001, "realtime mode: integration/pacing tick [s] of wall time"),
    "max_catch_up_s": (0.02, "realtime mode: the most wall time the simulation catches up after a stall of the "
                             "machine [s]; the rest of a longer stall slips simulated time (stats: slips)"),
    "stop_after_steps": (0, "exit after this many heel strikes (0 = run on)"),
    "stop_after_s": (0.0, "exit at this simulated time [s] (0 = run on)"),
    "exit_on_fall": (False, "exit when the walker falls"),
    "stats_file": ("", "write a JSON summary here at exit (heel strikes, fall, latencies)"),
    "launch_hold_s": (0.1, "a reset lifts the walker and holds it this long [s] (feet off) before the launch"),
    "ack_resend_s": (0.5, "lockstep mode: re-send the pending sample after this wall time [s]"),
    "latency_budget_s": (0.050, "a contact whose valve answer takes longer than this is a missed event [s]"),
    "foot_switch_topic": ("foot_switches", "topic of mike_ros/FootSwitches output"),
    "valve_command_topic": ("valve_command", "topic of mike_ros/ValveCommand input"),
    "joint_state_topic": ("joint_states", "topic of sensor_msgs/JointState output"),
    "wait_for_subscribers": ([], "hold the walker until each of these output topics has a matched subscriber "
                                 "('TOPIC', or 'TOPIC=N' for N subscribers), e.g. [sim/heel_strike] for a "
                                 "recorder; as lockstep simulators wait for their clients"),
    **REALTIME_PARAMS,
}

GRAPH_CHECK_S = 0.25  # wall time between two looks for another simulator on the domain
FULL_SPIN_S = 0.02  # lockstep: wall time between two turns of the executor (services, graph events) in a wait
REFUSE_LINGER_S = 1.0  # a lockstep sim that found another stays visible this long before it exits


# What each parameter may be, and why (check_params: the same check for -p, --params-file and defaults).
RULES = {
    "model": OneOf("mike", "simplest"),
    "pressure_mpa": Range(0.1, 0.6, why="the regulator's range (paper IV-B), in MPa"),
    "gamma": Range(-0.2, 0.2, why="a small floor slope in rad (the paper's walkers: 0-0.02)"),
    "k": Range(0.0, 1000.0, why="dimensionless hip stiffness (paper: 0-100); stiffer, the hip's period is below "
                                "1 % of a step and the integrator only grinds"),
    "phi_sp": Range(-1.5, 1.5, why="a hip setpoint in rad within the legs' reach"),
    "simplest_leg_length_m": Range(0.05, 10.0, why="a walking leg's length (it sets the time unit sqrt(l/g))"),
    "time_mode": OneOf("realtime", "lockstep"),
    "real_time_factor": Range(0.0, 100.0, lo_open=True,
                              why="wall-clock pacing; faster than 100x use time_mode:=lockstep (as fast as possible)"),
    "sample_period_s": Range(1e-4, 0.2, why="lockstep stop spacing: below 0.1 ms only messages are simulated, above "
                                            "0.2 s a controller that declares no sample_due would starve its "
                                            "watchdog (0.5 s)"),
    "foot_switch_rate_hz": Range(10.0, 10000.0, why="the controller's 0.5 s watchdog needs several samples; above "
                                                    "10 kHz the samples only flood DDS (Mike's sampler: 200 Hz)"),
    "joint_state_rate_hz": Range(0.1, 10000.0),
    "marker_rate_hz": Range(0.0, 1000.0, why="0 = off"),
    "truth_rate_hz": Range(0.1, 10000.0),
    "realtime_tick_s": Range(1e-4, 0.02, why="the pacing tick: below 0.1 ms it busy-waits, above 20 ms the "
                                             "foot switches (200 Hz) lag"),
    "max_catch_up_s": Range(0.0, 1.0, lo_open=True, why="the longest stretch run without the controller's answers"),
    "stop_after_steps": Range(0, 10**7, integer=True, why="0 = run on"),
    "stop_after_s": Range(0.0, 1e7, why="simulated seconds, 0 = run on"),
    "stats_file": OutputFile(),
    "launch_hold_s": Range(0.0, 10.0, lo_open=True),
    "ack_resend_s": Range(0.01, 60.0),
    "latency_budget_s": Range(0.0, 1.0, lo_open=True),
    "foot_switch_topic": TopicName(),
    "valve_command_topic": TopicName(),
    "joint_state_topic": TopicName(),
    **REALTIME_RULES,
}

def _f2h(x):
    return float(x).hex() if isinstance(x, float) and math.isfinite(x) else repr(x)


def _declare_string_list(node, name, description):
    """A string-array parameter whose default is the empty list (rclpy cannot infer a type from [])."""
    from rcl_interfaces.msg import ParameterDescriptor
    from rclpy.exceptions import InvalidParameterTypeException, ParameterUninitializedException
    from rclpy.parameter import Parameter

    try:
        node.declare_parameter(name, Parameter.Type.STRING_ARRAY,
                               ParameterDescriptor(description=description, read_only=True))
        return list(node.get_parameter(name).value)
    except ParameterUninitializedException:
        return []
    except InvalidParameterTypeException:
        raise UserError(f"parameter '{name}' must be a list of strings ({description}); "
                        f"e.g. -p {name}:=[sim/heel_strike]") from None


class SimNode(StoppableNode, Node):
    """The simulator: integrates the plant between foot-switch samples and answers to valve commands
    (see the module docstring for the two time modes)."""

    def __init__(self):
        super().__init__("mike_sim")
        warn_unknown_parameters(self, PARAMS)
        v = {name: _declare_string_list(self, name, desc) if default == [] else
             declare(self, name, default, desc, read_only=True) for name, (default, desc) in PARAMS.items()}
        self.v = check_params(v, RULES)
        if v["model"] == "mike":
            find_config(v["config"])
        if v["hip_pressure_mpa"] < 0 or v["knee_pressure_mpa"] < 0:
            raise UserError("parameters hip_pressure_mpa and knee_pressure_mpa must be >= 0 (0 = pressure_mpa)")
        plant = make_plant(v["model"], config=v["config"], pressure_mpa=v["pressure_mpa"], gamma=v["gamma"],
                           k=v["k"], phi_sp=v["phi_sp"], leg_length_m=v["simplest_leg_length_m"],
                           hip_pressure_mpa=v["hip_pressure_mpa"] or None,
                           knee_pressure_mpa=v["knee_pressure_mpa"] or None)
        self.core = SimulationCore(plant, v["sample_period_s"])
        self.plant = plant
        self.lockstep = v["time_mode"] == "lockstep"
        rel = reliable_qos(100)
        self.pub_fs = self.create_publisher(FootSwitches, v["foot_switch_topic"], rel)
        self.pub_js = self.create_publisher(JointState, v["joint_state_topic"], 10)
        self.pub_clock = self.create_publisher(Clock, "/clock", QoSProfile(depth=10,
                                               reliability=ReliabilityPolicy.BEST_EFFORT))
        # experiments and recorders read every one of these. A reliable keep-last writer overwrites samples a
        # slow reader has not acknowledged: at 200x real time sim/walker runs at ~4000 messages/s, so a depth
        # of 100 was 25 ms of buffering, and under load the experiment lost the sample of a heel strike (a
        # NaN hip position). 2000 is 0.5 s of wall time at that rate, a few hundred kB.
        every = reliable_qos(2000)
        self.pub_hs = self.create_publisher(HeelStrike, "sim/heel_strike", every)
        self.pub_mus = self.create_publisher(MuscleState, "sim/muscles", every)
        self.pub_walker = self.create_publisher(WalkerState, "sim/walker", every)
        self.pub_fall = self.create_publisher(Fall, "sim/fall", every)
        self.pub_markers = self.create_publisher(MarkerArray, "sim/markers", 10)
        self.sub_cmd = self.create_subscription(ValveCommand, v["valve_command_topic"], self.on_command, rel)
        self._cmd_wait_set = None
        self._next_full_spin = 0.0
        outputs = [self.pub_fs, self.pub_js, self.pub_clock, self.pub_hs, self.pub_mus, self.pub_walker,
                   self.pub_fall, self.pub_markers]
        self.awaited_subscribers = self.parse_wait_for_subscribers(v["wait_for_subscribers"],
                                                                   {p.topic_name: p for p in outputs})
        # topics only a simulator publishes: a second publisher there is a second simulator (or a bag
        # replayed onto the live graph), whose samples the controller answers too. The graph is polled,
        # and a subscription to our own heel strikes reports every publisher it ever matched (a matched
        # event), so that a second sim that lived only a moment is not missed either.
        self.exclusive_topics = [self.pub_fs.topic_name, self.pub_hs.topic_name]
        self.next_graph_check = 0.0
        self.others_warned = 0
        self.peers_matched = 0
        self.create_subscription(HeelStrike, self.pub_hs.topic_name, lambda _msg: None,
                                 QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT),
                                 event_callbacks=SubscriptionEventCallbacks(matched=self.on_peer_matched))
        self.create_service(Reset, "sim/reset", self.on_reset)
        self.create_service(InjectStepDown, "sim/inject_step_down", self.on_step_down)
        self.create_service(SetPressure, "sim/set_pressure", self.on_set_pressure)
        self.acked_seq = 0
        self.awaited_seq = None
        self.pending_cmd = None
        self.launch_pending = True
        self.lift_t = plant.t
        plant.reset(t=plant.t + v["launch_hold_s"])
        self.next_pub = dict(js=0.0, truth=0.0, markers=0.0, fs=0.0)
        self.sent_edges = {}  # seq -> wall time of a contact-change sample awaiting its answer
        self.latency_log = []  # (wall time of the contact sample [CLOCK_MONOTONIC s], latency [s], seq)
        self.slips = []  # (simulated time [s], slipped wall time [s]) of each stall not caught up
        self.commands = 0
        self.round_trips = []  # lockstep: wall time [s] from a sample's publication to its answer
        self.fall_published = False
        self.done = False
        self.wall_start = None
        self.cpu_start = None
        self.seq_start = 0
        self.stops_start = 0
        self.sim_start = plant.t
        # a sim started beside a running one has discovered it while its plant was being built: look now,
        # before anything is published (every attribute is set: the check may spin)
        self.check_alone(force=True)
        apply_realtime(self, v["realtime_priority"], v["lock_memory"])
        self.get_logger().info(
            f"simulating '{v['model']}' in {v['time_mode']} mode"
            + (f" at {v['pressure_mpa']:.2f} MPa" if v["model"] == "mike" else f", k = {v['k']}")
            + f"; waiting for valve commands on '{v['valve_command_topic']}'")

    # ---------------------------------------------------------------- inputs
    def on_command(self, msg):
        now = time.monotonic()  # the answer's arrival (the latency's end), before any work on it
        self.commands += 1
        valves = ValveState(msg.hip_a, msg.hip_b, msg.knee_c, msg.knee_d)
        deadline = msg.next_deadline.sec + msg.next_deadline.nanosec * 1e-9
        due = msg.sample_due.sec + msg.sample_due.nanosec * 1e-9
        seq = msg.foot_switch_seq
        for s in [s for s in self.sent_edges if s <= seq]:
            t_pub = self.sent_edges.pop(s)
            self.latency_log.append((t_pub, now - t_pub, s))
        if self.lockstep:
            if self.awaited_seq is not None and seq == self.awaited_seq:
                self.pending_cmd = (valves, deadline, due)
                self.acked_seq = seq
        else:
            self.core.apply(valves, deadline, due)
            self.acked_seq = max(self.acked_seq, seq)

    def on_reset(self, req, resp):
        lift_t = self.plant.t
        try:
            xs, hs = list(req.step_down_positions), list(req.step_down_heights)
            if len(xs) != len(hs):
                raise UserError(f"reset: {len(xs)} step_down_positions but {len(hs)} step_down_heights; give one "
                                "height per position")
            # lifted now, put down launch_hold_s later: every launch looks the same to the controller,
            # whatever state the last trial left it in (debounce lockouts expire, the law re-arms). The
            # step-downs come with the launch: the walker cannot pass an edge before it exists.
            self.plant.reset(req.preset, list(req.section), t=lift_t + self.v["launch_hold_s"],
                             step_downs=list(zip(xs, hs)))
        except UserError as exc:
            resp.success, resp.message = False, str(exc)
            return resp
        self.core.heel_strikes.clear()
        self.core.fall = None
        self.fall_published = False
        self.launch_pending = True
        self.lift_t = lift_t
        resp.success, resp.message = True, f"reset: launched at t = {self.plant.t!r} s (lifted at {lift_t!r} s)"
        if xs:
            resp.message += "; step-downs " + ", ".join(f"{h * 1000:.4g} mm at x = {x:.3f} m" for x, h in zip(xs, hs))
        self.get_logger().info(resp.message)
        return resp

    def on_step_down(self, req, resp):
        try:
            self.plant.inject_step_down(req.position, req.height)
        except UserError as exc:
            resp.success, resp.message = False, str(exc)
            return resp
        resp.success, resp.message = True, f"step-down of {req.height * 1000:.1f} mm at x = {req.position:.3f} m"
        self.get_logger().info(resp.message)
        return resp

    def on_set_pressure(self, req, resp):
        # pressure sets both regulators; hip_pressure / knee_pressure (> 0) set one each and win
        hip = req.hip_pressure if req.hip_pressure > 0 else None
        knee = req.knee_pressure if req.knee_pressure > 0 else None
        both = req.pressure if req.pressure > 0 or (hip is None and knee is None) else None
        try:
            self.plant.set_pressure(both, hip_pa=hip, knee_pa=knee)
        except UserError as exc:
            resp.success, resp.message = False, str(exc)
            return resp
        if hasattr(self.plant, "knee_pressure_pa"):
            resp.message = (f"regulators at hip {self.plant.pressure_pa / 1e6:.3f} MPa, "
                            f"knee {self.plant.knee_pressure_pa / 1e6:.3f} MPa")
        else:
            resp.message = f"regulator at {req.pressure / 1e6:.3f} MPa"
        resp.success = True
        self.get_logger().info(resp.message)
        return resp

    # ---------------------------------------------------------------- outputs
    def publish_sample(self, airborne=False, edge=False, t=None):
        seq, t, inner, outer = self.core.next_sample(airborne, t)
        stamp = s_to_stamp(t)
        self.pub_clock.publish(Clock(clock=stamp))
        m = FootSwitches(inner=inner, outer=outer, seq=seq)
        m.header.stamp = stamp
        if edge:
            self.sent_edges[seq] = time.monotonic()
        self.pub_fs.publish(m)
        return seq

    def publish_state(self, res, force=False):
        t = self.plant.t
        stamp = s_to_stamp(t)
        for hs in res.heel_strikes if res is not None else ():
            m = HeelStrike(step=hs.step, stance_leg=hs.stance_leg, time=hs.time,
                                       model=self.plant.model_name, section_names=hs.section_names,
                                       section=hs.section, step_length=hs.step_length,
                                       step_period=hs.step_period, energy_before=hs.energy_before,
                                       energy_after=hs.energy_after)
            m.header.stamp = s_to_stamp(hs.time)
            self.pub_hs.publish(m)
        if self.core.fall is not None and not self.fall_published:
            mode, detail, tf, steps = self.core.fall
            fi = self.core.fall_info or dict(quantity="", value=float("nan"), margin=float("nan"))
            m = Fall(mode=mode, step=steps, time=tf, detail=detail, quantity=fi["quantity"], value=fi["value"],
                     margin=fi["margin"])
            m.header.stamp = s_to_stamp(tf)
            self.pub_fall.publish(m)
            self.fall_published = True
            self.get_logger().warn(f"the walker fell ({mode}) after {steps} steps at t = {tf:.3f} s: {detail}")
        v = self.v
        # the periodic outputs are built only for topics somebody subscribes to (a count lookup costs ~2 us,
        # building and serialising them ~0.1 ms per stop); their rate schedule runs on regardless
        listened = (lambda pub: pub.get_subscription_count() > 0)
        if force or t >= self.next_pub["js"]:
            self.next_pub["js"] = t + 1.0 / v["joint_state_rate_hz"]
            if listened(self.pub_js):
                pos, vel = self.plant.joint_state()
                js = JointState(name=self.plant.joint_names, position=pos, velocity=vel, effort=[0.0] * len(pos))
                js.header.stamp = stamp
                self.pub_js.publish(js)
        # also at every heel strike: the walker's hip position there places the experiments' step-downs
        if force or t >= self.next_pub["truth"] or (res is not None and res.heel_strikes):
            self.next_pub["truth"] = t + 1.0 / v["truth_rate_hz"]
            if listened(self.pub_mus):
                mus = MuscleState(**self.plant.muscles())
                mus.header.stamp = stamp
                self.pub_mus.publish(mus)
            if listened(self.pub_walker):
                w = self.plant.walker()
                wm = WalkerState(model=self.plant.model_name, time=t, fallen=self.plant.fallen, **w)
                wm.header.stamp = stamp
                self.pub_walker.publish(wm)
        if v["marker_rate_hz"] > 0 and (force or t >= self.next_pub["markers"]):
            self.next_pub["markers"] = t + 1.0 / v["marker_rate_hz"]
            if listened(self.pub_markers):
                self.pub_markers.publish(self.markers(stamp))

    def markers(self, stamp):
        legs = Marker(ns="walker", id=0, type=Marker.LINE_LIST, action=Marker.ADD)
        legs.header.frame_id = "world"
        legs.header.stamp = stamp
        legs.scale.x = 0.02
        legs.color.r, legs.color.g, legs.color.b, legs.color.a = 0.1, 0.3, 0.9, 1.0
        legs.pose.orientation.w = 1.0
        for (x0, z0), (x1, z1) in self.plant.segments():
            legs.points.append(Point(x=float(x0), y=0.0, z=float(z0)))
            legs.points.append(Point(x=float(x1), y=0.0, z=float(z1)))
        return MarkerArray(markers=[legs])

    # ---------------------------------------------------------------- loops
    def check_done(self):
        v = self.v
        if v["stop_after_steps"] and len(self.core.heel_strikes) >= v["stop_after_steps"]:
            return True
        if v["stop_after_s"] and self.plant.t >= v["stop_after_s"] - 1e-12:
            return True
        if v["exit_on_fall"] and self.core.fall is not None:
            return True
        return False

    def wait_ack(self, seq):
        """Lockstep: spin until the controller answers sample ``seq``; re-send it if it seems lost."""
        self.awaited_seq = seq
        t0 = last_send = time.monotonic()
        warned = False
        while self.running() and self.acked_seq < seq:
            if time.monotonic() >= self._next_full_spin:
                # every FULL_SPIN_S the node's other callbacks (services, graph events) get their turn
                self._next_full_spin = time.monotonic() + FULL_SPIN_S
                self.spin_once(timeout_sec=0)
            else:
                self.take_command(timeout_s=0.05)
            self.check_alone()  # (a second sim's samples make the controller answer out of turn)
            now = time.monotonic()
            if self.acked_seq < seq and now - last_send > self.v["ack_resend_s"]:
                self.core.seq -= 1  # same seq, same instant: a restarted controller picks it up
                self.publish_sample()
                last_send = now
                if not warned and now - t0 > 2.0:
                    self.get_logger().warn(f"lockstep: waiting for a ValveCommand answering sample {seq} on "
                                           f"'{self.v['valve_command_topic']}' (is the controller running?)")
                    warned = True
        if self.pending_cmd is not None:
            self.core.apply(*self.pending_cmd)
            self.pending_cmd = None
        self.awaited_seq = None
        self.round_trips.append(time.monotonic() - t0)

    def take_command(self, timeout_s):
        """Lockstep's wait for the answer: take a ValveCommand straight from its subscription, waiting (up
        to ``timeout_s``) on that subscription alone. The executor's wait rebuilds, in Python, a wait set of
        every entity of the node (publishers' events, services, parameter services) each time."""
        from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

        sub = self.sub_cmd
        info = sub.handle.take_message(sub.msg_type, sub.raw)
        if info is None:
            if self._cmd_wait_set is None:
                self._cmd_wait_set = _rclpy.WaitSet(1, 0, 0, 0, 0, 0, self.context.handle)
            ws = self._cmd_wait_set
            ws.clear_entities()
            ws.add_subscription(sub.handle)
            ws.wait(int(timeout_s * 1e9))
            info = sub.handle.take_message(sub.msg_type, sub.raw)
        if info is not None:
            self.on_command(info[0])

    def launch(self):
        """A hand launch: lifted at ``lift_t`` (a sample with both feet up), put down ``launch_hold_s``
        later (the stance foot's contact, the first sample of the new trial)."""
        self.launch_pending = False
        if self.lockstep:
            self.wait_ack(self.publish_sample(airborne=True, t=self.lift_t))
            self.wait_ack(self.publish_sample(edge=True))
        else:
            self.publish_sample(airborne=True, t=self.lift_t)
            self.publish_sample(edge=True)
        self.publish_state(None, force=True)

    def parse_wait_for_subscribers(self, entries, publishers):
        """``wait_for_subscribers`` entries -> [(publisher, matched subscribers needed)]; one error line
        for a topic the sim does not publish or a bad count."""
        out = []
        for entry in entries:
            topic, sep, count = str(entry).strip().rpartition("=")
            if not sep:
                topic, count = count, "1"
            try:
                n = int(count)
            except ValueError:
                n = 0
            if n < 1:
                raise UserError(f"parameter wait_for_subscribers: bad entry {entry!r}; use 'TOPIC' or 'TOPIC=N' "
                                f"with N >= 1, e.g. sim/heel_strike=1")
            try:
                full = self.resolve_topic_name(topic)
            except Exception:
                full = None
            if full not in publishers:
                raise UserError(f"parameter wait_for_subscribers: the sim does not publish {topic!r}; its outputs: "
                                f"{', '.join(sorted(publishers))}")
            out.append((publishers[full], n))
        return out

    def on_peer_matched(self, info):
        self.peers_matched = max(self.peers_matched, info.total_count - 1)  # minus our own publisher
        self.next_graph_check = 0.0

    def check_alone(self, force=False):
        """Look (every GRAPH_CHECK_S of wall time) for another publisher on the sim's own outputs. The
        rule: in lockstep that is an error (one line, exit 2): two simulators driving one controller give
        heel strikes that are neither's alone. In realtime mode: one warning line each time their number
        grows, and the sim runs on."""
        now = time.monotonic()
        if now < self.next_graph_check and not force:
            return
        self.next_graph_check = now + GRAPH_CHECK_S
        for topic in self.exclusive_topics:
            infos = self.get_publishers_info_by_topic(topic)
            n = len(infos)
            if topic == self.pub_hs.topic_name:
                n = max(n, 1 + self.peers_matched)
            if n <= 1:
                continue
            me = (self.get_namespace().rstrip("/") + "/" + self.get_name())
            names = sorted({(i.node_namespace.rstrip("/") + "/" + i.node_name) for i in infos})
            what = (f"{n} publishers on {topic} (nodes {', '.join(names)}; this one is {me}): another "
                    f"simulator, or a bag replayed, on ROS domain {self.context.get_domain_id()}")
            if self.lockstep:
                # stay visible a moment (holding time, publishing nothing) so that the other sim sees this
                # one too and refuses as well, even if it only just started
                t_end = time.monotonic() + REFUSE_LINGER_S
                while self.context.ok() and time.monotonic() < t_end:
                    self.spin_once(timeout_sec=0.05)
                raise UserError(f"{what}; a lockstep simulation must be the only one on its domain: stop the "
                                f"other or give each its own ROS_DOMAIN_ID")
            if n > self.others_warned:
                self.others_warned = n
                self.get_logger().warn(f"{what}; the controller answers all of them, so this walk is not "
                                       f"this walker's alone")

    def subscribers(self, pub):
        """Matched subscriptions of one of our publishers, not counting the sim's own (heel strikes)."""
        return pub.get_subscription_count() - (1 if pub is self.pub_hs else 0)

    def missing_subscribers(self):
        return [f"{p.topic_name} ({self.subscribers(p)}/{n})" for p, n in self.awaited_subscribers
                if self.subscribers(p) < n]

    def wait_for_controller(self):
        """Hold the walker (as a person holds Mike before the launch) until a controller listens and every
        subscriber named in ``wait_for_subscribers`` is matched."""
        t0 = time.monotonic()
        warned = False
        while self.running() and (self.pub_fs.get_subscription_count() == 0 or self.missing_subscribers()):
            self.spin_once(timeout_sec=0.05)
            self.check_alone()
            if not warned and time.monotonic() - t0 > 3.0:
                missing = self.missing_subscribers()
                self.get_logger().warn(
                    "holding the walker until "
                    + (f"a controller subscribes to '{self.v['foot_switch_topic']}'"
                       if self.pub_fs.get_subscription_count() == 0 else "")
                    + (" and " if missing and self.pub_fs.get_subscription_count() == 0 else "")
                    + (f"wait_for_subscribers are matched: {', '.join(missing)}" if missing else ""))
                warned = True
        self.check_alone(force=True)
        if self.awaited_subscribers and self.running():
            self.get_logger().info("subscribers matched: " + ", ".join(
                f"{p.topic_name} ({self.subscribers(p)})" for p, _n in self.awaited_subscribers))
        # discovery completes per endpoint: let the controller's publisher match us too
        t1 = time.monotonic()
        while self.running() and self.count_publishers(self.v["valve_command_topic"]) == 0 \
                and time.monotonic() - t1 < 5.0:
            self.spin_once(timeout_sec=0.05)

    def spin(self):
        self.wait_for_controller()
        self.mark_start()
        if self.lockstep:
            self.run_lockstep()
        else:
            self.run_realtime()

    def run_lockstep(self):
        while self.running() and not self.done:
            if self.launch_pending:
                self.launch()
                self.mark_start()
            if self.plant.fallen:
                self.publish_state(None, force=True)
                if self.check_done():
                    break
                self.spin_once(timeout_sec=0.1)  # frozen until a reset
                self.check_alone()
                continue
            t_stop = self.core.next_stop()
            if self.v["stop_after_s"]:
                t_stop = min(t_stop, self.v["stop_after_s"])
            res = self.core.advance(t_stop)
            self.publish_state(res)
            # one round trip where the controller could act on this instant; elsewhere /clock stands still
            # too (it wakes every sim-time node: most of the controller's CPU), the outputs carry their stamps
            if self.core.exchange_due(res):
                self.wait_ack(self.publish_sample(edge=res.switch_changed))
            if self.check_done():
                break

    def mark_start(self):
        """Where the stats' rates count from (after the first launch)."""
        self.wall_start, self.cpu_start = time.monotonic(), time.process_time()
        self.sim_start, self.seq_start, self.stops_start = self.plant.t, self.core.seq, self.core.stops
        self.round_trips.clear()

    def run_realtime(self):
        v = self.v
        tick = v["realtime_tick_s"]
        fs_period = 1.0 / v["foot_switch_rate_hz"]
        catch_up = v["max_catch_up_s"] * v["real_time_factor"]
        wall0 = time.monotonic()
        sim0 = self.plant.t
        next_tick = wall0
        while self.running() and not self.done:
            self.spin_once(timeout_sec=0)
            self.check_alone()
            if self.launch_pending:
                self.launch()
                wall0, sim0 = time.monotonic(), self.plant.t
            target = sim0 + (time.monotonic() - wall0) * v["real_time_factor"]
            lag = target - self.plant.t
            if lag > catch_up and not self.plant.fallen:
                # the machine (or this process) stalled: integrating the whole backlog at once would run
                # the walker that long without the controller's answers, so the rest slips instead
                slip = lag - catch_up
                sim0 -= slip
                target -= slip
                slip_wall = slip / v["real_time_factor"]
                self.slips.append((self.plant.t, slip_wall))
                self.get_logger().warn(f"realtime: {lag / v['real_time_factor'] * 1e3:.0f} ms behind the wall "
                                       f"clock (the machine stalled); simulated time slips "
                                       f"{slip_wall * 1e3:.0f} ms", throttle_duration_sec=10.0)
            if v["stop_after_s"]:
                target = min(target, v["stop_after_s"])
            while not self.plant.fallen and self.plant.t < target:
                res = self.core.advance(target)
                self.publish_state(res)
                if res.switch_changed:
                    seq = self.publish_sample(edge=True)
                    self.next_pub["fs"] = self.plant.t + fs_period
                    self.await_edge_answer(seq)
            if self.plant.t >= self.next_pub["fs"]:
                self.next_pub["fs"] = self.plant.t + fs_period
                self.publish_sample()
            self.publish_state(None)
            if self.check_done() or (v["stop_after_s"] and target >= v["stop_after_s"]):
                break  # (after a fall simulated time stands still; the wall-paced target does not)
            next_tick += tick
            delay = next_tick - time.monotonic()
            if delay > 0:
                # wait for commands while pacing: a valve command acts as soon as it arrives
                self.spin_once(timeout_sec=delay)
                rest = next_tick - time.monotonic()
                if rest > 0:
                    time.sleep(rest)
            else:
                next_tick = time.monotonic()

    def await_edge_answer(self, seq, closing=False):
        """Realtime: a contact is the instant the valves must react to; take their answer as soon as it
        comes (up to latency_budget_s of wall time; the pacing catches up afterwards)."""
        t_end = time.monotonic() + self.v["latency_budget_s"]
        stalled = False
        while (self.context.ok() if closing else self.running()) and seq in self.sent_edges \
                and time.monotonic() < t_end:
            # the answer straight from its subscription (as lockstep's wait_ack): the executor would first
            # rebuild, in Python, a wait set of every entity and run whatever else is ready (issue 13:
            # most of the graph's latency over a bare ping-pong); the other callbacks get their turn at the
            # loop's next spin_once, at most latency_budget_s later
            self.take_command(timeout_s=max(0.0, t_end - time.monotonic()))
            now = time.monotonic()
            if not stalled and now > t_end + self.v["max_catch_up_s"]:
                # the machine stalled during the wait (both ends stood still): the answer is on its way
                stalled, t_end = True, now + 0.005

    def stats(self):
        wall = time.monotonic() - (self.wall_start or time.monotonic())
        sim = self.plant.t - self.sim_start
        lat = sorted(x[1] for x in self.latency_log)

        def pct(q):
            return lat[min(len(lat) - 1, int(math.ceil(q * len(lat))) - 1)] * 1e3 if lat else None

        # lockstep waits for every answer, so nothing can be missed there; latencies are still reported
        rt = self.round_trips
        rt_wall = sorted(rt)

        def rt_pct(v, q):
            return v[min(len(v) - 1, int(q * len(v)))] * 1e3 if v else None

        def rt_mean(v):
            return sum(v) / len(v) * 1e3 if v else None

        budget = self.v["latency_budget_s"]
        missed = None if self.lockstep else sum(1 for x in lat if x > budget) + len(self.sent_edges)
        return {
            "model": self.plant.model_name, "time_mode": self.v["time_mode"],
            "steps": len(self.core.heel_strikes), "sim_time_s": sim, "wall_time_s": wall,
            "real_time_factor": sim / wall if wall > 0 else None,
            "fall": (None if self.core.fall is None else
                     dict(mode=self.core.fall[0], detail=self.core.fall[1], time=self.core.fall[2],
                          steps=self.core.fall[3], **(self.core.fall_info or {}))),
            "heel_strikes": [dict(step=h.step, stance_leg=h.stance_leg, time=h.time, section=h.section,
                                  step_length=h.step_length, step_period=h.step_period,
                                  hex=[_f2h(h.time)] + [_f2h(x) for x in h.section])
                             for h in self.core.heel_strikes],
            "latency_ms_p50": pct(0.50), "latency_ms_p99": pct(0.99), "latency_ms_max": pct(1.0),
            "slips": None if self.lockstep else len(self.slips),
            "slipped_s": None if self.lockstep else sum(x for _t, x in self.slips),
            "latency_samples": len(lat), "latency_ms_worst": [x * 1e3 for x in lat[-5:]], "missed_events": missed,
            "latency_budget_s": budget,
            # every contact sample: [CLOCK_MONOTONIC s when published, latency s or null if never answered, seq],
            # so a benchmark can tell which samples a machine hiccup overlapped (bench/host_jitter.py)
            "latency_log": [list(x) for x in self.latency_log]
            + [[t, None, s] for s, t in self.sent_edges.items()],
            "commands_received": self.commands,
            # lockstep cost (issue 13): samples = round trips, plant stops, this process's CPU time
            "samples": self.core.seq - self.seq_start, "stops": self.core.stops - self.stops_start,
            "samples_per_sim_s": (self.core.seq - self.seq_start) / sim if sim > 0 else None,
            "max_sample_gap_s": self.core.max_sample_gap_s,
            "cpu_time_s": time.process_time() - (self.cpu_start or time.process_time()),
            "round_trips": len(rt), "round_trip_ms_p50": rt_pct(rt_wall, 0.5), "round_trip_ms_mean": rt_mean(rt_wall),
            "round_trip_ms_p99": rt_pct(rt_wall, 0.99),
        }

    def close(self):
        if self.context.ok() and not self.lockstep:
            for seq in list(self.sent_edges):  # answers still in flight when the run ended
                self.await_edge_answer(seq, closing=True)
        path = self.v["stats_file"]
        if path:
            tmp = path + ".tmp"
            try:
                with open(tmp, "w", encoding="utf-8") as f:
                    json.dump(self.stats(), f, indent=1)
                os.replace(tmp, path)
            except OSError as exc:  # the run's result is lost: say so and fail (run_node re-raises)
                from mike_ros.fsutil import write_error

                raise write_error(path, "-p stats_file:=", exc) from None
        s = self.stats()
        self.get_logger().info(f"stopped at t = {self.plant.t:.3f} s after {s['steps']} steps"
                               + (f", real-time factor {s['real_time_factor']:.1f}" if s["real_time_factor"] else ""))


def main(args=None, prog="mike-ros sim"):
    """``ros2 run mike_ros sim`` / ``mike-ros sim``: ``args`` = the command line after the program name."""
    _, ros_argv = parse_cli(sys.argv[1:] if args is None else args, prog, "Simulator node: Mike's planar dynamics (or the simplest walker) behind "
                                        "the foot-switch / valve-command contract.")
    return run_node(SimNode, ros_argv, prog, default_params=("sim.yaml",))
