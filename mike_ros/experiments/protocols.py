"""Experiment protocols of the paper's Section IV-C (Figs. 9-11) as pure code: launch, step-down and the
bisection step-down sweep. Never imports rclpy.

A protocol drives a *rig* (:class:`Rig`) and knows nothing of how the rig simulates or talks to a
robot: the ROS graph rig (:class:`mike_ros.nodes.experiment_rig.RosRig`: the sim's services and topics,
one MCAP bag per trial) and the in-process rig (:class:`mike_ros.experiments.rigs.InProcessRig`: the
plant and the controller core via :func:`mike_ros.simulation.run_closed_loop`) run the same protocol.

A trial (:func:`run_trial`): ``begin_trial`` (name and description), ``set_pressure``, ``reset`` (the
hand launch: lifted, held, put down, on a floor with the trial's step-down ahead of the walker), then ``run``
until ``n_steps`` heel strikes or a fall, then ``end_trial`` with the outcome. SI units: pressures in MPa
(as the paper gives them), positions and heights in m, times in s.

The step-down is met in the middle of step ``steps_before + 1`` after the launch: its floor position is
taken from a level-floor reference trial (identical up to there, the launch being deterministic), as the
hip position at heel strike ``steps_before`` plus that step's length (:func:`edge_position`).
"""

import math
import time
from dataclasses import asdict, dataclass, field
from typing import Optional, Protocol

from mike_ros.errors import UserError

PROTOCOLS = ("launch", "step-down", "step-down-sweep")


# ------------------------------------------------------------------------------------------------
# What a rig observes
# ------------------------------------------------------------------------------------------------
@dataclass
class HeelStrikeEvent:
    """One heel strike as a rig observes it (the simulator's ground truth, ``sim/heel_strike``)."""

    time: float  # simulation time of the impact [s]
    step: int  # heel strikes since the reset [1]
    stance_leg: str  # "inner" or "outer": the leg pair that became the stance leg
    section: list  # Poincare section just after the impact (Mike: theta [rad], theta_dot [rad/s], ...)
    step_length: float  # [m]
    step_period: float  # time since the previous heel strike [s]
    hip_x: float = math.nan  # hip position along the floor just after the impact [m]


@dataclass
class FallEvent:
    mode: str  # "forward", "backward", "knee buckle", "stumble", "running", ...
    step: int  # heel strikes completed before the fall
    time: float  # [s]
    detail: str = ""


@dataclass
class Observation:
    """What :meth:`Rig.run` returns: the heel strikes since the reset (at most ``n_steps``) and the fall."""

    launch_time: float  # [s] the instant the stance foot was put down
    heel_strikes: list = field(default_factory=list)
    fall: Optional[FallEvent] = None


class Rig(Protocol):
    """What a protocol needs from a walking robot, simulated or not."""

    def begin_trial(self, name: str, meta: dict) -> None:
        """A trial starts (the ROS rig opens its bag ``name``)."""

    def set_pressure(self, hip_mpa: float, knee_mpa: Optional[float] = None) -> None:
        """Regulator pressure [MPa] of the hip muscles and, if the rig has a second regulator, of the knee
        extensors (``None``: the same regulator as the hips, as on the paper's Mike)."""

    def reset(self, step_downs: tuple = ()) -> float:
        """Hand launch: lift the walker, hold it, put it down on a floor lowered by ``height`` from
        ``position`` on for each ``(position [m], height [m])`` of ``step_downs`` (level if empty); returns
        the launch time [s]. The floor is part of the reset, one call: on a rig that runs while the
        protocol talks to it (the ROS graph), a separate call could arrive after the walker had passed the
        edge."""

    def run(self, n_steps: int) -> Observation:
        """Walk from the last reset until ``n_steps`` heel strikes or a fall."""

    def end_trial(self, result: dict) -> None:
        """The trial's outcome (the ROS rig closes its bag)."""


