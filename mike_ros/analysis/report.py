"""Figures (PNG, matplotlib Agg) and the markdown report of an analysis / a demo run.

- ``convergence.png``: theta per step after the hand launch (paper Fig. 9), one line per level-floor bag.
- ``return_map.png``: theta_n against theta_{n+1} with the diagonal and the fitted fixed point.
- ``step_down.png``: largest survived step-down against the regulator pressure (paper Fig. 11).
- ``fig9_joint_angles.png``: hip angle and knee flexions over time after the launch, foot-switch contacts
  marked (:func:`plot_joint_angles`, paper Fig. 9 style).

:func:`demo_report` writes ``report.md`` from a demo's ``summary.json`` and returns its claims: every
number and verdict in the report is the formatted value of a summary key (:class:`Claims`), so a test can
re-check each sentence against the summary; nothing the report says about the paper is hard-coded.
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
    for b in sorted(res["bags"], key=lambda b: b.get("pressure_mpa") or 0.0):  # legend in pressure order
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


def plot_step_down(table, path, paper_threshold_mpa=None):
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
        ax.plot(nowalk, [0.0] * len(nowalk), "s", color="gray", label="no walking on level floor (height not a result)")
    if paper_threshold_mpa is not None:
        ax.axvline(paper_threshold_mpa, color="0.4", ls="--", lw=0.9,
                   label=f"paper: no stable walking below {paper_threshold_mpa:.2f} MPa")
    return _finish(fig, ax, path, "regulator pressure [MPa]", "step-down height [mm]",
                   "Largest survivable step-down vs regulator pressure,\nhip = knee (cf. paper Fig. 11)", 8)


def plot_analysis(res, out_dir, paper_threshold_mpa=None):
    from mike_ros.fsutil import ensure_dir

    ensure_dir(out_dir, "--plot")
    files = [plot_convergence(res, os.path.join(out_dir, "convergence.png")),
             plot_return_map(res, os.path.join(out_dir, "return_map.png"))]
    if res.get("step_down_table"):
        files.append(plot_step_down(res["step_down_table"], os.path.join(out_dir, "step_down.png"),
                                    paper_threshold_mpa))
    return files


def joint_series(bag_path):
    """(t, hip, knee_inner, knee_outer) arrays from ``joint_states`` and the foot-switch contact edges
    [(t, leg)] from ``foot_switches`` of one bag; times in s since the bag's first foot-switch sample."""
    import numpy as np

    from mike_ros.analysis.animation import _read_topics, _stamp_s

    data, _, _ = _read_topics(bag_path, dict(js="joint_states", fs="foot_switches", hs="sim/heel_strike"))
    js = sorted(data["js"], key=_stamp_s)
    fs = sorted(data["fs"], key=_stamp_s)
    t0 = _stamp_s(fs[0]) if fs else (_stamp_s(js[0]) if js else 0.0)
    t = np.array([_stamp_s(m) - t0 for m in js])
    cols = {n: [] for n in ("hip", "knee_inner", "knee_outer")}
    for m in js:
        pos = dict(zip(m.name, m.position))
        for n in cols:
            cols[n].append(pos.get(n, np.nan))
    edges = []
    prev = None
    for m in fs:
        cur = (bool(m.inner), bool(m.outer))
        if prev is not None:
            for leg, a, b in (("inner", prev[0], cur[0]), ("outer", prev[1], cur[1])):
                if b and not a:
                    edges.append((_stamp_s(m) - t0, leg))
        prev = cur
    heels = sorted(float(h.time) - t0 for h in data["hs"])
    return t, {n: np.array(v) for n, v in cols.items()}, edges, heels


