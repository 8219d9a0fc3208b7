"""``mike-ros basin --model mike``: Mike's basin of attraction in a 2-D slice of the heel-strike section,
on the study engine (in-process, LocalCluster or ``--scheduler``); see :mod:`mike_ros.studies.mike_basin`.

JSON: per pressure the fixed point, the fraction of the slice that walks (converges to the gait) and the
count of every outcome; the step-down states (Fig. 7's white arrow); the store and the engine run.
SI units (rad, rad/s, Pa; pressures on the command line in MPa).
"""

import sys

from mike_ros.commands import _simplest_args as sa
from mike_ros.errors import UserError


def main(argv, prog="mike-ros basin"):
    from mike_ros.studies import engine

    p = sa.parser(prog, "Basin of attraction of Mike's closed-loop gait in a 2-D slice of the heel-strike section "
                        "(other coordinates at the fixed point), one trial per cell, on Dask.")
    p.add_argument("--model", choices=["mike"], default="mike")
    p.add_argument("--hip-pressure", default="0.55", metavar="P[,P...]",
                   help="hip regulator pressure(s) in MPa, e.g. 0.35,0.45,0.55 (the hip muscles A, B)")
    p.add_argument("--knee-pressure", type=float, default=None, metavar="P",
                   help="knee regulator pressure in MPa (extensors C, D), held while the hip's varies; default: "
                        "the same as the hip's, as on the paper's Mike (one regulator)")
    p.add_argument("--grid", type=int, default=40, help="cells per axis (default 40)")
    p.add_argument("--slice", default="theta,theta_dot", help="the two section coordinates varied (default theta,theta_dot)")
    p.add_argument("--window", type=float, nargs=4, metavar=("LO1", "HI1", "LO2", "HI2"),
                   help="slice window in SI units (default theta 0.01-0.40 rad, theta_dot -1.6-0 rad/s)")
    p.add_argument("--max-steps", type=int, default=60, help="heel strikes followed per cell before 'not converged'")
    p.add_argument("--tol", type=float, default=0.2,
                   help="converged: scaled distance to the fixed point below this (scales 0.01 rad, 0.05 rad/s, 1%% p)")
    p.add_argument("--step-downs", default="0.5,1,2,4,8", metavar="MM[,MM...]",
                   help="step-down heights [mm] whose post-step-down states are marked (Fig. 7's arrow); '' for none")
    p.add_argument("--config", default="mike.yaml", help="parameter file (default config/mike.yaml)")
    p.add_argument("--batch-size", type=int, default=None, help="cells per engine batch (default: automatic)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--plot", metavar="FILE", help="write the slices (outcome colours) and their overlay as PNG")
    engine.add_engine_args(p)
    args = p.parse_args(argv)
    engine_kw = engine.engine_kwargs(args)
    sa.check_plot(args)
    from mike_ros.models.mike import load_params
    from mike_ros.studies import mike_basin as mb

    params = load_params(args.config)
    pressures = mb.parse_pressures(args.hip_pressure, params)
    knee = None
    if args.knee_pressure is not None:
        knee = mb.parse_pressures(str(args.knee_pressure), params, "--knee-pressure")[0]
    names = mb.parse_slice(args.slice)
    if args.window is not None:
        for v in args.window:
            sa.finite("window", v)
    try:
        heights = [float(s) * 1e-3 for s in args.step_downs.split(",") if s.strip()]
    except ValueError:
        raise UserError(f"--step-downs {args.step_downs!r}: give heights in mm separated by commas") from None
    if any(not (0 < h < 0.2) for h in heights):
        raise UserError(f"--step-downs {args.step_downs}: heights must be between 0 and 200 mm")
    if args.batch_size is not None and args.batch_size < 1:
        raise UserError(f"--batch-size {args.batch_size}: give at least 1")
    if not args.quiet:
        sa.progress(f"{prog}: fixed points at {', '.join(map(str, pressures))} MPa")
    study, meta = mb.make_study(params, pressures, args.grid, names, args.window, args.max_steps, args.tol,
                                args.batch_size, config_name=args.config, knee_pressure_mpa=knee)
    out_dir = args.out or engine.default_out("mike-basin", study)
    res = engine.run_study(study, out_dir, desc="mike basin", **engine_kw)
    per_p = mb.summarise(res.table, study, meta)
    ia, ib = study.context["slice_index"]
    arrows = []
    if heights:
        if not args.quiet:
            sa.progress(f"{prog}: step-down states for {len(heights)} heights")
        for i, pr in enumerate(pressures):
            arrows.append(mb.step_down_states(params, pr, meta["fixed_points"][i], heights, (ia, ib), knee))
    out = {"model": "mike", "slice": names, "window": meta["window"], "grid": args.grid,
           "pressure_applies_to": ("the hip regulator (muscles A, B); the knee regulator (C, D) "
                                   + ("follows it (one regulator, as on the paper's Mike)" if knee is None
                                      else f"is held at {knee} MPa")),
           "knee_pressure_mpa": knee,
           "max_steps": args.max_steps, "tol": args.tol, "outcomes": list(mb.OUTCOMES), "pressures": per_p,
           "step_down_states": [{"hip_pressure_mpa": pr, "states": a} for pr, a in zip(pressures, arrows)],
           "engine": res.summary(), "units": "SI (rad, rad/s, Pa); pressures in MPa"}
    if args.plot:
        from mike_ros.studies.plots import plot_mike_basin

        plot_mike_basin(res.table, study, per_p, arrows, args.plot)
        out["plot"] = args.plot
    if args.json:
        sa.emit_json(out)
    else:
        for r in per_p:
            print(f"Mike basin at {r['hip_pressure_mpa']} MPa, slice {names[0]} x {names[1]} {args.grid}x{args.grid}: "
                  f"walks {100 * r['walk_fraction']:.2f} % of the slice; {r['outcome_counts']}")
        print(f"store {res.store} ({res.executor}, {res.seconds:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
