"""The demo's studies (issues 10 item 7 and 11): a small Mike basin of attraction, the hip-pressure study
and the uncertainty bands, as ``summary.json`` entries that :func:`mike_ros.analysis.report.demo_report`
renders. The studies are the pure modules' (:mod:`mike_ros.studies.mike_basin`,
:mod:`mike_ros.studies.hip_study`) run on the study engine; the uncertainty bands come from the stored
200-sample study (26 min on this machine: too slow for the demo), with its provenance.
"""

import hashlib
import json
import os
import time

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
UNCERTAINTY_FILE = os.path.join("docs", "mike_uncertainty_200.json")


def _sha256(path):
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


def mike_basin(run_dir, quick, progress):
    """Mike's basin at 0.55 MPa in the theta x theta_dot slice (40 x 40; 16 x 16 with --quick), its figure
    (``mike_basin.png``) and the walking fraction."""
    from mike_ros.models.mike import load_params
    from mike_ros.studies import engine
    from mike_ros.studies import mike_basin as mb
    from mike_ros.studies.plots import plot_mike_basin

    grid, p = (16 if quick else 40), 0.55
    heights = [0.5e-3, 1e-3, 2e-3]
    t0 = time.perf_counter()
    params = load_params()
    study, meta = mb.make_study(params, [p], grid)
    progress(f"Mike basin {grid} x {grid} at {p} MPa on the study engine")
    res = engine.run_study(study, os.path.join(run_dir, "studies", "mike_basin"), quiet=True)
    per_p = mb.summarise(res.table, study, meta)
    ia, ib = study.context["slice_index"]
    arrows = [mb.step_down_states(params, p, meta["fixed_points"][0], heights, (ia, ib))]
    plot_mike_basin(res.table, study, per_p, arrows, os.path.join(run_dir, "mike_basin.png"))
    r = per_p[0]
    counts = sorted(r["outcome_counts"].items(), key=lambda kv: -kv[1])
    return dict(path="mike_basin.png", hip_pressure_mpa=p, grid=grid, cells=r["cells"], slice=meta["slice"],
                slice_text=" x ".join(meta["slice"]), window=meta["window"], walk_fraction=r["walk_fraction"],
                walk_percent=100 * r["walk_fraction"],
                outcome_counts=dict(counts), outcomes_text=", ".join(f"{k} {v}" for k, v in counts),
                max_steps=study.context["max_steps"], tol=study.context["tol"],
                step_downs=[dict(height_mm=1e3 * s["height_m"], survives=s["survives"],
                                 fall_reason=s["fall_reason"]) for s in arrows[0]],
                executor=res.executor, workers=res.workers, seconds=time.perf_counter() - t0)


def hip_study(run_dir, quick, progress, paper_threshold_mpa):
    """Issue 10 item 7's table (:mod:`mike_ros.studies.hip_study`): --quick runs 3 pressures, a 3 x 3
    launch grid and a 0.25 mm bisection resolution."""
    from mike_ros.models.mike import load_params
    from mike_ros.studies import hip_study as hs

    kw = (dict(pressures=(0.55, 0.35, 0.15), h_tol=2.5e-4, launch_grid=(3, 3)) if quick else
          dict(pressures=hs.PRESSURES_MPA, h_tol=5e-5, launch_grid=(6, 6)))
    progress(f"hip-pressure study over {', '.join(f'{p:.2f}' for p in kw['pressures'])} MPa, knee fixed at "
             "0.55 MPa and knee = hip")
    out = hs.run(load_params(), out_dir=os.path.join(run_dir, "studies", "hip_study"), quiet=True,
                 progress=progress, **kw)
    out["verdicts"] = hs.verdicts(out["rows"], paper_threshold_mpa)
    for r in out["rows"]:
        r["level_floor_failure_mode"] = hs.mode(r.get("level_floor_failure"))
        r["step_down_failure_mode"] = hs.mode(r.get("step_down_failure")) if r["gait"] else "-"
        r["gait_text"] = "stable" if r["gait"] else "none"
        r.setdefault("energy_source", "-")
        r.setdefault("max_abs_eigenvalue", None)
        r.setdefault("max_step_down_mm", None)
    out["launch_grid_text"] = " x ".join(str(v) for v in out["launch_grid"])
    return out


def uncertainty(progress, paper_threshold_mpa, config_name="mike.yaml"):
    """The 5-95 % bands of the low-pressure limit and of the 0.55 MPa step-down limit, with the dominating
    parameter, from the stored study file (``docs/mike_uncertainty_200.json``) and its provenance; says
    whether the config it was run with is the one this demo runs."""
    from mike_ros.config import config_dirs, find_config

    # the source tree's docs/, else the installed copy (share/mike_ros/docs/, beside share/mike_ros/config/)
    candidates = [os.path.join(REPO, UNCERTAINTY_FILE)] + [
        os.path.join(os.path.dirname(d), "docs", os.path.basename(UNCERTAINTY_FILE)) for d in config_dirs()]
    path = next((c for c in candidates if os.path.exists(c)), None)
    if path is None:
        return None, f"the stored study file {UNCERTAINTY_FILE} is neither in this tree nor installed"
    progress(f"uncertainty bands from the stored study {UNCERTAINTY_FILE}")
    with open(path, encoding="utf-8") as f:
        d = json.load(f)
    prov = d.get("provenance") or {}
    now = _sha256(find_config(config_name))
    out = dict(source="stored", file=UNCERTAINTY_FILE, samples=d["samples"], valid=d["valid"],
               sampling=d.get("sampling", "?"), ranges_source=d.get("ranges_source", "?"),
               n_parameters=len(d.get("parameters", {})), wall_s=d["engine"]["seconds"],
               executor=d["engine"]["executor"], step_down_protocol=d["protocols"]["step_down"],
               model=prov.get("model", "not recorded"), code_commit=prov.get("code_commit", "not recorded"),
               stored_in_commit=prov.get("stored_in_commit", "not recorded"),
               config_sha256=prov.get("config_sha256", "not recorded"), config_sha256_now=now,
               same_config=prov.get("config_sha256") == now)
    for key, name, scale in (("threshold", "threshold_mpa", 1.0), ("step_down", "max_step_down_m", 1e3)):
        o = d["outputs"][name]
        top = (o.get("sensitivity") or [{}])[0]
        out[key] = dict(n=o["n"], p5=o["p5"] * scale, p50=o["p50"] * scale, p95=o["p95"] * scale,
                        dominant=top.get("parameter", "none"), spearman=top.get("spearman"),
                        ranked_by=o.get("ranked_by", "?").split(":")[0])
    import inspect

    from mike_ros.studies import uncertainty as un

    # the stored JSON does not repeat the nominal pressure: the study command's (make_study's default)
    out["p_nominal_mpa"] = inspect.signature(un.make_study).parameters["p_nominal"].default
    out["paper_threshold_mpa"] = paper_threshold_mpa
    out["paper_in_threshold_band"] = out["threshold"]["p5"] <= paper_threshold_mpa <= out["threshold"]["p95"]
    return out, None
