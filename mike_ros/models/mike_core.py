"""Compiled core of the Mike model: right-hand side, events and an adaptive Dormand-Prince integrator.

Everything here is numba ``@njit(cache=True, error_model="numpy")``; the object-level API is
:mod:`mike_ros.models.mike`. error_model="numpy" (here, in mckibben, pneumatics and the generated EOM): a
float division by zero gives inf/nan (a non-finite step error rejects the step) instead of raising; without
those raise paths numba's reference-count pruning drops the atomic incref/decref of every array argument,
which profiling (perf) showed to be ~1/3 of a walk's CPU. The arithmetic, and so every result bit, is the same.

State vector y (12 entries, SI units):
    0-2  q = (q1 stance leg, q2 swing thigh, q3 swing shank)  [rad]  absolute angles (see the generator)
    3-5  u = dq/dt                                            [rad/s]
    6-9  gauge pressures of valve groups A, B, C, D           [Pa]
    10   CO2 mass taken from the regulator (bottle)           [kg]
    11   work done on the mechanism by muscles, dampers and dry friction [J] (the sum of 13-17)
    12   gas mass vented to atmosphere (or relieved back through a regulator) [kg]
    13-17 energy ledger: work [J] of hip group A, hip group B, the knee extensors (swing knee, and the stance
         knee while it yields; with their passive flexion springs), all viscous damping, all dry friction
         (indices Y_W + POW_*)
    18-19 stance-knee flexion psi_st = q_thigh - q_shank [rad] and its rate (Y_PSI_ST, Y_DPSI_ST): zero while
         the stance knee is locked; while it yields (C[C_YIELDING] = 1) y[0] is the stance THIGH, the stance
         shank (which carries the rolling foot) is y[0] - y[18] (4-DOF stance, generated ``stance4_*``)
Gas in group i (isothermal ideal gas, n muscles + dead volume V_i): m_i = (p_i + p_atm) V_i / (R T), so
    dp_i/dt = (R T (q_in - q_out) - (p_i + p_atm) dV_i/dt) / V_i,
with q_in/q_out the orifice flows of the valve (mckibben.orifice_flow) and V_i(eps) from the braid.
Phase flag ``locked``: 1 = swing knee locked at full extension (q3 = q2), 0 = swing knee free.
The stance knee is kinematically locked, but only as long as its extensor muscles can hold it: the knee
moment the locked stance leg has to transmit (``stance_knee_moment``, generated) is compared with the
extending torque the stance extensor gives at full extension, and a demand beyond it ends the step as a
buckle (event 7, with C[33] = 1).

Control/parameter vector C (floats):
"""

import math

import numpy as np
from numba import njit

from mike_ros.models.mike_eom_generated import (stance4_forces, stance4_mass, stance4_points, stance_contact_force_t,
                                                stance_knee_moment_t, stance_mass_forces_t, stance_points,
                                                stance_points_t)
from mike_ros.models.mckibben import dvolume_deps, length_weight, orifice_flow_c, static_force, tension_parts, volume
from mike_ros.models.pneumatics import dry_friction


# indices into C
C_PREG, C_VA, C_VB, C_VC, C_VD, C_OUTER_STANCE = 0, 1, 2, 3, 4, 5
# 6-7, 10-11, 15-20 and 28 held the linear hip spring, the linear knee extensor law, the first-order
# pressure lag and the CO2-per-fill factors before the McKibben muscles and valve flows (34-64) replaced
# them; the indices stay reserved (unused) so that the others keep their numbers
C_KHIP, C_CHIP, C_CHIP0, C_PHISP = 6, 7, 8, 9
C_KT0, C_KTK, C_KP0, C_KP, C_KC = 10, 11, 12, 13, 14
C_TAUF, C_TAUV = 15, 16
C_CO2A, C_CO2B, C_CO2C, C_CO2D = 17, 18, 19, 20
C_X0, C_HST = 21, 22
C_PHIMIN, C_SCUFF, C_FALL, C_FORCELOCK, C_PSIMAX = 23, 24, 25, 26, 27
C_BETA = 28
C_KLAND = 29
C_FHIP, C_FKNEE, C_FVS = 30, 31, 32
C_BUCKLE = 33
# McKibben muscles, valves and the second regulator (mike_ros/models/mckibben.py); appended after 33
C_PREG_KNEE = 34  # knee regulator [Pa gauge] (C_PREG is the hip regulator)
C_HM_AREA, C_HM_L0, C_HM_A, C_HM_B, C_HM_C2, C_HM_S2, C_HM_R, C_HM_EPS0 = 35, 36, 37, 38, 39, 40, 41, 42
C_KM_AREA, C_KM_L0, C_KM_A, C_KM_B, C_KM_C2, C_KM_S2, C_KM_R, C_KM_EPS0, C_KM_EPSLO = (
    43, 44, 45, 46, 47, 48, 49, 50, 51)
C_PTH, C_MCP, C_MCV, C_MFD, C_MBETA, C_NMUS = 52, 53, 54, 55, 56, 57
C_VDEAD_H, C_VDEAD_K, C_AE_FILL, C_AE_VENT, C_RT, C_GAMMA, C_PATM = 58, 59, 60, 61, 62, 63, 64
C_OR_RCR, C_OR_CCH, C_OR_K, C_OR_QL, C_OR_S = 65, 66, 67, 68, 69  # orifice constants (mckibben.orifice_constants)
C_RUNNING = 70  # 1.0: a stance-foot normal force <= 0 ends the walk as "running" (event 7)
C_YIELDING = 71  # 1.0: the stance knee is off its stop (4-DOF stance phase)
C_COLLAPSE = 72  # stance-knee flexion [rad] beyond which a yielding knee has collapsed (a fall)
C_HIPMIN = 73  # hip height above the stance floor [m] below which the walker has collapsed (a fall)
NC = 74

