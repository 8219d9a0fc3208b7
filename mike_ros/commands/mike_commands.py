"""CLI entry points for Mike's model: ``mike-ros fixed-point --model mike`` and ``mike-ros walk``.

Both run the pure model (:mod:`mike_ros.models.mike`) in closed loop with the feet-forward valve logic;
no ROS. SI units in the output unless a key says otherwise (``pressure_mpa``, ``co2_g_per_s``).
"""

import argparse
import json
import math
import sys

from mike_ros.errors import CliParser, UserError

PAPER = {"co2_g_per_s": 0.4, "threshold_mpa": 0.35, "max_pressure_mpa": 0.55, "mass_kg": 7.0,
         "source": "Wisse et al. 2005, Sections IV-A..IV-C"}


def _finite(name, v):
    if not math.isfinite(v):
        raise UserError(f"{name} must be a finite number, got {v}")
    return v


def _common(p):
    p.add_argument("--model", choices=["mike"], default="mike", help="the model (only 'mike' here)")
    p.add_argument("--pressure", type=float, default=0.55,
                   help="both regulators' pressure in MPa, 0.1-0.6 (paper IV-B); default 0.55 as in Fig. 9")
    p.add_argument("--hip-pressure", type=float, default=None,
                   help="hip regulator (muscle groups A, B) in MPa, Fig. 11's axis (default: --pressure)")
    p.add_argument("--knee-pressure", type=float, default=None,
                   help="knee regulator (extensor groups C, D) in MPa (default: --pressure)")
    p.add_argument("--config", default="mike.yaml", help="parameter file (default config/mike.yaml)")
    p.add_argument("--gamma", type=float, default=None, help="floor slope [rad] (Mike: level floor, 0)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def _params(args):
    from dataclasses import replace

    from mike_ros.models.mike import check_pressure, load_params

    params = load_params(args.config)
    _finite("--pressure", args.pressure)
    check_pressure(args.pressure, params)
    for name, v in (("--hip-pressure", args.hip_pressure), ("--knee-pressure", args.knee_pressure)):
        if v is not None:
            _finite(name, v)
            check_pressure(v, params, name)
    # the two regulators [MPa]: each defaults to --pressure
    args.hip = args.pressure if args.hip_pressure is None else args.hip_pressure
    args.knee = args.pressure if args.knee_pressure is None else args.knee_pressure
    if args.gamma is not None:
        _finite("--gamma", args.gamma)
        if abs(args.gamma) >= 0.2:
            raise UserError(f"--gamma {args.gamma} rad is not a small slope; give |gamma| < 0.2")
        params = replace(params, gamma=args.gamma).validate()
    return params


def _emit(obj):
    json.dump(obj, sys.stdout, indent=1, allow_nan=False)
    sys.stdout.write("\n")


def fixed_point_main(argv, prog="mike-ros fixed-point"):
    """``mike-ros fixed-point --model mike [--pressure P] [--json]``."""
    p = CliParser(prog=prog, description="Fixed point and eigenvalues of Mike's closed-loop gait "
                                "(Poincare section just after heel strike, Newton on the step map).")
    _common(p)
    args = p.parse_args(argv)
    params = _params(args)
    from mike_ros.analysis.mike_gait import Fell, eig_json, fixed_point_continued, step_ledger

    try:
        fp = fixed_point_continued(params, args.hip, knee_pressure_mpa=args.knee)
    except Fell as exc:
        raise UserError(f"no gait found at hip {args.hip} / knee {args.knee} MPa: the walker {exc}; "
                        "try a higher pressure") from None
    from mike_ros.models.pneumatics import hip_stiffness

    out = {
        "model": "mike", "pressure_mpa": args.hip, "hip_pressure_mpa": args.hip, "knee_pressure_mpa": args.knee,
        "theta": fp["theta"], "theta_dot": fp["theta_dot"],
        "step_time": fp["step_time"], "eigenvalues": eig_json(fp["eigenvalues"]), "stable": fp["stable"],
        "max_abs_eigenvalue": fp["max_abs_eig"], "section": fp["section"], "section_state": [float(v) for v in fp["x"]],
        "section_units": ["rad", "rad/s", "rad/s", "Pa", "Pa", "Pa", "Pa"], "converged": fp["converged"],
        "residual": fp["residual"], "step_length": fp["step_length"], "speed": fp["speed"],
        "co2_g_per_s": fp["co2_g_per_s"], "gas_vented_g_per_s": fp["co2_vented_g_per_s"],
        "heel_strike_energy_loss": fp["energy_loss_heel"],
        "hip_angle_at_heel_strike": fp["hip_angle_at_heel_strike"], "hip_setpoint": params.phi_sp,
        "hip_stiffness_at_setpoint": hip_stiffness(params, args.hip * 1e6),
        "hip_stiffness_at_heel_strike": hip_stiffness(params, args.hip * 1e6, fp["hip_angle_at_heel_strike"]),
        "knee_timer_pending_at_heel_strike": fp["knee_timer_pending"], "units": "SI (rad, s, m, Pa)",
        "paper": PAPER,
    }
    sl = step_ledger(params, args.hip, fp["x"], knee_pressure_mpa=args.knee)
    out["energy_ledger"] = dict(sl["ledger"], units="J over one step (heel strike to heel strike)",
                                note="works of hip groups A/B (hip_swing_fwd = the group pulling the swing leg "
                                "forward), the swing-knee extensors with their passive springs, viscous damping, "
                                "dry friction; losses = kinetic energy lost at the heel strike and knee strikes; "
                                "balance = works - losses - energy_change")
    out["fall_margins"] = sl["margins"]
    if args.json:
        _emit(out)
    else:
        ev = ", ".join(f"{e['re']:+.5f}{e['im']:+.5f}i" for e in out["eigenvalues"][:3])
        print(f"Mike at hip {args.hip} / knee {args.knee} MPa: theta={fp['theta']:.6f} rad theta_dot={fp['theta_dot']:.6f} rad/s "
              f"step_time={fp['step_time']:.4f} s step_length={fp['step_length']:.4f} m speed={fp['speed']:.3f} m/s "
              f"CO2={fp['co2_g_per_s']:.3f} g/s (paper 0.4)")
        print(f"largest eigenvalues: {ev}  |lambda|max={fp['max_abs_eig']:.4f} "
              f"({'stable' if fp['stable'] else 'unstable'})")
    return 0


# A swing leg launched faster than this [rad/s] would sweep Mike's whole 0.8 rad interleg range in 80 ms:
# no hand launch gives that and no hip muscle brakes it; the integrator would only grind through it.
MAX_SWING_RATE_RAD_S = 10.0


def check_launch_rates(theta_dot, swing_rate, params):
    """Refuse launch rates the model cannot represent (instead of integrating them for hours).

    The stance foot stays on the floor only while the centripetal acceleration of the hip,
    theta_dot^2 * L, is below g (a point-foot walker lifts off beyond theta_dot = sqrt(g / L), about
    3.7 rad/s for Mike's 0.7 m legs); the model has no flight phase."""
    limit = math.sqrt(params.g / params.leg_length)
    if not abs(theta_dot) < limit:
        raise UserError(f"--theta-dot {theta_dot} rad/s is too fast: beyond sqrt(g/L) = {limit:.2f} rad/s the "
                        f"stance foot leaves the floor (the model has no flight phase)")
    if not abs(swing_rate) <= MAX_SWING_RATE_RAD_S:
        raise UserError(f"--swing-rate {swing_rate} rad/s is too fast: give |rate| <= {MAX_SWING_RATE_RAD_S:g} "
                        f"rad/s (faster would sweep the whole interleg range in under 80 ms)")


def _step_down_arg(s):
    try:
        h, x = s.split("@")
        return float(x), float(h)
    except ValueError:
        raise argparse.ArgumentTypeError(f"step-down '{s}' must be HEIGHT@POSITION in metres, e.g. 0.02@1.5")


def walk_main(argv, prog="mike-ros walk"):
    """``mike-ros walk --model mike --pressure P --steps N [--json] [--plot F]``."""
    p = CliParser(prog=prog, description="Simulate N steps of Mike in closed loop (feet-forward "
                                "valve control, Section IV-B) from a hand launch; no ROS.")
    _common(p)
    p.add_argument("--steps", type=int, default=10, help="number of steps (heel strikes), default 10")
    p.add_argument("--plot", metavar="FILE", help="write theta at each heel strike and the hip/knee angles as PNG")
    p.add_argument("--step-down", action="append", type=_step_down_arg, default=[], metavar="H@X",
                   help="a step-down of H m at x = X m (repeatable)")
    p.add_argument("--theta", type=float, default=None, help="launch stance-leg angle [rad] (default config)")
    p.add_argument("--theta-dot", type=float, default=None, help="launch stance-leg rate [rad/s] (default config)")
    p.add_argument("--swing-rate", type=float, default=None, help="launch swing-leg rate [rad/s] (default config)")
    p.add_argument("--quiet", action="store_true", help="no progress bar (it shows only when stderr is a terminal)")
    args = p.parse_args(argv)
    from mike_ros.commands._simplest_args import check_plot

    check_plot(args)
    if args.steps < 1 or args.steps > 100000:
        raise UserError(f"--steps {args.steps} must be between 1 and 100000")
    params = _params(args)
    from mike_ros.analysis.mike_gait import walk
    from mike_ros.models.mike import InitialCondition
    from mike_ros.models.terrain import Floor

    floor = Floor(args.step_down, leg_length=params.leg_length)
    L = params.launch
    ic = InitialCondition(
        stance="inner",
        theta=_finite("--theta", args.theta if args.theta is not None else L["theta_rad"]),
        theta_dot=_finite("--theta-dot", args.theta_dot if args.theta_dot is not None else L["theta_dot_rad_s"]),
        swing_rate=_finite("--swing-rate", args.swing_rate if args.swing_rate is not None else L["swing_rate_rad_s"]))
    if not (0.0 < ic.theta < 0.8):
        raise UserError(f"--theta {ic.theta} rad must be in (0, 0.8): the stance foot starts in front of the hip")
    check_launch_rates(ic.theta_dot, ic.swing_rate, params)
    from mike_ros.progress import bar

    with bar(total=args.steps, desc="walk", unit="step", quiet=args.quiet) as b:
        res = walk(params, args.hip, n_steps=args.steps, ic=ic, floor=floor, record=bool(args.plot),
                   knee_pressure_mpa=args.knee, on_step=lambda e: b.update(1))
    steps = res["steps"]
    t_total = res["t"]
    dist = (steps[-1]["x"] - 0.0) if steps else 0.0
    out = {
        "model": "mike", "pressure_mpa": args.hip, "hip_pressure_mpa": args.hip, "knee_pressure_mpa": args.knee,
        "steps_requested": args.steps, "steps_taken": len(steps),
        "fell": res["fell"], "fall_reason": res["fall_reason"], "time": t_total, "distance": dist,
        "fall": _fall_json(res["model"].fall_info),
        "speed": dist / t_total if t_total > 0 else 0.0,
        "co2_g": res["co2_kg"] * 1e3, "co2_g_per_s": res["co2_kg"] * 1e3 / t_total if t_total > 0 else 0.0,
        "gas_vented_g": res["gas_vented_kg"] * 1e3,
        "launch": {"theta": ic.theta, "theta_dot": ic.theta_dot, "swing_rate": ic.swing_rate},
        "step_downs": [{"x": x, "height": h} for x, h in floor.step_downs],
        "section": ["theta", "theta_dot", "swing_rate"],
        "heel_strikes": steps, "units": "SI (rad, s, m)", "paper": PAPER,
    }
    if args.plot:
        _plot_walk(res, args.plot, args.hip if args.hip == args.knee else f"hip {args.hip} / knee {args.knee}")
        out["plot"] = args.plot
    if args.json:
        _emit(out)
    else:
        for s in steps:
            print(f"step {s['step']:3d} t={s['t']:7.3f} s  theta={s['theta']:+.4f} rad  theta_dot={s['theta_dot']:+.4f} "
                  f"rad/s  step {s['step_length']:.3f} m in {s['step_time']:.3f} s")
        status = f"FELL ({res['fall_reason']})" if res["fell"] else "walking"
        print(f"{len(steps)} steps, {t_total:.2f} s, {dist:.2f} m, CO2 {out['co2_g_per_s']:.3f} g/s: {status}")
    return 0  # a fall is a result (reported as "fell"), not an error


def _fall_json(info):
    """The classified fall (mode, decisive quantity, value, margin, detail, read-outs) or None."""
    if info is None:
        return None
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in info.items()}


