"""The valve controller as the controller node runs it: debounce + feet-forward law + watchdog.

Pure and clock-injected like :mod:`mike_ros.control.feet_forward`: the ROS node feeds it foot-switch
samples with their time stamps and the node clock's time, and publishes what it returns. Nothing here
knows whether the samples come from the simulator or from Mike's switches.

- **Debounce** (real switches bounce on contact): leading edge with a lockout. The first change of a
  switch is accepted at once (no added latency: the first closure *is* the contact); changes within
  ``debounce_s`` after an accepted change are ignored; when the lockout ends, the switch's latest raw
  state is accepted if it differs (a deadline the node must honour, see :meth:`next_deadline`).
- **Feet-forward law**: :class:`FeetForwardController` reacts to accepted rising edges. The first
  sample only initialises the switch states, so a controller started mid-walk resynchronises at the
  next foot contact instead of acting on a stale one.
- **Watchdog**: the valves go to ``safe_valves`` (and the law is reset) when the sample stream is silent
  for more than ``watchdog_timeout_s`` or becomes implausible: time going backwards, both switches
  closed or both open for longer than ``max_double_support_s`` / ``max_flight_s``, or accepted contacts
  of alternating legs closer than ``min_step_period_s``. Normal control resumes at the next plausible
  foot contact. Both switches open (the robot lifted for a launch) re-arms the law, so the next contact
  of either leg fires even if that leg fired last. Every transition carries a human-readable reason for the log.
"""

import math
from dataclasses import dataclass, field

from mike_ros.control.feet_forward import LEGS, TIME_EPS, FeetForwardController, ValveState


