"""Uncertainty of Mike's gait over the estimated (EST) parameters of ``config/mike.yaml``.

Plan: a Latin hypercube (SALib ``sample.latin``, seeded) of N samples over the plausible range of each
EST parameter; one trial per sample. A trial rebuilds the model from the config with the sample's values
(:func:`mike_ros.models.mike.params_from_config`, so every derived quantity follows) and measures

- the fixed point of the level-floor gait at 0.55 MPa (theta, theta_dot, step time, largest |eigenvalue|),
  :func:`mike_ros.analysis.mike_gait.fixed_point`;
- the low-pressure limit: the lowest regulator pressure with a stable gait,
  :func:`mike_ros.analysis.mike_gait.pressure_threshold` (continuation from 0.55 MPa, then bisection);
- the largest survivable step-down at 0.55 MPa: the experiment protocol
  ``mike_ros.experiments.protocols.step_down_sweep`` on the in-process rig (the code the ROS experiment node
  runs: hand launch, bisection on the height); the output records it (:data:`STEP_DOWN_PROTOCOL`). The
  threshold has no experiment protocol: mike_gait's is used.

Ranges: the plausible range written beside each EST value in the config (``{value: v, range: [lo, hi]}``,
or a ``<key>_range: [lo, hi]`` next to a numeric ``<key>``); a config without any is refused. Sensitivity: SALib's
RBD-FAST first-order index S1 (valid on LHS samples) and Spearman rank correlations (scipy); the ranking
is by S1 when there are at least 10 valid samples per parameter, else by |rho| (S1 is still reported).
"""

import copy
import math

import numpy as np

from mike_ros.errors import UserError
from mike_ros.studies.engine import Study

OUTPUTS = ("threshold_mpa", "max_step_down_m", "theta", "theta_dot", "step_time", "max_abs_eigenvalue",
           "co2_g_per_s", "knee_vent_tau_s", "swing_knee_flexion_rad", "swing_extensor_150ms_mpa")
RBD_M = 4
RBD_MIN_PER_PARAMETER = 10  # RBD-FAST's S1 estimates are biased and noisy below ~10 samples per parameter


def _get(cfg, path):
    cur = cfg
    for k in path.split("."):
        cur = cur[k]
    return cur["value"] if isinstance(cur, dict) and "value" in cur else cur


def _set(cfg, path, value):
    keys = path.split(".")
    cur = cfg
    for k in keys[:-1]:
        cur = cur[k]
    if isinstance(cur[keys[-1]], dict) and "value" in cur[keys[-1]]:
        cur[keys[-1]]["value"] = value  # an estimate written {value, range}
    else:
        cur[keys[-1]] = value


# Config sections whose ranges are not sampled: the hand launch (launch.*) is the input of a protocol (the
# step-down experiment starts from it), not a property of Mike; sampling it would measure the launch basin
# (a narrow band, config/mike.yaml) instead of the model's parameter uncertainty. PAPER values carry no range.
NOT_SAMPLED = ("launch.",)


def config_ranges(cfg):
    """{path: (lo, hi)} of every estimate written ``{value: v, range: [lo, hi]}`` in the config
    (:func:`mike_ros.models.mike.est_ranges`) and of every ``<key>_range: [lo, hi]`` beside a numeric ``<key>``,
    except the sections in :data:`NOT_SAMPLED`."""
    from mike_ros.models.mike import est_ranges

    out = {k: (lo, hi) for k, (_v, lo, hi) in est_ranges(cfg).items() if not k.startswith(NOT_SAMPLED)}

    def walk(d, prefix):
        for k, v in d.items():
            if isinstance(v, dict):
                walk(v, prefix + k + ".")
            elif k.endswith("_range") and isinstance(v, (list, tuple)) and len(v) == 2:
                base = k[: -len("_range")]
                if (isinstance(d.get(base), (int, float)) and not isinstance(d.get(base), bool)
                        and not (prefix + base).startswith(NOT_SAMPLED)):
                    out[prefix + base] = (float(v[0]), float(v[1]))

    walk(cfg, "")
    return out


