"""Mike's basin of attraction in a 2-D slice of the heel-strike section (paper Section IV-C: "We would have
liked to create a figure of its basin of attraction like Fig. 7").

Section (:mod:`mike_ros.analysis.mike_gait`): just after heel strike, mirrored,
    x = (theta [rad], theta_dot [rad/s], swing_rate [rad/s], p_swing_fwd, p_stance_fwd, p_knee_swing,
         p_knee_stance [Pa]).
A slice fixes all coordinates but two at the level-floor fixed point x* of the closed-loop gait at the
given pressure and varies the two (default theta, theta_dot) over a regular grid of cells. Each cell's
centre is one trial: the closed loop (model + feet-forward controller, the step map S of mike_gait) is run
from it, heel strike after heel strike, until

- the state is within ``tol`` of x* in the scaled norm max_i |x_i - x*_i| / s_i (s = 0.01 rad, 0.05 rad/s,
  0.05 rad/s, 1 % of the pressure for the four pressures: the scales of mike_gait's Newton solver)
  -> ``walks`` (converged to the gait; with |lambda|max < 1 at x* a state that close stays);
- the walker falls -> its fall mode (forward, backward, stalled, stance knee buckled, scuff, bent-knee
  landing, swing knee over-flexed);
- ``max_steps`` heel strikes pass without either -> ``walking, not converged`` (slow convergence or
  another attractor).

Pressures: the model has two regulators, one for the hip muscles (A, B) and one for the knee extensors
(C, D). ``hip_pressure_mpa`` sets the hip's; ``knee_pressure_mpa`` the knees' (None: the same as the hip's,
as on the paper's Mike, whose one regulator fed both, paper IV-B). A fixed knee pressure isolates what the
hip's stiffness does, the paper's question (Section V).
Several pressures form one study (trial id = pressure index * cells + cell index, cells row-major with
the second slice coordinate the slow index).
"""

import math

import numpy as np

from mike_ros.errors import UserError
from mike_ros.studies.engine import Study

OUTCOMES = ("walks", "walking, not converged", "fell forward", "fell backward", "stalled (backward)",
            "stance knee buckled", "scuff (stumble)", "bent-knee landing", "swing knee over-flexed",
            "invalid start")
WALKS, NOT_CONVERGED, INVALID = 0, 1, 9
# walks black (Fig. 4's basin A), forward falls warm, backward falls blue, knee failures red/orange/purple
OUTCOME_COLORS = ("#1a1a1a", "#8c8c8c", "#f4a582", "#92c5de", "#2166ac", "#b2182b", "#fee090", "#e08214",
                  "#8073ac", "#ffffff")
SCALE_NAMES = ("theta", "theta_dot", "swing_rate", "p_swing_fwd", "p_stance_fwd", "p_knee_swing", "p_knee_stance")


def fall_outcome(reason):
    """Outcome code of a fall from MikeModel.fall_reason (its messages in models/mike.py)."""
    r = (reason or "").lower()
    if r.startswith("stalled"):
        return 4
    if "buckled" in r:
        return 5
    if "scuff" in r:
        return 6
    if "knee still bent" in r or "toe stub" in r:
        return 7
    if "over-flexed" in r:
        return 8
    if "backward" in r:
        return 3
    return 2  # "fell forward: stance leg past ..." and any other forward fall


def scales(pressure_pa):
    from mike_ros.analysis.mike_gait import _scales

    return _scales(pressure_pa)


def default_window(names, x_fp):
    """Slice window around the fixed point: theta 0.01-0.40 rad, theta_dot -1.6..0 rad/s, swing_rate
    -1.6..+0.4 rad/s, pressures 0..1.2 x their fixed-point value (at least 0..0.1 MPa). At 0.35-0.55 MPa
    the walking band runs diagonally through the theta x theta_dot window and ends inside it."""
    spans = {"theta": (0.01, 0.40), "theta_dot": (-1.6, 0.0), "swing_rate": (-1.6, 0.4)}
    out = []
    for n in names:
        if n in spans:
            out.extend(spans[n])
        else:
            v = x_fp[SCALE_NAMES.index(n)]
            out.extend((0.0, max(1.2 * v, 1e5)))
    return out


def parse_slice(text):
    names = [s.strip() for s in (text or "theta,theta_dot").split(",")]
    if len(names) != 2 or names[0] == names[1] or any(n not in SCALE_NAMES for n in names):
        raise UserError(f"--slice {text!r}: give two different section coordinates out of {', '.join(SCALE_NAMES)}, "
                        "e.g. theta,theta_dot")
    return names


