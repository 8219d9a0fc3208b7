#!/usr/bin/env python3
"""Issue 10 item 7: the study that tests the paper's claim, as a script printing JSON.

A thin shell over :mod:`mike_ros.studies.hip_study` (the study's code; the demo report runs the same):
for hip pressures 0.10-0.55 MPa, knee regulator fixed at --knee-pressure and equal to the hip's, whether a
stable gait exists, |lambda|max, the failure on the level floor and after a step-down, the largest
survivable step-down, the launch fraction and the energy source. Prints one JSON object (``rows``);
``--table`` also prints a markdown table on stderr. The rows run on the study engine (--executor,
--scheduler, --workers, --out, --resume). Run with ``nice``. Nothing here is tuned.
"""

import argparse
import dataclasses
import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from mike_ros.models.mike import load_params  # noqa: E402
from mike_ros.studies import engine, hip_study  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pressures", default=",".join(f"{p:.2f}" for p in hip_study.PRESSURES_MPA),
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
    engine.add_engine_args(ap)
    a = ap.parse_args(argv)
    engine_kw = engine.engine_kwargs(a)
    params = load_params(a.config)
    if a.yielding_knee:
        params = dataclasses.replace(params, knee_yield=True)
    pressures = [float(p) for p in a.pressures.split(",")]
    studies = list(hip_study.KNEE_STUDIES) if a.knee == "both" else [a.knee]
    out = hip_study.run(params, pressures, studies, a.knee_pressure, a.h_hi, a.h_tol, tuple(a.launch_grid),
                        out_dir=a.out, config_name=a.config,
                        progress=None if a.quiet else (lambda m: print(m, file=sys.stderr, flush=True)), **engine_kw)
    out["yielding_knee"] = a.yielding_knee
    out["verdicts"] = hip_study.verdicts(out["rows"])
    print(json.dumps(out, indent=1))
    if a.table:
        print(hip_study.markdown(out["rows"]), file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
