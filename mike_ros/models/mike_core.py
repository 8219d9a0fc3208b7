"""Compiled core of the Mike model: right-hand side, events and an adaptive Dormand-Prince integrator.

Everything here is numba ``@njit(cache=True)``; the object-level API is :mod:`mike_ros.models.mike`.

State vector y (12 entries, SI units):
    0-2  q = (q1 stance leg, q2 swing thigh, q3 swing shank)  [rad]  absolute angles (see the generator)
    3-5  u = dq/dt                                            [rad/s]
    6-9  gauge pressures of valve groups A, B, C, D           [Pa]
    10   CO2 mass taken from the bottle                       [kg]
    11   work done on the mechanism by muscles, dampers and dry friction [J] (the sum of 12-16)
    12-16 energy ledger: work [J] of hip group A, hip group B, the knee extensors (swing knee, and the stance
         knee while it yields; with their passive flexion springs), all viscous damping, all dry friction
         (indices Y_W + POW_*)
    17-18 stance-knee flexion psi_st = q_thigh - q_shank [rad] and its rate (Y_PSI_ST, Y_DPSI_ST): zero while
         the stance knee is locked; while it yields (C[C_YIELDING] = 1) y[0] is the stance THIGH, the stance
         shank (which carries the rolling foot) is y[0] - y[17] (4-DOF stance, generated ``stance4_*``)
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

from mike_ros.models.mike_eom_generated import (stance4_forces, stance4_mass, stance4_points, stance_contact_force,
                                                stance_forces, stance_knee_moment, stance_mass, stance_points)
from mike_ros.models.pneumatics import dry_friction, hip_torque, knee_extension_torque, pressure_rate

# the powers of joint_forces (energy ledger): hip muscle group A, group B (their pressure springs), the swing
# knee's extensors with their passive springs, all viscous damping, all dry friction; sum = total power
POW_HIP_A, POW_HIP_B, POW_KNEE_EXT, POW_DAMP, POW_FRICTION = 0, 1, 2, 3, 4
NPOW = 5
Y_WORK = 11  # total work [J]
Y_W = 12  # first ledger entry: y[Y_W + POW_*]
Y_PSI_ST, Y_DPSI_ST = Y_W + NPOW, Y_W + NPOW + 1  # stance-knee flexion and rate (yielding knee)
NY = Y_W + NPOW + 2  # length of the state vector

# indices into C
C_PREG, C_VA, C_VB, C_VC, C_VD, C_OUTER_STANCE = 0, 1, 2, 3, 4, 5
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
C_RUNNING = 34  # 1.0: a stance-foot normal force <= 0 ends the walk as "running" (event 7)
C_YIELDING = 35  # 1.0: the stance knee is off its stop (4-DOF stance phase)
C_COLLAPSE = 36  # stance-knee flexion [rad] beyond which a yielding knee has collapsed (a fall)
C_HIPMIN = 37  # hip height above the stance floor [m] below which the walker has collapsed (a fall)
NC = 38

__doc__ += """    0 regulator pressure [Pa]; 1-4 valves A-D (1.0 on); 5 outer leg is stance (1.0) or inner (0.0);
    6 hip stiffness per Pa; 7 hip damping per Pa; 8 hip bearing damping; 9 hip setpoint [rad];
    10-14 knee T0, Tk (per Pa), passive preload, passive stiffness, damping; 15-16 tau_fill, tau_vent [s];
    17-20 CO2 mass per Pa of fill of groups A-D [kg/Pa]; 21 x0, 22 h_st (stance foot rolling reference [m]);
    23 a floor contact is a heel strike only with the swing foot's arc centre at least this angle [rad] in
       front of the stance foot's, seen from the hip (below it is a mid-swing brush); 24 scuff tolerance [m] (< 0: no scuff check); 25 fall angle;
    26 knees forced locked (1.0); 27 max knee flexion [rad]; 28 length dependence beta of the hip damping;
    29 knee flexion [rad] within which a landing foot's knee snaps straight (knee strike + heel strike);
    30 hip dry friction [N m]; 31 knee dry friction [N m]; 32 velocity scale of the smooth friction [rad/s];
    33 stance knee can buckle (1.0): its holding torque is limited to what its extensor gives;
    34 loss of compressive contact is checked (1.0).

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


