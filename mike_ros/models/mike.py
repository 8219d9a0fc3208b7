"""Mike: a planar kneed walker with circular-arc feet and McKibben hip/knee muscles (paper Sections IV-V).

SI units throughout (m, kg, s, rad, N m, Pa gauge, kg of CO2); the YAML gives pressures in MPa.

Coordinates (derivation: ``tools/derive_mike_eom.py``, generated code: ``mike_eom_generated.py``)
-------------------------------------------------------------------------------------------------
Frame: x along the floor in the walking direction, y along the floor normal (gravity tilted by the slope
gamma; Mike's own floor is level, gamma = 0). Every segment angle is the absolute angle of its
proximal->distal direction from the downward floor normal, counter-clockwise positive ("distal end in
front" is positive). In 2-D a "leg" is one of Mike's two leg PAIRS (inner, outer).

Knee hinge and arc-foot centre may sit off the thigh/shank line (``knee_axis_offset``, measured from the
hip -> arc-centre line, and ``foot_centre_offset``, from the shank axis; config geometry.*_offset_m): the
segment angles are those of the mass axes; the generator's docstring has the geometry.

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
floor; -theta - 2 atan(d_f / (l - R)) with a foot-centre offset d_f), so it is not a section coordinate;
with a step-down it is reported separately.

Actuation (:mod:`mike_ros.models.mckibben`, :mod:`mike_ros.models.pneumatics`): the only input is the
state of the four valves (A, B hip pairs, C outer / D inner knee extensors, ``set_valves``) and the two
regulator pressures (hip groups A, B; knee groups C, D; ``set_pressure``). Each group is two McKibben
muscles (braid force law, pull-only, threshold pressure, losses strongest near maximal extension) plus the
dead volume of its hose; its gas fills from its regulator and vents to the atmosphere through the valve
orifice (choked/subsonic compressible flow), the muscle volume changing with its contraction. A filled hip
group pulls the swing leg to the angle where it reaches its maximum contraction (the setpoint +-phi_sp),
with the paper's 5 N m/rad at 0.6 MPa there; the knee extensors hold the knee against weak passive
flexion springs. CO2 use = gas taken from the regulators.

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
from mike_ros.models.mike_eom_generated import (float_foot_jac, float_kinematics, float_mass, stance_contact_force,
                                                stance4_energy, stance4_mass, stance_energy, stance_mass,
                                                stance_points)
from mike_ros.models import mckibben
from mike_ros.models.mckibben import braid_constants, eps_max, hip_moment_arm_for_stiffness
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
    # knee hinge forward of the hip -> arc-foot-centre line of the straight leg [m] (< 0: behind it, where the
    # load's moment pushes the straight stance knee onto its stop) and arc-foot centre forward of the shank
    # axis [m] (config geometry.knee_axis_offset_m / foot_centre_offset_m; 0 = the collinear leg)
    knee_axis_offset: float = 0.0
    foot_centre_offset: float = 0.0
    hip_c0: float = 0.0
    phi_sp: float = 0.3
    # McKibben muscles (mckibben.py): rest radius r0 [m], rest length L0 [m], rest braid angle alpha0 [rad]
    mus_hip_r0: float = 0.0
    mus_hip_L0: float = 0.1
    mus_hip_alpha0: float = 0.349
    hip_moment_arm: float = 0.0
    mus_knee_r0: float = 0.0
    mus_knee_L0: float = 0.1
    mus_knee_alpha0: float = 0.349
    knee_moment_arm: float = 0.0
    knee_precontraction: float = 0.05  # eps_max - eps with the knee straight
    knee_psi_ref: float = 1.0  # flexion [rad] at the long end of the knee muscles' loss weighting
    mus_p_th: float = 0.0  # threshold pressure [Pa]
    mus_c_p: float = 0.0  # viscous tension per Pa [N s/m/Pa]
    mus_c_v: float = 0.0  # pressure-independent viscous tension [N s/m]
    mus_f_dry: float = 0.0  # dry friction [N]
    mus_beta: float = 0.0  # length dependence of the losses (0 = uniform)
    muscles_per_group: float = 2.0
    # valves, hoses, gas
    dead_volume_hip: float = 0.0  # [m^3] per group
    dead_volume_knee: float = 0.0
    valve_ae_fill: float = 1.0e-6  # effective orifice area [m^2]
    valve_ae_vent: float = 1.0e-6
    gas_R: float = 188.92
    gas_T: float = 293.0
    gas_gamma: float = 1.29
    p_atm: float = 101325.0
    knee_kp0: float = 0.0
    knee_kp: float = 0.0
    knee_c: float = 0.0
    hip_f_dry: float = 0.0
    knee_f_dry: float = 0.0
    friction_v_s: float = 0.05
    knee_release_s: float = 0.4
    psi_max: float = 2.0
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
    knee_yield: bool = False  # a buckling stance knee yields (4-DOF stance) instead of ending the walk
    collapse_flexion: float = 0.5  # yielding stance knee flexed beyond this [rad] = collapsed (a fall)
    collapse_hip_frac: float = 0.75  # hip below this fraction of the leg length above the floor = collapsed
    launch: dict = field(default_factory=dict)

    @property
    def leg_length(self):
        return self.l_t + self.l_s

    @property
    def total_mass(self):
        return self.M_h + 2.0 * (self.m_t + self.m_s)

    @property
    def knee_hinge_offset(self):
        """DERIVED: the knee hinge forward of the thigh/shank (mass-axis) line [m], the generator's d_k, from
        ``knee_axis_offset`` (measured from the hip -> arc-centre line) and ``foot_centre_offset``."""
        lc = self.l_t + self.l_s - self.R  # hip -> arc centre along the straight leg's axis
        df = self.foot_centre_offset
        return (self.knee_axis_offset * math.hypot(lc, df) + df * self.l_t) / lc

    @property
    def foot_centre_angle(self):
        """Angle [rad] of the hip -> arc-centre line ahead of the straight leg's axis: atan(d_f / (l - R))."""
        return math.atan2(self.foot_centre_offset, self.l_t + self.l_s - self.R)

    def P(self):
        return np.array([self.M_h, self.m_t, self.m_s, self.l_t, self.l_s, self.c_t, self.c_s, self.I_t,
                         self.I_s, self.R, self.g, self.gamma, self.knee_hinge_offset, self.foot_centre_offset],
                        dtype=float)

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

    def without_actuation(self):
        """A copy with every muscle, spring, damper and friction off (the pneumatics still run on the dead
        volumes, with no mechanical effect): the passive mechanism of the invariant tests."""
        return replace(self, mus_hip_r0=0.0, mus_knee_r0=0.0, hip_moment_arm=0.0, knee_moment_arm=0.0,
                       mus_c_p=0.0, mus_c_v=0.0, mus_f_dry=0.0, hip_c0=0.0, knee_kp0=0.0, knee_kp=0.0,
                       knee_c=0.0, hip_f_dry=0.0, knee_f_dry=0.0,
                       dead_volume_hip=max(self.dead_volume_hip, 1e-6), dead_volume_knee=max(self.dead_volume_knee, 1e-6))

    def validate(self):
        def need(cond, key, msg):
            if not cond:
                raise UserError(f"parameter '{key}' {msg}")

        for key in ("M_h", "l_t", "l_s", "g"):
            v = getattr(self, key)
            need(np.isfinite(v) and v > 0, key, f"must be a positive number, got {v}")
        for key in ("m_t", "m_s", "I_t", "I_s", "R", "c_t", "c_s", "hip_c0", "knee_kp0", "knee_kp", "knee_c",
                    "hip_f_dry", "knee_f_dry", "mus_hip_r0", "hip_moment_arm", "mus_knee_r0", "knee_moment_arm",
                    "mus_p_th", "mus_c_p", "mus_c_v", "mus_f_dry", "dead_volume_hip", "dead_volume_knee",
                    "valve_ae_fill", "valve_ae_vent", "knee_precontraction"):
            v = getattr(self, key)
            need(np.isfinite(v) and v >= 0, key, f"must be a non-negative number, got {v}")
        for key in ("mus_hip_L0", "mus_knee_L0", "gas_R", "gas_T", "p_atm", "knee_psi_ref", "muscles_per_group"):
            v = getattr(self, key)
            need(np.isfinite(v) and v > 0, key, f"must be a positive number, got {v}")
        for key in ("mus_hip_alpha0", "mus_knee_alpha0"):
            v = getattr(self, key)
            need(0.05 < v < 0.9, key, f"(rest braid angle {v} rad) must be in (0.05, 0.9) rad (below 54.7 deg)")
        need(1.0 < self.gas_gamma < 1.7, "gas_gamma", f"must be in (1, 1.7), got {self.gas_gamma}")
        need(0.0 <= self.mus_beta <= 1.0, "mus_beta", f"(length dependence of the muscle losses) must be in [0, 1], got {self.mus_beta}")
        need(self.dead_volume_hip > 0 or self.mus_hip_r0 > 0, "dead_volume_hip",
             "and the hip muscle radius cannot both be zero (a valve group needs a volume)")
        need(self.dead_volume_knee > 0 or self.mus_knee_r0 > 0, "dead_volume_knee",
             "and the knee muscle radius cannot both be zero (a valve group needs a volume)")
        need(self.c_t <= self.l_t, "c_t", f"(thigh CoM {self.c_t} m) must lie on the thigh (<= l_t = {self.l_t} m)")
        need(self.c_s <= self.l_s, "c_s", f"(shank CoM {self.c_s} m) must lie on the shank (<= l_s = {self.l_s} m)")
        need(self.R <= self.l_s, "R", f"(foot radius {self.R} m) must not exceed the shank length {self.l_s} m "
             "(the arc centre lies on the shank)")
        need(abs(self.gamma) < 0.5, "gamma", f"(slope {self.gamma} rad) must be a small angle (|gamma| < 0.5)")
        for key in ("knee_axis_offset", "foot_centre_offset"):
            v = getattr(self, key)
            need(np.isfinite(v) and abs(v) <= 0.1 * (self.l_t + self.l_s), key,
                 f"({v} m) must be a small offset: |offset| <= 0.1 leg length = {0.1 * (self.l_t + self.l_s):.3f} m")
        need(0 < self.p_min < self.p_max, "pressure range", "needs 0 < min < max")
        need(0 <= self.phi_sp < 1.5, "phi_sp", f"(hip setpoint {self.phi_sp} rad) must be in [0, 1.5)")
        need(np.isfinite(self.friction_v_s) and self.friction_v_s > 0, "friction_v_s",
             f"(velocity scale of the dry friction) must be > 0 rad/s, got {self.friction_v_s}")
        need(self.knee_release_s > 0, "knee_release_s", "must be > 0 s")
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
    if isinstance(cur, dict):  # an estimate written {value: v, range: [lo, hi]}
        if "value" not in cur:
            raise UserError(f"{source}: key '{path}' is a mapping without 'value'")
        cur = cur["value"]
    if isinstance(cur, bool) or not isinstance(cur, (int, float)):
        raise UserError(f"{source}: key '{path}' must be a number, got {cur!r}")
    v = float(cur)
    if not np.isfinite(v):
        raise UserError(f"{source}: key '{path}' must be finite, got {cur!r}")
    return v


