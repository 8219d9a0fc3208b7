"""McKibben muscles of Mike as muscles: braid force law, volume, pull-only tension, length-dependent losses,
and the compressible orifice flow of the valves that fill and vent them (paper Sections IV-B, V-D).

SI units: pressures in Pa (``p`` gauge unless named ``_abs``), lengths in m, forces in N, mass in kg.

Static force law (Tondu & Lopez 2000, IEEE Control Systems Magazine 20(2):15-38, eq. (4) with k = 1,
which is Chou & Hannaford 1996, IEEE Trans. Robot. Autom. 12(1):90-102, eq. (4), the ideal cylinder of
inextensible braid): with rest (fully stretched) length L0, radius r0 and braid angle alpha0 at L0, and
contraction eps = 1 - L/L0,

    F = pi r0^2 (p - p_th) [a (1 - eps)^2 - b],   a = 3 / tan^2 alpha0,  b = 1 / sin^2 alpha0.

It equals -(p - p_th) dV/dL with the braid-geometry volume (same references)

    V(eps) = pi r0^2 L0 (1 - eps) (1 - cos^2 alpha0 (1 - eps)^2) / sin^2 alpha0,

so the gas work p dV and the muscle's mechanical work agree (virtual work). F = 0 at the maximum
contraction eps_max = 1 - sqrt(b / a) = 1 - 1 / (sqrt(3) cos alpha0), where V is largest.
Threshold pressure p_th (bladder elasticity): the rubber bladder must be stretched onto the braid before
the braid carries load; Chou & Hannaford (1996, Sec. III-C) and Tondu & Lopez (2000) describe it as a
pressure the gas must overcome (the bladder-stretch term of the virtual-work balance, taken constant
here); below it the muscle gives no force. Pull-only: a braid cannot push, the tension is max(0, ...).

Losses (paper V-D: "the damping and friction losses are strongly dependent on the muscle length, providing
much more resistance when the muscle is close to its maximal extension"): a viscous tension
(c_p p+ + c_v) w(eps) dL/dt and a smooth Coulomb tension f_m w(eps) tanh(dL/dt / v_s) add to the static
tension before the pull-only clip; w rises linearly from 1 - beta with the muscle at the short end of its
working range (eps_hi) to 1 + beta at the long end (eps_lo), clipped there.

Orifice mass flow (the standard compressible isentropic-nozzle equation, e.g. Richer & Hurmuzlu 2000,
ASME J. Dyn. Syst. Meas. Control 122:416-425, eq. (2); ISO 6358 expresses the same with a conductance
and a critical ratio): from absolute upstream p_u to downstream p_d, with r = p_d / p_u, effective area
A_e = C_d A, gas constant R, temperature T, ratio of specific heats gamma,

    choked (r <= r_cr = (2 / (gamma + 1))^(gamma / (gamma - 1))):
        q = A_e p_u sqrt(gamma / (R T)) (2 / (gamma + 1))^((gamma + 1) / (2 (gamma - 1)))
    subsonic:
        q = A_e p_u sqrt(2 gamma / (R T (gamma - 1)) (r^(2 / gamma) - r^((gamma + 1) / gamma))).

The subsonic law has an infinite slope at r -> 1; above r_lin = 0.995 it is replaced by the quadratic in
(1 - r) through 0 that matches its value and slope at r_lin (a laminar-like end, as flow libraries
regularise it), so the right-hand side stays Lipschitz and C1 for the integrator. Isothermal gas in the muscle (thin rubber, slow cycles; EST).
"""

import math

from numba import njit

# error_model="numpy": no ZeroDivisionError raise paths, so no reference counting in the hot loop (see
# mike_core's module doc); the same arithmetic

R_CO2 = 188.92  # J/(kg K), specific gas constant of CO2 (8.314462 / 0.04401)
GAMMA_CO2 = 1.29  # ratio of specific heats of CO2 at ~293 K
P_ATM = 101325.0  # Pa
R_LIN = 0.995  # pressure ratio above which the subsonic law is linearised (Lipschitz end)


def braid_constants(alpha0):
    """(a, b, cos^2 alpha0, sin^2 alpha0) of the force law for rest braid angle alpha0 [rad]."""
    s2 = math.sin(alpha0) ** 2
    c2 = math.cos(alpha0) ** 2
    return 3.0 * c2 / s2, 1.0 / s2, c2, s2


def eps_max(alpha0):
    """Maximum contraction (force zero) of the ideal braid with rest angle alpha0 [rad]."""
    return 1.0 - 1.0 / (math.sqrt(3.0) * math.cos(alpha0))


@njit(cache=True, error_model="numpy")
def static_force(p, eps, area, a, b, p_th):
    """Static tension [N] of one muscle at gauge pressure p [Pa] and contraction eps (pull-only, >= 0)."""
    pe = p - p_th
    if pe <= 0.0:
        return 0.0
    f = area * pe * (a * (1.0 - eps) ** 2 - b)
    return f if f > 0.0 else 0.0