@njit(cache=True)
def floor_height(x, fx, fh):
    k = np.searchsorted(fx, x, side="right")
    return fh[k]


@njit(cache=True)
def joint_forces(y, C):
    """Generalized joint torques Q (3) and the separately accounted mechanical powers [W] (NPOW entries,
    indices POW_*; their sum is the total power of muscles, springs, dampers and friction)."""
    q1, q2, q3, u1, u2, u3 = y[0], y[1], y[2], y[3], y[4], y[5]
    pA, pB, pC, pD = y[6], y[7], y[8], y[9]
    outer_stance = C[C_OUTER_STANCE] > 0.5
    if outer_stance:
        phi = q1 - q2
        dphi = u1 - u2
    else:
        phi = q2 - q1
        dphi = u2 - u1
    powers = np.zeros(NPOW)
    # hip: spring parts of group B (setpoint +phi_sp) and A (-phi_sp), damping, dry friction
    kh = C[C_KHIP]
    sp = C[C_PHISP]
    tB = -kh * pB * (phi - sp)
    tA = -kh * pA * (phi + sp)
    tf = dry_friction(C[C_FHIP], dphi, C[C_FVS])
    tdamp = hip_torque(phi, dphi, pA, pB, kh, C[C_CHIP], C[C_CHIP0], sp, C[C_BETA], 0.0, 1.0) - tA - tB
    th = tA + tB + tdamp + tf
    powers[POW_HIP_A] = tA * dphi
    powers[POW_HIP_B] = tB * dphi
    powers[POW_DAMP] = tdamp * dphi
    powers[POW_FRICTION] = tf * dphi
    Q = np.zeros(3)
    if outer_stance:
        Q[0] += th
        Q[1] -= th
    else:
        Q[1] += th
        Q[0] -= th
    p_ext = pD if outer_stance else pC  # extensors of the swing leg: D (inner) or C (outer)
    psi = q2 - q3
    dpsi = u2 - u3
    tk = knee_extension_torque(psi, dpsi, p_ext, C[C_KT0], C[C_KTK], C[C_KP0], C[C_KP], C[C_KC],
                               C[C_FKNEE], C[C_FVS])
    tkd = C[C_KC] * dpsi
    tkf = -dry_friction(C[C_FKNEE], dpsi, C[C_FVS])
    Q[2] += tk
    Q[1] -= tk
    powers[POW_KNEE_EXT] = -(tk - tkd - tkf) * dpsi
    powers[POW_DAMP] += -tkd * dpsi
    powers[POW_FRICTION] += -tkf * dpsi
    return Q, powers


@njit(cache=True)
def stance_knee_forces(y, C):
    """Extending torque [N m] at the yielding stance knee (its extensor: D for the inner pair, C for the
    outer, same law as the swing knee's) split into (muscle + passive spring, damper, dry friction)."""
    psi = y[Y_PSI_ST]
    dpsi = y[Y_DPSI_ST]
    p_st = y[8] if C[C_OUTER_STANCE] > 0.5 else y[9]
    t_ke = p_st * (C[C_KT0] + C[C_KTK] * psi) - (C[C_KP0] + C[C_KP] * psi)
    t_kd = C[C_KC] * dpsi
    t_kf = -dry_friction(C[C_FKNEE], dpsi, C[C_FVS])
    return t_ke, t_kd, t_kf


@njit(cache=True)
def q4_of(y):
    """(stance thigh, stance shank, swing thigh, swing shank) and their rates from the state."""
    q = np.empty(4)
    u = np.empty(4)
    q[0], q[1], q[2], q[3] = y[0], y[0] - y[Y_PSI_ST], y[1], y[2]
    u[0], u[1], u[2], u[3] = y[3], y[3] - y[Y_DPSI_ST], y[4], y[5]
    return q, u


@njit(cache=True)
def points(y, C, P):
    """stance_points layout (hip, swing knee, swing foot arc centre, stance arc centre: x, y) in either phase."""
    if C[C_YIELDING] > 0.5:
        q, u = q4_of(y)
        return stance4_points(q, C[C_X0], C[C_HST], P)[0:8]
    return stance_points(y[0:3], C[C_X0], C[C_HST], P)