def est_ranges(cfg, prefix=""):
    """{'section.key': (value, lo, hi)} of every estimate written {value: v, range: [lo, hi]} in the parsed
    config (the plausible ranges that uncertainty studies sample)."""
    out = {}
    for k, v in (cfg or {}).items():
        path = f"{prefix}{k}"
        if isinstance(v, dict) and "value" in v and "range" in v:
            lo, hi = (float(x) for x in v["range"])
            out[path] = (float(v["value"]), lo, hi)
        elif isinstance(v, dict):
            out.update(est_ranges(v, path + "."))
    return out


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
    d_knee = _get(cfg, "geometry.knee_axis_offset_m")
    d_foot = _get(cfg, "geometry.foot_centre_offset_m")
    p_max_hip = _get(cfg, "hip.max_pressure_mpa") * MPA
    k_max = _get(cfg, "hip.stiffness_at_max_nm_per_rad")
    if k_max <= 0 or p_max_hip <= 0:
        raise UserError(f"{source}: keys 'hip.stiffness_at_max_nm_per_rad' / 'hip.max_pressure_mpa' must be positive")
    zeta = _get(cfg, "hip.damping_ratio_at_max")
    if zeta < 0:
        raise UserError(f"{source}: key 'hip.damping_ratio_at_max' must be >= 0, got {zeta}")
    p = MikeParams(M_h=M * (1 - 2 * (ft + fs)), m_t=m_t, m_s=m_s, l_t=l_t, l_s=l_s, c_t=c_t, c_s=c_s, I_t=I_t,
                   I_s=I_s, R=R, g=_get(cfg, "environment.g"), gamma=_get(cfg, "environment.slope_rad"),
                   knee_axis_offset=d_knee, foot_centre_offset=d_foot)
    p.hip_c0 = _get(cfg, "hip.bearing_damping_nms")
    p.phi_sp = _get(cfg, "hip.setpoint_rad")
    # muscles
    n = _get(cfg, "muscles.muscles_per_group")
    alpha0 = math.radians(_get(cfg, "muscles.rest_braid_angle_deg"))
    if not (3.0 < math.degrees(alpha0) < 50.0):
        raise UserError(f"{source}: key 'muscles.rest_braid_angle_deg' must be in (3, 50) deg")
    if n <= 0:
        raise UserError(f"{source}: key 'muscles.muscles_per_group' must be positive")
    p.muscles_per_group = n
    p.mus_hip_alpha0 = p.mus_knee_alpha0 = alpha0
    p.mus_hip_r0 = _get(cfg, "muscles.hip_rest_radius_mm") * 1e-3
    p.mus_hip_L0 = _get(cfg, "muscles.hip_rest_length_mm") * 1e-3
    p.mus_knee_r0 = _get(cfg, "muscles.knee_rest_radius_mm") * 1e-3
    p.mus_knee_L0 = _get(cfg, "muscles.knee_rest_length_mm") * 1e-3
    p.mus_p_th = _get(cfg, "muscles.threshold_pressure_mpa") * MPA
    for key, v in (("muscles.hip_rest_radius_mm", p.mus_hip_r0), ("muscles.hip_rest_length_mm", p.mus_hip_L0),
                   ("muscles.knee_rest_radius_mm", p.mus_knee_r0), ("muscles.knee_rest_length_mm", p.mus_knee_L0)):
        if v <= 0:
            raise UserError(f"{source}: key '{key}' must be positive, got {v * 1e3}")
    if not (0 <= p.mus_p_th < p_max_hip):
        raise UserError(f"{source}: key 'muscles.threshold_pressure_mpa' must be in [0, hip.max_pressure_mpa)")
    a, b, _c2, _s2 = braid_constants(alpha0)
    area_h = math.pi * p.mus_hip_r0 ** 2
    # DERIVED: the hip moment arm from the paper's 5 N m/rad at 0.6 MPa
    p.hip_moment_arm = hip_moment_arm_for_stiffness(k_max, p_max_hip, n, area_h, a, b, p.mus_hip_L0, alpha0, p.mus_p_th)
    p.knee_moment_arm = _get(cfg, "muscles.knee_moment_arm_mm") * 1e-3
    p.knee_precontraction = _get(cfg, "muscles.knee_precontraction")
    if not (0 <= p.knee_precontraction < eps_max(alpha0)):
        raise UserError(f"{source}: key 'muscles.knee_precontraction' must be in [0, eps_max)")
    p.knee_psi_ref = _get(cfg, "muscles.knee_loss_reference_flexion_rad")
    p.mus_beta = _get(cfg, "muscles.loss_length_dependence")
    share = _get(cfg, "muscles.vented_damping_share")
    if not (0 <= share <= 1):
        raise UserError(f"{source}: key 'muscles.vented_damping_share' must be in [0, 1]")
    p.mus_f_dry = _get(cfg, "muscles.dry_friction_n")
    # DERIVED: muscle viscous coefficients from the hip damping ratio at 0.6 MPa: mean hip damping (weight 1)
    # with one group filled = n r_h^2 (c_p p_max + 2 c_v) = zeta 2 sqrt(k_max I_swing); the vented share
    # 2 c_v of it is muscles.vented_damping_share
    I_sw = p.leg_inertia_about_hip()
    c_rot = zeta * 2.0 * math.sqrt(k_max * I_sw)
    c_lin = c_rot / (n * p.hip_moment_arm ** 2)
    p.mus_c_v = 0.5 * share * c_lin
    p.mus_c_p = (1.0 - share) * c_lin / p_max_hip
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
    d = _get(cfg, "pneumatics.valve_orifice_diameter_mm") * 1e-3
    cd = _get(cfg, "pneumatics.discharge_coefficient")
    if d <= 0 or not (0 < cd <= 1):
        raise UserError(f"{source}: keys 'pneumatics.valve_orifice_diameter_mm' (> 0) and "
                        "'pneumatics.discharge_coefficient' (0-1] are out of range")
    p.valve_ae_fill = p.valve_ae_vent = cd * math.pi * d * d / 4.0
    p.dead_volume_hip = _get(cfg, "pneumatics.hip_dead_volume_cm3") * 1e-6
    p.dead_volume_knee = _get(cfg, "pneumatics.knee_dead_volume_cm3") * 1e-6
    p.gas_T = _get(cfg, "pneumatics.gas_temperature_k")
    p.gas_R = _get(cfg, "pneumatics.gas_constant_j_per_kg_k")
    p.gas_gamma = _get(cfg, "pneumatics.gas_gamma")
    p.p_atm = _get(cfg, "pneumatics.atmosphere_kpa") * 1e3
    if p.gas_T <= 0 or p.gas_R <= 0 or p.p_atm <= 0:
        raise UserError(f"{source}: keys 'pneumatics.gas_temperature_k', 'gas_constant_j_per_kg_k', "
                        "'atmosphere_kpa' must be positive")
    p.rtol = _get(cfg, "simulation.rtol")
    p.atol = _get(cfg, "simulation.atol")
    p.h_max = _get(cfg, "simulation.max_step_s")
    p.phi_min = _get(cfg, "simulation.heel_strike_min_interleg_rad")
    p.scuff_tol = _get(cfg, "simulation.scuff_tolerance_m")
    p.fall_angle = _get(cfg, "simulation.fall_angle_rad")
    p.max_step_time = _get(cfg, "simulation.max_step_time_s")
    p.knee_land_tol = _get(cfg, "simulation.knee_landing_tolerance_rad")
    p.knee_buckling = _get_bool(cfg, "knee.stance_knee_can_buckle", source)
    p.knee_yield = _get_bool(cfg, "knee.stance_knee_yields", source)
    p.collapse_flexion = _get(cfg, "knee.collapse_flexion_rad")
    p.collapse_hip_frac = _get(cfg, "knee.collapse_hip_height_frac")
    if not (0.0 < p.collapse_flexion <= p.psi_max) or not (0.0 < p.collapse_hip_frac < 1.0):
        raise UserError(f"{source}: keys 'knee.collapse_flexion_rad' (0, max_flexion_rad] and "
                        "'knee.collapse_hip_height_frac' (0, 1) out of range")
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