def plot_joint_angles(bag_path, path, steps=10, title=None):
    """Fig. 9 style: hip angle and both knee flexions over time after the launch, foot-switch contacts
    marked (inner and outer leg pair), for the first ``steps`` heel strikes. Returns dict(path, t_end, edges)."""
    import numpy as np

    from mike_ros.analysis.animation import INNER_COLOR, OUTER_COLOR

    plt = _plt()
    t, q, edges, heels = joint_series(bag_path)
    t_end = heels[steps - 1] + 0.1 if len(heels) >= steps else (t[-1] if len(t) else 1.0)
    m = t <= t_end
    gaps = np.diff(np.r_[t[m], t_end]) if m.any() else np.array([np.inf])
    if not m.any() or gaps.max() > 0.25:
        from mike_ros.errors import UserError

        raise UserError(f"the joint_states record of {os.path.basename(bag_path)} has a gap of {gaps.max():.2f} s "
                        f"in the first {steps} steps (the recorder lost messages); no Fig. 9 drawn from it")
    fig, ax = plt.subplots(figsize=(7.0, 4.6))
    ax.plot(t[m], q["hip"][m], "-", color="k", lw=1.4, label="hip angle (outer - inner leg) [rad]")
    ax.plot(t[m], q["knee_inner"][m], "-", color=INNER_COLOR, lw=1.2, label="inner knee flexion [rad]")
    ax.plot(t[m], q["knee_outer"][m], "-", color=OUTER_COLOR, lw=1.2, label="outer knee flexion [rad]")
    lab = set()
    for te, leg in edges:
        if te <= t_end:
            c = INNER_COLOR if leg == "inner" else OUTER_COLOR
            ax.axvline(te, color=c, lw=0.7, ls="--", alpha=0.8,
                       label=None if leg in lab else f"{leg} foot switch closes")
            lab.add(leg)
    ax.axhline(0.0, color="0.6", lw=0.5)
    n = sum(1 for h in heels if h <= t_end)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.13), ncol=3, frameon=False)
    return dict(path=_finish(fig, ax, path, "time since the launch [s]", "angle [rad]",
                             title or f"Joint angles after the hand launch, first {n} heel strikes (cf. paper Fig. 9)"),
                t_end=float(t_end), edges=len([e for e in edges if e[0] <= t_end]), heel_strikes=n)


# ------------------------------------------------------------------------------------------------
# the demo report: every stated value is a claim (sentence, key, value) re-checkable against summary.json
# ------------------------------------------------------------------------------------------------
FORMATS = {
    "f2": lambda v: f"{v:.2f}",
    "f3": lambda v: f"{v:.3f}",
    "f4": lambda v: f"{v:.4f}",
    "f5": lambda v: f"{v:.5f}",
    "g2": lambda v: f"{v:.2g}",
    "g3": lambda v: f"{v:.3g}",
    "g6": lambda v: f"{v:.6g}",
    "d": lambda v: f"{int(v)}",
    "mm2": lambda v: "-" if v is None else f"{v * 1e3:.2f}",
    "mm3": lambda v: "-" if v is None else f"{v * 1e3:.3f}",
    "s0": lambda v: f"{v:.0f}",
    "yesno": lambda v: "yes" if v else "no",
    "str": lambda v: f"{v}",
    "mpalist": lambda v: ", ".join(f"{p:.2f}" for p in v) if v else "none",
    "f1": lambda v: f"{v:.1f}",
    "f2n": lambda v: "-" if v is None else f"{v:.2f}",
    "f3n": lambda v: "-" if v is None else f"{v:.3f}",
    "g2n": lambda v: "-" if v is None else f"{v:.2g}",
    "sha": lambda v: f"{v[:12]}" if isinstance(v, str) and len(v) >= 12 else f"{v}",
}


def lookup(summary, key):
    """The value at dotted ``key`` in ``summary`` ("a.b.3.c": list indices as integers)."""
    v = summary
    for part in key.split("."):
        v = v[int(part)] if isinstance(v, list) else v[part]
    return v


