#!/usr/bin/env python3
"""Issue 4's pressure threshold: which physical mechanism ends Mike's level gait at low pressure?

Prints one JSON object (about a minute; run with NUMBA_NUM_THREADS=1 nice -n 19 on a shared machine):
  demand_table      along the fixed-point branch (stance knee always locked, so the demand is seen even
                    where it exceeds the supply): the stance knee's peak extending-torque demand over a
                    step vs what its extensor gives, the locked heel-strike impulse at the new stance knee
                    and, if that knee were free during the impulse, its flexion rate and the extra
                    kinetic energy; the impulse the swing knee strike puts on the stance knee;
                    the swing foot's clearance while it passes the stance foot; the largest hip angle
                    (towards the active muscle's setpoint) reached in swing
  threshold         pressure_threshold() with the buckling stance knee (the model default)
  sensitivity       the threshold with the parameters it depends on changed by -50 % / +50 %
Usage: tools/mike_knee_buckling.py [--quick]
"""

import argparse
import json
import math
import os
import sys
import time
from dataclasses import replace

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from mike_ros.analysis.mike_gait import (Fell, fixed_point, ic_from_section, pressure_threshold,  # noqa: E402
                                         run_closed_loop, start_closed_loop)
from mike_ros.models.mike import MPA, MikeModel, load_params, mirrored_pressure_indices  # noqa: E402
from mike_ros.models.mike_eom_generated import float_foot_jac, float_kinematics, float_mass  # noqa: E402


def knee_angular_impulse(P, pf, pd_minus, pd_plus, knee_angle, upper):
    """Angular impulse [N m s, CCW] on the bodies ``upper`` (indices into float_kinematics: 0 hip, 1-2 leg
    a thigh/shank, 3-4 leg b) about the knee at the end of the thigh at angle ``knee_angle``: the change of
    their angular momentum about that (fixed during the impulse) point."""
    k0 = float_kinematics(pf, pd_minus, P).reshape(5, 7)
    k1 = float_kinematics(pf, pd_plus, P).reshape(5, 7)
    lt = P[3]
    K = np.array([pf[0] + lt * math.sin(knee_angle), pf[1] - lt * math.cos(knee_angle)])
    H = 0.0
    for i in upper:
        r = k0[i, 2:4] - K
        dv = k1[i, 4:6] - k0[i, 4:6]
        H += k0[i, 0] * (r[0] * dv[1] - r[1] * dv[0]) + k0[i, 1] * (k1[i, 6] - k0[i, 6])
    return H


def free_knee_heel_strike(m, d):
    """Heel strike with the new stance knee NOT locked during the impulse: its flexion rate after impact
    [rad/s] and the kinetic energy [J] above that of the locked-knee impact."""
    P = m._P
    pf, pdm = d["p_float"], d["pd_minus"]
    M = float_mass(pf, P)
    Jf = float_foot_jac(pf, P)
    J = np.zeros((3, 6))
    J[0] = Jf[2]
    J[0, 5] += m.params.R
    J[1] = Jf[3]
    J[2, 2], J[2, 3] = 1.0, -1.0
    K = np.zeros((9, 9))
    K[:6, :6] = M
    K[:6, 6:] = -J.T
    K[6:, :6] = J
    pdp = np.linalg.solve(K, np.concatenate([M @ pdm, np.zeros(3)]))[:6]
    dE = 0.5 * pdp @ M @ pdp - 0.5 * d["pd_plus"] @ M @ d["pd_plus"]
    return float(pdp[4] - pdp[5]), float(dE)