# ------------------------------------------------------------------------------------------------
# Settings
# ------------------------------------------------------------------------------------------------
@dataclass
class Settings:
    """The protocol parameters (the experiment node's ``config/experiment.yaml``)."""

    protocol: str = "launch"
    pressures_mpa: tuple = (0.30, 0.35, 0.40, 0.45, 0.50, 0.55)
    launch_steps: int = 40  # heel strikes recorded after a launch
    steps_before: int = 12  # the step-down is met during step steps_before + 1
    steps_after: int = 10  # heel strikes after the step onto the lower floor that count as "walks"
    height_m: float = 0.0005  # step-down height of the step-down protocol [m]
    max_height_m: float = 0.004  # upper end of the bisection [m]
    resolution_m: float = 0.00005  # bisection resolution [m]
    knee_pressure_mpa: Optional[float] = None  # knee regulator held here while the pressures sweep the hip

    def validate(self):
        """Return self, or raise :class:`UserError` naming the bad value."""
        if self.protocol not in PROTOCOLS:
            raise UserError(f"unknown protocol {self.protocol!r}; use one of {', '.join(PROTOCOLS)}")
        if not self.pressures_mpa:
            raise UserError("no pressures given; give e.g. 0.30,0.35")
        if self.protocol == "step-down" and not self.height_m > 0:
            raise UserError(f"--height must be > 0 m, got {self.height_m}")
        if not (self.resolution_m > 0 and self.max_height_m > self.resolution_m):
            raise UserError("need 0 < resolution_m < max_height_m for the bisection")
        if self.steps_before < 1 or self.steps_after < 1 or self.launch_steps < 1:
            raise UserError("steps_before, steps_after and launch_steps must be >= 1")
        return self

    @property
    def reference_steps(self):
        """Heel strikes of a step-down trial: up to the step-down, the step onto it, and steps_after."""
        return self.steps_before + 1 + self.steps_after


# ------------------------------------------------------------------------------------------------
# Trials
# ------------------------------------------------------------------------------------------------
def trial_name(protocol, pressure_mpa, height_m=None):
    """The trial's name, also the ROS rig's bag file name: ``step-down_0.550MPa_0.5000mm.mcap``."""
    p = f"{protocol}_{pressure_mpa:.3f}MPa"
    return p + (f"_{height_m * 1e3:.4f}mm" if height_m is not None else "") + ".mcap"


def run_trial(rig, protocol, pressure_mpa, n_steps, height_m=None, edge_x_m=None, steps_before=None,
              knee_mpa=None):
    """One trial: reset at ``pressure_mpa``, a step-down of ``height_m`` at ``edge_x_m`` if ``height_m`` is
    non-zero, then ``n_steps`` heel strikes or a fall. ``height_m=0.0`` marks a level-floor reference of a
    step-down protocol, ``None`` a launch. Returns the result dict of ``results.json``'s ``trials`` (plus
    ``heel_strikes``: the :class:`HeelStrikeEvent` list, dropped from the JSON)."""
    name = trial_name(protocol, pressure_mpa, height_m)
    meta = dict(protocol=protocol, pressure_mpa=pressure_mpa, step_down_m=height_m or 0.0, step_down_x_m=edge_x_m,
                steps_before=steps_before if height_m is not None else None, steps_target=n_steps, bag=name)
    if knee_mpa is not None:
        meta["knee_pressure_mpa"] = knee_mpa
    wall0 = time.monotonic()
    rig.begin_trial(name, meta)
    rig.set_pressure(pressure_mpa, knee_mpa)
    t_launch = rig.reset(((float(edge_x_m), float(height_m)),) if height_m else ())
    obs = rig.run(n_steps)
    heel = obs.heel_strikes[:n_steps]
    fall = None if obs.fall is None else asdict(obs.fall)
    t_end = obs.fall.time if obs.fall is not None else (heel[-1].time if heel else t_launch)
    res = dict(meta, walked=obs.fall is None, steps=len(heel), fall=fall, theta=[h.section[0] for h in heel],
               wall_s=time.monotonic() - wall0, t_start_s=t_launch, t_end_s=t_end)
    rig.end_trial(res)
    res["heel_strikes"] = heel
    return res


