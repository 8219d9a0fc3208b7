"""The simplest walking model (Garcia et al. 1998) with the hip spring of Wisse et al. 2005.

All quantities are dimensionless: lengths in leg lengths l, time in sqrt(l/g), the hip mass M = 1,
the foot mass m -> 0 (paper Section II-A). The hip stiffness k and damping c are scaled with the foot
mass m (paper, below eq. (10)).

Coordinates and the sign convention
-----------------------------------
``theta`` is the stance-leg angle from the slope normal, ``phi`` the angle between stance leg and swing
leg, exactly as in eqs. (1)-(2) as printed. A step starts with ``theta > 0`` (stance foot in front of the
hip), ``theta_dot < 0`` and ``phi = 2 theta``; it ends at heel strike ``phi = 2 theta`` with ``theta < 0``.
The swing foot is therefore *in front of* the stance foot when ``phi < 0``.

**Setpoint convention (see DESIGN.md, "Sign convention trap").** ``phi_sp`` is always given as in the
paper: a positive number meaning "``phi_sp`` rad in front of the stance leg" (paper: 0.3). In the model
coordinates that is ``phi = -phi_sp``, so the hip torque of eq. (10) is implemented as

    T = -k (phi - (-phi_sp)) - c phi_dot = -k (phi + phi_sp) - c phi_dot.

Per step (stance/swing coordinates) the setpoint is constant; in a body-fixed frame (leg A / leg B) it
alternates between +phi_sp and -phi_sp at every heel strike, which is the setpoint shift the paper notes
below eq. (11) and what Mike's valves do (Section IV-B). A setpoint of +0.3 in model coordinates would pull
the swing leg backwards and the basin collapses (tested in ``test/test_simplest_basin.py``).

Equations
---------
- eq. (1)/(9): theta_dd = sin(theta - gamma);
  phi_dd = sin(phi) (theta_d^2 - cos(theta - gamma)) + sin(theta - gamma) + T
- eq. (10): T = -k (phi - phi_sp_model) - c phi_d, eq. (11): c = 2 sqrt(k) by default (critical damping)
- eq. (2): heel strike, then leg switch: theta+ = -theta-, theta_d+ = cos(2 theta) theta_d-,
  phi+ = 2 theta+, phi_d+ = cos(2 theta)(1 - cos(2 theta)) theta_d-
- eq. (7): vertical contact force f_v = -cos(theta) (theta_d^2 - cos(theta - gamma))

Circular feet (``foot_radius`` R > 0, leg lengths)
-------------------------------------------------
Each leg ends in an arc of radius R centred 1 - R from the hip (McGeer 1990, IJRR 9(2); Mike's feet),
rolling without slip: the contact point moves by R theta. Derived with sympy in
``tools/derive_simplest_round_feet.py`` (Lagrange with foot masses m, then m / M -> 0 with T scaled by
m; its ``--check`` compares these kernels with the derivation). With rho = 1 - R and
d^2 = R^2 + rho^2 + 2 R rho cos(theta) (contact point to hip):

- theta_dd = (R rho sin(theta) theta_d^2 - sin(gamma) (R + rho cos(theta)) + rho cos(gamma) sin(theta)) / d^2
- phi_dd = theta_dd (1 - R cos(theta - phi) - rho cos(phi)) + sin(theta - phi - gamma) + rho theta_d^2 sin(phi) + T
- contact force N = cos(gamma) - rho (sin(theta) theta_dd + cos(theta) theta_d^2)
- heel strike still at phi = 2 theta (the swing arc's centre as high as the stance arc's); impact
  (angular momentum about the new contact point, and of the old stance leg about the hip):
  theta_d+ = theta_d- (R^2 + 2 R rho c + rho^2 cos 2theta) / (R^2 + 2 R rho c + rho^2), c = cos(theta-),
  phi_d+ = theta_d+ (1 - R c - rho cos 2theta) - theta_d- R (1 - c).

At R = 0 every kernel runs the point-foot expressions above, unchanged (same floating-point operations:
the basin label for label and the step map bit for bit, ``test/test_simplest_round_feet.py``).
``SimplestWalker`` (the simulator's per-step object) has point feet only.

Heel strike and failure classification of one step
--------------------------------------------------
The swing-foot height above the slope is ``2 sin((phi - 2 theta)/2) sin(phi/2)``; it is zero at
``phi = 0`` (legs parallel: the scuffing through-pass of Section II-A, ignored) and at ``phi = 2 theta``.
Heel strike is the instant the swing foot, in front (``phi < 0``), comes down to the slope: an upward
zero crossing of ``g = phi - 2 theta`` with ``phi < 0``. That rejects the scuffing crossing near
``theta = 0`` (a downward crossing, or one with ``phi >= 0``) without any angle threshold.

Outcome of a step started at (theta, theta_dot):

- ``RUNNING`` if f_v (eq. (7)) < 0 at the start (beyond Line (2), eq. (8)), or if it was negative at any
  accepted integration step before the heel strike that ends the step;
- ``BACKWARD`` if theta_dot >= 0 before heel strike (the hip does not pass over the stance foot; with
  theta_dd = sin(theta - gamma) this only happens with theta > gamma and is irreversible), or if the step
  takes longer than ``t_max`` (stalled at the apex). Since the stance equation does not involve phi, its
  energy theta_d^2/2 + cos(theta - gamma) is conserved and a start below the apex energy 1 is classified
  at once, without integrating (the exact, slope-corrected version of Line (1), eq. (6));
- ``FORWARD`` if the hip reaches the floor (theta <= -pi/2) without a heel strike (the swing leg did not
  get in front in time). A forward fall always makes f_v negative on the way down (at cos(theta) ~ 2/3),
  so that loss of contact does not turn a forward fall into "running"; this is what keeps Fig. 4's large
  F area;
- ``WALK`` otherwise, with the post-impact state of the next step.

Integrator
----------
Dormand-Prince 5(4) with FSAL and adaptive steps, compiled with numba. The heel-strike instant is
bracketed with the cubic Hermite interpolant of g over the accepted step and then refined by Newton's
method on g evaluated with genuine RK steps from the start of that step, so |g| at the event is at the
level of round-off. The running check (eq. (7)) is evaluated at every accepted step and at the event.

Per-step API for a simulator (issue 5): :class:`SimplestWalker`
---------------------------------------------------------------
``SimplestWalker(gamma, k, phi_sp, c)`` holds the full state (theta, theta_dot, phi, phi_dot), the time,
which leg (0 = "A", 1 = "B") is the stance leg and the hip-spring setpoint side, and
``advance(dt)`` integrates for at most ``dt`` and stops early at an event. ``set_setpoint_side(s)`` selects
the side from outside (the valve commands): ``s = +1`` pulls leg B ``phi_sp`` in front of leg A, ``s = -1``
pulls leg A in front of leg B, ``s = 0`` switches the spring and damper off (passive). With
``auto_setpoint=True`` the walker itself puts the new swing leg's setpoint in front at every heel strike
(the paper's model). ``advance`` returns a :class:`WalkerEvent` (``kind`` one of ``"none"``,
``"heel_strike"``, ``"fall_forward"``, ``"fall_backward"``, ``"running"``); after a fall the walker stays
fallen until :meth:`SimplestWalker.reset`. ``leg_angles()`` gives the absolute angles of legs A and B and
``state()`` a plain-dict snapshot (time, state, stance leg, setpoint side, contact force, steps, fallen). For the walker, ``"running"`` is reported the moment f_v < 0,
because the model is no longer valid once the stance foot lifts off.
"""

