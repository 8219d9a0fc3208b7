#!/usr/bin/env python3
"""Issue 10 items 5-6: for each regulator pressure, is there a stable level-floor gait, its |lambda|max,
where its energy comes from (the per-step ledger), its fall margins, and how it fails: on the level floor
(when no gait exists: the classified fall of every start that was tried) and after a step-down (walked
from the fixed point; the classified fall).

Prints one JSON object. Usage: tools/mike_failure_sweep.py [--p-hi 0.55] [--p-lo 0.10] [--step 0.05]
[--step-down 0.001]  (minutes on a shared machine; run with nice -n 10)
"""

import argparse
import json
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from mike_ros.analysis.mike_gait import gait_at, step_down_outcome, step_ledger  # noqa: E402
from mike_ros.models.mike import load_params  # noqa: E402
from mike_ros.studies.hip_study import json_clean as _clean  # noqa: E402  (one JSON-safe-number helper)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--p-hi", type=float, default=0.55)
    ap.add_argument("--p-lo", type=float, default=0.10)
    ap.add_argument("--step", type=float, default=0.05)
    ap.add_argument("--step-down", type=float, default=0.001, help="step-down height [m]")
    ap.add_argument("--config", default="mike.yaml")
    a = ap.parse_args(argv)
    params = load_params(a.config)
    n = int(round((a.p_hi - a.p_lo) / a.step))
    rows = []
    prev = None
    t0 = time.time()
    for i in range(n + 1):
        p = round(a.p_hi - i * a.step, 6)
        nb = [] if prev is None else [prev]
        g = gait_at(params, p, nb)
        row = dict(pressure_mpa=p, gait=g["walks"], found_from=g["source"])
        if g["walks"]:
            fp = g["fp"]
            prev = (p, fp["x"])
            row.update(max_abs_eig=fp["max_abs_eig"], step_time=fp["step_time"], speed=fp["speed"])
            sl = step_ledger(params, p, fp["x"])
            row["ledger_j"] = {k: sl["ledger"][k] for k in ("hip_swing_fwd", "hip_stance_fwd", "knee_extensors",
                                                           "damping", "friction", "heel_strike_loss",
                                                           "knee_strike_loss", "balance")}
            row["margins"] = sl["margins"]
            row["level_floor"] = "walks"
            sd = step_down_outcome(params, p, a.step_down, fp["x"])
            row["step_down"] = dict(height_m=a.step_down, survives=sd["survives"],
                                    fall=None if sd["fall"] is None else
                                    {k: sd["fall"][k] for k in ("mode", "quantity", "value", "margin", "detail")},
                                    steps_after_edge=sd["steps"])
        else:
            row["level_floor"] = dict(reasons=g["reasons"],
                                      hand_launch_fall=None if g["fall"] is None else
                                      {k: g["fall"][k] for k in ("mode", "quantity", "value", "margin")})
            if g["fp"] is not None:
                row["max_abs_eig"] = g["fp"]["max_abs_eig"]
        rows.append(_clean(row))
        print(f"{p:.3f} MPa: gait={g['walks']} ({time.time() - t0:.0f} s)", file=sys.stderr, flush=True)
    json.dump(dict(rows=rows, step_down_m=a.step_down, units="SI (rad, s, m, J, N m)",
                   wall_time_s=time.time() - t0), sys.stdout, indent=1)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
