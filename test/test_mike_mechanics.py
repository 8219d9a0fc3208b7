"""Mike's mechanics (issue 4): energy conservation, impact momentum balances, the simplest-walker limit."""

from dataclasses import replace

import pytest

from mike_ros.analysis.mike_gait import simplest_limit_fixed_point, start_closed_loop, run_closed_loop
from mike_ros.models.mike import InitialCondition, MikeModel
from mike_ros.models.mike_eom_generated import float_kinematics, float_mass


def passive(p):
    """Actuation and damping off (all muscle, spring and damper torques zero); the stance knee idealised as
    always locked (with no extensor it would buckle at once)."""
    return replace(p.without_actuation(), knee_buckling=False, scuff_tol=-1.0, rtol=1e-12, atol=1e-14)


# (knee_axis_offset, foot_centre_offset) [m]: the collinear leg and offset legs (issue 10 item 4). The free-knee
# window (0.21 s) must end before the knee strike: a hinge far ahead of the shank's mass axis (d_k > ~5 mm,
# MikeParams.knee_hinge_offset) extends the hanging shank faster. The impact tests need a step with a knee
# strike and a heel strike: with the foot centre 15 mm forward of the shank axis (and the hinge on the load
# line) the swing knee never unlocks and the straight leg scuffs, so they use small offsets (with the hinge
# 10 mm ahead of the shank axis, e.g. (0.008, 0.004), the swing knee stays locked: a step without knee strike).
OFFSETS_PASSIVE = [(0.0, 0.0), (-0.008, 0.015), (-0.006, -0.01), (0.003, -0.012)]
OFFSETS_STEP = [(0.0, 0.0), (-0.006, 0.003), (0.003, -0.004)]


def with_offsets(p, offsets):
    return replace(p, knee_axis_offset=offsets[0], foot_centre_offset=offsets[1])


def angular_momentum(P, p, pd, about, bodies=range(5)):
    k = float_kinematics(p, pd, P).reshape(5, 7)
    H = 0.0
    for i in bodies:
        m, I, x, y, vx, vy, w = k[i]
        H += m * ((x - about[0]) * vy - (y - about[1]) * vx) + I * w
    return H


@pytest.mark.parametrize("offsets", OFFSETS_PASSIVE)
def test_energy_conserved_free_knee_swing(params, offsets):
    p = passive(with_offsets(params, offsets))
    m = MikeModel(p, pressure_mpa=0.3)
    m.reset(InitialCondition(theta=0.2, theta_dot=-1.0, swing_rate=1.0, knee=0.3, knee_rate=0.0))
    assert not m.locked
    E0 = m.energy()
    scale = abs(E0["total"])
    for k in range(1, 8):
        evs = m.advance(0.03 * k)
        assert not evs, "the test window must stay inside the free-knee swing"
        E = m.energy()
        assert abs(E["total"] - E0["total"]) / scale < 1e-9
        assert abs(E["total"] - E0["total"]) / E0["kinetic"] < 1e-8  # also small against the kinetic energy
        assert E["work"] == 0.0
    assert abs(m.y[1] - m.y[2]) > 0.01  # the knee was still bent and free at the end


@pytest.mark.parametrize("offsets", OFFSETS_PASSIVE)
def test_energy_conserved_locked_knee_swing(params, offsets):
    p = passive(with_offsets(params, offsets))
    m = MikeModel(p, pressure_mpa=0.3)
    m.reset(InitialCondition(theta=0.15, theta_dot=-0.9, swing=-0.15, swing_rate=1.5))
    m.locked = True
    m.y[2], m.y[5] = m.y[1], m.y[4]
    E0 = m.energy()["total"]
    m.advance(0.15, stop_at_switch=True)
    assert abs(m.energy()["total"] - E0) / abs(E0) < 1e-9


def test_work_balance_with_muscles(params):
    """With muscles and dampers on, E(t) - E(0) equals the integrated muscle/damper power."""
    m = MikeModel(replace(params, rtol=1e-11, atol=1e-13), pressure_mpa=0.55)
    ic = InitialCondition(theta=0.12, theta_dot=-0.6, swing_rate=-0.57)
    start_closed_loop(m, ic)
    E0 = m.energy()["total"]
    m.advance(0.06)  # before the knee unlocks; valves switching does not matter for the balance
    E = m.energy()
    assert E["work"] != 0.0
    assert abs(E["total"] - E0 - E["work"]) / abs(E0) < 1e-9


