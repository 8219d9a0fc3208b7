"""`ros2 run mike_ros controller`: the valve-controller node, a thin shell over
:class:`mike_ros.control.valve_controller.ValveControllerCore` (debounce, feet-forward law, watchdog).

Subscribes ``foot_switches`` (mike_ros/FootSwitches), publishes ``valve_command`` (mike_ros/ValveCommand,
reliable) once per received sample (the full valve state, echoing the sample's ``seq``, with its next
deadline and the time its next sample is due: the lockstep contract, README "Lockstep") and whenever a
timer changes the valves. Event times are the samples' header stamps (the sender's clock);
timers run on the node clock, so with ``use_sim_time`` the knee timer follows ``/clock``. The node never
imports anything of the simulator: which side of the wire it is on is a matter of topic configuration
(``config/topics_sim.yaml`` / ``config/topics_hardware.yaml``).
"""

import sys

from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node

from mike_ros.control.valve_controller import ControllerParams, ValveControllerCore
from mike_ros.errors import UserError
from mike_ros.msg import FootSwitches, ValveCommand
from mike_ros.nodes._common import REALTIME_PARAMS, REALTIME_RULES, Each, OneOf, Range, StoppableNode, TopicName, \
    apply_realtime, check_params, declare, parse_cli, reliable_qos, run_node, stamp_to_s, \
    warn_unknown_parameters

PARAMS = {
    # name: (default, description)
    "foot_switch_topic": ("foot_switches", "topic of mike_ros/FootSwitches samples"),
    "valve_command_topic": ("valve_command", "topic of mike_ros/ValveCommand output"),
    "knee_release_s": (0.400, "knee extensors off time after a foot contact [s] (paper: 400 ms)"),
    "debounce_s": (0.010, "foot-switch lockout after an accepted change [s]"),
    "watchdog_timeout_s": (0.5, "foot-switch silence that puts the valves in the safe state [s]; a lockstep sim "
                                "is asked (ValveCommand.sample_due) for a sample every half of it"),
    "max_double_support_s": (2.0, "both switches closed longer than this is implausible [s]"),
    "max_flight_s": (2.0, "both switches open longer than this is implausible [s]"),
    "min_step_period_s": (0.15, "alternating contacts closer than this are implausible [s]"),
    "safe_valves": ([False, False, True, True], "valve state [A, B, C, D] the watchdog commands"),
    **REALTIME_PARAMS,
}


# What each parameter may be, and why (check_params: the same check for -p, --params-file and defaults;
# ControllerParams.validate adds the cross-parameter rules, also for changes at run time).
RULES = {
    "foot_switch_topic": TopicName(),
    "valve_command_topic": TopicName(),
    "knee_release_s": Range(0.0, 2.0, lo_open=True, why="the knee timer (paper: 0.400 s)"),
    "debounce_s": Range(0.0, 0.1, why="a contact bounce lasts milliseconds; 0.1 s would swallow real steps"),
    "watchdog_timeout_s": Range(0.02, 60.0, why="below 20 ms (4 samples of Mike's 200 Hz foot switches) a healthy "
                                                "stream trips it; above a minute it guards nothing"),
    "max_double_support_s": Range(0.01, 60.0),
    "max_flight_s": Range(0.01, 60.0),
    "min_step_period_s": Range(0.0, 5.0, lo_open=True),
    "safe_valves": Each(OneOf(True, False), min_len=4, max_len=4),
    **REALTIME_RULES,
}

def _set_stamp(stamp, t):
    """``stamp`` (a builtin_interfaces/Time) := ``t`` [s] as :func:`mike_ros.nodes._common.s_to_stamp` rounds it; None: zero."""
    if t is None:
        stamp.sec, stamp.nanosec = 0, 0
        return
    ns = max(int(round(t * 1e9)), 0)
    stamp.sec, stamp.nanosec = ns // 1_000_000_000, ns % 1_000_000_000


def _read_only(name):
    """Topics and the real-time execution knobs are fixed for the life of the node."""
    return name.endswith("_topic") or name in REALTIME_PARAMS


def _params_from(values):
    return ControllerParams(
        knee_release_s=float(values["knee_release_s"]),
        debounce_s=float(values["debounce_s"]),
        watchdog_timeout_s=float(values["watchdog_timeout_s"]),
        max_double_support_s=float(values["max_double_support_s"]),
        max_flight_s=float(values["max_flight_s"]),
        min_step_period_s=float(values["min_step_period_s"]),
        safe_valves=tuple(values["safe_valves"]),
    )