class Claims:
    """Collects (sentence, [(key, value, text)]) records: every number or verdict in a sentence is the
    formatted value of a key of summary.json."""

    def __init__(self, summary):
        self.summary = summary
        self.records = []

    def say(self, template, **fields):
        """``template`` with {name} fields, each (key, format name) looked up in the summary."""
        vals = {}
        refs = []
        for name, (key, fmt) in fields.items():
            v = lookup(self.summary, key)
            text = FORMATS[fmt](v)
            vals[name] = text
            refs.append(dict(key=key, value=v, format=fmt, text=text))
        sentence = template.format(**vals)
        self.records.append(dict(sentence=sentence, values=refs))
        return sentence


# Sections that other parts of the project add to summary.json; each is rendered when its entry is there
# and otherwise listed with the reason it is missing. A part that produces an entry may register its own
# renderer in RENDERERS (entry, claims, key) -> lines; the default states its scalar values.
OPTIONAL_SECTIONS = [
    ("energy_ledger", "Energy ledger (work of the muscles, impact losses, dampers)"),
    ("failure_modes", "Failure modes of the trials that fell"),
    ("muscle_pressures", "Hip and knee muscle pressures"),
    ("mike_basin", "Basin of attraction of Mike's gait"),
    ("hip_study", "Does a stiffer hip keep Mike from falling? The hip-pressure study (issue 10 item 7)"),
    ("uncertainty", "Uncertainty bands of the estimated parameters"),
]
RENDERERS = {}


def _render_mike_basin(e, c, key):
    k = key
    out = [c.say("Slice {sl} of the heel-strike section at {p} MPa, {g} x {g} cells over theta {a0}-{a1} rad and "
                 "theta_dot {b0}-{b1} rad/s, the other section coordinates at the fixed point; each cell centre is "
                 "followed for up to {ms} heel strikes until it converges to the gait (scaled distance below {tol}) "
                 "or falls. It walks from {pct} % of the slice (walking fraction {wf}).",
                 sl=(f"{k}.slice_text", "str"), p=(f"{k}.hip_pressure_mpa", "f2"), g=(f"{k}.grid", "d"),
                 a0=(f"{k}.window.0", "f2"), a1=(f"{k}.window.1", "f2"), b0=(f"{k}.window.2", "f2"),
                 b1=(f"{k}.window.3", "f2"), ms=(f"{k}.max_steps", "d"), tol=(f"{k}.tol", "g3"),
                 pct=(f"{k}.walk_percent", "f1"), wf=(f"{k}.walk_fraction", "f4")), "",
           "- " + c.say("Outcome of the cells: {o}.", o=(f"{k}.outcomes_text", "str"))]
    for i, sd in enumerate(e.get("step_downs", [])):
        sk = f"{k}.step_downs.{i}"
        if sd["survives"]:
            out.append("- " + c.say("From the fixed-point gait, a step-down of {h} mm (the arrow) is survived.",
                                    h=(f"{sk}.height_mm", "f2")))
        else:
            out.append("- " + c.say("From the fixed-point gait, a step-down of {h} mm (the arrow) is not survived: "
                                    "{why}.", h=(f"{sk}.height_mm", "f2"), why=(f"{sk}.fall_reason", "str")))
    out += ["- " + c.say("Study engine: {ex}, {s} s including the figure.", ex=(f"{k}.executor", "str"),
                         s=(f"{k}.seconds", "s0")), "", f"![Mike's basin of attraction]({e['path']})"]
    return out


