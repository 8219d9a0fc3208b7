"""Does Mike's swing knee bend? The vent time constant of the knee extensors, and the flexion it allows.

Paper IV-B: at heel strike the new swing leg's knee extensors are switched "off" (vented) "to allow this knee
to bend", and 400 ms later back "on". Whether the knee bends depends on how fast the vented extensor loses
its pressure against how early in the swing the shank's inertia would flex the knee.

Vent time constant (isothermal ideal gas, choked orifice flow while p_abs > p_atm / r_cr, Richer & Hurmuzlu
2000 eq. 2 / ISO 6358): the group's gas mass m = p_abs V / (R T) leaves at mdot = A_e p_abs C*, with
C* = sqrt(gamma / (R T)) (2 / (gamma + 1))^((gamma + 1) / (2 (gamma - 1))), so

    dp_abs/dt = -p_abs / tau_v,    tau_v = V / (R T A_e C*)

with V = n V_muscle(eps_0) + V_dead: the braid volume of the group's n muscles with the knee straight
(contraction eps_0 = eps_max - knee_precontraction, :func:`mike_ros.models.mckibben.volume`) plus the dead
volume of hose and valve, and A_e = C_d pi d^2 / 4 the valve's effective area. SI units.
"""

import math

import numpy as np

from mike_ros.models import mckibben
from mike_ros.models.mike import MPA


def knee_group_volume(params):
    """Gas volume [m^3] of one knee-extensor group with the knee straight (muscles + dead volume)."""
    p = params
    eps0 = mckibben.eps_max(p.mus_knee_alpha0) - p.knee_precontraction
    _a, _b, c2, s2 = mckibben.braid_constants(p.mus_knee_alpha0)
    area = math.pi * p.mus_knee_r0 ** 2
    return p.muscles_per_group * mckibben.volume(eps0, area, p.mus_knee_L0, c2, s2) + p.dead_volume_knee


def knee_vent_time_constant(params):
    """tau_v [s] of a venting knee-extensor group (choked flow, see the module docstring)."""
    p = params
    rt = p.gas_R * p.gas_T
    _r_cr, cch, _k, _ql, _s = mckibben.orifice_constants(rt, p.gas_gamma)
    return knee_group_volume(p) / (rt * p.valve_ae_vent * cch)


def swing_knee_flexion(params, x_fp, hip_mpa, knee_mpa=None, dt_sample=0.002):
    """Largest swing-knee flexion [rad] in one step from the section state ``x_fp`` (a fixed point), and
    the swing extensor's gauge pressure [MPa] 150 ms after the heel strike (the vent's progress when the
    knee would bend). Sampled every ``dt_sample`` s (the peak is smooth; its error is O(dt^2))."""
    from mike_ros.analysis.mike_gait import ic_from_section, walk

    res = walk(params, hip_mpa, n_steps=1, ic=ic_from_section(np.asarray(x_fp), hip_mpa * MPA), record=True,
               dt_record=dt_sample, knee_pressure_mpa=knee_mpa)
    traj = res["trajectory"]
    # the section's stance is "inner": the outer pair swings until the heel strike (group C = outer extensors)
    swing = [s for s in traj if s["stance"] == "inner"]
    flex = max((s["knee_outer"] for s in swing), default=float("nan"))
    p150 = next((s["p_c"] / MPA for s in swing if s["t"] >= 0.15), float("nan"))
    return float(flex), float(p150)
