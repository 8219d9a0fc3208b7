"""``mike-ros fixed-point``: fixed point, step time and eigenvalues of a gait (paper Sections II-B, II-C).

``--model simplest`` (default): Newton-Raphson on the step map S of eq. (3), Jacobian eq. (4).
``--model rimless``: the closed-form fixed point of the rimless wheel (Section III-B).
``--model mike``: handled by :mod:`mike_ros.commands.mike_commands` (issue 4); the whole argv is passed on.
"""

import sys

from mike_ros.commands import _simplest_args as sa


def _model_of(argv):
    for i, a in enumerate(argv):
        if a == "--model" and i + 1 < len(argv):
            return argv[i + 1]
        if a.startswith("--model="):
            return a.split("=", 1)[1]
    return "simplest"


def main(argv, prog="mike-ros fixed-point"):
    if _model_of(argv) == "mike":
        from mike_ros.commands.mike_commands import fixed_point_main

        return fixed_point_main(argv, prog)
    cfg = sa.defaults()
    p = sa.parser(prog, "Fixed point of the simplest walker's step map (Newton-Raphson), its step time and "
                        "the eigenvalues of the Jacobian (eq. (4)). Dimensionless units, time in sqrt(l/g).")
    p.add_argument("--model", choices=["simplest", "rimless", "mike"], default="simplest")
    sa.add_model_args(p, cfg)
    sa.add_foot_radius(p, cfg)
    p.add_argument("--gait", choices=["long", "short"], default="long",
                   help="long-period (stable at small slopes) or short-period gait")
    p.add_argument("--alpha", type=float, default=cfg.get("rimless", {}).get("alpha", 0.15),
                   help="rimless wheel spoke half-angle (interspoke angle 2 alpha)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--plot", metavar="FILE", help="write theta and phi over the fixed-point step as PNG")
    args = p.parse_args(argv)
    sa.check_plot(args)

    if args.model == "rimless":
        return _rimless(args)
    params = sa.params_from(args)
    from mike_ros.analysis.fixed_point import find_fixed_point

    fp = find_fixed_point(params, gait=args.gait)
    out = fp.to_json()
    if args.plot:
        from mike_ros.analysis.plots import plot_step
        from mike_ros.analysis.stepmap import step_trajectory

        t, y = step_trajectory(fp.theta, fp.theta_dot, params)
        plot_step(t, y, args.plot, title=f"fixed point, gamma={params.gamma}, k={params.k:g}, {args.gait} gait")
    if args.json:
        sa.emit_json(out)
    else:
        ev = ", ".join(f"{e['re']:+.6f}{e['im']:+.6f}i" for e in out["eigenvalues"])
        print(f"{args.gait} gait at gamma={params.gamma} k={params.k:g}: theta={fp.theta:.10f} "
              f"theta_dot={fp.theta_dot:.10f} step_time={fp.step_time:.6f}")
        print(f"eigenvalues: {ev}  ({'stable' if fp.stable else 'unstable'})")
    return 0


def _rimless(args):
    from mike_ros.models import rimless

    sa.finite("gamma", args.gamma)
    sa.finite("alpha", args.alpha)
    th, thd = rimless.fixed_point(args.gamma, args.alpha)
    lam = rimless.eigenvalue(args.alpha)
    out = {"model": "rimless", "gamma": args.gamma, "alpha": args.alpha, "theta": th, "theta_dot": thd,
           "step_time": rimless.step_time(th, thd, args.gamma, args.alpha),
           "eigenvalues": [{"re": lam, "im": 0.0}], "stable": abs(lam) < 1}
    if args.json:
        sa.emit_json(out)
    else:
        print(f"rimless wheel gamma={args.gamma} alpha={args.alpha}: theta={th:.10f} theta_dot={thd:.10f} "
              f"eigenvalue={lam:.10f}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