@njit(cache=True, error_model="numpy")
def volume(eps, area, L0, c2, s2):
    """Gas volume [m^3] inside one muscle at contraction eps (braid geometry)."""
    x = 1.0 - eps
    return area * L0 * x * (1.0 - c2 * x * x) / s2


@njit(cache=True, error_model="numpy")
def dvolume_deps(eps, area, L0, c2, s2):
    """dV/deps [m^3] of one muscle (dV/dL = -dV/deps / L0)."""
    x = 1.0 - eps
    return -area * L0 * (1.0 - 3.0 * c2 * x * x) / s2


@njit(cache=True, error_model="numpy")
def length_weight(eps, eps_hi, eps_lo, beta):
    """Length dependence of the losses: 1 - beta at eps_hi (short end), 1 + beta at eps_lo (long end)."""
    span = eps_hi - eps_lo
    if span <= 0.0:
        return 1.0
    x = (eps_hi - eps) / span
    if x < 0.0:
        x = 0.0
    elif x > 1.0:
        x = 1.0
    return 1.0 - beta + 2.0 * beta * x


@njit(cache=True, error_model="numpy")
def tension_parts(p, eps, dL, area, a, b, p_th, c_p, c_v, f_m, v_s, w):
    """(static, viscous, friction) parts [N] of one muscle's tension, already pull-only: all zero when the
    sum would push (a slack braid), else the three parts whose sum is the tension (> 0). dL = dL/dt [m/s]
    (> 0 lengthening); w = length weight of the losses."""
    fs = static_force(p, eps, area, a, b, p_th)
    pp = p if p > 0.0 else 0.0
    fv = (c_p * pp + c_v) * w * dL
    ff = 0.0
    if f_m > 0.0:
        ff = f_m * w * math.tanh(dL / v_s)
    if fs + fv + ff <= 0.0:
        return 0.0, 0.0, 0.0
    return fs, fv, ff


@njit(cache=True, error_model="numpy")
def orifice_constants(rt, gamma):
    """(r_cr, choked flux factor, subsonic factor k, q_l / (A_e p_u), slope s of the C1 end) of the orifice
    law for a gas with R T = rt [J/kg] and ratio of specific heats gamma (computed once per model)."""
    g = gamma
    r_cr = (2.0 / (g + 1.0)) ** (g / (g - 1.0))
    cch = math.sqrt(g / rt) * (2.0 / (g + 1.0)) ** ((g + 1.0) / (2.0 * (g - 1.0)))
    k = 2.0 * g / (rt * (g - 1.0))
    psi_l = R_LIN ** (2.0 / g) - R_LIN ** ((g + 1.0) / g)
    dpsi_l = (2.0 / g) * R_LIN ** (2.0 / g - 1.0) - ((g + 1.0) / g) * R_LIN ** (1.0 / g)
    ql = math.sqrt(k * psi_l)
    s = -0.5 * dpsi_l / psi_l * (1.0 - R_LIN)  # d ln q / d x at x = 1
    return r_cr, cch, k, ql, s


@njit(cache=True, error_model="numpy")
def orifice_flow_c(p_u_abs, p_d_abs, ae, gamma, r_cr, cch, k, ql, s):
    """:func:`orifice_flow` with the constants of :func:`orifice_constants` (the compiled core's path)."""
    if ae <= 0.0:
        return 0.0
    sign = 1.0
    pu, pd = p_u_abs, p_d_abs
    if pd > pu:
        pu, pd = pd, pu
        sign = -1.0
    if pu <= 0.0:
        return 0.0
    r = pd / pu
    if r <= r_cr:
        return sign * ae * pu * cch
    if r <= R_LIN:
        lr = math.log(r)
        return sign * ae * pu * math.sqrt(k * (math.exp(lr * (2.0 / gamma)) - math.exp(lr * ((gamma + 1.0) / gamma))))
    # C1 end: q = q_l (a x + b x^2), x = (1 - r) / (1 - R_LIN), matching value and slope at R_LIN
    x = (1.0 - r) / (1.0 - R_LIN)
    return sign * ae * pu * ql * ((2.0 - s) * x + (s - 1.0) * x * x)


@njit(cache=True, error_model="numpy")
def orifice_flow(p_u_abs, p_d_abs, ae, rt, gamma):
    """Mass flow [kg/s] through an orifice of effective area ae [m^2] from p_u_abs to p_d_abs [Pa abs]
    (negative when p_d_abs > p_u_abs: the flow reverses); rt = R T [J/kg]."""
    r_cr, cch, k, ql, s = orifice_constants(rt, gamma)
    return orifice_flow_c(p_u_abs, p_d_abs, ae, gamma, r_cr, cch, k, ql, s)


def hip_moment_arm_for_stiffness(k_target, p, n, area, a, b, L0, alpha0, p_th):
    """Moment arm r [m] that gives the hip stiffness k_target [N m/rad] at the setpoint with one group of n
    muscles at gauge pressure p: k = n r^2 dF/dL at eps_max, dF/dL = 2 a (1 - eps_max) area (p - p_th) / L0."""
    x = 1.0 - eps_max(alpha0)
    dfdl = 2.0 * a * x * area * (p - p_th) / L0
    return math.sqrt(k_target / (n * dfdl))
