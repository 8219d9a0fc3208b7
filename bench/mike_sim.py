#!/usr/bin/env python3
"""Mike model speed (JSON on stdout): simulated seconds per wall-clock second over a closed-loop walk.

The pure model (mike_ros.models.mike) with the feet-forward controller in the loop, on level floor at
0.55 MPa, from the config's hand launch, for 60 s of simulated time. Numba compilation is excluded (a
warm-up walk runs first; compiled code is cached on disk anyway). Also reports the factor over the
process's CPU time (``real_time_factor_cpu``), which a loaded shared machine does not dilute, and the
machine's load average when it ran.

Where the time goes (issue 13 item 4): integrator steps (accepted, rejected, event-location trial steps)
and right-hand-side evaluations per simulated second, events and Python round trips (calls into the
compiled integrator) per simulated second, the share of CPU time inside the compiled integrator versus the
Python layer (model events, impacts, controller; from a second, instrumented run), and the compiled
right-hand side's and event functions' cost per call in ns (from a timing loop over states of the walk).
The walk is run --repeat times (default 5; one walk is only ~0.1 s of CPU, so one sample is at the
mercy of a shared machine): the real-time factors are of the median run, the ``*_best`` ones of the fastest.
Usage: bench/mike_sim.py [--duration S] [--pressure MPA] [--sample-dt S] [--repeat N] [--no-breakdown]
  --sample-dt: also stop the integrator every S seconds (like the ROS sim node publishing joint states).
"""

import argparse
import json
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from mike_ros.analysis.mike_gait import run_closed_loop, start_closed_loop  # noqa: E402
from mike_ros.models import mike_core as core  # noqa: E402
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


def integrate_share(params, pressure, duration, sample_dt):
    """CPU share of the compiled integrator in a run with core.integrate wrapped in a CPU-time counter."""
    orig = core.integrate
    spent = [0.0]

    def timed(*a):
        c = time.process_time()
        r = orig(*a)
        spent[0] += time.process_time() - c
        return r

    core.integrate = timed
    try:
        m, _wall = run(params, pressure, duration, sample_dt)
    finally:
        core.integrate = orig
    return spent[0] / m.bench_cpu_s


def compiled_costs(params, pressure):
    """ns per call of the compiled right-hand side, event functions and Dormand-Prince step, averaged over
    states sampled every 0.1 s of a walk (CPU time of a compiled loop)."""
    m = MikeModel(params, pressure_mpa=pressure)
    L = params.launch
    ctl = start_closed_loop(m, InitialCondition(theta=L["theta_rad"], theta_dot=L["theta_dot_rad_s"],
                                                swing_rate=L["swing_rate_rad_s"]))
    states = []
    t = 0.0
    while t < 3.0 and not m.fallen:
        t += 0.1
        run_closed_loop(m, ctl, t_end=t)
        states.append((m.y.copy(), m.locked, m._C.copy()))
    out = {}
    for name in ("rhs", "events", "dopri_step"):
        tot = 0.0
        n = 2000
        for y, locked, C in states:
            tot += _cost_loop(name, y, locked, m._P, C, m._fx, m._fh, n)
        out[name] = tot / (n * len(states)) * 1e9
    return out


def _cost_loop(name, y, locked, P, C, fx, fh, n):
    loop = _LOOPS.get(name)
    if loop is None:
        loop = _LOOPS[name] = _make_loop(name)
    loop(y.copy(), locked, P, C, fx, fh, 2)
    c = time.process_time()
    loop(y.copy(), locked, P, C, fx, fh, n)
    return time.process_time() - c


_LOOPS = {}


def _make_loop(name):
    from numba import njit

    @njit
    def loop(y, locked, P, C, fx, fh, n):
        a, free = np.zeros(4), np.zeros(4)
        K = np.empty((7, core.NY))
        yt = np.empty(core.NY)
        y5 = np.empty(core.NY)
        err = np.empty(core.NY)
        ev = np.empty(core.NEV)
        core._rhs_into(y, locked, P, C, True, K, 0, a, free)
        acc = 0.0
        for i in range(n):
            y[0] += 1e-15  # a new state each call (nothing can be hoisted out of the loop)
            if name == "rhs":
                core._rhs_into(y, locked, P, C, False, K, 0, a, free)
                acc += K[0, 3]
            elif name == "events":
                core._events_into(y, locked, P, C, fx, fh, a, free, ev)
                acc += ev[0]
            else:
                core._dopri_into(y, 1e-3, locked, P, C, True, K, yt, y5, err, a, free)
                acc += y5[3]
        return acc

    return loop


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--pressure", type=float, default=0.55)
    ap.add_argument("--sample-dt", type=float, default=0.0)
    ap.add_argument("--repeat", type=int, default=5, help="measured walks (median and best are reported)")
    ap.add_argument("--no-breakdown", action="store_true", help="skip the instrumented run and the cost loops")
    a = ap.parse_args()
    params = load_params()
    run(params, a.pressure, 2.0, a.sample_dt)  # warm-up (JIT)
    runs = [run(params, a.pressure, a.duration, a.sample_dt) for _ in range(max(1, a.repeat))]
    walls = sorted(w for _m, w in runs)
    cpus = sorted(m_.bench_cpu_s for m_, _w in runs)
    m = runs[0][0]
    wall = walls[len(walls) // 2]
    m.bench_cpu_s = cpus[len(cpus) // 2]
    # real_time_factor_cpu: the same over this process's CPU time, i.e. without the time the shared machine
    # gave to other processes (on a loaded 2-core VM the wall-clock figure mostly measures the others)
    out = {"real_time_factor": m.t / wall, "real_time_factor_cpu": m.t / m.bench_cpu_s, "cpu_s": m.bench_cpu_s,
           "simulated_s": m.t, "wall_s": wall, "steps": m.steps,
           "fell": m.fallen, "integrator_steps": m.nsteps_integrator, "pressure_mpa": a.pressure,
           "sample_dt": a.sample_dt, "repeats": len(runs),
           "real_time_factor_best": m.t / walls[0], "real_time_factor_cpu_best": m.t / cpus[0]}
    T = m.t
    nstep = m.nsteps_integrator + m.nrejected_integrator + m.nlocate_integrator
    out.update({
        "rejected_steps": m.nrejected_integrator, "event_location_steps": m.nlocate_integrator,
        "integrator_calls": m.ncalls_integrator,
        "accepted_steps_per_sim_s": m.nsteps_integrator / T, "all_steps_per_sim_s": nstep / T,
        # 6 stages per Dormand-Prince step (first same as last) and one to start each call
        "rhs_evaluations_per_sim_s": (6 * nstep + m.ncalls_integrator) / T,
        "heel_strikes_per_sim_s": m.steps / T, "integrator_calls_per_sim_s": m.ncalls_integrator / T,
        "cpu_us_per_accepted_step": m.bench_cpu_s / max(1, m.nsteps_integrator) * 1e6,
        "load_average_1_5_15": [round(v, 2) for v in os.getloadavg()],
    })
    if not a.no_breakdown:
        share = integrate_share(params, a.pressure, a.duration, a.sample_dt)
        out["cpu_share"] = {"compiled_integrator": share, "python_layer": 1.0 - share}
        out["compiled_ns_per_call"] = compiled_costs(params, a.pressure)
    json.dump(out, sys.stdout)
    sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
