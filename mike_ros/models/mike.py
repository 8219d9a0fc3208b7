"""Mike: a planar kneed walker with circular-arc feet and McKibben hip/knee muscles (paper Sections IV-V).

SI units throughout (m, kg, s, rad, N m, Pa gauge, kg of CO2); the YAML gives pressures in MPa.

Coordinates (derivation: ``tools/derive_mike_eom.py``, generated code: ``mike_eom_generated.py``)
-------------------------------------------------------------------------------------------------
Frame: x along the floor in the walking direction, y along the floor normal (gravity tilted by the slope
gamma; Mike's own floor is level, gamma = 0). Every segment angle is the absolute angle of its
proximal->distal direction from the downward floor normal, counter-clockwise positive ("distal end in
front" is positive). In 2-D a "leg" is one of Mike's two leg PAIRS (inner, outer).

Stance coordinates q = (q1, q2, q3): q1 the stance leg (its knee is locked as long as its extensor can hold
it, see below), q2 the swing thigh, q3 the swing
shank. The stance foot rolls without slip; the swing knee is free (3 DOF) until it reaches full extension
(knee strike, inelastic), then locked (2 DOF) until heel strike; it unlocks again only if the knee's
free acceleration would flex it (unilateral stop). Knee flexion psi = q2 - q3 >= 0.

Read-outs use Mike's hardware conventions: hip angle phi = (outer thigh angle) - (inner thigh angle),
positive = outer leg pair in front (the convention of ``mike_ros.control.feet_forward``); knee angle =
flexion psi of each pair (0 = straight).

Poincare section: just after each heel strike (post impact), in stance/swing-relative ("mirrored") form:
    (theta, theta_dot, swing_rate, p_swing_fwd, p_stance_fwd, p_knee_swing, p_knee_stance)
theta = q1 of the new stance leg [rad] (positive at the start of a step: hip behind the stance foot, the
same sign as the simplest walker's theta), theta_dot its rate [rad/s], swing_rate the rate of the new swing
leg (still straight) [rad/s], then the four muscle-group pressures [Pa]: the hip group that pulls the new
swing leg forward (B when the outer pair swings), the opposite hip group, the swing-knee extensors, the
stance-knee extensors. On level floor the swing leg angle at heel strike is -theta (both soles on the
floor), so it is not a section coordinate; with a step-down it is reported separately.

Actuation (:mod:`mike_ros.models.pneumatics`): the only input is the state of the four valves (A, B hip
pairs, C outer / D inner knee extensors, ``set_valves``); each group's pressure follows the valve with a
first-order lag, the hip torque is an eq. (10)-like spring with stiffness proportional to pressure and
setpoint +-phi_sp, damping proportional to pressure and growing towards the muscle's extension
(Section V-D); the knee extensors hold the swing knee against weak passive flexion springs.

Stance knee: Mike's stance knee is straight only because its extensor (C or D) pulls it against the
hyperextension stop. The moment the locked stance leg must transmit at the knee is computed from the
generated upper-body angular-momentum balance (``stance_knee_moment``); when the extending part of it
exceeds what the extensor gives at its current pressure (p T0 - kp0 + f_knee), the knee buckles: with the
whole body weight on it the buckle cannot be arrested (the load's flexing moment grows by ~W l_t ~ 17 N m
per rad of flexion, the extensor's by only Tk p ~ 1-6 N m/rad), so it ends the walk as a fall
("stance knee buckled"). ``knee_buckling = False`` restores the always-locked stance knee.

Impacts: heel strike solved in floating coordinates (hip x, y, four segment angles) with the new foot
rolling without slip and both knees locked during the impulse; knee strike as a plastic knee-stop impact in
stance coordinates. Both conserve what they should: heel strike the whole system's angular momentum about
the new contact point and the trailing leg's about the hip; knee strike the whole system's about the
stance contact point and the swing leg's about the hip (tests in ``test/test_mike_mechanics.py``).
"""

import math
from dataclasses import dataclass, field, replace

import numpy as np

from mike_ros.errors import UserError
from mike_ros.models import mike_core as core
from mike_ros.models.mike_eom_generated import (float_foot_jac, float_kinematics, float_mass, stance_energy,
                                                stance_mass, stance_points)
from mike_ros.models.pneumatics import R_CO2, co2_per_fill
from mike_ros.models.terrain import Floor

MPA = 1.0e6
LEGS = ("inner", "outer")
SECTION_NAMES = ["theta", "theta_dot", "swing_rate", "p_swing_fwd", "p_stance_fwd", "p_knee_swing",
                 "p_knee_stance"]