def edge_position(reference, steps_before):
    """Floor position [m] that the swing foot crosses mid-way through step ``steps_before + 1`` of the
    ``reference`` trial (a :func:`run_trial` result): the stance foot at heel strike k is about half a step
    length ahead of the hip (level floor, equal legs), the next landing one step further; the midpoint is
    hip_x(t_k) + L_k."""
    heel = reference["heel_strikes"]
    if len(heel) < steps_before:
        raise UserError(f"the reference trial has {len(heel)} heel strikes, fewer than steps_before = {steps_before}")
    h = heel[steps_before - 1]
    if math.isfinite(h.hip_x):
        return h.hip_x + h.step_length
    return sum(e.step_length for e in heel[:steps_before]) + 0.5 * h.step_length  # rig without hip positions


def step_down(rig, pressure_mpa, height_m, steps_before=12, steps_after=10, protocol="step-down", on_trial=None,
              knee_mpa=None):
    """The level-floor reference, then one trial with a step-down of ``height_m`` [m]. Returns the row of
    ``results.json``'s ``sweep``: pressure_mpa, walks (on level floor), step_down_m, step_down_x_m,
    survived (None if the reference falls)."""
    n = steps_before + 1 + steps_after
    ref = _trial(rig, on_trial, protocol, pressure_mpa, n, 0.0, None, steps_before, knee_mpa)
    if not ref["walked"]:
        return dict(pressure_mpa=pressure_mpa, walks=False, step_down_m=height_m, survived=None)
    x = edge_position(ref, steps_before)
    r = _trial(rig, on_trial, protocol, pressure_mpa, n, height_m, x, steps_before, knee_mpa)
    return dict(pressure_mpa=pressure_mpa, walks=True, step_down_m=height_m, step_down_x_m=x, survived=r["walked"])


def bisect_step_down(outcome, max_height_m, resolution_m):
    """Largest survived step-down by bisection on the height in [0, ``max_height_m``] to ``resolution_m``
    [m]: the one bisection of the project (the experiment protocol's, also used by
    :func:`mike_ros.analysis.mike_gait.max_step_down` and :mod:`mike_ros.studies.hip_study`).

    ``outcome(h)`` runs one step-down of height ``h`` and returns ``(survived, fall)``: ``fall`` is the
    classified fall of that trial (anything JSON-able; ``None`` when it survived). Returns dict(
    max_step_down_m (largest survived, 0.0 if every height tried fell), first_fall_m (smallest height that
    fell, None when ``max_height_m`` was survived), fall (the fall at ``first_fall_m``), at_upper_bound,
    trials (calls of ``outcome``))."""
    res = dict(max_step_down_m=None, first_fall_m=None, fall=None, at_upper_bound=False, trials=0)

    def survives(h):
        res["trials"] += 1
        ok, fall = outcome(h)
        if not ok:
            res["fall"] = fall
        return ok

    lo, hi = 0.0, max_height_m
    if survives(hi):
        lo, res["at_upper_bound"] = hi, True
    else:
        while hi - lo > resolution_m * (1 + 1e-9):
            mid = 0.5 * (lo + hi)
            if survives(mid):
                lo = mid
            else:
                hi = mid
        res["first_fall_m"] = hi
    res["max_step_down_m"] = lo
    return res


