# Hardware contract: commanded state of Mike's on/off valves (paper Section IV-B, Fig. 8).
# true = valve on = muscle filled from the pressure regulator; false = vented to atmosphere.
# header.stamp: controller-clock time at which the command was decided.
std_msgs/Header header

bool hip_a    # hip muscle pair A: pulls the INNER leg pair in front of the outer pair
bool hip_b    # hip muscle pair B: pulls the OUTER leg pair in front of the inner pair
bool knee_c   # knee extensors C of the OUTER leg pair (off lets the knee bend)
bool knee_d   # knee extensors D of the INNER leg pair

# seq of the last FootSwitches message the controller had processed when deciding this command [1].
uint32 foot_switch_seq

# The controller's next self-timed change (the knee re-extension timer, a debounce lockout's end), in
# controller-clock time; zero (sec = 0, nanosec = 0) when none is pending. Lets a lockstep simulator stop
# exactly there (and send a sample there).
builtin_interfaces/Time next_deadline

# Lockstep contract (README "Lockstep"): the latest controller-clock time by which the controller needs its
# next FootSwitches sample even if no switch changes: the earliest of next_deadline, the instant a
# plausibility limit of its watchdog runs out (max_double_support_s, max_flight_s) and the watchdog's
# keep-alive, watchdog_timeout_s / 2 after the last sample. A sample without a switch change before it
# would change nothing, so a lockstep simulator skips it. Zero = none declared: the simulator then sends a
# sample at every stop (every sample_period_s). Hardware drivers ignore it.
builtin_interfaces/Time sample_due

# Why this command was sent: "inner contact", "outer contact", "knee timer", "watchdog: ...", "startup".
string reason