@dataclass
class MikeParams:
    """All model parameters in SI units. Build from ``config/mike.yaml`` with :func:`load_params`."""

    M_h: float
    m_t: float
    m_s: float
    l_t: float
    l_s: float
    c_t: float
    c_s: float
    I_t: float
    I_s: float
    R: float
    g: float = 9.81
    gamma: float = 0.0
    hip_k_per_pa: float = 5.0 / (0.6 * MPA)
    hip_c_per_pa: float = 0.0
    hip_c0: float = 0.0
    hip_beta: float = 0.0
    phi_sp: float = 0.3
    knee_T0: float = 0.0
    knee_Tk: float = 0.0
    knee_kp0: float = 0.0
    knee_kp: float = 0.0
    knee_c: float = 0.0
    hip_f_dry: float = 0.0
    knee_f_dry: float = 0.0
    friction_v_s: float = 0.05
    knee_release_s: float = 0.4
    psi_max: float = 2.0
    tau_fill: float = 0.05
    tau_vent: float = 0.05
    co2_per_pa: tuple = (0.0, 0.0, 0.0, 0.0)  # kg of CO2 per Pa of fill, groups A-D
    p_min: float = 0.1 * MPA
    p_max: float = 0.6 * MPA
    muscle_limit: float = 0.55 * MPA
    rtol: float = 1e-9
    atol: float = 1e-11
    h_max: float = 0.01
    phi_min: float = 0.05
    scuff_tol: float = 0.002
    fall_angle: float = 1.2
    max_step_time: float = 3.0
    knees_locked: bool = False
    knee_land_tol: float = 0.02
    knee_buckling: bool = True
    launch: dict = field(default_factory=dict)

    @property
    def leg_length(self):
        return self.l_t + self.l_s

    @property
    def total_mass(self):
        return self.M_h + 2.0 * (self.m_t + self.m_s)

    def P(self):
        return np.array([self.M_h, self.m_t, self.m_s, self.l_t, self.l_s, self.c_t, self.c_s, self.I_t,
                         self.I_s, self.R, self.g, self.gamma], dtype=float)

    def leg_inertia_about_hip(self):
        """Moment of inertia [kg m^2] of a straight leg about the hip."""
        return (self.I_t + self.m_t * self.c_t**2 + self.I_s + self.m_s * (self.l_t + self.c_s) ** 2)

    def eq12(self):
        """Paper eq. (12): the swing leg's acceleration decelerates the stance leg when I < m c (l - c).

        Returns (I about the leg CoM, m c (l - c), holds) for the straight leg."""
        m = self.m_t + self.m_s
        if m <= 0:
            return 0.0, 0.0, False
        c = (self.m_t * self.c_t + self.m_s * (self.l_t + self.c_s)) / m
        I_cm = self.leg_inertia_about_hip() - m * c**2
        rhs = m * c * (self.leg_length - c)
        return I_cm, rhs, I_cm < rhs

    def validate(self):
        def need(cond, key, msg):
            if not cond:
                raise UserError(f"parameter '{key}' {msg}")

        for key in ("M_h", "l_t", "l_s", "g"):
            v = getattr(self, key)
            need(np.isfinite(v) and v > 0, key, f"must be a positive number, got {v}")
        for key in ("m_t", "m_s", "I_t", "I_s", "R", "c_t", "c_s", "tau_fill", "tau_vent", "hip_k_per_pa",
                    "hip_c_per_pa", "hip_c0", "knee_T0", "knee_Tk", "knee_kp0", "knee_kp", "knee_c",
                    "hip_f_dry", "knee_f_dry"):
            v = getattr(self, key)
            need(np.isfinite(v) and v >= 0, key, f"must be a non-negative number, got {v}")
        need(self.tau_fill > 0 and self.tau_vent > 0, "tau_fill/tau_vent", "must be > 0 s")
        need(self.c_t <= self.l_t, "c_t", f"(thigh CoM {self.c_t} m) must lie on the thigh (<= l_t = {self.l_t} m)")
        need(self.c_s <= self.l_s, "c_s", f"(shank CoM {self.c_s} m) must lie on the shank (<= l_s = {self.l_s} m)")
        need(self.R <= self.l_s, "R", f"(foot radius {self.R} m) must not exceed the shank length {self.l_s} m "
             "(the arc centre lies on the shank)")
        need(abs(self.gamma) < 0.5, "gamma", f"(slope {self.gamma} rad) must be a small angle (|gamma| < 0.5)")
        need(0 < self.p_min < self.p_max, "pressure range", "needs 0 < min < max")
        need(0 <= self.phi_sp < 1.5, "phi_sp", f"(hip setpoint {self.phi_sp} rad) must be in [0, 1.5)")
        need(np.isfinite(self.friction_v_s) and self.friction_v_s > 0, "friction_v_s",
             f"(velocity scale of the dry friction) must be > 0 rad/s, got {self.friction_v_s}")
        need(self.knee_release_s > 0, "knee_release_s", "must be > 0 s")
        need(0.0 <= self.hip_beta <= 1.0, "hip_beta", f"(length dependence of the hip damping) must be in [0, 1], got {self.hip_beta}")
        if not self.knees_locked:
            need(self.m_s > 0 and (self.I_s > 0 or self.c_s > 0), "m_s",
                 "and the shank inertia must be positive for a free knee (else set knees_locked)")
        return self


