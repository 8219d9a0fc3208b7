# Mike's parameters (Wisse, Schwab, van der Linde, van der Helm, IEEE T-RO 21(3), 2005, Sections IV-V).
# SI units unless a key says otherwise (pressures are given in MPa, gauge, as the paper does).
# "PAPER" = a published figure (section cited). "EST" = an estimate; the reasoning is written beside it.
# Mike's own segment data are not published in any source reachable here, so the mass distribution
# follows McGeer's kneed walker ("Passive walking with knees", 1990) scaled to Mike's size and mass.

mass:
  total_kg: 7.0            # PAPER IV-A: "Mike weighs 7 kg" (not sampled: a published figure)
  # EST: McGeer's dimensionless kneed walker (total mass 1): thigh 0.1, shank 0.062 per leg, hip 0.676.
  # One "leg" of the 2-D model is a PAIR of Mike's legs, so the fractions apply per pair.
  # Ranges: Mike carries its CO2 bottle, valves and electronics on the hip (PAPER IV-A, the photos), so its
  # legs are likely no heavier in proportion than McGeer's; but its thighs carry the hip muscles' lower ends
  # and the knee extensors, and its shanks the arc feet: about -30 % / +40 % around McGeer's fractions.
  thigh_fraction: {value: 0.100, range: [0.07, 0.14]}   # EST (McGeer): thigh pair 0.70 kg
  shank_fraction: {value: 0.062, range: [0.04, 0.09]}   # EST (McGeer): shank pair incl. arc foot 0.43 kg
  # the rest (4.73 kg: CO2 bottle, regulator, valves, LART board, batteries) is a point mass at the hip

