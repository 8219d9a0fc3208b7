"""``mike-ros uncertainty``: Latin-hypercube uncertainty bands and sensitivity ranking of Mike's gait over
the EST parameters of ``config/mike.yaml`` (see :mod:`mike_ros.studies.uncertainty`), on the study engine.

JSON: the parameter ranges and where they come from; per output (low-pressure limit [MPa], largest
step-down at 0.55 MPa [m], fixed point theta [rad], theta_dot [rad/s], step time [s], largest |eigenvalue|)
its 5/50/95 % quantiles and the parameters ranked by sensitivity; the store and the engine run.
"""

import sys

from mike_ros.commands import _simplest_args as sa
from mike_ros.errors import UserError

LABELS = {"threshold_mpa": "low-pressure limit (MPa)", "max_step_down_m": "largest step-down at 0.55 MPa (mm)",
          "theta": r"fixed point $\theta$ at 0.55 MPa (rad)", "theta_dot": r"fixed point $\dot\theta$ (rad/s)",
          "step_time": "step time (s)", "max_abs_eigenvalue": r"largest $|\lambda|$",
          "co2_g_per_s": "CO$_2$ use at 0.55 MPa (g/s)", "knee_vent_tau_s": r"knee vent time constant $\tau_v$ (s)",
          "swing_knee_flexion_rad": "largest swing-knee flexion (rad)",
          "swing_extensor_150ms_mpa": "swing extensor 150 ms after heel strike (MPa)"}


def main(argv, prog="mike-ros uncertainty"):
    from mike_ros.studies import engine

    p = sa.parser(prog, "Uncertainty of Mike's pressure threshold, step-down tolerance and fixed point over the "
                        "estimated (EST) parameters: Latin hypercube samples, one trial each, on Dask.")
    p.add_argument("--samples", type=int, default=64, help="Latin-hypercube samples (default 64)")
    p.add_argument("--seed", type=int, default=1, help="seed of the Latin hypercube (default 1)")
    p.add_argument("--config", default="mike.yaml", help="parameter file (default config/mike.yaml)")
    p.add_argument("--pressure-step", type=float, default=0.05,
                   help="continuation step of the threshold search [MPa] (then bisection to 0.005 MPa)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--plot", metavar="FILE", help="write the distributions and sensitivities as PNG")
    engine.add_engine_args(p)
    args = p.parse_args(argv)
    engine_kw = engine.engine_kwargs(args)
    sa.check_plot(args)
    if not (0.005 <= args.pressure_step <= 0.2):
        raise UserError(f"--pressure-step {args.pressure_step}: give 0.005..0.2 MPa")
    from mike_ros.config import load_yaml
    from mike_ros.models.mike import params_from_config
    from mike_ros.studies import uncertainty as un

    cfg = load_yaml(args.config)
    params_from_config(cfg)  # the nominal config must be valid before any sampling
    study, meta = un.make_study(cfg, args.samples, seed=args.seed, p_step=args.pressure_step, config_name=args.config)
    out_dir = args.out or engine.default_out("mike-uncertainty", study)
    res = engine.run_study(study, out_dir, desc="uncertainty", **engine_kw)
    ana = un.analyse(res.table, study, meta)
    out = {"model": "mike", "parameters": {k: {"nominal": meta["nominal"][k], "range": b}
                                           for k, b in zip(meta["problem"]["names"], meta["problem"]["bounds"])},
           "ranges_source": meta["ranges_source"], "sampling": f"Latin hypercube (SALib), seed {args.seed}",
           "protocols": {"fixed_point": "mike_ros.analysis.mike_gait.fixed_point",
                         "threshold": "mike_ros.analysis.mike_gait.pressure_threshold",
                         "step_down": study.spec["step_down_protocol"]},
           **ana, "engine": res.summary(),
           "units": {"threshold_mpa": "MPa", "max_step_down_m": "m", "theta": "rad", "theta_dot": "rad/s",
                     "step_time": "s", "max_abs_eigenvalue": "1", "co2_g_per_s": "g/s", "knee_vent_tau_s": "s",
                     "swing_knee_flexion_rad": "rad", "swing_extensor_150ms_mpa": "MPa (gauge)"}}
    if args.plot:
        _plot(res.table, ana, args.plot)
        out["plot"] = args.plot
    if args.json:
        sa.emit_json(out)
    else:
        print(f"{ana['valid']} of {ana['samples']} samples walk at 0.55 MPa ({meta['ranges_source'].split(' (')[0]} ranges)")
        for k in ("threshold_mpa", "max_step_down_m", "theta", "theta_dot", "swing_knee_flexion_rad", "co2_g_per_s"):
            o = ana["outputs"][k]
            if "p50" in o:
                top = ", ".join(s["parameter"] for s in o["sensitivity"][:3])
                print(f"{k}: 5/50/95 % = {o['p5']:.4g} / {o['p50']:.4g} / {o['p95']:.4g} (n={o['n']}); most sensitive to {top}")
        print(f"store {res.store} ({res.executor}, {res.seconds:.1f} s)")
    return 0