def _get_number(d, path, source="config/mike.yaml"):
    """Number at dotted key ``path``; ``source`` (the file given) names it in the message.

    YAML booleans are refused where a number is expected (``total_kg: true`` is not 1 kg), as are
    strings, lists and non-finite values."""
    cur = d
    for k in path.split("."):
        if not isinstance(cur, dict) or k not in cur:
            raise UserError(f"{source}: missing key '{path}'; restore it from the repository's config/mike.yaml")
        cur = cur[k]
    if isinstance(cur, bool) or not isinstance(cur, (int, float)):
        raise UserError(f"{source}: key '{path}' must be a number, got {cur!r}")
    v = float(cur)
    if not np.isfinite(v):
        raise UserError(f"{source}: key '{path}' must be finite, got {cur!r}")
    return v


def _get_bool(d, path, source):
    cur = d
    for k in path.split("."):
        if not isinstance(cur, dict) or k not in cur:
            raise UserError(f"{source}: missing key '{path}'; restore it from the repository's config/mike.yaml")
        cur = cur[k]
    if not isinstance(cur, bool):
        raise UserError(f"{source}: key '{path}' must be true or false, got {cur!r}")
    return cur


def params_from_config(cfg, source="config/mike.yaml"):
    """Build :class:`MikeParams` from the parsed ``config/mike.yaml``; bad keys raise UserError naming
    ``source`` (the file the values came from)."""
    def _get(d, path):
        return _get_number(d, path, source)

    if not isinstance(cfg, dict):
        raise UserError(f"{source}: expected a mapping of sections (mass, geometry, ...), got {type(cfg).__name__}")
    M = _get(cfg, "mass.total_kg")
    ft, fs = _get(cfg, "mass.thigh_fraction"), _get(cfg, "mass.shank_fraction")
    for key, v in (("mass.total_kg", M), ("mass.thigh_fraction", ft), ("mass.shank_fraction", fs)):
        if v < 0:
            raise UserError(f"{source}: key '{key}' must be >= 0, got {v}")
    if 2 * (ft + fs) >= 1.0:
        raise UserError(f"{source}: keys 'mass.thigh_fraction' + 'mass.shank_fraction' leave no hip mass "
                        "(2 (thigh + shank) must be < 1)")
    L = _get(cfg, "geometry.leg_length_m")
    if not (0 < L <= _get(cfg, "geometry.height_m")):
        raise UserError(f"{source}: key 'geometry.leg_length_m' = {L} must be in (0, height_m]")
    ftl = _get(cfg, "geometry.thigh_length_frac")
    if not (0 < ftl < 1):
        raise UserError(f"{source}: key 'geometry.thigh_length_frac' = {ftl} must be in (0, 1)")
    l_t, l_s = ftl * L, (1 - ftl) * L
    m_t, m_s = ft * M, fs * M
    c_t = _get(cfg, "geometry.thigh_com_frac") * L
    c_s = _get(cfg, "geometry.shank_com_frac") * L
    I_t = m_t * (_get(cfg, "geometry.thigh_gyration_frac") * L) ** 2
    I_s = m_s * (_get(cfg, "geometry.shank_gyration_frac") * L) ** 2
    R = _get(cfg, "geometry.foot_radius_frac") * L
    p_max_hip = _get(cfg, "hip.max_pressure_mpa") * MPA
    k_max = _get(cfg, "hip.stiffness_at_max_nm_per_rad")
    if k_max < 0 or p_max_hip <= 0:
        raise UserError(f"{source}: keys 'hip.stiffness_at_max_nm_per_rad' / 'hip.max_pressure_mpa' must be positive")
    zeta = _get(cfg, "hip.damping_ratio_at_max")
    if zeta < 0:
        raise UserError(f"{source}: key 'hip.damping_ratio_at_max' must be >= 0, got {zeta}")
    p = MikeParams(M_h=M * (1 - 2 * (ft + fs)), m_t=m_t, m_s=m_s, l_t=l_t, l_s=l_s, c_t=c_t, c_s=c_s, I_t=I_t,
                   I_s=I_s, R=R, g=_get(cfg, "environment.g"), gamma=_get(cfg, "environment.slope_rad"))
    I_sw = p.leg_inertia_about_hip()
    p.hip_k_per_pa = k_max / p_max_hip
    p.hip_c_per_pa = zeta * 2.0 * math.sqrt(k_max * I_sw) / p_max_hip
    p.hip_c0 = _get(cfg, "hip.bearing_damping_nms")
    p.hip_beta = _get(cfg, "hip.damping_length_dependence")
    p.phi_sp = _get(cfg, "hip.setpoint_rad")
    p.knee_T0 = _get(cfg, "knee.extensor_torque_nm_per_mpa") / MPA
    p.knee_Tk = _get(cfg, "knee.extensor_stiffness_nm_per_rad_mpa") / MPA
    p.knee_kp0 = _get(cfg, "knee.passive_preload_nm")
    p.knee_kp = _get(cfg, "knee.passive_stiffness_nm_per_rad")
    p.knee_c = _get(cfg, "knee.damping_nms")
    p.hip_f_dry = _get(cfg, "hip.dry_friction_nm")
    p.knee_f_dry = _get(cfg, "knee.dry_friction_nm")
    p.friction_v_s = _get(cfg, "simulation.friction_velocity_scale_rad_s")
    p.knee_release_s = _get(cfg, "knee.release_s")
    p.psi_max = _get(cfg, "knee.max_flexion_rad")
    p.p_min = _get(cfg, "pneumatics.regulator_min_mpa") * MPA
    p.p_max = _get(cfg, "pneumatics.regulator_max_mpa") * MPA
    p.muscle_limit = _get(cfg, "pneumatics.muscle_limit_mpa") * MPA
    p.tau_fill = _get(cfg, "pneumatics.tau_fill_s")
    p.tau_vent = _get(cfg, "pneumatics.tau_vent_s")
    n = _get(cfg, "pneumatics.muscles_per_group")
    T = _get(cfg, "pneumatics.gas_temperature_k")
    vh = _get(cfg, "pneumatics.hip_muscle_volume_cm3") * 1e-6
    vk = _get(cfg, "pneumatics.knee_muscle_volume_cm3") * 1e-6
    if n < 0 or T <= 0 or vh < 0 or vk < 0:
        raise UserError(f"{source}: keys 'pneumatics.muscles_per_group', 'gas_temperature_k', '*_volume_cm3' "
                        "must be positive")
    ch, ck = co2_per_fill(vh, n, 1.0, T), co2_per_fill(vk, n, 1.0, T)
    p.co2_per_pa = (ch, ch, ck, ck)
    p.rtol = _get(cfg, "simulation.rtol")
    p.atol = _get(cfg, "simulation.atol")
    p.h_max = _get(cfg, "simulation.max_step_s")
    p.phi_min = _get(cfg, "simulation.heel_strike_min_interleg_rad")
    p.scuff_tol = _get(cfg, "simulation.scuff_tolerance_m")
    p.fall_angle = _get(cfg, "simulation.fall_angle_rad")
    p.max_step_time = _get(cfg, "simulation.max_step_time_s")
    p.knee_land_tol = _get(cfg, "simulation.knee_landing_tolerance_rad")
    p.knee_buckling = _get_bool(cfg, "knee.stance_knee_can_buckle", source)
    if not (0.0 <= p.knee_land_tol < 0.2):
        raise UserError(f"{source}: key 'simulation.knee_landing_tolerance_rad' must be in [0, 0.2) rad")
    p.launch = {k: _get(cfg, f"launch.{k}") for k in ("theta_rad", "theta_dot_rad_s", "swing_rate_rad_s")}
    for key, v in (("simulation.rtol", p.rtol), ("simulation.atol", p.atol), ("simulation.max_step_s", p.h_max),
                   ("simulation.fall_angle_rad", p.fall_angle), ("simulation.max_step_time_s", p.max_step_time)):
        if v <= 0:
            raise UserError(f"{source}: key '{key}' must be > 0, got {v}")
    try:
        p.validate()
    except UserError as exc:
        raise UserError(f"{source}: {exc}") from None
    return p


