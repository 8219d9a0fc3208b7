"""`ros2 run mike_ros experiment` / `mike-ros experiment`: drive the simulator through its services and
record each trial into its own MCAP bag (paper Section IV-C, Figs. 9-11).

Usage::

    mike-ros experiment --protocol launch|step-down|step-down-sweep [--pressures 0.30,0.35,...]
                        [--height H] [--steps K] [--resolution R] [--out DIR] [--quiet] [--ros-args ...]

Needs a running ``sim`` (best in ``time_mode:=lockstep``) and ``controller``. Protocols:

- ``launch``: for each pressure (default ``launch_pressure_mpa``), ``sim/set_pressure`` and ``sim/reset``
  (the sim's hand launch), then ``--steps`` heel strikes (default ``launch_steps``): the convergence of
  Fig. 9. Bag ``DIR/launch_<p>MPa.mcap``.
- ``step-down``: for each pressure a reference trial on level floor (bag ``step-down_<p>MPa_0.000mm.mcap``),
  then the same launch with a step-down of ``--height`` [m] injected right after the reset at the floor
  position the walker's swing foot crosses in the middle of step ``steps_before + 1`` (found from the
  reference trial, which is identical up to there), then ``--steps`` (default ``steps_after``) more
  heel strikes: walks, or falls (bag ``step-down_<p>MPa_<h>mm.mcap``).
- ``step-down-sweep``: for each pressure the reference trial (if it falls, ``walks: false``), then the
  largest step-down it survives by bisection on the height between 0 and ``max_height_m`` to
  ``--resolution`` (Fig. 11). Bags ``step-down-sweep_<p>MPa_<h>mm.mcap``.

Recording (in-process, raw subscriptions, :class:`mike_ros.bag.BagWriter`): ``foot_switches``,
``valve_command``, ``joint_states``, ``/clock``, ``sim/heel_strike``, ``sim/muscles``, ``sim/walker``,
``sim/fall`` (+ ``sim/markers`` with ``record_markers``), full schemas and the publishers' offered QoS,
plus ``/experiment/trial`` (std_msgs/String, JSON: protocol, pressure, step-down height and position,
and at the end the outcome) so that a bag describes itself. ``log_time`` = the message's header stamp
(simulation time: deterministic in lockstep, and what a sim-time recorder would log), ``publish_time``
= the publisher's source timestamp (wall clock). A trial is the messages stamped from its reset on
(the sim's clock runs on across resets; its step counter restarts) up to its last heel strike or its
fall. Results: ``DIR/results.json``; one progress line per trial on stderr.

Determinism: a sim reset lifts the walker, holds it and puts it down, and the controller re-arms when
both feet are up, so every trial starts with the same hand launch whatever the previous trial left (the
sim's clock runs on across resets); in lockstep, trials repeat bit for bit up to the step-down.
"""

import json
import math
import os
import struct
import sys
import time

from mike_ros.errors import UserError
from mike_ros.nodes._common import Each, OneOf, Range, check_params, declare, parse_cli, reliable_qos, run_node, \
    warn_unknown_parameters

PROTOCOLS = ("launch", "step-down", "step-down-sweep")

PARAMS = {
    "protocol": ("launch", "launch | step-down | step-down-sweep"),
    "pressures_mpa": ([0.30, 0.35, 0.40, 0.45, 0.50, 0.55], "regulator pressures of the step-down protocols [MPa]"),
    "launch_pressure_mpa": (0.55, "regulator pressure of the launch protocol [MPa]"),
    "launch_steps": (40, "heel strikes recorded after a launch"),
    "steps_before": (12, "the step-down is met during step steps_before + 1 after the launch"),
    "steps_after": (10, "heel strikes after the first step onto the lower floor that count as 'walks'"),
    "height_m": (0.0005, "step-down height of the step-down protocol [m]"),
    "max_height_m": (0.004, "upper end of the step-down bisection [m]"),
    "resolution_m": (0.00005, "bisection resolution [m]"),
    "out_dir": ("runs/experiment", "directory for the bags and results.json"),
    "record_markers": (False, "also record sim/markers"),
    "compression": ("zstd", "bag compression: zstd, lz4 or none"),
    "service_timeout_s": (10.0, "wall time to wait for a service answer [s]"),
    "stall_timeout_s": (20.0, "wall time without a heel strike or fall before giving up [s]"),
    "startup_timeout_s": (30.0, "wall time to discover the sim [s]"),
}