def _render_hip_study(e, c, key):
    k = key
    out = [c.say("Hip regulator pressures {ps} MPa, the knee regulator fixed at {kf} MPa ('fixed') and equal to the "
                 "hip's ('equal'). Per pressure: a stable level-floor gait (from the neighbouring pressure's fixed "
                 "point, the default guess or the hand launch) and |lambda|max; the largest step-down survived from "
                 "the fixed point (the experiment protocol's bisection up to {hh} mm, resolution {ht} mm) and the "
                 "classified fall at the smallest that fails; the share of a {lg} grid of hand launches that walk "
                 "20 steps; the hip or knee group that puts the most work into a steady step. Computed in this run "
                 "({s} s; rows on the study engine: {ex}).",
                 ps=(f"{k}.pressures_mpa", "mpalist"), kf=(f"{k}.knee_pressure_fixed_mpa", "f2"),
                 hh=(f"{k}.h_hi_m", "mm2"), ht=(f"{k}.h_tol_m", "mm3"), lg=(f"{k}.launch_grid_text", "str"),
                 s=(f"{k}.seconds", "s0"), ex=(f"{k}.engine.executor", "str")), "",
           "| knee (MPa) | hip (MPa) | gait | \\|lambda\\|max | level-floor failure | largest step-down (mm) | "
           "failure after a step-down | launch fraction | energy source |", "|---|---|---|---|---|---|---|---|---|"]
    for i, row in enumerate(e["rows"]):
        out.append(_hip_row(c, f"{k}.rows.{i}", row))
    out += [""]
    for s_ in e["verdicts"]:
        v = f"{k}.verdicts.{s_}"
        ve = e["verdicts"][s_]
        if ve["lowest_stable_mpa"] is None:
            out.append("- " + c.say("Knee {ks}: no stable gait at any hip pressure studied; the paper's {pp} MPa: {rel}.",
                                    ks=(f"{v}.knee_study", "str"), pp=(f"{v}.paper_threshold_mpa", "f2"),
                                    rel=(f"{v}.paper_threshold_relation", "str")))
        else:
            out.append("- " + c.say("Knee {ks}: the lowest hip pressure with a stable gait is {low} MPa (the limit lies "
                                    "in {lim}); the paper's {pp} MPa is {rel}.", ks=(f"{v}.knee_study", "str"),
                                    low=(f"{v}.lowest_stable_mpa", "f2"), lim=(f"{v}.limit_text", "str"),
                                    pp=(f"{v}.paper_threshold_mpa", "f2"),
                                    rel=(f"{v}.paper_threshold_relation", "str")))
        if ve["step_down_min_mm"] is not None:
            out.append("  " + c.say("Fig. 11's trend (a larger step-down at a higher hip pressure) holds here: {g}; "
                                    "from {mn} mm at {pl} MPa to {mx} mm at {ph} MPa; the falls after a step-down: "
                                    "{modes}.", g=(f"{v}.step_down_grows_with_hip_pressure", "yesno"),
                                    mn=(f"{v}.step_down_min_mm", "f2"), pl=(f"{v}.step_down_at_lowest_mpa", "f2"),
                                    mx=(f"{v}.step_down_max_mm", "f2"), ph=(f"{v}.step_down_at_highest_mpa", "f2"),
                                    modes=(f"{v}.step_down_failure_modes", "str")))
        out.append("  " + c.say("What fails at each pressure: {wf}.", wf=(f"{v}.what_fails", "str")))
    out += ["", "'failure after a step-down': the classified fall (`walk --json`'s mode) at the smallest step-down "
            "that fell; 'level-floor failure': the hand launch's fall where no stable gait exists."]
    return out


def _hip_row(c, r, row):
    return c.say("| {ks} {kp} | {hp} | {g} | {lam} | {lf} | {sd} | {sf} | {fr} | {src} |",
                 ks=(f"{r}.knee_study", "str"), kp=(f"{r}.knee_pressure_mpa", "f2"),
                 hp=(f"{r}.hip_pressure_mpa", "f2"), g=(f"{r}.gait_text", "str"),
                 lam=(f"{r}.max_abs_eigenvalue", "f3n"), lf=(f"{r}.level_floor_failure_mode", "str"),
                 sd=(f"{r}.max_step_down_mm", "f2n"), sf=(f"{r}.step_down_failure_mode", "str"),
                 fr=(f"{r}.launch_fraction", "f2"), src=(f"{r}.energy_source", "str"))