def _plot(table, ana, path):
    import numpy as np

    from mike_ros.studies.plots import _plt, _save

    plt = _plt()
    keys = ("threshold_mpa", "max_step_down_m", "swing_knee_flexion_rad", "co2_g_per_s")
    from matplotlib.ticker import MaxNLocator

    fig, axes = plt.subplots(2, 5, figsize=(22, 8))
    for j, k in enumerate(keys):
        y = table.column(k).to_numpy()
        scale = 1e3 if k == "max_step_down_m" else 1.0
        y = y[np.isfinite(y)] * scale
        ax = axes[0, j]
        o = ana["outputs"][k]
        if y.size:
            ax.hist(y, bins=min(20, max(5, y.size // 3)), color="#4393c3", edgecolor="k")
            for q, ls in (("p5", ":"), ("p50", "-"), ("p95", ":")):
                ax.axvline(o[q] * scale, color="k", ls=ls, lw=1.2)
        ax.set_xlabel(LABELS[k])
        ax.set_ylabel("samples")
        ax.yaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_title(f"{o['n']} valid samples\n5 / 50 / 95 %: " + (" / ".join(f"{o[q] * scale:.3g}" for q in ("p5", "p50", "p95"))
                                                                 if y.size else "none"), fontsize=9)
        ax = axes[1, j]
        sens = o.get("sensitivity", [])
        if sens:
            use_s1 = o["ranked_by"].startswith("RBD-FAST")
            vals = [s["rbd_fast_S1"] if use_s1 else (s["spearman"] or 0.0) for s in sens][::-1]
            names = [s["parameter"] for s in sens][::-1]
            ax.barh(range(len(vals)), vals, color=["#b2182b" if v < 0 else "#2166ac" for v in vals])
            ax.set_yticks(range(len(vals)))
            ax.set_yticklabels(names, fontsize=7)
            ax.axvline(0, color="k", lw=0.8)
            ax.set_xlabel("RBD-FAST first-order index S1" if use_s1 else "Spearman rank correlation")
        ax.set_title("sensitivity, largest at the top", fontsize=9)
    # what the knee's bending hinges on: the extensors' vent time constant (mike_ros.analysis.knee_venting)
    tau = table.column("knee_vent_tau_s").to_numpy() * 1e3
    for row, k, ref in ((0, "swing_knee_flexion_rad", None), (1, "co2_g_per_s", 0.4)):
        ax = axes[row, 4]
        y = table.column(k).to_numpy()
        ok = np.isfinite(y) & np.isfinite(tau)
        ax.scatter(tau[ok], y[ok], s=10, color="#4393c3", edgecolor="k", lw=0.3)
        if ref is not None:
            ax.axhline(ref, color="#b2182b", ls="--", lw=1.2, label="paper IV-A: 0.4 g/s")
            ax.legend(fontsize=8)
        ax.set_xlabel(LABELS["knee_vent_tau_s"].replace("(s)", "(ms)"))
        ax.set_ylabel(LABELS[k])
        ax.set_title("against the knee vent time constant", fontsize=9)
    fig.suptitle(f"Mike: uncertainty over the EST parameters, {ana['samples']} Latin-hypercube samples "
                 f"({ana['valid']} walk at 0.55 MPa)", fontsize=11)
    fig.tight_layout(rect=(0, 0, 1, 0.94), w_pad=1.5)
    _save(fig, path)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
