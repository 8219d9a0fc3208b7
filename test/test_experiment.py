"""The experiment node end to end: sim (lockstep) + controller + experiment in separate processes over DDS
produce one bag per trial and results.json; the trials start from the same state (deterministic); the
bags are analysed by `mike-ros analyze`; `mike-ros demo --quick` writes summary.json, report.md, figures."""

import glob
import json
import os

import numpy as np
import pytest

from conftest import PYTHON, REPO, run

CLI = [PYTHON, "-m", "mike_ros.cli"]
ENV = {"PYTHONPATH": REPO}


def start_graph(procs):
    procs.start(CLI + ["controller", "--ros-args", "-p", "use_sim_time:=true"], env=ENV, cwd=REPO)
    return procs.start(CLI + ["sim", "--ros-args", "-p", "time_mode:=lockstep", "-p", "marker_rate_hz:=0.0"],
                       env=ENV, cwd=REPO)


@pytest.fixture(scope="module")
def newton():
    from mike_ros.analysis.mike_gait import fixed_point
    from mike_ros.models.mike import load_params

    return fixed_point(load_params(), 0.55)


def test_sweep_one_pressure_end_to_end(procs, tmp_path, newton):
    sim = start_graph(procs)
    out = str(tmp_path / "exp")
    r = run(CLI + ["experiment", "--protocol", "step-down-sweep", "--pressures", "0.55", "--resolution", "0.0005",
                   "--max-height", "0.002", "--out", out], env=ENV, cwd=REPO, timeout=90)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "0.550 MPa" in r.stderr and "largest step-down survived" in r.stderr  # progress lines
    res = json.load(open(os.path.join(out, "results.json")))
    row = res["sweep"][0]
    assert row["walks"] is True
    # model: ~1.2 mm at 0.55 MPa (the swing-foot clearance is ~1 mm); bisection 0..2 mm to 0.5 mm
    assert 0.5e-3 <= row["max_step_down_m"] <= 1.5e-3
    assert row["first_fall_m"] - row["max_step_down_m"] <= 0.5e-3 + 1e-12
    bags = sorted(glob.glob(os.path.join(out, "*.mcap")))
    assert len(bags) == row["trials"] == len(res["trials"])
    # every trial starts from the same state: identical heel strikes before the step-down
    from mike_ros.analysis.bag_analysis import analyze_bags

    a, errors = analyze_bags(bags)
    assert not errors
    firsts = np.array([b["sections"][0][:3] for b in a["bags"]])
    assert np.max(np.abs(firsts - firsts[0])) < 1e-8
    ref = next(b for b in a["bags"] if b["step_down_m"] == 0)
    assert ref["walked"] and len(ref["theta"]) == res["parameters"]["steps_before"] + 1 + res["parameters"]["steps_after"]
    falls = [b for b in a["bags"] if b["walked"] is False]
    assert falls and all(b["fall"]["mode"] for b in falls)
    # the analysis of the bags agrees with the experiment's table and the Newton fixed point
    t = a["step_down_table"][0]
    assert t["walks"] and abs(t["max_step_down_m"] - row["max_step_down_m"]) < 1e-12
    fit = next(f for f in a["fits"] if f["source"] == "truth")
    assert np.all(np.abs(np.array(fit["fixed_point"]) - newton["x"][:3]) < 1e-4)
    # bags carry their trial description and the full hardware contract
    from mike_ros.bag import BagReader

    with BagReader(bags[0]) as br:
        for topic in ("/foot_switches", "/joint_states", "/valve_command", "/sim/heel_strike", "/experiment/trial",
                      "/clock"):
            assert topic in br.topics and br.topics[topic].count > 0, topic
        assert "MSG: std_msgs/Header" in br.topics["/joint_states"].definition
    assert sim.poll() is None  # the sim keeps running for the next experiment


def test_experiment_without_sim_is_one_line(tmp_path):
    r = run(CLI + ["experiment", "--protocol", "launch", "--out", str(tmp_path), "--ros-args", "-p",
                   "startup_timeout_s:=1.5"], env=ENV, cwd=REPO, timeout=60)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr and "sim/reset" in r.stderr
    r = run(CLI + ["experiment", "--pressures", "550000", "--out", str(tmp_path)], env=ENV, cwd=REPO)
    assert r.returncode == 2 and "MPa" in r.stderr and "Traceback" not in r.stderr


