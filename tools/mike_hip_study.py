#!/usr/bin/env python3
"""Issue 10 item 7: the study that tests the paper's claim (Wisse et al. 2005, Sections IV-C and V).

The claim: a stiffer hip (higher hip-muscle pressure, Fig. 11's axis) brings the swing leg forward in time,
so Mike does not fall forward after a step-down. For hip pressures 0.10-0.55 MPa, with the knee regulator
fixed at 0.55 MPa and also equal to the hip's, this reports for each pressure:
  - whether a stable level-floor gait exists (from continuation, the default guess or the hand launch:
    :func:`mike_ros.analysis.mike_gait.gait_at`) and its |lambda|max;
  - the classified failure on the level floor (when there is no gait) and after a step-down (the smallest
    step-down that is not survived, from the bisection);
  - the largest survivable step-down [mm] (bisection to ``--h-tol``);
  - the launch fraction: the share of a grid of hand launches (theta x theta_dot, A-frame) that walk 20 steps;
  - the energy source: the per-step ledger at the fixed point (work of the swing-pulling hip group, the other
    hip group, the knee extensors; impact and damping losses), and the swing leg's lead in time at heel strike.
Prints one JSON object (``rows``); ``--table`` also prints a markdown table on stderr. Minutes of CPU;
run with ``nice``. Nothing here is tuned: it reports what the model in config/mike.yaml gives.
"""

import argparse
import dataclasses
import json
import math
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from mike_ros.analysis import mike_gait as mg  # noqa: E402
from mike_ros.models.mike import InitialCondition, load_params  # noqa: E402
from tools.mike_failure_sweep import _clean  # noqa: E402  (JSON-safe numbers: one helper for both tools)


def launch_fraction(params, p_hip, p_knee, n_theta=6, n_theta_dot=6, n_steps=20):
    """Share of hand launches on a theta x theta_dot grid (A-frame: swing rate = stance rate) that walk."""
    ok = 0
    for thd in np.linspace(-0.3, -1.5, n_theta_dot):
        for th in np.linspace(0.08, 0.30, n_theta):
            r = mg.walk(params, p_hip, n_steps=n_steps, knee_pressure_mpa=p_knee,
                        ic=InitialCondition(theta=float(th), theta_dot=float(thd), swing_rate=float(thd)))
            ok += not r["fell"]
    return ok / (n_theta * n_theta_dot)


def step_down_limit(params, p_hip, p_knee, x_fp, h_hi, h_tol):
    """Largest survived step-down [m] (bisection) and the classified fall at the smallest failing one."""
    kp = dict(knee_pressure_mpa=p_knee)
    r = mg.step_down_outcome(params, p_hip, h_hi, x_fp, **kp)
    if r["survives"]:
        return h_hi, None, None
    lo, hi, fall_hi = 0.0, h_hi, r["fall"]
    while hi - lo > h_tol:
        mid = 0.5 * (lo + hi)
        r = mg.step_down_outcome(params, p_hip, mid, x_fp, **kp)
        if r["survives"]:
            lo = mid
        else:
            hi, fall_hi = mid, r["fall"]
    return lo, hi, fall_hi


def row(params, p_hip, p_knee, neighbours, h_hi, h_tol, launch_grid):
    t0 = time.perf_counter()
    g = mg.gait_at(params, p_hip, neighbours=neighbours, knee_pressure_mpa=p_knee)
    out = {"hip_pressure_mpa": p_hip, "knee_pressure_mpa": p_knee, "gait": bool(g["walks"])}
    fp = g["fp"]
    if g["walks"]:
        out["max_abs_eigenvalue"] = fp["max_abs_eig"]
        out["theta"], out["theta_dot"] = float(fp["x"][0]), float(fp["x"][1])
        out["step_time_s"] = fp.get("step_time")
        try:
            sl = mg.step_ledger(params, p_hip, fp["x"], knee_pressure_mpa=p_knee)
            L, M = sl["ledger"], sl["margins"]
            out["ledger_j"] = {k: L[k] for k in ("hip_swing_fwd", "hip_stance_fwd", "knee_extensors", "damping",
                                                  "friction", "heel_strike_loss", "knee_strike_loss", "balance")}
            inputs = {"hip (swing-pulling group)": L["hip_swing_fwd"], "hip (other group)": L["hip_stance_fwd"],
                      "knee extensors": L["knee_extensors"]}
            out["energy_source"] = max(inputs, key=inputs.get)
            out["swing_straight_before_heel_strike_s"] = M["swing_straight_before_heel_strike_s"]
            out["hip_angle_at_heel_strike_rad"] = M["hip_angle_at_heel_strike_rad"]
            out["stance_knee_hold_margin_min_nm"] = M["stance_knee_hold_margin_min_nm"]
        except Exception as exc:  # a fixed point whose own step falls: say so, do not hide it
            out["ledger_error"] = str(exc)
        lo, hi, fall = step_down_limit(params, p_hip, p_knee, fp["x"], h_hi, h_tol)
        out["max_step_down_mm"] = 1e3 * lo
        out["step_down_failure"] = fall
        out["first_failing_step_down_mm"] = None if hi is None else 1e3 * hi
    else:
        out["level_floor_failure"] = g["fall"]
        out["reasons"] = g["reasons"]
    out["launch_fraction"] = launch_fraction(params, p_hip, p_knee, *launch_grid)
    out["seconds"] = time.perf_counter() - t0
    return out, (fp["x"] if g["walks"] else None)