geometry:
  height_m: 0.70           # PAPER IV-A: h x b = 0.7 x 0.4 m (overall height)
  width_m: 0.40            # PAPER IV-A (out of plane; irrelevant to the 2-D model, kept for the record)
  # EST: hip axle to the sole of a straight leg. The 0.7 m overall height includes the hardware carried
  # above the hip axle (bottle, valves, electronics); about 0.1 m of it is taken to be above the axle.
  # Range: 0.05-0.15 m above the axle (the photos show the bottle and boards standing above the hip).
  leg_length_m: {value: 0.60, range: [0.55, 0.65]}
  # EST (McGeer): thigh 0.46 and shank 0.54 of the leg length; CoM 0.20 l below the hip on the thigh and
  # 0.24 l below the knee on the shank; radii of gyration 0.135 l (thigh) and 0.186 l (shank).
  # Ranges: the knee of Mike's photos sits near mid-leg, as in McGeer's walker and in humans (thigh ~0.47-0.5 of
  # the leg); a CoM at 0.33-0.54 of the thigh and 0.33-0.56 of the shank (the arc foot pulls the shank's low);
  # radii of gyration from a uniform tube (thigh 0.46/sqrt(12) = 0.133 l, shank 0.156 l) to ~25 % more for
  # masses at the ends (muscle fittings, feet; McGeer's shank 0.186 l includes his foot).
  thigh_length_frac: {value: 0.46, range: [0.42, 0.52]}
  thigh_com_frac: {value: 0.20, range: [0.15, 0.25]}
  thigh_gyration_frac: {value: 0.135, range: [0.11, 0.17]}
  shank_com_frac: {value: 0.24, range: [0.18, 0.30]}
  shank_gyration_frac: {value: 0.186, range: [0.14, 0.22]}
  # EST (McGeer): arc foot radius 0.2 l = 0.12 m, feet rigidly fixed to the shanks (PAPER IV-A: "the arc feet
  # are rigidly attached to the shanks"). Range: McGeer's 0.2 l to the ~0.3 l of Delft's later round-footed
  # walkers; the arc of Mike's photos is shorter than the shank (R < l_s = 0.54 l is required).
  foot_radius_frac: {value: 0.20, range: [0.12, 0.33]}
  # Knee and foot offsets (issue 10 item 4; tools/derive_mike_eom.py). Segment angles are those of the thigh/
  # shank line (the mass axis); the knee hinge and the arc-foot centre may sit off it:
  # - knee_axis_offset_m: the knee hinge FORWARD (+) of the line from the hip to the arc-foot centre of the
  #   straight leg. Mechanism: a loaded straight leg carries (at low acceleration) a force along the line from
  #   the floor contact to the hip; a hinge BEHIND that line (< 0) sees the load pass in front of it, a moment
  #   that extends the knee onto its hyperextension stop (as a prosthetic knee aligned behind the load line
  #   is "stable"); a hinge IN FRONT (> 0) sees a flexing moment ~ (load above the knee) x (offset) that the
  #   extensor must hold. Measured (test/test_knee_offsets.py): the demand grows by 64.4 N m per m of offset
  #   (= the 64.4 N above the knee), i.e. 0.64 N m per cm, against 1.67 N m that the extensor gives straight
  #   at 0.55 MPa; the smallest holding margin per step of the launch walk at 0.55 MPa (steps 5-8, nearly steady)
  #   is 1.12 N m with the hinge on the line, 1.75 N m 1 cm behind it, 0.49 N m 1 cm ahead (the launch's worst
  #   step, step 3: 0.89 / 1.52 / 0.26 N m); 2 cm ahead the stance knee buckles at 0.55 MPa. The low-pressure
  #   limit (mike_gait.pressure_threshold, both regulators equal) moves with it: 0.159 MPa on the line (knee
  #   buckle), 0.397 MPa 1 cm ahead (knee buckle), ~0.10 MPa 1 cm behind (the regulator minimum, reached by
  #   continuation; where the scan's gait ends the walker falls FORWARD: swing knee not straight in time).
  #   So a hinge behind the load line makes the straight stance knee more stable against buckling, one in
  #   front less. (It barely moves the gait itself: theta* = 0.1187 rad for -2..+1.5 cm.)
  # - foot_centre_offset_m: the arc-foot centre forward (+) of the shank axis. It tilts the hip -> arc-centre
  #   line ahead of the leg's axis by atan(d_f / (l - R)) (the straight leg stands and rolls as if its mass
  #   axis were swept back) and, with the hinge on the thigh/shank line, would put the hinge d_f l_t / (l - R)
  #   behind the load line (knee_axis_offset_m is measured from that line, so the two are independent; the
  #   hinge then sits MikeParams.knee_hinge_offset ahead of the shank's mass axis, and a hanging shank whose
  #   CoM is behind its hinge is pushed straight: the swing knee unlocks later or not at all). The gait is
  #   sensitive to it: at 0.55 MPa a stable fixed point exists for -4..+8 mm (theta* 0.130..0.082 rad);
  #   -5 mm: the stance knee buckles after the 400 ms release; +10 mm: the stance foot unloads (running);
  #   +15 mm: the swing knee never unlocks and the straight swing leg scuffs.
  #   A vertical offset of the centre is not a separate parameter: it is foot_radius_frac at a fixed leg length.
  # EST: 0 (no source for Mike). McGeer's kneed walker ("Passive walking with knees", 1990) and Collins, Wisse
  # and Ruina's kneed walker (IJRR 2001) are recalled to have a forward foot-centre offset and a knee set so
  # that the stance knee locks passively, but their texts are not reachable here (search 2026-12-15 found the
  # abstracts only), so no value is taken from them. Ranges: +-10 mm for the hinge (a knee bracket a few mm
  # off the tubes would not show in Mike's photos, 1.7 % of the leg); -10..+20 mm for the foot centre (a few
  # % of the leg, forward as in the walkers that lock the knee passively; the range is what is plausible for
  # the hardware, not where the model walks).
  knee_axis_offset_m: {value: 0.0, range: [-0.010, 0.010]}
  foot_centre_offset_m: {value: 0.0, range: [-0.010, 0.020]}