def parse_pressures(text, params, option="--hip-pressure"):
    from mike_ros.models.mike import MPA, check_pressure

    out = []
    for s in str(text).split(","):
        try:
            v = float(s)
        except ValueError:
            raise UserError(f"{option} {text!r}: give pressures in MPa separated by commas, e.g. 0.35,0.45,0.55") from None
        if not math.isfinite(v):
            raise UserError(f"{option} {s} is not a finite number")
        check_pressure(v, params)
        if v * MPA > params.muscle_limit + 1:
            raise UserError(f"{option} {v} MPa exceeds the muscles' limit {params.muscle_limit / MPA} MPa (paper IV-C)")
        out.append(v)
    if len(set(out)) != len(out):
        raise UserError(f"{option} {text!r}: a pressure appears twice")
    return out


def centres(window, n):
    a = window[0] + (np.arange(n) + 0.5) * (window[1] - window[0]) / n
    b = window[2] + (np.arange(n) + 0.5) * (window[3] - window[2]) / n
    return a, b


_MODELS = {}  # (model key, pressure index) -> MikeModel: building one costs ~20 ms, as much as 4 steps


def _model(ctx, pressure_mpa, cls):
    """The process's model for this study and pressure. Reusing it is pure: every trial starts with
    start_closed_loop -> MikeModel.reset, which sets the whole state (tests: batch-split independence)."""
    knee = ctx.get("knee_pressure_mpa")
    key = (ctx["model_key"], float(pressure_mpa), knee)
    m = _MODELS.get(key)
    if m is None:
        if len(_MODELS) > 16:
            _MODELS.clear()
        m = _MODELS[key] = cls(ctx["params"], pressure_mpa=pressure_mpa, knee_pressure_mpa=knee)
    return m


