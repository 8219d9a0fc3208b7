"""Issue 10 item 1: the stance knee that its extensor cannot hold yields (4-DOF stance, generated
``stance4_*``) and locks again at its hyperextension stop (a plastic stance-knee strike)."""

import math
from dataclasses import replace

import numpy as np
import pytest

from mike_ros.models import mike_core as core
from mike_ros.models.mike import InitialCondition, MikeModel
from mike_ros.models.mike_eom_generated import float_kinematics, stance4_energy, stance4_points, stance_energy, \
    stance_points


def passive(p):
    return replace(p.without_actuation(), knee_yield=True, scuff_tol=-1.0, rtol=1e-12, atol=1e-14)


def test_4dof_reduces_to_3dof_with_a_straight_stance_knee(params):
    P = params.P()
    q3, u3 = np.array([0.12, -0.2, -0.5]), np.array([-0.7, 1.1, 2.0])
    q4, u4 = np.array([0.12, 0.12, -0.2, -0.5]), np.array([-0.7, -0.7, 1.1, 2.0])
    assert np.allclose(stance4_energy(q4, u4, 0.3, 0.01, P), stance_energy(q3, u3, 0.3, 0.01, P), atol=1e-13)
    assert np.allclose(stance4_points(q4, 0.3, 0.01, P)[:8], stance_points(q3, 0.3, 0.01, P), atol=1e-14)


@pytest.mark.parametrize("offsets", [(0.0, 0.0), (0.008, 0.015), (0.006, -0.01)])
def test_energy_conserved_while_the_stance_knee_yields(params, offsets):
    """No actuation: the stance knee has nothing to hold it, yields at once and flexes until it collapses;
    mechanical energy is conserved along the 4-DOF stance to ~1e-8 of the kinetic energy (measured ~1e-13)."""
    # (knee_axis_offset, foot_centre_offset) [m]: also with the knee hinge and the arc centre off the leg axis
    # (hinge ahead of the load line: with it behind, e.g. -6 mm, the load pushes the yielding knee back onto
    # its stop and it re-locks instead of collapsing)
    m = MikeModel(passive(replace(params, knee_axis_offset=offsets[0], foot_centre_offset=offsets[1])),
                  pressure_mpa=0.3)
    m.reset(InitialCondition(theta=0.15, theta_dot=-0.9, swing=-0.15, swing_rate=1.5))
    evs = m.advance(1e-4)
    assert [e.kind for e in evs] == ["stance_knee_yield"] and m.yielding
    E0 = m.energy()["total"]
    for k in range(1, 6):
        m.advance(0.02 * k)
        if m.fallen:
            break
        E = m.energy()
        assert m.yielding and m.y[core.Y_PSI_ST] > 0
        assert abs(E["total"] - E0) / E["kinetic"] < 1e-8
    m.advance(0.5)
    assert m.fallen and m.fall_info["mode"] == "knee collapse"
    assert m.fall_info["quantity"] in ("stance_knee_flexion_rad", "hip_height_m")


def angular_momentum(P, p, pd, about, bodies=range(5)):
    k = float_kinematics(p, pd, P).reshape(5, 7)
    H = 0.0
    for i in bodies:
        m, I, x, y, vx, vy, w = k[i]
        H += m * ((x - about[0]) * vy - (y - about[1]) * vx) + I * w
    return H


@pytest.mark.parametrize("offsets", [(0.0, 0.0), (-0.008, 0.015)])  # hinge behind the load line: it re-locks
@pytest.mark.parametrize("swing_locked", [True, False])
def test_stance_knee_strike_conserves_momenta(params, swing_locked, offsets):
    """A yielding knee returning to its stop: plastic impact (flexion rate -> 0); conserved: the whole
    walker's angular momentum about the stance contact point and the swing leg's about the hip (only
    forces, no impulsive torques, reach it); kinetic energy is lost."""
    # locked: the swing knee's extensor (C, the outer pair swings) holds it; the stance extensor (D) is empty
    p = replace(passive(params), mus_knee_r0=params.mus_knee_r0, knee_moment_arm=params.knee_moment_arm) \
        if swing_locked else passive(params)
    p = replace(p, knee_axis_offset=offsets[0], foot_centre_offset=offsets[1])  # (0, 0): the collinear leg
    m = MikeModel(p, pressure_mpa=0.55)
    m.reset(InitialCondition(theta=0.1, theta_dot=-0.8, swing=-0.1, swing_rate=1.2, pressures=(0.0, 0.0, 5.5e5, 0.0),
                             knee=0.0 if swing_locked else 0.3, knee_rate=0.0 if swing_locked else 1.0))
    m._set_yielding(True)
    m.y[core.Y_PSI_ST], m.y[core.Y_DPSI_ST] = 0.02, -1.5  # flexed and straightening fast
    m.y[0] += 0.02  # thigh ahead of the shank by the flexion (shank angle stays 0.1)
    evs = m.advance(0.05)
    kinds = [e.kind for e in evs]
    assert "stance_knee_strike" in kinds, kinds
    ev = evs[kinds.index("stance_knee_strike")]
    q, up, um = ev.data["q"], ev.data["u_plus"], ev.data["u_minus"]
    assert abs(up[0] - up[1]) < 1e-12 and abs(q[0] - q[1]) < 1e-9  # on the stop, not flexing
    assert um[0] - um[1] < 0  # it was straightening

    def state(u):  # a 4-DOF state vector at the impact configuration with rates u
        y = m.y.copy()
        y[0], y[1], y[2] = q[0], q[2], q[3]
        y[3], y[4], y[5] = u[0], u[2], u[3]
        y[core.Y_PSI_ST], y[core.Y_DPSI_ST] = q[0] - q[1], u[0] - u[1]
        return y

    m._set_yielding(True)  # embed in the 4-DOF form (identical to the 3-DOF one on the stop)
    pm, pdm = m.embed(state(um))
    pp, pdp = m.embed(state(up))
    P = m._P
    contact = np.array([core.points(state(um), m._C, P)[6], m.h_st])
    hip = pp[0:2]
    assert angular_momentum(P, pp, pdp, contact) == pytest.approx(angular_momentum(P, pm, pdm, contact), abs=1e-11)
    assert angular_momentum(P, pp, pdp, hip, (3, 4)) == pytest.approx(angular_momentum(P, pm, pdm, hip, (3, 4)),
                                                                     abs=1e-11)
    assert ev.data["energy_loss"] > 0
    assert ev.data["swing_knee_locked"] == swing_locked
    if swing_locked:
        assert abs(up[2] - up[3]) < 1e-12
