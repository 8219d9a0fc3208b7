"""The in-process rig: a plant (:func:`mike_ros.simulation.make_plant`) and the controller core
(:class:`mike_ros.control.valve_controller.ValveControllerCore`, the code the controller node wraps) in
lockstep via :func:`mike_ros.simulation.run_closed_loop`. No ROS; for studies, cluster workers and tests.

Each trial is independent of the trials before it: a reset puts the walker down at the same simulated
time (``launch_hold_s`` after a lift at t = 0) with a fresh controller core, so a trial's result is a pure
function of (model parameters, pressure, step-down, steps) whatever ran before it in the same process.
The ROS graph rig keeps one clock and one controller across trials (each trial launches at whatever time
the sim has reached; the controller re-arms on the lift). Both give the same heel strikes: bit for bit
when the in-process trials are launched at the graph's launch times (``launch_times``), within the
adaptive integrator's tolerance (~1e-9) otherwise: the graph carries times as whole nanoseconds
(``wire_stamps`` mimics that) and the same relative instants fall on other absolute times
(``test/test_experiment_rigs.py``).
"""

import math

from mike_ros.errors import UserError
from mike_ros.experiments.protocols import FallEvent, HeelStrikeEvent, Observation
from mike_ros.simulation import LAUNCH_HOLD_S, make_plant, run_closed_loop


def stamp_round_trip(t):
    """A time [s] as it arrives over the graph: a builtin_interfaces/Time of whole nanoseconds, read back
    as sec + nanosec * 1e-9 (``s_to_stamp`` / ``stamp_to_s`` of :mod:`mike_ros.nodes._common`)."""
    ns = max(int(round(t * 1e9)), 0)
    return ns // 1_000_000_000 + (ns % 1_000_000_000) * 1e-9


class InProcessRig:
    """``model``: ``"mike"`` (keyword ``config``, ``pressure_mpa``) or ``"simplest"`` (``gamma``, ``k``,
    ``phi_sp``, ``leg_length_m``), as :func:`mike_ros.simulation.make_plant`; or give a ready ``plant``.
    ``wire_stamps``: the controller sees times as the graph carries them (whole nanoseconds,
    :func:`stamp_round_trip`) instead of exact floats; with ``launch_times`` it replays a graph's trials."""

    def __init__(self, model="mike", plant=None, controller_params=None, sample_period_s=0.05,
                 launch_hold_s=LAUNCH_HOLD_S, launch_times=None, wire_stamps=False, **plant_kw):
        self.plant = plant if plant is not None else make_plant(model, **plant_kw)
        self.controller_params = controller_params
        self.sample_period_s = float(sample_period_s)
        self.launch_hold_s = float(launch_hold_s)
        self.wire_time = stamp_round_trip if wire_stamps else None
        self.trials = 0
        self._armed = False
        # replay: the n-th reset launches at launch_times[n] [s] (e.g. a graph's trials, from results.json)
        self.launch_times = None if launch_times is None else [float(t) for t in launch_times]

    def begin_trial(self, name, meta):
        self.trials += 1

    def end_trial(self, result):
        pass

    def set_pressure(self, hip_mpa, knee_mpa=None):
        """Hip regulator [MPa] (Fig. 11's axis); the knee regulator follows it unless ``knee_mpa`` is given."""
        self.plant.set_pressure(hip_pa=float(hip_mpa) * 1e6,
                                knee_pa=float(hip_mpa if knee_mpa is None else knee_mpa) * 1e6)

    def reset(self, step_downs=()):
        # lifted at t = 0, put down launch_hold_s later (run_closed_loop sends the lift sample)
        t = self.launch_hold_s
        if self.launch_times is not None:
            if not self.launch_times:
                raise UserError("InProcessRig: more resets than launch_times")
            t = self.launch_times.pop(0)
        self.plant.reset(t=t, step_downs=step_downs)
        self._armed = True
        return self.plant.t

    def run(self, n_steps):
        from mike_ros.control.valve_controller import ValveControllerCore

        if not self._armed:
            raise UserError("InProcessRig.run needs a reset first (one run per reset)")
        self._armed = False
        t_launch = self.plant.t
        heel = []
        plant = self.plant

        def on_heel_strike(hs):
            # called when the plant stands at the impact (advance stops at every foot-switch change)
            hip_x = float(plant.walker()["hip_x"]) if plant.t == hs.time else math.nan
            heel.append(HeelStrikeEvent(time=hs.time, step=hs.step, stance_leg=hs.stance_leg, section=list(hs.section),
                                        step_length=hs.step_length, step_period=hs.step_period, hip_x=hip_x))

        core = run_closed_loop(plant, ValveControllerCore(self.controller_params), steps=n_steps,
                               sample_period_s=self.sample_period_s, on_heel_strike=on_heel_strike,
                               launch_hold_s=self.launch_hold_s, wire_time=self.wire_time)
        fall = None
        if core.fall is not None:
            mode, detail, t, steps = core.fall
            fall = FallEvent(mode=mode, step=int(steps), time=float(t), detail=detail)
        return Observation(launch_time=t_launch, heel_strikes=heel, fall=fall)
