"""Simulation core behind the ``sim`` node, pure (no rclpy): plants and the lockstep schedule.

A *plant* puts one model behind the hardware contract: valve commands in (:class:`ValveState`), foot
switches and joint states out, plus the simulation-only truth (heel strikes, muscles, falls). Two plants:

- :class:`MikePlant`: :class:`mike_ros.models.mike.MikeModel` (SI units).
- :class:`SimplestPlant`: :class:`mike_ros.models.simplest.SimplestWalker` (dimensionless, eqs. (1)-(11)),
  run in seconds with the time unit sqrt(l/g) of a chosen leg length. Leg A of the paper's model is the
  inner leg pair, B the outer; the valve commands select the hip-spring setpoint side (Section III-C):
  B on puts the outer leg in front (+phi_sp), A on the inner leg, neither (or both) leaves the hip passive.

:class:`SimulationCore` owns a plant and the lockstep schedule (DESIGN.md, "Deterministic
co-simulation"; README, "Lockstep"): integrate until the next foot-switch change, the controller's declared
deadline or the next sample instant, whichever comes first; there publish the outputs, and, when the
controller could act on that instant (a foot-switch change, its deadline, its watchdog's ``sample_due``),
a sample, and wait for the controller's answer. :func:`run_closed_loop` runs the same schedule in-process with
:class:`mike_ros.control.valve_controller.ValveControllerCore` — the very code the controller node wraps.
"""

import math
from dataclasses import dataclass, field

from mike_ros.control.feet_forward import TIME_EPS, ValveState
from mike_ros.errors import UserError

G = 9.81


@dataclass
class HeelStrikeInfo:
    step: int
    stance_leg: str
    time: float
    section_names: list
    section: list
    step_length: float
    step_period: float
    energy_before: float
    energy_after: float


@dataclass
class AdvanceResult:
    """What happened while advancing: heel strikes, a fall, whether the foot switches changed."""

    t: float
    switch_changed: bool = False
    heel_strikes: list = field(default_factory=list)
    fall: tuple = None  # (mode, detail)
    fall_info: dict = None  # the classified fall's decisive quantity: dict(quantity, value, margin), if known


# ------------------------------------------------------------------------------------------------
# Mike
# ------------------------------------------------------------------------------------------------
def _check_ahead(positions, hip_x, walker):
    """A step-down edge must lie ahead of the walker's hip (``hip_x`` [m]); ``walker`` names it in the error."""
    for x in positions:
        if x <= hip_x:
            raise UserError(f"step-down position {x:.3f} m is behind {walker} (hip at {hip_x:.3f} m); "
                            "give a position ahead of it")


