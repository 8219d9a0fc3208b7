"""``mike-ros figures --out DIR``: regenerate the paper's Figs. 3-7 as PNG files (plus figures.json).

fig3_bifurcation.png  theta* vs gamma, long/short gaits, stability, period doubling (Fig. 3)
fig4_failure_regions.png  passive basin with the failure regions F/B/R and the basin A (Fig. 4)
fig5_feasible_region.png  Lines (1)-(3) (gray feasible region) and the passive basin A (Fig. 5)
fig6_rimless.png      basin of the rimless wheel, interspoke angle 0.3 (Fig. 6)
fig7_stiffness.png    basins with the hip spring, k = 25, 50, 100 (Fig. 7)
"""

import json
import os
import sys
import time

import numpy as np

from mike_ros.commands import _simplest_args as sa


def main(argv, prog="mike-ros figures"):
    cfg = sa.defaults()
    p = sa.parser(prog, "Regenerate the paper's Figs. 3-7 (simplest walker, rimless wheel) as PNG files.")
    p.add_argument("--out", default="runs/figures", help="output directory")
    p.add_argument("--grid", type=int, default=cfg.get("basin", {}).get("grid", 500), help="cells per axis")
    p.add_argument("--only", nargs="*", choices=["3", "4", "5", "6", "7"], help="only these figures")
    p.add_argument("--quiet", action="store_true")
    args = p.parse_args(argv)
    from mike_ros.analysis import cellmap, plots
    from mike_ros.analysis.fixed_point import find_fixed_point
    from mike_ros.models import rimless
    from mike_ros.models.simplest import SimplestParams

    cellmap.make_grid(args.grid)
    from mike_ros.fsutil import ensure_dir, write_error

    ensure_dir(args.out, "--out")
    want = set(args.only or ["3", "4", "5", "6", "7"])
    say = (lambda m: None) if args.quiet else (lambda m: sa.progress(f"{prog}: {m}"))
    m = cfg.get("model", {})
    gamma = m.get("gamma", 0.004)
    phi_sp = m.get("phi_sp", 0.3)
    ks = m.get("k_values", [25, 50, 100])
    alpha = cfg.get("rimless", {}).get("alpha", 0.15)
    summary = {"grid": args.grid, "gamma": gamma}
    files = []
    t0 = time.perf_counter()

    if "3" in want:
        from mike_ros.analysis.fixed_point import continuation, orbit_diagram, period_doubling_gamma

        say("Fig. 3: continuation in gamma")
        brs = [continuation(0.0005, 0.0195, 60, g) for g in ("long", "short")]
        gpd = period_doubling_gamma()
        say("Fig. 3: orbit diagram")
        orbits = orbit_diagram(np.linspace(0.0140, 0.0195, 150))
        path = os.path.join(args.out, "fig3_bifurcation.png")
        plots.plot_bifurcation(brs, orbits, path, gpd, title="Fig. 3: simplest walker, fixed point vs slope")
        summary["fig3"] = {"period_doubling_gamma": gpd}
        files.append(path)

    passive = None
    fp0 = find_fixed_point(SimplestParams(gamma=gamma))
    fp0xy = (fp0.theta, fp0.theta_dot)
    if want & {"4", "5"}:
        say(f"Fig. 4/5: passive basin, grid {args.grid}")
        passive = cellmap.simplest_basin(args.grid, SimplestParams(gamma=gamma))
        s = passive.summary()
        summary["passive"] = {k: s[k] for k in ("fraction_of_feasible", "basin_cells", "feasible_cells", "sink_counts")}
    if "4" in want:
        path = os.path.join(args.out, "fig4_failure_regions.png")
        plots.plot_basin(passive, path, fixed_point=fp0xy, regions=True, lines=False,
                         title=f"Fig. 4: passive walker, gamma={gamma}: F, B, R and basin A "
                               f"({100 * summary['passive']['fraction_of_feasible']:.2f} %)")
        files.append(path)
    if "5" in want:
        path = os.path.join(args.out, "fig5_feasible_region.png")
        plots.plot_feasible(passive, path, fixed_point=fp0xy,
                            title="Fig. 5: feasible region (Lines 1-3) and passive basin A")
        files.append(path)
    if "6" in want:
        say("Fig. 6: rimless wheel")
        res = cellmap.rimless_basin(args.grid, gamma, alpha)
        fpr = rimless.fixed_point(gamma, alpha)
        path = os.path.join(args.out, "fig6_rimless.png")
        s = res.summary()
        plots.plot_basin(res, path, fixed_point=fpr, regions=True, lines=True,
                         title=f"Fig. 6: rimless wheel, 2 alpha = {2 * alpha:g}: basin "
                               f"{100 * s['fraction_of_feasible']:.1f} % of feasible")
        _dashed_alpha(path, res, fpr, alpha, s)
        summary["rimless"] = {"fraction_of_feasible": s["fraction_of_feasible"], "fixed_point": list(fpr)}
        files.append(path)
    if "7" in want:
        results = []
        summary["stiffness"] = []
        for k in ks:
            say(f"Fig. 7: k = {k}")
            r = cellmap.simplest_basin(args.grid, SimplestParams(gamma=gamma, k=float(k), phi_sp=phi_sp))
            results.append(r)
            fpk = find_fixed_point(SimplestParams(gamma=gamma, k=float(k), phi_sp=phi_sp))
            summary["stiffness"].append({"k": k, "fraction_of_feasible": r.summary()["fraction_of_feasible"],
                                         "fixed_point": [fpk.theta, fpk.theta_dot], "stable": fpk.stable})
        path = os.path.join(args.out, "fig7_stiffness.png")
        plots.plot_stiffness(results, path, fixed_point=fp0xy,
                             title=f"Fig. 7: hip spring, phi_sp = {phi_sp}, c = 2 sqrt(k)")
        files.append(path)
    summary["files"] = files
    summary["seconds"] = time.perf_counter() - t0
    path = os.path.join(args.out, "figures.json")
    try:
        with open(path, "w") as f:
            json.dump(summary, f, indent=1)
    except OSError as exc:
        raise write_error(path, "--out", exc) from None
    for f in files:
        print(f)
    return 0


def _dashed_alpha(path, res, fpr, alpha, s):
    """Fig. 6 with the dashed line theta = alpha (right of it: only from a table edge)."""
    from mike_ros.analysis import plots

    plt = plots._plt()
    fig, ax = plt.subplots(figsize=(6, 5))
    plots.basin_axes(ax, res, fpr, regions=True, lines=True,
                     title=f"Fig. 6: rimless wheel, 2 alpha = {2 * alpha:g}: basin "
                           f"{100 * s['fraction_of_feasible']:.1f} % of feasible")
    ax.axvline(alpha, color="k", ls="--", lw=1)
    from mike_ros.fsutil import save_png

    fig.tight_layout()
    try:
        save_png(fig, path, dpi=120)
    finally:
        plt.close(fig)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