# Bag names carry the step-down height in mm to 4 decimals (0.1 um): a finer bisection would give two
# trials one name. 1 um is also far below anything the floor model or a real step could resolve.
MIN_RESOLUTION_M = 1e-6
_REGULATOR = "the regulator's 0.1-0.6 MPa (paper IV-B); give MPa, not Pa"
_TIMEOUT = "wall seconds, at most an hour"

# What each parameter may be, and why (check_params: the same check for -p, --params-file and defaults,
# and for the command-line options that override them).
RULES = {
    "protocol": OneOf(*PROTOCOLS),
    "pressures_mpa": Each(Range(0.1, 0.6, why=_REGULATOR), min_len=1, max_len=100),
    "launch_pressure_mpa": Range(0.1, 0.6, why=_REGULATOR),
    "launch_steps": Range(1, 10000, integer=True, why="heel strikes"),
    "steps_before": Range(1, 10000, integer=True, why="heel strikes"),
    "steps_after": Range(1, 10000, integer=True, why="heel strikes"),
    "height_m": Range(0.0, 0.1, why="a step-down in metres (the paper's: a few mm; 0.1 m is a cliff for 0.7 m legs)"),
    "max_height_m": Range(0.0, 0.1, lo_open=True, why="metres (the paper's step-downs: a few mm)"),
    "resolution_m": Range(MIN_RESOLUTION_M, 0.01, why="metres; the bag names resolve 0.1 um and each halving is one "
                                                      "more trial"),
    "compression": OneOf("zstd", "lz4", "none"),
    "service_timeout_s": Range(0.0, 3600.0, lo_open=True, why=_TIMEOUT),
    "stall_timeout_s": Range(0.0, 3600.0, lo_open=True, why=_TIMEOUT),
    "startup_timeout_s": Range(0.0, 3600.0, lo_open=True, why=_TIMEOUT),
}
# command-line option -> the parameter it overrides (checked by the same rule before ROS starts)
OPTION_PARAMS = {"height": "height_m", "resolution": "resolution_m", "max_height": "max_height_m"}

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
TRIAL_TOPIC = "/experiment/trial"



def stamp_ns_of(data, offset=4):
    """Header stamp [ns] of a raw CDR message whose first field is a builtin_interfaces/Time (a Header or
    rosgraph_msgs/Clock); ``offset`` = byte offset of the stamp (4: after the encapsulation header)."""
    if len(data) < offset + 8:
        return None
    endian = "<" if data[1] & 1 else ">"
    sec, nsec = struct.unpack_from(endian + "iI", data, offset)
    return sec * 1_000_000_000 + nsec


def bag_name(protocol, pressure_mpa, height_m=None):
    p = f"{protocol}_{pressure_mpa:.3f}MPa"
    return p + (f"_{height_m * 1e3:.4f}mm" if height_m is not None else "") + ".mcap"


def check_distinct_pressures(pressures):
    """Bag names carry the pressure to 1 kPa: two pressures with one name would share bags."""
    names = [f"{p:.3f}" for p in pressures]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise UserError(f"pressures {', '.join(dup)} MPa are given more than once (to 0.001 MPa, the bag names' "
                        f"resolution); give each pressure once")


def refuse_existing_bags(out_dir, protocol):
    """Bags of an earlier run of ``protocol`` in ``out_dir`` would be overwritten by this one: refuse."""
    import glob

    old = sorted(glob.glob(os.path.join(glob.escape(out_dir), f"{protocol}_*.mcap")))
    if old:
        raise UserError(f"{out_dir} already holds {len(old)} {protocol} bag(s) (e.g. {os.path.basename(old[0])}); "
                        f"recorded bags are never overwritten: give another --out or move them away")


