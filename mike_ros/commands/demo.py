"""`mike-ros demo` (what `make demo` runs): the main job, end to end.

Starts the simulator (``time_mode:=lockstep``) and the controller as separate processes (real DDS; an
isolated ROS_DOMAIN_ID unless ROS_DOMAIN_ID is set, localhost discovery), runs the experiment node (a
third process) with the launch protocol at 0.55 MPa and a step-down sweep over 0.30-0.55 MPa, stops the
graph (also on Ctrl-C), analyses the bags (:mod:`mike_ros.analysis.bag_analysis`) and writes
``runs/<timestamp>/`` (+ ``runs/latest``): ``bags/`` (with ``sim/markers``), ``summary.json``, ``report.md``
(generated from the summary only: :func:`mike_ros.analysis.report.demo_report`), ``launch.gif``,
``step_down.gif``, ``fig9_joint_angles.png``, ``fig10_step_down_strip.png``, ``convergence.png``,
``step_down.png``, ``return_map.png``; and the studies (:func:`studies`): Mike's basin of attraction at
0.55 MPa (``mike_basin.png``), the hip-pressure study of issue 10 item 7 and the uncertainty bands of the
stored 200-sample study. ``--quick``: three pressures and a coarse bisection, a smaller basin and hip
study (for tests).
"""

import datetime
import json
import os
import signal
import subprocess
import sys
import time

from mike_ros.errors import CliParser, UserError
from mike_ros.studies.hip_study import PAPER_THRESHOLD_MPA  # PAPER IV-C; one definition for the demo and the study

PAPER_CO2_G_PER_S = 0.4        # PAPER IV-A: "it uses 0.4 g of compressed CO2 per second"
CONVERGE_STEPS_LIMIT = 12      # "about ten steps" (paper Fig. 9: ten steps) taken as at most 12
MARKER_RATE_HZ = 25.0          # sim/markers per simulated second: the animations' frame source
TOL_FLOOR = 1e-6  # [rad, rad/s]: the fixed point is only known to ~1e-10 (Newton residual); 1e-6 = no false precision


def progress(text):
    sys.stderr.write(f"[demo] {text}\n")
    sys.stderr.flush()


def _claim_domain():
    """A ROS_DOMAIN_ID nobody else on this machine holds (same lock files as the tests and benches)."""
    from mike_ros.rosenv import claim_domain

    return claim_domain(list(range(101, 200)) + list(range(1, 101)))


