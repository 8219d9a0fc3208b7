# Parameters of the valve-controller node (mike_ros/nodes/controller.py), loaded by default;
# override with --ros-args --params-file FILE or -p name:=value. Seconds throughout.
mike_controller:
  ros__parameters:
    foot_switch_topic: foot_switches   # the hardware contract; see topics_*.yaml for the two setups
    valve_command_topic: valve_command
    knee_release_s: 0.400        # PAPER IV-B: knee extensors back on "a manually tuned 400 ms later"
    debounce_s: 0.010            # EST: microswitch contact bounce lasts 1-5 ms; 10 ms lockout is far below a step
    watchdog_timeout_s: 0.5      # EST: the driver samples at >= 100 Hz, so 0.5 s of silence is a dead link;
                                 # a lockstep sim sends a keep-alive sample every half of it (ValveCommand.sample_due)
    max_double_support_s: 2.0    # EST: Mike's double support lasts well under 0.1 s; 2 s = standing or fallen
    max_flight_s: 2.0            # EST: both feet off the floor for 2 s = lifted, not walking
    min_step_period_s: 0.15      # EST: Mike's steps take about 0.5-0.6 s (model: 0.55 s); 0.15 s is chatter
    safe_valves: [false, false, true, true]  # EST: hips vented (limp, no setpoint), knees extended (no buckle)
    realtime_priority: 0         # SCHED_FIFO priority of all threads (0 = off); real-time deployments: 40-80
                                 # (needs root/CAP_SYS_NICE; bench/graph.py uses 40, see README "Latency")
    lock_memory: false           # mlockall(): no page faults in callbacks (needs root/CAP_IPC_LOCK)