def parse_pressures(text):
    try:
        vals = [float(v) for v in text.replace(" ", "").split(",") if v]
        if not all(math.isfinite(v) for v in vals):
            raise ValueError
    except ValueError:
        raise UserError(f"--pressures {text!r}: give comma-separated MPa values, e.g. 0.30,0.35,0.40") from None
    if not vals:
        raise UserError("--pressures is empty; give e.g. 0.30,0.35")
    for v in vals:
        if not 0.1 <= v <= 0.6:
            raise UserError(f"pressure {v} MPa is outside the regulator's 0.1-0.6 MPa (paper IV-B); "
                            "give MPa, not Pa")
    check_distinct_pressures(vals)
    return vals


def progress(text):
    sys.stderr.write(text + "\n")
    sys.stderr.flush()


class Trial:
    """One reset-to-end recording."""

    def __init__(self, writer, name, meta):
        self.writer = writer
        self.name = name
        self.meta = meta
        self.t_start_ns = None   # reset time; messages stamped before belong to the previous trial
        self.t_end_ns = None
        self.heel = []           # (t [s], step, section, step_length, step_period)
        self.fall = None
        self.walker = []         # (t [s], hip_x)
        self.pending = []        # messages received before the reset time was known
        self.last_event_wall = time.monotonic()

    def accept(self, stamp_ns):
        if stamp_ns is None or stamp_ns < self.t_start_ns:
            return False
        return self.t_end_ns is None or stamp_ns <= self.t_end_ns