import math
from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from mike_ros.errors import UserError

# step outcome codes (also the sink-cell indices of the cell mapping)
WALK = 0
FORWARD = 1
BACKWARD = 2
RUNNING = 3
OUTCOME_NAMES = {WALK: "walk", FORWARD: "forward", BACKWARD: "backward", RUNNING: "running"}

# codes of the low-level integrator
_EV_NONE = 0       # reached the end of the time span
_EV_HEEL = 1       # heel strike (state is pre-impact)
_EV_FORWARD = 2    # theta <= -pi/2
_EV_BACKWARD = 3   # theta_dot >= 0
_EV_RUNNING = 4    # f_v < 0 (only when asked to stop on it)

HALF_PI = 0.5 * math.pi

# Dormand-Prince 5(4) coefficients (Dormand & Prince 1980)
_C2, _C3, _C4, _C5 = 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0
_A21 = 1.0 / 5.0
_A31, _A32 = 3.0 / 40.0, 9.0 / 40.0
_A41, _A42, _A43 = 44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0
_A51, _A52, _A53, _A54 = 19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0
_A61, _A62, _A63, _A64, _A65 = 9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0, -5103.0 / 18656.0
_B1, _B3, _B4, _B5, _B6 = 35.0 / 384.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0
_E1, _E3, _E4, _E5, _E6, _E7 = (71.0 / 57600.0, -71.0 / 16695.0, 71.0 / 1920.0, -17253.0 / 339200.0,
                                22.0 / 525.0, -1.0 / 40.0)


def default_damping(k):
    """Critical damping c = 2 sqrt(k), eq. (11)."""
    return 2.0 * math.sqrt(k)


