#!/usr/bin/env python3
"""Mike model speed (JSON on stdout): simulated seconds per wall-clock second over a closed-loop walk.

The pure model (mike_ros.models.mike) with the feet-forward controller in the loop, on level floor at
0.55 MPa, from the config's hand launch, for 60 s of simulated time. Numba compilation is excluded (a
warm-up walk runs first; compiled code is cached on disk anyway). Also reports the factor over the
process's CPU time (``real_time_factor_cpu``), which a loaded shared machine does not dilute.
Usage: bench/mike_sim.py [--duration S] [--pressure MPA] [--sample-dt S]
  --sample-dt: also stop the integrator every S seconds (like the ROS sim node publishing joint states).
"""

import argparse
import json
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from mike_ros.analysis.mike_gait import run_closed_loop, start_closed_loop  # noqa: E402
from mike_ros.models.mike import InitialCondition, MikeModel, load_params  # noqa: E402


def run(params, pressure, duration, sample_dt):
    L = params.launch
    m = MikeModel(params, pressure_mpa=pressure)
    ctl = start_closed_loop(m, InitialCondition(theta=L["theta_rad"], theta_dot=L["theta_dot_rad_s"],
                                                swing_rate=L["swing_rate_rad_s"]))
    t0 = time.perf_counter()
    c0 = time.process_time()
    if sample_dt:
        t = 0.0
        while t < duration and not m.fallen:
            t = min(duration, t + sample_dt)
            run_closed_loop(m, ctl, t_end=t)
            m.joint_state()
    else:
        run_closed_loop(m, ctl, t_end=duration)
    wall = time.perf_counter() - t0
    m.bench_cpu_s = time.process_time() - c0
    return m, wall


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--pressure", type=float, default=0.55)
    ap.add_argument("--sample-dt", type=float, default=0.0)
    a = ap.parse_args()
    params = load_params()
    run(params, a.pressure, 2.0, a.sample_dt)  # warm-up (JIT)
    m, wall = run(params, a.pressure, a.duration, a.sample_dt)
    # real_time_factor_cpu: the same over this process's CPU time, i.e. without the time the shared machine
    # gave to other processes (on a loaded 2-core VM the wall-clock figure mostly measures the others)
    out = {"real_time_factor": m.t / wall, "real_time_factor_cpu": m.t / m.bench_cpu_s, "cpu_s": m.bench_cpu_s,
           "simulated_s": m.t, "wall_s": wall, "steps": m.steps,
           "fell": m.fallen, "integrator_steps": m.nsteps_integrator, "pressure_mpa": a.pressure,
           "sample_dt": a.sample_dt}
    json.dump(out, sys.stdout)
    sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