@dataclass
class ControllerParams:
    """Run-time parameters of the controller; :meth:`validate` gives the reason a value is refused."""

    knee_release_s: float = 0.400  # paper Section IV-B: "a manually tuned 400 ms"
    debounce_s: float = 0.010  # estimate: microswitch bounce lasts a few ms
    watchdog_timeout_s: float = 0.5  # estimate: > 10 samples at the slowest sensible rate (20 Hz)
    max_double_support_s: float = 2.0  # estimate: Mike's double support lasts well under 0.1 s
    max_flight_s: float = 2.0  # estimate: both feet off the floor for long = lifted or fallen
    min_step_period_s: float = 0.15  # estimate: Mike's steps take about 0.5-0.7 s
    safe_valves: tuple = (False, False, True, True)  # (A, B, C, D): hips vented, knees extended

    def validate(self):
        """Return None if the parameters are acceptable, else a one-line reason."""
        for name in ("knee_release_s", "debounce_s", "watchdog_timeout_s", "max_double_support_s",
                     "max_flight_s", "min_step_period_s"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                return f"{name} must be a finite number of seconds, got {v!r}"
        if not 0.0 < self.knee_release_s <= 2.0:
            return f"knee_release_s must be in (0, 2] s (paper: 0.400 s), got {self.knee_release_s}"
        if not 0.0 <= self.debounce_s < self.min_step_period_s:
            return (f"debounce_s must be in [0, min_step_period_s={self.min_step_period_s}) s, "
                    f"got {self.debounce_s}")
        for name in ("watchdog_timeout_s", "max_double_support_s", "max_flight_s", "min_step_period_s"):
            if not getattr(self, name) > 0.0:
                return f"{name} must be > 0 s, got {getattr(self, name)}"
        sv = self.safe_valves
        if len(sv) != 4 or not all(isinstance(x, bool) for x in sv):
            return f"safe_valves must be 4 booleans [A, B, C, D], got {list(sv)!r}"
        return None


@dataclass
class Output:
    """What the node publishes after an input: the full valve state and why."""

    valves: ValveState
    reason: str
    changed: bool
    log: list = field(default_factory=list)  # (level, text) pairs for the node's logger


class ValveControllerCore:
    def __init__(self, params=None):
        self.params = params or ControllerParams()
        reason = self.params.validate()
        if reason:
            raise ValueError(reason)
        self.law = FeetForwardController(self.params.knee_release_s)
        self.raw = None  # latest raw (inner, outer)
        self.accepted = None  # debounced (inner, outer)
        self.lockout_until = [None, None]
        self.last_sample_t = None
        self.last_seq = 0
        self.both_since = None  # time both switches became closed (accepted)
        self.none_since = None
        self.last_contact = None  # (leg, t) of the last accepted rising edge
        self.safe = False
        self.safe_reason = ""
        self.samples = 0

    # --- parameters --------------------------------------------------------------------------
    def set_params(self, params):
        """Swap parameters at run time; returns None or the reason they are refused (state kept)."""
        reason = params.validate()
        if reason:
            return reason
        self.params = params
        self.law.knee_release_s = params.knee_release_s
        return None

    @property
    def valves(self):
        return ValveState(*self.params.safe_valves) if self.safe else self.law.valves

    def next_deadline(self):
        """Earliest time at which :meth:`on_time` has work: knee timer or a debounce lockout end."""
        times = [] if self.safe else [self.law.next_deadline()]
        if self.raw is not None and self.accepted is not None:
            for i in range(2):
                if self.lockout_until[i] is not None and self.raw[i] != self.accepted[i]:
                    times.append(self.lockout_until[i])
        times = [t for t in times if t is not None]
        return min(times) if times else None

    def next_sample_due(self):
        """Latest time by which the next sample must arrive so that the controller acts as it would with
        samples at every instant: :meth:`next_deadline`, the instant a plausibility limit runs out
        (``max_double_support_s`` / ``max_flight_s``, checked at samples) and the silence watchdog's
        keep-alive, ``watchdog_timeout_s / 2`` after the last sample (half: a lockstep simulator stops on
        its own grid, up to one sample period later, and the stamps cross the wire rounded). None: no need.

        Between such instants a sample without a foot-switch change leaves the valves and
        :meth:`next_deadline` as they are, so a lockstep simulator may skip it (README, "Lockstep")."""
        times = [self.next_deadline()]
        if not self.safe:
            p = self.params
            if self.last_sample_t is not None:
                times.append(self.last_sample_t + 0.5 * p.watchdog_timeout_s)
            if self.both_since is not None:
                times.append(self.both_since + p.max_double_support_s)
            if self.none_since is not None:
                times.append(self.none_since + p.max_flight_s)
        times = [t for t in times if t is not None]
        return min(times) if times else None

    # --- inputs ------------------------------------------------------------------------------
    def on_sample(self, t, inner, outer, seq=0):
        """A foot-switch sample stamped ``t`` [s]; returns the :class:`Output` to publish."""
        before = self.valves
        was_safe = self.safe
        log = []
        reason = "sample"
        self.samples += 1
        if self.last_sample_t is not None and t < self.last_sample_t:
            self._enter_safe(f"implausible foot-switch stream: time went back from {self.last_sample_t:.6f}"
                             f" to {t:.6f} s", log)
            self.last_sample_t = t
            return Output(self.valves, "watchdog: time went backwards", self.valves != before, log)
        self.last_sample_t = t
        self.last_seq = seq
        if self.accepted is None:
            self.raw = self.accepted = (bool(inner), bool(outer))  # first sample: act on the next edge only
            log.append(("info", f"first foot-switch sample inner={inner} outer={outer}; "
                                "waiting for the next foot contact"))
            self._track_support(t)
            return Output(self.valves, "startup", True, log)
        # timers due up to now first: a lockout that ended before this sample accepts the state the
        # switch had then (the previous sample's), not this one
        r = self._timers(t, log)
        reason = r or reason
        self.raw = (bool(inner), bool(outer))
        # contacts before releases: a sample where one foot lands as the other lifts never passes through
        # "both feet up" (which would re-arm the law as for a launch)
        for i in sorted(range(2), key=lambda i: not self.raw[i]):
            locked = self.lockout_until[i] is not None and t < self.lockout_until[i] - TIME_EPS
            if self.raw[i] != self.accepted[i] and not locked:
                r = self._accept(i, self.raw[i], t, log)
                reason = r or reason
        self._check_support(t, log)
        if self.safe and not was_safe:
            reason = "watchdog: " + self.safe_reason
        return Output(self.valves, reason, self.valves != before, log)

    def on_time(self, t):
        """The node clock reached ``t``: fire due timers and the silence watchdog; None if idle."""
        before = self.valves
        log = []
        reason = self._timers(t, log)
        if (not self.safe and self.last_sample_t is not None
                and t - self.last_sample_t > self.params.watchdog_timeout_s):
            self._enter_safe(f"foot-switch stream silent for {t - self.last_sample_t:.3f} s "
                             f"(> watchdog_timeout_s={self.params.watchdog_timeout_s})", log)
            reason = "watchdog: " + self.safe_reason
        if self.valves == before and not log:
            return None
        return Output(self.valves, reason or "timer", self.valves != before, log)

    # --- internals ---------------------------------------------------------------------------
    def _timers(self, t, log):
        reason = None
        for i in range(2):  # debounce lockouts that ended: accept the latest raw state
            lu = self.lockout_until[i]
            if lu is not None and t >= lu - TIME_EPS:
                self.lockout_until[i] = None
                if self.raw is not None and self.raw[i] != self.accepted[i]:
                    reason = self._accept(i, self.raw[i], lu, log) or reason
        if not self.safe and self.law.on_time(t) is not None:
            reason = "knee timer"
        return reason

    def _accept(self, i, state, t, log):
        acc = list(self.accepted)
        acc[i] = state
        self.accepted = tuple(acc)
        self.lockout_until[i] = t + self.params.debounce_s if self.params.debounce_s > 0 else None
        self._track_support(t)
        if self.accepted == (False, False):
            # lifted off the floor (a launch): a new start, the next contact of either leg fires
            self.law.last_leg = None
            self.last_contact = None
        if not state:
            return None
        leg = LEGS[i]
        prev = self.last_contact
        self.last_contact = (leg, t)
        if prev is not None and prev[0] != leg and t - prev[1] < self.params.min_step_period_s:
            self._enter_safe(f"implausible foot-switch stream: {leg} contact {t - prev[1]:.3f} s after the "
                             f"{prev[0]} contact (< min_step_period_s={self.params.min_step_period_s})", log)
            return "watchdog: " + self.safe_reason
        if self.safe:
            self.safe = False
            self.law.reset()
            log.append(("info", f"watchdog cleared ({self.safe_reason}); resuming at {leg} contact"))
        steps = self.law.steps
        self.law.on_foot_switch(leg, True, t)
        return f"{leg} contact" if self.law.steps > steps else None

    def _track_support(self, t):
        both = self.accepted == (True, True)
        none = self.accepted == (False, False)
        self.both_since = (self.both_since if self.both_since is not None else t) if both else None
        self.none_since = (self.none_since if self.none_since is not None else t) if none else None

    def _check_support(self, t, log):
        if self.safe:
            return
        p = self.params
        if self.both_since is not None and t - self.both_since > p.max_double_support_s:
            self._enter_safe(f"implausible foot-switch stream: both switches closed for {t - self.both_since:.3f} s "
                             f"(> max_double_support_s={p.max_double_support_s})", log)
        elif self.none_since is not None and t - self.none_since > p.max_flight_s:
            self._enter_safe(f"implausible foot-switch stream: both switches open for {t - self.none_since:.3f} s "
                             f"(> max_flight_s={p.max_flight_s})", log)

    def _enter_safe(self, why, log):
        if not self.safe:
            log.append(("warn", f"watchdog: valves to safe state {list(self.params.safe_valves)}: {why}"))
        self.safe = True
        self.safe_reason = why
        self.law.reset()