environment:
  g: 9.81                  # m/s^2
  slope_rad: 0.0           # PAPER IV-A: Mike walks on a level floor ("no slope!")

# Estimates (EST) in the hip:, knee:, muscles: and pneumatics: sections are written {value: v, range: [lo, hi]}:
# the value used, and the plausible range that uncertainty studies sample (mike.est_ranges() collects them).
# Sources searched for Mike's own muscle, valve and hose data (2026-12, the search tool): Mike's design paper is
# M. Wisse, J. van Frankenhuyzen, "Design and construction of MIKE; a 2-D autonomous biped based on passive
# dynamic walking", in Adaptive Motion of Animals and Machines (Springer, 2006), pp. 143-154 (cited by
# later papers); its text is not reachable here, so no muscle dimension, valve or hose figure of Mike is
# known and every such value below is an EST. Shadow Robot's air-muscle pages (web.archive.org 2007 copy)
# give: contraction "up to 40 %" of the rest length, force falling as it contracts, "first few percent ...
# very powerful", 0-5 bar operation, 6 bar rating, muscles "as little as 10 grammes" (consistent with the
# braid law below: eps_max = 39 % at a 20 deg braid); no Festo or Shadow dimension table was found.

hip:
  # PAPER IV-B: regulator 0.1-0.6 MPa "resulting in a hip joint stiffness up to 5 Nm/rad". The calibration
  # point of the hip GEOMETRY: the moment arm r_h of the hip muscles is DERIVED so that one filled group at
  # 0.6 MPa gives 5 N m/rad at its setpoint (pneumatics.py: k = n r_h^2 dF/dL at maximum contraction).
  stiffness_at_max_nm_per_rad: 5.0
  max_pressure_mpa: 0.6
  # EST: the hip angle at which a filled group reaches its maximum contraction (its setpoint, eq. (10)).
  # Not published; 0.3 rad is the setpoint the paper uses in its simulations (Section III-C).
  setpoint_rad: {value: 0.30, range: [0.2, 0.4]}
  # PAPER IV-B: "a damping somewhat less than critical damping (estimated by observation)". EST: damping
  # ratio 0.7 at 0.6 MPa with respect to the swing leg's inertia about the hip, averaged over the hip's
  # range (length weight 1). It fixes the muscle viscous coefficients (muscles: below).
  damping_ratio_at_max: {value: 0.7, range: [0.4, 0.95]}
  bearing_damping_nms: {value: 0.01, range: [0.0, 0.03]}   # EST: hip axle bearing (viscous)
  # Pressure-INDEPENDENT dry (Coulomb) friction of the hip bearing [N m], smooth: -f tanh(dphi/dt / v_s).
  # EST ~0.025 N m for plastic bushings (~50 N on a ~5 mm journal, mu ~0.1), 0.001 N m for ball bearings;
  # NOT applied by default (0.0). The braid friction of the muscles is muscles.dry_friction_n.
  # (Earlier results with the linear hip spring: 0.02-0.2 N m gave no pressure threshold.)
  dry_friction_nm: {value: 0.0, range: [0.0, 0.05]}

