"""Issue 10 item 5 (failure diagnosis) and item 6 (energy ledger): every fall classified by its physics
with its decisive quantity; the three bugs of the issue; the ledger of one step balances."""

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from mike_ros.analysis.mike_gait import (fixed_point, gait_at, ic_from_section, run_closed_loop, start_closed_loop,
                                         step_ledger, walk)
from mike_ros.models import mike_core as core
from mike_ros.models.mike import FALL_MODES, InitialCondition, MikeModel


def test_backward_roll_is_backward_not_a_knee_buckle(capsys):
    """Bug (a): `mike-ros walk --model mike --pressure 0.275 --steps 20 --json` rolled back and was labelled
    "stance knee buckled". Now a roll-back is classified backward (decisive quantity: the stance-leg angle
    at the apex, > 0 = short of mid-stance; margin < 0), whatever fails after it; and a fall labelled a knee
    collapse has the stance leg still moving forward. (With the McKibben muscles the 0.275 MPa launch is a
    genuine collapse: the stance extensor refilling at 0.16 MPa, the stance leg at -0.49 rad/s.)"""
    from mike_ros.cli import main

    rc = main(["walk", "--model", "mike", "--pressure", "0.55", "--theta", "0.2", "--theta-dot", "-0.3",
               "--swing-rate", "-0.3", "--steps", "20", "--json"])
    d = json.loads(capsys.readouterr().out)
    assert rc == 0 and d["fell"]
    f = d["fall"]
    assert f["mode"] == "backward" and f["quantity"] == "stance_leg_apex_rad"
    assert f["value"] > 0 and f["margin"] < 0
    assert "buckled" not in d["fall_reason"] and "backward" in d["fall_reason"]
    assert f["extra"]["kinetic_energy_at_apex_j"] >= 0
    for pr in ("0.275", "0.2"):
        rc = main(["walk", "--model", "mike", "--pressure", pr, "--steps", "20", "--json"])
        d = json.loads(capsys.readouterr().out)
        f = d["fall"]
        if f is not None and f["mode"] == "knee collapse":
            assert f["extra"]["stance_leg_rate_rad_s"] < 0 and f["margin"] <= 1e-9


def test_knee_collapse_names_torque_and_extensor(params, fp55):
    """A stance extensor without pressure cannot hold the knee: with the locked knee (stance_knee_yields
    false) a knee collapse, holding torque > supply. The default knee yields instead, so no locked-knee
    buckle is reported then."""
    m = MikeModel(replace(params, knee_yield=False), pressure_mpa=0.55)
    x = np.array(fp55["x"])
    x[6] = 0.0  # stance-knee extensor empty
    ctl = start_closed_loop(m, ic_from_section(x, m.pressure))
    run_closed_loop(m, ctl, n_steps=1)
    f = m.fall_info
    assert m.fallen and f["mode"] == "knee collapse" and f["quantity"] == "stance_knee_holding_torque_nm"
    assert f["margin"] <= 1e-9 and f["value"] > f["extra"]["extensor_torque_nm"] - 1e-9
    assert "stance knee buckled" in m.fall_reason
    assert params.knee_yield
    m = MikeModel(params, pressure_mpa=0.55)
    run_closed_loop(m, start_closed_loop(m, ic_from_section(x, m.pressure)), n_steps=1)
    assert m.fall_info is None or (m.fall_info["mode"] in FALL_MODES
                                    and m.fall_info["quantity"] != "stance_knee_holding_torque_nm")


def test_running_is_loss_of_compressive_contact(params):
    """Launched so fast that gravity cannot hold the hip on its arc: the normal force is <= 0 at once."""
    m = MikeModel(params, pressure_mpa=0.55)
    ctl = start_closed_loop(m, InitialCondition(theta=0.1, theta_dot=-9.0, swing_rate=-9.0))
    Fx, Fy = m.normal_force()
    assert Fy < 0
    run_closed_loop(m, ctl, n_steps=1)
    assert m.fallen and m.fall_info["mode"] == "running" and m.fall_info["value"] <= 0.0


def test_normal_force_is_the_weight_standing_still(params):
    """Generated ground reaction: a walker at rest, upright, pushes its weight on the floor."""
    m = MikeModel(replace(params, knee_buckling=False), pressure_mpa=0.55)
    m.reset(InitialCondition(theta=0.0, theta_dot=0.0, swing=0.0, swing_rate=0.0))
    m.set_valves(type("V", (), dict(a=False, b=False, c=False, d=False))())
    m.y[6:10] = 0.0
    Fx, Fy = m.normal_force()
    W = params.total_mass * params.g
    assert Fy == pytest.approx(W, rel=1e-9) and abs(Fx) < 1e-9 * W


def test_every_mode_is_known():
    assert set(FALL_MODES) >= {"forward", "backward", "knee collapse", "scuff", "running"}


def test_heel_strike_lead_is_an_angle(params):
    """Bug (c): heel_strike_min_interleg_rad is an angle: the swing foot's arc centre seen from the hip in
    front of the stance foot's. For straight legs it is the inter-leg angle q2 - q1 exactly, whatever the leg
    length (the old test compared a distance / leg length, which is not)."""
    for scale in (1.0, 1.7):
        p = replace(params, l_t=scale * params.l_t, l_s=scale * params.l_s, c_t=scale * params.c_t,
                    c_s=scale * params.c_s, R=scale * params.R)
        m = MikeModel(p, pressure_mpa=0.55)
        for q1, q2 in ((0.2, -0.2), (-0.1, 0.25), (0.03, 0.06)):
            m.reset(InitialCondition(theta=q1, swing=q2, theta_dot=-0.5, swing_rate=0.0))
            assert m.swing_foot_ahead() == pytest.approx(q2 - q1, abs=1e-12)
    # a landing 0.04 rad ahead is a brush (below phi_min = 0.05), 0.06 rad ahead a landing
    assert params.phi_min == pytest.approx(0.05)