@dataclass(frozen=True)
class SimplestParams:
    """Parameters of the simplest walker (dimensionless, Section II-A and III-C).

    gamma: slope (rad); k: hip stiffness (eq. (10), scaled with foot mass); phi_sp: setpoint, positive =
    in front of the stance leg (paper convention, see module docstring); c: hip damping (None -> eq. (11));
    foot_radius: radius R of circular feet in leg lengths (0 = the paper's point feet; 0 <= R < 1).
    """

    gamma: float = 0.004
    k: float = 0.0
    phi_sp: float = 0.3
    c: float = None
    foot_radius: float = 0.0

    def __post_init__(self):
        if not (isinstance(self.gamma, (int, float)) and math.isfinite(self.gamma)) or self.gamma <= 0:
            raise UserError(f"gamma must be a positive slope in rad (got {self.gamma}); e.g. --gamma 0.004")
        if self.gamma >= 0.5:
            raise UserError(f"gamma={self.gamma} rad is far beyond any walking slope (< 0.02); give a small slope")
        if not math.isfinite(self.k) or self.k < 0:
            raise UserError(f"hip stiffness k must be >= 0 (got {self.k}); k = 0 is the passive walker")
        if not math.isfinite(self.phi_sp) or abs(self.phi_sp) >= 1.5:
            raise UserError(f"phi_sp must be an angle in rad with |phi_sp| < 1.5 (got {self.phi_sp}); paper: 0.3")
        if not (isinstance(self.foot_radius, (int, float)) and math.isfinite(self.foot_radius)
                and 0.0 <= self.foot_radius < 1.0):
            raise UserError(f"foot radius must be in [0, 1) leg lengths (got {self.foot_radius}); 0 = point feet")
        if self.c is not None and (not math.isfinite(self.c) or self.c < 0):
            raise UserError(f"hip damping c must be >= 0 (got {self.c}); omit it for critical damping 2 sqrt(k)")

    @property
    def damping(self):
        """c of eq. (10); eq. (11) c = 2 sqrt(k) unless given."""
        return default_damping(self.k) if self.c is None else float(self.c)

    @property
    def phi_sp_model(self):
        """The setpoint in model coordinates: 'in front' is negative phi (DESIGN.md sign trap)."""
        return -float(self.phi_sp)


# ----------------------------------------------------------------------------------------------------
# compiled core
# ----------------------------------------------------------------------------------------------------

@njit(cache=True, fastmath=False)
def _rhs(y, gamma, k, c, phsp, R, out):
    """Eqs. (1), (9), (10): y = (theta, theta_dot, phi, phi_dot); phsp in model coordinates.

    ``R`` > 0: circular feet of radius R (leg lengths), derived in tools/derive_simplest_round_feet.py
    (rolling stance foot, foot masses -> 0; see the module docstring). R = 0 runs the paper's equations
    unchanged (the very same floating-point operations as before feet had a radius)."""
    if R == 0.0:
        s = math.sin(y[0] - gamma)
        out[0] = y[1]
        out[1] = s
        out[2] = y[3]
        out[3] = math.sin(y[2]) * (y[1] * y[1] - math.cos(y[0] - gamma)) + s - k * (y[2] - phsp) - c * y[3]
        return
    rho = 1.0 - R
    st, ct = math.sin(y[0]), math.cos(y[0])
    d2 = R * R + rho * rho + 2.0 * R * rho * ct  # squared distance contact point - hip
    thdd = (R * rho * st * y[1] * y[1] - math.sin(gamma) * (R + rho * ct) + rho * math.cos(gamma) * st) / d2
    out[0] = y[1]
    out[1] = thdd
    out[2] = y[3]
    out[3] = (thdd * (1.0 - R * math.cos(y[0] - y[2]) - rho * math.cos(y[2])) + math.sin(y[0] - y[2] - gamma)
              + rho * y[1] * y[1] * math.sin(y[2]) - k * (y[2] - phsp) - c * y[3])


@njit(cache=True, fastmath=False)
def contact_force(theta, theta_dot, gamma):
    """Scaled vertical contact force of the stance foot, eq. (7)."""
    return -math.cos(theta) * (theta_dot * theta_dot - math.cos(theta - gamma))


@njit(cache=True, fastmath=False)
def contact_force_r(theta, theta_dot, gamma, R):
    """Contact force normal to the slope (scaled by M g) with feet of radius R: cos gamma + y_hip'';
    eq. (7) at R = 0."""
    if R == 0.0:
        return contact_force(theta, theta_dot, gamma)
    rho = 1.0 - R
    st, ct = math.sin(theta), math.cos(theta)
    d2 = R * R + rho * rho + 2.0 * R * rho * ct
    thdd = (R * rho * st * theta_dot * theta_dot - math.sin(gamma) * (R + rho * ct) + rho * math.cos(gamma) * st) / d2
    return math.cos(gamma) - rho * (st * thdd + ct * theta_dot * theta_dot)