def trial_batch(ctx, ids, seeds):
    """Study trials: follow the closed loop from each cell centre (see the module docstring)."""
    from mike_ros.analysis.mike_gait import ic_from_section, run_closed_loop, start_closed_loop
    from mike_ros.models.mike import MikeModel

    n = ctx["grid"]
    a_c, b_c = centres(ctx["window"], n)
    ia, ib = ctx["slice_index"]
    out_code = np.empty(ids.size, dtype=np.int8)
    out_steps = np.empty(ids.size, dtype=np.int16)
    out_dist = np.empty(ids.size, dtype=np.float64)
    for k, tid in enumerate(ids):
        ip, cell = divmod(int(tid), n * n)
        pr = ctx["pressures_mpa"][ip]
        x_fp = np.asarray(ctx["fixed_points"][ip], dtype=float)
        m = _model(ctx, pr, MikeModel)
        sc = scales(m.pressure)
        x = x_fp.copy()
        x[ia] = a_c[cell % n]
        x[ib] = b_c[cell // n]
        code, steps, dist = INVALID, 0, float("nan")
        # gauge pressures: a vented muscle that lengthens sits a few Pa below atmosphere (-4 Pa at the 0.55 MPa
        # fixed point of the valve-flow model), so only clearly negative ones are invalid starts
        if x[0] > 0.0 and all(x[3:] >= -1e3):
            ctl = start_closed_loop(m, ic_from_section(x, m.pressure))
            code = NOT_CONVERGED
            for steps in range(1, ctx["max_steps"] + 1):
                heels = run_closed_loop(m, ctl, n_steps=1)
                if m.fallen or not heels:
                    code = fall_outcome(m.fall_reason) if m.fallen else 4
                    steps -= 1
                    break
                d = float(np.max(np.abs((np.asarray(heels[-1].data["section"]) - x_fp) / sc)))
                dist = d
                if d < ctx["tol"]:
                    code = WALKS
                    break
        out_code[k], out_steps[k], out_dist[k] = code, steps, dist
    return {"pressure_index": (ids // (n * n)).astype(np.int16), "cell": (ids % (n * n)).astype(np.int64),
            "outcome": out_code, "steps": out_steps, "distance": out_dist}


def make_study(params, pressures_mpa, grid, slice_names=("theta", "theta_dot"), window=None, max_steps=60,
               tol=0.2, batch_size=None, fixed_points=None, config_name="mike.yaml", knee_pressure_mpa=None):
    """Build the study (computes the fixed point per pressure on the client). Returns (study, meta)."""
    from dataclasses import asdict

    from mike_ros.analysis.mike_gait import Fell, fixed_point_continued

    if not isinstance(grid, int) or not 2 <= grid <= 2000:
        raise UserError(f"--grid {grid}: give an integer 2..2000 cells per axis")
    if not (1 <= max_steps <= 10000):
        raise UserError(f"--max-steps {max_steps}: give 1..10000")
    if not (tol > 0 and math.isfinite(tol)):
        raise UserError(f"--tol {tol}: give a positive number (scaled distance to the fixed point)")
    fps = []
    fp_info = []
    for i, pr in enumerate(pressures_mpa):
        if fixed_points is not None:
            fps.append([float(v) for v in fixed_points[i]])
            fp_info.append(None)
            continue
        try:
            fp = fixed_point_continued(params, pr, knee_pressure_mpa=knee_pressure_mpa)
        except Fell as exc:
            raise UserError(f"no level-floor gait at --hip-pressure {pr} MPa (the walker {exc}): no basin to map; "
                            "give pressures above the threshold (mike-ros fixed-point --model mike)") from None
        if not fp["converged"]:
            raise UserError(f"the fixed point at {pr} MPa did not converge (residual {fp['residual']:.2g})")
        fps.append([float(v) for v in fp["x"]])
        fp_info.append({"max_abs_eigenvalue": fp["max_abs_eig"], "stable": fp["stable"], "step_time": fp["step_time"],
                        "step_length": fp["step_length"]})
    names = list(slice_names)
    idx = [SCALE_NAMES.index(n) for n in names]
    if window is None:
        window = default_window(names, fps[-1])
    window = [float(v) for v in window]
    if len(window) != 4 or not (window[0] < window[1] and window[2] < window[3]) or not all(map(math.isfinite, window)):
        raise UserError(f"--window {window}: give LO1 HI1 LO2 HI2, increasing and finite")
    n_trials = len(pressures_mpa) * grid * grid
    if batch_size is None:
        # 16-64 cells (~0.05-1 CPU-s: ~2-15 ms a cell) per batch: large against the per-batch cost (a Dask task, a Parquet
        # file: a few ms), and enough batches to balance the workers
        batch_size = int(min(64, max(16, n_trials // 128)))
    import hashlib
    import json

    model_key = hashlib.sha256(json.dumps(asdict(params), sort_keys=True).encode()).hexdigest()
    ctx = {"model_key": model_key, "params": params, "pressures_mpa": list(pressures_mpa), "fixed_points": fps, "grid": grid,
           "window": window, "slice_index": idx, "max_steps": int(max_steps), "tol": float(tol),
           "knee_pressure_mpa": None if knee_pressure_mpa is None else float(knee_pressure_mpa)}
    spec = {"model": "mike", "config": config_name, "params": asdict(params), "pressures_mpa": list(pressures_mpa),
            "fixed_points": fps, "grid": grid, "slice": names, "window": window, "max_steps": int(max_steps),
            "tol": float(tol)}
    if knee_pressure_mpa is not None:  # absent when equal to the hip's: earlier stores still resume
        spec["knee_pressure_mpa"] = float(knee_pressure_mpa)
    study = Study(name="mike-basin", n_trials=n_trials, batch_size=batch_size, trial_batch=trial_batch,
                  context=ctx, spec=spec, cost_s=0.05)
    return study, {"fixed_points": fps, "fixed_point_info": fp_info, "slice": names, "window": window}


def summarise(table, study, meta):
    """Per pressure: fraction of the slice that walks, and the count of each outcome."""
    ctx = study.context
    n2 = ctx["grid"] ** 2
    code = table.column("outcome").to_numpy()
    pi = table.column("pressure_index").to_numpy()
    out = []
    for i, pr in enumerate(ctx["pressures_mpa"]):
        c = code[pi == i]
        counts = {OUTCOMES[k]: int((c == k).sum()) for k in range(len(OUTCOMES)) if (c == k).any()}
        valid = int((c != INVALID).sum())
        out.append({"hip_pressure_mpa": pr, "fixed_point": ctx["fixed_points"][i],
                    "fixed_point_info": meta["fixed_point_info"][i], "cells": n2,
                    "walk_fraction": float((c == WALKS).sum() / n2),
                    "walk_fraction_of_valid": float((c == WALKS).sum() / valid) if valid else 0.0,
                    "outcome_counts": counts})
    return out


def step_down_states(params, pressure_mpa, x_fp, heights_m, slice_index, knee_pressure_mpa=None):
    """States the walker reaches at the first heel strike on the lower floor after a step-down of each
    height (Fig. 7's white arrow), from the fixed-point gait; plus whether it keeps walking.

    Uses :func:`mike_ros.analysis.mike_gait.survives_step_down` (edge mid-stride two steps ahead, 12 steps
    after it): the one step-down protocol of the pure code."""
    from mike_ros.analysis.mike_gait import survives_step_down

    pts = []
    for h in heights_m:
        ok, reason, heels = survives_step_down(params, pressure_mpa, float(h), x_fp=np.asarray(x_fp),
                                               knee_pressure_mpa=knee_pressure_mpa)
        low = [e for e in heels if e.data["floor"] < -0.5 * h]
        if not low:
            pts.append({"height_m": float(h), "state": None, "survives": bool(ok), "fall_reason": reason})
            continue
        s = np.asarray(low[0].data["section"], dtype=float)
        pts.append({"height_m": float(h), "state": [float(s[slice_index[0]]), float(s[slice_index[1]])],
                    "section": [float(v) for v in s], "survives": bool(ok), "fall_reason": reason})
    return pts


def outcome_image(table, study, ip):
    n = study.context["grid"]
    code = table.column("outcome").to_numpy()
    pi = table.column("pressure_index").to_numpy()
    return code[pi == ip].reshape(n, n)  # rows: second slice coordinate