@njit(cache=True)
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


@njit(cache=True)
def solve3(M, f):
    a, b, c = M[0, 0], M[0, 1], M[0, 2]
    d, e, ff = M[1, 0], M[1, 1], M[1, 2]
    g, h, i = M[2, 0], M[2, 1], M[2, 2]
    A = e * i - ff * h
    B = -(d * i - ff * g)
    Cc = d * h - e * g
    det = a * A + b * B + c * Cc
    x = np.empty(3)
    x[0] = (A * f[0] + (c * h - b * i) * f[1] + (b * ff - c * e) * f[2]) / det
    x[1] = (B * f[0] + (a * i - c * g) * f[1] + (c * d - a * ff) * f[2]) / det
    x[2] = (Cc * f[0] + (b * g - a * h) * f[1] + (a * e - b * d) * f[2]) / det
    return x


@njit(cache=True)
def accelerations(y, locked, P, C, need_free=False):
    """(q'' (3), free-knee q'' (3), powers (NPOW)). With the knee locked q3'' = q2''; the free solution is
    for the knee-unlock test."""
    if C[C_YIELDING] > 0.5:
        return accelerations4(y, locked, P, C, need_free)
    q = y[0:3]
    u = y[3:6]
    M = stance_mass(q, P)
    h = stance_forces(q, u, P)
    Q, power = joint_forces(y, C)
    f = h + Q
    free = np.zeros(4)
    if not (locked and not need_free):
        fs = solve3(M, f)
        free[0], free[1], free[2] = fs[0], fs[1], fs[2]
    if locked:
        m00 = M[0, 0]
        m01 = M[0, 1] + M[0, 2]
        m11 = M[1, 1] + 2.0 * M[1, 2] + M[2, 2]
        f0 = f[0]
        f1 = f[1] + f[2]
        det = m00 * m11 - m01 * m01
        a = np.zeros(4)
        a[0] = (m11 * f0 - m01 * f1) / det
        a[1] = (m00 * f1 - m01 * f0) / det
        a[2] = a[1]
        return a, free, power
    return free.copy(), free, power


@njit(cache=True)
def rhs(y, locked, P, C):
    dy = np.zeros(NY)
    a, free, power = accelerations(y, locked, P, C)
    dy[0] = y[3]
    dy[1] = y[4]
    dy[2] = y[5] if not locked else y[4]
    dy[3] = a[0]
    dy[4] = a[1]
    dy[5] = a[2]
    preg = C[C_PREG]
    tf = C[C_TAUF]
    tv = C[C_TAUV]
    co2 = 0.0
    for i in range(4):
        r = pressure_rate(y[6 + i], C[C_VA + i], preg, tf, tv)
        dy[6 + i] = r
        if r > 0.0:
            co2 += C[C_CO2A + i] * r
    dy[10] = co2
    tot = 0.0
    for i in range(NPOW):
        dy[Y_W + i] = power[i]
        tot += power[i]
    dy[Y_WORK] = tot
    if C[C_YIELDING] > 0.5:
        dy[Y_PSI_ST] = y[Y_DPSI_ST]
        dy[Y_DPSI_ST] = a[3]
    return dy


@njit(cache=True)
def stance_knee_hold(y, a, C, P):
    """(demand, supply) [N m] of the locked stance knee, given the state y and the accelerations a.

    demand = the extending torque the knee must transmit to stay straight = -M_k (generated
    ``stance_knee_moment``: > 0 flexes, which the hyperextension stop takes, so only -M_k > 0 is a
    demand on the muscle); supply = the extending torque available at full extension: the stance
    extensor group (D when the inner pair stands, C when the outer) at its current pressure, p T0, minus
    the passive flexion spring's preload kp0, plus the knee's dry (static) friction f_knee. The stop
    holds the knee for demand <= supply; beyond it the knee flexes (buckles)."""
    mk = stance_knee_moment(y[0:3], y[3:6], a, P)[0]
    p_st = y[8] if C[C_OUTER_STANCE] > 0.5 else y[9]
    supply = p_st * C[C_KT0] - C[C_KP0] + C[C_FKNEE]
    return -mk, supply