def _render_uncertainty(e, c, key):
    k = key
    out = [c.say("Not computed in this run: these bands come from the stored study file `{f}` ({n} Latin-hypercube "
                 "samples over {np} EST ranges, {ws} s on the study engine, {ex}; too slow for the demo). Its model: "
                 "{m}; code commit {cc} (stored in {sc}); config sha256 {h}. This run's config sha256 {hn}, the same "
                 "config: {same}.", f=(f"{k}.file", "str"), n=(f"{k}.samples", "d"), np=(f"{k}.n_parameters", "d"),
                 ws=(f"{k}.wall_s", "s0"), ex=(f"{k}.executor", "str"), m=(f"{k}.model", "str"),
                 cc=(f"{k}.code_commit", "sha"), sc=(f"{k}.stored_in_commit", "sha"), h=(f"{k}.config_sha256", "sha"),
                 hn=(f"{k}.config_sha256_now", "sha"), same=(f"{k}.same_config", "yesno"))]
    if not e["same_config"]:
        out.append("**The config has changed since that study: its bands describe the stored config's model, not "
                   "this run's.**")
    out += ["", "- " + c.say("{v} of {n} samples have a stable gait at {p0} MPa; the bands are over those.",
                             v=(f"{k}.valid", "d"), n=(f"{k}.samples", "d"), p0=(f"{k}.p_nominal_mpa", "f2")),
            "- " + c.say("Low-pressure limit (lowest pressure with a stable gait): 5-95 % band {a}-{b} MPa, median {m} "
                         "MPa (n = {n}); dominated by {d} (Spearman rho {r}; ranked by {rb}). The paper's {pp} MPa "
                         "lies inside the band: {inb}.", a=(f"{k}.threshold.p5", "f3"), b=(f"{k}.threshold.p95", "f3"),
                         m=(f"{k}.threshold.p50", "f3"), n=(f"{k}.threshold.n", "d"),
                         d=(f"{k}.threshold.dominant", "str"), r=(f"{k}.threshold.spearman", "g2n"),
                         rb=(f"{k}.threshold.ranked_by", "str"), pp=(f"{k}.paper_threshold_mpa", "f2"),
                         inb=(f"{k}.paper_in_threshold_band", "yesno")),
            "- " + c.say("Largest step-down at {p0} MPa ({proto}): 5-95 % band {a}-{b} mm, median {m} mm (n = {n}); "
                         "dominated by {d} (Spearman rho {r}).", proto=(f"{k}.step_down_protocol", "str"),
                         p0=(f"{k}.p_nominal_mpa", "f2"),
                         a=(f"{k}.step_down.p5", "f2"), b=(f"{k}.step_down.p95", "f2"), m=(f"{k}.step_down.p50", "f2"),
                         n=(f"{k}.step_down.n", "d"), d=(f"{k}.step_down.dominant", "str"),
                         r=(f"{k}.step_down.spearman", "g2n"))]
    return out


RENDERERS.update(mike_basin=_render_mike_basin, hip_study=_render_hip_study, uncertainty=_render_uncertainty)


def _scalars(entry, prefix=""):
    """(dotted sub-key, value) of every number, bool or short string in a nested dict/list."""
    out = []
    if isinstance(entry, dict):
        for k, v in entry.items():
            out += _scalars(v, f"{prefix}{k}.")
    elif isinstance(entry, list):
        if len(entry) <= 12:
            for i, v in enumerate(entry):
                out += _scalars(v, f"{prefix}{i}.")
    elif isinstance(entry, bool) or isinstance(entry, (int, float)) or (isinstance(entry, str) and len(entry) < 200):
        out.append((prefix[:-1], entry))
    return out


def _default_section(entry, claims, key):
    lines = []
    for sub, v in _scalars(entry)[:60]:
        fmt = "yesno" if isinstance(v, bool) else "g6" if isinstance(v, (int, float)) else "str"
        lines.append("- " + claims.say(f"`{sub}`: {{v}}", v=(f"{key}.{sub}", fmt)))
    return lines or ["(the entry has no scalar values)"]


