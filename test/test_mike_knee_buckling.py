"""Mike's stance knee is held straight only by its extensor (issue 4's pressure threshold): the holding
torque the locked stance leg needs, the torque balance it comes from, and the buckle below the threshold."""

import math
from dataclasses import replace

import numpy as np
import pytest

from mike_ros.analysis.mike_gait import (Fell, fixed_point, ic_from_section, pressure_threshold, run_closed_loop,
                                         start_closed_loop)
from mike_ros.errors import UserError
from mike_ros.models import mike_core as core
from mike_ros.models.mike import MikeModel, params_from_config
from mike_ros.models.mike_eom_generated import float_kinematics


@pytest.fixture(scope="module")
def params(params):
    """These tests are about the locked stance knee whose buckle ends the walk (knee.stance_knee_yields:
    false); the default knee yields instead (test_mike_yielding_knee.py)."""
    return replace(params, knee_yield=False)


@pytest.fixture(scope="module")
def fp55(params):
    return fixed_point(params, 0.55)


def body_accelerations(m):
    """(kinematics at t, CoM accelerations (5, 2), angular accelerations (5)) of the five bodies, by central
    differences of the floating-coordinate velocities along the model's own accelerations."""
    p = m.params
    y = m.y
    a, _f, _pw = core.accelerations(y, m.locked, m._P, m._C)
    q1, u1 = y[0], y[3]
    lR = p.leg_length - p.R
    pdd = np.array([(-p.R - lR * math.cos(q1)) * a[0] + lR * math.sin(q1) * u1**2,
                    -lR * math.sin(q1) * a[0] - lR * math.cos(q1) * u1**2, a[0], a[0], a[1], a[2]])
    pf, pd = m.embed()
    dt = 1e-6
    kp = float_kinematics(pf + pd * dt, pd + pdd * dt, m._P).reshape(5, 7)
    km = float_kinematics(pf - pd * dt, pd - pdd * dt, m._P).reshape(5, 7)
    k0 = float_kinematics(pf, pd, m._P).reshape(5, 7)
    return pf, k0, (kp[:, 4:6] - km[:, 4:6]) / (2 * dt), (kp[:, 6] - km[:, 6]) / (2 * dt)


def cross(r, f):
    return r[0] * f[1] - r[1] * f[0]


def test_knee_moment_balances_the_stance_shank(params, fp55):
    """Torque balance invariant: the generated holding moment (upper body's angular-momentum balance about
    the stance knee) equals the one from the stance shank's own balance with the ground reaction (total
    momentum rate) acting at the rolling contact point: two independent routes, mid-swing with the swing
    knee free and just after heel strike."""
    m = MikeModel(params, pressure_mpa=0.55)
    ctl = start_closed_loop(m, ic_from_section(fp55["x"], m.pressure))
    g = np.array([0.0, -params.g])
    checked = 0
    for t in (0.0, 0.12, 0.25, 0.4):
        if t > 0:
            run_closed_loop(m, ctl, n_steps=1, t_end=t)
        assert not m.fallen and m.steps == 0
        pf, k0, acc, alpha = body_accelerations(m)
        F = sum(k0[i, 0] * (acc[i] - g) for i in range(5))  # ground reaction on the walker
        K = np.array([pf[0] + params.l_t * math.sin(pf[2]), pf[1] - params.l_t * math.cos(pf[2])])
        contact = np.array([m.points()["stance_foot"][0], m.h_st])
        i = 2  # stance shank: -M_k + ground reaction moment = its angular-momentum rate about the knee
        mk_shank = cross(contact - K, F) - cross(k0[i, 2:4] - K, k0[i, 0] * (acc[i] - g)) - k0[i, 1] * alpha[i]
        demand, supply = m.stance_knee_hold()
        assert demand == pytest.approx(-mk_shank, abs=1e-6)
        assert supply == pytest.approx(core.knee_hold_torque(m.y[9], m._C), rel=1e-12)
        checked += (not m.locked)
    assert checked >= 1  # at least one sample with the swing knee free


def test_stance_knee_holds_over_the_055_gait(params, fp55):
    """At 0.55 MPa the extensor holds the stance knee over the whole step with ~1 N m to spare; the extending
    demand peaks just after heel strike (ground reaction behind the knee of the forward-tilted shank)."""
    q = replace(params, knee_buckling=False)
    m = MikeModel(q, pressure_mpa=0.55)
    ctl = start_closed_loop(m, ic_from_section(fp55["x"], m.pressure))
    d0, s0 = m.stance_knee_hold()
    rows = []
    while m.steps == 0 and not m.fallen:
        rows.append(m.stance_knee_hold())
        run_closed_loop(m, ctl, n_steps=1, t_end=m.t + 0.002)
    d, s = np.array(rows).T
    assert 0.3 < d0 < 1.0 and d0 == pytest.approx(d.max())
    assert d.min() < 0.0  # part of the step the hyperextension stop takes the load
    assert (s - d).min() > 0.9
    assert fp55["stable"]


def test_buckles_below_threshold_not_above(params):
    """0.2 MPa: stable gait with the buckling knee. 0.125 MPa: the same gait exists with the idealised
    always-locked knee, but its heel strike asks more of the extensor than it gives: the knee buckles."""
    x = None
    for pr in (0.55, 0.45, 0.35, 0.275, 0.2):  # continuation down the branch
        fp = fixed_point(params, pr, x0=x)
        x = fp["x"]
    assert fp["stable"] and fp["converged"]
    locked = replace(params, knee_buckling=False)
    fp_l = fixed_point(locked, 0.15, x0=fp["x"])
    fp_l = fixed_point(locked, 0.125, x0=fp_l["x"])
    assert fp_l["stable"]
    m = MikeModel(params, pressure_mpa=0.125)
    ctl = start_closed_loop(m, ic_from_section(fp_l["x"], m.pressure))
    d, s = m.stance_knee_hold()
    assert d > s
    run_closed_loop(m, ctl, n_steps=3)
    assert m.fallen and "stance knee buckled" in m.fall_reason and m.steps == 0
    with pytest.raises(Fell, match="stance knee buckled"):
        fixed_point(params, 0.125, x0=fp_l["x"])


def test_threshold_and_its_sensitivity_to_the_extensor(params):
    """The threshold (~0.158 MPa with the estimated extensor, paper: 0.35 MPa) is set by knee buckling and
    scales with the extensor's force: half the extensor cross-section (half its force and volume) moves it
    to ~0.39 MPa."""
    thr = pressure_threshold(params, step=0.05, tol=0.005)
    assert 0.13 < thr["threshold_mpa"] < 0.17 and "stance knee buckled" in thr["reason"]
    weak = pressure_threshold(replace(params, mus_knee_r0=params.mus_knee_r0 * 0.5 ** 0.5), step=0.05, tol=0.005)
    assert 0.34 < weak["threshold_mpa"] < 0.42 and "stance knee buckled" in weak["reason"]


def test_config_buckling_flag_validated():
    from mike_ros.config import load_yaml

    cfg = load_yaml("mike.yaml")
    assert params_from_config(cfg).knee_buckling is True
    cfg["knee"]["stance_knee_can_buckle"] = 2
    with pytest.raises(UserError, match="stance_knee_can_buckle"):
        params_from_config(cfg)
    cfg["knee"]["stance_knee_can_buckle"] = False
    assert params_from_config(cfg).knee_buckling is False