@njit(cache=True, fastmath=False)
def impact_r(theta_m, theta_dot_m, R):
    """Heel strike with feet of radius R and the leg switch: pre-impact (theta, theta_dot) at phi = 2 theta
    -> (theta+, theta_dot+, phi_dot+). Angular momentum about the new contact point (hip mass) and of the
    old stance leg about the hip are conserved; eq. (2) at R = 0."""
    c2 = math.cos(2.0 * theta_m)
    if R == 0.0:
        return -theta_m, c2 * theta_dot_m, c2 * (1.0 - c2) * theta_dot_m
    rho = 1.0 - R
    ct = math.cos(theta_m)
    base = R * R + 2.0 * R * rho * ct
    thd_p = theta_dot_m * (base + rho * rho * c2) / (base + rho * rho)
    phd_p = thd_p * (1.0 - R * ct - rho * c2) - theta_dot_m * R * (1.0 - ct)
    return -theta_m, thd_p, phd_p


@njit(cache=True, fastmath=False)
def _dp_step(y, h, gamma, k, c, phsp, R, K, ynew, ytmp):
    """One Dormand-Prince step from y (K[0] = f(y) must hold). Writes ynew and K[1..6] (K[6] = f(ynew))
    and returns the RMS-free raw error vector into K[7]."""
    for i in range(4):
        ytmp[i] = y[i] + h * _A21 * K[0, i]
    _rhs(ytmp, gamma, k, c, phsp, R, K[1])
    for i in range(4):
        ytmp[i] = y[i] + h * (_A31 * K[0, i] + _A32 * K[1, i])
    _rhs(ytmp, gamma, k, c, phsp, R, K[2])
    for i in range(4):
        ytmp[i] = y[i] + h * (_A41 * K[0, i] + _A42 * K[1, i] + _A43 * K[2, i])
    _rhs(ytmp, gamma, k, c, phsp, R, K[3])
    for i in range(4):
        ytmp[i] = y[i] + h * (_A51 * K[0, i] + _A52 * K[1, i] + _A53 * K[2, i] + _A54 * K[3, i])
    _rhs(ytmp, gamma, k, c, phsp, R, K[4])
    for i in range(4):
        ytmp[i] = y[i] + h * (_A61 * K[0, i] + _A62 * K[1, i] + _A63 * K[2, i] + _A64 * K[3, i]
                              + _A65 * K[4, i])
    _rhs(ytmp, gamma, k, c, phsp, R, K[5])
    for i in range(4):
        ynew[i] = y[i] + h * (_B1 * K[0, i] + _B3 * K[2, i] + _B4 * K[3, i] + _B5 * K[4, i] + _B6 * K[5, i])
    _rhs(ynew, gamma, k, c, phsp, R, K[6])
    for i in range(4):
        K[7, i] = h * (_E1 * K[0, i] + _E3 * K[2, i] + _E4 * K[3, i] + _E5 * K[4, i] + _E6 * K[5, i]
                       + _E7 * K[6, i])


@njit(cache=True, fastmath=False)
def _hermite_g(u, g0, d0, g1, d1):
    u2 = u * u
    u3 = u2 * u
    return (2 * u3 - 3 * u2 + 1) * g0 + (u3 - 2 * u2 + u) * d0 + (-2 * u3 + 3 * u2) * g1 + (u3 - u2) * d1


@njit(cache=True, fastmath=False)
def _first_upward_bracket(g0, d0, g1, d1):
    """First upward zero crossing of the Hermite cubic of g on [0, 1]: returns (lo, hi) with
    p(lo) < 0 <= p(hi), or (-1, -1) if there is none. Catches a brief dip below zero inside one step."""
    a = 2 * g0 + d0 - 2 * g1 + d1
    b = -3 * g0 - 2 * d0 + 3 * g1 - d1
    # critical points of p(u) = a u^3 + b u^2 + d0 u + g0: 3a u^2 + 2b u + d0 = 0
    us = np.empty(4)
    m = 0
    us[m] = 0.0
    m += 1
    if abs(a) > 1e-300:
        disc = b * b - 3 * a * d0
        if disc >= 0:
            r = math.sqrt(disc)
            u1 = (-b - r) / (3 * a)
            u2 = (-b + r) / (3 * a)
            if u1 > u2:
                u1, u2 = u2, u1
            if 0.0 < u1 < 1.0:
                us[m] = u1
                m += 1
            if 0.0 < u2 < 1.0:
                us[m] = u2
                m += 1
    elif abs(b) > 1e-300:
        u1 = -d0 / (2 * b)
        if 0.0 < u1 < 1.0:
            us[m] = u1
            m += 1
    us[m] = 1.0
    m += 1
    for q in range(m - 1):
        pl = _hermite_g(us[q], g0, d0, g1, d1)
        ph = _hermite_g(us[q + 1], g0, d0, g1, d1)
        if q == 0:
            pl = g0
        if q == m - 2:
            ph = g1
        if pl < 0.0 and ph >= 0.0:
            return us[q], us[q + 1]
    return -1.0, -1.0