def test_demo_quick(tmp_path):
    # a hang guard (the quick demo also draws its GIFs and continues the level gait: 1-3 minutes here)
    r = run(CLI + ["demo", "--quick", "--runs", str(tmp_path / "runs")], env=ENV, cwd=REPO, timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    latest = tmp_path / "runs" / "latest"
    assert latest.is_symlink()
    s = json.load(open(latest / "summary.json"))
    sweep = {row["pressure_mpa"]: row for row in s["step_down_sweep"]}
    # The paper has no stable walking below 0.35 MPa. The model has no gait threshold there (issue 4: its
    # level gait is stable down to ~0.1 MPa, with or without dry friction); what fails at low pressure is
    # the hand launch, whose basin shrinks: since the knee damper's sign was corrected the launch fails
    # below ~0.276 MPa: the demo adds 0.25 MPa to the paper's 0.30-0.55 to show that limit. The graph must
    # agree with the pure model there, and the report then shows no walking at the lowest pressure.
    from mike_ros.analysis.mike_gait import walk
    from mike_ros.models.mike import InitialCondition, load_params

    pm = load_params()
    model_walks = not walk(pm, 0.25, n_steps=20, ic=InitialCondition.hand_launch(pm))["fell"]
    assert sweep[0.25]["walks"] is model_walks is False
    assert s["paper_comparison"]["no_walking_at_lowest"] is True
    assert sweep[0.55]["walks"] and sweep[0.40]["walks"]
    assert sweep[0.55]["max_step_down_m"] >= sweep[0.40]["max_step_down_m"] > 0
    assert s["launch"]["steps_to_converge"] <= 12
    assert s["fixed_point_comparison"]["within_tolerance"] is True
    for name in ("report.md", "convergence.png", "step_down.png", "return_map.png"):
        assert (latest / name).stat().st_size > 500, name
    assert "Fig. 11" in (latest / "report.md").read_text()
    # every node of the lockstep graph ran on the simulation clock (issue 12 item 2)
    assert "clock sim" in (latest / "logs" / "controller.log").read_text()
    assert len(list((latest / "bags").glob("*.mcap"))) == s["trials"]


STAND_IN_SIM = """
import rclpy
rclpy.init()
node = rclpy.create_node("mike_sim")  # the sim's name, and no services: a sim still compiling its model
print("up", flush=True)
try:
    rclpy.spin(node)
except KeyboardInterrupt:
    pass
finally:
    node.destroy_node()
    rclpy.try_shutdown()
"""


def test_experiment_waits_for_a_sim_that_is_still_compiling(procs, tmp_path):
    """A sim joins the graph before it serves (a cold numba cache compiles its model for ~46 s, longer than
    startup_timeout_s): the experiment keeps waiting while the sim node is there, says so, and reports the sim
    leaving the graph in one line. The old wait gave up after startup_timeout_s."""
    from observe import Lines

    stand_in = procs.start([PYTHON, "-c", STAND_IN_SIM], env=ENV, cwd=REPO)
    Lines(stand_in.stdout, "stand-in sim").wait("up", timeout=60)
    # 3 s: the experiment must discover the stand-in within startup_timeout_s, a loaded machine included
    exp = procs.start(CLI + ["experiment", "--protocol", "launch", "--out", str(tmp_path / "exp"), "--ros-args",
                             "-p", "startup_timeout_s:=3.0"], env=ENV, cwd=REPO)
    err = Lines(exp.stderr, "experiment")
    err.wait("is in the graph but does not serve sim/reset", timeout=60)
    # two notes, one per startup_timeout_s: the wait outlived the startup timeout twice over
    first = err.wait("still waiting for mike_sim", timeout=60)
    err.wait(lambda ln: "still waiting for mike_sim" in ln and ln != first, timeout=60)
    assert exp.poll() is None
    procs.stop(stand_in)
    assert exp.wait(timeout=60) == 2
    err.join()
    assert "left the graph before it served sim/reset" in err.text() and "Traceback" not in err.text()