def test_dry_friction_dissipates_and_balances(params):
    """Pressure-independent dry friction (hip and knee, smooth Coulomb): with only friction acting on a
    free-knee swing the energy never rises and its change equals the (negative) friction work; with the
    muscles on as well, energy change = muscle + damper + friction work still holds."""
    p = replace(passive(params), hip_f_dry=0.05, knee_f_dry=0.03)
    m = MikeModel(p, pressure_mpa=0.3)
    m.reset(InitialCondition(theta=0.2, theta_dot=-1.0, swing_rate=1.0, knee=0.3, knee_rate=1.0))
    assert not m.locked
    E0 = m.energy()["total"]
    E_prev = E0
    for k in range(1, 8):
        assert not m.advance(0.03 * k)
        E = m.energy()
        assert E["total"] <= E_prev + 1e-12
        assert E["work"] < 0.0
        assert abs(E["total"] - E0 - E["work"]) / abs(E0) < 1e-9
        E_prev = E["total"]
    m2 = MikeModel(replace(params, hip_f_dry=0.05, knee_f_dry=0.03, rtol=1e-11, atol=1e-13), pressure_mpa=0.55)
    start_closed_loop(m2, InitialCondition(theta=0.12, theta_dot=-0.6, swing_rate=-0.57))
    E0 = m2.energy()["total"]
    m2.advance(0.06)
    E = m2.energy()
    assert abs(E["total"] - E0 - E["work"]) / abs(E0) < 1e-9


def test_viscous_dampers_dissipate(params):
    """Hip and knee viscous dampers alone (no springs, no muscles): energy never rises over a free-knee swing
    (the knee damper once had the wrong sign and put energy in)."""
    for ch in (dict(knee_c=0.05), dict(hip_c0=0.05)):
        m = MikeModel(replace(passive(params), **ch), pressure_mpa=0.3)
        for kr in (1.0, -1.0):
            m.reset(InitialCondition(theta=0.2, theta_dot=-1.0, swing_rate=1.0, knee=0.3, knee_rate=kr))
            E0 = m.energy()["total"]
            m.advance(0.06)
            E = m.energy()
            assert E["work"] < 0.0, ch
            assert abs(E["total"] - E0 - E["work"]) / abs(E0) < 1e-9


def test_dry_friction_smooth_law():
    from mike_ros.models.pneumatics import dry_friction

    assert dry_friction(0.0, 1.0, 0.05) == 0.0
    assert dry_friction(0.05, 0.0, 0.05) == 0.0
    assert abs(dry_friction(0.05, 2.0, 0.05) + 0.05) < 1e-12  # full sliding torque well above v_s
    for v in (-3.0, -0.01, 0.02, 1.0):
        assert dry_friction(0.05, v, 0.05) * v < 0.0  # always opposes the motion


def _one_step(params, pressure=0.55):
    m = MikeModel(params, pressure_mpa=pressure)
    ctl = start_closed_loop(m, InitialCondition(theta=0.12, theta_dot=-0.6, swing_rate=-0.57))
    events = []
    run_closed_loop(m, ctl, n_steps=1, on_event=events.append)
    return m, events


@pytest.mark.parametrize("offsets", OFFSETS_STEP)
def test_heel_strike_momenta_and_energy(params, offsets):
    params = with_offsets(params, offsets)
    m, events = _one_step(params)
    hs = [e for e in events if e.kind == "heel_strike"][0].data
    P = m._P
    pf, pdm, pdp = hs["p_float"], hs["pd_minus"], hs["pd_plus"]
    from mike_ros.models.mike_eom_generated import float_feet

    feet = float_feet(pf, P)
    contact = (feet[2], feet[3] - params.R)  # new stance foot (leg b) contact point
    Hm = angular_momentum(P, pf, pdm, contact)
    Hp = angular_momentum(P, pf, pdp, contact)
    assert abs(Hp - Hm) < 1e-10 * max(1.0, abs(Hm))
    hip = (pf[0], pf[1])
    Ha_m = angular_momentum(P, pf, pdm, hip, bodies=(1, 2))  # trailing leg (old stance) about the hip
    Ha_p = angular_momentum(P, pf, pdp, hip, bodies=(1, 2))
    assert abs(Ha_p - Ha_m) < 1e-10 * max(1.0, abs(Ha_m))
    M = float_mass(pf, P)
    dv = pdp - pdm
    loss_from_jump = 0.5 * dv @ M @ dv
    assert hs["energy_loss"] > 0
    assert abs(hs["energy_loss"] - loss_from_jump) < 1e-9 * max(1.0, loss_from_jump)
    # the new foot is pushed up by the floor, the trailing foot leaves it
    assert hs["impulse"][1] > 0
    assert hs["trailing_foot_vy"] > 0


