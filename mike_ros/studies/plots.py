"""PNG figures of the studies (matplotlib, Agg backend)."""

import numpy as np

from mike_ros.errors import UserError

AXIS_LABELS = {"theta": r"$\theta$ (rad)", "theta_dot": r"$\dot\theta$ (rad/s)", "swing_rate": "swing rate (rad/s)",
               "p_swing_fwd": "p swing fwd (MPa)", "p_stance_fwd": "p stance fwd (MPa)",
               "p_knee_swing": "p knee swing (MPa)", "p_knee_stance": "p knee stance (MPa)"}
LINESTYLES = ("solid", "dashed", "dotted", "dashdot")
PRESSURE_COLORS = ("#1b9e77", "#d95f02", "#7570b3", "#e7298a", "#66a61e", "#e6ab02")


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path):
    try:
        fig.savefig(path, dpi=110)
    except OSError as exc:
        raise UserError(f"--plot {path}: cannot write the file ({exc.strerror}); give a writable path") from None
    finally:
        _plt().close(fig)


def _unit(name, v):
    return np.asarray(v) / 1e6 if name.startswith("p_") else np.asarray(v)


def plot_mike_basin(table, study, per_p, arrows, path):
    """One panel per pressure (outcome colours, fixed point, step-down states) and an overlay of the
    walking regions of all pressures (as Fig. 7 overlays k)."""
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    from mike_ros.studies import mike_basin as mb

    plt = _plt()
    ctx = study.context
    names = study.spec["slice"]
    ia, ib = ctx["slice_index"]
    w = ctx["window"]
    ext = [*_unit(names[0], w[:2]), *_unit(names[1], w[2:])]
    n_p = len(ctx["pressures_mpa"])
    ncol = n_p + (1 if n_p > 1 else 0)
    width = max(4.3 * ncol, 7.0)  # one panel: room for the legend and the title
    fig, axes = plt.subplots(1, ncol, figsize=(width, 4.9 if ncol > 1 else 6.0), squeeze=False)
    axes = axes[0]
    cmap = ListedColormap(mb.OUTCOME_COLORS)
    present = set()
    for i, pr in enumerate(ctx["pressures_mpa"]):
        ax = axes[i]
        img = mb.outcome_image(table, study, i)
        present |= set(np.unique(img).tolist())
        ax.imshow(img, origin="lower", extent=ext, aspect="auto", interpolation="nearest", cmap=cmap,
                  vmin=-0.5, vmax=len(mb.OUTCOMES) - 0.5)
        fp = ctx["fixed_points"][i]
        ax.plot([_unit(names[0], fp[ia])], [_unit(names[1], fp[ib])], "+", color="red", ms=13, mew=2.2, zorder=5)
        _arrow(ax, names, fp, ia, ib, arrows[i] if arrows else None, "white")
        ax.set_title(f"hip {pr:g} MPa: walks {100 * per_p[i]['walk_fraction']:.1f} % of the slice", fontsize=10)
        ax.set_xlabel(AXIS_LABELS[names[0]])
        ax.set_ylabel(AXIS_LABELS[names[1]])
        ax.set_xlim(ext[0], ext[1])
        ax.set_ylim(ext[2], ext[3])
    if n_p > 1:
        ax = axes[-1]
        a_c, b_c = mb.centres(w, ctx["grid"])
        A, B = np.meshgrid(_unit(names[0], a_c), _unit(names[1], b_c))
        handles = []
        for i, pr in enumerate(ctx["pressures_mpa"]):
            col = PRESSURE_COLORS[i % len(PRESSURE_COLORS)]
            walk = (mb.outcome_image(table, study, i) == mb.WALKS).astype(float)
            if walk.any():  # fills overlap: the outlines (own line style per pressure) keep each visible
                ax.contourf(A, B, walk, levels=[0.5, 1.5], colors=[col], alpha=0.2)
                ax.contour(A, B, walk, levels=[0.5], colors=[col], linewidths=1.6,
                           linestyles=LINESTYLES[i % len(LINESTYLES)])
            fp = ctx["fixed_points"][i]
            ax.plot([_unit(names[0], fp[ia])], [_unit(names[1], fp[ib])], "+", color=col, ms=12, mew=2.2, zorder=5)
            _arrow(ax, names, fp, ia, ib, arrows[i] if arrows else None, col)
            handles.append(plt.Line2D([], [], color=col, lw=1.6, ls=LINESTYLES[i % len(LINESTYLES)],
                                      label=f"hip {pr:g} MPa ({100 * per_p[i]['walk_fraction']:.1f} %)"))
        ax.legend(handles=handles, fontsize=8, loc="best", title="walks (converges)", title_fontsize=8)
        ax.set_title("overlay of the walking regions (cf. Fig. 7)", fontsize=10)
        ax.set_xlabel(AXIS_LABELS[names[0]])
        ax.set_ylabel(AXIS_LABELS[names[1]])
        ax.set_xlim(ext[0], ext[1])
        ax.set_ylim(ext[2], ext[3])
    legend = [Patch(facecolor=mb.OUTCOME_COLORS[k], edgecolor="0.3", label=mb.OUTCOMES[k]) for k in sorted(present)]
    legend.append(plt.Line2D([], [], marker="+", color="red", ls="", ms=10, mew=2, label="fixed point"))
    if arrows:
        legend.append(plt.Line2D([], [], marker="o", mfc="white", mec="k", color="k", ls="-", label="after step-down: walks on"))
        legend.append(plt.Line2D([], [], marker="X", mfc="white", mec="k", color="k", ls="", label="after step-down: falls"))
    fig.legend(handles=legend, loc="lower center", ncol=min(6 if ncol > 1 else 3, len(legend)), fontsize=8,
               frameon=False)
    import textwrap

    chars = int(width * 14)  # ~14 characters of 9 pt text per inch
    knee = ctx.get("knee_pressure_mpa")
    title = [f"Mike's basin of attraction, {ctx['grid']}x{ctx['grid']} cells, against the hip regulator's pressure; "
             + ("the knee regulator follows it (one regulator, as on the paper's Mike)" if knee is None
                else f"the knee regulator held at {knee:g} MPa")
             + "; the other section coordinates at each pressure's fixed point.",
             "Arrow: state at the first heel strike after a step-down of "
             + (", ".join(f"{1e3 * s['height_m']:g}" for s in arrows[0]) + " mm" if arrows else "-")
             + " (its other coordinates differ from the slice's)"]
    fig.suptitle("\n".join(textwrap.fill(t, chars) for t in title), fontsize=9)
    fig.tight_layout(rect=(0, 0.09 if ncol > 1 else 0.13, 1, 0.93 if ncol > 1 else 0.97))
    _save(fig, path)


def _arrow(ax, names, fp, ia, ib, states, color):
    """Fixed point -> states after step-downs of increasing height (Fig. 7's white arrow)."""
    if not states:
        return
    pts = [(s["state"], s["survives"]) for s in states if s["state"] is not None]
    if not pts:
        return
    xs = [_unit(names[0], fp[ia])] + [_unit(names[0], p[0]) for p, _ in pts]
    ys = [_unit(names[1], fp[ib])] + [_unit(names[1], p[1]) for p, _ in pts]
    ax.plot(xs, ys, "-", color=color, lw=1.4, zorder=6)
    ax.annotate("", xy=(xs[-1], ys[-1]), xytext=(xs[-2], ys[-2]),
                arrowprops=dict(arrowstyle="->", color=color, lw=1.6), zorder=6)
    for (p, ok), x, y in zip(pts, xs[1:], ys[1:]):
        ax.plot([x], [y], "o" if ok else "X", mfc="white" if color == "white" else color, mec="k", ms=6, zorder=7)