def load_params(path="mike.yaml"):
    """Load and validate Mike's parameters from ``config/mike.yaml`` (or a given YAML path)."""
    from mike_ros.config import load_yaml

    from mike_ros.config import find_config

    return params_from_config(load_yaml(path), source=find_config(path))


def check_pressure(p_mpa, params=None):
    """Validate a regulator pressure given in MPa; returns Pa."""
    lo = params.p_min / MPA if params else 0.1
    hi = params.p_max / MPA if params else 0.6
    try:
        v = float(p_mpa)
    except (TypeError, ValueError):
        raise UserError(f"--pressure must be a number in MPa, got {p_mpa!r}") from None
    if not (np.isfinite(v) and lo - 1e-12 <= v <= hi + 1e-12):
        raise UserError(f"--pressure {p_mpa} MPa is outside the regulator range {lo}-{hi} MPa (paper IV-B); "
                        f"give a value in that range")
    return v * MPA


@dataclass(frozen=True)
class Event:
    """Something that happened at time t [s]: kind in {'heel_strike', 'foot_switch', 'knee_strike',
    'knee_unlock', 'fall'}; ``data`` holds details (section state for heel strikes, leg and contact
    for foot switches, reason for falls)."""

    kind: str
    t: float
    data: dict


@dataclass
class InitialCondition:
    """Start state, just after a heel strike of leg pair ``stance`` by default (SI units).

    theta, theta_dot: stance leg angle/rate; swing (None = -theta, both soles on a level floor) and
    swing_rate: the swing thigh; knee, knee_rate: swing-knee flexion; pressures: gauge Pa of groups A-D
    (None = the state a steady gait has just before this heel strike: previous swing leg's hip group and
    both knee groups full, the rest vented)."""

    stance: str = "inner"
    theta: float = 0.20  # defaults = the hand launch of config/mike.yaml (converges at 0.55 MPa)
    theta_dot: float = -0.80
    swing: float = None
    swing_rate: float = -0.80
    knee: float = 0.0
    knee_rate: float = 0.0
    pressures: tuple = None
    t: float = 0.0
    x: float = 0.0

    @classmethod
    def hand_launch(cls, params, **overrides):
        """The hand launch of ``params.launch`` (config/mike.yaml), with optional field overrides."""
        L = params.launch or {}
        kw = dict(theta=L.get("theta_rad", cls.theta), theta_dot=L.get("theta_dot_rad_s", cls.theta_dot),
                  swing_rate=L.get("swing_rate_rad_s", cls.swing_rate))
        kw.update(overrides)
        return cls(**kw)


