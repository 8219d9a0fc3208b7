"""``mike-ros basin``: basin of attraction by simple cell mapping (Hsu; paper Section II-D, Figs. 4-7).

JSON: grid, window, cells, feasible_cells, basin_cells, fraction_of_feasible (basin cells inside Lines
(1)-(3) over the feasible cells), attractors (period, cycle cells, basin size), sink_counts (feasible cells
ending in each failure), seconds. Dimensionless units.

``--foot-radius R``: the simplest walker with circular feet of radius R leg lengths
(tools/derive_simplest_round_feet.py); the feasible region and the default window are then that walker's
(:mod:`mike_ros.analysis.feasible`), and the JSON has ``foot_radius``. R = 0 is today's point-foot basin,
label for label.
"""

import sys

from mike_ros.commands import _simplest_args as sa
from mike_ros.errors import UserError


TILED_ABOVE_GRID = 2000  # larger grids go to the study engine in tiles by default


def _model_in(argv):
    for i, a in enumerate(argv):
        if a == "--model" and i + 1 < len(argv):
            return argv[i + 1]
        if a.startswith("--model="):
            return a.split("=", 1)[1]
    return None


def main(argv, prog="mike-ros basin"):
    if _model_in(argv) == "mike":  # Mike's section slice: a study on the engine (mike_ros.studies.mike_basin)
        from mike_ros.commands.mike_basin import main as mike_main

        return mike_main(argv, prog)
    cfg = sa.defaults()
    b = cfg.get("basin", {})
    p = sa.parser(prog, "Cell-mapping basin of attraction of the simplest walker (passive or with the hip "
                        "spring of eq. (10)) or of the rimless wheel (Fig. 6).")
    p.add_argument("--model", choices=["simplest", "rimless", "mike"], default="simplest",
                   help="'mike': Mike's basin in a section slice (see 'mike-ros basin --model mike --help')")
    sa.add_model_args(p, cfg)
    sa.add_foot_radius(p, cfg)
    p.add_argument("--alpha", type=float, default=cfg.get("rimless", {}).get("alpha", 0.15),
                   help="rimless wheel spoke half-angle (interspoke angle 2 alpha, paper 0.15)")
    p.add_argument("--grid", type=int, default=b.get("grid", 500), help="cells per axis (N = grid^2)")
    p.add_argument("--window", type=float, nargs=4, default=None,
                   metavar=("TH_MIN", "TH_MAX", "THD_MIN", "THD_MAX"), help="cell window (default: feasible box)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--plot", metavar="FILE", help="write the labelled cells as PNG (Fig. 4 colors)")
    p.add_argument("--method", choices=["hsu", "direct"], default="hsu",
                   help="hsu: simple cell mapping (Section II-D); direct: follow the true step map from every "
                        "cell centre to convergence or failure (simplest walker only)")
    p.add_argument("--kernel", choices=["lanes", "reference"], default="lanes",
                   help="step-map kernel of the simplest walker: lanes (cells in lockstep, vectorised; default) or "
                        "reference (one cell at a time, the kernel the lanes one is tested against; same labels)")
    p.add_argument("--no-check", action="store_true",
                   help="skip the resolution check (Hsu at grid/2 and direct simulation of the cell centres)")
    from mike_ros.studies import engine

    engine.add_engine_args(p)  # --executor/--scheduler/--workers/--out/--resume/--quiet: tiles on Dask
    p.set_defaults(executor=None)
    args = p.parse_args(argv)
    if args.method == "direct" and args.model != "simplest":
        raise UserError("--method direct is implemented for --model simplest only (the rimless wheel's map "
                        "is exact and one-dimensional: Hsu's method resolves it)")
    sa.check_plot(args)
    from mike_ros.analysis import cellmap

    sa.finite("foot-radius", args.foot_radius)
    if args.model == "rimless" and args.foot_radius:
        raise UserError("--foot-radius is for --model simplest; the rimless wheel has point spokes")
    if not 0.0 <= args.foot_radius < 1.0:
        raise UserError(f"--foot-radius must be in [0, 1) leg lengths (got {args.foot_radius}); 0 = point feet")
    if args.window is None and not args.foot_radius:
        args.window = b.get("window")  # round feet: the default window is their own feasible box
    cellmap.make_grid(args.grid, args.window, args.foot_radius)  # validates grid size before any work
    prog_fn = None if args.quiet else (lambda m: sa.progress(f"{prog}: {m}"))
    fp = None
    tiled = False
    if args.model == "rimless":
        from mike_ros.models import rimless

        sa.finite("gamma", args.gamma)
        rimless.check(args.gamma, args.alpha)
        res = cellmap.rimless_basin(args.grid, args.gamma, args.alpha, args.window, progress=prog_fn)
        try:
            fp = rimless.fixed_point(args.gamma, args.alpha)
        except UserError:
            fp = None
        title = f"rimless wheel, 2 alpha = {2 * args.alpha:g}, gamma = {args.gamma:g}"
    else:
        params = sa.params_from(args)
        tiled = args.method == "hsu" and (args.executor is not None or args.scheduler or args.out or args.resume
                                          or args.grid > TILED_ABOVE_GRID)
        if args.method == "direct":
            from mike_ros.analysis import direct

            res = direct.direct_basin(args.grid, params, args.window, progress=prog_fn, kernel=args.kernel)
        elif tiled:  # the cell images in tiles on the study engine, the labelling global (same labels)
            from mike_ros.studies.cellmap_tiles import simplest_basin_tiled

            kw = engine.engine_kwargs(args)
            kw["executor"] = kw["executor"] or "auto"
            out_dir = args.out or f"runs/studies/simplest-cellmap-{args.grid}"
            res, run = simplest_basin_tiled(args.grid, params, out_dir, args.window, progress=prog_fn,
                                            kernel=args.kernel, **kw)
        else:
            res = cellmap.simplest_basin(args.grid, params, args.window, progress=prog_fn, kernel=args.kernel)
        try:
            from mike_ros.analysis.fixed_point import find_fixed_point

            f = find_fixed_point(params)
            fp = (f.theta, f.theta_dot)
        except UserError:
            fp = None
        title = f"simplest walker, gamma = {params.gamma:g}, k = {params.k:g}" + (
            f", feet R = {params.foot_radius:g}" if params.foot_radius else "")
    out = res.summary()
    out["fixed_point"] = list(fp) if fp else None
    if args.model == "simplest" and tiled:
        out["engine"] = run.summary()
    out["method"] = args.method
    if args.method == "direct":
        out["unresolved_cells"] = res.unresolved
    if args.model == "simplest" and tiled and not args.no_check:
        out["resolution_check"] = {"skipped": "a tiled run: the check (Hsu at grid/2, direct simulation of every "
                                              "cell centre) runs in one process; run it at a smaller grid"}
    elif args.model == "simplest" and not args.no_check:
        from mike_ros.analysis import direct

        if prog_fn:
            prog_fn("resolution check (Hsu at grid/2, direct simulation of the cell centres)")
        if args.method == "direct":
            chk = direct.resolution_check(args.grid, params, args.window, direct_result=res, kernel=args.kernel)
        else:
            chk = direct.resolution_check(args.grid, params, args.window, hsu_fraction=out["fraction_of_feasible"],
                                          kernel=args.kernel)
        out["resolution_check"] = chk
    if args.plot:
        from mike_ros.analysis.plots import plot_basin

        plot_basin(res, args.plot, fixed_point=fp, regions=True, lines=True,
                   title=f"{title}: basin {100 * out['fraction_of_feasible']:.2f} % of feasible ({args.method})")
    if args.json:
        sa.emit_json(out)
    else:
        print(f"{title}: grid {out['grid']}x{out['grid']}, basin {out['basin_cells']} of {out['feasible_cells']} "
              f"feasible cells = {100 * out['fraction_of_feasible']:.3f} %, {len(out['attractors'])} attractor(s), "
              f"sinks {out['sink_counts']}, {out['seconds']:.1f} s ({args.method})")
        if "resolution_check" in out:
            c = out["resolution_check"]
            print(f"resolution check: Hsu {100 * c['hsu_fraction']:.3f} % (grid {args.grid}), "
                  f"{100 * c['hsu_fraction_half_grid']:.3f} % (grid {c['half_grid']}), direct "
                  f"{100 * c['direct_fraction']:.3f} %: {c['verdict']}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