def _plot_walk(res, path, pressure):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = res["steps"]
    traj = res["trajectory"]
    fig, ax = plt.subplots(2, 1, figsize=(7, 6))
    ax[0].plot([s["step"] for s in steps], [s["theta"] for s in steps], "o-", label="theta at heel strike [rad]")
    ax[0].plot([s["step"] for s in steps], [-s["theta_dot"] for s in steps], "s-", label="-theta_dot [rad/s]")
    ax[0].set_xlabel("step")
    ax[0].legend()
    ax[0].set_title(f"Mike, {pressure} MPa, level floor (cf. paper Fig. 9)"
                    + (f" - fell: {res['fall_reason']}" if res["fell"] else ""), fontsize=9)
    if traj:
        t = [r["t"] for r in traj]
        ax[1].plot(t, [r["hip"] for r in traj], label="hip angle (outer - inner) [rad]")
        ax[1].plot(t, [r["knee_inner"] for r in traj], label="inner knee flexion [rad]")
        ax[1].plot(t, [r["knee_outer"] for r in traj], label="outer knee flexion [rad]")
        ax[1].set_xlabel("t [s]")
        ax[1].legend(fontsize=8)
    fig.tight_layout()
    from mike_ros.fsutil import save_png

    try:
        save_png(fig, path, dpi=100)
    finally:
        plt.close(fig)


def main(argv, prog="mike-ros walk"):
    return walk_main(argv, prog)
