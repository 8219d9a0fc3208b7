"""Mike with McKibben muscles and valve flows (issue 10, items 1-3): the level-floor gait over hip pressures
0.10-0.55 MPa, with the knee regulator equal to the hip's and fixed at 0.55 MPa. Prints JSON.

At each pressure the fixed point is sought from the default guess and, if that falls, from the neighbour's
fixed point (higher pressure); the reported quantities are those of the gait found, or why none was.

    python tools/mike_muscles_scan.py [--pressures 0.55,0.5,...] [--knee equal|0.55]
"""

import argparse
import json
import sys

import numpy as np

from mike_ros.analysis.mike_gait import Fell, fixed_point
from mike_ros.models.mike import MPA, load_params
from mike_ros.models.pneumatics import hip_stiffness


def gait_at(params, hip, knee, x0=None):
    errors = []
    for guess in ([None, x0] if x0 is not None else [None]):
        try:
            fp = fixed_point(params, hip, x0=guess, knee_pressure_mpa=knee)
        except Fell as exc:
            errors.append(str(exc))
            continue
        if fp["converged"]:
            return fp, None
        errors.append("no convergence")
    return None, "; ".join(errors)


def row(params, fp, hip, knee):
    phi_hs = fp["hip_angle_at_heel_strike"]
    return dict(hip_mpa=hip, knee_mpa=knee, gait=True, stable=fp["stable"], max_abs_eig=fp["max_abs_eig"],
                theta=fp["theta"], theta_dot=fp["theta_dot"], swing_rate=fp["swing_rate"],
                step_time_s=fp["step_time"], step_length_m=fp["step_length"], speed_m_s=fp["speed"],
                co2_g_per_s=fp["co2_g_per_s"], vented_g_per_s=fp["co2_vented_g_per_s"],
                hip_angle_at_heel_strike_rad=phi_hs, hip_setpoint_rad=params.phi_sp,
                hip_stiffness_setpoint_nm_rad=hip_stiffness(params, hip * MPA),
                hip_stiffness_at_heel_strike_nm_rad=hip_stiffness(params, hip * MPA, phi_hs),
                pressures_at_heel_strike_mpa=[v / MPA for v in fp["pressures_pa"]])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pressures", default="0.55,0.5,0.45,0.4,0.35,0.3,0.25,0.2,0.15,0.1")
    ap.add_argument("--knee", default="both", help="'equal', a knee pressure in MPa, or 'both' (equal and 0.55)")
    a = ap.parse_args(argv)
    params = load_params()
    ps = [float(v) for v in a.pressures.split(",")]
    cases = ["equal", "0.55"] if a.knee == "both" else [a.knee]
    out = {}
    for case in cases:
        rows, x = [], None
        for hip in ps:
            knee = hip if case == "equal" else float(case)
            fp, why = gait_at(params, hip, knee, x)
            if fp is None:
                rows.append(dict(hip_mpa=hip, knee_mpa=knee, gait=False, reason=why))
            else:
                rows.append(row(params, fp, hip, knee))
                x = fp["x"]
            print(json.dumps(rows[-1]), file=sys.stderr, flush=True)
        out[f"knee_{case}"] = rows
    json.dump(out, sys.stdout, indent=1, default=lambda v: float(v) if isinstance(v, np.floating) else str(v))
    print()


if __name__ == "__main__":
    main()