@njit(cache=True, fastmath=False)
def _locate_heel_strike(y, h, gamma, k, c, phsp, R, K, ynew, ytmp, yev, lo, hi):
    """Heel strike inside the accepted step [0, h] from y to ynew: returns s in (0, h], yev = state.

    Bracket with the cubic Hermite interpolant of g = phi - 2 theta, then Newton on g of true RK steps
    of length s from y (K[0] = f(y) is kept; K[1..7] are overwritten)."""
    g0 = y[2] - 2.0 * y[0]
    g1 = ynew[2] - 2.0 * ynew[0]
    d0 = h * (y[3] - 2.0 * y[1])
    d1 = h * (ynew[3] - 2.0 * ynew[1])
    # Hermite cubic on u in [lo, hi] (p(lo) < 0 <= p(hi)); bisection on the sign change
    for _ in range(60):
        u = 0.5 * (lo + hi)
        gu = _hermite_g(u, g0, d0, g1, d1)
        if gu < 0.0:
            lo = u
        else:
            hi = u
        if hi - lo < 1e-14:
            break
    s = 0.5 * (lo + hi) * h
    # Newton on the integrated trajectory
    kf = np.empty(4)
    for i in range(4):
        kf[i] = K[0, i]
    for _ in range(8):
        for i in range(4):
            K[0, i] = kf[i]
        _dp_step(y, s, gamma, k, c, phsp, R, K, yev, ytmp)
        g = yev[2] - 2.0 * yev[0]
        dg = yev[3] - 2.0 * yev[1]
        if dg == 0.0:
            break
        ds = g / dg
        s_new = s - ds
        if s_new <= 0.0:
            s_new = 0.5 * s
        if s_new > 1.5 * h:
            s_new = 1.5 * h
        done = abs(ds) <= 4e-16 * max(1.0, abs(s))
        s = s_new
        if done:
            break
    for i in range(4):
        K[0, i] = kf[i]
    _dp_step(y, s, gamma, k, c, phsp, R, K, yev, ytmp)
    return s


@njit(cache=True, fastmath=False)
def _integrate(y, t0, t_end, h, gamma, k, c, phsp, R, rtol, atol, stop_on_running, K, ynew, ytmp, yev):
    """Integrate y (in place) from t0 up to t_end or the first event.

    Returns (code, t, h_next, ran): code one of _EV_*; on _EV_HEEL, y is the pre-impact state at the
    located heel strike; ``ran`` is True if f_v < 0 was seen at an accepted step (or at the event)."""
    t = t0
    ran = False
    _rhs(y, gamma, k, c, phsp, R, K[0])
    if h <= 0.0:
        h = 0.05
    n_reject = 0
    while t < t_end:
        if t + h > t_end:
            h = t_end - t
            if h <= 1e-15:
                break
        _dp_step(y, h, gamma, k, c, phsp, R, K, ynew, ytmp)
        err = 0.0
        for i in range(4):
            sc = atol + rtol * max(abs(y[i]), abs(ynew[i]))
            e = K[7, i] / sc
            err += e * e
        err = math.sqrt(0.25 * err)
        if not (err <= 1.0):  # also catches NaN
            if err != err:
                fac = 0.1
            else:
                fac = max(0.1, 0.9 * err ** -0.2)
            h *= fac
            n_reject += 1
            if h < 1e-12:
                return _EV_BACKWARD, t, h, ran  # cannot integrate: treat as stalled
            continue
        # accepted step: events in time order
        g0 = y[2] - 2.0 * y[0]
        g1 = ynew[2] - 2.0 * ynew[0]
        fsal = True
        if ynew[2] < 0.0 or y[2] < 0.0:
            d0 = h * (y[3] - 2.0 * y[1])
            d1 = h * (ynew[3] - 2.0 * ynew[1])
            if g0 < 0.0 and g1 >= 0.0:
                ulo, uhi = 0.0, 1.0
            elif abs(g0) + abs(g1) < abs(d0) + abs(d1):  # g near zero: look for a dip inside the step
                ulo, uhi = _first_upward_bracket(g0, d0, g1, d1)
            else:
                ulo, uhi = -1.0, -1.0
        else:
            ulo, uhi = -1.0, -1.0
        if ulo >= 0.0:
            s = _locate_heel_strike(y, h, gamma, k, c, phsp, R, K, ynew, ytmp, yev, ulo, uhi)
            # swing foot in front (phi < 0), coming down (g increasing): heel strike
            if yev[2] < 0.0 and abs(yev[2] - 2.0 * yev[0]) < 1e-9 and yev[3] - 2.0 * yev[1] >= 0.0:
                for i in range(4):
                    y[i] = yev[i]
                t += s
                if contact_force_r(y[0], y[1], gamma, R) < 0.0:
                    ran = True
                return _EV_HEEL, t, h, ran
            fsal = False  # the swing foot emerging behind (end of scuffing): not a heel strike
        t += h
        for i in range(4):
            y[i] = ynew[i]
        if fsal:
            for i in range(4):
                K[0, i] = K[6, i]
        else:
            _rhs(y, gamma, k, c, phsp, R, K[0])
        if contact_force_r(y[0], y[1], gamma, R) < 0.0:
            ran = True
            if stop_on_running:
                return _EV_RUNNING, t, h, ran
        if y[1] >= 0.0:
            return _EV_BACKWARD, t, h, ran
        if y[0] <= -HALF_PI:
            return _EV_FORWARD, t, h, ran
        fac = 5.0 if err == 0.0 else min(5.0, max(0.2, 0.9 * err ** -0.2))
        h *= fac
    return _EV_NONE, t, h, ran