class ControllerNode(StoppableNode, Node):
    """The valve controller: every FootSwitches sample in, one ValveCommand out; timers for the knee
    release and the watchdog."""

    def __init__(self):
        super().__init__("mike_controller")
        warn_unknown_parameters(self, PARAMS)
        values = {}
        for name, (default, desc) in PARAMS.items():
            values[name] = declare(self, name, default, desc, read_only=_read_only(name))
        check_params(values, RULES)
        params = _params_from(values)
        reason = params.validate()
        if reason:
            raise UserError(f"parameter refused: {reason}")
        self.core = ValveControllerCore(params)
        self.values = values
        self.pub = self.create_publisher(ValveCommand, values["valve_command_topic"], reliable_qos())
        self._msg = ValveCommand()
        self.sub = self.create_subscription(FootSwitches, values["foot_switch_topic"], self.on_sample,
                                            reliable_qos())
        self.deadline_timer = None
        self.armed_deadline = None
        self.last_stamp = None
        self.clock_at_last = None
        self.watchdog_timer = self.create_timer(params.watchdog_timeout_s / 5.0, self.on_watchdog)
        self.add_on_set_parameters_callback(self.on_set_parameters)
        apply_realtime(self, values["realtime_priority"], values["lock_memory"])
        self.get_logger().info(
            f"feet-forward controller: {values['foot_switch_topic']} -> {values['valve_command_topic']}, "
            f"knee release {params.knee_release_s:.3f} s, clock "
            f"{'sim' if self.get_parameter('use_sim_time').value else 'wall'}")

    def clock_s(self):
        # the clock's handle, not Clock.now(): the same reading without building a Python Time (measured
        # ~18 us of a sample's answer in the realtime graph, with cold caches)
        h = self.get_clock().handle
        with h:
            return h.get_now().nanoseconds * 1e-9

    def now_s(self):
        """Current time in the samples' time base: the last stamp plus node-clock time since it.

        Event times are the samples' stamps (sim time, or the hardware driver's clock); the node
        clock (wall or /clock) only measures how long ago the last sample was."""
        if self.last_stamp is None:
            return self.clock_s()
        return self.last_stamp + (self.clock_s() - self.clock_at_last)

    def publish(self, out, t):
        v = out.valves
        # one message, refilled: publish() serialises it before it returns, and building a ValveCommand
        # (a Header and two Times) was a third of the Python time between a sample and its answer
        msg = self._msg
        msg.hip_a, msg.hip_b, msg.knee_c, msg.knee_d = v.a, v.b, v.c, v.d
        msg.foot_switch_seq = self.core.last_seq
        msg.reason = out.reason
        _set_stamp(msg.header.stamp, t)
        deadline = self.core.next_deadline()
        _set_stamp(msg.next_deadline, deadline)  # zero when none is pending
        _set_stamp(msg.sample_due, self.core.next_sample_due())  # the lockstep contract: no sample needed before
        self.pub.publish(msg)
        for level, text in out.log:
            if level == "warn":
                self.get_logger().warn(text)
            else:
                self.get_logger().info(text)
        self.arm_deadline(deadline)

    def arm_deadline(self, deadline):
        if deadline == self.armed_deadline and self.deadline_timer is not None:
            return  # already armed: re-creating a timer per sample only churns the executor's wait set
        self.armed_deadline = deadline
        if self.deadline_timer is not None:
            self.destroy_timer(self.deadline_timer)
            self.deadline_timer = None
        if deadline is not None:
            dt = max(deadline - self.now_s(), 1e-4)
            self.deadline_timer = self.create_timer(dt, self.on_deadline)

    def on_deadline(self):
        self.destroy_timer(self.deadline_timer)
        self.deadline_timer = None
        t = self.now_s()
        out = self.core.on_time(t)
        if out is not None:
            self.publish(out, t)
        else:
            self.arm_deadline(self.core.next_deadline())

    def on_watchdog(self):
        t = self.now_s()
        out = self.core.on_time(t)
        if out is not None:
            self.publish(out, t)

    def on_sample(self, msg):
        t = stamp_to_s(msg.header.stamp)  # drivers stamp every sample; sim time may start at 0
        self.last_stamp, self.clock_at_last = t, self.clock_s()
        out = self.core.on_sample(t, msg.inner, msg.outer, msg.seq)
        self.publish(out, t)

    def on_set_parameters(self, params):
        values = dict(self.values)
        for p in params:
            if p.name in PARAMS:
                if _read_only(p.name):
                    return SetParametersResult(successful=False, reason=f"{p.name} is read-only")
                values[p.name] = p.value
        try:
            new = _params_from(values)
        except (TypeError, ValueError) as exc:
            return SetParametersResult(successful=False, reason=f"bad value: {exc}")
        reason = self.core.set_params(new)
        if reason:
            self.get_logger().warn(f"parameter change refused: {reason}")
            return SetParametersResult(successful=False, reason=reason)
        self.values = values
        return SetParametersResult(successful=True)

    # rclpy's EventsExecutor waits and dispatches in C++: measured (bench/graph.py, lockstep) it halves the
    # controller's CPU per sample against the SingleThreadedExecutor, whose Python wait-set rebuild per
    # wake-up (a sample, /clock, a timer) was most of it
    events_executor = True

    def spin(self):
        # rclpy.spin(), stopping at a SIGINT/SIGTERM (run_node): the watchdog timer wakes the wait set
        # every watchdog_timeout_s / 5 anyway, so the 0.1 s bound costs nothing
        while self.running():
            self.spin_once(timeout_sec=0.1)

    def close(self):
        pass


def main(args=None, prog="mike-ros controller"):
    """``ros2 run mike_ros controller`` / ``mike-ros controller``: ``args`` = the command line after the
    program name."""
    _, ros_argv = parse_cli(sys.argv[1:] if args is None else args, prog, "Valve-controller node: feet-forward hip switching (paper Section "
                                        "IV-B), the 400 ms knee timer, debounce and watchdog.")
    return run_node(ControllerNode, ros_argv, prog, default_params=("controller.yaml",))
