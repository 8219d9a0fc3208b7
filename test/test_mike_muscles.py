"""Mike's McKibben muscles, valves and regulators (issue 10, items 1-3): the braid force law at its known
points, pull-only action, the orifice law, the hip calibration, the power split and the gas mass balance
through a whole walk."""

import math
from dataclasses import replace

import numpy as np
import pytest

from mike_ros.analysis.mike_gait import ic_from_section, run_closed_loop, start_closed_loop
from mike_ros.models import mckibben as mk
from mike_ros.models import mike_core as core
from mike_ros.models.mike import MikeModel
from mike_ros.models.pneumatics import hip_stiffness

ALPHA0 = math.radians(20.0)
A, B, C2, S2 = mk.braid_constants(ALPHA0)
AREA = math.pi * 0.005 ** 2
L0 = 0.1
PTH = 30e3


def test_force_zero_at_maximum_contraction_and_pull_only():
    e_max = mk.eps_max(ALPHA0)
    assert e_max == pytest.approx(1 - 1 / (math.sqrt(3) * math.cos(ALPHA0)), rel=1e-14)
    assert mk.static_force(0.5e6, e_max, AREA, A, B, PTH) == pytest.approx(0.0, abs=1e-9)
    assert mk.static_force(0.5e6, e_max - 0.01, AREA, A, B, PTH) > 0.0
    # shorter than the maximum contraction the braid is slack: no push
    assert mk.static_force(0.5e6, e_max + 0.05, AREA, A, B, PTH) == 0.0
    # below the threshold pressure the bladder is not on the braid: no force at any length
    for eps in (0.0, 0.1, 0.3):
        assert mk.static_force(0.9 * PTH, eps, AREA, A, B, PTH) == 0.0
    # at the rest length the ideal braid gives pi r0^2 (p - p_th) (a - b) (Tondu-Lopez eq. at eps = 0)
    assert mk.static_force(0.6e6, 0.0, AREA, A, B, PTH) == pytest.approx(AREA * (0.6e6 - PTH) * (A - B), rel=1e-14)


def test_force_proportional_to_pressure_above_threshold_at_fixed_length():
    for eps in (0.05, 0.2, 0.35):
        f = [mk.static_force(p, eps, AREA, A, B, PTH) for p in (0.1e6, 0.3e6, 0.55e6)]
        g = [fi / (p - PTH) for fi, p in zip(f, (0.1e6, 0.3e6, 0.55e6))]
        assert g[0] > 0 and g[1] == pytest.approx(g[0], rel=1e-12) and g[2] == pytest.approx(g[0], rel=1e-12)


def test_force_is_the_virtual_work_of_the_braid_volume():
    """F = -(p - p_th) dV/dL with the volume of the same braid geometry (Chou & Hannaford 1996), by central
    differences of V, independent of the force formula; dV/deps agrees with it too."""
    p = 0.4e6
    for eps in (0.02, 0.15, 0.3):
        h = 1e-6
        dVdL = -(mk.volume(eps + h, AREA, L0, C2, S2) - mk.volume(eps - h, AREA, L0, C2, S2)) / (2 * h) / L0
        assert mk.static_force(p, eps, AREA, A, B, PTH) == pytest.approx(-(p - PTH) * dVdL, rel=1e-7)
        assert mk.dvolume_deps(eps, AREA, L0, C2, S2) == pytest.approx(-dVdL * L0, rel=1e-7)
    # the volume is largest at the maximum contraction
    e = mk.eps_max(ALPHA0)
    assert mk.dvolume_deps(e, AREA, L0, C2, S2) == pytest.approx(0.0, abs=1e-15)


def test_tension_never_pushes():
    """The viscous and friction tensions add to the static one, but the sum is clipped at zero: a muscle
    shortening fast (or a vented one shortening) gives no force at all, never a push."""
    for p, eps, dL in ((0.0, 0.2, -0.5), (0.3e6, 0.37, -2.0), (0.0, 0.1, 0.3), (0.55e6, 0.2, -0.01)):
        fs, fv, ff = mk.tension_parts(p, eps, dL, AREA, A, B, PTH, 2e-3, 600.0, 1.0, 0.01, 1.5)
        assert fs + fv + ff >= 0.0
        if fs + fv + ff == 0.0:
            assert fs == fv == ff == 0.0
    # a vented muscle being lengthened resists (the elongating muscle slows the swing leg, paper V-D)
    fs, fv, ff = mk.tension_parts(0.0, 0.1, 0.3, AREA, A, B, PTH, 2e-3, 600.0, 0.0, 0.01, 1.5)
    assert fs == 0.0 and fv > 0.0