@njit(cache=True, fastmath=False)
def _step_one(theta, theta_dot, gamma, k, c, phsp, R, rtol, atol, t_max, K, y, ynew, ytmp, yev):
    """Step map S (eq. (3)) of one initial condition; returns (outcome, theta+, theta_dot+, step_time).
    ``R``: foot radius (0: the paper's point feet, unchanged)."""
    if theta_dot >= 0.0:
        return BACKWARD, theta, theta_dot, 0.0
    if R != 0.0:
        return _step_one_round(theta, theta_dot, gamma, k, c, phsp, R, rtol, atol, t_max, K, y, ynew, ytmp, yev)
    if contact_force(theta, theta_dot, gamma) < 0.0:
        return RUNNING, theta, theta_dot, 0.0
    # The stance equation theta_dd = sin(theta - gamma) (eq. (1)) does not depend on phi, so its energy
    # theta_d^2 / 2 + cos(theta - gamma) is conserved: below the apex energy 1 the hip cannot pass theta = gamma
    # (the exact form of eq. (5)/(6) on a slope) and no heel strike (which needs theta < 0) can happen.
    if theta > gamma and 0.5 * theta_dot * theta_dot + math.cos(theta - gamma) < 1.0:
        return BACKWARD, theta, theta_dot, 0.0
    c2 = math.cos(2.0 * theta)
    y[0] = theta
    y[1] = theta_dot
    y[2] = 2.0 * theta
    y[3] = (1.0 - c2) * theta_dot  # eq. (2): phi_dot+ = (1 - cos 2 theta) theta_dot+
    code, t, h, ran = _integrate(y, 0.0, t_max, 0.05, gamma, k, c, phsp, 0.0, rtol, atol, False, K, ynew, ytmp,
                                 yev)
    if code == _EV_HEEL:
        if ran:
            return RUNNING, y[0], y[1], t
        th_m = y[0]
        # eq. (2) and the leg switch
        return WALK, -th_m, math.cos(2.0 * th_m) * y[1], t
    if code == _EV_FORWARD:
        return FORWARD, y[0], y[1], t
    return BACKWARD, y[0], y[1], t


@njit(cache=True, fastmath=False)
def _step_one_round(theta, theta_dot, gamma, k, c, phsp, R, rtol, atol, t_max, K, y, ynew, ytmp, yev):
    """:func:`_step_one` with feet of radius R > 0 (theta_dot < 0 checked by the caller).

    The section state (theta, theta_dot) is taken just after a heel strike, as for point feet: the swing
    rate follows from the impact map (:func:`impact_r`) of the pre-impact state that gives it, whose
    theta_dot- = theta_dot D1 / D2. Where D2 < 0 (theta beyond ~pi/4) no forward step ends in that state;
    the same formula still defines the start, continuous with the point-foot convention phi_dot+ =
    (1 - cos 2 theta) theta_dot+ as R -> 0; D2 = 0 exactly (theta_dot- infinite) counts as backward."""
    if contact_force_r(theta, theta_dot, gamma, R) < 0.0:
        return RUNNING, theta, theta_dot, 0.0
    rho = 1.0 - R
    ct = math.cos(theta)
    c2 = math.cos(2.0 * theta)
    base = R * R + 2.0 * R * rho * ct
    d2 = base + rho * rho * c2
    if d2 == 0.0:
        return BACKWARD, theta, theta_dot, 0.0
    thd_m = theta_dot * (base + rho * rho) / d2
    y[0] = theta
    y[1] = theta_dot
    y[2] = 2.0 * theta
    y[3] = theta_dot * (1.0 - R * ct - rho * c2) - thd_m * R * (1.0 - ct)
    code, t, h, ran = _integrate(y, 0.0, t_max, 0.05, gamma, k, c, phsp, R, rtol, atol, False, K, ynew, ytmp, yev)
    if code == _EV_HEEL:
        if ran:
            return RUNNING, y[0], y[1], t
        th_p, thd_p, _ = impact_r(y[0], y[1], R)
        return WALK, th_p, thd_p, t
    if code == _EV_FORWARD:
        return FORWARD, y[0], y[1], t
    return BACKWARD, y[0], y[1], t