# state entries after the mechanics (see the module doc)
Y_P = 6  # 6-9 gauge pressures of groups A-D [Pa]
Y_CO2 = 10  # gas taken from the regulator [kg]
Y_WORK = 11  # work on the mechanism [J]
Y_VENT = 12  # gas vented to atmosphere (or relieved back through the regulator) [kg]
Y_W = 13  # first energy-ledger entry: y[Y_W + POW_*] (work of each power of joint_forces)
Y_PSI_ST, Y_DPSI_ST = 18, 19  # stance-knee flexion and rate (yielding knee)
NY = 20

__doc__ += """    0 regulator pressure [Pa]; 1-4 valves A-D (1.0 on); 5 outer leg is stance (1.0) or inner (0.0);
    6-7 reserved; 8 hip bearing damping; 9 hip setpoint [rad] (where the active muscle reaches its
    maximum contraction); 10-11 reserved; 12-14 knee passive preload, passive stiffness, bearing damping;
    15-20 reserved; 21 x0, 22 h_st (stance foot rolling reference [m]);
    23 a floor contact is a heel strike only with the swing foot's arc centre at least this angle [rad] in
       front of the stance foot's, seen from the hip (below it is a mid-swing brush); 24 scuff tolerance [m] (< 0: no scuff check); 25 fall angle;
    26 knees forced locked (1.0); 27 max knee flexion [rad]; 28 reserved;
    29 knee flexion [rad] within which a landing foot's knee snaps straight (knee strike + heel strike);
    30 hip dry friction [N m]; 31 knee dry friction [N m]; 32 velocity scale of the smooth friction [rad/s];
    33 stance knee can buckle (1.0): its holding torque is limited to what its extensor gives;
    34 knee regulator [Pa]; 35-42 hip muscle: pi r0^2, L0, a, b, cos^2 alpha0, sin^2 alpha0, moment arm,
    contraction at its own setpoint; 43-51 knee extensor: the same, contraction with the knee straight and
    at the reference flexion (long end of the loss weighting); 52 threshold pressure; 53-54 muscle viscous
    coefficient per Pa and pressure-independent part [N s/m]; 55 muscle dry friction [N]; 56 length
    dependence beta of the muscle losses; 57 muscles per valve group; 58-59 dead volume per hip/knee group
    [m^3]; 60-61 effective orifice area fill/vent [m^2]; 62 R T [J/kg]; 63 gamma; 64 atmosphere [Pa];
    65-69 the orifice law's constants for that gas (mckibben.orifice_constants); 70 loss of compressive
    contact is checked (1.0); 71 the stance knee yields (1.0: 4-DOF stance); 72 collapse flexion of the
    yielding stance knee [rad]; 73 collapse height of the hip above the stance floor [m].

Event codes returned by :func:`integrate`: 0 reached t_end, 1 heel strike (straight swing leg),
2 knee strike, 3 knee unlock, 4 scuff (swing foot hit the floor behind/beside the stance foot),
5 fall (stance leg past the fall angle or knee over-flexed), 6 landing on a bent knee,
7 stance knee buckled (the locked stance leg needs more extending knee torque than its extensor gives),
8 stance leg reversed (its rate u1 turned from forward to backward: not terminal, the apex of a backward
roll is recorded), 9 running (the stance foot's normal force reached zero), 10 the yielding stance knee is
back on its stop (stance knee strike). While the stance knee yields, event 5 is that knee's flexion
(crossing zero = re-lock) and the fall event includes its collapse (flexion past C_COLLAPSE or the hip
below C_HIPMIN).
"""

# separately accounted mechanical powers [W] returned by joint_forces (their sum is the total power on the
# mechanism, integrated in y[11]): elastic/pressure work of hip group A, of hip group B, of the knee
# extensors + passive knee springs, all viscous damping, all dry friction
POW_HIP_A, POW_HIP_B, POW_KNEE_EXT, POW_DAMP, POW_FRICTION = 0, 1, 2, 3, 4
NPOW = 5

EV_NONE, EV_HEEL, EV_KNEE, EV_UNLOCK, EV_SCUFF, EV_FALL, EV_BENT, EV_BUCKLE = 0, 1, 2, 3, 4, 5, 6, 7
EV_REVERSE, EV_RUNNING, EV_RELOCK = 8, 9, 10
NEV = 8  # number of event functions


@njit(cache=True, error_model="numpy")
def floor_height(x, fx, fh):
    k = np.searchsorted(fx, x, side="right")
    return fh[k]


@njit(cache=True, error_model="numpy")
def hip_phi(y, C):
    """Hip angle phi = outer - inner thigh angle [rad] and its rate (+ = outer pair in front)."""
    if C[C_OUTER_STANCE] > 0.5:
        return y[0] - y[1], y[3] - y[4]
    return y[1] - y[0], y[4] - y[3]


@njit(cache=True, error_model="numpy")
def _geometry_into(y, C, eps, deps):
    """Into eps, deps (4 each): contraction eps and its rate of the four groups' muscles (A, B, C, D).

    Hip (constant moment arm r, the muscle wraps a pulley): B is at its maximum contraction eps0 at
    phi = +phi_sp and lengthens by r (phi_sp - phi); A at -phi_sp, lengthening by r (phi + phi_sp). Knee
    extensors: eps0 with the knee straight, lengthening by r_k psi with flexion psi (the swing knee, and the
    stance knee while it yields: psi_st = y[Y_PSI_ST], zero while it is locked)."""
    e, d = _geometry_t(y, C)
    for g in range(4):
        eps[g] = e[g]
        deps[g] = d[g]