@njit(cache=True)
def events(y, locked, P, C, fx, fh):
    """Event function values (NEV): heel (gap), scuff (gap + tol), knee (flexion), unlock (free knee
    acceleration), fall (margin), stance-knee holding margin (supply - demand; 1.0 when buckling is off),
    stance-leg forward rate (-u1; crosses zero at the apex of a backward roll), normal force at the stance
    foot [N] (1.0 when the running check is off)."""
    pts = points(y, C, P)
    R = P[9]
    gap = pts[5] - R - floor_height(pts[4], fx, fh)
    yielding = C[C_YIELDING] > 0.5
    ev = np.empty(NEV)
    ev[0] = gap
    ev[1] = gap + C[C_SCUFF]
    ev[2] = y[1] - y[2]
    need_unlock = locked and C[C_FORCELOCK] < 0.5
    buckle = C[C_BUCKLE] > 0.5 and not yielding
    running = C[C_RUNNING] > 0.5 and not yielding  # (no generated 4-DOF ground reaction: off while yielding)
    if need_unlock or buckle or running:
        a, free, power = accelerations(y, locked, P, C, need_unlock)
    else:
        a = np.zeros(3)
        free = np.zeros(3)
    if need_unlock:
        ev[3] = free[1] - free[2]
    else:
        ev[3] = -1.0
    ev[4] = min(C[C_FALL] - abs(y[0]), C[C_PSIMAX] - (y[1] - y[2]))
    if yielding:
        ev[4] = min(ev[4], C[C_COLLAPSE] - y[Y_PSI_ST], pts[1] - C[C_HST] - C[C_HIPMIN])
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
        ev[7] = stance_contact_force(y[0:3], y[3:6], a, P)[1]
    else:
        ev[7] = 1.0
    return ev


@njit(cache=True)
def swing_foot_ahead(y, C, P):
    """Angle [rad] of the swing foot's arc centre in front of the stance foot's, seen from the hip."""
    pts = points(y, C, P)
    a_sw = math.atan2(pts[4] - pts[0], pts[1] - pts[5])
    a_st = math.atan2(pts[6] - pts[0], pts[1] - pts[7])
    return a_sw - a_st


@njit(cache=True)
def dopri_step(y, h, locked, P, C):
    """One Dormand-Prince 5(4) step; returns (y5, err_vector)."""
    k1 = rhs(y, locked, P, C)
    k2 = rhs(y + h * (0.2 * k1), locked, P, C)
    k3 = rhs(y + h * (3.0 / 40.0 * k1 + 9.0 / 40.0 * k2), locked, P, C)
    k4 = rhs(y + h * (44.0 / 45.0 * k1 - 56.0 / 15.0 * k2 + 32.0 / 9.0 * k3), locked, P, C)
    k5 = rhs(y + h * (19372.0 / 6561.0 * k1 - 25360.0 / 2187.0 * k2 + 64448.0 / 6561.0 * k3
                      - 212.0 / 729.0 * k4), locked, P, C)
    k6 = rhs(y + h * (9017.0 / 3168.0 * k1 - 355.0 / 33.0 * k2 + 46732.0 / 5247.0 * k3
                      + 49.0 / 176.0 * k4 - 5103.0 / 18656.0 * k5), locked, P, C)
    y5 = y + h * (35.0 / 384.0 * k1 + 500.0 / 1113.0 * k3 + 125.0 / 192.0 * k4
                  - 2187.0 / 6784.0 * k5 + 11.0 / 84.0 * k6)
    k7 = rhs(y5, locked, P, C)
    err = h * ((35.0 / 384.0 - 5179.0 / 57600.0) * k1 + (500.0 / 1113.0 - 7571.0 / 16695.0) * k3
               + (125.0 / 192.0 - 393.0 / 640.0) * k4 + (-2187.0 / 6784.0 + 92097.0 / 339200.0) * k5
               + (11.0 / 84.0 - 187.0 / 2100.0) * k6 - 1.0 / 40.0 * k7)
    return y5, err


@njit(cache=True)
def _active(k, e0, e1):
    """Does event k cross in its direction between values e0 and e1?"""
    if k == 3:  # unlock: upward crossing
        return e0 < 0.0 and e1 >= 0.0
    return e0 > 0.0 and e1 <= 0.0


