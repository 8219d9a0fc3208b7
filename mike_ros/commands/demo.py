"""`mike-ros demo` (what `make demo` runs): the main job, end to end.

Starts the simulator (``time_mode:=lockstep``) and the controller as separate processes (real DDS; an
isolated ROS_DOMAIN_ID unless ROS_DOMAIN_ID is set, localhost discovery), runs the experiment node (a
third process) with the launch protocol at 0.55 MPa and a step-down sweep over 0.30-0.55 MPa, stops the
graph (also on Ctrl-C), analyses the bags (:mod:`mike_ros.analysis.bag_analysis`) and writes
``runs/<timestamp>/`` (+ ``runs/latest``): ``bags/``, ``summary.json``, ``report.md``, ``convergence.png``,
``step_down.png``, ``return_map.png``. ``--quick``: three pressures and a coarse bisection (for tests).
"""

import datetime
import json
import os
import signal
import subprocess
import sys
import time

from mike_ros.errors import CliParser, UserError

PAPER_THRESHOLD_MPA = 0.35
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
        for name, p, log in reversed(self.procs):
            if p.poll() is None:
                try:
                    os.killpg(p.pid, signal.SIGINT)
                except ProcessLookupError:
                    pass
        for name, p, log in reversed(self.procs):
            try:
                p.wait(timeout=5)
            except subprocess.TimeoutExpired:
                try:
                    os.killpg(p.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                p.wait()
            log.close()
        self.procs = []

    def check_alive(self):
        for name, p, _ in self.procs:
            if p.poll() is not None and name in ("sim", "controller"):
                tail = open(os.path.join(self.log_dir, f"{name}.log")).read().strip().splitlines()[-1:] or ["?"]
                raise UserError(f"the {name} process exited ({p.returncode}): {tail[0]}; see "
                                f"{self.log_dir}/{name}.log")


def run_experiment(graph, cmd, args, out, name):
    argv = cmd + ["experiment"] + args + ["--out", out]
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
        graph.start("controller", cmd + ["controller"])
        graph.start("sim", cmd + ["sim", "--ros-args", "-p", "time_mode:=lockstep", "-p", "marker_rate_hz:=0.0"])
        progress("sim (lockstep) and controller started; launch protocol at 0.55 MPa")
        launch = run_experiment(graph, cmd, ["--protocol", "launch", "--pressures", "0.55", "--steps", "40"], bags,
                                "experiment-launch")
        graph.check_alive()
        progress(f"step-down sweep over {pressures} MPa")
        sweep = run_experiment(graph, cmd, sweep_args, bags, "experiment-sweep")
    finally:
        graph.stop()
        signal.signal(signal.SIGTERM, old)
    t_exp = time.monotonic() - t0
    progress(f"experiments done in {t_exp:.0f} s; analysing the bags")
    from mike_ros.analysis.bag_analysis import analyze_bags, jsonable
    from mike_ros.analysis.report import demo_markdown, plot_analysis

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
    walking = [r for r in table if r["walks"]]
    lows = [r for r in table if not r["walks"]]
    grows = len(walking) >= 2 and all(b["max_step_down_m"] >= a_["max_step_down_m"] for a_, b in zip(walking, walking[1:])) \
        and walking[-1]["max_step_down_m"] > walking[0]["max_step_down_m"]
    lowest_walk = walking[0]["pressure_mpa"] if walking else None
    no_walk_low = bool(lows) and all(r["pressure_mpa"] < (lowest_walk or 1.0) for r in lows)
    conv = launch_bag.get("steps_to_converge")
    low_text = ", ".join(f"{r['pressure_mpa']:.2f}" for r in lows)
    summary = dict(
        run_id=os.path.basename(run_dir), wall_s=None, quick=a.quick,
        ros_domain_id=int(env["ROS_DOMAIN_ID"]),
        launch=dict(pressure_mpa=0.55, steps=len(launch_bag["theta"]), walked=launch_bag["walked"],
                    steps_to_converge=conv, converge_criterion="|theta_n - theta*| <= 1% of theta* from step n on",
                    theta=launch_bag["theta"], step_periods=launch_bag["step_periods"],
                    bag=os.path.relpath(launch_bag["path"], run_dir)),
        step_down_sweep=table,
        sweep_settings={k: sweep["parameters"][k] for k in ("max_height_m", "resolution_m", "steps_before",
                                                            "steps_after", "pressures_mpa")},
        fixed_point_comparison=comparison,
        simulator_fixed_point=simfp,
        hardware_only=hw,
        fits=[{k: f.get(k) for k in ("source", "pressure_mpa", "coordinates", "n_pairs", "fixed_point",
                                     "tolerance", "eigenvalues", "max_abs_eig", "error")} for f in res["fits"]],
        paper_comparison=dict(
            no_walking_at_lowest=no_walk_low,
            lowest_walking_mpa=lowest_walk if walking else None,
            no_walking_text=(f"no walking at {low_text} MPa, walking from "
                             f"{lowest_walk:.2f} MPa" if lows and lowest_walk else
                             "walking at every pressure tried" if walking else "no walking at all"),
            step_down_grows=grows,
            step_down_text=", ".join(f"{r['pressure_mpa']:.2f} MPa: {r['max_step_down_m'] * 1e3:.2f} mm"
                                     for r in walking),
            converges_within_ten=conv is not None and conv <= 12,
            paper_threshold_mpa=PAPER_THRESHOLD_MPA),
        experiment_wall_s=dict(launch=launch["wall_s"], sweep=sweep["wall_s"]),
        trials=len(launch["trials"]) + len(sweep["trials"]),
        analysis_errors=errors,
    )
    plot_analysis(dict(bags=[b for b in res["bags"] if b["meta"].get("protocol") == "launch"] +
                       [b for b in res["bags"] if b["meta"].get("protocol") != "launch"],
                       fits=res["fits"], step_down_table=res["step_down_table"]), run_dir)
    summary["wall_s"] = time.monotonic() - t0
    with open(os.path.join(run_dir, "summary.json"), "w", encoding="utf-8") as f:
        json.dump(jsonable(summary), f, indent=1)
    with open(os.path.join(run_dir, "report.md"), "w", encoding="utf-8") as f:
        f.write(demo_markdown(summary))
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
