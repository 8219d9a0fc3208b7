# Simplest walking model (Garcia et al. 1998) with the hip spring of Wisse et al. 2005 (IEEE T-RO 21(3)).
# Dimensionless: leg length l = 1, g = 1, hip mass M = 1, foot mass m -> 0; time in sqrt(l/g).
model:
  gamma: 0.004        # slope (rad): "all simulations are performed with a slope of 0.004 rad" (Fig. 3 caption, Sec. II-D)
  phi_sp: 0.3         # hip-spring setpoint, rad IN FRONT of the stance leg (Sec. III-C, below eq. (10)); model coordinates use -phi_sp (DESIGN.md sign trap)
  k: 0.0              # hip stiffness scaled with foot mass (eq. (10)); 0 = passive walker (Sec. III-C)
  c: null             # hip damping; null = critical damping c = 2 sqrt(k), eq. (11)
  foot_radius: 0.0    # PAPER Sec. II-A: point feet. Circular feet of radius R leg lengths (--foot-radius); plausible 0-0.5
                      # (McGeer 1990: ~0.3 l; Mike: 0.2 l, mike.yaml foot_radius_frac)
  k_values: [25, 50, 100]   # the three stiffnesses of Fig. 7
rimless:
  alpha: 0.15         # spoke half-angle: interspoke angle 2*alpha = 0.3 rad (Sec. III-B, Fig. 6)
basin:
  grid: 500           # cells per axis; estimate: the passive basin fraction changes < 20 % from 500 to 1000 (test_simplest_basin.py)
  # window (theta_min, theta_max, theta_dot_min, theta_dot_max): the bounding box of the feasible region of
  # Lines (1)-(3) (eqs. (6), (8), theta > 0): 0 < theta < acos(2/3) = 0.841, -1 < theta_dot < 0 (Sec. III-A)
  window: [0.0, 0.85, -1.0, 0.0]
integrator:
  basin_rtol: 1.0e-8  # estimate: labels of >= 99.9 % of cells agree with a rtol 1e-11 reference (test_simplest_accuracy.py); 1e-7 changed no label on 160 000 cells
  basin_atol: 1.0e-10
  fixed_point_rtol: 1.0e-13  # estimate: reproduces Garcia et al. 1998 fixed point at gamma = 0.009 to < 1e-9
  fixed_point_atol: 1.0e-14
  t_max: 40.0         # estimate: a passive step lasts ~3.8 (PHYSICS_NOTES); a step longer than 40 is stalled at the apex -> backward
bifurcation:
  gamma_min: 0.0005   # estimate: the range of Fig. 3 (Garcia et al. 1998 Fig. 3 spans gamma up to ~0.02)
  gamma_max: 0.0195   # estimate: no walking above ~0.019 (PHYSICS_NOTES, Garcia et al. 1998)
