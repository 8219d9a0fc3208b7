"""One protocol, two rigs: the step-down protocol run by the experiment node on the ROS graph (sim in
lockstep, controller on simulated time, three processes over DDS) and by the same pure protocol on the
in-process rig (plant + controller core via run_closed_loop) give the same heel strikes and the same
falls.

The graph's clock runs on across trials (each trial launches at whatever time the sim has reached), the
in-process rig launches every trial at t = launch_hold_s. So heel-strike times are compared relative to
each trial's launch. The graph also carries times as whole nanoseconds (the knee timer's deadline
included), the in-process rig as exact floats: the trajectories then differ at the level of the
adaptive integrator's tolerance: measured <= 1.1e-9 with the first model, up to 4.6e-8 s in time with the
valve-flow model, whose gas dynamics are stiffer (TOL 1e-6). Replayed at the graph's own launch times with nanosecond stamps
(``InProcessRig(launch_times=..., wire_stamps=True)``) the in-process rig gives the graph's numbers bit
for bit: one protocol, one plant, one controller core (persistent across the graph's trials, fresh per
in-process trial: the re-arm on the lift makes that irrelevant)."""

import json
import math
import os

from conftest import PYTHON, REPO, run

CLI = [PYTHON, "-m", "mike_ros.cli"]
ENV = {"PYTHONPATH": REPO}
TOL = 1e-6  # |difference| in rad, rad/s, s, m (pressures relative); see the module docstring


def test_same_protocol_same_heel_strikes_on_both_rigs(procs, tmp_path):
    from mike_ros.experiments import InProcessRig, Settings, json_ready, run_protocol

    procs.start(CLI + ["controller", "--ros-args", "-p", "use_sim_time:=true"], env=ENV, cwd=REPO)
    procs.start(CLI + ["sim", "--ros-args", "-p", "time_mode:=lockstep", "-p", "marker_rate_hz:=0.0"],
                env=ENV, cwd=REPO)
    out = str(tmp_path / "exp")
    # 2 mm: the walker falls (the model survives ~1.2 mm at 0.55 MPa), so falls are compared too
    r = run(CLI + ["experiment", "--protocol", "step-down", "--pressures", "0.45,0.55", "--height", "0.002",
                   "--out", out], env=ENV, cwd=REPO, timeout=240)
    assert r.returncode == 0, r.stderr[-2000:]
    ros = json.load(open(os.path.join(out, "results.json")))

    s = Settings(protocol="step-down", pressures_mpa=(0.45, 0.55), height_m=0.002)
    local = json_ready(run_protocol(InProcessRig("mike"), s))
    replay = json_ready(run_protocol(InProcessRig("mike", launch_times=[t["t_start_s"] for t in ros["trials"]],
                                                  wire_stamps=True), s))

    assert len(ros["trials"]) == len(local["trials"]) == 4
    worst = dict(time=0.0, section=0.0, step_length=0.0, hip_x=0.0, step_down_x=0.0, fall_time=0.0)

    def note(key, a, b, scale=1.0):
        worst[key] = max(worst[key], abs(a - b) / scale)

    for a, b in zip(ros["trials"], local["trials"]):
        for key in ("protocol", "pressure_mpa", "step_down_m", "walked", "steps", "bag"):
            assert a[key] == b[key], (key, a[key], b[key])
        if a["step_down_m"]:
            note("step_down_x", a["step_down_x_m"], b["step_down_x_m"])
        assert (a["fall"] is None) == (b["fall"] is None)
        if a["fall"] is not None:
            assert (a["fall"]["mode"], a["fall"]["step"]) == (b["fall"]["mode"], b["fall"]["step"])
            note("fall_time", a["fall"]["time"] - a["t_start_s"], b["fall"]["time"] - b["t_start_s"])
        assert len(a["heel_strikes"]) == len(b["heel_strikes"]) == a["steps"]
        for ha, hb in zip(a["heel_strikes"], b["heel_strikes"]):
            assert (ha["step"], ha["stance_leg"]) == (hb["step"], hb["stance_leg"])
            note("time", ha["time"] - a["t_start_s"], hb["time"] - b["t_start_s"])
            note("step_length", ha["step_length"], hb["step_length"])
            assert math.isfinite(ha["hip_x"]) and math.isfinite(hb["hip_x"])  # every heel strike's sim/walker seen
            note("hip_x", ha["hip_x"], hb["hip_x"])
            for k, (x, y) in enumerate(zip(ha["section"], hb["section"])):
                # angles and rates absolute; pressures [Pa] relative to 0.1 MPa at least (a vented group
                # sits near 0 Pa gauge, where an absolute Pa difference says nothing)
                note("section", x, y, max(1e5, abs(x)) if k >= 3 else 1.0)
    print("rig equivalence, largest differences:", json.dumps(worst))
    # bit for bit at the graph's absolute launch times
    for a, b in zip(ros["trials"], replay["trials"]):
        for key in ("walked", "steps", "fall", "theta", "t_start_s", "t_end_s", "step_down_x_m", "heel_strikes"):
            assert a[key] == b[key], (a["bag"], key)
    assert ros["sweep"] == replay["sweep"]
    assert [row["survived"] for row in ros["sweep"]] == [row["survived"] for row in local["sweep"]]
    assert max(worst.values()) <= TOL, worst
