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


def main(argv, prog="mike-ros basin"):
    cfg = sa.defaults()
    b = cfg.get("basin", {})
    p = sa.parser(prog, "Cell-mapping basin of attraction of the simplest walker (passive or with the hip "
                        "spring of eq. (10)) or of the rimless wheel (Fig. 6).")
    p.add_argument("--model", choices=["simplest", "rimless"], default="simplest")
    sa.add_model_args(p, cfg)
    sa.add_foot_radius(p, cfg)
    p.add_argument("--alpha", type=float, default=cfg.get("rimless", {}).get("alpha", 0.15),
                   help="rimless wheel spoke half-angle (interspoke angle 2 alpha, paper 0.15)")
    p.add_argument("--grid", type=int, default=b.get("grid", 500), help="cells per axis (N = grid^2)")
    p.add_argument("--window", type=float, nargs=4, default=None,
                   metavar=("TH_MIN", "TH_MAX", "THD_MIN", "THD_MAX"), help="cell window (default: feasible box)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--plot", metavar="FILE", help="write the labelled cells as PNG (Fig. 4 colors)")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    args = p.parse_args(argv)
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
        res = cellmap.simplest_basin(args.grid, params, args.window, progress=prog_fn)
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
    if args.plot:
        from mike_ros.analysis.plots import plot_basin

        plot_basin(res, args.plot, fixed_point=fp, regions=True, lines=True,
                   title=f"{title}: basin {100 * out['fraction_of_feasible']:.2f} % of feasible")
    if args.json:
        sa.emit_json(out)
    else:
        print(f"{title}: grid {out['grid']}x{out['grid']}, basin {out['basin_cells']} of {out['feasible_cells']} "
              f"feasible cells = {100 * out['fraction_of_feasible']:.3f} %, {len(out['attractors'])} attractor(s), "
              f"sinks {out['sink_counts']}, {out['seconds']:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
