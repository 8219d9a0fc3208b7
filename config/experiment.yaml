# Parameters of the experiment node (mike_ros/nodes/experiment.py), loaded by default; override with
# --ros-args --params-file FILE or -p name:=value. The command-line options (--protocol, --pressures,
# --height, --steps, --out, --resolution) win over these values.
mike_experiment:
  ros__parameters:
    protocol: launch             # launch | step-down | step-down-sweep
    # PAPER IV-C, Fig. 11: regulator pressures tried 0.3-0.55 MPa ("lower than 0.35 MPa did not provide
    # stable walking"; "the muscles prohibit pressures higher than 0.55 MPa"); the demo uses steps of 0.05,
    # plus 0.25 MPa: the model's hand launch stops walking at ~0.28 MPa (issue 4), the sweep shows where.
    pressures_mpa: [0.25, 0.30, 0.35, 0.40, 0.45, 0.50, 0.55]
    launch_pressure_mpa: 0.55    # PAPER Fig. 9: the typical walk at 0.55 MPa
    launch_steps: 40             # EST: Fig. 9 shows ten steps; 40 give the least-squares fit a tail near the fixed point
    steps_before: 12             # EST: the step-down is met on step steps_before + 1 after the hand launch;
                                 # the launch transient has decayed to ~5% by step 12 (|lambda| = 0.8 at 0.55 MPa)
    steps_after: 10              # EST: "walks" = 10 more steps after the first step onto the lower floor
                                 # (the model's recovery takes < 10 steps; mike_gait.survives_step_down uses 12)
    height_m: 0.0005             # step-down height of the single step-down protocol [m]; model: survivable
                                 # 0.2-1.1 mm at 0.15-0.55 MPa (tools/mike_study.py), the swing-foot clearance is ~1 mm
    max_height_m: 0.004          # EST: upper end of the bisection [m], well above the model's ~1.1 mm at 0.55 MPa
    resolution_m: 0.00005        # bisection resolution [m] (0.05 mm, 7 trials from 4 mm); paper Fig. 11 resolves ~mm
    out_dir: runs/experiment     # bags and results.json go here (relative to the working directory)
    record_markers: false        # sim/markers makes the bags 3x bigger; turn on for Foxglove
    compression: zstd
    service_timeout_s: 10.0      # EST: a sim that does not answer a service for 10 s is not running
    stall_timeout_s: 20.0        # EST: wall seconds without a heel strike or a fall = the graph is stuck
    startup_timeout_s: 30.0      # EST: time to discover the sim's services and topics
    sim_warm_up_timeout_s: 600.0 # EST: a sim in the graph compiles its model before it serves: 29 s (quiet) to 46 s
                                 # (loaded) on a cold numba cache on these 2-vCPU VMs (measured), < 1 s warm; range
                                 # 60-3600 s; 600 s leaves >10x margin for slower hosts