class Graph:
    def __init__(self, env, log_dir):
        self.env = env
        self.log_dir = log_dir
        self.procs = []

    def start(self, name, argv):
        log = open(os.path.join(self.log_dir, f"{name}.log"), "w")
        p = subprocess.Popen(argv, env=self.env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
        self.procs.append((name, p, log))
        return p

    def stop(self):
        """SIGINT, then SIGTERM, then SIGKILL to each process group (mike_ros.procgroup), the last started
        first."""
        from mike_ros.procgroup import stop

        for name, p, log in reversed(self.procs):
            stop(p, timeouts=(5.0, 3.0, 3.0))
            log.close()
        self.procs = []

    def wait_for_log(self, name, text, guard_s=600.0):
        """Block until process ``name``'s log holds ``text`` (an observed event: the sim's "ready" line comes
        after its services exist), or it exits. A sim on a fresh install first compiles its numba core
        (~30 s on these machines), longer than the experiment's discovery timeout. ``guard_s``: hang guard."""
        path = os.path.join(self.log_dir, f"{name}.log")
        t_end = time.monotonic() + guard_s
        while True:
            with open(path, encoding="utf-8", errors="replace") as f:
                if text in f.read():
                    return
            self.check_alive()
            if time.monotonic() > t_end:
                raise UserError(f"the {name} process printed no {text!r} within {guard_s:.0f} s; see {path}")
            time.sleep(0.2)

    def check_alive(self):
        for name, p, _ in self.procs:
            if p.poll() is not None and name in ("sim", "controller"):
                tail = open(os.path.join(self.log_dir, f"{name}.log")).read().strip().splitlines()[-1:] or ["?"]
                raise UserError(f"the {name} process exited ({p.returncode}): {tail[0]}; see "
                                f"{self.log_dir}/{name}.log")


def run_experiment(graph, cmd, args, out, name, ros_args=()):
    # sim/markers recorded too: the report's animations and snapshot strip are drawn from the bags
    argv = cmd + ["experiment"] + args + ["--out", out, "--ros-args", "-p", "record_markers:=true", *ros_args]
    p = subprocess.Popen(argv, env=graph.env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         start_new_session=True)
    graph.procs.append((name, p, open(os.devnull, "w")))
    lines = []
    for line in p.stderr:
        lines.append(line)
        sys.stderr.write("  " + line)
        sys.stderr.flush()
    p.wait()
    if p.returncode != 0:
        last = [ln for ln in lines if ln.strip()][-1:] or ["(no output)"]
        raise UserError(f"the experiment ({' '.join(args[:2])}) failed: {last[0].strip()}")
    with open(os.path.join(out, "results.json"), encoding="utf-8") as f:
        return json.load(f)


def simulator_fixed_point(pressure):
    """The simulator's own fixed point (same as `mike-ros fixed-point --model mike --pressure P`)."""
    from mike_ros.analysis.mike_gait import fixed_point
    from mike_ros.models.mike import load_params

    fp = fixed_point(load_params(), pressure)
    return dict(section=[float(v) for v in fp["x"]], max_abs_eig=fp["max_abs_eig"],
                eigenvalues=[[float(e.real), float(e.imag)] for e in fp["eigenvalues"][:3]])


def main(argv, prog="mike-ros demo"):
    ap = CliParser(prog=prog, description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="3 pressures, coarse bisection (about a minute)")
    ap.add_argument("--runs", default="runs", help="parent directory of the run directories (default: runs)")
    ap.add_argument("--pressures", help="override the sweep pressures [MPa], comma-separated")
    a = ap.parse_args(argv)
    from mike_ros.fsutil import ensure_dir

    ensure_dir(a.runs, "--runs")
    if a.pressures is not None:
        from mike_ros.nodes.experiment import parse_pressures

        parse_pressures(a.pressures)
    t0 = time.monotonic()
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    run_dir = os.path.abspath(os.path.join(a.runs, stamp))
    n = 1
    while os.path.exists(run_dir):
        run_dir = os.path.abspath(os.path.join(a.runs, f"{stamp}-{n}"))
        n += 1
    bags = os.path.join(run_dir, "bags")
    os.makedirs(bags)
    logs = os.path.join(run_dir, "logs")
    os.makedirs(logs)
    env = dict(os.environ)
    lock = None
    if "ROS_DOMAIN_ID" not in env:
        dom, lock = _claim_domain()
        env["ROS_DOMAIN_ID"] = str(dom)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = env.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    env.setdefault("MPLBACKEND", "Agg")
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    cmd = [sys.executable, "-m", "mike_ros.cli"]
    from mike_ros.launch_config import ros_params, use_sim_time_for

    # the lockstep sim is the graph's clock: every node runs on it (launch_config's rule, as in
    # sim.launch.py); the sim holds the walker until the experiment's recorder is matched
    sim_time = ros_params({"use_sim_time": use_sim_time_for("lockstep")})
    # the paper's 0.30-0.55 MPa, plus 0.25 MPa: the model's hand launch stops walking at ~0.28 MPa
    # (issue 4), so the sweep shows where its low-pressure limit lies
    pressures = a.pressures or ("0.25,0.40,0.55" if a.quick else "0.25,0.30,0.35,0.40,0.45,0.50,0.55")
    sweep_args = ["--protocol", "step-down-sweep", "--pressures", pressures]
    if a.quick:
        sweep_args += ["--resolution", "0.00025", "--max-height", "0.002"]
    progress(f"run directory {run_dir}; ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']}")
    graph = Graph(env, logs)
    old = signal.signal(signal.SIGTERM, lambda *_: (_ for _ in ()).throw(KeyboardInterrupt()))
    try:
        graph.start("controller", cmd + ["controller", "--ros-args", *sim_time])
        graph.start("sim", cmd + ["sim", "--ros-args", "-p", "time_mode:=lockstep", "-p", f"marker_rate_hz:={MARKER_RATE_HZ}",
                                  "-p", "wait_for_subscribers:=[sim/heel_strike]", *sim_time])
        graph.wait_for_log("sim", "waiting for valve commands")
        progress("sim (lockstep) and controller started; launch protocol at 0.55 MPa")
        launch = run_experiment(graph, cmd, ["--protocol", "launch", "--pressures", "0.55", "--steps", "40"], bags,
                                "experiment-launch", sim_time)
        graph.check_alive()
        progress(f"step-down sweep over {pressures} MPa")
        sweep = run_experiment(graph, cmd, sweep_args, bags, "experiment-sweep", sim_time)
    finally:
        graph.stop()
        signal.signal(signal.SIGTERM, old)
    t_exp = time.monotonic() - t0
    progress(f"experiments done in {t_exp:.0f} s; analysing the bags")
    from mike_ros.analysis.bag_analysis import analyze_bags, jsonable
    from mike_ros.analysis.report import plot_analysis

    import glob

    paths = sorted(glob.glob(os.path.join(bags, "*.mcap")))
    res, errors = analyze_bags(paths)
    for e in errors:
        progress(f"warning: {e}")
    launch_bag = next(b for b in res["bags"] if b["meta"].get("protocol") == "launch")
    # fixed point from the launch bag alone (the Fig. 9 walk) vs the simulator's
    lres, _ = analyze_bags([launch_bag["path"]])
    lfit = next((f for f in lres["fits"] if "fixed_point" in f), None)
    hres, _ = analyze_bags([launch_bag["path"]], prefer="hardware")
    hfit = next((f for f in hres["fits"] if "fixed_point" in f), None)
    progress("simulator's fixed point (mike_gait Newton) at 0.55 MPa")
    simfp = simulator_fixed_point(0.55)
    comparison = None
    if lfit:
        rows = []
        ok = True
        for i, name in enumerate(lfit["coordinates"]):
            tol = max(lfit["tolerance"][i], TOL_FLOOR)
            diff = abs(lfit["fixed_point"][i] - simfp["section"][i])
            ok = ok and diff <= tol
            rows.append(dict(name=name, bags=lfit["fixed_point"][i], sim=simfp["section"][i], diff=diff, tol=tol))
        comparison = dict(pressure_mpa=0.55, n_pairs=lfit["n_pairs"], rows=rows, within_tolerance=ok,
                          tolerance_floor=TOL_FLOOR, max_abs_eig_bags=lfit["max_abs_eig"],
                          max_abs_eig_sim=simfp["max_abs_eig"], eigenvalues_bags=lfit["eigenvalues"],
                          eigenvalues_sim=simfp["eigenvalues"], bag=os.path.basename(launch_bag["path"]))
    hw = None
    if hfit:
        hb = hres["bags"][0]
        hw = dict(theta_fixed_point=hfit["fixed_point"][0], step_period_fixed_point=hfit["fixed_point"][1],
                  theta_diff=abs(hfit["fixed_point"][0] - simfp["section"][0]), max_abs_eig=hfit["max_abs_eig"],
                  eigenvalues=hfit["eigenvalues"], tolerance=hfit["tolerance"],
                  reconstructed=hb["reconstructed"], not_reconstructed=hb["not_reconstructed"])
    # sweep table: the experiment's own bisection result, checked against the bags' outcomes
    table = []
    by_p = {r["pressure_mpa"]: r for r in res["step_down_table"]}
    for r in sweep["sweep"]:
        row = dict(pressure_mpa=r["pressure_mpa"], walks=bool(r["walks"]), max_step_down_m=r["max_step_down_m"],
                   first_fall_m=r.get("first_fall_m"), resolution_m=r["resolution_m"], trials=r["trials"],
                   at_upper_bound=r.get("at_upper_bound", False))
        b = by_p.get(r["pressure_mpa"])
        if b:
            row["bags_agree"] = (b["walks"] == row["walks"]) and (
                not row["walks"] or abs((b["max_step_down_m"] or 0) - (row["max_step_down_m"] or 0)) < 1e-12)
            row["recover_steps"] = b["recover_steps"]
        table.append(row)
    # how each row's trial fell (sim/fall mode): the level reference when it does not walk, else the
    # smallest step-down that fell
    for row in table:
        row["fall_mode"] = "-"
        want_h = 0.0 if not row["walks"] else row.get("first_fall_m")
        if want_h is None:
            continue
        for b in res["bags"]:
            if (b.get("pressure_mpa") == row["pressure_mpa"] and b.get("fall") and b["meta"].get("protocol") != "launch"
                    and abs(b["step_down_m"] - want_h) < 1e-9):
                row["fall_mode"] = b["fall"].get("mode") or "fall"
                break
    summary = dict(
        run_id=os.path.basename(run_dir), wall_s=None, quick=a.quick,
        ros_domain_id=int(env["ROS_DOMAIN_ID"]),
        launch=dict(pressure_mpa=0.55, steps=len(launch_bag["theta"]), walked=launch_bag["walked"],
                    steps_to_converge=launch_bag.get("steps_to_converge"),
                    converge_criterion="|theta_n - theta*| <= 1% of theta* from step n on",
                    theta=launch_bag["theta"], theta_first=launch_bag["theta"][0] if launch_bag["theta"] else None,
                    theta_last=launch_bag["theta"][-1] if launch_bag["theta"] else None,
                    step_periods=launch_bag["step_periods"], bag=os.path.relpath(launch_bag["path"], run_dir)),
        step_down_sweep=table,
        sweep_settings=dict({k: sweep["parameters"][k] for k in ("max_height_m", "resolution_m", "steps_before",
                                                                 "steps_after", "pressures_mpa")},
                            met_on_step=sweep["parameters"]["steps_before"] + 1),
        fixed_point_comparison=comparison,
        simulator_fixed_point=simfp,
        hardware_only=hw,
        fits=[{k: f.get(k) for k in ("source", "pressure_mpa", "coordinates", "n_pairs", "fixed_point",
                                     "tolerance", "eigenvalues", "max_abs_eig", "error")} for f in res["fits"]],
        paper_comparison=paper_comparison(table, launch_bag.get("steps_to_converge")),
        experiment_wall_s=dict(launch=launch["wall_s"], sweep=sweep["wall_s"]),
        trials=len(launch["trials"]) + len(sweep["trials"]),
        analysis_errors=errors,
    )
    if hw:
        hw["not_reconstructed_text"] = "; ".join(hw["not_reconstructed"]) or "nothing"
    progress("the level gait's low-pressure limit (fixed-point continuation)")
    summary["level_gait_limit"] = level_gait_limit(a.quick)
    summary["co2"] = co2_rate(launch_bag["path"])
    studies(summary, run_dir, a.quick)
    plot_analysis(dict(bags=[b for b in res["bags"] if b["meta"].get("protocol") == "launch"] +
                       [b for b in res["bags"] if b["meta"].get("protocol") != "launch"],
                       fits=res["fits"], step_down_table=res["step_down_table"]), run_dir, PAPER_THRESHOLD_MPA)
    progress("figures and animations from the bags")
    summary["figures"], summary["animations"] = pictures(run_dir, launch_bag, res["bags"], table, summary)
    summary["wall_s"] = time.monotonic() - t0
    from mike_ros.analysis.report import demo_report

    text, claims = demo_report(jsonable(summary))
    summary["report_claims"] = claims
    with open(os.path.join(run_dir, "summary.json"), "w", encoding="utf-8") as f:
        json.dump(jsonable(summary), f, indent=1)
    with open(os.path.join(run_dir, "report.md"), "w", encoding="utf-8") as f:
        f.write(text)
    latest = os.path.join(os.path.dirname(run_dir), "latest")
    try:
        if os.path.islink(latest) or os.path.exists(latest):
            os.remove(latest)
        os.symlink(os.path.basename(run_dir), latest)
    except OSError as exc:
        progress(f"warning: could not update {latest}: {exc}")
    if lock is not None:
        lock.close()
    progress(f"done in {summary['wall_s']:.0f} s: {run_dir}/report.md")
    for r in table:
        progress(f"  {r['pressure_mpa']:.2f} MPa: " + (f"max step-down {r['max_step_down_m'] * 1e3:.3f} mm"
                                                      if r["walks"] else "no walking"))
    if comparison:
        progress(f"  fixed point from bags vs simulator within tolerance: {comparison['within_tolerance']}")
    return 0


def studies(summary, run_dir, quick):
    """The studies of issues 10 (item 7) and 11 into ``summary`` (:mod:`mike_ros.commands.demo_studies`):
    ``mike_basin``, ``hip_study`` (computed in this run) and ``uncertainty`` (the stored study's bands);
    an entry that cannot be made is listed in ``summary['omitted']`` with the reason."""
    from mike_ros.commands import demo_studies as ds

    omitted = summary.setdefault("omitted", {})
    t0 = time.monotonic()
    summary["mike_basin"] = ds.mike_basin(run_dir, quick, progress)
    summary["hip_study"] = ds.hip_study(run_dir, quick, progress, PAPER_THRESHOLD_MPA)
    unc, why = ds.uncertainty(progress, PAPER_THRESHOLD_MPA)
    if unc is None:
        omitted["uncertainty"] = why
    else:
        summary["uncertainty"] = unc
    summary["studies_wall_s"] = time.monotonic() - t0


def paper_comparison(table, steps_to_converge):
    """Verdicts of the run against paper Section IV-C, computed from the sweep table (values, not prose)."""
    walking = [r for r in table if r["walks"]]
    falls = [r for r in table if not r["walks"]]
    grows = len(walking) >= 2 and all(b["max_step_down_m"] >= a_["max_step_down_m"]
                                      for a_, b in zip(walking, walking[1:])) \
        and walking[-1]["max_step_down_m"] > walking[0]["max_step_down_m"]
    low = walking[0]["pressure_mpa"] if walking else None
    below = [r["pressure_mpa"] for r in falls if low is not None and r["pressure_mpa"] < low]
    above = [r["pressure_mpa"] for r in falls if low is not None and r["pressure_mpa"] > low]
    paper = PAPER_THRESHOLD_MPA
    if low is None:
        limit_text, rel = "above every pressure tried", "not comparable (no walking)"
        lo_b, hi_b = (max(r["pressure_mpa"] for r in falls) if falls else None), None
    else:
        lo_b = max(below) if below else None
        hi_b = low
        limit_text = (f"({lo_b:.2f}, {low:.2f}] MPa" if lo_b is not None else
                      f"at or below {low:.2f} MPa (no lower pressure tried)")
        if above:
            limit_text += f", although it also fell at {', '.join(f'{p:.2f}' for p in above)} MPa"
        if paper > hi_b:
            rel = "above that interval"
        elif lo_b is not None and paper <= lo_b:
            rel = "below that interval"
        elif lo_b is None:
            rel = "at or below the lowest pressure tried, so not separable from it"
        else:
            rel = "inside that interval"
    fall_modes = [f"{r['pressure_mpa']:.2f} MPa: {r['fall_mode']} at {r['first_fall_m'] * 1e3:.3f} mm"
                  for r in walking if r.get("first_fall_m") is not None and r.get("fall_mode", "-") != "-"]
    return dict(
        paper_threshold_mpa=paper,
        launch_walks_mpa=[r["pressure_mpa"] for r in walking],
        launch_falls_mpa=[r["pressure_mpa"] for r in falls],
        lowest_walking_mpa=low, launch_limit_interval_mpa=[lo_b, hi_b], launch_limit_text=limit_text,
        no_walking_at_lowest=bool(falls) and low is not None and not above,
        paper_threshold_relation=rel,
        step_down_grows=grows,
        step_down_text=", ".join(f"{r['pressure_mpa']:.2f} MPa: {r['max_step_down_m'] * 1e3:.2f} mm" for r in walking),
        step_down_fall_modes_text="; ".join(fall_modes) or None,
        converge_steps_limit=CONVERGE_STEPS_LIMIT,
        converges_within_ten=steps_to_converge is not None and steps_to_converge <= CONVERGE_STEPS_LIMIT,
    )


def level_gait_limit(quick):
    """The lowest pressure with a stable level-floor fixed point (mike_gait.pressure_threshold), measured."""
    from mike_ros.analysis.mike_gait import pressure_threshold
    from mike_ros.models.mike import load_params

    step, tol = (0.05, 0.01) if quick else (0.025, 0.0025)
    r = pressure_threshold(load_params(), p_hi=0.55, step=step, tol=tol)  # p_hi: the paper's muscle limit
    return dict(threshold_mpa=r["threshold_mpa"], reason=str(r["reason"]).strip().rstrip("."), p_hi_mpa=0.55, step_mpa=step,
                tol_mpa=tol, branch=[list(b) for b in r["branch"]])


def co2_rate(bag_path, pressure_mpa=0.55):
    """CO2 use [g/s] over a trial from its sim/muscles record (co2_used since the reset)."""
    from mike_ros.analysis.animation import _read_topics, _stamp_s

    data, _, _ = _read_topics(bag_path, dict(mus="sim/muscles"))
    m = sorted(data["mus"], key=_stamp_s)
    if len(m) < 2 or _stamp_s(m[-1]) <= _stamp_s(m[0]):
        return None
    dt = _stamp_s(m[-1]) - _stamp_s(m[0])
    return dict(pressure_mpa=pressure_mpa, g_per_s=(m[-1].co2_used - m[0].co2_used) * 1e3 / dt, seconds=dt,
                paper_g_per_s=PAPER_CO2_G_PER_S, bag=os.path.basename(bag_path))


def pictures(run_dir, launch_bag, bags, table, summary):
    """Fig. 9 and Fig. 10 style PNGs and the two GIFs (launch; largest survived step-down at 0.55 MPa),
    all from the run's bags. Returns (figures, animations) summary entries."""
    from mike_ros.analysis import animation as an
    from mike_ros.analysis.report import plot_joint_angles

    figures, anims = {}, {}
    try:
        f9 = plot_joint_angles(launch_bag["path"], os.path.join(run_dir, "fig9_joint_angles.png"), steps=10)
        figures["fig9"] = dict(path="fig9_joint_angles.png", heel_strikes=f9["heel_strikes"], edges=f9["edges"],
                               t_end_s=f9["t_end"], bag=os.path.basename(launch_bag["path"]))
    except UserError as exc:
        figures["fig9_reason"] = str(exc)
    try:
        la = an.frames_from_bag(launch_bag["path"], fps=12.0)
        heels = la["heel_strikes"]
        t1 = heels[9] + 0.2 if len(heels) >= 10 else None
        an.render(an.window(la, None, t1), os.path.join(run_dir, "launch.gif"),
                  title="Hand launch at 0.55 MPa, first 10 steps (from the launch bag's sim/markers)")
        anims["launch"] = dict(path="launch.gif", title="The hand launch at 0.55 MPa",
                               description=f"the first {min(10, len(heels))} heel strikes of "
                                           f"`{os.path.basename(launch_bag['path'])}`, drawn from its "
                                           f"{la['source'].split('(')[-1].rstrip(')')}, real time.")
    except UserError as exc:
        anims["launch"] = dict(reason=str(exc))
    # the largest step-down survived at 0.55 MPa: its bag
    row = next((r for r in table if abs(r["pressure_mpa"] - 0.55) < 1e-9), None)
    if not row or not row["walks"] or not row.get("max_step_down_m"):
        why = "no step-down was survived at 0.55 MPa in this run" if row else "0.55 MPa was not in the sweep"
        anims["step_down"] = dict(reason=why)
        figures["fig10_reason"] = why
        return figures, anims
    h = row["max_step_down_m"]
    bag = next((b for b in bags if b.get("pressure_mpa") == row["pressure_mpa"] and b.get("walked")
                and abs(b["step_down_m"] - h) < 1e-12), None)
    if bag is None:
        anims["step_down"] = dict(reason=f"no bag of the {h * 1e3:.3f} mm trial at 0.55 MPa")
        figures["fig10_reason"] = anims["step_down"]["reason"]
        return figures, anims
    try:
        sd = an.frames_from_bag(bag["path"], fps=12.0)
        k = summary["sweep_settings"]["steps_before"]
        hs = sd["heel_strikes"]
        t0 = hs[k - 3] if len(hs) >= k - 2 and k >= 3 else None
        t1 = hs[k + 3] + 0.2 if len(hs) > k + 3 else None
        an.render(an.window(sd, t0, t1), os.path.join(run_dir, "step_down.gif"),
                  title=f"Step-down of {h * 1e3:.3f} mm at 0.55 MPa, the largest survived (trial bag's sim/markers)")
        anims["step_down"] = dict(path="step_down.gif", title="The largest survived step-down at 0.55 MPa",
                                  description=f"{h * 1e3:.3f} mm, `{os.path.basename(bag['path'])}`, from two steps "
                                              "before the edge to four after it, real time; the floor at true "
                                              "scale with the step height in an mm inset.", step_down_m=h)
        ts0 = hs[k - 1] if len(hs) >= k else sd["frames"][0]["t"]
        ts1 = hs[k + 1] if len(hs) > k + 1 else sd["frames"][-1]["t"]
        strip = an.snapshot_strip(sd, os.path.join(run_dir, "fig10_step_down_strip.png"), ts0, ts1, n=8,
                                  title=f"Through the {h * 1e3:.3f} mm step-down at 0.55 MPa: the step onto it "
                                        "and the next, 8 snapshots at true scale")
        figures["fig10"] = dict(path="fig10_step_down_strip.png", snapshots=len(strip["times"]),
                                every_s=(strip["times"][-1] - strip["times"][0]) / max(1, len(strip["times"]) - 1),
                                step_down_m=h, pressure_mpa=0.55, bag=os.path.basename(bag["path"]), t0_s=ts0,
                                t1_s=ts1, source=sd["source"])
    except UserError as exc:
        anims["step_down"] = dict(reason=str(exc))
        figures["fig10_reason"] = str(exc)
    return figures, anims
