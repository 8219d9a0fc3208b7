# Simulation only: pneumatic state of the McKibben muscles (paper Section IV-B).
std_msgs/Header header

float64 regulator_pressure  # second-stage regulator output, gauge [Pa] (paper: 0.1-0.6 MPa)
float64 pressure_a          # gauge pressure in hip muscle pair A [Pa]
float64 pressure_b          # gauge pressure in hip muscle pair B [Pa]
float64 pressure_c          # gauge pressure in knee extensors C (outer legs) [Pa]
float64 pressure_d          # gauge pressure in knee extensors D (inner legs) [Pa]
float64 hip_stiffness       # resulting hip joint stiffness [N m/rad] (paper: up to 5 N m/rad at 0.6 MPa)
float64 hip_setpoint        # resulting hip setpoint, outer relative to inner leg [rad]
float64 co2_used            # CO2 mass vented since the last reset [kg] (paper: 0.4 g/s)