muscles:
  # McKibben muscles, Tondu & Lopez 2000 / Chou & Hannaford 1996 braid law (mike_ros/models/mckibben.py).
  # Eight muscles (PAPER IV-A, Fig. 8): two per valve group A, B (hip), C, D (knee extensors).
  muscles_per_group: 2
  # EST: Mike-sized muscles (a 7 kg, 0.7 m robot; hobby/Shadow-type 10 mm muscles): rest radius r0 5 mm,
  # rest length L0 100 mm (spanning the hip or knee over ~1/6 of the 0.6 m leg), rest braid angle 20 deg
  # (typical braided sleeve; eps_max = 1 - 1/(sqrt(3) cos 20 deg) = 0.386).
  hip_rest_radius_mm: {value: 5.0, range: [3.0, 8.0]}
  hip_rest_length_mm: {value: 100.0, range: [70.0, 150.0]}
  knee_rest_radius_mm: {value: 5.0, range: [3.0, 8.0]}
  knee_rest_length_mm: {value: 100.0, range: [70.0, 150.0]}
  rest_braid_angle_deg: {value: 20.0, range: [15.0, 30.0]}
  # EST: the bladder must be stretched onto the braid before the muscle contracts; a 10 mm latex bladder
  # needs a few tens of kPa (Chou & Hannaford 1996 Sec. III-C describe the threshold; no Mike figure).
  threshold_pressure_mpa: {value: 0.03, range: [0.01, 0.06]}
  # EST: knee extensors pull over the knee on a constant moment arm (a patella-like pulley), pre-stretched
  # by knee_precontraction (eps_max - eps) with the knee straight, so that they hold it against its stop.
  # With these values the straight-knee holding torque is ~3.3 N m/MPa per pair and rises by ~10 N m/(rad
  # MPa) with flexion (the previous linear law's estimates, now DERIVED from the geometry).
  knee_moment_arm_mm: {value: 15.0, range: [10.0, 25.0]}
  knee_precontraction: {value: 0.05, range: [0.02, 0.08]}
  # Losses (PAPER V-D: "damping and friction losses are strongly dependent on the muscle length, providing
  # much more resistance when the muscle is close to its maximal extension"): viscous tension
  # (c_p p + c_v) w dL/dt, w from 1 - beta at the short end of the muscle's working range to 1 + beta at the
  # long end (hip: its own setpoint .. the antagonist's; knee: straight .. knee_loss_reference_flexion_rad).
  # EST beta = 0.8 ("much more": 9x). c_p and c_v are DERIVED from hip.damping_ratio_at_max; the share of
  # the pressure-independent part (braid/bladder of a vented, elongating muscle -- "slowed down by the
  # elongating hip muscle") in the hip damping at 0.6 MPa is EST vented_damping_share.
  loss_length_dependence: {value: 0.8, range: [0.4, 1.0]}
  vented_damping_share: {value: 0.5, range: [0.2, 0.8]}
  knee_loss_reference_flexion_rad: {value: 1.0, range: [0.6, 1.5]}
  # EST: braid fibre-on-fibre / bladder friction that does not scale with pressure, ~1 N per muscle (the
  # force to stretch a vented 10 mm muscle); NOT applied by default (0.0).
  dry_friction_n: {value: 0.0, range: [0.0, 2.0]}
  # DERIVED with the values above (mike.params_from_config): hip moment arm r_h = 14.2 mm; a 10 mm muscle
  # pulls F(eps = 0) = 631 N at 0.6 MPa (a Festo MAS-10 is rated ~630 N at 6 bar: recalled, not verified
  # here); gas volume 27.5 cm^3 per muscle at maximum contraction (the braid balloons from 10 to 24 mm); hip stiffness 4.56 N m/rad at 0.55 MPa,
  # 2.81 at 0.35 (k ~ p - p_th); knee holding torque with the knee straight 3.31 N m/MPa x (p - p_th) per
  # pair; muscle viscous c_p = 2.0e-3 N s/(m Pa), c_v = 606 N s/m.