def parameter_ranges(cfg):
    """(ranges, source): the plausible ranges the config writes beside its EST values."""
    rng = config_ranges(cfg)
    if not rng:
        raise UserError("the parameter file gives no plausible ranges: write each estimate as "
                        "{value: v, range: [lo, hi]} (see config/mike.yaml)")
    source = "config: the range written beside each EST value"
    for k, (lo, hi) in rng.items():
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise UserError(f"config range of '{k}' must be [lo, hi] with lo < hi, got [{lo}, {hi}]")
    return dict(sorted(rng.items())), source


def trial_batch(ctx, ids, seeds):
    """One trial per LHS sample: fixed point at p_nominal, pressure threshold, largest step-down."""
    from mike_ros.analysis import knee_venting as kv
    from mike_ros.analysis import mike_gait as mg
    from mike_ros.models.mike import params_from_config

    n = ids.size
    cols = {k: np.full(n, np.nan) for k in OUTPUTS}
    status = np.zeros(n, dtype=np.int8)  # 0 ok, 1 invalid parameters, 2 no gait at p_nominal
    for k, tid in enumerate(ids):
        cfg = copy.deepcopy(ctx["config"])
        for j, path in enumerate(ctx["names"]):
            _set(cfg, path, float(ctx["X"][tid][j]))
        try:
            params = params_from_config(cfg)
        except UserError:
            status[k] = 1
            continue
        p0 = ctx["p_nominal"]
        try:
            fp = mg.fixed_point(params, p0)
        except mg.Fell:
            status[k] = 2
            continue
        if not (fp["converged"] and fp["stable"]):
            status[k] = 2
            continue
        cols["theta"][k], cols["theta_dot"][k] = fp["theta"], fp["theta_dot"]
        cols["step_time"][k], cols["max_abs_eigenvalue"][k] = fp["step_time"], fp["max_abs_eig"]
        # does the swing knee bend (paper IV-B)? It hinges on the extensors' vent time constant
        cols["co2_g_per_s"][k] = fp["co2_g_per_s"]
        cols["knee_vent_tau_s"][k] = kv.knee_vent_time_constant(params)
        cols["swing_knee_flexion_rad"][k], cols["swing_extensor_150ms_mpa"][k] = kv.swing_knee_flexion(
            params, fp["x"], p0)
        th = mg.pressure_threshold(params, p_hi=p0, step=ctx["p_step"], tol=ctx["p_tol"])
        if th["threshold_mpa"] is not None:
            cols["threshold_mpa"][k] = th["threshold_mpa"]
        cols["max_step_down_m"][k] = _max_step_down(params, p0, ctx)
    cols["status"] = status
    return cols


STEP_DOWN_PROTOCOL = ("mike_ros.experiments.protocols.step_down_sweep on the InProcessRig (hand launch, step-down met "
                      "in step 13, 10 steps after it; the experiment node's protocol)")


def step_down_protocol():
    """The step-down protocol the study uses (recorded in the study spec and the output)."""
    return STEP_DOWN_PROTOCOL


def _max_step_down(params, p0, ctx):
    """Largest survivable step-down [m] at ``p0``: the experiment protocol (the same code the ROS
    experiment node runs) on the in-process rig."""
    from mike_ros.experiments.protocols import step_down_sweep
    from mike_ros.experiments.rigs import InProcessRig
    from mike_ros.simulation import MikePlant

    rig = InProcessRig(plant=MikePlant(pressure_mpa=p0, params=params))
    row = step_down_sweep(rig, p0, max_height_m=ctx["h_hi"], resolution_m=ctx["h_tol"])
    return float("nan") if row["max_step_down_m"] is None else float(row["max_step_down_m"])


