# Simulation only: ground truth at one heel strike, the Poincare section of the gait.
std_msgs/Header header

uint32 step                 # heel strikes since the last reset [1]
string stance_leg           # leg pair that became the stance leg: "inner" or "outer"
float64 time                # simulation time of the impact [s]
string model                # "mike" or "simplest"

# Section state just after the impact; names say the coordinate and its unit, e.g.
# "theta [rad]", "theta_dot [rad/s]" (simplest walker: dimensionless, see mike_ros.models.simplest).
string[] section_names
float64[] section

float64 step_length         # distance between the two feet at impact [m] (simplest walker: leg lengths)
float64 step_period         # time since the previous heel strike [s] (0 for the first)
float64 energy_before       # total mechanical energy just before the impact [J]
float64 energy_after        # total mechanical energy just after the impact [J]