def step_down_sweep(rig, pressure_mpa, max_height_m=0.004, resolution_m=0.00005, steps_before=12, steps_after=10,
                    protocol="step-down-sweep", on_trial=None, knee_mpa=None):
    """Largest step-down survived at ``pressure_mpa`` by bisection on the height in [0, ``max_height_m``] to
    ``resolution_m`` (Fig. 11, :func:`bisect_step_down`). Returns the row of ``results.json``'s ``sweep``:
    pressure_mpa, walks, max_step_down_m (largest survived), first_fall_m (smallest fall found), fall (that
    trial's :class:`FallEvent` as a dict; on level floor, the reference's fall), resolution_m, at_upper_bound
    (survived ``max_height_m``), trials, step_down_x_m."""
    n = steps_before + 1 + steps_after
    ref = _trial(rig, on_trial, protocol, pressure_mpa, n, 0.0, None, steps_before, knee_mpa)
    row = dict(pressure_mpa=pressure_mpa, walks=ref["walked"], max_step_down_m=None, first_fall_m=None,
               fall=ref["fall"], resolution_m=resolution_m, at_upper_bound=False, trials=1)
    if not ref["walked"]:
        return row
    x = edge_position(ref, steps_before)
    row["step_down_x_m"] = x

    def outcome(h):
        r = _trial(rig, on_trial, protocol, pressure_mpa, n, h, x, steps_before, knee_mpa)
        return r["walked"], r["fall"]

    b = bisect_step_down(outcome, max_height_m, resolution_m)
    row.update(max_step_down_m=b["max_step_down_m"], first_fall_m=b["first_fall_m"], fall=b["fall"],
               at_upper_bound=b["at_upper_bound"], trials=1 + b["trials"])
    return row


def launch(rig, pressure_mpa, n_steps=40, on_trial=None, knee_mpa=None):
    """The hand launch followed for ``n_steps`` heel strikes (Fig. 9's convergence). Returns the trial."""
    return _trial(rig, on_trial, "launch", pressure_mpa, n_steps, None, None, None, knee_mpa)


def _trial(rig, on_trial, protocol, p, n, h, x, steps_before, knee_mpa=None):
    r = run_trial(rig, protocol, p, n, height_m=h, edge_x_m=x, steps_before=steps_before, knee_mpa=knee_mpa)
    if on_trial is not None:
        on_trial(r)
    return r


def run_protocol(rig, settings, progress=None):
    """Run ``settings.protocol`` over ``settings.pressures_mpa`` on ``rig``; returns the content of
    ``results.json``: protocol, parameters (of ``settings``), trials (one dict per trial, in order) and
    sweep (one row per pressure for the step-down protocols), wall_s. ``progress``: a callable taking one
    human-readable line per trial (and per pressure of a sweep)."""
    s = settings.validate()
    t0 = time.monotonic()
    results = dict(protocol=s.protocol, parameters=asdict(s), trials=[], sweep=[])

    def on_trial(r):
        results["trials"].append(r)
        if progress is not None:
            h = r["step_down_m"]
            what = ("hand launch" if r["protocol"] == "launch" else "level floor (reference)" if not h
                    else f"step-down {h * 1e3:.3f} mm at x = {r['step_down_x_m']:.3f} m")
            out = (f"walks ({r['steps']} steps)" if r["walked"] else
                   f"falls ({r['fall']['mode']}) after {r['fall']['step']} steps")
            progress(f"[{len(results['trials']):3d} {time.monotonic() - t0:6.1f} s] {r['protocol']} "
                     f"{r['pressure_mpa']:.3f} MPa {what}: {out}")

    for p in s.pressures_mpa:
        kp = s.knee_pressure_mpa
        if s.protocol == "launch":
            launch(rig, p, s.launch_steps, on_trial=on_trial, knee_mpa=kp)
        elif s.protocol == "step-down":
            results["sweep"].append(step_down(rig, p, s.height_m, s.steps_before, s.steps_after, on_trial=on_trial,
                                              knee_mpa=kp))
        else:
            row = step_down_sweep(rig, p, s.max_height_m, s.resolution_m, s.steps_before, s.steps_after,
                                  on_trial=on_trial, knee_mpa=kp)
            results["sweep"].append(row)
            if progress is not None:
                progress(f"  -> {p:.3f} MPa: " + (f"largest step-down survived {row['max_step_down_m'] * 1e3:.3f} mm"
                                                  if row["walks"] else "no walking on level floor"))
    results["wall_s"] = time.monotonic() - t0
    return results


def json_ready(results):
    """``results`` as ``results.json`` holds it: each trial's heel strikes as plain dicts (floats exact:
    Python's JSON writes the shortest repr that reads back to the same double)."""
    out = dict(results)
    out["trials"] = [dict(t, heel_strikes=[asdict(h) for h in t.get("heel_strikes", [])]) for t in results["trials"]]
    return out