@njit(cache=True, fastmath=False)
def step_map_scalar(theta, theta_dot, gamma, k, c, phsp, rtol, atol, t_max, R):
    """Compiled scalar step map; see :func:`mike_ros.analysis.stepmap.step_map`."""
    K = np.empty((8, 4))
    y = np.empty(4)
    ynew = np.empty(4)
    ytmp = np.empty(4)
    yev = np.empty(4)
    return _step_one(theta, theta_dot, gamma, k, c, phsp, R, rtol, atol, t_max, K, y, ynew, ytmp, yev)


@njit(cache=True, parallel=True, fastmath=False)
def step_map_batch_kernel(theta, theta_dot, gamma, k, c, phsp, rtol, atol, t_max, R,
                          out_code, out_theta, out_theta_dot, out_time):
    """Batched step map over many initial conditions, parallel (prange) over interleaved groups of cells.

    prange splits its range statically between the threads; cells are assigned with a stride so that each
    group samples the whole window (cheap failures and expensive steps lie in different parts of it)."""
    n = theta.size
    nch = min(n, 4096)
    for ch in prange(nch):
        K = np.empty((8, 4))
        y = np.empty(4)
        ynew = np.empty(4)
        ytmp = np.empty(4)
        yev = np.empty(4)
        for i in range(ch, n, nch):
            code, th1, thd1, t = _step_one(theta[i], theta_dot[i], gamma, k, c, phsp, R, rtol, atol, t_max,
                                           K, y, ynew, ytmp, yev)
            out_code[i] = code
            out_theta[i] = th1
            out_theta_dot[i] = thd1
            out_time[i] = t


@njit(cache=True, parallel=True, fastmath=False)
def iterate_batch_kernel(theta, theta_dot, n_iter, gamma, k, c, phsp, rtol, atol, t_max, R, alive, hist_th, hist_thd):
    """Iterate S n_iter times from each start (prange over starts); keep the last hist_th.shape[0] iterates.

    S is a deterministic function of (theta, theta_dot): once an iterate equals, bit for bit, the one p <= 16
    iterations before it, every later iterate repeats that cycle, so the rest is copied instead of computed
    (issue 13: the basin's attractor refinement, which iterates 400 times, converges in far fewer); the
    output is the same as iterating all n_iter times."""
    n = theta.size
    n_keep = hist_th.shape[0]
    P = 17  # ring of the last iterates (periods up to 16)
    for i in prange(n):
        K = np.empty((8, 4))
        y = np.empty(4)
        ynew = np.empty(4)
        ytmp = np.empty(4)
        yev = np.empty(4)
        ring_th = np.empty(P)
        ring_thd = np.empty(P)
        th = theta[i]
        thd = theta_dot[i]
        ok = True
        for it in range(n_iter):
            code, th1, thd1, t = _step_one(th, thd, gamma, k, c, phsp, R, rtol, atol, t_max, K, y, ynew, ytmp, yev)
            if code != WALK:
                ok = False
                break
            th = th1
            thd = thd1
            q = it - (n_iter - n_keep)
            if q >= 0:
                hist_th[q, i] = th
                hist_thd[q, i] = thd
            period = 0
            for p in range(1, P):
                if it - p < 0:
                    break
                if ring_th[(it - p) % P] == th and ring_thd[(it - p) % P] == thd:
                    period = p
                    break
            ring_th[it % P] = th
            ring_thd[it % P] = thd
            if period > 0:  # iterate it + m equals iterate it - p + (m mod p)
                for j in range(it + 1, n_iter):
                    src = it - period + (j - it) % period
                    q = j - (n_iter - n_keep)
                    if q >= 0:
                        hist_th[q, i] = ring_th[src % P]
                        hist_thd[q, i] = ring_thd[src % P]
                break
        alive[i] = ok


@njit(cache=True, fastmath=False)
def _advance_kernel(y, t0, t_end, h, gamma, k, c, phsp, rtol, atol):
    K = np.empty((8, 4))
    ynew = np.empty(4)
    ytmp = np.empty(4)
    yev = np.empty(4)
    return _integrate(y, t0, t_end, h, gamma, k, c, phsp, 0.0, rtol, atol, True, K, ynew, ytmp, yev)


# ----------------------------------------------------------------------------------------------------
# per-step object for simulators (issue 5)
# ----------------------------------------------------------------------------------------------------

@dataclass
class WalkerEvent:
    """What :meth:`SimplestWalker.advance` stopped on. ``time`` is the walker time of the event."""

    kind: str  # "none", "heel_strike", "fall_forward", "fall_backward", "running"
    time: float
    stance_leg: int  # stance leg after the event (0 = A, 1 = B)
    theta: float = float("nan")  # post-impact theta (heel strike) or the state at the failure
    theta_dot: float = float("nan")


