"""``mike-ros bifurcation``: theta* versus gamma and the period-doubling cascade (paper Fig. 3).

Continuation of the long- and short-period gaits in gamma (Newton on S, eq. (3)), the slope where the long
gait's eigenvalue crosses -1 (bisection), and an orbit diagram from iterating S at each slope.
"""

import sys

import numpy as np

from mike_ros.commands import _simplest_args as sa
from mike_ros.errors import UserError

# slopes of the orbit diagram: a 7-inch figure at 120 dpi has 840 pixel columns; 2000 is ample
MAX_ORBIT_POINTS = 2000


def main(argv, prog="mike-ros bifurcation"):
    cfg = sa.defaults().get("bifurcation", {})
    p = sa.parser(prog, "Fixed point theta* versus slope gamma (Fig. 3) with stability and period doubling.")
    p.add_argument("--gamma-min", type=float, default=cfg.get("gamma_min", 0.0005))
    p.add_argument("--gamma-max", type=float, default=cfg.get("gamma_max", 0.0195))
    p.add_argument("--points", type=int, default=60, help="slopes per branch")
    p.add_argument("--orbit-points", type=int, default=150, help="slopes of the iterated-map diagram (0: none)")
    p.add_argument("--json", action="store_true")
    p.add_argument("--plot", metavar="FILE")
    p.add_argument("--quiet", action="store_true")
    args = p.parse_args(argv)
    sa.check_plot(args)
    gmin, gmax = sa.finite("gamma-min", args.gamma_min), sa.finite("gamma-max", args.gamma_max)
    if not (0 < gmin < gmax):
        raise UserError(f"need 0 < --gamma-min < --gamma-max (got {gmin}, {gmax})")
    from mike_ros.analysis.fixed_point import LAST_GAMMA_PASSIVE, continuation, orbit_diagram, period_doubling_gamma

    if gmax > LAST_GAMMA_PASSIVE:
        raise UserError(f"--gamma-max={gmax} is beyond the last fixed point (~{LAST_GAMMA_PASSIVE}); use a smaller value")
    if args.points < 3 or args.points > 5000:
        raise UserError("--points must be between 3 and 5000")
    if not 0 <= args.orbit_points <= MAX_ORBIT_POINTS:
        raise UserError(f"--orbit-points {args.orbit_points} must be between 0 (no diagram) and {MAX_ORBIT_POINTS}: "
                        f"each slope iterates the map hundreds of times, and more slopes than a figure has pixel "
                        f"columns add nothing to it")
    say = (lambda m: None) if args.quiet else (lambda m: sa.progress(f"{prog}: {m}"))
    branches = []
    for gait in ("long", "short"):
        say(f"continuing the {gait} gait")
        branches.append(continuation(gmin, gmax, args.points, gait))
    gpd = None
    if gmin < 0.0150 and gmax > 0.0152:
        say("locating the period doubling")
        gpd = period_doubling_gamma()
    orbits = []
    if args.orbit_points > 0:
        lo = max(gmin, 0.0140)
        if lo < gmax:
            say("iterating the map for the orbit diagram")
            orbits = orbit_diagram(np.linspace(lo, min(gmax, 0.0195), args.orbit_points))
    out = {
        "branches": [{"gait": b.gait, "gamma": b.gamma, "theta": b.theta, "theta_dot": b.theta_dot,
                      "step_time": b.step_time, "stable": b.stable, "eig_abs_max": b.eig_abs_max}
                     for b in branches],
        "period_doubling_gamma": gpd,
        "orbit": [{"gamma": g, "theta": sorted(set(np.round(v, 6).tolist()))} for g, v in orbits],
    }
    stable = [g for b in branches for g, s in zip(b.gamma, b.stable) if s]
    out["stable_gamma_max"] = max(stable) if stable else None
    if args.plot:
        from mike_ros.analysis.plots import plot_bifurcation

        plot_bifurcation(branches, orbits, args.plot, gpd, title="simplest walker: fixed points vs slope (Fig. 3)")
    if args.json:
        sa.emit_json(out)
    else:
        print(f"period doubling of the long gait at gamma = {gpd}" if gpd else "no period doubling in range")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
