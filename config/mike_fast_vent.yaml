# Mike with fast-venting knee extensors: a SCENARIO over config/mike.yaml, not the default.
# Why it exists (issue 10, 2026-12-15): with the central estimates of mike.yaml the vented knee extensors
# lose their pressure with a time constant tau_v = V / (R T A_e C*) = 257 ms (mike_ros.analysis.knee_venting),
# so at 150 ms into the 400 ms release they still hold 0.26 MPa and the swing knee never bends (0.0007 rad),
# although paper IV-B switches them off "to allow this knee to bend"; the same gas volumes use 1.54 g/s of
# CO2 against the paper's 0.4 g/s (IV-A). Both observations say the gas volume per orifice area is smaller
# than the central estimates. This file moves every gas-side estimate that sets tau_v to the fast end of the
# range mike.yaml already gives it (nothing outside those ranges; the ranges are unchanged):
#   tau_v = 41.5 ms (V 28.7 cm^3 per knee group instead of 56.9), swing knee flexion 0.34 rad, CO2 0.88 g/s
#   at the 0.55 MPa fixed point (still 2.2x the paper's).
# Chosen on those two gas-side observations only, before the hip study was run on it; not tuned to the
# paper's 0.35 MPa threshold or Fig. 11. Results: docs/mike_hip_study.md. Use: --config mike_fast_vent.yaml
# (CLI, studies), -p config:=mike_fast_vent.yaml (sim node).
extends: mike.yaml
muscles:
  rest_braid_angle_deg: 30.0        # EST range [15, 30]: the steepest braid balloons least (V ~ 1/sin^2 alpha0)
pneumatics:
  valve_orifice_diameter_mm: 2.5    # EST range [0.8, 2.5]
  discharge_coefficient: 0.9        # EST range [0.6, 0.9]
  hip_dead_volume_cm3: 1.0          # EST range [1, 6]: short hoses, valves on the hip
  knee_dead_volume_cm3: 1.0         # EST range [1, 6]