def test_length_weight_strongest_near_maximal_extension():
    w_short = mk.length_weight(0.38, 0.38, 0.3, 0.8)
    w_long = mk.length_weight(0.30, 0.38, 0.3, 0.8)
    assert w_short == pytest.approx(0.2) and w_long == pytest.approx(1.8)
    assert mk.length_weight(0.25, 0.38, 0.3, 0.8) == pytest.approx(1.8)  # clipped beyond the range


def test_orifice_flow_choked_subsonic_and_reversal():
    rt, g = mk.R_CO2 * 293.0, mk.GAMMA_CO2
    ae = 1.4e-6
    r_cr = (2 / (g + 1)) ** (g / (g - 1))
    pu = 0.65e6
    # choked: independent of the downstream pressure
    assert mk.orifice_flow(pu, 0.1e6, ae, rt, g) == pytest.approx(mk.orifice_flow(pu, 0.3e6, ae, rt, g), rel=1e-14)
    # continuous at the critical ratio and at the linearised end
    for r in (r_cr, mk.R_LIN):
        lo, hi = mk.orifice_flow(pu, pu * r * (1 - 1e-9), ae, rt, g), mk.orifice_flow(pu, pu * r * (1 + 1e-9), ae, rt, g)
        assert lo == pytest.approx(hi, rel=1e-6)
    # monotone in the downstream pressure, zero at equal pressures, reversed when swapped
    qs = [mk.orifice_flow(pu, pu * r, ae, rt, g) for r in np.linspace(0.5, 1.0, 60)]
    assert all(a >= b for a, b in zip(qs, qs[1:])) and qs[-1] == pytest.approx(0.0, abs=1e-15)
    assert mk.orifice_flow(0.3e6, pu, ae, rt, g) == pytest.approx(-mk.orifice_flow(pu, 0.3e6, ae, rt, g), rel=1e-14)
    # the choked mass flux against the textbook value for CO2 (A_e p_u sqrt(g/RT) (2/(g+1))^((g+1)/(2(g-1))))
    q = ae * pu * math.sqrt(g / rt) * (2 / (g + 1)) ** ((g + 1) / (2 * (g - 1)))
    assert mk.orifice_flow(pu, 0.2e6, ae, rt, g) == pytest.approx(q, rel=1e-14)


def test_hip_calibrated_to_the_paper_and_torque_slope_agrees(params):
    """The hip geometry gives the paper's 5 N m/rad at 0.6 MPa; the torque that joint_forces produces has that
    slope at the setpoint (finite difference of the generalized force, an independent path)."""
    assert hip_stiffness(params, 0.6e6) == pytest.approx(5.0, rel=1e-12)
    m = MikeModel(replace(params, mus_c_p=0.0, mus_c_v=0.0, hip_c0=0.0), pressure_mpa=0.6)
    m.reset()
    y = m.y.copy()
    y[3:6] = 0.0
    y[6:10] = (0.0, 0.6e6, 0.0, 0.0)  # B filled: setpoint +phi_sp (outer pair in front)
    # inner pair stands: phi = q2 - q1; put phi slightly below the setpoint
    sp = params.phi_sp
    h = 1e-5
    tq = []
    for d in (-h, h):
        yy = y.copy()
        yy[0], yy[1], yy[2] = -0.5 * (sp - 2e-3 + d), 0.5 * (sp - 2e-3 + d), 0.5 * (sp - 2e-3 + d)
        Q, _pw = core.joint_forces(yy, m._C)
        tq.append(Q[1] + Q[2])  # hip torque on the swing (outer) leg (Q[1] also carries the knee's reaction)
    k_fd = -(tq[1] - tq[0]) / (2 * h)
    assert k_fd == pytest.approx(hip_stiffness(params, 0.6e6, sp - 2e-3), rel=1e-5)
    assert 4.9 < k_fd < 5.1
    # past the setpoint the filled muscle is slack: no torque pulls the hip back
    yy = y.copy()
    yy[0], yy[1], yy[2] = -0.5 * (sp + 0.05), 0.5 * (sp + 0.05), 0.5 * (sp + 0.05)
    Q, _pw = core.joint_forces(yy, m._C)
    assert Q[1] + Q[2] == pytest.approx(0.0, abs=1e-12)


