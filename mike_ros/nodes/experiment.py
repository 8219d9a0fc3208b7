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

The node is a thin shell: the protocols are pure code (:mod:`mike_ros.experiments.protocols`, the same
that studies run in-process on :class:`mike_ros.experiments.InProcessRig`) driving the ROS graph rig
(:class:`mike_ros.nodes.experiment_rig.RosRig`). Recording (in-process, raw subscriptions,
:class:`mike_ros.bag.BagWriter`): ``foot_switches``,
``valve_command``, ``joint_states``, ``/clock``, ``sim/heel_strike``, ``sim/muscles``, ``sim/walker``,
``sim/fall`` (+ ``sim/markers`` with ``record_markers``), full schemas and the publishers' offered QoS,
plus ``/experiment/trial`` (std_msgs/String, JSON: protocol, pressure, step-down height and position,
and at the end the outcome) so that a bag describes itself. ``log_time`` = the message's header stamp
(simulation time: deterministic in lockstep, and what a sim-time recorder would log), ``publish_time``
= the publisher's source timestamp (wall clock). A trial is the messages stamped from its reset on
(the sim's clock runs on across resets; its step counter restarts) up to its last heel strike or its
fall. Results: ``DIR/results.json`` (per trial also its heel strikes: time, section, step length, hip
position); one progress line per trial on stderr.

Determinism: a sim reset lifts the walker, holds it and puts it down, and the controller re-arms when
both feet are up, so every trial starts with the same hand launch whatever the previous trial left (the
sim's clock runs on across resets); in lockstep, trials repeat bit for bit up to the step-down.
"""

import json
import math
import os
import sys
import time

from mike_ros.errors import UserError
from mike_ros.experiments.protocols import PROTOCOLS, Settings, json_ready, run_protocol, trial_name
from mike_ros.nodes._common import Each, OneOf, Range, check_params, declare, parse_cli, run_node, \
    warn_unknown_parameters

PARAMS = {
    "protocol": ("launch", "launch | step-down | step-down-sweep"),
    "pressures_mpa": ([0.30, 0.35, 0.40, 0.45, 0.50, 0.55], "regulator pressures of the step-down protocols [MPa]"),
    "launch_pressure_mpa": (0.55, "regulator pressure of the launch protocol [MPa]"),
    "knee_pressure_mpa": (0.0, "knee regulator held fixed [MPa] while the pressures sweep the HIP regulator "
                               "(Fig. 11's axis); 0 = the knee regulator follows the swept pressure"),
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
    "sim_warm_up_timeout_s": (600.0, "wall time more for a sim in the graph to serve (it compiles its model "
                                     "first: 29-46 s on a cold numba cache here) [s]"),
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
    "sim_warm_up_timeout_s": Range(0.0, 3600.0, lo_open=True, why=_TIMEOUT),
}
# command-line option -> the parameter it overrides (checked by the same rule before ROS starts)
OPTION_PARAMS = {"height": "height_m", "resolution": "resolution_m", "max_height": "max_height_m"}

bag_name = trial_name  # the bag of a trial is named after it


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


def settings_from(v, args):
    """The node's parameters ``v`` with the command-line options on top (they win); validated."""
    if args.protocol:
        v["protocol"] = args.protocol
    if args.pressures is not None:
        v["pressures_mpa"] = parse_pressures(args.pressures)
    else:
        v["pressures_mpa"] = [float(p) for p in v["pressures_mpa"]]
    for opt, name in (("height", "height_m"), ("resolution", "resolution_m"), ("max_height", "max_height_m")):
        if getattr(args, opt) is not None:
            v[name] = getattr(args, opt)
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
    knee = float(v.get("knee_pressure_mpa", 0.0))
    if knee != 0.0:
        parse_pressures(str(knee))  # in the regulator range, or a one-line refusal
    return Settings(protocol=v["protocol"], pressures_mpa=tuple(v["pressures_mpa"]), launch_steps=v["launch_steps"],
                    steps_before=v["steps_before"], steps_after=v["steps_after"], height_m=v["height_m"],
                    max_height_m=v["max_height_m"], resolution_m=v["resolution_m"],
                    knee_pressure_mpa=knee or None).validate()


def make_node(args):
    from rclpy.node import Node

    from mike_ros.nodes.experiment_rig import RosRig

    class ExperimentNode(Node):
        def __init__(self):
            super().__init__("mike_experiment")
            warn_unknown_parameters(self, PARAMS)
            v = check_params({n: declare(self, n, d, desc, read_only=True) for n, (d, desc) in PARAMS.items()}, RULES)
            self.settings = settings_from(v, args)
            self.v = v
            self.quiet = args.quiet
            from mike_ros.fsutil import ensure_dir

            ensure_dir(v["out_dir"], "--out")
            refuse_existing_bags(v["out_dir"], v["protocol"])
            self.rig = RosRig(self, v["out_dir"], record_markers=v["record_markers"], compression=v["compression"],
                              service_timeout_s=v["service_timeout_s"], stall_timeout_s=v["stall_timeout_s"],
                              startup_timeout_s=v["startup_timeout_s"],
                              sim_warm_up_timeout_s=v["sim_warm_up_timeout_s"])

        def spin(self):
            self.rig.wait_for_graph()
            s, v = self.settings, self.v
            say = None if self.quiet else progress
            if say:
                say(f"experiment {s.protocol}: pressures {', '.join(f'{p:.3f}' for p in s.pressures_mpa)} MPa, "
                    f"bags in {v['out_dir']}/")
            t0 = time.monotonic()
            try:
                results = run_protocol(self.rig, s, progress=say)
            finally:
                self.rig.close()
            results = json_ready(results)
            results["parameters"] = {k: v[k] for k in v}
            results["wall_s"] = time.monotonic() - t0
            path = os.path.join(v["out_dir"], "results.json")
            tmp = path + ".tmp"
            with open(tmp, "w", encoding="utf-8") as f:
                json.dump(results, f, indent=1)
            os.replace(tmp, path)
            if say:
                say(f"experiment {s.protocol}: {len(results['trials'])} trials in {results['wall_s']:.1f} s; "
                    f"results in {path}")

        def close(self):
            self.rig.close()

    return ExperimentNode()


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
