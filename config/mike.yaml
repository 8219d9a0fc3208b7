# Mike's parameters (Wisse, Schwab, van der Linde, van der Helm, IEEE T-RO 21(3), 2005, Sections IV-V).
# SI units unless a key says otherwise (pressures are given in MPa, gauge, as the paper does).
# "PAPER" = a published figure (section cited). "EST" = an estimate; the reasoning is written beside it.
# Mike's own segment data are not published in any source reachable here, so the mass distribution
# follows McGeer's kneed walker ("Passive walking with knees", 1990) scaled to Mike's size and mass.

mass:
  total_kg: 7.0            # PAPER IV-A: "Mike weighs 7 kg"
  # EST: McGeer's dimensionless kneed walker (total mass 1): thigh 0.1, shank 0.062 per leg, hip 0.676.
  # One "leg" of the 2-D model is a PAIR of Mike's legs, so the fractions apply per pair.
  thigh_fraction: 0.100    # EST (McGeer): thigh pair 0.70 kg
  shank_fraction: 0.062    # EST (McGeer): shank pair incl. arc foot 0.43 kg
  # the rest (4.73 kg: CO2 bottle, regulator, valves, LART board, batteries) is a point mass at the hip

geometry:
  height_m: 0.70           # PAPER IV-A: h x b = 0.7 x 0.4 m (overall height)
  width_m: 0.40            # PAPER IV-A (out of plane; irrelevant to the 2-D model, kept for the record)
  # EST: hip axle to the sole of a straight leg. The 0.7 m overall height includes the hardware carried
  # above the hip axle (bottle, valves, electronics); about 0.1 m of it is taken to be above the axle.
  leg_length_m: 0.60
  # EST (McGeer): thigh 0.46 and shank 0.54 of the leg length; CoM 0.20 l below the hip on the thigh and
  # 0.24 l below the knee on the shank; radii of gyration 0.135 l (thigh) and 0.186 l (shank).
  thigh_length_frac: 0.46
  thigh_com_frac: 0.20
  thigh_gyration_frac: 0.135
  shank_com_frac: 0.24
  shank_gyration_frac: 0.186
  # EST (McGeer): arc foot radius 0.2 l = 0.12 m, arc centre on the shank axis, feet rigidly fixed to the
  # shanks (PAPER IV-A: "the arc feet are rigidly attached to the shanks").
  foot_radius_frac: 0.20

environment:
  g: 9.81                  # m/s^2
  slope_rad: 0.0           # PAPER IV-A: Mike walks on a level floor ("no slope!")

hip:
  # PAPER IV-B: regulator 0.1-0.6 MPa "resulting in a hip joint stiffness up to 5 Nm/rad". Stiffness is
  # proportional to pressure (ref. [2]), so k = (5 N m/rad) * p / 0.6 MPa per filled hip muscle group.
  stiffness_at_max_nm_per_rad: 5.0
  max_pressure_mpa: 0.6
  # EST: the setpoint that one filled muscle group gives the hip. Not published; 0.3 rad is the setpoint
  # the paper uses in its simulations (Section III-C), the inter-leg angle of a natural step.
  setpoint_rad: 0.30
  # PAPER IV-B: "a damping somewhat less than critical damping (estimated by observation)". EST: damping
  # ratio 0.7 at 0.6 MPa with respect to the swing leg's inertia about the hip (0.097 kg m^2 with the
  # masses above); the braid friction of a McKibben muscle grows with pressure [2], so the damping
  # coefficient is taken proportional to pressure (ratio ~ 0.7 sqrt(p / 0.6 MPa)).
  damping_ratio_at_max: 0.7
  # PAPER V-D: damping/friction "strongly dependent on the muscle length, providing much more resistance
  # when the muscle is close to its maximal extension": weight 1 - beta with the swing leg far behind,
  # 1 + beta at the setpoint (see mike_ros/models/pneumatics.py). EST: beta = 0.8 ("much more": 9x).
  damping_length_dependence: 0.8
  bearing_damping_nms: 0.01   # EST: ball-bearing hip axle, small compared with the muscles (~1 N m s/rad)
  # Pressure-INDEPENDENT dry (Coulomb) friction of the hip [N m], smooth: -f tanh(dphi/dt / v_s).
  # EST 0.05 N m (range 0.02-0.1), NOT applied by default (0.0): it gives no pressure threshold (below).
  #  - bearing: the hip axle carries ~50 N (4.7 kg hip mass + dynamic load) on a ~5 mm journal radius:
  #    ball bearings (mu ~0.005) 0.001 N m, plastic bushings (mu ~0.1) 0.025 N m;
  #  - braid/bladder: the part of the McKibben hysteresis that does not scale with pressure (fibre-on-
  #    fibre friction of the unloaded braid, rubber hysteresis; the pressure-proportional part is the
  #    damping above): ~1 N per muscle, the force it takes to stretch a vented 10 mm muscle; moment arm
  #    ~1.1 cm (two 10 x 100 mm muscles, braid angle 20 deg, give 5 N m/rad at 0.6 MPa with
  #    dF/dL ~ 19 kN/m each by the Chou-Hannaford law); four hip muscles change length -> ~0.045 N m.
  # (The friction results here and under knee: were measured with the always-locked stance knee, before
  # knee.stance_knee_can_buckle; with it the gait ends at ~0.15 MPa by the stance knee buckling.)
  # Result (tools/mike_study.py "sensitivity"): 0.02-0.2 N m keep a stable level gait from 0.55 MPa down
  # to ~0.10 MPa (largest |lambda| 0.79-0.81 at 0.55 MPa, 0.64-0.69 at the low end; the step-down at
  # 0.55 MPa falls from 1.37 to 0.59 mm); 0.3 N m: no gait at 0.55 MPa either. No pressure threshold.
  dry_friction_nm: 0.0