def _mode(f):
    if not f:
        return "-"
    if isinstance(f, dict):
        return f.get("mode") or f.get("reason") or str(f)
    return str(f)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pressures", default="0.55,0.50,0.45,0.40,0.35,0.30,0.25,0.20,0.15,0.10",
                    help="hip pressures [MPa], visited high to low (continuation)")
    ap.add_argument("--knee", choices=["fixed", "equal", "both"], default="both",
                    help="knee regulator fixed at --knee-pressure, equal to the hip's, or both studies")
    ap.add_argument("--knee-pressure", type=float, default=0.55)
    ap.add_argument("--h-hi", type=float, default=0.02, help="upper end of the step-down bisection [m]")
    ap.add_argument("--h-tol", type=float, default=5e-5, help="step-down resolution [m]")
    ap.add_argument("--launch-grid", type=int, nargs=2, default=[6, 6], metavar=("N_THETA", "N_THETA_DOT"))
    ap.add_argument("--config", default="mike.yaml", help="model parameter file (config/ name or path)")
    ap.add_argument("--yielding-knee", action="store_true",
                    help="let the stance knee yield and re-lock (knee.stance_knee_yields) instead of buckle = fall")
    ap.add_argument("--table", action="store_true", help="also print a markdown table on stderr")
    a = ap.parse_args(argv)
    params = load_params(a.config)
    if a.yielding_knee:
        params = dataclasses.replace(params, knee_yield=True)
    pressures = [float(p) for p in a.pressures.split(",")]
    studies = ["fixed", "equal"] if a.knee == "both" else [a.knee]
    rows = []
    for study in studies:
        prev = []
        for p in pressures:
            pk = a.knee_pressure if study == "fixed" else p
            r, x = row(params, p, pk, prev, a.h_hi, a.h_tol, tuple(a.launch_grid))
            r["knee_study"] = study
            rows.append(r)
            prev = [(p, x)] if x is not None else prev
            print(f"{study} knee: hip {p:.2f} MPa: gait {r['gait']}, step-down {r.get('max_step_down_mm')}, "
                  f"{r['seconds']:.0f} s", file=sys.stderr, flush=True)
    out = {"rows": _clean(rows), "h_tol_m": a.h_tol, "launch_grid": a.launch_grid, "config": a.config,
           "yielding_knee": a.yielding_knee}
    print(json.dumps(out, indent=1))
    if a.table:
        print(markdown(rows), file=sys.stderr)
    return 0


def markdown(rows):
    head = ("| knee | hip p (MPa) | gait | \\|lambda\\|max | level-floor failure | max step-down (mm) | "
            "failure after step-down | launch fraction | energy source |")
    lines = [head, "|" + "---|" * 9]
    for r in rows:
        lam = r.get("max_abs_eigenvalue")
        sd = r.get("max_step_down_mm")
        lines.append(f"| {r['knee_study']} {r['knee_pressure_mpa']:.2f} | {r['hip_pressure_mpa']:.2f} | "
                     f"{'stable' if r['gait'] else 'none'} | {'-' if lam is None else f'{lam:.3f}'} | "
                     f"{_mode(r.get('level_floor_failure'))} | {'-' if sd is None else f'{sd:.2f}'} | "
                     f"{_mode(r.get('step_down_failure'))} | {r['launch_fraction']:.2f} | "
                     f"{r.get('energy_source', '-')} |")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
