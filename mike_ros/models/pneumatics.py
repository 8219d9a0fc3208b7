"""Mike's pneumatics at the joints: how the McKibben muscle groups act on the hip and knees, the helpers
the read-outs need, and the smooth dry friction (paper Section IV-B).

SI units: pressure in Pa (gauge, i.e. above atmosphere), torque in N m, angles in rad, mass in kg.

Valve groups (Fig. 8): A and B are the antagonistic hip pairs, C the outer-leg knee extensors, D the
inner-leg knee extensors. A valve "on" fills its muscles from its regulator (hip groups from the hip
regulator, knee groups from the knee regulator: two second-stage regulators, the same pressure by
default), "off" vents them to the atmosphere. The muscles, the orifice flows and the group volumes are in
:mod:`mike_ros.models.mckibben`; the compiled right-hand side in :mod:`mike_ros.models.mike_core`.

Hip (the paper's eq. (10) realised with muscles): group B pulls the outer pair forward and reaches its
maximum contraction (zero force) at phi = +phi_sp, group A at -phi_sp, each on a constant moment arm r_h.
With one group filled the hip has a setpoint and, at the setpoint, the stiffness

    k = n r_h^2 dF/dL = n r_h^2 2 a (1 - eps_max) pi r0^2 (p - p_th) / L0,

which grows as the muscle is stretched away from it (dF/dL ~ (1 - eps)). The geometry r_h is DERIVED from
the paper's "hip joint stiffness up to 5 Nm/rad" at 0.6 MPa (``config/mike.yaml``).

Knees: the extensors (C, D) pull the knee straight on a moment arm r_k against weak passive flexion
springs; with knee flexion psi >= 0 (0 = straight, against the stop) the extending torque on the shank is
n r_k T(p, eps0 - r_k psi / L0) - (kp0 + kp psi) + c_k dpsi/dt + f_knee tanh(dpsi/dt / v_s)
(the bearing damper and friction oppose the flexion rate: their power on the knee is <= 0).

Dry friction (pressure independent bearing friction, off by default): -f tanh(rate / v_s), a smooth
Coulomb law (the integrator stays accurate), always dissipative.
"""

import math

from numba import njit

# error_model="numpy": no ZeroDivisionError raise paths, so no reference counting in the hot loop (see
# mike_core's module doc); the same arithmetic


@njit(cache=True, error_model="numpy")
def dry_friction(f, rate, v_s):
    """Smooth Coulomb friction torque [N m]: -f tanh(rate / v_s) (f >= 0 the sliding torque, v_s > 0 the
    velocity scale of the smoothing). Always dissipative: its power -f tanh(rate / v_s) rate <= 0."""
    if f <= 0.0:
        return 0.0
    return -f * math.tanh(rate / v_s)


def hip_stiffness(params, p_pa, phi=None):
    """Hip joint stiffness [N m/rad] with one hip group at gauge pressure p_pa [Pa], at hip angle phi [rad]
    measured towards that group's setpoint (None = at the setpoint): n r_h^2 dF/dL of the active muscle (0
    where it is slack or below its threshold pressure)."""
    from mike_ros.models.mckibben import braid_constants, eps_max

    P = params
    if P.mus_hip_r0 <= 0 or p_pa <= P.mus_p_th:
        return 0.0
    a, _b, _c2, _s2 = braid_constants(P.mus_hip_alpha0)
    e0 = eps_max(P.mus_hip_alpha0)
    e = e0 if phi is None else e0 - P.hip_moment_arm * (P.phi_sp - phi) / P.mus_hip_L0
    if e > e0:
        return 0.0
    area = math.pi * P.mus_hip_r0 ** 2
    return P.muscles_per_group * P.hip_moment_arm ** 2 * 2 * a * (1 - e) * area * (p_pa - P.mus_p_th) / P.mus_hip_L0


def critical_damping(k, inertia):
    """Critical damping [N m s/rad] of stiffness k [N m/rad] on inertia [kg m^2]."""
    return 2.0 * math.sqrt(k * inertia)