class SimplestWalker:
    """The simplest walker as a time-stepping object (dimensionless time, units sqrt(l/g)).

    See the module docstring. State: ``theta, theta_dot, phi, phi_dot`` in the stance/swing coordinates of
    eqs. (1)-(2), ``t``, ``stance_leg`` (0 = leg A, 1 = leg B), ``setpoint_side`` in the body frame.
    """

    def __init__(self, gamma=0.004, k=0.0, phi_sp=0.3, c=None, auto_setpoint=True, rtol=1e-10, atol=1e-12):
        self.params = SimplestParams(gamma=gamma, k=k, phi_sp=phi_sp, c=c)
        self.auto_setpoint = auto_setpoint
        self.rtol = rtol
        self.atol = atol
        self._h = 0.05
        self.reset()

    def reset(self, theta=0.1534, theta_dot=-0.1561, stance_leg=0):
        """Start a step at (theta, theta_dot) with phi, phi_dot from eq. (2); default: Fig. 4 fixed point."""
        c2 = math.cos(2.0 * theta)
        self.y = np.array([theta, theta_dot, 2.0 * theta, (1.0 - c2) * theta_dot], dtype=float)
        self.t = 0.0
        self.stance_leg = int(stance_leg)
        self.fallen = None
        self.steps = 0
        self.setpoint_side = self._forward_side() if self.auto_setpoint else 0
        return self

    def _forward_side(self):
        """Body-frame side that puts the current swing leg in front (+1: B in front of A)."""
        return +1 if self.stance_leg == 0 else -1

    def set_setpoint_side(self, side):
        """Select the hip-spring setpoint from outside: +1 (B in front of A), -1 (A in front of B), 0 off."""
        if side not in (-1, 0, 1):
            raise UserError(f"setpoint side must be -1, 0 or +1 (got {side})")
        self.setpoint_side = int(side)

    def _model_setpoint(self):
        """(k, c, phi_sp in model coordinates) for the current side and stance leg."""
        p = self.params
        if self.setpoint_side == 0 or p.k == 0.0:
            return 0.0, (0.0 if self.setpoint_side == 0 else p.damping), 0.0
        # model phi < 0 is 'swing leg in front'; side +1 puts B in front of A
        swing_in_front = (self.setpoint_side == 1) == (self.stance_leg == 0)
        phsp = -p.phi_sp if swing_in_front else p.phi_sp
        return p.k, p.damping, phsp

    @property
    def contact_force(self):
        """f_v of eq. (7) now."""
        return contact_force(self.y[0], self.y[1], self.params.gamma)

    def hip_angle(self):
        """Angle of leg B relative to leg A in the body frame (positive: B in front of A)."""
        phi = self.y[2]
        return -phi if self.stance_leg == 0 else phi

    def leg_angles(self):
        """Absolute angles of leg A and leg B from the slope normal, (angle_A, angle_B), in the convention of
        eq. (1) (theta > 0: that leg's foot is in front of the hip). Stance leg: theta; swing leg: theta - phi."""
        stance, swing = self.y[0], self.y[0] - self.y[2]
        return (stance, swing) if self.stance_leg == 0 else (swing, stance)

    def state(self):
        """Plain-dict snapshot (for publishing)."""
        a, b = self.leg_angles()
        return {"t": self.t, "theta": float(self.y[0]), "theta_dot": float(self.y[1]), "phi": float(self.y[2]),
                "phi_dot": float(self.y[3]), "stance_leg": self.stance_leg, "setpoint_side": self.setpoint_side,
                "leg_angle_a": float(a), "leg_angle_b": float(b), "contact_force": float(self.contact_force),
                "steps": self.steps, "fallen": self.fallen}

    def advance(self, dt):
        """Integrate for at most ``dt``; stop early at a heel strike or a failure and return the event."""
        if self.fallen is not None:
            return WalkerEvent(self.fallen, self.t, self.stance_leg, self.y[0], self.y[1])
        k, c, phsp = self._model_setpoint()
        code, t, h, _ = _advance_kernel(self.y, self.t, self.t + dt, self._h, self.params.gamma, k, c, phsp,
                                        self.rtol, self.atol)
        self.t = float(t)
        self._h = max(float(h), 1e-6)
        if code == _EV_HEEL:
            th_m, thd_m = self.y[0], self.y[1]
            c2 = math.cos(2.0 * th_m)
            th_p, thd_p = -th_m, c2 * thd_m  # eq. (2) and leg switch
            self.y[:] = (th_p, thd_p, 2.0 * th_p, (1.0 - c2) * thd_p)
            self.stance_leg = 1 - self.stance_leg
            self.steps += 1
            if self.auto_setpoint:
                self.setpoint_side = self._forward_side()
            return WalkerEvent("heel_strike", self.t, self.stance_leg, th_p, thd_p)
        if code == _EV_NONE:
            return WalkerEvent("none", self.t, self.stance_leg, self.y[0], self.y[1])
        kind = {_EV_FORWARD: "fall_forward", _EV_BACKWARD: "fall_backward", _EV_RUNNING: "running"}[code]
        self.fallen = kind
        return WalkerEvent(kind, self.t, self.stance_leg, self.y[0], self.y[1])