def make_node(args):
    import rclpy
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.serialization import deserialize_message, serialize_message
    from std_msgs.msg import String

    from mike_ros.bag import BagWriter, QosProfile as BagQos
    from mike_ros.msg import Fall, FootSwitches, HeelStrike, WalkerState
    from mike_ros.srv import InjectStepDown, Reset, SetPressure

    class ExperimentNode(Node):
        def __init__(self):
            super().__init__("mike_experiment")
            warn_unknown_parameters(self, PARAMS)
            v = check_params({n: declare(self, n, d, desc, read_only=True) for n, (d, desc) in PARAMS.items()}, RULES)
            # command-line options win over parameters
            if args.protocol:
                v["protocol"] = args.protocol
            if args.pressures is not None:
                v["pressures_mpa"] = parse_pressures(args.pressures)
            else:
                v["pressures_mpa"] = [float(p) for p in v["pressures_mpa"]]
            if args.height is not None:
                v["height_m"] = args.height
            if args.resolution is not None:
                v["resolution_m"] = args.resolution
            if args.max_height is not None:
                v["max_height_m"] = args.max_height
            if args.out:
                v["out_dir"] = args.out
            if v["protocol"] not in PROTOCOLS:
                raise UserError(f"unknown protocol {v['protocol']!r}; use one of {', '.join(PROTOCOLS)}")
            if args.steps is not None:
                if args.steps < 1:
                    raise UserError(f"--steps must be >= 1, got {args.steps}")
                v["launch_steps" if v["protocol"] == "launch" else "steps_after"] = args.steps
            if v["protocol"] == "launch" and args.pressures is None:
                v["pressures_mpa"] = [float(v["launch_pressure_mpa"])]
            check_distinct_pressures(v["pressures_mpa"])
            if not v["height_m"] > 0 and v["protocol"] == "step-down":
                raise UserError(f"--height must be > 0 m, got {v['height_m']}")
            if not (v["resolution_m"] > 0 and v["max_height_m"] > v["resolution_m"]):
                raise UserError("need 0 < resolution_m < max_height_m for the bisection")
            if v["steps_before"] < 1 or v["steps_after"] < 1 or v["launch_steps"] < 1:
                raise UserError("steps_before, steps_after and launch_steps must be >= 1")
            self.v = v
            self.quiet = args.quiet
            from mike_ros.fsutil import ensure_dir

            ensure_dir(v["out_dir"], "--out")
            refuse_existing_bags(v["out_dir"], v["protocol"])
            self.bag_paths = set()  # every bag of this run: no two trials may share one
            self.cli_reset = self.create_client(Reset, "sim/reset")
            self.cli_step = self.create_client(InjectStepDown, "sim/inject_step_down")
            self.cli_pressure = self.create_client(SetPressure, "sim/set_pressure")
            self.types = dict(Reset=Reset, InjectStepDown=InjectStepDown, SetPressure=SetPressure)
            self.topics = list(TOPICS) + ([MARKERS] if v["record_markers"] else [])
            self.trial = None
            self.latest_ns = 0
            self.last_fall_ns = -1
            self.seen = {}
            self.subs = []
            for topic, type_name, rel in self.topics:
                qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                                 reliability=ReliabilityPolicy.RELIABLE if rel == "reliable"
                                 else ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE)
                cls = _resolve(type_name)
                self.subs.append(self.create_subscription(cls, topic, self._make_cb(topic), qos, raw=True))
            self.deser = deserialize_message
            self.ser = serialize_message
            self.String = String
            self.msgcls = dict(HeelStrike=HeelStrike, Fall=Fall, WalkerState=WalkerState, FootSwitches=FootSwitches)
            self.BagWriter = BagWriter
            self.BagQos = BagQos
            self.rclpy = rclpy
            self.results = dict(protocol=v["protocol"], parameters={k: v[k] for k in v}, trials=[], sweep=[])
            self.t0 = time.monotonic()
            self.n_trials = 0

        # ------------------------------------------------------------ recording
        def _make_cb(self, topic):
            full = self.resolve_topic_name(topic)
            offset = 8 if topic == "sim/markers" else 4

            def cb(data, info=None):
                self.seen[full] = self.seen.get(full, 0) + 1
                st = stamp_ns_of(data, offset)
                if st is not None and st > self.latest_ns:
                    self.latest_ns = st
                if full.endswith("sim/fall") and st is not None:
                    self.last_fall_ns = max(self.last_fall_ns, st)
                tr = self.trial
                if tr is None:
                    return
                if tr.t_start_ns is None:  # the reset's answer is still on its way: decide later
                    tr.pending.append((full, offset, data, info))
                    return
                self.take(tr, full, offset, data, info)

            return cb

        def take(self, tr, full, offset, data, info):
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
                tr.heel.append((m.time, int(m.step), list(m.section), m.step_length, m.step_period))
                tr.last_event_wall = time.monotonic()
            elif full.endswith("sim/fall"):
                m = self.deser(data, self.msgcls["Fall"])
                tr.fall = dict(mode=m.mode, step=int(m.step), time=m.time, detail=m.detail)
                tr.last_event_wall = time.monotonic()
            elif full.endswith("sim/walker"):
                m = self.deser(data, self.msgcls["WalkerState"])
                tr.walker.append((m.time, m.hip_x))

        def open_trial(self, name, meta):
            path = os.path.join(self.v["out_dir"], name)
            if path in self.bag_paths or os.path.lexists(path):
                # recorded data is never overwritten (the resolution rule keeps names apart; this is the net)
                raise UserError(f"bag {path} already exists; two trials would share one bag file (choose "
                                f"another --out or a coarser --resolution)")
            self.bag_paths.add(path)
            comp = self.v["compression"]
            w = self.BagWriter(path, compression=None if comp == "none" else comp)
            for topic, type_name, rel in self.topics:
                full = self.resolve_topic_name(topic)
                offered = []
                try:
                    offered = [self.BagQos.from_profile(i.qos_profile)
                               for i in self.get_publishers_info_by_topic(full) if i.topic_type == type_name]
                except Exception:
                    offered = []
                if not offered:
                    offered = [self.BagQos.from_profile(reliable_qos(100))] if rel == "reliable" else None
                w.add_topic(full, type_name, qos=offered or None)
            w.add_topic(TRIAL_TOPIC, "std_msgs/msg/String", qos=[self.BagQos.from_profile(reliable_qos(10))])
            return Trial(w, name, meta)

        def write_trial_msg(self, tr, t_ns, payload):
            data = self.ser(self.String(data=json.dumps(payload, sort_keys=True)))
            tr.writer.write(TRIAL_TOPIC, data, t_ns, time.time_ns())

        # ------------------------------------------------------------ services
        def spin_for(self, pred, timeout, what):
            t_end = time.monotonic() + timeout
            while self.rclpy.ok():
                if pred():
                    return
                if time.monotonic() > t_end:
                    raise UserError(what)
                self.rclpy.spin_once(self, timeout_sec=0.02)
            raise KeyboardInterrupt

        def call(self, client, req, name):
            fut = client.call_async(req)
            self.spin_for(fut.done, self.v["service_timeout_s"],
                          f"service {name} did not answer within {self.v['service_timeout_s']:.0f} s; "
                          "is the sim running (mike-ros sim --ros-args -p time_mode:=lockstep)?")
            resp = fut.result()
            if not resp.success:
                raise UserError(f"{name} refused: {resp.message}")
            return resp

        def wait_for_graph(self):
            tmo = self.v["startup_timeout_s"]
            for cli, name in ((self.cli_reset, "sim/reset"), (self.cli_step, "sim/inject_step_down"),
                              (self.cli_pressure, "sim/set_pressure")):
                self.spin_for(cli.service_is_ready, tmo,
                              f"no {name} service after {tmo:.0f} s: start the sim first "
                              "(mike-ros sim --ros-args -p time_mode:=lockstep) and the controller")
            js = self.resolve_topic_name("joint_states")
            self.spin_for(lambda: self.seen.get(js, 0) > 0, tmo,
                          f"no messages on {js} after {tmo:.0f} s: is the controller running "
                          "(the sim holds the walker until one subscribes)?")

        # ------------------------------------------------------------ trials
        def run_trial(self, protocol, pressure, n_steps, height=None, edge_x=None, label=None):
            """Reset at ``pressure`` (set before), optionally inject a step-down, record until ``n_steps``
            heel strikes or a fall. Returns the trial's result dict."""
            v = self.v
            name = bag_name(protocol, pressure, height)
            meta = dict(protocol=protocol, pressure_mpa=pressure, step_down_m=height or 0.0,
                        step_down_x_m=edge_x, steps_before=v["steps_before"] if height is not None else None,
                        steps_target=n_steps, bag=name)
            wall0 = time.monotonic()
            self.finish_trial()
            tr, t_reset = self.prepared_reset(pressure, name, meta)
            tr.t_start_ns = int(t_reset * 1e9) - 1000  # the answer prints microseconds
            pending, tr.pending = tr.pending, []
            for item in pending:
                self.take(tr, *item)
            if height:
                self.call(self.cli_step, self.types["InjectStepDown"].Request(position=float(edge_x),
                                                                              height=float(height)),
                          "sim/inject_step_down")
            self.write_trial_msg(tr, tr.t_start_ns + 1000, dict(meta, event="start", reset_time_s=t_reset))
            tr.last_event_wall = time.monotonic()

            def done():
                if tr.fall is not None or len(tr.heel) >= n_steps:
                    return True
                if time.monotonic() - tr.last_event_wall > v["stall_timeout_s"]:
                    raise UserError(f"no heel strike or fall for {v['stall_timeout_s']:.0f} s of wall time "
                                    "in a trial; is the controller running?")
                return False

            self.spin_for(done, 1e9, "")
            if tr.fall is not None:
                t_end = tr.fall["time"]
            else:
                t_end = tr.heel[n_steps - 1][0]
                tr.heel = tr.heel[:n_steps]
            tr.t_end_ns = int(round(t_end * 1e9)) + 1_000_000  # + 1 ms: the sample at the same instant
            # let messages stamped up to the end arrive (the sim runs on meanwhile)
            t_wait = time.monotonic() + 0.05
            while time.monotonic() < t_wait:
                self.rclpy.spin_once(self, timeout_sec=0.01)
            res = dict(meta, walked=tr.fall is None, steps=len(tr.heel), fall=tr.fall,
                       theta=[h[2][0] for h in tr.heel], wall_s=time.monotonic() - wall0,
                       t_start_s=t_reset, t_end_s=t_end)
            self.write_trial_msg(tr, tr.t_end_ns, dict(meta, event="end", walked=res["walked"], steps=res["steps"],
                                                      fall=tr.fall))
            self.n_trials += 1
            self.results["trials"].append(res)
            if not self.quiet:
                what = "level floor" if not height else f"step-down {height * 1e3:.3f} mm at x = {edge_x:.3f} m"
                out = (f"walks ({res['steps']} steps)" if res["walked"] else
                       f"falls ({tr.fall['mode']}) after {tr.fall['step']} steps")
                progress(f"[{self.n_trials:3d} {time.monotonic() - self.t0:6.1f} s] {protocol} {pressure:.3f} MPa "
                         f"{label or what}: {out}")
            res["_trial"] = tr
            return res

        def finish_trial(self):
            if self.trial is not None:
                self.trial.writer.close()
                self.trial = None

        def prepared_reset(self, pressure, name, meta):
            """Reset the sim for a trial at ``pressure``; returns (trial, launch time [s]).

            A sim reset lifts the walker, holds it for the sim's ``launch_hold_s`` and puts it down: the
            controller re-arms on the lift, so every trial's launch is the same whatever the previous trial
            left in the controller (tested in test_control_core / test_experiment)."""
            tr = self.open_trial(name, meta)
            tr.pending = []
            # the pressure first, answered before the reset is asked for (services of a node are not
            # served in the order they were called)
            self.set_pressure(pressure)
            self.trial = tr
            return tr, self.sim_reset()

        def sim_reset(self):
            return self._reset_time(self.call(self.cli_reset, self.types["Reset"].Request(preset=""), "sim/reset"))

        def _reset_time(self, resp):
            if not resp.success:
                raise UserError(f"sim/reset refused: {resp.message}")
            try:
                return float(resp.message.split("=")[1].split()[0])
            except (IndexError, ValueError):
                raise UserError(f"cannot read the reset time from the sim's answer {resp.message!r}") from None

        def edge_position(self, ref):
            """Floor position the swing foot crosses mid-way through step steps_before + 1 of ``ref``:
            the stance foot at heel strike k is half a step length ahead of the hip (level floor, equal
            legs), the next landing one step further; take the midpoint = hip_x(t_k) + L_k."""
            tr = ref["_trial"]
            k = self.v["steps_before"]
            t_k, _, _, L_k, _ = tr.heel[k - 1]
            ws = sorted(tr.walker)
            for (ta, xa), (tb, xb) in zip(ws, ws[1:]):
                if ta <= t_k <= tb and tb > ta:
                    return xa + (xb - xa) * (t_k - ta) / (tb - ta) + L_k
            return sum(h[3] for h in tr.heel[:k]) + 0.5 * L_k  # no walker samples: cumulative lengths

        def set_pressure(self, p):
            self.call(self.cli_pressure, self.types["SetPressure"].Request(pressure=p * 1e6), "sim/set_pressure")

        def protocol_launch(self):
            for p in self.v["pressures_mpa"]:
                self.run_trial("launch", p, self.v["launch_steps"], label="hand launch")

        def reference(self, protocol, p):
            v = self.v
            n = v["steps_before"] + 1 + v["steps_after"]
            return self.run_trial(protocol, p, n, height=0.0, label="level floor (reference)"), n

        def survives(self, protocol, p, h, x_edge, n):
            r = self.run_trial(protocol, p, n, height=h, edge_x=x_edge)
            return r["walked"]

        def protocol_step_down(self):
            v = self.v
            for p in v["pressures_mpa"]:
                ref, n = self.reference("step-down", p)
                if not ref["walked"]:
                    self.results["sweep"].append(dict(pressure_mpa=p, walks=False, step_down_m=v["height_m"],
                                                      survived=None))
                    continue
                x = self.edge_position(ref)
                ok = self.survives("step-down", p, v["height_m"], x, n)
                self.results["sweep"].append(dict(pressure_mpa=p, walks=True, step_down_m=v["height_m"],
                                                  step_down_x_m=x, survived=ok))

        def protocol_sweep(self):
            v = self.v
            for p in v["pressures_mpa"]:
                ref, n = self.reference("step-down-sweep", p)
                row = dict(pressure_mpa=p, walks=ref["walked"], max_step_down_m=None, first_fall_m=None,
                           resolution_m=v["resolution_m"], at_upper_bound=False, trials=1)
                if ref["walked"]:
                    x = self.edge_position(ref)
                    row["step_down_x_m"] = x
                    lo, hi = 0.0, v["max_height_m"]
                    row["trials"] += 1
                    if self.survives("step-down-sweep", p, hi, x, n):
                        lo, row["at_upper_bound"] = hi, True
                    else:
                        while hi - lo > v["resolution_m"] * (1 + 1e-9):
                            mid = 0.5 * (lo + hi)
                            row["trials"] += 1
                            if self.survives("step-down-sweep", p, mid, x, n):
                                lo = mid
                            else:
                                hi = mid
                        row["first_fall_m"] = hi
                    row["max_step_down_m"] = lo
                if not self.quiet:
                    progress(f"  -> {p:.3f} MPa: " + (f"largest step-down survived {row['max_step_down_m'] * 1e3:.3f} mm"
                                                      if ref["walked"] else "no walking on level floor"))
                self.results["sweep"].append(row)

        def spin(self):
            self.wait_for_graph()
            proto = self.v["protocol"]
            if not self.quiet:
                progress(f"experiment {proto}: pressures {', '.join(f'{p:.3f}' for p in self.v['pressures_mpa'])} MPa, "
                         f"bags in {self.v['out_dir']}/")
            try:
                {"launch": self.protocol_launch, "step-down": self.protocol_step_down,
                 "step-down-sweep": self.protocol_sweep}[proto]()
            finally:
                self.finish_trial()
            self.results["wall_s"] = time.monotonic() - self.t0
            self.results["trials"] = [{k: val for k, val in t.items() if not k.startswith("_")}
                                      for t in self.results["trials"]]
            path = os.path.join(self.v["out_dir"], "results.json")
            tmp = path + ".tmp"
            with open(tmp, "w", encoding="utf-8") as f:
                json.dump(self.results, f, indent=1)
            os.replace(tmp, path)
            if not self.quiet:
                progress(f"experiment {proto}: {self.n_trials} trials in {self.results['wall_s']:.1f} s; "
                         f"results in {path}")

        def close(self):
            self.finish_trial()

    return ExperimentNode()


