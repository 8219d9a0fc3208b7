# Parameters of the simulator node (mike_ros/nodes/sim.py), loaded by default; override with
# --ros-args --params-file FILE or -p name:=value (e.g. -p time_mode:=lockstep).
mike_sim:
  ros__parameters:
    model: mike                  # 'mike' (config/mike.yaml) or 'simplest' (paper eqs. (1)-(11))
    config: mike.yaml
    pressure_mpa: 0.55           # PAPER IV-C, Fig. 9: the typical walk at 0.55 MPa
    gamma: 0.004                 # PAPER II-D: slope of the simplest walker
    k: 25.0                      # PAPER III-C, Fig. 7: smallest of the three stiffnesses
    phi_sp: 0.3                  # PAPER III-C: setpoint 0.3 rad
    simplest_leg_length_m: 1.0   # EST: unit leg; sets the simplest walker's time unit sqrt(l/g) = 0.32 s
    time_mode: realtime          # 'realtime' or 'lockstep' (deterministic, as fast as possible)
    real_time_factor: 1.0
    sample_period_s: 0.05        # EST: lockstep stop spacing (outputs published; a sample only where the controller
                                 # could act: switch change, next_deadline, sample_due; README "Lockstep"); range 0.001-0.2
    foot_switch_rate_hz: 200.0   # EST: a microcontroller polling Mike's switches (the LART board, ref. [28])
    joint_state_rate_hz: 100.0
    marker_rate_hz: 25.0
    truth_rate_hz: 20.0
    realtime_tick_s: 0.001
    stop_after_steps: 0
    stop_after_s: 0.0
    exit_on_fall: false
    stats_file: ""
    launch_hold_s: 0.1           # EST: a hand launch holds the robot up a moment; > debounce_s, < watchdog_timeout_s
    ack_resend_s: 0.5
    latency_budget_s: 0.050
    max_catch_up_s: 0.02         # EST: a stall up to 20 ms (a few ticks; this VM stalls ~3 ms typically) is caught up,
                                 # the rest of a longer one slips simulated time (bench/host_jitter.py)
    realtime_priority: 0         # SCHED_FIFO priority of all threads (0 = off); real-time deployments: 40-80
                                 # (needs root/CAP_SYS_NICE; bench/graph.py uses 40, see README "Latency")
    lock_memory: false           # mlockall(): no page faults in callbacks (needs root/CAP_IPC_LOCK)
    foot_switch_topic: foot_switches
    valve_command_topic: valve_command
    joint_state_topic: joint_states
