"""The ROS graph rig: a :class:`mike_ros.experiments.Rig` that drives a running ``sim`` (best in
``time_mode:=lockstep``) and ``controller`` through the sim's services and topics, and records each trial
into its own MCAP bag. The protocols (:mod:`mike_ros.experiments.protocols`) are pure; this is the
translation to the graph.

- ``set_pressure`` -> ``sim/set_pressure``; ``reset`` -> ``sim/reset`` with the trial's step-downs in the
  same request (its answer carries the launch time; a separate ``sim/inject_step_down`` could reach a
  lockstep sim after the walker had passed the edge); ``run`` spins until ``sim/heel_strike`` has given the
  heel strikes or ``sim/fall`` the fall. The hip position at a heel strike comes from the ``sim/walker``
  sample stamped at that instant (the sim publishes one at every heel strike; else interpolated).
- Recording (raw subscriptions, :class:`mike_ros.bag.BagWriter`): ``foot_switches``, ``valve_command``,
  ``joint_states``, ``/clock``, ``sim/heel_strike``, ``sim/muscles``, ``sim/walker``, ``sim/fall`` (+
  ``sim/markers`` with ``record_markers``), full schemas and the publishers' offered QoS, plus
  ``/experiment/trial`` (std_msgs/String, JSON: the trial's description at the start, the outcome at the
  end). ``log_time`` = the message's header stamp (simulation time), ``publish_time`` = the publisher's
  source timestamp (wall clock). A trial is the messages stamped from its launch on (the sim's clock runs
  on across resets; its step counter restarts) up to its last heel strike or its fall.
"""

import json
import os
import struct
import time

from mike_ros.errors import UserError
from mike_ros.experiments.protocols import FallEvent, HeelStrikeEvent, Observation
from mike_ros.nodes._common import reliable_qos

# (topic, type, subscription reliability) -- the sim's and controller's outputs (see nodes/sim.py)
TOPICS = [
    ("foot_switches", "mike_ros/msg/FootSwitches", "reliable"),
    ("valve_command", "mike_ros/msg/ValveCommand", "reliable"),
    ("joint_states", "sensor_msgs/msg/JointState", "reliable"),
    ("/clock", "rosgraph_msgs/msg/Clock", "best_effort"),
    ("sim/heel_strike", "mike_ros/msg/HeelStrike", "reliable"),
    ("sim/fall", "mike_ros/msg/Fall", "reliable"),
    ("sim/muscles", "mike_ros/msg/MuscleState", "reliable"),
    ("sim/walker", "mike_ros/msg/WalkerState", "reliable"),
]
MARKERS = ("sim/markers", "visualization_msgs/msg/MarkerArray", "reliable")
# topics the sim (and the controller, answering every sample) publish on and on while simulated time runs:
# one of them stamped at or after a trial's end means all of that topic's messages of the trial have arrived
# (a reliable topic keeps its order). /clock is best effort by convention: recorded, never waited for.
RUNNING_TOPICS = ("foot_switches", "valve_command", "joint_states", "sim/muscles", "sim/walker", "sim/markers")
# of those, the ones with messages at every exchange of every trial (the sim's samples and walker states, the
# controller's answers): a trial without any is a recording loss
ALWAYS_TOPICS = ("foot_switches", "valve_command", "joint_states", "sim/walker")
TRIAL_TOPIC = "/experiment/trial"
SIM_NODE = "mike_sim"  # the sim's node name (nodes/sim.py), looked for while its services are not up yet


def stamp_ns_of(data, offset=4):
    """Header stamp [ns] of a raw CDR message whose first field is a builtin_interfaces/Time (a Header or
    rosgraph_msgs/Clock); ``offset`` = byte offset of the stamp (4: after the encapsulation header)."""
    if len(data) < offset + 8:
        return None
    endian = "<" if data[1] & 1 else ">"
    sec, nsec = struct.unpack_from(endian + "iI", data, offset)
    return sec * 1_000_000_000 + nsec


def _resolve(type_name):
    import importlib

    pkg, ns, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{ns}"), name)


