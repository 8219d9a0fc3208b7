# Topic profile "hardware": the controller talks to Mike's I/O driver instead of the simulator.
# ros2 run mike_ros controller --ros-args --params-file config/topics_hardware.yaml
# The driver publishes mike_ros/msg/FootSwitches (stamped with its own clock, seq +1 per sample) on
# /mike/io/foot_switches and applies mike_ros/msg/ValveCommand from /mike/io/valves (hip_a, hip_b, knee_c,
# knee_d; it may ignore foot_switch_seq and next_deadline). Wall clock: no /clock on a real robot.
/**:
  ros__parameters:
    use_sim_time: false
    foot_switch_topic: /mike/io/foot_switches
    valve_command_topic: /mike/io/valves
