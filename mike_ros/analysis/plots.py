"""PNG figures in the style of the paper's Figs. 3-7 (matplotlib, Agg backend). Dimensionless axes."""

import numpy as np

from mike_ros.analysis import feasible as fz
from mike_ros.analysis.cellmap import N_SINKS

# Fig. 4 regions: F (forward), B (backward), R (running), outside, A (basin)
REGION_COLORS = ["#f4a582", "#92c5de", "#d9d9d9", "#ffffff", "#1a1a1a"]
REGION_LETTERS = ["F", "B", "R", "", "A"]


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _lines(ax, style="k-", lw=1.2, label=True):
    th = np.linspace(0.0, fz.THETA_CORNER, 200)
    ax.plot(th, -fz.line1(th), style, lw=lw)
    ax.plot(th, -fz.line2(th), style, lw=lw)
    ax.plot([0, 0], [-1.0, 0.0], style, lw=lw)
    if label:
        ax.text(0.45, -2 * np.sin(0.225) + 0.03, "(1)", fontsize=9, clip_on=True)
        ax.text(0.45, -np.sqrt(np.cos(0.45)) - 0.05, "(2)", fontsize=9, clip_on=True)
        ax.text(0.01, -0.5, "(3)", fontsize=9, clip_on=True)


def _letters(ax, res):
    lab = res.label_image()
    g = res.grid
    th, thd = g.centres()
    th = th.reshape(lab.shape)
    thd = thd.reshape(lab.shape)
    for code in (0, 1, 2):
        m = lab == code
        if m.sum() > 0.01 * lab.size:
            ax.text(float(np.median(th[m])), float(np.median(thd[m])), REGION_LETTERS[code], fontsize=14,
                    ha="center", va="center", weight="bold")


def basin_axes(ax, res, fixed_point=None, regions=True, lines=False, title=None):
    """Draw one basin on ax: regions colored F/B/R/A (Fig. 4) or just A (Figs. 5-7)."""
    from matplotlib.colors import ListedColormap

    lab = res.label_image()
    ext = res.grid.window()
    if regions:
        ax.imshow(lab, origin="lower", extent=ext, aspect="auto", interpolation="nearest",
                  cmap=ListedColormap(REGION_COLORS), vmin=-0.5, vmax=N_SINKS + 0.5)
        _letters(ax, res)
    else:
        a = np.ma.masked_where(lab != N_SINKS, np.ones(lab.shape))
        ax.imshow(a, origin="lower", extent=ext, aspect="auto", interpolation="nearest",
                  cmap=ListedColormap(["#1a1a1a"]), vmin=0, vmax=1, zorder=3)
    if lines:
        _lines(ax)
        R = (res.params or {}).get("foot_radius", 0.0)
        if R:  # the round-foot walker's own Lines (1), (2), dashed (the solid ones: point feet)
            th = np.linspace(1e-6, 0.5 * np.pi, 400)
            l1, l2 = fz.line1(th, R), fz.line2(th, R)
            ok = l2 > l1
            ax.plot(th[ok], -l1[ok], "k--", lw=1.0)
            ax.plot(th[ok], -l2[ok], "k--", lw=1.0)
    if fixed_point is not None:
        ax.plot([fixed_point[0]], [fixed_point[1]], "r+", ms=12, mew=2)
    ax.set_xlim(ext[0], ext[1])
    ax.set_ylim(ext[2], ext[3])
    ax.set_xlabel(r"$\theta$ (rad)")
    ax.set_ylabel(r"$\dot\theta$ (rad / $\sqrt{l/g}$)")
    if title:
        ax.set_title(title, fontsize=10)


def _save(fig, path):
    from mike_ros.fsutil import save_png

    fig.tight_layout()
    try:
        save_png(fig, path, dpi=120)
    finally:
        _plt().close(fig)


def plot_basin(res, path, fixed_point=None, regions=True, lines=True, title=None):
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 5))
    basin_axes(ax, res, fixed_point, regions=regions, lines=lines, title=title)
    _save(fig, path)


