# Simulation only: the walker failed; the simulator stops integrating until reset.
std_msgs/Header header

string mode      # "forward", "backward", "knee collapse", "scuff", "running" (loss of compressive foot contact), ...
uint32 step      # heel strikes completed before the fall [1]
float64 time     # simulation time of the failure [s]
string detail    # human-readable cause
string quantity  # the decisive quantity of the mode, with its SI unit as suffix (e.g. "stance_leg_apex_rad"); "" if none
float64 value    # its value at the failure [SI unit of quantity]; NaN if none
float64 margin   # how far it was from not failing (same unit; < 0 or 0 at a failure); NaN if none