knee:
  # EST: the knee extensors (C outer, D inner) hold the knee against its stop with about 2 N m per leg pair
  # at 0.6 MPa and pull harder when the knee is bent (the muscle is longer): 3.3 and 10 N m/(rad MPa).
  # Two 10 mm McKibben muscles on a ~1.5 cm moment arm give this order (Chou-Hannaford force law).
  extensor_torque_nm_per_mpa: 3.3
  extensor_stiffness_nm_per_rad_mpa: 10.0
  # PAPER IV-A: "counteracted by weak passive springs". EST: 0.1 N m at extension + 0.2 N m/rad,
  # weak compared with the shank's own gravity torque (~0.6 N m at 1 rad).
  passive_preload_nm: 0.1
  passive_stiffness_nm_per_rad: 0.2
  damping_nms: 0.01        # EST: knee bearing friction (viscous, opposes the flexion rate; sign fixed 2026-12-12)
  # Pressure-INDEPENDENT dry (Coulomb) friction of the knee [N m], smooth f tanh(dpsi/dt / v_s) against
  # the flexion rate.
  # EST 0.03 N m (range 0.01-0.06), NOT applied by default (0.0): it gives no pressure threshold.
  #  - bearing: the knee hinge carries only the shank pair (~5 N): < 0.005 N m;
  #  - the two vented extensors of a pair are stretched as the knee flexes during the 400 ms release:
  #    ~1 N braid/bladder friction each (as at the hip) on a ~1.5 cm moment arm -> ~0.03 N m.
  # Result: 0.01-0.1 N m keep a stable level gait down to ~0.10 MPa (|lambda| 0.63-0.79 at the low end);
  # 0.3 N m: the fixed point survives but the hand launch fails at every pressure. No pressure threshold.
  # Both at their estimates (0.05 hip, 0.03 knee): stable down to ~0.10 MPa, |lambda| 0.81 at 0.55 MPa
  # and 0.67 at 0.1 MPa, step-down at 0.55 MPa 1.07 mm (1.37 mm without); insensitive to v_s (0.02-0.1).
  dry_friction_nm: 0.0
  # PAPER IV-A: the knees "are actively extended with McKibben muscles (C) and (D) which are counteracted by
  # weak passive springs": nothing but the extensor keeps the STANCE knee straight against its
  # hyperextension stop. true: the stance knee stays locked only while the extending torque the locked leg
  # needs at the knee (generated stance_knee_moment, upper-body angular-momentum balance about the knee)
  # is at most what the extensor gives at full extension, p_stance x extensor_torque - passive_preload
  # (+ dry_friction as stiction); beyond it the knee buckles = a fall (the load's flexing moment grows by
  # ~W l_t ~ 17 N m/rad, the extensor's by 10 p N m/(rad MPa) only). false: the idealised always-locked knee.
  # Result (tools/mike_knee_buckling.py): the extending demand peaks just after heel strike (round foot
  # ahead of the knee, ground reaction behind it): 0.59 N m at 0.55 MPa, 0.39 N m at 0.15 MPa, against
  # 1.61 and 0.39 N m of extensor -> THRESHOLD 0.152 MPa (paper: 0.35 MPa; always-locked knee: 0.10 MPa,
  # where the gait ends by a scuff). It is set by extensor_torque_nm_per_mpa (x0.5: 0.378 MPa; x1.5: no
  # buckle, 0.10), foot_radius_frac (x0.5: 0.10; x1.5: 0.227), passive_preload_nm (x0.5/x1.5: 0.136/0.173),
  # a McKibben threshold pressure of 20 kPa at the knee (0.180, modelled as a preload larger by T0 p0),
  # knee dry friction 0.03 N m as stiction (0.136); hardly by tau_fill (0.153-0.155). Also the step-down
  # at 0.55 MPa: 1.27 mm (1.37 mm always locked): the knee after the step-down buckles, its extensor
  # not yet refilled (0.18 MPa) at the early heel strike.
  # Heel strike: the locked-knee impulse asks the knee for an EXTENDING angular impulse (-0.004 N m s),
  # which neither the stop (it only pushes towards flexion) nor a finite muscle force can give: the real
  # knee yields ~0.45 rad/s at impact, ~1 mJ, absorbed by the holding margin within ~0.001-0.006 rad
  # above 0.2 MPa (estimate only: the stance phase has no flexing-knee coordinate).
  stance_knee_can_buckle: true
  # false: a buckle ends the walk as a knee collapse. true: the stance knee YIELDS: it flexes as a degree of
  # freedom (4-DOF stance: stance thigh, stance shank + rolling foot, swing thigh, swing shank; generated
  # stance4_*), driven by its extensor (same law as the swing knee: p (T0 + Tk psi) - passive spring - damper
  # - friction), and locks again at its hyperextension stop (plastic knee strike); only a collapse (below)
  # is a fall. Default false until the yielding gait has been studied (issue 10 item 1).
  stance_knee_yields: false
  # EST: a yielding stance knee flexed beyond this has collapsed: the load's flexing moment grows by ~W l_t
  # ~ 17 N m/rad, the extensor's by only 10 p N m/(rad MPa), so a knee this far bent is not brought back.
  collapse_flexion_rad: 0.5
  collapse_flexion_range: [0.3, 1.0]
  # EST: or the hip falls below this fraction of the leg length above the stance floor (a crouch that the
  # muscles cannot lift: the straight leg at the largest stance angle of a step, 0.3 rad, is at 0.955).
  collapse_hip_height_frac: 0.75
  collapse_hip_height_range: [0.6, 0.85]
  release_s: 0.400         # PAPER IV-B: knee extensors off for "a manually tuned 400 ms"
  max_flexion_rad: 2.0     # EST: mechanical limit; a knee bent further counts as a fall