class MikePlant:
    model_name = "mike"
    joint_names = ["hip", "knee_inner", "knee_outer"]

    def __init__(self, config="mike.yaml", pressure_mpa=0.55, hip_pressure_mpa=None, knee_pressure_mpa=None,
                 params=None):
        from mike_ros.models.mike import MikeModel, load_params

        # params: ready MikeParams (a study's parameter sample) instead of the config file
        self.params = load_params(config) if params is None else params
        self.model = MikeModel(self.params, pressure_mpa=pressure_mpa)
        self.model.set_pressure(hip_mpa=hip_pressure_mpa, knee_mpa=knee_pressure_mpa)
        self._step_downs = []
        self._last_heel_t = None
        self.reset()

    @property
    def t(self):
        return float(self.model.t)

    def reset(self, preset="", section=None, t=None, step_downs=()):
        """Put the walker down at ``t`` [s] from the hand launch (or ``section``), on a floor with
        ``step_downs`` [(position [m], height [m]), ...] (level if empty). The floor comes with the launch, in
        one call, so that a step-down can never arrive after the walker has passed its edge."""
        from dataclasses import replace

        from mike_ros.models.mike import SECTION_NAMES, InitialCondition

        t0 = self.t if t is None and hasattr(self.model, "t") else (t or 0.0)
        ic = InitialCondition.hand_launch(self.params, t=t0)  # the config's launch
        if section:
            if len(section) not in (2, 3, len(SECTION_NAMES)):
                raise UserError(f"reset section needs 2, 3 or {len(SECTION_NAMES)} values {SECTION_NAMES}, "
                                f"got {len(section)}")
            ic = replace(ic, theta=float(section[0]), theta_dot=float(section[1]))
            if len(section) >= 3:
                ic = replace(ic, swing_rate=float(section[2]))
            if len(section) == len(SECTION_NAMES):
                from mike_ros.models.mike import mirrored_pressure_indices

                idx = mirrored_pressure_indices(ic.stance)
                pr = [0.0] * 4
                for k, i in enumerate(idx):
                    pr[i] = float(section[3 + k])
                ic = replace(ic, pressures=tuple(pr))
        elif preset not in ("", "launch", "hand_launch"):
            raise UserError(f"unknown reset preset {preset!r}; use '' (hand launch) or give a section")
        from mike_ros.models.terrain import Floor

        try:
            steps = [(float(x), float(h)) for x, h in step_downs]
        except (TypeError, ValueError):
            raise UserError(f"step-downs {step_downs!r} must be (position m, height m) pairs") from None
        floor = Floor(step_downs=steps, leg_length=self.params.leg_length)  # validates the heights
        if steps:  # refused before anything changes: the launch pose on a scratch model
            from mike_ros.models.mike import MikeModel

            if getattr(self, "_scratch", None) is None:
                self._scratch = MikeModel(self.params)  # its floor stays level
            self._scratch.reset(ic)
            _check_ahead([x for x, _ in steps], self._scratch.points()["hip"][0], "the launched walker")
        self.model.set_floor(floor)
        self.model.reset(ic)
        self._step_downs = steps
        self._last_heel_t = self.t

    def set_valves(self, valves):
        self.model.set_valves(valves)

    def set_pressure(self, pressure_pa=None, hip_pa=None, knee_pa=None):
        """Set the regulators [Pa]: ``pressure_pa`` both, ``hip_pa`` / ``knee_pa`` one each (they win)."""
        mpa = (lambda v: None if v is None else v / 1e6)
        self.model.set_pressure(mpa(pressure_pa), hip_mpa=mpa(hip_pa), knee_mpa=mpa(knee_pa))

    @property
    def pressure_pa(self):
        """The hip regulator [Pa] (Fig. 11's axis)."""
        return float(self.model.pressure)

    @property
    def knee_pressure_pa(self):
        return float(self.model.knee_pressure)

    def inject_step_down(self, position, height):
        from mike_ros.models.terrain import Floor

        _check_ahead([position], self.model.points()["hip"][0], "the walker")
        steps = self._step_downs + [(float(position), float(height))]
        floor = Floor(step_downs=steps, leg_length=self.params.leg_length)  # validates the height
        self.model.set_floor(floor)
        self._step_downs = steps

    @property
    def fallen(self):
        return bool(self.model.fallen)

    def foot_switches(self):
        fs = self.model.foot_switches()
        return bool(fs["inner"]), bool(fs["outer"])

    def advance(self, t_target):
        before = self.foot_switches()
        res = AdvanceResult(t=self.t)
        for ev in self.model.advance(t_target, stop_at_switch=True):
            if ev.kind == "heel_strike":
                d = ev.data
                period = ev.t - self._last_heel_t
                self._last_heel_t = ev.t
                e_loss = float(d.get("energy_loss", 0.0))
                e_after = float(self.model.energy()["total"])
                res.heel_strikes.append(HeelStrikeInfo(
                    step=int(d["step"]), stance_leg=d["stance"], time=float(ev.t),
                    section_names=list(d["section_names"]), section=[float(v) for v in d["section"]],
                    step_length=float(d["step_length"]), step_period=float(period),
                    energy_before=e_after + e_loss, energy_after=e_after))
            elif ev.kind == "fall":
                d = ev.data
                res.fall = (d.get("mode") or _fall_mode(d.get("reason", "")), d.get("reason", ""))
                if "quantity" in d:
                    res.fall_info = dict(quantity=d["quantity"], value=float(d["value"]), margin=float(d["margin"]))
        res.t = self.t
        res.switch_changed = self.foot_switches() != before
        return res

    def joint_state(self):
        js = self.model.joint_state()
        pos = [js["hip"], js["knee_inner"], js["knee_outer"]]
        vel = [js["hip_rate"], js["knee_inner_rate"], js["knee_outer_rate"]]
        return [float(v) for v in pos], [float(v) for v in vel]

    def muscles(self):
        from mike_ros.models.pneumatics import hip_stiffness

        pr = self.model.pressures()
        p = self.params
        active = max(pr["a"], pr["b"])
        setpoint = 0.0
        if pr["b"] > pr["a"]:
            setpoint = p.phi_sp
        elif pr["a"] > pr["b"]:
            setpoint = -p.phi_sp
        hip = self.model.joint_state()["hip"]
        # the active group's stiffness at the current hip angle (measured towards its setpoint)
        k = hip_stiffness(p, active, hip if setpoint >= 0 else -hip) if setpoint != 0.0 else 0.0
        return dict(regulator_pressure=self.pressure_pa, pressure_a=pr["a"], pressure_b=pr["b"],
                    pressure_c=pr["c"], pressure_d=pr["d"], hip_stiffness=float(k),
                    hip_setpoint=float(setpoint), co2_used=float(self.model.co2_used_kg))

    def walker(self):
        e = self.model.energy()
        hip = self.model.points()["hip"]
        return dict(steps=int(self.model.steps), hip_x=float(hip[0]), hip_y=float(hip[1]),
                    kinetic_energy=float(e["kinetic"]), potential_energy=float(e["potential"]),
                    stance_leg=self.model.stance,
                    phase="fallen" if self.model.fallen else
                    ("single support, swing knee free" if not self.model.locked else "single support, knees locked"))

    def segments(self):
        """Line segments ((x0, z0), (x1, z1)) of the walker in the sagittal plane [m]."""
        pts = self.model.points()
        hip, knee, sw, st = pts["hip"], pts["swing_knee"], pts["swing_foot"], pts["stance_foot"]
        return [(hip, knee), (knee, sw), (hip, st)]


