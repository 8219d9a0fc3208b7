#!/usr/bin/env python3
"""Mike's pressure threshold, step-down table and their parameter sensitivity (issue 4's report numbers).

Prints one JSON object. Takes about a minute. Usage: tools/mike_study.py [--quick]
"""

import argparse
import json
import os
import sys
import time
from dataclasses import replace

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from mike_ros.analysis.mike_gait import fixed_point, max_step_down, pressure_threshold, walk  # noqa: E402
from mike_ros.models.mike import InitialCondition, load_params  # noqa: E402


def launch_walks(p, pressure, n=20):
    L = p.launch
    r = walk(p, pressure, n_steps=n, ic=InitialCondition(theta=L["theta_rad"], theta_dot=L["theta_dot_rad_s"],
                                                          swing_rate=L["swing_rate_rad_s"]))
    return not r["fell"]


def step_down_table(p, pressures):
    rows = []
    x = None
    for pr in pressures:
        try:
            fp = fixed_point(p, pr, x0=x)
            x = fp["x"]
            h = max_step_down(p, pr, x_fp=x, h_hi=0.05, tol=1e-4)
            rows.append(dict(pressure_mpa=pr, max_step_down_mm=round(h * 1e3, 2), step_time=fp["step_time"],
                             max_abs_eig=fp["max_abs_eig"]))
        except Exception as exc:  # no gait at this pressure
            rows.append(dict(pressure_mpa=pr, max_step_down_mm=None, error=str(exc)))
    return rows


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    a = ap.parse_args()
    t0 = time.time()
    base = load_params()
    out = {}
    fp = fixed_point(base, 0.55)
    out["fixed_point_055"] = {k: fp[k] for k in ("theta", "theta_dot", "swing_rate", "step_time", "step_length", "speed",
                                                "co2_g_per_s", "max_abs_eig")}
    out["fixed_point_055"]["eigenvalues"] = [[float(v.real), float(v.imag)] for v in fp["eigenvalues"][:3]]
    thr = pressure_threshold(base)
    out["threshold"] = thr
    lows = [round(0.1 + 0.025 * i, 3) for i in range(19)]
    out["hand_launch_walks"] = {str(pr): launch_walks(base, pr) for pr in lows}
    from mike_ros.analysis.mike_gait import launch_basin

    out["launch_basin_fraction"] = {str(pr): launch_basin(base, pr)[0] for pr in
                                    ([0.1, 0.2, 0.3, 0.35, 0.4, 0.5, 0.55, 0.6] if not a.quick else [0.2, 0.55])}
    pressures = [0.55, 0.5, 0.45, 0.4, 0.35, 0.3, 0.25, 0.2, 0.15]
    out["step_down_table"] = step_down_table(base, pressures)
    variants = {
        "knee_release_0.3s": dict(knee_release_s=0.3),
        "knee_release_0.5s": dict(knee_release_s=0.5),
        # valve orifice area x2 / x0.5 (the flows replaced the first-order 50 ms lag)
        "valve_orifice_area_x2": dict(valve_ae_fill=base.valve_ae_fill * 2, valve_ae_vent=base.valve_ae_vent * 2),
        "valve_orifice_area_x0.5": dict(valve_ae_fill=base.valve_ae_fill * 0.5, valve_ae_vent=base.valve_ae_vent * 0.5),
        # knee extensor force x0.5 / x2 (muscle cross-section; its volume scales with it)
        "knee_extensor_x0.5": dict(mus_knee_r0=base.mus_knee_r0 * 0.5 ** 0.5),
        "knee_extensor_x2": dict(mus_knee_r0=base.mus_knee_r0 * 2 ** 0.5),
        "phi_sp_0.25": dict(phi_sp=0.25),
        "phi_sp_0.35": dict(phi_sp=0.35),
        "muscle_damping_x0.5": dict(mus_c_p=base.mus_c_p * 0.5, mus_c_v=base.mus_c_v * 0.5),
        "muscle_damping_uniform": dict(mus_beta=0.0),
        "foot_radius_0.06": dict(R=0.06),
        "knee_passive_spring_x0.5": dict(knee_kp0=base.knee_kp0 * 0.5, knee_kp=base.knee_kp * 0.5),
        "knee_passive_spring_x2": dict(knee_kp0=base.knee_kp0 * 2, knee_kp=base.knee_kp * 2),
        "leg_mass_x1.5": dict(m_t=base.m_t * 1.5, m_s=base.m_s * 1.5, I_t=base.I_t * 1.5, I_s=base.I_s * 1.5,
                              M_h=base.M_h - (base.m_t + base.m_s)),
        "scuff_tolerance_1mm": dict(scuff_tol=0.001),
        "scuff_tolerance_4mm": dict(scuff_tol=0.004),
        # pressure-independent dry friction (config/mike.yaml: estimates 0.05 N m hip, 0.03 N m knee; off)
        "dry_friction_estimate": dict(hip_f_dry=0.05, knee_f_dry=0.03),
        "hip_dry_friction_0.02": dict(hip_f_dry=0.02),
        "hip_dry_friction_0.1": dict(hip_f_dry=0.1),
        "hip_dry_friction_0.2": dict(hip_f_dry=0.2),
        "hip_dry_friction_0.3": dict(hip_f_dry=0.3),
        "knee_dry_friction_0.01": dict(knee_f_dry=0.01),
        "knee_dry_friction_0.1": dict(knee_f_dry=0.1),
        "knee_dry_friction_0.3": dict(knee_f_dry=0.3),
        "muscle_dry_friction_1N": dict(mus_f_dry=1.0),
    }
    if a.quick:
        variants = dict(list(variants.items())[:2])
    sens = {}
    for name, ch in variants.items():
        p = replace(base, **ch)
        try:
            th = pressure_threshold(p, tol=0.005)
            sd = step_down_table(p, [0.55])[0]
        except Exception as exc:
            sens[name] = dict(error=str(exc))
            continue
        sens[name] = dict(threshold_mpa=th["threshold_mpa"], reason=th["reason"], step_down_055_mm=sd.get("max_step_down_mm"),
                          max_abs_eig_055=sd.get("max_abs_eig"),
                          max_abs_eig_lowest=th["branch"][-1][1] if th["branch"] else None,
                          hand_launch_walks={str(pr): launch_walks(p, pr) for pr in (0.3, 0.35, 0.55)})
    out["sensitivity"] = sens
    out["wall_s"] = time.time() - t0
    json.dump(out, sys.stdout, indent=1, default=float)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