pneumatics:
  regulator_min_mpa: 0.1   # PAPER IV-B: "manually adjustable between 0.1 and 0.6 MPa"
  regulator_max_mpa: 0.6   # PAPER IV-B
  muscle_limit_mpa: 0.55   # PAPER IV-C: "The muscles prohibit pressures higher than 0.55 MPa"
  # EST (free parameters, no published values): first-order fill/vent time constants of a small solenoid
  # valve + tubing + muscle; the paper only says the air flow dynamics are "significant".
  tau_fill_s: 0.05
  tau_vent_s: 0.05
  # EST: a 10 mm x 100 mm muscle has ~7 cm^3 inside the bladder (hip), the knee muscles ~5 cm^3;
  # each valve group feeds 2 muscles (Fig. 8: two A, two B, two C, two D = eight muscles).
  hip_muscle_volume_cm3: 7.0
  knee_muscle_volume_cm3: 5.0
  muscles_per_group: 2
  gas_temperature_k: 293.0
  paper_co2_g_per_s: 0.4   # PAPER IV-A: "it uses 0.4 g of compressed CO2 per second" (for comparison)

simulation:
  # Integration and event settings (not physical parameters).
  rtol: 1.0e-9
  atol: 1.0e-11
  max_step_s: 0.01
  # A floor contact is a heel strike only with the swing foot's arc centre at least this ANGLE [rad] in front of
  # the stance foot's, seen from the hip (= the inter-leg angle for straight legs); below it, a contact is a
  # mid-swing brush (scuff check). Until 2026-12-15 this was compared with (distance / leg length).
  heel_strike_min_interleg_rad: 0.05
  scuff_tolerance_m: 0.002  # swing-foot penetration tolerated behind the stance foot before it counts as a stumble
  # EST: a foot landing with its knee this close to full extension (and extending) snaps the knee straight:
  # knee strike and heel strike in the same instant (~1 degree: backlash of a hinge against its stop).
  knee_landing_tolerance_rad: 0.02
  # Velocity scale of the smooth (tanh) Coulomb friction: small against the joint rates of a step
  # (hip ~2 rad/s, knee ~3 rad/s), large enough that the integrator resolves the sign change.
  friction_velocity_scale_rad_s: 0.05
  fall_angle_rad: 1.2      # stance leg this far from the floor normal = fallen
  max_step_time_s: 3.0     # no heel strike within this time = stalled (fell backward or stood still)

launch:
  # EST: a hand launch like Fig. 9's: Mike is held on the inner leg pair with the legs 0.4 rad apart and
  # pushed forward, both legs rotating together (trailing-leg rate = stance-leg rate), then released.
  # From this state the closed-loop walker converges to its level-floor gait within about ten steps at
  # 0.55 MPa; launches with much more or much less energy fall (the basin is a band, cf. Fig. 7).
  theta_rad: 0.20
  theta_dot_rad_s: -0.80
  swing_rate_rad_s: -0.80