def mirrored_pressure_indices(stance):
    """Indices (into A, B, C, D) of (swing_fwd, stance_fwd, knee_swing, knee_stance) for a stance leg."""
    return (1, 0, 2, 3) if stance == "inner" else (0, 1, 3, 2)


class MikeModel:
    """Mike's hybrid dynamics with valve commands as the only actuation input.

    Typical use (with the feet-forward controller)::

        m = MikeModel(load_params(), pressure_mpa=0.55)
        m.reset(InitialCondition())
        m.set_valves(ValveState(...))
        events = m.advance(t_target)   # stops early at a foot-switch change (stop_at_switch=True)
    """

    def __init__(self, params=None, floor=None, pressure_mpa=0.55):
        self.params = (params or load_params()).validate()
        self.floor = floor if floor is not None else Floor()
        self._P = self.params.P()
        self._C = np.zeros(core.NC)
        self._fill_C()
        self.set_pressure(pressure_mpa)
        self.reset(InitialCondition())

    # ---------------------------------------------------------------- configuration
    def _fill_C(self):
        p, C = self.params, self._C
        C[core.C_KHIP] = p.hip_k_per_pa
        C[core.C_CHIP] = p.hip_c_per_pa
        C[core.C_CHIP0] = p.hip_c0
        C[core.C_PHISP] = p.phi_sp
        C[core.C_BETA] = p.hip_beta
        C[core.C_KT0], C[core.C_KTK], C[core.C_KP0], C[core.C_KP], C[core.C_KC] = (
            p.knee_T0, p.knee_Tk, p.knee_kp0, p.knee_kp, p.knee_c)
        C[core.C_TAUF], C[core.C_TAUV] = p.tau_fill, p.tau_vent
        C[core.C_CO2A:core.C_CO2D + 1] = p.co2_per_pa
        C[core.C_PHIMIN] = p.phi_min
        C[core.C_SCUFF] = p.scuff_tol
        C[core.C_FALL] = p.fall_angle
        C[core.C_FORCELOCK] = 1.0 if p.knees_locked else 0.0
        C[core.C_PSIMAX] = p.psi_max
        C[core.C_KLAND] = p.knee_land_tol
        C[core.C_FHIP], C[core.C_FKNEE], C[core.C_FVS] = p.hip_f_dry, p.knee_f_dry, p.friction_v_s
        C[core.C_BUCKLE] = 1.0 if (p.knee_buckling and not p.knees_locked) else 0.0  # rigid legs cannot buckle

    def set_pressure(self, pressure_mpa):
        """Set the regulator output pressure [MPa] (validated against 0.1-0.6 MPa); takes effect now."""
        self.pressure = check_pressure(pressure_mpa, self.params)
        self._C[core.C_PREG] = self.pressure

    def set_floor(self, floor):
        self.floor = floor
        self._fx = np.ascontiguousarray(floor.edges, dtype=float)
        self._fh = np.ascontiguousarray(floor.heights, dtype=float)

    def set_valves(self, valves):
        """Command the four valve groups (any object with booleans a, b, c, d, e.g. ValveState)."""
        self.valves = (bool(valves.a), bool(valves.b), bool(valves.c), bool(valves.d))
        self._C[core.C_VA:core.C_VD + 1] = [1.0 if v else 0.0 for v in self.valves]

    # ---------------------------------------------------------------- state
    def reset(self, ic=None, valves=None):
        """Start from ``ic`` (an :class:`InitialCondition`); valves default to the steady pre-heel-strike state."""
        ic = ic or InitialCondition()
        if ic.stance not in LEGS:
            raise UserError(f"initial condition stance must be 'inner' or 'outer', got {ic.stance!r}")
        p = self.params
        self.set_floor(self.floor)
        self.stance = ic.stance
        self.t = float(ic.t)
        swing = -ic.theta if ic.swing is None else ic.swing
        if ic.knee < 0:
            raise UserError(f"initial knee flexion {ic.knee} rad must be >= 0 (0 = straight)")
        y = np.zeros(12)
        y[0], y[1], y[2] = ic.theta, swing, swing - ic.knee
        y[3], y[4], y[5] = ic.theta_dot, ic.swing_rate, ic.swing_rate - ic.knee_rate
        if ic.pressures is None:
            sw, st, ks, kst = mirrored_pressure_indices(ic.stance)
            pr = np.zeros(4)
            pr[st] = self.pressure  # the hip group that put this (new stance) leg forward
            pr[ks] = self.pressure
            pr[kst] = self.pressure
        else:
            pr = np.asarray(ic.pressures, dtype=float)
        y[6:10] = pr
        self.y = y
        self.h_st = self.floor.height(ic.x)
        self.x0 = ic.x + p.R * ic.theta  # rolling reference: contact at x = ic.x now
        self._C[core.C_OUTER_STANCE] = 1.0 if self.stance == "outer" else 0.0
        self._C[core.C_X0], self._C[core.C_HST] = self.x0, self.h_st
        self.locked = bool(ic.knee <= 0.0) or self.params.knees_locked
        self.fallen = False
        self.fall_reason = None
        self.steps = 0
        self.t_last_heel = self.t
        self.x_landing = float(ic.x)
        self._h = 1e-3
        self._knee_events = 0
        self.nsteps_integrator = 0
        if valves is None:
            sw, st, ks, kst = mirrored_pressure_indices(ic.stance)
            v = [False, False, True, True]
            v[st] = True
            from types import SimpleNamespace

            valves = SimpleNamespace(a=v[0], b=v[1], c=v[2], d=v[3])
        self.set_valves(valves)
        self._settle_knee()

    @property
    def swing(self):
        return "outer" if self.stance == "inner" else "inner"

    def _ev(self):
        return core.events(self.y, self.locked, self._P, self._C, self._fx, self._fh)

    def _settle_knee(self):
        """Decide the swing knee's phase at a stop: unlock if its free acceleration flexes it."""
        if self.params.knees_locked:
            self.locked = True
            self.y[2], self.y[5] = self.y[1], self.y[4]
            return None
        psi = self.y[1] - self.y[2]
        if self.locked:
            if self._ev()[3] > 0.0 and self._knee_events < 200:
                self.locked = False
                self._knee_events += 1
                return "knee_unlock"
        elif psi <= 0.0 and (self.y[4] - self.y[5]) <= 0.0:
            self.locked = True
            self.y[2], self.y[5] = self.y[1], self.y[4]
            if self._ev()[3] > 0.0 and self._knee_events < 200:
                self.locked = False
        return None

    # ---------------------------------------------------------------- impacts
    def embed(self, y=None):
        """Floating coordinates (p, pd) of the current state: leg a = stance, leg b = swing."""
        y = self.y if y is None else y
        P = self.params
        q1, u1 = y[0], y[3]
        pts = stance_points(y[0:3], self.x0, self.h_st, self._P)
        lR = P.leg_length - P.R
        vhx = (-P.R - lR * math.cos(q1)) * u1
        vhy = (-lR * math.sin(q1)) * u1
        p = np.array([pts[0], pts[1], q1, q1, y[1], y[2]])
        pd = np.array([vhx, vhy, u1, u1, y[4], y[5]])
        return p, pd

    def heel_strike_map(self, y):
        """Impact at heel strike. Returns (pd_minus, pd_plus, p, impulse (x, y) at the new foot)."""
        p, pdm = self.embed(y)
        M = float_mass(p, self._P)
        Jf = float_foot_jac(p, self._P)
        J = np.zeros((4, 6))
        J[0] = Jf[2]
        J[0, 5] += self.params.R  # rolling of the new stance foot: v_centre_x + R * omega_shank = 0
        J[1] = Jf[3]
        J[2, 2], J[2, 3] = 1.0, -1.0  # old stance knee stays locked through the impulse
        J[3, 4], J[3, 5] = 1.0, -1.0  # new stance knee (extended) locked
        K = np.zeros((10, 10))
        K[:6, :6] = M
        K[:6, 6:] = -J.T
        K[6:, :6] = J
        rhs = np.concatenate([M @ pdm, np.zeros(4)])
        sol = np.linalg.solve(K, rhs)
        return pdm, sol[:6], p, sol[6:8]

    def knee_strike_map(self, y):
        """Plastic knee-stop impact in stance coordinates; returns the new u (3)."""
        M = stance_mass(y[0:3], self._P)
        G = np.array([0.0, 1.0, -1.0])
        Minv_G = np.linalg.solve(M, G)
        lam = (G @ y[3:6]) / (G @ Minv_G)
        return y[3:6] - Minv_G * lam

    # ---------------------------------------------------------------- read-outs
    def energy(self, y=None):
        """dict(kinetic, potential, total, work [J]); work = energy put in by muscles and dampers so far."""
        y = self.y if y is None else y
        T, V = stance_energy(y[0:3], y[3:6], self.x0, self.h_st, self._P)
        return dict(kinetic=T, potential=V, total=T + V, work=float(y[11]))

    def foot_switches(self):
        """Contact of each leg pair: the stance pair is on the floor (True), the swing pair is not."""
        return {"inner": self.stance == "inner", "outer": self.stance == "outer"}

    def thigh_angles(self):
        """Absolute thigh angles (inner, outer) [rad] and rates [rad/s]."""
        y = self.y
        if self.stance == "inner":
            return (y[0], y[1]), (y[3], y[4])
        return (y[1], y[0]), (y[4], y[3])

    def joint_state(self):
        """Hip angle (outer - inner thigh, + = outer in front) and knee flexions (0 = straight), with rates."""
        (ti, to), (wi, wo) = self.thigh_angles()
        y = self.y
        psi, dpsi = y[1] - y[2], y[4] - y[5]
        if self.stance == "inner":
            knees = dict(knee_inner=0.0, knee_inner_rate=0.0, knee_outer=psi, knee_outer_rate=dpsi)
        else:
            knees = dict(knee_inner=psi, knee_inner_rate=dpsi, knee_outer=0.0, knee_outer_rate=0.0)
        d = dict(hip=to - ti, hip_rate=wo - wi, stance_leg=y[0], stance_leg_rate=y[3])
        d.update(knees)
        return d

    def stance_knee_hold(self, y=None):
        """(demand, supply) [N m] of the stance knee now: the extending torque the locked stance leg needs
        at its knee (negative: the hyperextension stop holds it) and the extending torque its extensor
        gives at full extension (pressure x T0 - passive preload + knee dry friction)."""
        y = self.y if y is None else y
        a, _free, _pw = core.accelerations(y, self.locked, self._P, self._C)
        d, s = core.stance_knee_hold(y, a, self._C, self._P)
        return float(d), float(s)

    def pressures(self):
        """Gauge pressures [Pa] of groups A, B, C, D."""
        return dict(zip("abcd", (float(v) for v in self.y[6:10])))

    @property
    def co2_used_kg(self):
        return float(self.y[10])

    def points(self):
        """Hip, swing knee, swing foot arc centre, stance foot arc centre: world (x, y) [m]."""
        pts = stance_points(self.y[0:3], self.x0, self.h_st, self._P)
        return dict(hip=(pts[0], pts[1]), swing_knee=(pts[2], pts[3]), swing_foot=(pts[4], pts[5]),
                    stance_foot=(pts[6], pts[7]))

    def section(self):
        """Mirrored section coordinates (see module doc) of the current state."""
        y = self.y
        idx = mirrored_pressure_indices(self.stance)
        return np.array([y[0], y[3], y[4]] + [y[6 + i] for i in idx])

    # ---------------------------------------------------------------- integration
    def _fall(self, reason, events):
        self.fallen = True
        self.fall_reason = reason
        events.append(Event("fall", self.t, dict(reason=reason, steps=self.steps)))

    def advance(self, t_target, stop_at_switch=True):
        """Integrate to ``t_target`` [s] with the current valves; returns the list of :class:`Event`.

        Stops early, exactly at the event time, after a heel strike (a foot-switch change) when
        ``stop_at_switch``; after a fall the state stays frozen and nothing more happens."""
        out = []
        p = self.params
        while not self.fallen and self.t < t_target:
            t_stall = self.t_last_heel + p.max_step_time
            t_end = min(t_target, t_stall)
            if t_end <= self.t:
                self._fall("stalled: no heel strike within max_step_time (fell backward or stood still)", out)
                break
            t, y, code, h, n = core.integrate(self.t, self.y, t_end, self.locked, self._P, self._C, self._fx,
                                              self._fh, p.rtol, p.atol, p.h_max, self._h)
            self.nsteps_integrator += n
            self.t, self.y = t, y
            self._h = max(h, 1e-6)
            if code == core.EV_NONE:
                if self.t >= t_stall and self.t < t_target:
                    self._fall("stalled: no heel strike within max_step_time (fell backward or stood still)", out)
                continue
            if code == core.EV_KNEE:
                u_minus = self.y[3:6].copy()
                self.y[3:6] = self.knee_strike_map(self.y)
                self.y[2] = self.y[1]
                self.y[5] = self.y[4]
                self.locked = True
                self._knee_events += 1
                out.append(Event("knee_strike", self.t, dict(leg=self.swing, u_minus=u_minus,
                                                              u_plus=self.y[3:6].copy())))
                ev = self._ev()
                pts = self.points()
                ahead = pts["swing_foot"][0] - pts["stance_foot"][0] >= p.phi_min * p.leg_length
                if ev[0] <= 0.0 and ahead:
                    # the knee straightened while the foot was brushing the floor in front: it lands now
                    out.extend(self._heel_strike())
                    if stop_at_switch:
                        break
                    continue
                if self._settle_knee() == "knee_unlock":
                    out.append(Event("knee_unlock", self.t, dict(leg=self.swing)))
            elif code == core.EV_UNLOCK:
                self.locked = False
                self._knee_events += 1
                out.append(Event("knee_unlock", self.t, dict(leg=self.swing)))
            elif code == core.EV_FALL:
                if abs(self.y[0]) >= p.fall_angle - 1e-9:
                    reason = "fell %s: stance leg past %.2f rad" % ("forward" if self.y[0] < 0 else "backward",
                                                                     p.fall_angle)
                else:
                    reason = "fell: swing knee over-flexed"
                self._fall(reason, out)
            elif code == core.EV_BUCKLE:
                demand, supply = self.stance_knee_hold()
                self._fall("fell: stance knee buckled (holding torque %.3f N m > extensor %.3f N m at %.3f MPa)"
                           % (demand, supply, self.y[8 if self.stance == "outer" else 9] / MPA), out)
            elif code == core.EV_SCUFF:
                self._fall("stumbled: swing foot hit the floor before passing the stance foot (scuff)", out)
            elif code == core.EV_BENT and (self.y[1] - self.y[2]) <= p.knee_land_tol and (self.y[4] - self.y[5]) <= 0.0:
                # landing with the knee within knee_land_tol of full extension and extending: the knee stop
                # and the floor impacts follow each other in the same instant (knee strike, then heel strike)
                u_minus = self.y[3:6].copy()
                self.y[3:6] = self.knee_strike_map(self.y)
                self.y[2], self.y[5] = self.y[1], self.y[4]
                self.locked = True
                out.append(Event("knee_strike", self.t, dict(leg=self.swing, u_minus=u_minus,
                                                              u_plus=self.y[3:6].copy(), at_landing=True)))
                out.extend(self._heel_strike())
                if stop_at_switch:
                    break
            elif code == core.EV_BENT:
                self._fall("fell forward: swing foot hit the floor in front of the stance foot with its knee still bent "
                           "(toe stub / bent-knee landing)", out)
            elif code == core.EV_HEEL:
                ev = self._heel_strike()
                out.extend(ev)
                if stop_at_switch:
                    break
        return out

    def _heel_strike(self):
        p = self.params
        y = self.y
        E_minus = self.energy()["total"]
        pre = dict(q=y[0:3].copy(), u=y[3:6].copy())
        pdm, pdp, pf, imp = self.heel_strike_map(y)
        pts = stance_points(y[0:3], self.x0, self.h_st, self._P)
        x_new_foot, y_new_centre = pts[4], pts[5]
        step_length = x_new_foot - self.x_landing  # between successive contact points at landing
        self.x_landing = x_new_foot
        old_stance = self.stance
        self.stance = "outer" if old_stance == "inner" else "inner"
        ynew = y.copy()
        ynew[0], ynew[1], ynew[2] = pf[4], pf[2], pf[3]
        ynew[3], ynew[4], ynew[5] = pdp[4], pdp[2], pdp[3]
        self.h_st = y_new_centre - p.R
        self.x0 = x_new_foot + p.R * ynew[0]
        self._C[core.C_OUTER_STANCE] = 1.0 if self.stance == "outer" else 0.0
        self._C[core.C_X0], self._C[core.C_HST] = self.x0, self.h_st
        self.y = ynew
        self.locked = True
        self._knee_events = 0
        E_plus = self.energy()["total"]
        # trailing (old stance) foot vertical velocity after impact: must leave the floor
        Jf = float_foot_jac(pf, self._P)
        v_trail = Jf[0:2] @ pdp
        v_trail_y = v_trail[1]
        dt_step = self.t - self.t_last_heel
        self.t_last_heel = self.t
        self.steps += 1
        sec = self.section()
        data = dict(step=self.steps, stance=self.stance, section=sec, section_names=SECTION_NAMES,
                    swing_angle=float(ynew[1]), step_time=dt_step, step_length=float(step_length),
                    x=float(x_new_foot), floor=float(self.h_st), energy_loss=float(E_minus - E_plus),
                    impulse=(float(imp[0]), float(imp[1])), trailing_foot_vy=float(v_trail_y),
                    co2_kg=self.co2_used_kg, pre=pre, pd_minus=pdm, pd_plus=pdp, p_float=pf)
        evs = [Event("heel_strike", self.t, data),
               Event("foot_switch", self.t, dict(leg=self.stance, contact=True)),
               Event("foot_switch", self.t, dict(leg=old_stance, contact=False))]
        self._settle_knee()
        return evs