def make_study(cfg, n_samples, seed=1, p_nominal=0.55, p_step=0.05, p_tol=0.005, h_hi=0.008, h_tol=5e-5,
               batch_size=1, config_name="mike.yaml"):
    from SALib.sample import latin

    if not (2 <= n_samples <= 100000):
        raise UserError(f"--samples {n_samples}: give 2..100000")
    ranges, source = parameter_ranges(cfg)
    if not ranges:
        raise UserError("config/mike.yaml has none of the EST parameters this study varies")
    names = list(ranges)
    problem = {"num_vars": len(names), "names": names, "bounds": [list(ranges[k]) for k in names]}
    X = latin.sample(problem, int(n_samples), seed=int(seed))
    ctx = {"config": cfg, "names": names, "X": X, "p_nominal": p_nominal, "p_step": p_step, "p_tol": p_tol,
           "h_hi": h_hi, "h_tol": h_tol}
    spec = {"model": "mike", "step_down_protocol": step_down_protocol(), "config_name": config_name, "config": cfg, "ranges": {k: list(v) for k, v in ranges.items()},
            "n_samples": int(n_samples), "lhs_seed": int(seed), "p_nominal": p_nominal, "p_step": p_step,
            "p_tol": p_tol, "h_hi": h_hi, "h_tol": h_tol}
    study = Study(name="mike-uncertainty", n_trials=int(n_samples), batch_size=batch_size, trial_batch=trial_batch,
                  context=ctx, spec=spec, seed=int(seed), cost_s=10.0)
    return study, {"problem": problem, "ranges_source": source, "nominal": {k: _get(cfg, k) for k in names}}


def analyse(table, study, meta):
    """Distributions (5/50/95 %) of each output and the sensitivity ranking."""
    from scipy.stats import spearmanr

    ctx = study.context
    X = np.asarray(ctx["X"])
    status = table.column("status").to_numpy()
    problem = meta["problem"]
    out = {"samples": int(X.shape[0]), "valid": int((status == 0).sum()),
           "invalid_parameters": int((status == 1).sum()), "no_gait_at_nominal": int((status == 2).sum()),
           "outputs": {}}
    for name in OUTPUTS:
        y = table.column(name).to_numpy()
        ok = np.isfinite(y)
        entry = {"n": int(ok.sum())}
        if ok.sum() >= 1:
            q = np.percentile(y[ok], [5, 50, 95])
            entry.update({"p5": float(q[0]), "p50": float(q[1]), "p95": float(q[2]), "min": float(y[ok].min()),
                          "max": float(y[ok].max())})
        sens = []
        if ok.sum() >= 3:
            for j, pname in enumerate(problem["names"]):
                xj = X[ok, j]
                rho = spearmanr(xj, y[ok]).statistic if np.ptp(y[ok]) > 0 else float("nan")
                sens.append({"parameter": pname, "spearman": float(rho) if np.isfinite(rho) else None})
            if ok.sum() >= 2 * RBD_M + 1 and np.ptp(y[ok]) > 0:
                from SALib.analyze import rbd_fast

                sub = {**problem}
                r = rbd_fast.analyze(sub, X[ok], y[ok], M=RBD_M, seed=study.seed, print_to_console=False)
                for j, s in enumerate(sens):
                    s["rbd_fast_S1"] = float(r["S1"][j])
                    s["rbd_fast_S1_conf"] = float(r["S1_conf"][j])
            if ok.sum() >= RBD_MIN_PER_PARAMETER * X.shape[1] and "rbd_fast_S1" in (sens[0] if sens else {}):
                sens.sort(key=lambda s: -s["rbd_fast_S1"])
                entry["ranked_by"] = "RBD-FAST S1 (SALib)"
            else:
                sens.sort(key=lambda s: -abs(s["spearman"] or 0.0))
                entry["ranked_by"] = (f"|Spearman rho|: {int(ok.sum())} valid samples, fewer than the "
                                      f"{RBD_MIN_PER_PARAMETER} per parameter RBD-FAST needs (its S1 are noise there)")
        entry["sensitivity"] = sens
        out["outputs"][name] = entry
    return out