def _resolve(type_name):
    import importlib

    pkg, ns, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{ns}"), name)


def add_arguments(p):
    p.add_argument("--protocol", choices=PROTOCOLS, help="launch | step-down | step-down-sweep "
                                                          "(default: parameter 'protocol')")
    p.add_argument("--pressures", help="comma-separated regulator pressures [MPa], e.g. 0.30,0.35,0.40")
    p.add_argument("--height", type=float, help="step-down height of the step-down protocol [m]")
    p.add_argument("--steps", type=int, help="heel strikes after a launch (launch) or after the step-down")
    p.add_argument("--resolution", type=float, help="bisection resolution of the sweep [m]")
    p.add_argument("--max-height", type=float, help="upper end of the sweep's bisection [m]")
    p.add_argument("--out", help="output directory (bags, results.json)")
    p.add_argument("--quiet", action="store_true", help="no progress lines")


def main(argv, prog="mike-ros experiment"):
    args, ros_argv = parse_cli(argv, prog, "Experiment node: launch and step-down protocols through the "
                                           "sim's services, one MCAP bag per trial.", add_arguments)
    for name, param in OPTION_PARAMS.items():
        val = getattr(args, name)
        why = None if val is None else RULES[param].check(param, val)
        if why:
            raise UserError(f"--{name.replace('_', '-')} {why}")
    if args.steps is not None and not 1 <= args.steps <= RULES["launch_steps"].hi:
        raise UserError(f"--steps {args.steps} must be between 1 and {RULES['launch_steps'].hi} heel strikes")
    if args.out is not None:
        from mike_ros.fsutil import ensure_dir

        ensure_dir(args.out, "--out")
    if args.pressures is not None:
        parse_pressures(args.pressures)
    return run_node(lambda: make_node(args), ros_argv, prog, default_params=("experiment.yaml",))