@njit(cache=True, error_model="numpy")
def _geometry_t(y, C):
    """(eps, deps) of the four groups (A, B, C, D) as two 4-tuples: :func:`_geometry_into` without arrays (the
    right-hand side's form: an array argument costs an atomic reference-count increment and decrement)."""
    phi, dphi = hip_phi(y, C)
    rl = C[C_HM_R] / C[C_HM_L0] if C[C_HM_L0] > 0.0 else 0.0
    sp = C[C_PHISP]
    e0 = C[C_HM_EPS0] - rl * (phi + sp)
    d0 = -rl * dphi
    e1 = C[C_HM_EPS0] - rl * (sp - phi)
    d1 = rl * dphi
    rk = C[C_KM_R] / C[C_KM_L0] if C[C_KM_L0] > 0.0 else 0.0
    psi = y[1] - y[2]
    dpsi = y[4] - y[5]
    e_sw = C[C_KM_EPS0] - rk * psi
    d_sw = -rk * dpsi
    # the stance knee: straight (psi_st = 0) unless it yields
    e_st = C[C_KM_EPS0] - rk * y[Y_PSI_ST]
    d_st = -rk * y[Y_DPSI_ST]
    if C[C_OUTER_STANCE] > 0.5:  # C = outer leg's extensors (stance), D = inner's (swing)
        return (e0, e1, e_st, e_sw), (d0, d1, d_st, d_sw)
    return (e0, e1, e_sw, e_st), (d0, d1, d_sw, d_st)


@njit(cache=True, error_model="numpy")
def muscle_geometry(y, C):
    """(eps, deps): contraction and its rate of the four groups' muscles (A, B, C, D); see
    :func:`_geometry_into`."""
    eps = np.empty(4)
    deps = np.empty(4)
    _geometry_into(y, C, eps, deps)
    return eps, deps


@njit(cache=True, error_model="numpy")
def _muscle(p, eps, deps, C, hip):
    """(static, viscous, friction) tension parts [N] of one muscle of a hip (hip=True) or knee group."""
    o = C_HM_AREA if hip else C_KM_AREA
    L0 = C[o + 1]
    eps_hi = C[o + 7]
    eps_lo = eps_hi - 2.0 * C[C_HM_R] * C[C_PHISP] / L0 if hip else C[C_KM_EPSLO]
    w = length_weight(eps, eps_hi, eps_lo, C[C_MBETA])
    return tension_parts(p, eps, -L0 * deps, C[o], C[o + 2], C[o + 3], C[C_PTH], C[C_MCP], C[C_MCV],
                         C[C_MFD], C[C_FVS] * C[o + 6], w)


@njit(cache=True, error_model="numpy")
def knee_hold_torque(p, C):
    """Extending torque [N m] of one leg pair's extensor group at gauge pressure p with the knee straight
    and still (static muscle tension x moment arm), minus the passive spring's preload."""
    f = static_force(p, C[C_KM_EPS0], C[C_KM_AREA], C[C_KM_A], C[C_KM_B], C[C_PTH])
    return C[C_NMUS] * C[C_KM_R] * f - C[C_KP0]


@njit(cache=True, error_model="numpy")
def _joint_forces_into(y, C, eps, deps, Q, powers):
    """Into Q and powers (eps, deps from :func:`_geometry_into`): generalized joint torques Q (3) and the
    separately accounted mechanical powers [W] (NPOW entries, indices POW_*; their sum is the total power of
    muscles, springs, dampers and friction).

    Each muscle pulls with its pull-only tension T = static + viscous + friction (mckibben.tension_parts) on
    its moment arm; its power -n T dL/dt is split into the static (pressure/elastic) part, booked on its group
    (hip A, hip B, knee extensors), and the viscous and friction parts. The hip bearing adds -c0 dphi and
    the smooth dry friction; the knee the passive flexion spring (booked with the extensors), the bearing
    damper and the dry friction."""
    q, pw = _joint_forces_t(y, C, eps, deps)
    for i in range(3):
        Q[i] = q[i]
    for i in range(NPOW):
        powers[i] = pw[i]


@njit(cache=True, error_model="numpy")
def _joint_forces_t(y, C, eps, deps):
    """(Q (3-tuple), powers (NPOW-tuple)): :func:`_joint_forces_into` without output arrays, the same
    arithmetic in the same order (the right-hand side's form)."""
    n = C[C_NMUS]
    phi, dphi = hip_phi(y, C)
    outer_stance = C[C_OUTER_STANCE] > 0.5
    p_hip_a = 0.0
    p_hip_b = 0.0
    p_damp = 0.0
    p_fric = 0.0
    rh = C[C_HM_R]
    L0h = C[C_HM_L0]
    # hip: B (index 1) pulls phi positive, A (0) negative; dL/dt = -L0 deps/dt
    th = 0.0
    for g in range(2):
        fs, fv, ff = _muscle(y[6 + g], eps[g], deps[g], C, True)
        sgn = 1.0 if g == 1 else -1.0
        th += sgn * n * rh * (fs + fv + ff)
        dL = -L0h * deps[g]
        if g == 0:
            p_hip_a = -n * fs * dL
        else:
            p_hip_b = -n * fs * dL
        p_damp += -n * fv * dL
        p_fric += -n * ff * dL
    tb = -C[C_CHIP0] * dphi
    tf = dry_friction(C[C_FHIP], dphi, C[C_FVS])
    th += tb + tf
    p_damp += tb * dphi
    p_fric += tf * dphi
    q0 = 0.0
    q1 = 0.0
    q2 = 0.0
    if outer_stance:
        q0 += th
        q1 -= th
    else:
        q1 += th
        q0 -= th
    # swing knee: extensors of the swing leg (D when the outer pair stands, C when the inner)
    g = 3 if outer_stance else 2
    psi = y[1] - y[2]
    dpsi = y[4] - y[5]
    fs, fv, ff = _muscle(y[6 + g], eps[g], deps[g], C, False)
    rk = C[C_KM_R]
    t_mus_s = n * rk * fs
    t_mus_l = n * rk * (fv + ff)
    t_pass = -(C[C_KP0] + C[C_KP] * psi)
    tkd = C[C_KC] * dpsi
    tkf = -dry_friction(C[C_FKNEE], dpsi, C[C_FVS])
    tk = t_mus_s + t_mus_l + t_pass + tkd + tkf  # extending torque on the shank
    q2 += tk
    q1 -= tk
    dL = -C[C_KM_L0] * deps[g]
    p_knee = -n * fs * dL - t_pass * dpsi
    p_damp += -n * fv * dL - tkd * dpsi
    p_fric += -n * ff * dL - tkf * dpsi
    return (q0, q1, q2), (p_hip_a, p_hip_b, p_knee, p_damp, p_fric)