def test_powers_split_sums_to_the_generalized_power(params, fp55):
    """sum(powers) = Q . dq/dt (the separately booked parts add up to the power of the generalized forces)."""
    m = MikeModel(params, pressure_mpa=0.55)
    ctl = start_closed_loop(m, ic_from_section(fp55["x"], m.pressure))
    checked = 0
    while m.steps == 0 and not m.fallen:
        run_closed_loop(m, ctl, n_steps=1, t_end=m.t + 0.03)
        Q, pw = core.joint_forces(m.y, m._C)
        u = m.y[3:6].copy()
        if m.locked:
            u[2] = u[1]
        assert pw.sum() == pytest.approx(float(Q @ u), rel=1e-9, abs=1e-12)
        assert pw[core.POW_DAMP] <= 1e-12 and pw[core.POW_FRICTION] <= 1e-12
        checked += 1
    assert checked > 10


def test_gas_mass_balance_through_a_walk(params, fp55):
    """Gas in from the regulators = gas vented + change of the gas stored in the four groups, through five
    steps with valve switches, heel strikes and knee strikes, to integrator tolerance."""
    m = MikeModel(params, pressure_mpa=0.55)
    ctl = start_closed_loop(m, ic_from_section(fp55["x"], m.pressure))
    m0 = m.gas_stored_kg()
    worst = 0.0
    while m.steps < 5 and not m.fallen:
        run_closed_loop(m, ctl, n_steps=5, t_end=m.t + 0.05)
        err = (m.gas_stored_kg() - m0) - (m.co2_used_kg - m.gas_vented_kg)
        worst = max(worst, abs(err))
    assert not m.fallen and m.steps == 5
    assert m.co2_used_kg > 1e-4  # ~0.5 g per step goes through
    assert worst < 1e-8 * m.co2_used_kg


def test_two_regulators_fill_their_groups(params):
    """Hip 0.35 / knee 0.55 MPa: the filled hip group settles at the hip regulator, the knee groups at the
    knee regulator; a regulator outside 0.1-0.6 MPa is refused in one line naming the option."""
    from mike_ros.errors import UserError

    m = MikeModel(params, pressure_mpa=0.55, knee_pressure_mpa=0.55)
    m.set_pressure(hip_mpa=0.35)
    assert (m.pressure, m.knee_pressure) == (0.35e6, 0.55e6)
    y = m.y.copy()
    y[3:6] = 0.0
    y[6:10] = 0.0
    dt, t = 1e-4, 0.0
    m._C[core.C_VA:core.C_VD + 1] = (0.0, 1.0, 1.0, 1.0)
    while t < 1.0:  # explicit Euler on the gas only (the mechanism held still)
        dp, _qi, _qo = core.gas_rates(y, m._C)
        assert _qi >= 0.0
        y[6:10] += dt * dp
        t += dt
    assert y[7] == pytest.approx(0.35e6, rel=1e-3) and y[8] == pytest.approx(0.55e6, rel=1e-3)
    assert abs(y[6]) < 1.0  # A vented stays at the atmosphere
    with pytest.raises(UserError, match="--knee-pressure"):
        m.set_pressure(knee_mpa=0.9)


def test_plant_pressure_api_sets_each_regulator():
    """The plant API the sim node uses: pressure sets both regulators, hip/knee one each (they win)."""
    from mike_ros.simulation import make_plant

    plant = make_plant("mike", warm_up=False, pressure_mpa=0.5, knee_pressure_mpa=0.55)
    assert (plant.pressure_pa, plant.knee_pressure_pa) == (0.5e6, 0.55e6)
    plant.set_pressure(0.4e6)
    assert (plant.pressure_pa, plant.knee_pressure_pa) == (0.4e6, 0.4e6)
    plant.set_pressure(None, hip_pa=0.35e6)
    assert (plant.pressure_pa, plant.knee_pressure_pa) == (0.35e6, 0.4e6)
    plant.set_pressure(0.3e6, knee_pa=0.55e6)
    assert (plant.pressure_pa, plant.knee_pressure_pa) == (0.3e6, 0.55e6)
    assert plant.muscles()["regulator_pressure"] == 0.3e6


def test_every_estimate_has_a_plausible_range():
    """The EST values of the muscle, valve and knee sections carry machine-readable ranges that contain them
    (the uncertainty study samples them)."""
    from mike_ros.config import load_yaml
    from mike_ros.models.mike import est_ranges

    r = est_ranges(load_yaml("mike.yaml"))
    for key in ("muscles.hip_rest_radius_mm", "muscles.threshold_pressure_mpa", "muscles.knee_moment_arm_mm",
                "pneumatics.valve_orifice_diameter_mm", "pneumatics.hip_dead_volume_cm3", "hip.setpoint_rad"):
        assert key in r
    for key, (v, lo, hi) in r.items():
        assert lo <= v <= hi and lo < hi, key