def _fall_mode(reason):
    r = reason.lower()
    for key, mode in (("backward", "backward"), ("stalled", "backward"), ("scuff", "stumble"),
                      ("bent", "knee buckle"), ("knee", "knee buckle"), ("running", "running"),
                      ("fell", "forward")):
        if key in r:
            return mode
    return "fall"


# ------------------------------------------------------------------------------------------------
# Simplest walking model
# ------------------------------------------------------------------------------------------------
class SimplestPlant:
    model_name = "simplest"
    joint_names = ["hip"]

    def __init__(self, gamma=0.004, k=25.0, phi_sp=0.3, leg_length_m=1.0):
        from mike_ros.models.simplest import SimplestWalker

        if not leg_length_m > 0:
            raise UserError(f"simplest_leg_length_m must be > 0 m, got {leg_length_m}")
        self.walker_model = SimplestWalker(gamma=gamma, k=k, phi_sp=phi_sp, auto_setpoint=False)
        self.leg_length = float(leg_length_m)
        self.tau = math.sqrt(self.leg_length / G)  # [s] per dimensionless time unit
        self._t = 0.0  # [s], authoritative: stops land exactly on the requested times
        self._last_heel_t = 0.0
        self.reset()

    @property
    def t(self):
        return self._t

    def reset(self, preset="", section=None, t=None, step_downs=()):
        t_now = self._t if t is None else t
        if len(step_downs):
            self.inject_step_down(0.0, 0.0)  # refused, with the reason
        if section:
            if len(section) != 2:
                raise UserError(f"simplest walker reset section needs 2 values (theta, theta_dot), got {len(section)}")
            theta, theta_dot = float(section[0]), float(section[1])
        elif preset in ("", "launch", "hand_launch", "fixed_point"):
            theta, theta_dot = 0.1534, -0.1561  # paper Fig. 4 fixed point (gamma = 0.004)
        else:
            raise UserError(f"unknown reset preset {preset!r}; use '' or 'fixed_point' or give a section")
        self.walker_model.reset(theta=theta, theta_dot=theta_dot, stance_leg=0)
        self._t = t_now
        self._last_heel_t = t_now

    def set_valves(self, valves):
        side = (1 if valves.b else 0) - (1 if valves.a else 0)
        self.walker_model.set_setpoint_side(side)

    def set_pressure(self, pressure_pa=None, hip_pa=None, knee_pa=None):
        raise UserError("the simplest walker has no pneumatics; set its hip stiffness with the parameter 'k'")

    pressure_pa = 0.0

    def inject_step_down(self, position, height):
        raise UserError("step-downs need a floor profile, which the simplest walker (a slope) lacks; use model:=mike")

    @property
    def fallen(self):
        return self.walker_model.fallen is not None

    def foot_switches(self):
        st = self.walker_model.stance_leg
        return st == 0, st == 1

    def advance(self, t_target):
        res = AdvanceResult(t=self.t)
        w = self.walker_model
        while not self.fallen and self._t < t_target:
            wt = w.t
            ev = w.advance((t_target - self._t) / self.tau)
            self._t = t_target if ev.kind == "none" else self._t + (w.t - wt) * self.tau
            if ev.kind == "heel_strike":
                t = self.t
                res.heel_strikes.append(HeelStrikeInfo(
                    step=int(w.steps), stance_leg="inner" if w.stance_leg == 0 else "outer", time=t,
                    section_names=["theta", "theta_dot"], section=[float(ev.theta), float(ev.theta_dot)],
                    step_length=float(2.0 * math.sin(abs(ev.theta)) * self.leg_length),
                    step_period=t - self._last_heel_t, energy_before=float("nan"), energy_after=float("nan")))
                self._last_heel_t = t
                res.switch_changed = True
                break
            if ev.kind != "none":
                res.fall = ({"fall_forward": "forward", "fall_backward": "backward"}.get(ev.kind, ev.kind), ev.kind)
                break
        res.t = self.t
        return res

    def joint_state(self):
        w = self.walker_model
        phi_dot = w.y[3]
        rate = (-phi_dot if w.stance_leg == 0 else phi_dot) / self.tau
        return [float(w.hip_angle())], [float(rate)]

    def muscles(self):
        w = self.walker_model
        return dict(regulator_pressure=0.0, pressure_a=0.0, pressure_b=0.0, pressure_c=0.0, pressure_d=0.0,
                    hip_stiffness=float(w.params.k), hip_setpoint=float(w.setpoint_side * w.params.phi_sp),
                    co2_used=0.0)

    def walker(self):
        w = self.walker_model
        theta = w.y[0]
        return dict(steps=int(w.steps), hip_x=float(-math.sin(theta) * self.leg_length),
                    hip_y=float(math.cos(theta) * self.leg_length), kinetic_energy=float("nan"),
                    potential_energy=float("nan"), stance_leg="inner" if w.stance_leg == 0 else "outer",
                    phase="fallen" if self.fallen else "single support")

    def segments(self):
        w = self.walker_model
        theta, phi = w.y[0], w.y[2]
        hip = (-math.sin(theta) * self.leg_length, math.cos(theta) * self.leg_length)
        swing_angle = theta - phi  # eq. (1) convention: phi is the swing leg relative to the stance leg
        foot = (hip[0] + math.sin(swing_angle) * self.leg_length, hip[1] - math.cos(swing_angle) * self.leg_length)
        return [((0.0, 0.0), hip), (hip, foot)]


