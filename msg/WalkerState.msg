# Simulation only: ground truth of the walker, published with /joint_states.
std_msgs/Header header

string model                # "mike" or "simplest"
float64 time                # simulation time [s]
uint32 steps                # heel strikes since the last reset [1]
float64 hip_x               # hip position along the floor [m]
float64 hip_y               # hip height above the level floor [m]
float64 kinetic_energy      # [J]
float64 potential_energy    # relative to the hip on the floor [J]
string stance_leg           # "inner" or "outer"
string phase                # e.g. "single support, swing knee free", "fallen"
bool fallen
