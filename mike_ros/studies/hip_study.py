"""Issue 10 item 7: the study that tests the paper's claim (Wisse et al. 2005, Sections IV-C and V).

The claim: a stiffer hip (higher hip-muscle pressure, Fig. 11's axis) brings the swing leg forward in time,
so Mike does not fall forward after a step-down; below 0.35 MPa there is no stable walking (IV-C). For hip
pressures 0.10-0.55 MPa, with the knee regulator fixed at 0.55 MPa and also equal to the hip's, each row
reports:

- whether a stable level-floor gait exists and its |lambda|max (:func:`mike_ros.analysis.mike_gait.gait_at`:
  from the neighbouring pressure's fixed point, the default guess or the hand launch);
- the classified failure on the level floor (when there is no gait) and after a step-down (the fall at the
  smallest failing height of the bisection);
- the largest survivable step-down [mm]: the experiment protocol's bisection
  (:func:`mike_ros.experiments.protocols.bisect_step_down`) over mike_gait's step-down from the fixed point
  (:func:`mike_ros.analysis.mike_gait.step_down_limit`: edge mid-stride of the third step, 12 steps after);
- the launch fraction: the share of a grid of hand launches (theta 0.08-0.30 rad x theta_dot -0.3..-1.5
  rad/s, A-frame: swing rate = stance rate) that walk 20 steps;
- the energy source: the per-step ledger at the fixed point (work of the swing-pulling hip group, the other
  hip group, the knee extensors; impact and damping losses) and the swing leg's lead in time at heel strike.

Two phases. The gait search is a continuation (each pressure starts from its upper neighbour's fixed point),
so it runs on the client, pressure after pressure (:func:`gait_chain`: about two thirds of the CPU time). The rest
of each row depends only on its fixed point: one trial per row on the study engine (:func:`make_study`,
in-process, LocalCluster or ``--scheduler``). The row of a trial is stored as one JSON string column
(``row_json``, floats exact), so the result is bit-identical whatever the executor. Nothing here is tuned:
it reports what the model in config/mike.yaml gives. SI units in the rows except the *_mm and *_mpa keys.
"""

import json
import math
import time

import numpy as np

from mike_ros.errors import UserError
from mike_ros.studies.engine import Study

PRESSURES_MPA = (0.55, 0.50, 0.45, 0.40, 0.35, 0.30, 0.25, 0.20, 0.15, 0.10)  # visited high to low
KNEE_STUDIES = ("fixed", "equal")
PAPER_THRESHOLD_MPA = 0.35  # PAPER IV-C: "lower than 0.35 MPa did not provide stable walking at all"
LEDGER_KEYS = ("hip_swing_fwd", "hip_stance_fwd", "knee_extensors", "damping", "friction", "heel_strike_loss",
               "knee_strike_loss", "balance")