def demo_report(summary):
    """(markdown, claims) of a demo run's summary; see :class:`Claims`."""
    s = summary
    c = Claims(s)
    L = s["launch"]
    sw = s["sweep_settings"]
    out = [
        "# Mike in ROS 2: launch and step-down experiments",
        "",
        c.say("Run {run}, {wall} s wall on this machine.", run=("run_id", "str"), wall=("wall_s", "s0")) +
        " Simulator (`mike-ros sim`, lockstep) and controller (`mike-ros controller`) as separate processes over "
        "DDS, driven by the experiment node; every trial is an MCAP bag in `bags/`, analysed afterwards from the "
        "bags alone (`mike-ros analyze`). Every number and verdict below is generated from `summary.json` of "
        "this run (its `report_claims` list says which key each sentence states).",
        "",
        "## What was run",
        "- " + c.say("Launch protocol: hand launch at {p} MPa, {n} steps recorded.",
                     p=("launch.pressure_mpa", "f2"), n=("launch.steps", "d")),
        "- " + c.say("Step-down sweep: regulator pressures {ps} MPa; per pressure a level-floor reference, then "
                     "bisection on the step-down height (0 to {hmax} mm, resolution {res} mm); the step-down is met "
                     "on step {k} after the launch, and 'survived' = {after} more steps.",
                     ps=("sweep_settings.pressures_mpa", "mpalist"), hmax=("sweep_settings.max_height_m", "mm2"),
                     res=("sweep_settings.resolution_m", "mm3"), k=("sweep_settings.met_on_step", "d"),
                     after=("sweep_settings.steps_after", "d")),
        "",
    ]
    # --- the walker in motion
    out += ["## The walker in motion", ""]
    anims = s.get("animations") or {}
    for key, what in (("launch", "the hand launch"), ("step_down", "the largest survived step-down")):
        a = anims.get(key)
        if a and a.get("path"):
            out += [c.say("{what}: {desc}", what=(f"animations.{key}.title", "str"),
                          desc=(f"animations.{key}.description", "str")), "",
                    f"![{what}]({a['path']})", ""]
        else:
            reason = (a or {}).get("reason", "no animation in this run's summary")
            out += [f"No animation of {what}: {reason}.", ""]
    # --- step-down table
    out += ["## Step-down table (Fig. 11)", "",
            "| pressure [MPa] | walks on level floor | largest step-down survived [mm] | smallest that fell [mm] | "
            "how it fell | trials |", "|---|---|---|---|---|---|"]
    for i, r in enumerate(s["step_down_sweep"]):
        k = f"step_down_sweep.{i}"
        out.append(c.say("| {p} | {w} | {h} | {f} | {mode} | {n} |", p=(f"{k}.pressure_mpa", "f2"),
                         w=(f"{k}.walks", "yesno"), h=(f"{k}.max_step_down_m", "mm3"),
                         f=(f"{k}.first_fall_m", "mm3"), mode=(f"{k}.fall_mode", "str"), n=(f"{k}.trials", "d")))
    out += ["", "'how it fell': the `sim/fall` mode of the level-floor trial (no walking) or of the smallest "
            "step-down that fell; '-' where nothing fell.", "", "![max step-down vs pressure](step_down.png)", ""]
    # --- Fig. 9
    out += ["## Convergence after the launch (Fig. 9)", ""]
    if L.get("steps_to_converge") is not None:
        out.append(c.say("theta at heel strike reaches and stays within 1% of its fixed point from step {n} on "
                         "(theta_1 = {a} rad, theta_last = {b} rad).", n=("launch.steps_to_converge", "d"),
                         a=("launch.theta_first", "f4"), b=("launch.theta_last", "f4")))
    else:
        out.append("theta at heel strike did not settle within 1% of a fitted fixed point in the recorded steps.")
    f9 = (s.get("figures") or {}).get("fig9")
    if f9:
        out += ["", c.say("Hip angle and knee flexions over the first {n} heel strikes after the launch, with the "
                          "{e} foot-switch closures marked:", n=("figures.fig9.heel_strikes", "d"),
                          e=("figures.fig9.edges", "d")), "", f"![joint angles]({f9['path']})"]
    out += ["", "![theta per step](convergence.png)", "", "![return map](return_map.png)", ""]
    f10 = (s.get("figures") or {}).get("fig10")
    out += ["## Through the step-down (Fig. 10)", ""]
    if f10:
        out += [c.say("{n} snapshots, {dt} s apart, through the {h} mm step-down at {p} MPa (the step that meets the "
                      "edge and the next), drawn at true scale from {src}:", n=("figures.fig10.snapshots", "d"),
                      dt=("figures.fig10.every_s", "f2"), h=("figures.fig10.step_down_m", "mm3"),
                      p=("figures.fig10.pressure_mpa", "f2"), src=("figures.fig10.source", "str")), "",
                f"![step-down snapshots]({f10['path']})", ""]
    else:
        out += [f"No snapshot strip: {(s.get('figures') or {}).get('fig10_reason', 'not made in this run')}.", ""]
    # --- fixed point
    fp = s.get("fixed_point_comparison")
    if fp:
        out += ["## Fixed point from the bags vs the simulator's", "",
                c.say("Least-squares fit x_(n+1) = J x_n + b over {n} recorded step pairs at {p} MPa, fixed point "
                      "(I - J)^-1 b, compared with `mike-ros fixed-point --model mike` (Newton on the step map):",
                      n=("fixed_point_comparison.n_pairs", "d"), p=("fixed_point_comparison.pressure_mpa", "f2")), "",
                "| | from bags | simulator | difference | tolerance |", "|---|---|---|---|---|"]
        for i, _ in enumerate(fp["rows"]):
            k = f"fixed_point_comparison.rows.{i}"
            out.append(c.say("| {n} | {b} | {s} | {d} | {t} |", n=(f"{k}.name", "str"), b=(f"{k}.bags", "g6"),
                             s=(f"{k}.sim", "g6"), d=(f"{k}.diff", "g2"), t=(f"{k}.tol", "g2")))
        out += ["", c.say("Within tolerance: {ok}. Tolerance = the fit's one-step residual propagated to the fixed "
                          "point, rms / (1 - max|lambda|), plus the distance the last recorded step may still be "
                          "from the fixed point, |x_N - x_N-1| max|lambda| / (1 - max|lambda|), floored at {fl}. "
                          "Largest |eigenvalue|: bags {eb}, simulator {es}.",
                          ok=("fixed_point_comparison.within_tolerance", "yesno"),
                          fl=("fixed_point_comparison.tolerance_floor", "g3"),
                          eb=("fixed_point_comparison.max_abs_eig_bags", "f3"),
                          es=("fixed_point_comparison.max_abs_eig_sim", "f3")) +
                " Only the dominant eigenvalue is identifiable from one launch transient (the walk converges along "
                "its slowest direction); the smaller fitted ones are not the simulator's.", ""]
        if s.get("hardware_only"):
            out += [c.say("From the hardware topics alone (foot switches + joint states) the same launch bag gives "
                          "theta* = {th} rad (|difference| {d} rad), step period {T} s, max |lambda| {e}; not "
                          "reconstructable there: {nr}.", th=("hardware_only.theta_fixed_point", "f5"),
                          d=("hardware_only.theta_diff", "g2"), T=("hardware_only.step_period_fixed_point", "f4"),
                          e=("hardware_only.max_abs_eig", "f3"), nr=("hardware_only.not_reconstructed_text", "str")),
                    ""]
    # --- the paper
    out += _paper_section(s, c)
    # --- optional sections from other parts of the project
    out += ["## Further results", ""]
    for key, title in OPTIONAL_SECTIONS:
        entry = s.get(key)
        if entry is None:
            reason = (s.get("omitted") or {}).get(key, "this run's summary.json has no "
                                                        f"`{key}` entry (not computed by this version of the demo)")
            out += [f"- {title}: omitted, {reason}."]
            continue
        out += ["", f"### {title}", ""]
        out += RENDERERS.get(key, _default_section)(entry, c, key)
        out.append("")
    out.append("")
    return "\n".join(out), c.records