def step_profile(p, pressure, x, dt=0.0005):
    """One step of the fixed-point gait with the stance knee forced locked: demand/supply and the rest."""
    q = replace(p, knee_buckling=False)
    m = MikeModel(q, pressure_mpa=pressure)
    ctl = start_closed_loop(m, ic_from_section(x, m.pressure))
    rows = []
    knee_imp = []
    lifted, clear = False, math.inf
    max_phi = -math.inf

    def on_event(e):
        if e.kind == "knee_strike":
            y = m.y.copy()
            y[3:6] = e.data["u_minus"]
            pf, pdm = m.embed(y)
            _, pdp = m.embed()
            knee_imp.append(knee_angular_impulse(m._P, pf, pdm, pdp, pf[2], (0, 1, 3, 4)))

    heels = []
    while not heels and not m.fallen:
        d, s = m.stance_knee_hold()
        rows.append((m.t, d, s))
        pts = m.points()
        dx = pts["swing_foot"][0] - pts["stance_foot"][0]
        gap = m._ev()[0]
        if -0.05 < dx < p.phi_min * p.leg_length:
            clear = min(clear, gap)
        js = m.joint_state()
        max_phi = max(max_phi, js["hip"] if m.stance == "inner" else -js["hip"])
        heels = run_closed_loop(m, ctl, n_steps=1, t_end=m.t + dt, on_event=on_event)
    h = heels[0].data
    hs_imp = knee_angular_impulse(m._P, h["p_float"], h["pd_minus"], h["pd_plus"], h["p_float"][4], (0, 1, 2, 3))
    rate, dE = free_knee_heel_strike(m, h)
    r = np.array(rows)
    marg = r[:, 2] - r[:, 1]
    j = int(np.argmin(marg))
    return dict(peak_demand_nm=float(r[:, 1].max()), demand_at_heel_strike_nm=float(r[0, 1]),
                supply_at_heel_strike_nm=float(r[0, 2]), min_margin_nm=float(marg[j]), t_min_margin_s=float(r[j, 0]),
                heel_strike_knee_impulse_nms=float(hs_imp), free_knee_flexion_rate_rad_s=rate,
                free_knee_extra_energy_mj=dE * 1e3, sag_estimate_rad=(dE / float(marg[0]) if marg[0] > 0 else None),
                swing_knee_strike_impulse_at_stance_knee_nms=(knee_imp[0] if knee_imp else None),
                passing_clearance_mm=clear * 1e3, max_hip_angle_rad=float(max_phi), setpoint_rad=p.phi_sp)


def demand_table(p, pressures):
    rows = []
    x = None
    q = replace(p, knee_buckling=False)
    for pr in pressures:
        try:
            fp = fixed_point(q, pr, x0=x)
        except Fell as exc:
            rows.append(dict(pressure_mpa=pr, gait=str(exc)))
            continue
        x = fp["x"]
        row = dict(pressure_mpa=pr, max_abs_eig=round(fp["max_abs_eig"], 4), step_time=round(fp["step_time"], 4),
                   p_knee_stance_at_heel_strike_mpa=round(fp["x"][6] / MPA, 4))
        row.update({k: (round(v, 5) if isinstance(v, float) else v) for k, v in step_profile(p, pr, x).items()})
        rows.append(row)
    return rows


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    a = ap.parse_args()
    t0 = time.time()
    base = load_params()
    out = {}
    step = 0.05 if a.quick else 0.025
    pressures = [round(0.55 - step * i, 4) for i in range(int(round(0.45 / step)) + 1)]
    out["demand_table"] = demand_table(base, pressures)
    thr = pressure_threshold(base)
    out["threshold"] = dict(threshold_mpa=thr["threshold_mpa"], reason=thr["reason"],
                            branch=[(b[0], round(b[1], 4)) for b in thr["branch"]])
    out["threshold_always_locked_knee"] = pressure_threshold(replace(base, knee_buckling=False))["threshold_mpa"]
    variants = {
        "knee_extensor_precontraction": ("knee_precontraction",),
        "knee_passive_preload": ("knee_kp0",),
        "knee_moment_arm": ("knee_moment_arm",),
        "valve_orifice_area": ("valve_ae_fill", "valve_ae_vent"),
        "knee_release_s": ("knee_release_s",),
        "foot_radius": ("R",),
        "hip_setpoint": ("phi_sp",),
        "muscle_damping": ("mus_c_p", "mus_c_v"),
    }
    sens = {}
    for name, keys in variants.items():
        row = {}
        for f in (0.5, 1.5):
            v = replace(base, **{k: getattr(base, k) * f for k in keys})
            try:
                r = pressure_threshold(v)
                row[f"x{f}"] = r["threshold_mpa"] if r["threshold_mpa"] is not None else f"no gait at 0.55: {r['reason']}"
            except Exception as exc:  # noqa: BLE001 - report whatever ended it
                row[f"x{f}"] = f"error: {exc}"
        sens[name] = row
    # the McKibben threshold pressure (bladder elasticity) of every muscle, the geometry kept
    for p0 in (0.01, 0.06):
        v = replace(base, mus_p_th=p0 * MPA)
        r = pressure_threshold(v)
        sens[f"mckibben_threshold_{p0}MPa"] = (r["threshold_mpa"] if r["threshold_mpa"] is not None
                                               else f"no gait at 0.55: {r['reason']}")
    sens["knee_dry_friction_0.03Nm"] = pressure_threshold(replace(base, knee_f_dry=0.03))["threshold_mpa"]
    out["sensitivity"] = sens
    out["paper_threshold_mpa"] = 0.35
    out["wall_s"] = round(time.time() - t0, 1)
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