knee:
  # PAPER IV-A: "counteracted by weak passive springs". EST: 0.1 N m at extension + 0.2 N m/rad,
  # weak compared with the shank's own gravity torque (~0.6 N m at 1 rad).
  passive_preload_nm: {value: 0.1, range: [0.05, 0.2]}
  passive_stiffness_nm_per_rad: {value: 0.2, range: [0.1, 0.4]}
  damping_nms: {value: 0.01, range: [0.0, 0.03]}   # EST: knee bearing (viscous, opposes the flexion rate)
  # Pressure-INDEPENDENT dry (Coulomb) friction of the knee bearing [N m]; EST < 0.005 N m (the hinge
  # carries only the shank pair, ~5 N); NOT applied by default (0.0).
  dry_friction_nm: {value: 0.0, range: [0.0, 0.03]}
  # PAPER IV-A: nothing but the extensor keeps the STANCE knee straight against its hyperextension stop.
  # true: the stance knee stays locked only while the extending torque the locked leg needs at the knee
  # (generated stance_knee_moment) is at most what its extensor group gives straight (muscle tension x
  # moment arm - passive preload, + dry friction as stiction); beyond it the knee buckles.
  # false: the idealised always-locked knee.
  # Result with the McKibben muscles and valve flows (2026-12): both regulators equal, the level gait ends
  # at 0.158 MPa by the stance knee buckling (0.152 with the linear law); half the knee extensor
  # cross-section: 0.39 MPa. Knee regulator at 0.55 MPa: gait down to hip 0.15 MPa, scuff at 0.10.
  stance_knee_can_buckle: true
  # false: a buckle ends the walk as a knee collapse. true: the stance knee YIELDS: it flexes as a degree of
  # freedom (4-DOF stance: stance thigh, stance shank + rolling foot, swing thigh, swing shank; generated
  # stance4_*), driven by its extensor (same law as the swing knee: p (T0 + Tk psi) - passive spring - damper
  # - friction), and locks again at its hyperextension stop (plastic knee strike); only a collapse (below)
  # is a fall. Default true (2026-12-15): Mike's knee has nothing but the extensor to keep it straight, so a
  # knee it cannot hold bends; it does not end the walk by itself (issue 10 item 4).
  stance_knee_yields: true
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
  # Two second-stage regulators (hip and knee groups), ideal pressure sources (EST: their flow capacity is
  # ample against one valve's orifice; no droop modelled). Same pressure by default (--pressure sets both).
  # EST: 3/2 solenoid valves of a small robot (miniature valves have 0.8-2.5 mm nominal orifices), the same
  # passage for filling (regulator -> muscles) and venting (muscles -> atmosphere); the effective area is
  # C_d pi d^2 / 4 and includes the hose restriction. No Mike valve data found.
  valve_orifice_diameter_mm: {value: 1.5, range: [0.8, 2.5]}
  discharge_coefficient: {value: 0.8, range: [0.6, 0.9]}
  # EST: hose (2.5 mm bore, ~0.3 m per group) + fittings + valve cavity per valve group.
  hip_dead_volume_cm3: {value: 2.5, range: [1.0, 6.0]}
  knee_dead_volume_cm3: {value: 2.5, range: [1.0, 6.0]}
  gas_temperature_k: {value: 293.0, range: [278.0, 303.0]}   # EST: room temperature, isothermal muscles
  atmosphere_kpa: 101.325  # standard atmosphere
  # CO2 (PAPER IV-B: the muscles are fuelled from a CO2 container): R = 8.314462 / 0.04401 kg/mol,
  # gamma = cp/cv of CO2 near 293 K (1.29-1.30).
  gas_constant_j_per_kg_k: 188.92
  gas_gamma: 1.29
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
  # The launches that walk form a narrow diagonal band in (theta, theta_dot) (cf. Fig. 7; 9.6 % of the
  # 12 x 13 grid theta 0.08-0.30 rad x theta_dot -0.3..-1.5 rad/s at 0.55 MPa with the McKibben muscles and
  # valve flows); this launch lies in the middle of the band at theta = 0.2 rad (re-chosen 2026-12 when the
  # muscles and flows replaced the linear springs and the 50 ms lag, which had the band at -0.8 rad/s).
  # Ranges: the launch grid scanned (a hand launch anywhere in it is plausible); the swing rate equals the
  # stance rate by the launch rule, so its range is the same. These are a protocol's inputs, not model
  # parameters: the uncertainty study does not sample them (mike_ros/studies/uncertainty.py NOT_SAMPLED).
  theta_rad: {value: 0.20, range: [0.08, 0.30]}
  theta_dot_rad_s: {value: -0.90, range: [-1.5, -0.3]}
  swing_rate_rad_s: {value: -0.90, range: [-1.5, -0.3]}
