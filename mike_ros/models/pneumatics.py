"""McKibben muscle groups of Mike: pressure dynamics, joint torques and CO2 use (paper Section IV-B).

SI units: pressure in Pa (gauge, i.e. above atmosphere), torque in N m, angles in rad, mass in kg.

Valve groups (Fig. 8): A and B are the antagonistic hip pairs, C the outer-leg knee extensors, D the
inner-leg knee extensors. A valve "on" fills its muscles from the regulator, "off" vents them to the
atmosphere. Pressure dynamics are first order (no published time constants exist; they are free,
documented parameters in ``config/mike.yaml``):

    dp/dt = (p_reg - p) / tau_fill   (valve on),      dp/dt = -p / tau_vent   (valve off).

Hip (the paper's eq. (10) realised with muscles): a McKibben muscle acts as a spring whose stiffness is
proportional to its internal pressure (Chou & Hannaford 1996, ref. [2]); with one muscle of the
antagonistic pair filled, the hip gets a stiffness and a setpoint. With hip angle phi = angle of the outer
leg pair minus the inner pair (positive = outer leg in front), the torque on the outer pair is

    tau_hip = -k_p (p_B (phi - phi_sp) + p_A (phi + phi_sp)) - (c_p (p_B w(phi) + p_A w(-phi)) + c_0) dphi/dt,

k_p = (5 N m/rad) / (0.6 MPa) as the paper states, c_p the muscle damping per pressure (braid friction
grows with the pair's tension, i.e. with the active pressure) and c_0 a small bearing friction. B on gives
+phi_sp (outer leg in front), A on -phi_sp. w is the length dependence of Section V-D ("damping and
friction losses are strongly dependent on the muscle length, providing much more resistance when the
muscle is close to its maximal extension ... the swing leg is brought forward without much resistance and
is then effectively slowed down by the elongating hip muscle"): w = 1 - beta with the swing leg far behind,
rising linearly to 1 + beta at the setpoint, so beta = 0 is uniform damping and the mean stays the same.

Knees: the extensors (C, D) pull the knee straight against weak passive flexion springs. With knee flexion
psi >= 0 (0 = fully extended, against the stop), the extending torque on the shank is

    tau_ext = p (T0 + Tk psi) - (kp0 + kp psi) + c_k dpsi/dt

(the damper opposes the flexion rate: the power on the knee is -tau_ext dpsi/dt, the damper's
-c_k (dpsi/dt)^2 <= 0; until 2026-12 the sign was wrong and the "damper" put energy in).

Dry friction (pressure independent, off by default): the hip bearing and the part of the McKibben
braid/bladder friction and hysteresis (Chou & Hannaford 1996) assumed NOT to scale with pressure add
-f_hip tanh(dphi/dt / v_s) to tau_hip; the knee bearing and the vented extensors add
+f_knee tanh(dpsi/dt / v_s) to the extending torque tau_ext (it opposes the flexion rate). tanh with a small velocity scale v_s is a smooth Coulomb
law (the integrator stays accurate); its power is always <= 0, and it is included in the mechanism's
work integral like the viscous terms, so energy change = work of muscles, dampers and friction.

CO2: the gas that fills a muscle of volume V from atmospheric to gauge pressure p at temperature T has
mass V p / (R_CO2 T) (isothermal, volume change with contraction neglected), so the consumption rate is
sum_i n_i V_i max(dp_i/dt, 0) / (R_CO2 T). Venting uses no gas from the bottle.
"""

import math

from numba import njit

R_CO2 = 188.92  # J/(kg K), specific gas constant of CO2 (8.314462 / 0.04401)


@njit(cache=True)
def pressure_rate(p, on, p_reg, tau_fill, tau_vent):
    """dp/dt [Pa/s] of one muscle group with gauge pressure p [Pa] and valve state on (1.0 / 0.0)."""
    if on > 0.5:
        return (p_reg - p) / tau_fill
    return -p / tau_vent


@njit(cache=True)
def length_weight(s, phi_sp, beta):
    """Length dependence of the hip damping (Section V-D): s = hip angle in the direction of the active
    muscle's setpoint. Weight 1 - beta with the swing leg far behind (antagonist short), rising linearly to
    1 + beta at s = +phi_sp and beyond (antagonist near its maximal extension); mean 1 over -phi_sp..phi_sp."""
    if phi_sp <= 0.0:
        return 1.0
    x = (s + phi_sp) / (2.0 * phi_sp)
    if x < 0.0:
        x = 0.0
    elif x > 1.0:
        x = 1.0
    return 1.0 - beta + 2.0 * beta * x


@njit(cache=True)
def dry_friction(f, rate, v_s):
    """Smooth Coulomb friction torque [N m]: -f tanh(rate / v_s) (f >= 0 the sliding torque, v_s > 0 the
    velocity scale of the smoothing). Always dissipative: its power -f tanh(rate / v_s) rate <= 0."""
    if f <= 0.0:
        return 0.0
    return -f * math.tanh(rate / v_s)


@njit(cache=True)
def hip_torque(phi, dphi, pA, pB, k_per_pa, c_per_pa, c0, phi_sp, beta, f_dry=0.0, v_s=1.0):
    """Torque [N m] on the outer leg pair about the hip (reaction on the inner pair), eq. (10) analogue,
    plus the pressure-independent dry friction f_dry (bearing + braid) smoothed with velocity scale v_s."""
    c = c_per_pa * (pB * length_weight(phi, phi_sp, beta) + pA * length_weight(-phi, phi_sp, beta)) + c0
    return -k_per_pa * (pB * (phi - phi_sp) + pA * (phi + phi_sp)) - c * dphi + dry_friction(f_dry, dphi, v_s)


@njit(cache=True)
def knee_extension_torque(psi, dpsi, p, T0, Tk, kp0, kp, ck, f_dry=0.0, v_s=1.0):
    """Extending torque [N m] on the shank at knee flexion psi [rad] (>= 0) with extensor pressure p [Pa],
    plus the pressure-independent dry friction f_dry of the knee (smoothed with velocity scale v_s)."""
    # damping and dry friction oppose the flexion rate dpsi: with the knee flexing (dpsi > 0) they EXTEND
    # (+ck dpsi, +f tanh(dpsi / v_s)); the power on the knee is -tau_ext dpsi, so theirs is <= 0
    return p * (T0 + Tk * psi) - (kp0 + kp * psi) + ck * dpsi - dry_friction(f_dry, dpsi, v_s)


def hip_stiffness(p_pa, k_per_pa):
    """Hip joint stiffness [N m/rad] with one hip muscle group at gauge pressure p_pa [Pa]."""
    return k_per_pa * p_pa


def co2_per_fill(volume_m3, n_muscles, p_pa, temperature_k):
    """Mass [kg] of CO2 to fill n muscles of volume V [m^3] from 0 to gauge pressure p [Pa]."""
    return n_muscles * volume_m3 * p_pa / (R_CO2 * temperature_k)


def critical_damping(k, inertia):
    """Critical damping [N m s/rad] of stiffness k [N m/rad] on inertia [kg m^2]."""
    return 2.0 * math.sqrt(k * inertia)
