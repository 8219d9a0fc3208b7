#!/usr/bin/env python3
"""A peer, side by side (issue 13): Drake's compass gait and our Mike model configured as the same walker.

Drake: ``pydrake.examples.CompassGait`` with its default parameters (hip 10 kg, legs 5 kg with their centre
of mass 0.5 m from the hip, leg length 1 m, g = 9.81, slope 0.0525 rad; point-mass legs), simulated with its
own hybrid simulator (witness function for the foot collision) from the underactuated textbook's start
(stance 0, swing 0, rates 0.4, -2) to its limit cycle. Ours: :class:`mike_ros.models.mike.MikeModel` with the
knees locked, point feet (R = 0), each leg a point mass (5 kg at the knee, which sits 0.5 m below the hip;
a negligible shank), the same hip mass, slope and gravity, and no actuation (every muscle and damper
coefficient zero). Both run to their limit cycle; printed: both post-impact fixed points in Drake's
coordinates (absolute leg angles from the vertical, Drake's sign), the step periods, and each simulator's
real-time factor at matched accuracy (the loosest setting whose fixed point is within 1e-8 of the
simulator's own tightest run). Drake's accuracy must be set on its integrator too: the context's accuracy
alone left the integrator at its default, and the cycle came out 5e-5 off (found while writing this bench).

Our frame measures angles from the slope normal with the opposite sign: drake = slope - ours.
Prints one JSON object. Needs ``requirements/peers.txt`` (``make bench-peers`` installs it into .venv).
"""

import argparse
import dataclasses
import json
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

SLOPE = 0.0525
DRAKE_START = (0.0, 0.0, 0.4, -2.0)


def drake_cycle(duration, accuracy):
    """Post-impact states (stance, swing, stancedot, swingdot) and impact times of Drake's compass gait."""
    from pydrake.examples import CompassGait
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder, EventStatus
    from pydrake.systems.primitives import ConstantVectorSource

    b = DiagramBuilder()
    cg = b.AddSystem(CompassGait())
    u = b.AddSystem(ConstantVectorSource([0.0]))
    b.Connect(u.get_output_port(0), cg.get_input_port(0))
    sim = Simulator(b.Build())
    ctx = sim.get_mutable_context()
    ctx.SetAccuracy(accuracy)
    integ = sim.get_mutable_integrator()  # the context's accuracy alone does not reach an initialised integrator
    integ.set_target_accuracy(accuracy)
    cgc = cg.GetMyContextFromRoot(ctx)
    cgc.get_mutable_continuous_state_vector().SetFromVector(list(DRAKE_START))
    slope = cgc.get_numeric_parameter(0).slope()
    armed = [True]

    def at_collision(root):
        # stop at the end of the step whose witness isolated the collision (the reset is applied at the start
        # of the next step): then the pre- and post-impact states can both be read exactly
        x = cg.GetMyContextFromRoot(root).get_continuous_state_vector().CopyToVector()
        if armed[0] and root.get_time() > 0.0 and x[1] < x[0] and abs(2 * slope - x[0] - x[1]) < max(1e-9, 10 * accuracy):
            armed[0] = False
            return EventStatus.ReachedTermination(cg, "collision")
        return EventStatus.Succeeded()

    sim.set_monitor(at_collision)
    impacts = []
    wall0 = time.perf_counter()
    while ctx.get_time() < duration:
        st = sim.AdvanceTo(duration)
        if st.reason() != st.ReturnReason.kReachedTerminationCondition:
            break
        ti = ctx.get_time()
        pre = cgc.get_continuous_state_vector().CopyToVector()
        dt = 1e-12
        while True:  # the pending reset happens at the start of the next (tiny) step
            sim.AdvanceTo(ti + dt)
            x = cgc.get_continuous_state_vector().CopyToVector()
            if abs(x[0] - pre[1]) < 1e-6:
                break
            dt *= 2
        impacts.append((ti, x.copy()))
        armed[0] = True
    wall = time.perf_counter() - wall0
    return impacts, ctx.get_time(), wall


def mike_compass_params(rtol):
    """Our Mike model configured as Drake's compass gait (see the module doc)."""
    from mike_ros.models.mike import load_params

    p = load_params()
    zero = {f.name: 0.0 for f in dataclasses.fields(p)
            if f.name.startswith(("hip_", "knee_")) and isinstance(getattr(p, f.name), float)
            and f.name not in ("knee_release_s", "knee_land_tol", "knee_psi_ref")}  # timers, tolerances, and
    # the knee muscles' loss-weighting flexion (must be positive; no effect with the muscles off)
    return dataclasses.replace(
        p, M_h=10.0, m_t=5.0, m_s=1e-9, l_t=0.5, l_s=0.5, c_t=0.5, c_s=0.0, I_t=0.0, I_s=0.0, R=0.0, g=9.81,
        gamma=SLOPE, knees_locked=True, knee_buckling=False, scuff_tol=-1.0, rtol=rtol, atol=rtol * 1e-2,
        max_step_time=5.0, fall_angle=1.2, **zero)