def make_plant(model, warm_up=True, **kw):
    """A plant by name. ``warm_up`` runs the compiled integrator once (numba compiles or loads its cache
    on the first call, which can take seconds) so that a simulation never stalls after its launch."""
    if model == "mike":
        plant = MikePlant(config=kw.get("config", "mike.yaml"), pressure_mpa=kw.get("pressure_mpa", 0.55),
                          hip_pressure_mpa=kw.get("hip_pressure_mpa"), knee_pressure_mpa=kw.get("knee_pressure_mpa"))
    elif model == "simplest":
        plant = SimplestPlant(gamma=kw.get("gamma", 0.004), k=kw.get("k", 25.0), phi_sp=kw.get("phi_sp", 0.3),
                              leg_length_m=kw.get("leg_length_m", 1.0))
    else:
        raise UserError(f"unknown model {model!r}; use 'mike' or 'simplest'")
    if warm_up:
        # two closed-loop steps reach every compiled path (swing, knee strike, heel strike); a first-call
        # compile in the middle of a step would stall a lockstep graph past the controller's watchdog
        from mike_ros.control.valve_controller import ValveControllerCore

        run_closed_loop(plant, ValveControllerCore(), steps=2, duration_s=5.0)
        plant.reset(t=0.0)
    return plant


# ------------------------------------------------------------------------------------------------
# Lockstep schedule
# ------------------------------------------------------------------------------------------------
class SimulationCore:
    """One plant, the current valve command and the lockstep schedule.

    The plant stops (:meth:`next_stop`) every ``sample_period_s``, at the controller's ``next_deadline``
    and at every foot-switch change, as it always has: the outputs (joint states, truth) are published
    there and the trajectory does not depend on how many of the stops the controller sees. A stop is an
    *exchange* (a sample out, the controller's answer awaited: one round trip) only when the controller
    could act on it (:meth:`exchange_due`): a foot-switch change, a fall, its ``next_deadline``, or its
    declared ``sample_due`` (the watchdog's keep-alive and plausibility limits,
    :meth:`mike_ros.control.valve_controller.ValveControllerCore.next_sample_due`). A controller that
    declares no ``sample_due`` gets a sample at every stop (the schedule before issue 13)."""

    def __init__(self, plant, sample_period_s=0.05, exchange_every_stop=False):
        if not sample_period_s > 0:
            raise UserError(f"sample_period_s must be > 0 s, got {sample_period_s}")
        self.plant = plant
        self.sample_period_s = float(sample_period_s)
        self.exchange_every_stop = bool(exchange_every_stop)
        self.deadline = None  # the controller's declared next_deadline [s], or None
        self.sample_due = None  # the controller's declared sample_due [s], or None (= sample every stop)
        self.seq = 0  # samples sent = lockstep round trips
        self.stops = 0  # plant stops (advance calls)
        self.last_sample_t = None
        self.max_sample_gap_s = 0.0  # longest simulated time between two samples (after the launch)
        self.valves = ValveState()
        self.heel_strikes = []
        self.fall = None
        self.fall_info = None  # dict(quantity, value, margin) of the fall, when the plant classifies it

    def next_stop(self):
        t = self.plant.t
        stop = t + self.sample_period_s
        if self.deadline is not None and t < self.deadline < stop:
            stop = self.deadline
        return stop

    def apply(self, valves, deadline=None, sample_due=None):
        self.valves = valves
        self.plant.set_valves(valves)
        self.deadline = deadline if deadline and deadline > 0 else None
        self.sample_due = sample_due if sample_due and sample_due > 0 else None

    def exchange_due(self, res):
        """Whether the stop just reached (``res``: its :class:`AdvanceResult`) must be sent to the
        controller and its answer awaited. Due times count from TIME_EPS before them, the tolerance of the
        controller's timers: a stop the controller would have acted on is never skipped."""
        if self.exchange_every_stop or self.sample_due is None or res.switch_changed or res.fall is not None:
            return True
        t = self.plant.t
        return any(d is not None and t >= d - TIME_EPS for d in (self.deadline, self.sample_due))

    def advance(self, t_stop=None):
        """Integrate to the next stop (or ``t_stop``), stopping early at a foot-switch change."""
        res = self.plant.advance(self.next_stop() if t_stop is None else t_stop)
        self.stops += 1
        self.heel_strikes.extend(res.heel_strikes)
        if res.fall is not None and self.fall is None:
            self.fall = (res.fall[0], res.fall[1], res.t, self.plant.walker()["steps"])
            self.fall_info = res.fall_info
        return res

    def next_sample(self, airborne=False, t=None):
        """(seq, t, inner, outer) of the sample to publish now; ``airborne``: both switches open (the
        walker lifted before a launch, at time ``t``), so the controller sees the touchdown after it."""
        self.seq += 1
        inner, outer = (False, False) if airborne else self.plant.foot_switches()
        t = self.plant.t if t is None else t
        if airborne:
            self.last_sample_t = None  # a launch starts the gap count afresh
        elif self.last_sample_t is not None:
            self.max_sample_gap_s = max(self.max_sample_gap_s, t - self.last_sample_t)
        if not airborne:
            self.last_sample_t = t
        return self.seq, t, inner, outer