@njit(cache=True, error_model="numpy")
def joint_forces(y, C):
    """(Q (3), powers (NPOW)): see :func:`_joint_forces_into`."""
    eps, deps = muscle_geometry(y, C)
    Q = np.empty(3)
    powers = np.empty(NPOW)
    _joint_forces_into(y, C, eps, deps, Q, powers)
    return Q, powers


@njit(cache=True, error_model="numpy")
def _gas_into(y, C, eps, deps, D, r):
    """The gas part of the right-hand side into dy = D[r] (a row index, not a view: views cost reference
    counting in the hot loop): dp/dt of the four groups (dy[6:10]), the regulator inflow (dy[Y_CO2]) and
    the vented outflow (dy[Y_VENT]); see :func:`gas_rates`."""
    n = C[C_NMUS]
    rt = C[C_RT]
    pat = C[C_PATM]
    g_ = C[C_GAMMA]
    rcr, cch, kk, ql, sl = C[C_OR_RCR], C[C_OR_CCH], C[C_OR_K], C[C_OR_QL], C[C_OR_S]
    qin_t = 0.0
    qout_t = 0.0
    for g in range(4):
        o = C_HM_AREA if g < 2 else C_KM_AREA
        # constant indices only: a tuple indexed by the loop variable gets a bounds check whose raise path
        # keeps numba from pruning the atomic reference counts of the array arguments
        e = eps[0] if g == 0 else (eps[1] if g == 1 else (eps[2] if g == 2 else eps[3]))
        de = deps[0] if g == 0 else (deps[1] if g == 1 else (deps[2] if g == 2 else deps[3]))
        # maximum contraction (largest volume); the knee extensor's lies beyond eps0 (pre-stretched)
        emax = 1.0 - math.sqrt(C[o + 3] / C[o + 2]) if C[o + 2] > 0.0 else 0.0
        if e > emax:
            e = emax
            de = 0.0
        V = n * volume(e, C[o], C[o + 1], C[o + 4], C[o + 5]) + (C[C_VDEAD_H] if g < 2 else C[C_VDEAD_K])
        dV = n * dvolume_deps(e, C[o], C[o + 1], C[o + 4], C[o + 5]) * de
        pabs = y[6 + g] + pat
        qin = 0.0
        qout = 0.0
        if C[C_VA + g] > 0.5:
            preg = C[C_PREG] if g < 2 else C[C_PREG_KNEE]
            q = orifice_flow_c(preg + pat, pabs, C[C_AE_FILL], g_, rcr, cch, kk, ql, sl)
            if q >= 0.0:
                qin = q
            else:
                qout = -q  # relieved back through the (relieving) regulator
        else:
            # to the atmosphere; negative when the muscle is below it and draws air in (a negative vent)
            qout = orifice_flow_c(pabs, pat, C[C_AE_VENT], g_, rcr, cch, kk, ql, sl)
        D[r, Y_P + g] = (rt * (qin - qout) - pabs * dV) / V
        qin_t += qin
        qout_t += qout
    D[r, Y_CO2] = qin_t
    D[r, Y_VENT] = qout_t


@njit(cache=True, error_model="numpy")
def gas_rates(y, C):
    """(dp/dt (4) [Pa/s], total regulator inflow, total vented outflow [kg/s]) of the four valve groups.

    A valve on connects its group to its regulator (hip: A, B; knee: C, D) through the fill orifice, off to
    the atmosphere through the vent orifice (mckibben.orifice_flow, either direction). The group volume is
    n muscles (braid volume at the muscle's contraction; a slack muscle shorter than its maximum contraction
    keeps the maximal volume) plus the dead volume of hose, fittings and valve."""
    eps, deps = muscle_geometry(y, C)
    D = np.zeros((1, NY))
    _gas_into(y, C, eps, deps, D, 0)
    return D[0, Y_P:Y_P + 4].copy(), D[0, Y_CO2], D[0, Y_VENT]


@njit(cache=True, error_model="numpy")
def stance_knee_forces(y, C):
    """Extending torque [N m] at the yielding stance knee, split into (extensor static tension + passive
    spring, viscous (muscle + bearing), dry friction (muscle + bearing)): the stance leg's extensor group
    (C for the outer pair, D for the inner) with the same McKibben law as the swing knee's, its contraction
    from the stance-knee flexion (muscle_geometry)."""
    psi = y[Y_PSI_ST]
    dpsi = y[Y_DPSI_ST]
    g = 2 if C[C_OUTER_STANCE] > 0.5 else 3
    eps, deps = muscle_geometry(y, C)
    fs, fv, ff = _muscle(y[6 + g], eps[g], deps[g], C, False)
    n = C[C_NMUS]
    rk = C[C_KM_R]
    t_ke = n * rk * fs - (C[C_KP0] + C[C_KP] * psi)
    t_kd = n * rk * fv + C[C_KC] * dpsi
    t_kf = n * rk * ff - dry_friction(C[C_FKNEE], dpsi, C[C_FVS])
    return t_ke, t_kd, t_kf


@njit(cache=True, error_model="numpy")
def q4_of(y):
    """(stance thigh, stance shank, swing thigh, swing shank) and their rates from the state."""
    q = np.empty(4)
    u = np.empty(4)
    q[0], q[1], q[2], q[3] = y[0], y[0] - y[Y_PSI_ST], y[1], y[2]
    u[0], u[1], u[2], u[3] = y[3], y[3] - y[Y_DPSI_ST], y[4], y[5]
    return q, u


@njit(cache=True, error_model="numpy")
def points(y, C, P):
    """stance_points layout (hip, swing knee, swing foot arc centre, stance arc centre: x, y) in either phase."""
    if C[C_YIELDING] > 0.5:
        q, u = q4_of(y)
        return stance4_points(q, C[C_X0], C[C_HST], P)[0:8]
    return stance_points(y[0:3], C[C_X0], C[C_HST], P)