def mike_cycle(duration, rtol, start):
    """Post-impact states of our model in Drake's coordinates, impact times, simulated time and wall time."""
    from mike_ros.models.mike import InitialCondition, MikeModel

    m = MikeModel(mike_compass_params(rtol))
    st, sw, wst, wsw = start  # Drake coordinates -> ours: angle = slope - drake, rate = -drake rate
    m.reset(InitialCondition(stance="inner", theta=SLOPE - st, theta_dot=-wst, swing=SLOPE - sw, swing_rate=-wsw,
                             pressures=(0.0, 0.0, 0.0, 0.0)))
    impacts = []
    wall0 = time.perf_counter()
    while m.t < duration and not m.fallen:
        for ev in m.advance(duration):
            if ev.kind == "heel_strike":
                y = m.y
                impacts.append((ev.t, np.array([SLOPE - y[0], SLOPE - y[1], -y[3], -y[4]])))
    wall = time.perf_counter() - wall0
    return impacts, m.t, wall, m.fall_reason


def fixed_point(impacts):
    x = impacts[-1][1]
    return ({"stance": float(x[0]), "swing": float(x[1]), "stancedot": float(x[2]), "swingdot": float(x[3])},
            float(impacts[-1][0] - impacts[-2][0]))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=30.0, help="simulated seconds (the cycle converges by ~20 s)")
    a = ap.parse_args()
    try:
        import pydrake  # noqa: F401
    except ImportError:
        print("bench/peers.py: error: pydrake is not installed: run 'make bench-peers' (requirements/peers.txt)",
              file=sys.stderr)
        return 2
    out = {"peer": "pydrake.examples.CompassGait", "parameters": {
        "mass_hip_kg": 10.0, "mass_leg_kg": 5.0, "leg_length_m": 1.0, "leg_com_from_hip_m": 0.5, "g": 9.81,
        "slope_rad": SLOPE}}
    runs = {}
    ladders = {"drake": (1e-11, 1e-10, 1e-9, 1e-8), "mike_ros": (1e-12, 1e-10, 1e-9, 1e-8)}
    for acc in ladders["drake"]:
        runs[("drake", acc)] = drake_cycle(a.duration, acc)
    mike_compass_params(1e-9)  # validates
    from mike_ros.models.mike import MikeModel

    MikeModel(mike_compass_params(1e-9))  # warm-up (numba)
    for acc in ladders["mike_ros"]:
        imp, t, wall, fall = mike_cycle(a.duration, acc, DRAKE_START)
        if fall:
            print(f"bench/peers.py: error: our compass gait fell: {fall}", file=sys.stderr)
            return 1
        runs[("mike_ros", acc)] = (imp, t, wall)
    matched = {}
    for name, ladder in ladders.items():
        ref, _ = fixed_point(runs[(name, ladder[0])][0])
        rows = []
        for acc in ladder:
            imp, t, wall = runs[(name, acc)]
            fp, period = fixed_point(imp)
            err = max(abs(fp[k] - ref[k]) for k in fp)
            rows.append({"accuracy_setting": acc, "fixed_point": fp, "period_s": period, "steps": len(imp),
                         "fixed_point_error_vs_tightest": float(err), "real_time_factor": t / wall, "wall_s": wall})
        out[name] = rows
        # matched accuracy: the loosest setting whose fixed point is within 1e-8 of the simulator's tightest run
        ok = [r for r in rows[1:] if r["fixed_point_error_vs_tightest"] <= 1e-8]
        matched[name] = max(ok, key=lambda r: r["accuracy_setting"]) if ok else rows[0]
    out["matched_accuracy"] = {"criterion": "fixed point within 1e-8 of the simulator's own tightest run",
                               **{n: {"accuracy_setting": r["accuracy_setting"],
                                      "real_time_factor": r["real_time_factor"]} for n, r in matched.items()}}
    d, pd = fixed_point(runs[("drake", ladders["drake"][0])][0])
    m, pm = fixed_point(runs[("mike_ros", ladders["mike_ros"][0])][0])
    out["fixed_point_max_abs_difference"] = max(abs(d[k] - m[k]) for k in d)
    out["period_difference_s"] = pd - pm
    out["agree_to_1e-6"] = bool(out["fixed_point_max_abs_difference"] < 1e-6)
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
