#!/usr/bin/env python3
"""Basin of attraction of the simplest walker against the radius R of circular feet, for hip stiffness
k = 0 (passive), 25 and 100 (paper Section V-C: "a decisive study on the effect of circular feet on the
basin of attraction has yet to be performed").

Model: :mod:`mike_ros.models.simplest` with ``foot_radius`` R (equations: tools/derive_simplest_round_feet.py),
gamma = 0.004, phi_sp = 0.3, critical damping (eq. (11)). Hsu cell mapping
(:func:`mike_ros.analysis.cellmap.simplest_basin`) over one window for every R, so that the cells have
the same size for all radii: for k > 0 the bounding box of the largest R's feasible region; for the
passive walker (k = 0), whose basin is a thin strip near its fixed point (0.3 % of the feasible region,
paper Section III-A), a zoomed window with 7x finer cells (images that leave it count as not walking, so
its basin is a lower bound). Per (k, R):

- ``fraction_of_feasible``: the basin's area inside that walker's own Lines (1)-(3) over the area of that
  region (the paper's measure, Section III-A, with the round-foot lines of :mod:`mike_ros.analysis.feasible`,
  the region's area integrated on a fine theta grid);
- ``area_vs_point_feasible``: the basin's area (every basin cell of the window) over the area of the
  point-foot feasible region (0.4419, :func:`mike_ros.analysis.feasible.feasible_area`): one fixed yardstick;
- the attractors (period, theta, theta_dot) and where the other feasible cells go (forward, backward, running).

Prints one JSON object; ``--plot FILE`` writes the fractions against R, ``--maps FILE`` the basins of
three radii for each k. A few minutes on two cores at the default grid.

    .venv/bin/python tools/round_feet_basin_study.py --grid 600 --plot round_feet.png --maps round_feet_maps.png
"""

import argparse
import json
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from mike_ros.analysis import cellmap  # noqa: E402
from mike_ros.analysis import feasible as fz  # noqa: E402
from mike_ros.models.simplest import SimplestParams  # noqa: E402

KS = (0.0, 25.0, 100.0)  # PAPER Fig. 7 (25, 100) and the passive walker (Fig. 4)
RADII = (0.0, 0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5)  # leg lengths (Mike: 0.2; McGeer: ~0.3)


PASSIVE_WINDOW = (0.0, 0.6, -0.7, 0.0)  # k = 0: around the passive basin (see the module docstring)


def feasible_area(R):
    """Area of the feasible region of feet of radius R (Lines (1)-(3)), trapezoidal on 200 001 thetas."""
    th = np.linspace(0.0, 0.5 * np.pi, 200001)
    gap = np.clip(fz.line2(th, R) - fz.line1(th, R), 0.0, None)
    return float(np.sum(0.5 * (gap[1:] + gap[:-1]) * np.diff(th)))


def study(grid, radii=RADII, ks=KS, gamma=0.004, phi_sp=0.3, progress=None, big=None):
    big = fz.default_window(max(RADII)) if big is None else big
    point_area = fz.feasible_area()
    rows, maps = [], {}
    for k in ks:
        window, n = (PASSIVE_WINDOW, grid) if k == 0 else (big, grid)
        g = cellmap.make_grid(n, window)
        cell_area = g.d_theta * g.d_theta_dot
        for R in radii:
            t0 = time.perf_counter()
            res = cellmap.simplest_basin(n, SimplestParams(gamma=gamma, k=k, phi_sp=phi_sp, foot_radius=R), window)
            s = res.summary()
            basin = int(res.basin_mask.sum())
            basin_feas = int((res.basin_mask & res.feasible).sum())
            atts = [dict(period=a["period"], theta=a["theta"], theta_dot=a["theta_dot"],
                         basin_cells=a["basin_cells"]) for a in s["attractors"][:3]]
            fa = feasible_area(R)
            rows.append(dict(k=k, foot_radius=R, fraction_of_feasible=basin_feas * cell_area / fa,
                             area_vs_point_feasible=basin * cell_area / point_area, basin_cells=basin,
                             basin_cells_outside_own_feasible=basin - basin_feas, feasible_area=fa,
                             window=list(window), grid=n, cell_area=cell_area,
                             sink_counts=s["sink_counts"], attractors=atts,
                             seconds=time.perf_counter() - t0))
            maps[(k, R)] = res
            if progress:
                r = rows[-1]
                progress(f"k = {k:5.1f}, R = {R:.2f}: basin {100 * r['fraction_of_feasible']:6.2f} % of feasible, "
                         f"area {r['area_vs_point_feasible']:.4f} x point-foot feasible, {r['seconds']:.1f} s")
    return dict(model="simplest", gamma=gamma, phi_sp=phi_sp, grid=grid, point_foot_feasible_area=point_area,
                rows=rows), maps


def plot(out, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for k, style in zip(KS, ("o-", "s-", "^-")):
        rs = [r for r in out["rows"] if r["k"] == k]
        R = [r["foot_radius"] for r in rs]
        axes[0].plot(R, [100 * r["fraction_of_feasible"] for r in rs], style, label=f"k = {k:g}")
        axes[1].plot(R, [r["area_vs_point_feasible"] for r in rs], style, label=f"k = {k:g}")
    axes[0].set_ylabel("basin / own feasible region (%)")
    axes[1].set_ylabel("basin area / point-foot feasible area")
    for ax in axes:
        ax.set_xlabel("foot radius R (leg lengths)")
        ax.grid(alpha=0.3)
        ax.legend()
    axes[0].set_yscale("log")
    fig.suptitle(f"simplest walker with circular feet, gamma = {out['gamma']}, phi_sp = {out['phi_sp']}, "
                 f"grid {out['grid']}$^2$")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_maps(maps, path, radii=(0.0, 0.2, 0.4)):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mike_ros.analysis.plots import basin_axes

    fig, axes = plt.subplots(len(KS), len(radii), figsize=(4.2 * len(radii), 3.6 * len(KS)))
    for i, k in enumerate(KS):
        for j, R in enumerate(radii):
            res = maps.get((k, R))
            if res is None:
                axes[i, j].set_axis_off()
                continue
            basin_axes(axes[i, j], res, regions=True, lines=True, title=f"k = {k:g}, R = {R:g}")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--grid", type=int, default=500, help="cells per axis of the common window")
    ap.add_argument("--plot", help="PNG: fractions against R")
    ap.add_argument("--maps", help="PNG: basins at R = 0, 0.2, 0.4 for each k")
    ap.add_argument("--quiet", action="store_true")
    ap.add_argument("--replot", metavar="JSON", help="only redraw --plot from a previous run's JSON output")
    a = ap.parse_args(argv)
    if a.replot:
        with open(a.replot, encoding="utf-8") as f:
            plot(json.load(f), a.plot)
        return 0
    say = None if a.quiet else (lambda m: print(m, file=sys.stderr, flush=True))
    out, maps = study(a.grid, progress=say)
    if a.plot:
        plot(out, a.plot)
    if a.maps:
        plot_maps(maps, a.maps)
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
