# Simulation only: the walker failed; the simulator stops integrating until reset.
std_msgs/Header header

string mode      # "forward", "backward", "running" (loss of compressive foot contact), "knee buckle", ...
uint32 step      # heel strikes completed before the fall [1]
float64 time     # simulation time of the failure [s]
string detail    # human-readable cause