def json_clean(v):
    """JSON-safe numbers: numpy scalars to Python, NaN/inf to None (nested dicts and lists)."""
    if isinstance(v, dict):
        return {k: json_clean(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [json_clean(x) for x in v]
    if isinstance(v, (np.floating, float)):
        v = float(v)
        return v if np.isfinite(v) else None
    if isinstance(v, np.bool_):
        return bool(v)
    if isinstance(v, np.integer):
        return int(v)
    return v


def launch_fraction(params, p_hip, p_knee, n_theta=6, n_theta_dot=6, n_steps=20):
    """Share of hand launches on a theta x theta_dot grid (A-frame: swing rate = stance rate) that walk."""
    from mike_ros.analysis import mike_gait as mg
    from mike_ros.models.mike import InitialCondition

    ok = 0
    for thd in np.linspace(-0.3, -1.5, n_theta_dot):
        for th in np.linspace(0.08, 0.30, n_theta):
            r = mg.walk(params, p_hip, n_steps=n_steps, knee_pressure_mpa=p_knee,
                        ic=InitialCondition(theta=float(th), theta_dot=float(thd), swing_rate=float(thd)))
            ok += not r["fell"]
    return ok / (n_theta * n_theta_dot)


def knee_pressure(study, p_hip, p_knee_fixed):
    if study not in KNEE_STUDIES:
        raise UserError(f"knee study {study!r}: use fixed or equal")
    return p_knee_fixed if study == "fixed" else p_hip


def gait_chain(params, pressures, study, p_knee_fixed=0.55, progress=None):
    """The gait search of one knee study, pressure after pressure (continuation from the last gait found).
    Returns one dict per pressure: hip/knee pressure, walks, the fixed point's section state ``x`` (None
    when there is no stable gait), |lambda|max, theta, theta_dot, step time, level-floor failure, reasons."""
    from mike_ros.analysis import mike_gait as mg

    out, prev = [], []
    for p in pressures:
        t0 = time.perf_counter()
        pk = knee_pressure(study, p, p_knee_fixed)
        g = mg.gait_at(params, p, neighbours=prev, knee_pressure_mpa=pk)
        r = {"knee_study": study, "hip_pressure_mpa": p, "knee_pressure_mpa": pk, "gait": bool(g["walks"])}
        if g["walks"]:
            fp = g["fp"]
            r.update(x=[float(v) for v in fp["x"]], max_abs_eigenvalue=fp["max_abs_eig"], theta=float(fp["x"][0]),
                     theta_dot=float(fp["x"][1]), step_time_s=fp.get("step_time"))
            prev = [(p, fp["x"])]
        else:
            r.update(x=None, level_floor_failure=g["fall"], reasons=g["reasons"])
        r["gait_seconds"] = time.perf_counter() - t0
        out.append(r)
        if progress is not None:
            progress(f"{study} knee: hip {p:.2f} MPa: gait {r['gait']} ({r['gait_seconds']:.1f} s)")
    return out


def row_rest(params, g, h_hi, h_tol, launch_grid):
    """The part of a row that depends only on its gait ``g`` (a :func:`gait_chain` entry): energy ledger,
    step-down limit and its failure, launch fraction. Pure: the same inputs give the same dict."""
    from mike_ros.analysis import mike_gait as mg

    p_hip, p_knee = g["hip_pressure_mpa"], g["knee_pressure_mpa"]
    out = {}
    if g["gait"]:
        x = np.asarray(g["x"], dtype=float)
        try:
            sl = mg.step_ledger(params, p_hip, x, knee_pressure_mpa=p_knee)
            L, M = sl["ledger"], sl["margins"]
            out["ledger_j"] = {k: L[k] for k in LEDGER_KEYS}
            inputs = {"hip (swing-pulling group)": L["hip_swing_fwd"], "hip (other group)": L["hip_stance_fwd"],
                      "knee extensors": L["knee_extensors"]}
            out["energy_source"] = max(inputs, key=inputs.get)
            out["swing_straight_before_heel_strike_s"] = M["swing_straight_before_heel_strike_s"]
            out["hip_angle_at_heel_strike_rad"] = M["hip_angle_at_heel_strike_rad"]
            out["stance_knee_hold_margin_min_nm"] = M["stance_knee_hold_margin_min_nm"]
        except mg.Fell as exc:  # a fixed point whose own step falls: say so, do not hide it
            out["ledger_error"] = str(exc)
        b = mg.step_down_limit(params, p_hip, x_fp=x, h_hi=h_hi, tol=h_tol, knee_pressure_mpa=p_knee)
        out["max_step_down_mm"] = 1e3 * b["max_step_down_m"]
        out["step_down_failure"] = b["fall"]
        out["first_failing_step_down_mm"] = None if b["first_fall_m"] is None else 1e3 * b["first_fall_m"]
        out["step_down_trials"] = b["trials"]
    out["launch_fraction"] = launch_fraction(params, p_hip, p_knee, *launch_grid)
    return json_clean(out)


def trial_batch(ctx, ids, seeds):
    """Engine trials: one row each (:func:`row_rest` of the row's gait), as a JSON string and two numbers."""
    rows = [row_rest(ctx["params"], ctx["gaits"][int(i)], ctx["h_hi"], ctx["h_tol"], ctx["launch_grid"])
            for i in ids]
    sd = [r.get("max_step_down_mm") for r in rows]
    return {"row_json": np.array([json.dumps(r, sort_keys=True) for r in rows], dtype=object),
            "max_step_down_mm": np.array([np.nan if v is None else v for v in sd], dtype=np.float64),
            "launch_fraction": np.array([r["launch_fraction"] for r in rows], dtype=np.float64)}


def make_study(params, gaits, h_hi=0.02, h_tol=5e-5, launch_grid=(6, 6), config_name="mike.yaml"):
    """The engine study of the rows of ``gaits`` (the :func:`gait_chain` entries of every knee study)."""
    from dataclasses import asdict

    if not (h_hi > 0 and 0 < h_tol < h_hi and math.isfinite(h_hi)):
        raise UserError(f"step-down bisection: need 0 < h_tol < h_hi (got {h_tol}, {h_hi}) [m]")
    if len(launch_grid) != 2 or min(launch_grid) < 1:
        raise UserError(f"--launch-grid {launch_grid}: give two integers >= 1")
    keep = ("knee_study", "hip_pressure_mpa", "knee_pressure_mpa", "gait", "x")
    g = [{k: r[k] for k in keep} for r in gaits]
    ctx = {"params": params, "gaits": g, "h_hi": float(h_hi), "h_tol": float(h_tol),
           "launch_grid": [int(v) for v in launch_grid]}
    spec = {"model": "mike", "config": config_name, "params": asdict(params), "gaits": g, "h_hi": float(h_hi),
            "h_tol": float(h_tol), "launch_grid": ctx["launch_grid"]}
    # ~1-3 CPU-s a row on this machine (bisection ~10 walks of 15 steps, 36 launches of 20 steps, one ledger)
    return Study(name="mike-hip-study", n_trials=len(g), batch_size=1, trial_batch=trial_batch, context=ctx,
                 spec=spec, cost_s=2.0)


def run(params, pressures=PRESSURES_MPA, studies=KNEE_STUDIES, p_knee_fixed=0.55, h_hi=0.02, h_tol=5e-5,
        launch_grid=(6, 6), out_dir=None, config_name="mike.yaml", progress=None, **engine_kw):
    """The whole study: the gait chains on the client, the rows on the study engine (``engine_kw``: the
    :func:`mike_ros.studies.engine.run_study` keywords). Returns dict(rows, h_tol_m, h_hi_m, launch_grid,
    config, pressures_mpa, knee_studies, knee_pressure_fixed_mpa, engine, gait_seconds)."""
    from mike_ros.studies import engine

    t0 = time.perf_counter()
    gaits = []
    for s in studies:
        gaits += gait_chain(params, pressures, s, p_knee_fixed, progress)
    t_gait = time.perf_counter() - t0
    study = make_study(params, gaits, h_hi, h_tol, launch_grid, config_name)
    out_dir = out_dir or engine.default_out("mike-hip-study", study)
    res = engine.run_study(study, out_dir, desc="hip study", **engine_kw)
    rows = []
    for g, js in zip(gaits, res.table.column("row_json").to_pylist()):
        r = {k: v for k, v in g.items() if k not in ("x", "gait_seconds")}
        r.update(json.loads(js))
        rows.append(r)
    return json_clean({"rows": rows, "h_tol_m": h_tol, "h_hi_m": h_hi, "launch_grid": list(launch_grid),
                       "config": config_name, "pressures_mpa": list(pressures), "knee_studies": list(studies),
                       "knee_pressure_fixed_mpa": p_knee_fixed, "engine": res.summary(), "gait_seconds": t_gait,
                       "seconds": time.perf_counter() - t0})


def mode(f):
    """The failure mode of a classified fall (a dict with ``mode``), or '-'."""
    if not f:
        return "-"
    if isinstance(f, dict):
        return f.get("mode") or f.get("reason") or str(f)
    return str(f)


def verdicts(rows, paper_threshold_mpa=PAPER_THRESHOLD_MPA):
    """Per knee study, computed from the rows: the lowest hip pressure with a stable gait and the highest
    one below it without; where the paper's threshold falls relative to them; whether the largest step-down
    grows with the hip pressure (Fig. 11's trend) and its range; what fails at each pressure."""
    out = {}
    for s in dict.fromkeys(r["knee_study"] for r in rows):
        rs = sorted((r for r in rows if r["knee_study"] == s), key=lambda r: r["hip_pressure_mpa"])
        walking = [r["hip_pressure_mpa"] for r in rs if r["gait"]]
        low = min(walking) if walking else None
        below = [r["hip_pressure_mpa"] for r in rs if not r["gait"] and low is not None and r["hip_pressure_mpa"] < low]
        holes = [r["hip_pressure_mpa"] for r in rs if not r["gait"] and low is not None and r["hip_pressure_mpa"] > low]
        lo_b = max(below) if below else None
        pp = paper_threshold_mpa
        if low is None:
            rel = "not comparable: no stable gait at any hip pressure studied"
        elif pp > low:
            rel = "above the study's limit: the model walks stably below it"
        elif lo_b is not None and pp > lo_b:
            rel = "inside the study's limit interval"
        elif lo_b is not None:
            rel = "below the study's limit: the model has no stable gait there"
        else:
            rel = "at or below the lowest pressure studied, with a gait there"
        sd = [(r["hip_pressure_mpa"], r["max_step_down_mm"]) for r in rs if r.get("max_step_down_mm") is not None]
        grows = len(sd) >= 2 and all(b[1] >= a[1] for a, b in zip(sd, sd[1:])) and sd[-1][1] > sd[0][1]
        fails = []
        for r in sorted(rs, key=lambda r: -r["hip_pressure_mpa"]):
            if r["gait"]:
                fails.append(f"{r['hip_pressure_mpa']:.2f} MPa: " + (
                    "no step-down up to the bisection's top fails" if r.get("first_failing_step_down_mm") is None
                    else f"{mode(r.get('step_down_failure'))} at a {r['first_failing_step_down_mm']:.2f} mm "
                         "step-down"))
            else:
                fails.append(f"{r['hip_pressure_mpa']:.2f} MPa: no gait, {mode(r.get('level_floor_failure'))} "
                             "on the level floor")
        modes_sd = sorted({mode(r.get("step_down_failure")) for r in rs if r["gait"]})
        out[s] = {"knee_study": s, "knee_pressure_mpa": rs[0]["knee_pressure_mpa"] if s == "fixed" else None,
                  "lowest_stable_mpa": low, "highest_unstable_below_mpa": lo_b, "holes_mpa": holes,
                  "paper_threshold_mpa": pp, "paper_threshold_relation": rel,
                  "limit_text": ("none" if low is None else
                                 (f"({lo_b:.2f}, {low:.2f}] MPa" if lo_b is not None else f"at or below {low:.2f} MPa")),
                  "step_down_grows_with_hip_pressure": bool(grows),
                  "step_down_min_mm": min(v for _, v in sd) if sd else None,
                  "step_down_max_mm": max(v for _, v in sd) if sd else None,
                  "step_down_at_lowest_mpa": sd[0][0] if sd else None,
                  "step_down_at_highest_mpa": sd[-1][0] if sd else None,
                  "step_down_failure_modes": ", ".join(modes_sd) or "none",
                  "what_fails": "; ".join(fails)}
    return out


def markdown(rows):
    """The study table in markdown (the tool's ``--table``)."""
    head = ("| knee | hip p (MPa) | gait | \\|lambda\\|max | level-floor failure | max step-down (mm) | "
            "failure after step-down | launch fraction | energy source |")
    lines = [head, "|" + "---|" * 9]
    for r in rows:
        lam = r.get("max_abs_eigenvalue")
        sd = r.get("max_step_down_mm")
        lines.append(f"| {r['knee_study']} {r['knee_pressure_mpa']:.2f} | {r['hip_pressure_mpa']:.2f} | "
                     f"{'stable' if r['gait'] else 'none'} | {'-' if lam is None else f'{lam:.3f}'} | "
                     f"{mode(r.get('level_floor_failure'))} | {'-' if sd is None else f'{sd:.2f}'} | "
                     f"{mode(r.get('step_down_failure'))} | {r['launch_fraction']:.2f} | "
                     f"{r.get('energy_source', '-')} |")
    return "\n".join(lines)