LAUNCH_HOLD_S = 0.1  # [s] the sim node's default launch_hold_s: lifted, held, put down


def run_closed_loop(plant, controller, steps=None, duration_s=None, sample_period_s=0.05, on_heel_strike=None,
                    launch_hold_s=LAUNCH_HOLD_S, wire_time=None, exchange_every_stop=False):
    """Plant + controller core in lockstep, in-process (batch experiments; no ROS).

    The controller sees exactly what the ROS controller node sees: samples (t, inner, outer) at the
    stops :meth:`SimulationCore.exchange_due` picks (foot-switch changes, falls, the controller's
    deadlines and declared ``sample_due``), ``exchange_every_stop``: at every stop (every
    ``sample_period_s``, the schedule before issue 13; the same heel strikes). ``wire_time``: a function
    applied to the times that cross the wire (the samples' stamps, the declared deadlines), e.g. the
    graph's integer-nanosecond stamps (:func:`mike_ros.experiments.rigs.stamp_round_trip`). Returns the core."""
    core = SimulationCore(plant, sample_period_s, exchange_every_stop=exchange_every_stop)
    wire = wire_time or (lambda t: t)
    due = getattr(controller, "next_sample_due", lambda: None)

    def exchange(airborne=False, t=None):
        seq, t, inner, outer = core.next_sample(airborne, t)
        out = controller.on_sample(wire(t), inner, outer, seq)
        deadline, sample_due = controller.next_deadline(), due()
        core.apply(out.valves, None if deadline is None else wire(deadline),
                   None if sample_due is None else wire(sample_due))

    # a launch as the sim node does it: lifted (both feet up), held, then the stance foot is put down
    exchange(airborne=True, t=plant.t - launch_hold_s)
    exchange()
    while True:
        if core.fall is not None:
            break
        if steps is not None and len(core.heel_strikes) >= steps:
            break
        if duration_s is not None and plant.t >= duration_s - 1e-12:
            break
        t_stop = core.next_stop()
        if duration_s is not None:
            t_stop = min(t_stop, duration_s)
        n = len(core.heel_strikes)
        res = core.advance(t_stop)
        if on_heel_strike is not None:
            for hs in core.heel_strikes[n:]:
                on_heel_strike(hs)
        if core.exchange_due(res):
            exchange()
    return core
