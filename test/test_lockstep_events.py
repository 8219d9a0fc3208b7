"""Event-driven lockstep (issue 13 item 1; README "Lockstep"): the sim sends a sample (one round trip) only
where the controller could act on it: a foot-switch change, a fall, the controller's next_deadline, or the
sample_due it declares (the watchdog's keep-alive, watchdog_timeout_s / 2 after the last sample, and its
plausibility limits). Between those, a sample would change nothing the controller does, so:

- the number of samples is bounded by a count derived from that contract (not a timing), far below one
  per stop (every sample_period_s, the schedule before);
- the heel strikes are the same, bit for bit, as with a sample at every stop (the plant stops where it
  always did), in-process and on the ROS graph;
- the controller's watchdog never starves: no gap between samples reaches watchdog_timeout_s.
"""

import json
import math

import pytest

from conftest import MIKE_ROS
from mike_ros.control.feet_forward import TIME_EPS, ValveState
from mike_ros.control.valve_controller import ControllerParams, ValveControllerCore
from mike_ros.experiments.rigs import stamp_round_trip
from mike_ros.simulation import LAUNCH_HOLD_S, make_plant, run_closed_loop

P = ControllerParams()


class Recording(ValveControllerCore):
    """The controller core, noting every sample and, for each, why the contract required it."""

    def __init__(self):
        super().__init__()
        self.log = []  # (t, why): 'launch', 'switch', 'deadline', 'due' or 'other'
        self._prev = None  # (inner, outer, next_deadline, next_sample_due) after the previous sample

    def on_sample(self, t, inner, outer, seq=0):
        if self._prev is None or len(self.log) < 2:
            why = "launch"
        elif (inner, outer) != self._prev[:2]:
            why = "switch"
        elif self._prev[2] is not None and t >= self._prev[2] - TIME_EPS:
            why = "deadline"
        elif self._prev[3] is not None and t >= self._prev[3] - TIME_EPS:
            why = "due"
        else:
            why = "other"  # not required by the contract (a fall's, or every stop's)
        out = super().on_sample(t, inner, outer, seq)
        self.log.append((t, why))
        self._prev = (inner, outer, self.next_deadline(), self.next_sample_due())
        return out


def _walk(model, steps=40, every=False, step_down=None):
    plant = make_plant(model)
    if step_down is not None:
        plant.inject_step_down(*step_down)
    ctl = Recording()
    core = run_closed_loop(plant, ctl, steps=steps, wire_time=stamp_round_trip, exchange_every_stop=every)
    return plant, ctl, core


def _hex(core):
    return [[h.time.hex()] + [x.hex() for x in h.section] for h in core.heel_strikes]


@pytest.mark.parametrize("model", ["mike", "simplest"])
def test_samples_are_bounded_by_the_contract_not_one_per_stop(model):
    plant, ctl, core = _walk(model)
    assert core.fall is None and len(core.heel_strikes) == 40
    T = plant.t - LAUNCH_HOLD_S  # simulated time since the launch
    kinds = [why for _t, why in ctl.log]
    assert core.seq == len(ctl.log) and "other" not in kinds
    # the contract's bound: the launch, the switch changes, the deadlines, and at most one keep-alive per
    # watchdog_timeout_s / 2 of simulated time (a keep-alive comes no earlier than that after any sample)
    bound = 2 + kinds.count("switch") + kinds.count("deadline") + math.floor(T / (0.5 * P.watchdog_timeout_s)) + 1
    assert core.seq <= bound, (core.seq, bound)
    gaps = [b - a for (a, _), (b, _) in zip(ctl.log[1:], ctl.log[2:])]
    due_gaps = [b - a for (a, _), (b, w) in zip(ctl.log[1:], ctl.log[2:]) if w == "due"]
    assert min(due_gaps) >= 0.5 * P.watchdog_timeout_s - TIME_EPS
    # the watchdog never starves: a sample at least every watchdog_timeout_s / 2 + one stop
    assert core.max_sample_gap_s == pytest.approx(max(gaps), abs=1e-9)
    assert max(gaps) <= 0.5 * P.watchdog_timeout_s + core.sample_period_s + 1e-9 < P.watchdog_timeout_s
    # one sample per stop before issue 13: about 20 per simulated second; now a few per step
    assert core.stops > 3 * core.seq
    every_plant, _ctl, every = _walk(model, every=True)
    assert every.seq >= every.stops > bound
    print(f"{model}: {core.seq / T:.2f} samples per simulated s (bound {bound / T:.2f}; every stop: "
          f"{every.seq / (every_plant.t - LAUNCH_HOLD_S):.2f})")


@pytest.mark.parametrize("model,step_down", [("mike", None), ("simplest", None), ("mike", (1.2, 0.004))])
def test_heel_strikes_and_falls_bit_for_bit_as_with_a_sample_every_stop(model, step_down):
    _p, _c, events = _walk(model, steps=30, step_down=step_down)
    _p, _c, every = _walk(model, steps=30, every=True, step_down=step_down)
    assert _hex(events) == _hex(every) and events.heel_strikes
    assert events.fall == every.fall
    assert events.stops == every.stops
    if step_down is not None:
        assert events.fall is not None, "the 4 mm step-down is meant to make Mike fall"
    assert events.seq < every.seq / 2