@njit(cache=True, error_model="numpy")
def accelerations4(y, locked, P, C, need_free):
    """Yielding stance knee: (a (4): q1'' (stance thigh), q2'', q3'', psi_st''; free-knee a (4); powers)."""
    q, u = q4_of(y)
    M = stance4_mass(q, P)
    h = stance4_forces(q, u, P)
    Q3, power = joint_forces(y, C)
    f = h.copy()
    f[0] += Q3[0]
    f[2] += Q3[1]
    f[3] += Q3[2]
    t_ke, t_kd, t_kf = stance_knee_forces(y, C)
    tks = t_ke + t_kd + t_kf
    f[1] += tks  # extending torque on the stance shank, reaction on the stance thigh
    f[0] -= tks
    dpsi = y[Y_DPSI_ST]
    power[POW_KNEE_EXT] += -t_ke * dpsi
    power[POW_DAMP] += -t_kd * dpsi
    power[POW_FRICTION] += -t_kf * dpsi
    free = np.zeros(4)
    if (not locked) or need_free:
        af = np.linalg.solve(M, f)
        free[0], free[1], free[2], free[3] = af[0], af[2], af[3], af[0] - af[1]
    if locked:
        # swing knee on its stop: q3 = q2; reduced coordinates (qa, qb, q2), G = d(q4)/d(qr)
        Mr = np.empty((3, 3))
        fr = np.empty(3)
        idx = (0, 1, 2)
        for i in range(3):
            fr[i] = f[i] + (f[3] if i == 2 else 0.0)
            for j in range(3):
                v = M[i, j]
                if i == 2:
                    v += M[3, j]
                if j == 2:
                    v += M[i, 3]
                if i == 2 and j == 2:
                    v += M[3, 3]
                Mr[i, j] = v
        ar = solve3(Mr, fr)
        a = np.empty(4)
        a[0], a[1], a[2], a[3] = ar[0], ar[2], ar[2], ar[0] - ar[1]
        return a, free, power
    return free.copy(), free, power


@njit(cache=True, error_model="numpy")
def _solve3t(M, f0, f1, f2):
    """Solution (x0, x1, x2) of the 3x3 system M x = f by cofactors."""
    return _solve3s(M[0, 0], M[0, 1], M[0, 2], M[1, 0], M[1, 1], M[1, 2], M[2, 0], M[2, 1], M[2, 2], f0, f1, f2)


@njit(cache=True, error_model="numpy")
def _solve3s(a, b, c, d, e, ff, g, h, i, f0, f1, f2):
    """:func:`_solve3t` with the matrix entries (row-major) as scalars."""
    A = e * i - ff * h
    B = -(d * i - ff * g)
    Cc = d * h - e * g
    det = a * A + b * B + c * Cc
    x0 = (A * f0 + (c * h - b * i) * f1 + (b * ff - c * e) * f2) / det
    x1 = (B * f0 + (a * i - c * g) * f1 + (c * d - a * ff) * f2) / det
    x2 = (Cc * f0 + (b * g - a * h) * f1 + (a * e - b * d) * f2) / det
    return x0, x1, x2


@njit(cache=True, error_model="numpy")
def solve3(M, f):
    x = np.empty(3)
    x[0], x[1], x[2] = _solve3t(M, f[0], f[1], f[2])
    return x


# The integrator's workspace (allocated once per integrate call, so that a step allocates almost nothing,
# and passed as separate arrays and row indices, not as views: a view costs an atomic reference-count
# increment and decrement, which profiling showed to be the largest single cost of a stage):
#   K (7 x NY): the seven Dormand-Prince stages; yt, y5, err (NY): the stage argument, the step's result
#   and its error; a, free (4, _scratch()): the accelerations and free-knee accelerations (the event functions
#   read them). No other scratch arrays: inside the right-hand side the muscle geometry, joint torques and
#   powers are tuples, and P is a tuple in integrate, because every array argument of a compiled call that can
#   fail costs an atomic incref and decref (perf: ~1/3 of a walk's CPU before error_model="numpy" and these)
R_K7 = 6


@njit(cache=True, error_model="numpy")
def _rhs_into(y, locked, P, C, need_free, K, kr, a, free):
    """dy/dt at y into K[kr], and into a the accelerations (q1'', q2'', q3'' and, while the stance knee
    yields, psi_st''), into free the free-knee accelerations (computed when the knee is free or need_free:
    the knee-unlock test); the powers (POW_*) are in K[kr, Y_W:Y_W + NPOW]. With the knee locked q3'' = q2''.
    The muscle geometry, joint torques and powers are tuples inside (see the workspace note above)."""
    if C[C_YIELDING] > 0.5:
        a4, f4, pwa = accelerations4(y, locked, P, C, need_free)
        for i in range(4):
            a[i] = a4[i]
            free[i] = f4[i]
        pw = (pwa[0], pwa[1], pwa[2], pwa[3], pwa[4])
        eg, dg = _geometry_t(y, C)
    else:
        # scalar/tuple forms (the generated _t functions, _geometry_t, _joint_forces_t): every array argument
        # costs an atomic reference-count increment and decrement per call, which profiling showed to be the
        # largest single cost of a walk (the powers go to K)
        M00, M01, M02, M10, M11, M12, M20, M21, M22, h0, h1, h2 = stance_mass_forces_t(y[0], y[1], y[2], y[3], y[4],
                                                                                       y[5], P)
        eg, dg = _geometry_t(y, C)
        Qt, pw = _joint_forces_t(y, C, eg, dg)
        f0 = h0 + Qt[0]
        f1 = h1 + Qt[1]
        f2 = h2 + Qt[2]
        for i in range(4):
            free[i] = 0.0
        if not (locked and not need_free):
            free[0], free[1], free[2] = _solve3s(M00, M01, M02, M10, M11, M12, M20, M21, M22, f0, f1, f2)
        if locked:
            m00 = M00
            m01 = M01 + M02
            m11 = M11 + 2.0 * M12 + M22
            g1 = f1 + f2
            det = m00 * m11 - m01 * m01
            a[0] = (m11 * f0 - m01 * g1) / det
            a[1] = (m00 * g1 - m01 * f0) / det
            a[2] = a[1]
            a[3] = 0.0
        else:
            for i in range(4):
                a[i] = free[i]
    for i in range(NY):
        K[kr, i] = 0.0
    K[kr, 0] = y[3]
    K[kr, 1] = y[4]
    K[kr, 2] = y[5] if not locked else y[4]
    K[kr, 3] = a[0]
    K[kr, 4] = a[1]
    K[kr, 5] = a[2]
    _gas_into(y, C, eg, dg, K, kr)
    tot = 0.0
    for i in range(NPOW):
        K[kr, Y_W + i] = pw[i]
        tot += pw[i]
    K[kr, Y_WORK] = tot
    if C[C_YIELDING] > 0.5:
        K[kr, Y_PSI_ST] = y[Y_DPSI_ST]
        K[kr, Y_DPSI_ST] = a[3]