def test_ledger_balances_over_the_fixed_point_step(params, fp55):
    """Item 6: over one fixed-point step the works of hip groups A, B, the knee extensors, damping and
    friction minus the heel-strike and knee-strike losses equal the change of mechanical energy (zero at
    a level-floor fixed point), to integrator tolerance."""
    sl = step_ledger(params, 0.55, fp55["x"])
    L = sl["ledger"]
    scale = L["hip_swing_fwd"]
    assert scale > 0.1  # the hip muscle that pulls the swing leg forward drives the gait at 0.55 MPa
    assert abs(L["balance"]) < 1e-8 * scale
    assert abs(L["energy_change"]) < 1e-8 * scale
    assert L["damping"] < 0 and L["friction"] == 0.0
    assert L["heel_strike_loss"] > 0 and L["knee_strike_loss"] > 0
    works = L["hip_a"] + L["hip_b"] + L["knee_extensors"] + L["damping"] + L["friction"]
    assert works == pytest.approx(L["work_total"], abs=1e-15)
    mg = sl["margins"]
    assert mg["stance_knee_hold_margin_min_nm"] > 0 and mg["normal_force_min_n"] > 0
    # the swing foot may brush the floor while it passes (within the scuff tolerance), never deeper
    assert mg["swing_foot_clearance_min_m"] > -params.scuff_tol and mg["stance_leg_rate_min_rad_s"] > 0
    assert 0 < mg["swing_straight_before_heel_strike_s"] < mg["step_time"]


def test_ledger_with_friction_and_off_the_fixed_point(params, fp55):
    """The balance holds off the fixed point too (energy changes) and with dry friction on (negative)."""
    p = replace(params, hip_f_dry=0.05, knee_f_dry=0.03)
    x = np.array(fp55["x"])
    x[1] *= 1.05
    L = step_ledger(p, 0.55, x)["ledger"]
    assert L["friction"] < 0
    assert abs(L["energy_change"]) > 1e-4
    assert abs(L["balance"]) < 1e-8 * abs(L["hip_swing_fwd"])


def test_fixed_point_json_has_ledger_and_margins(capsys):
    from mike_ros.cli import main

    rc = main(["fixed-point", "--model", "mike", "--pressure", "0.55", "--json"])
    d = json.loads(capsys.readouterr().out)
    assert rc == 0 and d["stable"]
    L = d["energy_ledger"]
    for k in ("hip_a", "hip_b", "knee_extensors", "damping", "friction", "heel_strike_loss", "knee_strike_loss",
              "balance"):
        assert math.isfinite(L[k])
    assert abs(L["balance"]) < 1e-8
    assert d["fall_margins"]["stance_knee_hold_margin_min_nm"] > 0


def test_threshold_search_does_not_depend_on_the_path(params):
    """Bug (b): the end of the gait branch, found by fine continuation (0.0025 MPa steps) from 0.2 MPa, lies
    below what a coarse continuation reaches (0.150 MPa had a gait reached from 0.155 that the old search
    missed). The scan-then-refine search (grid from neighbours, guess and launch; bisection; extension by
    fine continuation) from a coarse 0.025 MPa grid finds the same branch end within its tolerance."""
    from mike_ros.analysis.mike_gait import Fell, pressure_threshold

    x = None
    for pr in (0.55, 0.45, 0.35, 0.275, 0.2):  # continuation down the branch
        x = fixed_point(params, pr, x0=x)["x"]
    x200, p_end = x, 0.2
    pr = 0.2
    while pr > 0.11:
        pr = round(pr - 0.0025, 6)
        try:
            fp = fixed_point(params, pr, x0=x)
        except Fell:
            break
        if not (fp["converged"] and fp["stable"]):
            break
        x, p_end = fp["x"], pr
    assert p_end < 0.2
    thr = pressure_threshold(params, p_hi=0.2, step=0.025, p_lo=0.1, tol=0.0025, seeds=[(0.2, x200)])
    assert thr["threshold_mpa"] <= p_end + 0.0025 + 1e-9
    assert thr["threshold_mpa"] >= p_end - 0.0025 - 1e-9 or thr["holes"] == []


def test_sim_core_carries_the_classified_fall():
    """The sim's lockstep core (what the sim node publishes as sim/fall) has mode, quantity, value, margin,
    and the Fall message has the fields."""
    from mike_ros.control.valve_controller import ValveControllerCore
    from mike_ros.msg import Fall
    from mike_ros.simulation import MikePlant, run_closed_loop as sim_loop

    core_ = sim_loop(MikePlant(pressure_mpa=0.275), ValveControllerCore(), steps=20)
    assert core_.fall is not None and core_.fall[0] in FALL_MODES
    fi = core_.fall_info
    assert fi["quantity"] and math.isfinite(fi["value"]) and fi["margin"] <= 1e-9
    m = Fall(mode=core_.fall[0], detail=core_.fall[1], quantity=fi["quantity"], value=fi["value"], margin=fi["margin"])
    assert m.quantity == fi["quantity"] and m.margin == fi["margin"]
