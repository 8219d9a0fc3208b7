"""Feet-forward valve control of Mike (paper Section IV-B) as an event-driven state machine.

"When the foot switch of the inner legs is activated, muscle B is switched on and muscle A is switched
off. At the next step this is inverted." At the same foot-switch event the knee extensors of the new
swing leg are switched off "to allow this knee to bend. A manually tuned 400 ms later they are switched
back on": C (outer knees) on an inner-foot contact, D (inner knees) on an outer-foot contact.

There is no feedback other than this once-per-step switching ("feet-forward control"). The object owns
no clock: every call carries the time ``t`` [s] of the event, so the same code runs in batch
simulations (model time), in the ROS controller node (node clock, sim or wall) and in tests (scripted).

Conventions (shared with the Mike model and the ``mike_ros/ValveCommand`` message):
- hip angle = angle of the outer leg pair relative to the inner pair, positive = outer leg in front;
- B on gives the hip a setpoint with the OUTER leg in front (+phi_sp), A on the INNER leg in front.
"""

from dataclasses import dataclass, replace

LEGS = ("inner", "outer")
TIME_EPS = 1e-6  # [s] a timer is due within 1 us of it: float sums of stop times, and wall-clock stamps
# (about 1.8e9 s) carry only ~0.2 us of resolution in a float


@dataclass(frozen=True)
class ValveState:
    """Commanded state of Mike's four valve groups; True = valve on = muscle filled from the regulator."""

    a: bool = False  # hip pair A: pulls the inner leg in front of the outer leg
    b: bool = False  # hip pair B: pulls the outer leg in front of the inner leg
    c: bool = True  # knee extensors of the outer leg pair
    d: bool = True  # knee extensors of the inner leg pair

    def as_tuple(self):
        return (self.a, self.b, self.c, self.d)


# What a foot-switch contact of leg pair X commands (Section IV-B): the other leg becomes the swing leg,
# its hip muscle is switched on, and its knee extensors are released.
_ON_CONTACT = {
    "inner": dict(a=False, b=True, c=False),
    "outer": dict(a=True, b=False, d=False),
}
_KNEE_OF_SWING = {"inner": "c", "outer": "d"}


class FeetForwardController:
    """The once-per-step hip switching and the knee-release timer.

    ``on_foot_switch`` reacts to a rising edge (contact made) of a leg pair's switch; a falling edge and a
    repeated contact of the leg that already triggered are ignored (debouncing of a bouncing switch is the
    node's job; this is the control law). Each call returns the new :class:`ValveState` if anything
    changed, else ``None``.
    """

    def __init__(self, knee_release_s=0.400, initial=None):
        if not (knee_release_s > 0.0):
            raise ValueError(f"knee_release_s must be > 0 s, got {knee_release_s!r}")
        self.knee_release_s = float(knee_release_s)  # 400 ms, "manually tuned" (Section IV-B)
        self.valves = initial if initial is not None else ValveState()
        self._deadline = None  # (time, valve name) of the pending knee re-extension
        self.last_leg = None  # leg pair whose contact fired last
        self.last_switch_time = None
        self.steps = 0

    def reset(self, initial=None):
        """Forget the step history (e.g. after a restart); the next contact of either leg fires."""
        self.__init__(self.knee_release_s, initial)

    def next_deadline(self):
        """Time [s] at which :meth:`on_time` has work to do (the knee timer), or None."""
        return None if self._deadline is None else self._deadline[0]

    def _set(self, **changes):
        new = replace(self.valves, **changes)
        if new == self.valves:
            return None
        self.valves = new
        return new

    def on_time(self, t):
        """Fire the knee timer if it is due at time ``t``; returns the new ValveState or None."""
        if self._deadline is None or t < self._deadline[0] - TIME_EPS:
            return None
        _, valve = self._deadline
        self._deadline = None
        return self._set(**{valve: True})

    def on_foot_switch(self, leg, contact, t):
        """A foot switch of leg pair ``leg`` ('inner'/'outer') changed to ``contact`` at time ``t`` [s]."""
        if leg not in LEGS:
            raise ValueError(f"leg must be one of {LEGS}, got {leg!r}")
        start = self.valves
        self.on_time(t)  # a timer due before this event fires first
        if not contact or leg == self.last_leg:
            return self.valves if self.valves != start else None
        pending = self._deadline
        if pending is not None:
            # A new step before the previous knee timer expired: the previous swing knee is extended now,
            # since that leg is about to become the stance leg (a bent stance knee would buckle).
            self._deadline = None
            self._set(**{pending[1]: True})
        self.last_leg = leg
        self.last_switch_time = t
        self.steps += 1
        self._deadline = (t + self.knee_release_s, _KNEE_OF_SWING[leg])
        self._set(**_ON_CONTACT[leg])
        return self.valves if self.valves != start else None