def _paper_section(s, c):
    pc = s["paper_comparison"]
    out = ["## Compared with the paper (Section IV-C)", ""]
    # low-pressure limit
    if pc.get("lowest_walking_mpa") is None:
        out.append("- " + c.say("No stable walking at the lowest pressures (paper: none below {pp} MPa): here the hand "
                                "launch walked at no pressure tried ({fl} MPa).",
                                pp=("paper_comparison.paper_threshold_mpa", "f2"),
                                fl=("paper_comparison.launch_falls_mpa", "mpalist")))
    else:
        sent = c.say("No stable walking at the lowest pressures (paper: none below {pp} MPa): here the hand launch "
                     "walked at {w} MPa and fell at {fl} MPa, so its limit lies in {lim}; the paper's {pp} MPa is "
                     "{rel}.", pp=("paper_comparison.paper_threshold_mpa", "f2"),
                     w=("paper_comparison.launch_walks_mpa", "mpalist"),
                     fl=("paper_comparison.launch_falls_mpa", "mpalist"),
                     lim=("paper_comparison.launch_limit_text", "str"),
                     rel=("paper_comparison.paper_threshold_relation", "str"))
        out.append("- " + sent)
    lg = s.get("level_gait_limit")
    if lg and lg.get("threshold_mpa") is not None:
        out.append("  " + c.say("The level-floor gait itself (fixed point of the step map, continued down from "
                                "{hi} MPa in steps of {st} MPa, bisected to {tol} MPa) is stable down to {th} MPa; "
                                "below that: {why}.", hi=("level_gait_limit.p_hi_mpa", "f2"),
                                st=("level_gait_limit.step_mpa", "g3"),
                                tol=("level_gait_limit.tol_mpa", "g3"), th=("level_gait_limit.threshold_mpa", "f3"),
                                why=("level_gait_limit.reason", "str")))
    elif lg:
        out.append(f"  The level-floor gait's limit was not found: {lg.get('reason')}.")
    # step-down trend
    if pc.get("step_down_text"):
        out.append("- " + c.say("Largest step-down grows with pressure: {g} ({txt}). The paper reports this trend; "
                                "its text gives no heights to compare with.",
                                g=("paper_comparison.step_down_grows", "yesno"),
                                txt=("paper_comparison.step_down_text", "str")))
    modes = pc.get("step_down_fall_modes_text")
    if modes:
        out.append("  " + c.say("How the smallest step-down that fell failed: {m}.",
                                m=("paper_comparison.step_down_fall_modes_text", "str")))
    # convergence
    if s["launch"].get("steps_to_converge") is not None:
        out.append("- " + c.say("Convergence after the launch within about ten steps (paper Fig. 9: ten steps; here "
                                "'about' = at most {lim}): {ok} (1% from step {n}).",
                                lim=("paper_comparison.converge_steps_limit", "d"),
                                ok=("paper_comparison.converges_within_ten", "yesno"),
                                n=("launch.steps_to_converge", "d")))
    if s.get("co2"):
        out.append("- " + c.say("CO2 use at {p} MPa over the launch trial: {g} g/s (paper: {pg} g/s).",
                                p=("co2.pressure_mpa", "f2"), g=("co2.g_per_s", "f3"), pg=("co2.paper_g_per_s", "f2")))
    out.append("")
    return out


def demo_markdown(summary):
    """The demo's report.md (short, for people)."""
    return demo_report(summary)[0]