@njit(cache=True, error_model="numpy")
def _scratch():
    """(a, free): the accelerations and free-knee accelerations that :func:`_rhs_into` fills."""
    return np.zeros(4), np.zeros(4)


@njit(cache=True, error_model="numpy")
def accelerations(y, locked, P, C, need_free=False):
    """(q'' (4), free-knee q'' (4), powers (NPOW)). With the knee locked q3'' = q2''; the free solution is
    for the knee-unlock test (zeros unless the knee is free or need_free); entry 3 is psi_st'' while the
    stance knee yields (else 0)."""
    a, free = _scratch()
    power = np.empty(NPOW)
    K = np.empty((1, NY))
    _rhs_into(y, locked, P, C, need_free, K, 0, a, free)
    for i in range(NPOW):
        power[i] = K[0, Y_W + i]
    return a, free, power


@njit(cache=True, error_model="numpy")
def rhs(y, locked, P, C):
    a, free = _scratch()
    K = np.empty((1, NY))
    _rhs_into(y, locked, P, C, False, K, 0, a, free)
    return K[0].copy()


@njit(cache=True, error_model="numpy")
def stance_knee_hold(y, a, C, P):
    """(demand, supply) [N m] of the locked stance knee, given the state y and the accelerations a.

    demand = the extending torque the knee must transmit to stay straight = -M_k (generated
    ``stance_knee_moment``: > 0 flexes, which the hyperextension stop takes, so only -M_k > 0 is a
    demand on the muscle); supply = the extending torque available at full extension: the stance
    extensor group (D when the inner pair stands, C when the outer) at its current pressure (muscle
    tension x moment arm, ``knee_hold_torque``), minus
    the passive flexion spring's preload kp0, plus the knee's dry (static) friction f_knee. The stop
    holds the knee for demand <= supply; beyond it the knee flexes (buckles)."""
    mk = stance_knee_moment_t(y[0], y[1], y[2], y[3], y[4], y[5], a[0], a[1], a[2], P)
    p_st = y[8] if C[C_OUTER_STANCE] > 0.5 else y[9]
    supply = knee_hold_torque(p_st, C) + C[C_FKNEE]
    return -mk, supply


@njit(cache=True, error_model="numpy")
def _events_into(y, locked, P, C, fx, fh, a, free, ev):
    """Into ev (NEV), given the accelerations a and (for the unlock test) the free-knee accelerations at y
    (the last stage of a step computes both): event function values: heel (gap), scuff (gap + tol), knee
    (flexion), unlock (free knee acceleration), fall (margin), stance-knee holding margin (supply - demand;
    1.0 when buckling is off), stance-leg forward rate (-u1; crosses zero at the apex of a backward roll),
    normal force at the stance foot [N] (1.0 when the running check is off)."""
    yielding = C[C_YIELDING] > 0.5
    if yielding:
        pts = points(y, C, P)
        hip_y, foot_x, foot_y = pts[1], pts[4], pts[5]
    else:  # the generated scalar form: no array per call
        pt = stance_points_t(y[0], y[1], y[2], C[C_X0], C[C_HST], P)
        hip_y, foot_x, foot_y = pt[1], pt[4], pt[5]
    R = P[9]
    gap = foot_y - R - floor_height(foot_x, fx, fh)
    ev[0] = gap
    ev[1] = gap + C[C_SCUFF]
    ev[2] = y[1] - y[2]
    need_unlock = locked and C[C_FORCELOCK] < 0.5
    buckle = C[C_BUCKLE] > 0.5 and not yielding
    running = C[C_RUNNING] > 0.5 and not yielding  # (no generated 4-DOF ground reaction: off while yielding)
    if need_unlock:
        ev[3] = free[1] - free[2]
    else:
        ev[3] = -1.0
    ev[4] = min(C[C_FALL] - abs(y[0]), C[C_PSIMAX] - (y[1] - y[2]))
    if yielding:
        ev[4] = min(ev[4], C[C_COLLAPSE] - y[Y_PSI_ST], hip_y - C[C_HST] - C[C_HIPMIN])
        ev[4] = min(ev[4], C[C_FALL] - abs(y[0] - y[Y_PSI_ST]))
    if yielding:
        ev[5] = y[Y_PSI_ST]  # back on the stop when it returns to zero
    elif buckle:
        demand, supply = stance_knee_hold(y, a, C, P)
        ev[5] = supply - demand
    else:
        ev[5] = 1.0
    ev[6] = -(y[3] - y[Y_DPSI_ST])  # the stance SHANK's rate: it carries the rolling foot
    if running:
        ev[7] = stance_contact_force_t(y[0], y[1], y[2], y[3], y[4], y[5], a[0], a[1], a[2], P)[1]
    else:
        ev[7] = 1.0