def plot_feasible(res, path, fixed_point=None, title=None):
    """Fig. 5: the feasible region (gray, Lines (1)-(3)) and the passive basin A."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 5))
    th = np.linspace(0.0, fz.THETA_CORNER, 300)
    ax.fill_between(th, -fz.line2(th), -fz.line1(th), color="#bdbdbd", label="Lines (1)-(3): feasible")
    from matplotlib.colors import ListedColormap

    lab = res.label_image()
    back = np.ma.masked_where(~((lab == 1) & res.feasible.reshape(lab.shape)), np.ones(lab.shape))
    ax.imshow(back, origin="lower", extent=res.grid.window(), aspect="auto", interpolation="nearest",
              cmap=ListedColormap(["#7fa7c9"]), vmin=0, vmax=1, zorder=2)
    ax.fill_between([], [], [], color="#7fa7c9", label="B: passive walker falls backward (feasible part)")
    ax.fill_between([], [], [], color="#1a1a1a", label="A: passive basin")
    basin_axes(ax, res, fixed_point, regions=False, lines=True, title=title)
    ax.annotate("B", xy=(0.6, -0.615), xytext=(0.70, -0.45), fontsize=13, weight="bold",
                arrowprops=dict(arrowstyle="->", lw=1))
    ax.legend(loc="upper right", fontsize=8)
    _save(fig, path)


def plot_stiffness(results, path, fixed_point=None, title=None):
    """Fig. 7: basins for several k, the larger ones drawn first (lighter), so nested areas show."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 5))
    shades = ["#d9d9d9", "#969696", "#525252", "#000000"]
    ext = results[0].grid.window()
    order = sorted(range(len(results)), key=lambda i: -results[i].params["k"])
    for rank, i in enumerate(order):
        r = results[i]
        lab = r.label_image()
        a = np.ma.masked_where(lab != N_SINKS, np.ones(lab.shape))
        from matplotlib.colors import ListedColormap

        ax.imshow(a, origin="lower", extent=ext, aspect="auto", interpolation="nearest",
                  cmap=ListedColormap([shades[rank % len(shades)]]), vmin=0, vmax=1)
    from matplotlib.patches import Patch

    handles = [Patch(color=shades[rank % len(shades)],
                     label=f"({len(order) - rank}) k = {results[i].params['k']:g}: "
                           f"{100 * results[i].summary()['fraction_of_feasible']:.1f} %")
               for rank, i in enumerate(order)]
    _lines(ax)
    if fixed_point is not None:
        ax.plot([fixed_point[0]], [fixed_point[1]], "r+", ms=12, mew=2)
    ax.annotate("", xy=(0.20, -0.45), xytext=(0.16, -0.18),
                arrowprops=dict(arrowstyle="->", color="white", lw=2))
    ax.set_xlim(ext[0], ext[1])
    ax.set_ylim(ext[2], ext[3])
    ax.set_xlabel(r"$\theta$ (rad)")
    ax.set_ylabel(r"$\dot\theta$ (rad / $\sqrt{l/g}$)")
    ax.legend(handles=handles, loc="lower right", fontsize=8)
    if title:
        ax.set_title(title, fontsize=10)
    _save(fig, path)


def plot_bifurcation(branches, orbits, path, gamma_pd=None, title=None):
    """Fig. 3: theta* versus gamma for the long and short gaits (solid stable, dashed unstable) and the
    period-doubling cascade from iterating the map."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 5))
    for br in branches:
        g = np.array(br.gamma)
        th = np.array(br.theta)
        st = np.array(br.stable, dtype=bool)
        color = "k" if br.gait == "long" else "0.45"
        ax.plot(g, np.where(st, th, np.nan), "-", color=color, lw=1.8,
                label=f"{br.gait} period, stable" if st.any() else None)
        ax.plot(g, np.where(~st, th, np.nan), "--", color=color, lw=1.0,
                label=f"{br.gait} period, unstable" if (~st).any() else None)
    if orbits:
        gs = np.concatenate([np.full(len(v), g) for g, v in orbits if len(v)]) if any(len(v) for _, v in orbits) else []
        ths = np.concatenate([v for _, v in orbits if len(v)]) if len(gs) else []
        if len(gs):
            ax.plot(gs, ths, ",", color="C3", alpha=0.8)
            ax.plot([], [], ".", color="C3", label="iterated map (period doubling, chaos)")
    if gamma_pd:
        ax.axvline(gamma_pd, color="C0", lw=0.8, ls=":")
        ax.text(gamma_pd, ax.get_ylim()[0] + 0.01, f" period doubling\n gamma = {gamma_pd:.5f}", fontsize=8,
                color="C0")
    ax.axvline(0.004, color="0.7", lw=0.6)
    ax.set_xlabel(r"slope $\gamma$ (rad)")
    ax.set_ylabel(r"stance angle at fixed point $\theta^*$ (rad)")
    ax.legend(fontsize=8, loc="upper left")
    if title:
        ax.set_title(title, fontsize=10)
    _save(fig, path)


def plot_step(t, y, path, title=None):
    """theta and phi over one step."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(t, y[0], label=r"$\theta$")
    ax.plot(t, y[2], label=r"$\phi$")
    ax.plot(t, 2 * y[0], ":", label=r"$2\theta$")
    ax.set_xlabel(r"time ($\sqrt{l/g}$)")
    ax.set_ylabel("rad")
    ax.legend()
    if title:
        ax.set_title(title, fontsize=10)
    _save(fig, path)