@njit(cache=True)
def _locate(y, h, k, e0k, e1k, locked, P, C, fx, fh):
    """Illinois root finding of event k on [0, h] from state y; returns the step s to the event."""
    a, b = 0.0, h
    fa, fb = e0k, e1k
    side = 0
    s = b
    for _ in range(100):
        s = (a * fb - b * fa) / (fb - fa)
        if not (s > a and s < b):
            s = 0.5 * (a + b)
        ys, _e = dopri_step(y, s, locked, P, C)
        fs = events(ys, locked, P, C, fx, fh)[k]
        if k == 3:
            fs = -fs  # make it a downward crossing
        if (fs <= 0.0):
            b, fb = s, fs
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
    return b


@njit(cache=True)
def integrate(t0, y0, t_end, locked, P, C, fx, fh, rtol, atol, h_max, h0):
    """Integrate from (t0, y0) until t_end or the first event.

    Returns (t, y, code, h_last, nsteps). At an event, (t, y) is the state exactly at the event, before
    any impact map."""
    t = t0
    y = y0.copy()
    h = h0 if h0 > 0.0 else 1e-3
    e0 = events(y, locked, P, C, fx, fh)
    if e0[5] < 0.0 and C[C_YIELDING] < 0.5:
        # already beyond what the stance extensor holds (just after an impact or a valve switch)
        return t, y, EV_BUCKLE, h, 0
    if e0[7] <= 0.0:
        return t, y, EV_RUNNING, h, 0  # no compressive contact from the start (e.g. just after an impact)
    scuff_on = C[C_SCUFF] >= 0.0
    nsteps = 0
    while t < t_end:
        if h > h_max:
            h = h_max
        last = False
        if t + h >= t_end:
            h = t_end - t
            last = True
        y1, err = dopri_step(y, h, locked, P, C)
        en = 0.0
        for i in range(12):  # the ledger entries 12.. are integrals of the work: they do not set the step
            sc = atol + rtol * max(abs(y[i]), abs(y1[i]))
            if i >= 6 and i <= 9:
                sc = 1e-3 + rtol * max(abs(y[i]), abs(y1[i]))  # pressures in Pa: 1 mPa absolute
            if i == 10:
                sc = 1e-12 + rtol * max(abs(y[i]), abs(y1[i]))
            en += (err[i] / sc) ** 2
        for i in (Y_PSI_ST, Y_DPSI_ST):  # the yielding stance knee (zero, error-free, while it is locked)
            en += (err[i] / (atol + rtol * max(abs(y[i]), abs(y1[i])))) ** 2
        en = math.sqrt(en / 14.0)
        if en > 1.0 or not np.isfinite(en):
            fac = 0.9 * en ** (-0.2) if np.isfinite(en) else 0.2
            h *= max(0.2, fac)
            continue
        nsteps += 1
        e1 = events(y1, locked, P, C, fx, fh)
        # find the earliest valid event in this step
        best_s = 2.0 * h
        best_k = -1
        best_ahead = False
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
                s = _locate(y, h, k, e0k, e1k, locked, P, C, fx, fh)
                if s < best_s:
                    # validity of floor contacts: heel strike needs the swing thigh in front
                    ys, _e = dopri_step(y, s, locked, P, C)
                    ahead = swing_foot_ahead(ys, C, P) >= C[C_PHIMIN]
                    if k == 0 and not ahead:
                        # touching the floor behind/beside the stance foot (mid-swing): tolerated as a brush
                        # up to the scuff tolerance (event 1); in front it is a landing (heel strike, or a
                        # bent-knee landing that the Python layer resolves)
                        continue
                    best_s = s
                    best_k = k
                    best_ahead = ahead
        if best_k >= 0:
            ys, _e = dopri_step(y, best_s, locked, P, C)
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
            return t + best_s, ys, code, h, nsteps
        t = t_end if last else t + h
        y = y1
        e0 = e1
        fac = 0.9 * en ** (-0.2) if en > 1e-10 else 5.0
        h *= min(5.0, max(0.2, fac))
    return t, y, EV_NONE, h, nsteps