@pytest.mark.parametrize("offsets", OFFSETS_STEP)
def test_knee_strike_momenta_and_energy(params, offsets):
    params = with_offsets(params, offsets)
    m, events = _one_step(params)
    ks = [e for e in events if e.kind == "knee_strike"]
    assert ks, "a step of the kneed walker ends its swing with a knee strike"
    d = ks[0].data
    # reconstruct the state at the knee strike: positions are continuous, velocities jump
    m2, events2 = _one_step(params)
    # re-run to the knee-strike time and read the pre-impact state
    m3 = MikeModel(params, pressure_mpa=0.55)
    ctl = start_closed_loop(m3, InitialCondition(theta=0.12, theta_dot=-0.6, swing_rate=-0.57))
    t_ks = ks[0].t
    while m3.t < t_ks - 1e-12:
        dl = ctl.next_deadline()
        target = t_ks if dl is None else min(dl, t_ks)
        m3.advance(target)
        if dl is not None and m3.t >= dl:
            v = ctl.on_time(m3.t)
            if v is not None:
                m3.set_valves(v)
    y = m3.y.copy()
    y[3:6] = d["u_minus"]
    y[2] = y[1]  # at the strike the knee is straight
    p, pdm = m3.embed(y)
    y2 = y.copy()
    y2[3:6] = d["u_plus"]
    _, pdp = m3.embed(y2)
    P = m3._P
    pts = m3.points()
    contact = (pts["stance_foot"][0], pts["stance_foot"][1] - params.R)
    assert abs(angular_momentum(P, p, pdp, contact) - angular_momentum(P, p, pdm, contact)) < 1e-10
    hip = (p[0], p[1])
    Hs_m = angular_momentum(P, p, pdm, hip, bodies=(3, 4))
    Hs_p = angular_momentum(P, p, pdp, hip, bodies=(3, 4))
    assert abs(Hs_p - Hs_m) < 1e-10
    M = float_mass(p, P)
    dv = pdp - pdm
    T = lambda v: 0.5 * v @ M @ v
    assert abs((T(pdm) - T(pdp)) - T(dv)) < 1e-10
    assert T(dv) > 0
    assert abs(d["u_plus"][1] - d["u_plus"][2]) < 1e-12  # knee locked after the strike


def test_simplest_walker_limit(params):
    """Knees locked, R = 0, leg mass -> 0 on gamma = 0.004: the fixed point tends to Garcia's.

    Reference: (0.1534, -0.1561) as quoted; to more digits the simplest walker's own Newton solution
    (mike_ros.analysis.fixed_point at gamma = 0.004) is (0.1533895649, -0.1560801467). The model's
    deviation is linear in the foot/hip mass ratio mu (about 0.12 mu in theta, 0.06 mu in theta_dot), so at
    mu = 1e-6 it agrees to ~1e-7; the tolerance reached is set by mu, not by the integration (rtol 1e-11)."""
    ref = (0.1533895649, -0.1560801467)
    fp = simplest_limit_fixed_point(params, mu=1e-6, gamma=0.004)
    assert fp["converged"]
    assert abs(fp["theta"] - 0.1534) < 1e-4 and abs(fp["theta_dot"] - (-0.1561)) < 1e-4
    assert abs(fp["theta"] - ref[0]) < 1e-6
    assert abs(fp["theta_dot"] - ref[1]) < 1e-6
    assert fp["stable"]
    fp4 = simplest_limit_fixed_point(params, mu=1e-4, gamma=0.004)
    e4, e6 = abs(fp4["theta"] - ref[0]), abs(fp["theta"] - ref[0])
    assert 30 < e4 / e6 < 300  # O(mu) convergence towards the simplest walker