@njit(cache=True, error_model="numpy")
def events(y, locked, P, C, fx, fh):
    """Event function values (NEV) at y: see :func:`_events_into`."""
    need_unlock = locked and C[C_FORCELOCK] < 0.5
    a, free, power = accelerations(y, locked, P, C, need_unlock)
    ev = np.empty(NEV)
    _events_into(y, locked, P, C, fx, fh, a, free, ev)
    return ev


@njit(cache=True, error_model="numpy")
def swing_foot_ahead(y, C, P):
    """Angle [rad] of the swing foot's arc centre in front of the stance foot's, seen from the hip."""
    pts = points(y, C, P)
    a_sw = math.atan2(pts[4] - pts[0], pts[1] - pts[5])
    a_st = math.atan2(pts[6] - pts[0], pts[1] - pts[7])
    return a_sw - a_st


@njit(cache=True, error_model="numpy")
def _dopri_into(y, h, locked, P, C, need_free, K, yt, y5, err, a, free):
    """One Dormand-Prince 5(4) step of size h from y, with K[0] = rhs(y) already there (first same as last:
    the previous step's K[R_K7]). Leaves y5 and the error vector in y5, err, rhs(y5) in K[R_K7] and the
    accelerations at y5 (free-knee ones too with need_free) in a, free for the event functions. The same
    arithmetic, term by term, as the array form this replaced (y + h * (0.2 * k1), ...)."""
    for i in range(NY):
        yt[i] = y[i] + h * (0.2 * K[0, i])
    _rhs_into(yt, locked, P, C, False, K, 1, a, free)
    for i in range(NY):
        yt[i] = y[i] + h * (3.0 / 40.0 * K[0, i] + 9.0 / 40.0 * K[1, i])
    _rhs_into(yt, locked, P, C, False, K, 2, a, free)
    for i in range(NY):
        yt[i] = y[i] + h * (44.0 / 45.0 * K[0, i] - 56.0 / 15.0 * K[1, i] + 32.0 / 9.0 * K[2, i])
    _rhs_into(yt, locked, P, C, False, K, 3, a, free)
    for i in range(NY):
        yt[i] = y[i] + h * (19372.0 / 6561.0 * K[0, i] - 25360.0 / 2187.0 * K[1, i] + 64448.0 / 6561.0 * K[2, i]
                            - 212.0 / 729.0 * K[3, i])
    _rhs_into(yt, locked, P, C, False, K, 4, a, free)
    for i in range(NY):
        yt[i] = y[i] + h * (9017.0 / 3168.0 * K[0, i] - 355.0 / 33.0 * K[1, i] + 46732.0 / 5247.0 * K[2, i]
                            + 49.0 / 176.0 * K[3, i] - 5103.0 / 18656.0 * K[4, i])
    _rhs_into(yt, locked, P, C, False, K, 5, a, free)
    for i in range(NY):
        y5[i] = y[i] + h * (35.0 / 384.0 * K[0, i] + 500.0 / 1113.0 * K[2, i] + 125.0 / 192.0 * K[3, i]
                            - 2187.0 / 6784.0 * K[4, i] + 11.0 / 84.0 * K[5, i])
    _rhs_into(y5, locked, P, C, need_free, K, 6, a, free)
    for i in range(NY):
        err[i] = h * ((35.0 / 384.0 - 5179.0 / 57600.0) * K[0, i] + (500.0 / 1113.0 - 7571.0 / 16695.0) * K[2, i]
                      + (125.0 / 192.0 - 393.0 / 640.0) * K[3, i] + (-2187.0 / 6784.0 + 92097.0 / 339200.0) * K[4, i]
                      + (11.0 / 84.0 - 187.0 / 2100.0) * K[5, i] - 1.0 / 40.0 * K[6, i])


@njit(cache=True, error_model="numpy")
def dopri_step(y, h, locked, P, C):
    """One Dormand-Prince 5(4) step; returns (y5, err_vector)."""
    a, free = _scratch()
    K = np.empty((7, NY))
    yt = np.empty(NY)
    y5 = np.empty(NY)
    err = np.empty(NY)
    _rhs_into(y, locked, P, C, False, K, 0, a, free)
    _dopri_into(y, h, locked, P, C, False, K, yt, y5, err, a, free)
    return y5, err


@njit(cache=True, error_model="numpy")
def _active(k, e0, e1):
    """Does event k cross in its direction between values e0 and e1?"""
    if k == 3:  # unlock: upward crossing
        return e0 < 0.0 and e1 >= 0.0
    return e0 > 0.0 and e1 <= 0.0


@njit(cache=True, error_model="numpy")
def _locate(y, h, k, e0k, e1k, locked, P, C, fx, fh, K, yt, ys, err, sa, sfree, y1, yb, ev):
    """Illinois root finding of event k on [0, h] from state y; returns (the step s to the event, the number
    of trial steps taken) and leaves the state at s (the step from y, y1 for s = h) in yb. K[0] must hold
    rhs(y); K, yt, ys, err and the scratch (s*) are the trial steps' workspace."""
    need_free = locked and C[C_FORCELOCK] < 0.5
    a, b = 0.0, h
    fa, fb = e0k, e1k
    for i in range(NY):
        yb[i] = y1[i]
    side = 0
    s = b
    ntrial = 0
    for _ in range(100):
        ntrial += 1
        s = (a * fb - b * fa) / (fb - fa)
        if not (s > a and s < b):
            s = 0.5 * (a + b)
        _dopri_into(y, s, locked, P, C, need_free, K, yt, ys, err, sa, sfree)
        _events_into(ys, locked, P, C, fx, fh, sa, sfree, ev)
        fs = ev[k]
        if k == 3:
            fs = -fs  # make it a downward crossing
        if (fs <= 0.0):
            b, fb = s, fs
            for i in range(NY):
                yb[i] = ys[i]
            if side == -1:
                fa *= 0.5
            side = -1
        else:
            a, fa = s, fs
            if side == 1:
                fb *= 0.5
            side = 1
        if b - a < 1e-13 * (1.0 + h) or fs == 0.0:
            break
    return b, ntrial


