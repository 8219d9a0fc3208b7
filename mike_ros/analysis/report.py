"""Figures (PNG, matplotlib Agg) and the markdown report of an analysis / a demo run.

- ``convergence.png``: theta per step after the hand launch (paper Fig. 9), one line per level-floor bag.
- ``return_map.png``: theta_n against theta_{n+1} with the diagonal and the fitted fixed point.
- ``step_down.png``: largest survived step-down against the regulator pressure (paper Fig. 11).
"""

import os


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _finish(fig, ax, path, xlabel, ylabel, title, legend_fontsize=None):
    """Labels, grid, optional legend; write the PNG and free the figure. Returns ``path``."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    if legend_fontsize:
        ax.legend(fontsize=legend_fontsize)
    ax.grid(alpha=0.3)
    from mike_ros.fsutil import save_png

    fig.tight_layout()
    try:
        return save_png(fig, path, dpi=120)
    finally:
        _plt().close(fig)


def plot_convergence(res, path, title="Theta per step after the hand launch (cf. paper Fig. 9)"):
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    n = 0
    for b in res["bags"]:
        if b.get("source") and not b["step_down_m"] and b.get("theta"):
            proto = b["meta"].get("protocol", "")
            if proto not in ("launch", "") and any(x["meta"].get("protocol") == "launch" for x in res["bags"]):
                continue
            p = b.get("pressure_mpa")
            lab = (f"{p:.2f} MPa" if p is not None else os.path.basename(b["path"])) + \
                (" (hardware topics)" if b["source"] == "hardware" else "")
            ax.plot(range(1, len(b["theta"]) + 1), b["theta"], "o-", ms=3, label=lab)
            n += 1
    for f in res["fits"]:
        if "fixed_point" in f and f["source"] == "truth" and f.get("pressure_mpa") == 0.55:
            ax.axhline(f["fixed_point"][0], color="k", lw=0.8, ls="--", label="fitted fixed point (0.55 MPa)")
    return _finish(fig, ax, path, "step n", "theta at heel strike [rad]", title, 7 if n else None)


def plot_return_map(res, path):
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5.0, 5.0))
    lo, hi = 1e9, -1e9
    pressures = sorted({b.get("pressure_mpa") or 0.0 for b in res["bags"] if b.get("source")})
    cmap = plt.get_cmap("viridis")
    color = {p: cmap(i / max(1, len(pressures) - 1)) for i, p in enumerate(pressures)}
    labelled = set()
    for b in res["bags"]:
        th = [t for t in (b.get("theta") or [])]
        if len(th) < 2 or not b.get("source"):
            continue
        p = b.get("pressure_mpa") or 0.0
        if b["step_down_m"]:
            ax.plot(th[:-1], th[1:], "x", ms=3, alpha=0.35, color=color[p])
        else:
            lab = None if p in labelled else (f"{p:.2f} MPa" if p else "?")
            labelled.add(p)
            ax.plot(th[:-1], th[1:], "o", ms=3.5, color=color[p], label=lab)
        good = [t for t in th if t == t]
        if good:
            lo, hi = min(lo, min(good)), max(hi, max(good))
    if hi > lo:
        pad = 0.05 * (hi - lo)
        ax.plot([lo - pad, hi + pad], [lo - pad, hi + pad], "k-", lw=0.6)
    for f in res["fits"]:
        if "fixed_point" in f:
            x = f["fixed_point"][0]
            ax.plot([x], [x], "k+", ms=12)
    return _finish(fig, ax, path, "theta_n [rad]", "theta_n+1 [rad]",
                   "Return map at heel strike (o: level floor, x: step-down trials,\n+: fitted fixed points)", 7)


def plot_step_down(table, path):
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.0, 4.0))
    ps = [r["pressure_mpa"] for r in table if r.get("walks") and r.get("max_step_down_m") is not None]
    hs = [r["max_step_down_m"] * 1e3 for r in table if r.get("walks") and r.get("max_step_down_m") is not None]
    ax.plot(ps, hs, "o-", label="largest step-down survived")
    fails = [(r["pressure_mpa"], r["min_fall_m"] * 1e3) for r in table if r.get("min_fall_m") is not None]
    if fails:
        ax.plot([f[0] for f in fails], [f[1] for f in fails], "x", color="r", label="smallest step-down that fell")
    nowalk = [r["pressure_mpa"] for r in table if r.get("walks") is False]
    if nowalk:
        ax.plot(nowalk, [0.0] * len(nowalk), "s", color="gray", label="no walking on level floor")
    return _finish(fig, ax, path, "regulator pressure [MPa]", "step-down height [mm]",
                   "Largest survivable step-down vs hip pressure (cf. paper Fig. 11)", 8)


def plot_analysis(res, out_dir):
    from mike_ros.fsutil import ensure_dir

    ensure_dir(out_dir, "--plot")
    files = [plot_convergence(res, os.path.join(out_dir, "convergence.png")),
             plot_return_map(res, os.path.join(out_dir, "return_map.png"))]
    if res.get("step_down_table"):
        files.append(plot_step_down(res["step_down_table"], os.path.join(out_dir, "step_down.png")))
    return files


def _mm(v):
    return "-" if v is None else f"{v * 1e3:.3f}"


def demo_markdown(summary):
    """The demo's report.md (short, for people)."""
    s = summary
    L = s["launch"]
    fp = s.get("fixed_point_comparison") or {}
    pressures = ", ".join(f"{r['pressure_mpa']:.2f}" for r in s["step_down_sweep"])
    lines = [
        "# Mike in ROS 2: launch and step-down experiments",
        "",
        f"Run {s['run_id']}, {s['wall_s']:.0f} s wall on this machine. Simulator (`mike-ros sim`, lockstep) and "
        "controller (`mike-ros controller`) as separate processes over DDS, driven by the experiment node; "
        "every trial is an MCAP bag in `bags/`, analysed afterwards from the bags alone (`mike-ros analyze`).",
        "",
        "## What was run",
        f"- Launch protocol: hand launch at {L['pressure_mpa']:.2f} MPa, {L['steps']} steps recorded.",
        f"- Step-down sweep: regulator pressures {pressures} MPa; "
        f"per pressure a level-floor reference, then bisection on the step-down height "
        f"(0 to {s['sweep_settings']['max_height_m'] * 1e3:.1f} mm, resolution {s['sweep_settings']['resolution_m'] * 1e3:.3f} mm); "
        f"step-down met on step {s['sweep_settings']['steps_before'] + 1}, 'walks' = {s['sweep_settings']['steps_after']} more steps.",
        "",
        "## Step-down table (Fig. 11)",
        "",
        "| pressure [MPa] | walks on level floor | largest step-down survived [mm] | smallest that fell [mm] | trials |",
        "|---|---|---|---|---|",
    ]
    for r in s["step_down_sweep"]:
        lines.append(f"| {r['pressure_mpa']:.2f} | {'yes' if r['walks'] else 'no'} | {_mm(r['max_step_down_m'])} | "
                     f"{_mm(r.get('first_fall_m'))} | {r.get('trials', '-')} |")
    lines += ["", "![max step-down vs pressure](step_down.png)", "",
              "## Convergence after the launch (Fig. 9)", "",
              f"theta at heel strike reaches and stays within 1% of its fixed point from step "
              f"{L['steps_to_converge']} on (theta_1 = {L['theta'][0]:.4f} rad, theta_{L['steps']} = {L['theta'][-1]:.4f} rad).",
              "", "![theta per step](convergence.png)", "", "![return map](return_map.png)", ""]
    if fp:
        lines += ["## Fixed point from the bags vs the simulator's", "",
                  f"Least-squares fit x_(n+1) = J x_n + b over {fp['n_pairs']} recorded step pairs at "
                  f"{fp['pressure_mpa']:.2f} MPa, fixed point (I - J)^-1 b, compared with `mike-ros fixed-point "
                  f"--model mike --pressure {fp['pressure_mpa']:.2f}` (Newton on the step map):", "",
                  "| | from bags | simulator | difference | tolerance |", "|---|---|---|---|---|"]
        for row in fp["rows"]:
            lines.append(f"| {row['name']} | {row['bags']:.6g} | {row['sim']:.6g} | {row['diff']:.2g} | {row['tol']:.2g} |")
        lines += ["", f"Within tolerance: {'yes' if fp['within_tolerance'] else 'NO'}. Tolerance = the fit's one-step "
                  "residual propagated to the fixed point, rms / (1 - max|lambda|), plus the distance the last recorded step "
                  "may still be from the fixed point, |x_N - x_N-1| max|lambda| / (1 - max|lambda|), floored at "
                  f"{fp['tolerance_floor']:g}. Largest |eigenvalue|: bags {fp['max_abs_eig_bags']:.3f}, simulator "
                  f"{fp['max_abs_eig_sim']:.3f}. Only the dominant eigenvalue is identifiable from one launch "
                  "transient (the walk converges along its slowest direction); the smaller fitted ones are not "
                  "the simulator's.", ""]
        hw = s.get("hardware_only")
        if hw:
            lines += [f"From the hardware topics alone (foot switches + joint states) the same launch bag gives theta* = "
                      f"{hw['theta_fixed_point']:.5f} rad (|difference| {hw['theta_diff']:.2g} rad), step period "
                      f"{hw['step_period_fixed_point']:.4f} s, max |lambda| {hw['max_abs_eig']:.3f}; "
                      f"not reconstructable there: {'; '.join(hw['not_reconstructed'])}.", ""]
    c = s["paper_comparison"]
    lines += ["## Compared with the paper (Section IV-C)", "",
              f"- No stable walking at the lowest pressures: paper below 0.35 MPa; here "
              f"{c['no_walking_text']}. " + _threshold_verdict(c),
              f"- Largest step-down grows with pressure: {'yes' if c['step_down_grows'] else 'no'} "
              f"({c['step_down_text']}). The paper gives the trend, not the heights in its text; this model's "
              "swing-foot clearance is about 1 mm, so its step-downs are about a millimetre (`tools/mike_study.py` finds 0.2-1.1 mm "
              "at 0.15-0.55 MPa from the fixed point; the trials here start from the hand launch).",
              f"- Convergence after the launch within about ten steps: {'yes' if c['converges_within_ten'] else 'no'} "
              f"(1% from step {L['steps_to_converge']}).", ""]
    return "\n".join(lines)


def _threshold_verdict(c):
    """Agreement of the low-pressure limit with the paper's, said as precisely as the sweep allows."""
    if not c["no_walking_at_lowest"]:
        return "Differs: the model walks at every pressure tried."
    low, paper = c.get("lowest_walking_mpa"), c.get("paper_threshold_mpa", 0.35)
    if low is None or abs(low - paper) < 0.026:
        return "Agrees."
    side = "lower" if low < paper else "higher"
    return (f"The same kind of limit at a {side} pressure: the model's hand launch walks from {low:.2f} MPa, "
            f"the paper's Mike from {paper:.2f} MPa (the model's level gait itself stays stable down to ~0.1 MPa: "
            "what fails is the launch, whose basin shrinks with pressure).")