def test_controller_declares_keep_alive_and_plausibility_limits():
    c = ValveControllerCore(P)
    assert c.next_sample_due() is None  # nothing seen yet
    c.on_sample(1.0, False, False)  # lifted: both switches open since 1.0
    assert c.next_sample_due() == pytest.approx(1.0 + 0.5 * P.watchdog_timeout_s)
    c.on_sample(1.1, True, False)  # inner contact: knee timer to 1.5, lockout to 1.11
    assert c.next_deadline() == pytest.approx(1.5)
    assert c.next_sample_due() == pytest.approx(1.1 + 0.5 * P.watchdog_timeout_s)
    c.on_sample(1.35, True, False)
    assert c.next_sample_due() == pytest.approx(1.5)  # the knee timer comes before the keep-alive
    c.on_sample(1.5, True, True)  # double support from 1.5; knee timer fired
    # keep-alive first; were it longer than max_double_support_s, that limit would be due first
    assert c.next_sample_due() == pytest.approx(1.5 + 0.5 * P.watchdog_timeout_s)
    long = ValveControllerCore(ControllerParams(watchdog_timeout_s=10.0))
    long.on_sample(0.0, False, False)
    assert long.next_sample_due() == pytest.approx(P.max_flight_s)
    # on a sample at the limit itself the check (strictly longer) does not trip; the limit stays due
    long.on_sample(P.max_flight_s, False, False)
    assert not long.safe and long.next_sample_due() == pytest.approx(P.max_flight_s)
    long.on_sample(P.max_flight_s + 0.05, False, False)
    assert long.safe  # tripped at the first sample after it, as with a sample every stop
    assert long.valves == ValveState(*P.safe_valves)
    assert long.next_sample_due() is None  # in the safe state only a foot contact matters


def test_graph_lockstep_samples_and_heel_strikes_as_in_process(procs, tmp_path):
    """The ROS graph (sim and controller processes over DDS) sends the same samples as the in-process rig
    and gets the same heel strikes, bit for bit; its stats count the round trips."""
    steps = 25
    stats = str(tmp_path / "stats.json")
    ctl = procs.start([MIKE_ROS, "controller", "--ros-args", "-p", "use_sim_time:=true"])
    sim = procs.start([MIKE_ROS, "sim", "--ros-args", "-p", "time_mode:=lockstep", "-p", "exit_on_fall:=true",
                       "-p", f"stop_after_steps:={steps}", "-p", f"stats_file:={stats}"])
    _out, err = sim.communicate(timeout=300)
    assert sim.returncode == 0, err[-2000:]
    procs.stop(ctl)
    with open(stats) as f:
        s = json.load(f)
    plant = make_plant("mike")
    plant.reset(t=LAUNCH_HOLD_S)  # the sim node's launch: lifted at t = 0, put down launch_hold_s later
    core = run_closed_loop(plant, ValveControllerCore(), steps=steps, wire_time=stamp_round_trip)
    assert s["steps"] == steps and s["fall"] is None
    assert [h["hex"] for h in s["heel_strikes"]] == _hex(core)
    # the stats count from after the launch (its two samples excluded)
    assert s["samples"] == core.seq - 2 and s["stops"] == core.stops
    assert s["round_trips"] == s["samples"]
    assert s["samples_per_sim_s"] < s["stops"] / s["sim_time_s"] / 3
    assert s["max_sample_gap_s"] < P.watchdog_timeout_s


def test_bench_graph_reports_round_trips_and_cpu_figures(procs):
    """bench/graph.py's lockstep part (issue 13 items 1 and 5): the round-trip count and rate, their wall
    cost, CPU-time figures, the schedule before (a sample every stop) for comparison, and the graph's
    heel strikes checked against the in-process rig's."""
    import os
    import sys

    from conftest import REPO

    bench = procs.start([sys.executable, os.path.join(REPO, "bench", "graph.py"), "--lockstep-steps", "20",
                         "--realtime-steps", "0"])
    out, err = bench.communicate(timeout=300)
    assert bench.returncode == 0, err[-2000:]
    r = json.loads(out.strip().splitlines()[-1])
    assert r["lockstep_steps"] == 20 and r["lockstep_heel_strikes_match_inprocess"] is True
    assert r["lockstep_round_trips"] == r["inprocess_round_trips"] - 2  # the launch's two are not counted
    assert 0 < r["lockstep_round_trips_per_sim_s"] < r["every_stop_round_trips_per_sim_s"] / 3
    assert r["lockstep_max_sample_gap_s"] < P.watchdog_timeout_s
    for key in ("lockstep_round_trip_ms_p50", "lockstep_round_trip_ms_p99", "lockstep_sim_s_per_cpu_s",
                "lockstep_overhead_cpu_ms_per_round_trip", "lockstep_sim_cpu_s", "lockstep_controller_cpu_s"):
        assert isinstance(r[key], float) and r[key] > 0, key
