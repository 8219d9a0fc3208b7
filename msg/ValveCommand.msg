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

# The controller's next self-timed change (the knee re-extension timer), in controller-clock time;
# zero (sec = 0, nanosec = 0) when none is pending. Lets a lockstep simulator stop exactly there.
builtin_interfaces/Time next_deadline

# Why this command was sent: "inner contact", "outer contact", "knee timer", "watchdog: ...", "startup".
string reason