class _Trial:
    """One launch-to-end recording."""

    def __init__(self, writer, name, meta):
        self.writer = writer
        self.name = name
        self.meta = meta
        self.t_start_ns = None  # launch time; messages stamped before belong to the previous trial
        self.t_end_ns = None
        self.t_launch = None  # [s]
        self.heel = []  # HeelStrikeEvent
        self.fall = None
        self.walker = []  # (t [s], hip_x [m])
        self.pending = []  # messages received before the launch time was known
        self.last_event_wall = time.monotonic()
        self.incomplete = []  # topics whose end of trial did not arrive (named in the bag's end record)

    def accept(self, stamp_ns):
        if stamp_ns is None or stamp_ns < self.t_start_ns:
            return False
        return self.t_end_ns is None or stamp_ns <= self.t_end_ns


class RosRig:
    """The graph behind ``node`` (an rclpy Node this rig adds its clients and subscriptions to)."""

    def __init__(self, node, out_dir, record_markers=False, compression="zstd", service_timeout_s=10.0,
                 stall_timeout_s=20.0, startup_timeout_s=30.0, sim_warm_up_timeout_s=600.0):
        import rclpy
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
        from rclpy.serialization import deserialize_message, serialize_message
        from std_msgs.msg import String

        from mike_ros.bag import BagWriter, QosProfile as BagQos
        from mike_ros.msg import Fall, HeelStrike, WalkerState
        from mike_ros.srv import Reset, SetPressure

        self.node, self.rclpy = node, rclpy
        self.out_dir = out_dir
        self.compression = compression
        self.service_timeout_s, self.stall_timeout_s, self.startup_timeout_s = \
            service_timeout_s, stall_timeout_s, startup_timeout_s
        self.sim_warm_up_timeout_s = sim_warm_up_timeout_s
        os.makedirs(out_dir, exist_ok=True)
        self.cli_reset = node.create_client(Reset, "sim/reset")
        self.cli_pressure = node.create_client(SetPressure, "sim/set_pressure")
        self.srv = dict(Reset=Reset, SetPressure=SetPressure)
        self.msgcls = dict(HeelStrike=HeelStrike, Fall=Fall, WalkerState=WalkerState)
        self.deser, self.ser, self.String = deserialize_message, serialize_message, String
        self.BagWriter, self.BagQos = BagWriter, BagQos
        self.topics = list(TOPICS) + ([MARKERS] if record_markers else [])
        self.trial = None
        self.opened = None
        self.bag_paths = set()  # every bag of this rig: no two trials may share one
        self.seen = {}
        self.high_ns = {}  # latest stamp received per topic
        self.walker_ns = -1  # latest sim/walker stamp received
        self.subs = []
        for topic, type_name, rel in self.topics:
            qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=2000,
                             reliability=ReliabilityPolicy.RELIABLE if rel == "reliable"
                             else ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE)
            self.subs.append(node.create_subscription(_resolve(type_name), topic, self._make_cb(topic), qos, raw=True))

    # ------------------------------------------------------------ recording
    def _make_cb(self, topic):
        full = self.node.resolve_topic_name(topic)
        offset = 8 if topic == "sim/markers" else 4
        is_walker = topic == "sim/walker"

        def cb(data, info=None):
            self.seen[full] = self.seen.get(full, 0) + 1
            st = stamp_ns_of(data, offset)
            if st is not None and st > self.high_ns.get(full, -1):
                self.high_ns[full] = st
            if is_walker:
                self.walker_ns = max(self.walker_ns, st or 0)
            tr = self.trial
            if tr is None:
                return
            if tr.t_start_ns is None:  # the reset's answer is still on its way: decide later
                tr.pending.append((full, offset, data, info))
                return
            self._take(tr, full, offset, data, info)

        return cb

    def _take(self, tr, full, offset, data, info):
        stamp = stamp_ns_of(data, offset)
        if not tr.accept(stamp):
            return
        pub = None
        if info is not None:
            try:
                pub = info["source_timestamp"]
            except (KeyError, TypeError):
                pub = getattr(info, "source_timestamp", None)
        tr.writer.write(full, data, stamp, pub or stamp)
        if full.endswith("sim/heel_strike"):
            m = self.deser(data, self.msgcls["HeelStrike"])
            tr.heel.append(HeelStrikeEvent(time=m.time, step=int(m.step), stance_leg=m.stance_leg,
                                           section=list(m.section), step_length=m.step_length,
                                           step_period=m.step_period))
            tr.last_event_wall = time.monotonic()
        elif full.endswith("sim/fall"):
            m = self.deser(data, self.msgcls["Fall"])
            tr.fall = FallEvent(mode=m.mode, step=int(m.step), time=m.time, detail=m.detail)
            tr.last_event_wall = time.monotonic()
        elif full.endswith("sim/walker"):
            m = self.deser(data, self.msgcls["WalkerState"])
            tr.walker.append((m.time, m.hip_x))

    def _write_trial_msg(self, tr, t_ns, payload):
        data = self.ser(self.String(data=json.dumps(payload, sort_keys=True)))
        tr.writer.write(TRIAL_TOPIC, data, t_ns, time.time_ns())

    # ------------------------------------------------------------ services
    def spin_for(self, pred, timeout, what):
        """Spin until ``pred()``; after ``timeout`` s a UserError with ``what`` (a string, or a callable
        that says what is still missing at that moment)."""
        t_end = time.monotonic() + timeout
        while self.rclpy.ok():
            if pred():
                return
            if time.monotonic() > t_end:
                raise UserError(what() if callable(what) else what)
            self.rclpy.spin_once(self.node, timeout_sec=0.02)
        raise KeyboardInterrupt

    def _call(self, client, req, name):
        fut = client.call_async(req)
        self.spin_for(fut.done, self.service_timeout_s,
                      f"service {name} did not answer within {self.service_timeout_s:.0f} s; "
                      "is the sim running (mike-ros sim --ros-args -p time_mode:=lockstep)?")
        resp = fut.result()
        if not resp.success:
            raise UserError(f"{name} refused: {resp.message}")
        return resp

    def wait_for_graph(self):
        """Wait until the sim's services are there and the walker walks (a controller subscribed)."""
        tmo = self.startup_timeout_s
        self._wait_for_sim_services()
        js = self.node.resolve_topic_name("joint_states")
        self.spin_for(lambda: self.seen.get(js, 0) > 0, tmo,
                      f"no messages on {js} after {tmo:.0f} s: is the controller running "
                      "(the sim holds the walker until one subscribes)?")
        # DDS discovers each pair of processes on its own: seeing the sim's messages says nothing of the
        # controller's writer. Under load the demo's first trial was recorded before that writer was matched,
        # and its bag held no valve command at all. So every recorded topic with a publisher in the graph
        # must be matched by this recorder's subscription before the first trial.
        subs = {self.node.resolve_topic_name(t): sub for (t, _, _), sub in zip(self.topics, self.subs)}
        vc = self.node.resolve_topic_name("valve_command")
        self.spin_for(lambda: subs[vc].get_publisher_count() > 0, tmo,
                      f"no publisher on {vc} matched after {tmo:.0f} s: is the controller running?")

        def unmatched():
            return sorted(t for t, sub in subs.items() if sub.get_publisher_count() < self.node.count_publishers(t))

        try:
            self.spin_for(lambda: not unmatched(), tmo, "")
        except UserError:  # e.g. a publisher with an incompatible QoS: say so, record what can be recorded
            self.node.get_logger().warning(f"publishers on {unmatched()} are in the graph but not matched after "
                                           f"{tmo:.0f} s (incompatible QoS?); their messages are not recorded")

    def _sim_in_graph(self):
        ns = self.node.get_namespace()
        return any(n == SIM_NODE and s == ns for n, s in self.node.get_node_names_and_namespaces())

    def _wait_for_sim_services(self):
        """The sim's services, observed. A sim joins the graph before it serves: it compiles (or loads from
        numba's cache) its model first, 30-50 s on a cold cache here, as long as ``startup_timeout_s`` or longer.
        So a sim node that is in the graph when ``startup_timeout_s`` has passed is given
        ``sim_warm_up_timeout_s`` more to serve, with a note every ``startup_timeout_s``; a sim that leaves
        the graph first is reported at once."""
        tmo, warm = self.startup_timeout_s, self.sim_warm_up_timeout_s
        clients = ((self.cli_reset, "sim/reset"), (self.cli_pressure, "sim/set_pressure"))

        def waiting():
            return [name for cli, name in clients if not cli.service_is_ready()]

        def missing():  # the graph changes under us: a service may come up between a check and a message
            return ", ".join(waiting()) or "its services"

        try:
            self.spin_for(lambda: not waiting(), tmo, "")
            return
        except UserError:
            if not self._sim_in_graph():
                raise UserError(f"no sim/reset service after {tmo:.0f} s: start the sim first "
                                "(mike-ros sim --ros-args -p time_mode:=lockstep) and the controller") from None
        log = self.node.get_logger()
        log.info(f"the sim ({SIM_NODE}) is in the graph but does not serve {missing()} after "
                 f"{tmo:.0f} s: it is compiling or loading its model (30-50 s on a cold numba cache); waiting up "
                 f"to {warm:.0f} s more (sim_warm_up_timeout_s)")
        t0 = time.monotonic()
        due = dict(note=t0 + tmo, graph=t0)

        def served():
            if not waiting():
                return True
            now = time.monotonic()
            if now >= due["graph"]:  # a graph query walks every node: a few times a second is enough
                if not self._sim_in_graph():
                    raise UserError(f"the sim ({SIM_NODE}) left the graph before it served {missing()}: "
                                    "did it exit? (see its output)")
                due["graph"] = now + 0.2
            if now >= due["note"]:
                log.info(f"still waiting for {SIM_NODE} to serve {missing()} ({now - t0:.0f} s)")
                due["note"] += tmo
            return False

        self.spin_for(served, warm, lambda: f"the sim ({SIM_NODE}) is in the graph but served no {missing()} "
                                            f"within {warm:.0f} s (raise -p sim_warm_up_timeout_s if its model "
                                            "compiles slower)")

    # ------------------------------------------------------------ the Rig interface
    def begin_trial(self, name, meta):
        self.close()
        path = os.path.join(self.out_dir, name)
        if path in self.bag_paths or os.path.lexists(path):
            # recorded data is never overwritten (the node's resolution rule keeps names apart; this is the net)
            raise UserError(f"bag {path} already exists; two trials would share one bag file (choose "
                            f"another --out or a coarser --resolution)")
        self.bag_paths.add(path)
        comp = self.compression
        w = self.BagWriter(path, compression=None if comp == "none" else comp)
        for topic, type_name, rel in self.topics:
            full = self.node.resolve_topic_name(topic)
            try:
                offered = [self.BagQos.from_profile(i.qos_profile)
                           for i in self.node.get_publishers_info_by_topic(full) if i.topic_type == type_name]
            except Exception:
                offered = []
            if not offered:
                offered = [self.BagQos.from_profile(reliable_qos(100))] if rel == "reliable" else None
            w.add_topic(full, type_name, qos=offered or None)
        w.add_topic(TRIAL_TOPIC, "std_msgs/msg/String", qos=[self.BagQos.from_profile(reliable_qos(10))])
        self.opened = _Trial(w, name, dict(meta))

    def set_pressure(self, hip_mpa, knee_mpa=None):
        # answered before the reset is asked for (services of a node are not served in call order)
        knee = hip_mpa if knee_mpa is None else knee_mpa
        req = self.srv["SetPressure"].Request(hip_pressure=hip_mpa * 1e6, knee_pressure=knee * 1e6)
        self._call(self.cli_pressure, req, "sim/set_pressure")

    def reset(self, step_downs=()):
        """``sim/reset``: the sim lifts the walker, holds it ``launch_hold_s`` and puts it down; the controller
        re-arms on the lift, so every trial's launch is the same whatever the previous trial left."""
        tr = self.opened
        if tr is None:
            raise UserError("RosRig.reset outside a trial (call begin_trial first)")
        self.trial = tr
        req = self.srv["Reset"].Request(preset="", step_down_positions=[float(x) for x, _ in step_downs],
                                        step_down_heights=[float(h) for _, h in step_downs])
        resp = self._call(self.cli_reset, req, "sim/reset")
        try:
            t_launch = float(resp.message.split("=")[1].split()[0])
        except (IndexError, ValueError):
            raise UserError(f"cannot read the reset time from the sim's answer {resp.message!r}") from None
        tr.t_start_ns = int(t_launch * 1e9) - 1000  # the answer prints microseconds
        pending, tr.pending = tr.pending, []
        for item in pending:
            self._take(tr, *item)
        tr.t_launch = t_launch
        self._write_trial_msg(tr, tr.t_start_ns + 1000, dict(tr.meta, event="start", reset_time_s=t_launch))
        tr.last_event_wall = time.monotonic()
        return t_launch

    def run(self, n_steps):
        tr = self.trial
        if tr is None or tr.t_start_ns is None:
            raise UserError("RosRig.run needs a reset first")
        tr.last_event_wall = time.monotonic()

        def done():
            if tr.fall is not None or len(tr.heel) >= n_steps:
                return True
            if time.monotonic() - tr.last_event_wall > self.stall_timeout_s:
                raise UserError(f"no heel strike or fall for {self.stall_timeout_s:.0f} s of wall time "
                                "in a trial; is the controller running?")
            return False

        self.spin_for(done, 1e9, "")
        if tr.fall is None:
            tr.heel = tr.heel[:n_steps]
        t_end = tr.fall.time if tr.fall is not None else tr.heel[-1].time
        tr.t_end_ns = int(round(t_end * 1e9)) + 1_000_000  # + 1 ms: the samples at the same instant
        # the hip positions: the sim publishes sim/walker at every heel strike (and on after a fall); one
        # stamped at or after the end means all of the trial's have arrived (one topic keeps its order)
        t_end_walker = int(round(t_end * 1e9)) - 1000
        self.spin_for(lambda: self.walker_ns >= t_end_walker, self.stall_timeout_s,
                      f"no sim/walker message after t = {t_end:.3f} s within {self.stall_timeout_s:.0f} s")
        # every running topic that published during the trial: wait for one of its messages stamped at or after
        # the end (walking, the sim runs on; after a fall it republishes its frozen state at the fall time), so
        # none of the trial's messages is still queued when the next trial starts (each topic keeps its order)
        running = [self.node.resolve_topic_name(t) for t, _, _ in self.topics if t in RUNNING_TOPICS]
        running = [f for f in running if self.high_ns.get(f, -1) >= tr.t_start_ns]
        try:
            self.spin_for(lambda: all(self.high_ns.get(f, -1) >= t_end_walker for f in running),
                          self.stall_timeout_s, "")
        except UserError:
            tr.incomplete = sorted(f for f in running if self.high_ns.get(f, -1) < t_end_walker)
            self.node.get_logger().warning(f"trial {tr.name}: no message after the trial's end on {tr.incomplete} "
                                           f"within {self.stall_timeout_s:.0f} s; their last messages may be missing")
        # topics that publish at every exchange of a trial: none of their messages in the trial is a loss
        # (e.g. a writer matched late), said in the bag's end record and the log, never a silent gap
        silent = [self.node.resolve_topic_name(t) for t in ALWAYS_TOPICS]
        silent = [f for f in silent if self.high_ns.get(f, -1) < tr.t_start_ns and f not in tr.incomplete]
        if silent:
            tr.incomplete = sorted(tr.incomplete + silent)
            self.node.get_logger().warning(f"trial {tr.name}: no message at all on {silent} during the trial; "
                                           "the bag lacks them")
        for h in tr.heel:
            h.hip_x = self._hip_x_at(tr, h.time)
        return Observation(launch_time=tr.t_launch, heel_strikes=list(tr.heel), fall=tr.fall)

    @staticmethod
    def _hip_x_at(tr, t):
        ws = sorted(tr.walker)
        for tw, x in ws:
            if tw == t:
                return x
        for (ta, xa), (tb, xb) in zip(ws, ws[1:]):
            if ta <= t <= tb and tb > ta:
                return xa + (xb - xa) * (t - ta) / (tb - ta)
        return float("nan")

    def end_trial(self, result):
        tr = self.trial
        if tr is not None and tr.t_end_ns is not None:
            self._write_trial_msg(tr, tr.t_end_ns, dict(tr.meta, event="end", walked=result["walked"],
                                                        steps=result["steps"], fall=result["fall"],
                                                        incomplete_topics=tr.incomplete))
        self.close()

    def close(self):
        for tr in (self.trial, self.opened):
            if tr is not None:
                tr.writer.close()  # safe twice
        self.trial = self.opened = None
