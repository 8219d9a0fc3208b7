# Topic profile "sim": the controller talks to the simulator node (the defaults of both nodes).
# ros2 run mike_ros controller --ros-args --params-file config/topics_sim.yaml
/**:
  ros__parameters:
    foot_switch_topic: foot_switches
    valve_command_topic: valve_command