def check_pressure(p_mpa, params=None, name="--pressure"):
    """Validate a regulator pressure given in MPa (``name`` is the option in the message); returns Pa."""
    lo = params.p_min / MPA if params else 0.1
    hi = params.p_max / MPA if params else 0.6
    try:
        v = float(p_mpa)
    except (TypeError, ValueError):
        raise UserError(f"{name} must be a number in MPa, got {p_mpa!r}") from None
    if not (np.isfinite(v) and lo - 1e-12 <= v <= hi + 1e-12):
        raise UserError(f"{name} {p_mpa} MPa is outside the regulator range {lo}-{hi} MPa (paper IV-B); "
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

    theta, theta_dot: stance leg angle/rate; swing (None = -theta - 2 atan(d_f / (l - R)), both soles on a
    level floor; -theta with the foot centre on the shank axis) and
    swing_rate: the swing thigh; knee, knee_rate: swing-knee flexion; pressures: gauge Pa of groups A-D
    (None = the state a steady gait has just before this heel strike: previous swing leg's hip group and
    both knee groups full, the rest vented)."""

    stance: str = "inner"
    theta: float = 0.20  # defaults = the hand launch of config/mike.yaml (converges at 0.55 MPa)
    theta_dot: float = -0.90
    swing: float = None
    swing_rate: float = -0.90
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


FALL_MODES = ("forward", "backward", "knee collapse", "scuff", "running", "swing knee over-flexed")


def classify_fall(model, kind):
    """Diagnose a fall by its physics at the failing instant (``model`` holds the state there).

    ``kind`` is what the integrator saw (an event code's meaning); the result names the failure mode
    (one of :data:`FALL_MODES`), the decisive quantity with its value [SI] and a margin (same unit; the
    failure needed margin < 0 or = 0), plus a sentence and extra read-outs:

    - forward: the swing leg was not ahead in time. A landing on a bent knee: the foot hit the floor in
      front while the knee was still flexed (quantity swing-knee flexion, margin = knee_land_tol - flexion;
      extra: the time the knee still needed to straighten). A stance leg past the fall angle forward:
      quantity = the swing foot's angle ahead of the stance foot, margin = that - the interleg angle a
      symmetric heel strike needs at this stance angle (2 |theta|).
    - backward: the stance leg stalled before mid-stance (its rate reached zero with the hip behind the
      foot): quantity = the stance-leg angle at the apex (> 0 = short of mid-stance by that much),
      margin = -angle; extra: kinetic energy at the apex.
    - knee collapse: with ``knee_yield`` off, the locked stance knee needed more extending torque than its
      extensor gives (a buckle is taken as the collapse): quantity = the holding torque, margin = extensor
      supply - demand. With ``knee_yield`` on, the yielding knee flexed past ``collapse_flexion`` (quantity
      = its flexion) or let the hip sink below ``collapse_hip_frac`` leg lengths (quantity = hip height).
    - scuff: the swing foot hit the floor behind/beside the stance foot: quantity = swing-foot clearance
      (the penetration at the tolerance), margin = clearance + tolerance; extra: knee flexion, foot angle.
    - running: quantity = the stance foot's normal force (reached 0), margin = the same.
    - swing knee over-flexed: quantity = knee flexion, margin = max_flexion - flexion.
    """
    p = model.params
    y = model.y
    q1, u1 = float(y[0]), float(y[3])
    psi, dpsi = float(y[1] - y[2]), float(y[4] - y[5])
    ahead = model.swing_foot_ahead()
    ev = model._ev()
    gap = float(ev[0])
    extra = dict(stance_leg_rad=q1, stance_leg_rate_rad_s=u1, swing_knee_flexion_rad=psi,
                 swing_foot_ahead_rad=ahead, swing_foot_clearance_m=gap, steps=model.steps)
    apex = model.apex
    if kind in ("stalled", "forward", "backward", "knee collapse", "scuff") and apex is not None             and apex["stance_leg"] > 0.0 and apex["steps"] == model.steps:
        kind = "backward"  # the stance leg had already rolled back before mid-stance: what followed is its result
    if kind == "stalled":
        kind = "backward" if q1 > 0.0 else "stood still"
    if kind == "bent-knee landing":
        t_ext = psi / -dpsi if dpsi < 0.0 else math.inf
        extra["time_to_knee_extension_s"] = t_ext if math.isfinite(t_ext) else None
        info = dict(mode="forward", quantity="swing_knee_flexion_at_landing_rad", value=psi,
                    margin=p.knee_land_tol - psi,
                    detail="fell forward: the swing foot hit the floor in front of the stance foot %.3f rad ahead "
                           "with its knee still bent %.3f rad (%s): the swing leg was not straight in time"
                           % (ahead, psi, "extending, %.0f ms short" % (1e3 * t_ext) if math.isfinite(t_ext)
                              else "still flexing"))
    elif kind == "forward":
        need = 2.0 * abs(q1 + p.foot_centre_angle)  # the arc-centre lines' angle (offset foot centre)
        info = dict(mode="forward", quantity="swing_foot_ahead_rad", value=ahead, margin=ahead - need,
                    detail="fell forward: stance leg past %.2f rad with the swing foot %.3f rad ahead of the stance "
                           "foot (a heel strike there needs %.3f): the swing leg was not ahead in time"
                           % (p.fall_angle, ahead, need))
    elif kind == "backward":
        if apex is not None:
            extra["kinetic_energy_at_apex_j"] = apex["kinetic"]
            th = apex["stance_leg"]
        else:
            th = q1
        info = dict(mode="backward", quantity="stance_leg_apex_rad", value=th, margin=-th,
                    detail="fell backward: the stance leg stalled %.4f rad before mid-stance (apex kinetic energy "
                           "%.4f J) and rolled back" % (th, apex["kinetic"] if apex else float("nan")))
    elif kind == "stood still":
        info = dict(mode="backward", quantity="stance_leg_rad", value=q1, margin=-abs(u1),
                    detail="stalled: no heel strike within max_step_time (stance leg %.3f rad, rate %.3f rad/s)"
                           % (q1, u1))
    elif kind == "knee collapse" and model.yielding:
        ps = float(y[core.Y_PSI_ST])
        hip_h = float(model.points()["hip"][1] - model.h_st)
        extra.update(stance_knee_flexion_rate_rad_s=float(y[core.Y_DPSI_ST]), hip_height_m=hip_h,
                     extensor_pressure_pa=float(y[8 if model.stance == "outer" else 9]))
        if ps >= p.collapse_flexion - 1e-9:
            info = dict(mode="knee collapse", quantity="stance_knee_flexion_rad", value=ps,
                        margin=p.collapse_flexion - ps,
                        detail="fell: the yielding stance knee collapsed (flexed %.3f rad, collapse at %.3f rad; "
                               "extensor at %.3f MPa)" % (ps, p.collapse_flexion, extra["extensor_pressure_pa"] / MPA))
        else:
            lim = p.collapse_hip_frac * p.leg_length
            info = dict(mode="knee collapse", quantity="hip_height_m", value=hip_h, margin=hip_h - lim,
                        detail="fell: the yielding stance knee let the hip sink to %.3f m (collapse below %.3f m; "
                               "knee flexed %.3f rad)" % (hip_h, lim, ps))
    elif kind == "knee collapse":
        demand, supply = model.stance_knee_hold()
        p_ext = y[8 if model.stance == "outer" else 9]
        extra.update(extensor_torque_nm=supply, extensor_pressure_pa=float(p_ext))
        info = dict(mode="knee collapse", quantity="stance_knee_holding_torque_nm", value=demand,
                    margin=supply - demand,
                    detail="fell: stance knee buckled (holding torque %.3f N m > extensor %.3f N m at %.3f MPa)"
                           % (demand, supply, p_ext / MPA))
    elif kind == "scuff":
        info = dict(mode="scuff", quantity="swing_foot_clearance_m", value=gap, margin=gap + p.scuff_tol,
                    detail="stumbled: swing foot hit the floor before passing the stance foot (scuff; foot %.3f rad "
                           "ahead, knee flexed %.3f rad)" % (ahead, psi))
    elif kind == "running":
        fx, fy = model.normal_force()
        info = dict(mode="running", quantity="stance_foot_normal_force_n", value=fy, margin=fy,
                    detail="fell: lost compressive contact (running): stance-foot normal force %.3f N" % fy)
    else:
        info = dict(mode="swing knee over-flexed", quantity="swing_knee_flexion_rad", value=psi,
                    margin=p.psi_max - psi, detail="fell: swing knee over-flexed (%.3f rad)" % psi)
    info["extra"] = extra
    info["value"] = float(info["value"])
    info["margin"] = float(info["margin"])
    return info


class MikeModel:
    """Mike's hybrid dynamics with valve commands as the only actuation input.

    Typical use (with the feet-forward controller)::

        m = MikeModel(load_params(), pressure_mpa=0.55)
        m.reset(InitialCondition())
        m.set_valves(ValveState(...))
        events = m.advance(t_target)   # stops early at a foot-switch change (stop_at_switch=True)
    """

    def __init__(self, params=None, floor=None, pressure_mpa=0.55, knee_pressure_mpa=None):
        self.params = (params or load_params()).validate()
        self.floor = floor if floor is not None else Floor()
        self._P = self.params.P()
        self._C = np.zeros(core.NC)
        self._fill_C()
        self.set_pressure(pressure_mpa, knee_mpa=knee_pressure_mpa)
        self.reset(InitialCondition())

    # ---------------------------------------------------------------- configuration
    def _fill_C(self):
        p, C = self.params, self._C
        C[core.C_CHIP0] = p.hip_c0
        C[core.C_PHISP] = p.phi_sp
        C[core.C_KP0], C[core.C_KP], C[core.C_KC] = p.knee_kp0, p.knee_kp, p.knee_c
        C[core.C_PHIMIN] = p.phi_min
        C[core.C_SCUFF] = p.scuff_tol
        C[core.C_FALL] = p.fall_angle
        C[core.C_FORCELOCK] = 1.0 if p.knees_locked else 0.0
        C[core.C_PSIMAX] = p.psi_max
        C[core.C_KLAND] = p.knee_land_tol
        C[core.C_FHIP], C[core.C_FKNEE], C[core.C_FVS] = p.hip_f_dry, p.knee_f_dry, p.friction_v_s
        C[core.C_BUCKLE] = 1.0 if (p.knee_buckling and not p.knees_locked) else 0.0  # rigid legs cannot buckle
        # McKibben muscles (mckibben.py)
        for o, r0, L0, al in ((core.C_HM_AREA, p.mus_hip_r0, p.mus_hip_L0, p.mus_hip_alpha0),
                              (core.C_KM_AREA, p.mus_knee_r0, p.mus_knee_L0, p.mus_knee_alpha0)):
            a, b, c2, s2 = braid_constants(al)
            C[o:o + 6] = (math.pi * r0 * r0, L0, a, b, c2, s2)
        C[core.C_HM_R] = p.hip_moment_arm
        C[core.C_HM_EPS0] = eps_max(p.mus_hip_alpha0)
        C[core.C_KM_R] = p.knee_moment_arm
        C[core.C_KM_EPS0] = eps_max(p.mus_knee_alpha0) - p.knee_precontraction
        C[core.C_KM_EPSLO] = C[core.C_KM_EPS0] - p.knee_moment_arm * p.knee_psi_ref / p.mus_knee_L0
        C[core.C_PTH], C[core.C_MCP], C[core.C_MCV] = p.mus_p_th, p.mus_c_p, p.mus_c_v
        C[core.C_MFD], C[core.C_MBETA], C[core.C_NMUS] = p.mus_f_dry, p.mus_beta, p.muscles_per_group
        C[core.C_VDEAD_H], C[core.C_VDEAD_K] = p.dead_volume_hip, p.dead_volume_knee
        C[core.C_AE_FILL], C[core.C_AE_VENT] = p.valve_ae_fill, p.valve_ae_vent
        C[core.C_RT], C[core.C_GAMMA], C[core.C_PATM] = p.gas_R * p.gas_T, p.gas_gamma, p.p_atm
        C[core.C_OR_RCR:core.C_OR_S + 1] = mckibben.orifice_constants(p.gas_R * p.gas_T, p.gas_gamma)
        C[core.C_RUNNING] = 1.0
        C[core.C_COLLAPSE] = p.collapse_flexion
        C[core.C_HIPMIN] = p.collapse_hip_frac * p.leg_length

    def set_pressure(self, pressure_mpa=None, hip_mpa=None, knee_mpa=None):
        """Set the regulator outputs [MPa] (each validated against 0.1-0.6 MPa); take effect now.

        ``pressure_mpa`` sets both regulators; ``hip_mpa`` / ``knee_mpa`` set one each (and win over it).
        ``self.pressure`` is the hip regulator (Fig. 11's axis), ``self.knee_pressure`` the knee's."""
        hip = hip_mpa if hip_mpa is not None else pressure_mpa
        knee = knee_mpa if knee_mpa is not None else pressure_mpa
        if hip is not None:
            self.pressure = check_pressure(hip, self.params, "--hip-pressure" if hip_mpa is not None else "--pressure")
        if knee is not None:
            self.knee_pressure = check_pressure(knee, self.params,
                                                "--knee-pressure" if knee_mpa is not None else "--pressure")
        self._C[core.C_PREG] = self.pressure
        self._C[core.C_PREG_KNEE] = self.knee_pressure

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
        # both soles on a level floor: the arc-centre lines (offset by the foot-centre angle) symmetric
        swing = -ic.theta - 2.0 * p.foot_centre_angle if ic.swing is None else ic.swing
        if ic.knee < 0:
            raise UserError(f"initial knee flexion {ic.knee} rad must be >= 0 (0 = straight)")
        y = np.zeros(core.NY)
        y[0], y[1], y[2] = ic.theta, swing, swing - ic.knee
        y[3], y[4], y[5] = ic.theta_dot, ic.swing_rate, ic.swing_rate - ic.knee_rate
        if ic.pressures is None:
            sw, st, ks, kst = mirrored_pressure_indices(ic.stance)
            pr = np.zeros(4)
            pr[st] = self.pressure  # the hip group that put this (new stance) leg forward
            pr[ks] = self.knee_pressure
            pr[kst] = self.knee_pressure
        else:
            pr = np.asarray(ic.pressures, dtype=float)
        y[6:10] = pr
        self.y = y
        self.h_st = self.floor.height(ic.x)
        self.x0 = ic.x + p.R * ic.theta  # rolling reference: contact at x = ic.x now
        self._C[core.C_OUTER_STANCE] = 1.0 if self.stance == "outer" else 0.0
        self._C[core.C_X0], self._C[core.C_HST] = self.x0, self.h_st
        self.locked = bool(ic.knee <= 0.0) or self.params.knees_locked
        self._set_yielding(False)
        self._yields = 0
        self.fallen = False
        self.fall_reason = None
        self.fall_info = None
        self.apex = None  # state where the stance leg last reversed (EV_REVERSE), for the fall diagnosis
        self.impact_losses = dict(heel_strike=0.0, knee_strike=0.0)  # kinetic energy lost at impacts [J]
        self.steps = 0
        self.t_last_heel = self.t
        self.x_landing = float(ic.x)
        self._h = 1e-3
        self._knee_events = 0
        self.nsteps_integrator = 0  # accepted steps since the reset
        self.nrejected_integrator = 0  # rejected steps
        self.nlocate_integrator = 0  # trial steps of the event location
        self.ncalls_integrator = 0  # calls into the compiled integrator (Python round trips)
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

    # ---------------------------------------------------------------- yielding stance knee
    def _set_yielding(self, on):
        self.yielding = bool(on)
        self._C[core.C_YIELDING] = 1.0 if on else 0.0
        if not on:
            self.y[core.Y_PSI_ST] = 0.0
            self.y[core.Y_DPSI_ST] = 0.0

    def q4(self, y=None):
        """(stance thigh, stance shank, swing thigh, swing shank) angles and rates (4-DOF form, any phase)."""
        q, u = core.q4_of(self.y if y is None else y)
        return q, u

    def _impact4(self, y, rows):
        """Plastic impact in 4-DOF stance coordinates: velocity constraints G u+ = 0 (rows of G), M (u+ - u-)
        = G^T lambda. Returns u+ (4)."""
        q, u = self.q4(y)
        M = stance4_mass(q, self._P)
        G = np.array(rows, dtype=float)
        n = G.shape[0]
        K = np.zeros((4 + n, 4 + n))
        K[:4, :4] = M
        K[:4, 4:] = -G.T
        K[4:, :4] = G
        sol = np.linalg.solve(K, np.concatenate([M @ u, np.zeros(n)]))
        return sol[:4]

    def stance_knee_strike(self):
        """The yielding stance knee reaches its hyperextension stop: plastic impact (knee flexion rate -> 0,
        the swing knee's lock kept if locked); back to the 3-DOF stance. Returns the Event."""
        E_minus = self.energy()["total"]
        q, u_minus = self.q4()
        rows = [[1.0, -1.0, 0.0, 0.0]] + ([[0.0, 0.0, 1.0, -1.0]] if self.locked else [])
        up = self._impact4(self.y, rows)
        self.y[3], self.y[4], self.y[5] = up[0], up[2], up[3]
        self.y[0] = q[0]
        self._set_yielding(False)
        loss = E_minus - self.energy()["total"]
        self.impact_losses["knee_strike"] += loss
        return Event("stance_knee_strike", self.t, dict(leg=self.stance, q=q, u_minus=u_minus, u_plus=up,
                                                        energy_loss=float(loss), swing_knee_locked=self.locked))

    # ---------------------------------------------------------------- impacts
    def embed(self, y=None):
        """Floating coordinates (p, pd) of the current state: leg a = stance, leg b = swing."""
        y = self.y if y is None else y
        P = self.params
        q, u = self.q4(y)
        pts = core.points(y, self._C, self._P)
        n = lambda a: np.array([math.cos(a), math.sin(a)])
        # hip velocity: d/dt [C1 - (l_s - R) e(qb) - d_f n(qb) + d_k n(qb) - d_k n(qa) - l_t e(qa)],
        # C1 = (x0 - R qb, h_st + R) (rolling shank foot); de/dq = n, dn/dq = -e (generator's offsets)
        vh = np.array([-P.R * u[1], 0.0]) - (P.l_s - P.R) * n(q[1]) * u[1] - P.l_t * n(q[0]) * u[0]
        dk, df = P.knee_hinge_offset, P.foot_centre_offset
        if dk != 0.0 or df != 0.0:
            e = lambda a: np.array([math.sin(a), -math.cos(a)])
            vh = vh + (df - dk) * e(q[1]) * u[1] + dk * e(q[0]) * u[0]
        p = np.array([pts[0], pts[1], q[0], q[1], q[2], q[3]])
        pd = np.array([vh[0], vh[1], u[0], u[1], u[2], u[3]])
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
        J[2, 2], J[2, 3] = 1.0, -1.0  # old stance knee stays locked through the impulse (free if it yields)
        J[3, 4], J[3, 5] = 1.0, -1.0  # new stance knee (extended) locked
        if self.yielding:
            J = J[[0, 1, 3]]
        nc = J.shape[0]
        K = np.zeros((6 + nc, 6 + nc))
        K[:6, :6] = M
        K[:6, 6:] = -J.T
        K[6:, :6] = J
        rhs = np.concatenate([M @ pdm, np.zeros(nc)])
        sol = np.linalg.solve(K, rhs)
        return pdm, sol[:6], p, sol[6:8]

    def knee_strike_map(self, y):
        """Plastic knee-stop impact in stance coordinates; returns the new u (3)."""
        if self.yielding:
            up = self._impact4(y, [[0.0, 0.0, 1.0, -1.0]])
            self.y[core.Y_DPSI_ST] = up[0] - up[1]
            return np.array([up[0], up[2], up[3]])
        M = stance_mass(y[0:3], self._P)
        G = np.array([0.0, 1.0, -1.0])
        Minv_G = np.linalg.solve(M, G)
        lam = (G @ y[3:6]) / (G @ Minv_G)
        return y[3:6] - Minv_G * lam

    # ---------------------------------------------------------------- read-outs
    def energy(self, y=None):
        """dict(kinetic, potential, total, work [J]); work = energy put in by muscles and dampers so far."""
        y = self.y if y is None else y
        if self.yielding:
            q, u = self.q4(y)
            T, V = stance4_energy(q, u, self.x0, self.h_st, self._P)
        else:
            T, V = stance_energy(y[0:3], y[3:6], self.x0, self.h_st, self._P)
        return dict(kinetic=T, potential=V, total=T + V, work=float(y[core.Y_WORK]))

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
        ps, dps = float(y[core.Y_PSI_ST]), float(y[core.Y_DPSI_ST])  # stance knee (nonzero only while yielding)
        if self.stance == "inner":
            knees = dict(knee_inner=ps, knee_inner_rate=dps, knee_outer=psi, knee_outer_rate=dpsi)
        else:
            knees = dict(knee_inner=psi, knee_inner_rate=dpsi, knee_outer=ps, knee_outer_rate=dps)
        d = dict(hip=to - ti, hip_rate=wo - wi, stance_leg=y[0], stance_leg_rate=y[3])
        d.update(knees)
        return d

    def stance_knee_hold(self, y=None):
        """(demand, supply) [N m] of the stance knee now: the extending torque the locked stance leg needs
        at its knee (negative: the hyperextension stop holds it) and the extending torque its extensor
        gives at full extension (pressure x T0 - passive preload + knee dry friction)."""
        y = self.y if y is None else y
        if self.yielding:
            return math.nan, math.nan  # off its stop: no holding torque
        a, _free, _pw = core.accelerations(y, self.locked, self._P, self._C)
        d, s = core.stance_knee_hold(y, a, self._C, self._P)
        return float(d), float(s)

    def pressures(self):
        """Gauge pressures [Pa] of groups A, B, C, D."""
        return dict(zip("abcd", (float(v) for v in self.y[6:10])))

    @property
    def co2_used_kg(self):
        """Gas taken from the regulators (the CO2 bottle) since the reset [kg]."""
        return float(self.y[core.Y_CO2])

    @property
    def gas_vented_kg(self):
        """Gas vented to the atmosphere (net of air drawn back in) and relieved through the regulators [kg]."""
        return float(self.y[core.Y_VENT])

    def gas_stored_kg(self, y=None):
        """Gas mass in the four groups now [kg]: (p + p_atm) V / (R T) with the braid and dead volumes."""
        y = self.y if y is None else y
        eps, _de = core.muscle_geometry(y, self._C)
        C, p = self._C, self.params
        total = 0.0
        for g in range(4):
            o = core.C_HM_AREA if g < 2 else core.C_KM_AREA
            emax = 1.0 - math.sqrt(C[o + 3] / C[o + 2])
            e = min(eps[g], emax)
            V = p.muscles_per_group * mckibben.volume(e, C[o], C[o + 1], C[o + 4], C[o + 5])
            V += p.dead_volume_hip if g < 2 else p.dead_volume_knee
            total += (y[6 + g] + p.p_atm) * V / (p.gas_R * p.gas_T)
        return float(total)

    def powers(self, y=None):
        """The separately accounted mechanical powers [W] now (mike_core.POW_* indices)."""
        y = self.y if y is None else y
        return core.joint_forces(y, self._C)[1]

    def points(self):
        """Hip, swing knee, swing foot arc centre, stance foot arc centre: world (x, y) [m]."""
        pts = core.points(self.y, self._C, self._P)
        return dict(hip=(pts[0], pts[1]), swing_knee=(pts[2], pts[3]), swing_foot=(pts[4], pts[5]),
                    stance_foot=(pts[6], pts[7]))

    def section(self):
        """Mirrored section coordinates (see module doc) of the current state."""
        y = self.y
        idx = mirrored_pressure_indices(self.stance)
        return np.array([y[0], y[3], y[4]] + [y[6 + i] for i in idx])

    # ---------------------------------------------------------------- integration
    def _fall(self, reason, events, info=None):
        self.fallen = True
        self.fall_reason = reason
        self.fall_info = info
        data = dict(reason=reason, steps=self.steps)
        if info is not None:
            data.update(mode=info["mode"], quantity=info["quantity"], value=info["value"], margin=info["margin"])
        events.append(Event("fall", self.t, data))

    def _fall_classified(self, kind, events):
        info = classify_fall(self, kind)
        self._fall(info["detail"], events, info)

    def swing_foot_ahead(self, y=None):
        """Angle [rad] of the swing foot's arc centre in front of the stance foot's, seen from the hip."""
        return float(core.swing_foot_ahead(self.y if y is None else y, self._C, self._P))

    def normal_force(self, y=None):
        """Floor reaction (tangential, normal) [N] on the stance foot now."""
        y = self.y if y is None else y
        if self.yielding:
            return math.nan, math.nan  # (no generated ground reaction for the 4-DOF stance)
        a, _f, _pw = core.accelerations(y, self.locked, self._P, self._C)
        F = stance_contact_force(y[0:3], y[3:6], a, self._P)
        return float(F[0]), float(F[1])

    def _apex_info(self):
        e = self.energy()
        return dict(t=self.t, stance_leg=float(self.y[0]), kinetic=float(e["kinetic"]), steps=self.steps)

    def ledger(self):
        """Cumulative energy ledger [J] since the reset: work of hip groups A and B, the swing-knee extensors
        (with their passive springs), damping and dry friction (integrated powers), and the kinetic energy
        lost at heel strikes and knee strikes. E(t) - E(0) = sum of the works - the impact losses."""
        w = self.y[core.Y_W:core.Y_W + core.NPOW]
        return dict(hip_a=float(w[core.POW_HIP_A]), hip_b=float(w[core.POW_HIP_B]),
                    knee_extensors=float(w[core.POW_KNEE_EXT]), damping=float(w[core.POW_DAMP]),
                    friction=float(w[core.POW_FRICTION]), heel_strike_loss=self.impact_losses["heel_strike"],
                    knee_strike_loss=self.impact_losses["knee_strike"])

    def _knee_strike(self, at_landing=False):
        """Swing knee hits its stop (plastic): apply the map, lock, book the energy lost; returns the Event."""
        E_minus = self.energy()["total"]
        u_minus = self.y[3:6].copy()
        self.y[3:6] = self.knee_strike_map(self.y)
        self.y[2], self.y[5] = self.y[1], self.y[4]
        self.locked = True
        loss = E_minus - self.energy()["total"]
        self.impact_losses["knee_strike"] += loss
        d = dict(leg=self.swing, u_minus=u_minus, u_plus=self.y[3:6].copy(), energy_loss=float(loss))
        if at_landing:
            d["at_landing"] = True
        return Event("knee_strike", self.t, d)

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
                self._fall_classified("stalled", out)
                break
            t, y, code, h, n, nrej, nloc = core.integrate(self.t, self.y, t_end, self.locked, self._P, self._C,
                                                          self._fx, self._fh, p.rtol, p.atol, p.h_max, self._h)
            self.nsteps_integrator += n
            self.nrejected_integrator += nrej
            self.nlocate_integrator += nloc
            self.ncalls_integrator += 1
            self.t, self.y = t, y
            self._h = max(h, 1e-6)
            if code == core.EV_NONE:
                if self.t >= t_stall and self.t < t_target:
                    self._fall_classified("stalled", out)
                continue
            if code == core.EV_KNEE:
                out.append(self._knee_strike())
                self._knee_events += 1
                ev = self._ev()
                if ev[0] <= 0.0 and self.swing_foot_ahead() >= p.phi_min:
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
            elif code == core.EV_REVERSE:
                # the stance leg stopped and turned back: before mid-stance (q1 > 0, hip behind the foot) gravity
                # and the floor only roll it further back, so this is the backward fall; after mid-stance it is
                # recorded (the apex) and the step goes on
                self.apex = self._apex_info()
                if self.y[0] > 0.0:
                    self._fall_classified("backward", out)
            elif code == core.EV_RUNNING:
                self._fall_classified("running", out)
            elif code == core.EV_FALL:
                if self.yielding and abs(self.y[0]) < p.fall_angle - 1e-9:
                    self._fall_classified("knee collapse", out)
                elif abs(self.y[0]) >= p.fall_angle - 1e-9:
                    self._fall_classified("forward" if self.y[0] < 0 else "backward", out)
                else:
                    self._fall_classified("swing knee over-flexed", out)
            elif code == core.EV_BUCKLE:
                if p.knee_yield and self._yields < 50:
                    # the stop lets go: the knee flexes as a degree of freedom (4-DOF stance)
                    self._yields += 1
                    self._set_yielding(True)
                    out.append(Event("stance_knee_yield", self.t, dict(leg=self.stance)))
                else:
                    self._fall_classified("knee collapse", out)
            elif code == core.EV_RELOCK:
                out.append(self.stance_knee_strike())
            elif code == core.EV_SCUFF:
                self._fall_classified("scuff", out)
            elif code == core.EV_BENT and (self.y[1] - self.y[2]) <= p.knee_land_tol and (self.y[4] - self.y[5]) <= 0.0:
                # landing with the knee within knee_land_tol of full extension and extending: the knee stop
                # and the floor impacts follow each other in the same instant (knee strike, then heel strike)
                out.append(self._knee_strike(at_landing=True))
                out.extend(self._heel_strike())
                if stop_at_switch:
                    break
            elif code == core.EV_BENT:
                self._fall_classified("bent-knee landing", out)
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
        pts = core.points(y, self._C, self._P)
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
        self._set_yielding(False)  # the new stance knee lands straight
        self._yields = 0
        self.locked = not (ynew[1] - ynew[2] > 1e-12)  # the old stance knee may still be bent (it yielded)
        self._knee_events = 0
        E_plus = self.energy()["total"]
        self.impact_losses["heel_strike"] += E_minus - E_plus
        self.apex = None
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