@njit(cache=True, error_model="numpy")
def integrate(t0, y0, t_end, locked, P, C, fx, fh, rtol, atol, h_max, h0):
    """Integrate from (t0, y0) until t_end or the first event.

    Returns (t, y, code, h_last, nsteps, nrejected, nlocate): accepted and rejected steps and the trial
    steps of the event location (each a full Dormand-Prince step: 6 right-hand sides, first same as last).
    At an event, (t, y) is the state exactly at the event, before any impact map."""
    # the parameters as a tuple: passed by value, where an array argument costs an atomic reference-count
    # increment and decrement per call (the generated functions index P with constants only)
    Pt = (P[0], P[1], P[2], P[3], P[4], P[5], P[6], P[7], P[8], P[9], P[10], P[11], P[12], P[13])
    t = t0
    y = y0.copy()
    h = h0 if h0 > 0.0 else 1e-3
    e0 = events(y, locked, Pt, C, fx, fh)
    if e0[5] < 0.0 and C[C_YIELDING] < 0.5:
        # already beyond what the stance extensor holds (just after an impact or a valve switch)
        return t, y, EV_BUCKLE, h, 0, 0, 0
    if e0[7] <= 0.0:
        return t, y, EV_RUNNING, h, 0, 0, 0  # no compressive contact from the start (e.g. just after an impact)
    scuff_on = C[C_SCUFF] >= 0.0
    need_free = locked and C[C_FORCELOCK] < 0.5  # the unlock event needs the free-knee accelerations
    # the step's workspace (see _rhs_into) and the event location's (suffix 2)
    K = np.empty((7, NY))
    yt = np.empty(NY)
    y1 = np.empty(NY)
    err = np.empty(NY)
    a, free = _scratch()
    K2 = np.empty((7, NY))
    ys2 = np.empty(NY)
    err2 = np.empty(NY)
    a2, free2 = np.zeros(4), np.zeros(4)
    e1 = np.empty(NEV)
    ev = np.empty(NEV)
    yb = np.empty(NY)
    ys = np.empty(NY)
    _rhs_into(y, locked, Pt, C, need_free, K, 0, a, free)
    nsteps = 0
    nrej = 0
    nloc = 0
    while t < t_end:
        if h > h_max:
            h = h_max
        last = False
        if t + h >= t_end:
            h = t_end - t
            last = True
        _dopri_into(y, h, locked, Pt, C, need_free, K, yt, y1, err, a, free)
        en = 0.0
        for i in range(NY):
            if i == Y_CO2 or i == Y_VENT or (i >= Y_W and i < Y_W + NPOW):
                # gas-mass quadratures: they feed nothing back, and the kinks of the orifice flows made them
                # (not the dynamics) reject steps; they ride on the steps the dynamics need (the mass balance
                # test checks them against the stored gas); so do the energy-ledger integrals
                continue
            sc = atol + rtol * max(abs(y[i]), abs(y1[i]))
            if i >= 6 and i <= 9:
                sc = 1e-3 + rtol * max(abs(y[i]), abs(y1[i]))  # pressures in Pa: 1 mPa absolute
            en += (err[i] / sc) ** 2
        en = math.sqrt(en / (NY - 2 - NPOW))
        if en > 1.0 or not np.isfinite(en):
            fac = 0.9 * en ** (-0.2) if np.isfinite(en) else 0.2
            h *= max(0.2, fac)
            nrej += 1
            continue  # K[0] = rhs(y) still holds
        nsteps += 1
        _events_into(y1, locked, Pt, C, fx, fh, a, free, e1)
        # find the earliest valid event in this step
        best_s = 2.0 * h
        best_k = -1
        best_ahead = False
        k1_copied = False
        for k in range(NEV):
            if k == 1 and not scuff_on:
                continue
            if k == 2 and locked:
                continue
            if k == 3 and not locked:
                continue
            if _active(k, e0[k], e1[k]):
                e0k = e0[k]
                e1k = e1[k]
                if k == 3:
                    e0k = -e0k
                    e1k = -e1k
                if not k1_copied:
                    for i in range(NY):
                        K2[0, i] = K[0, i]
                    k1_copied = True
                s, ntr = _locate(y, h, k, e0k, e1k, locked, Pt, C, fx, fh, K2, yt, ys2, err2, a2, free2, y1, yb,
                                 ev)
                nloc += ntr
                if s < best_s:
                    # validity of floor contacts: heel strike needs the swing thigh in front (yb: the state at s)
                    ahead = swing_foot_ahead(yb, C, Pt) >= C[C_PHIMIN]
                    if k == 0 and not ahead:
                        # touching the floor behind/beside the stance foot (mid-swing): tolerated as a brush
                        # up to the scuff tolerance (event 1); in front it is a landing (heel strike, or a
                        # bent-knee landing that the Python layer resolves)
                        continue
                    best_s = s
                    best_k = k
                    best_ahead = ahead
                    for i in range(NY):
                        ys[i] = yb[i]
        if best_k >= 0:
            code = EV_NONE
            if best_k == 0:
                code = EV_HEEL if locked else EV_BENT
            elif best_k == 1:
                code = EV_BENT if best_ahead else EV_SCUFF
            elif best_k == 2:
                code = EV_KNEE
            elif best_k == 3:
                code = EV_UNLOCK
            elif best_k == 5:
                code = EV_RELOCK if C[C_YIELDING] > 0.5 else EV_BUCKLE
            elif best_k == 6:
                code = EV_REVERSE
            elif best_k == 7:
                code = EV_RUNNING
            else:
                code = EV_FALL
            return t + best_s, ys, code, h, nsteps, nrej, nloc
        t = t_end if last else t + h
        for i in range(NY):
            y[i] = y1[i]
            K[0, i] = K[R_K7, i]  # first same as last: rhs(y1)
        for k in range(NEV):
            e0[k] = e1[k]
        fac = 0.9 * en ** (-0.2) if en > 1e-10 else 5.0
        h *= min(5.0, max(0.2, fac))
    return t, y, EV_NONE, h, nsteps, nrej, nloc
