# Excerpt of github.com/ros/rosdistro at 8468e88ccd523427f9131e39d2af0938f1c298b2 (fetched 2026-12-15) for the keys in package.xml:
# test/test_package_deps.py checks that every key package.xml uses is listed here. Regenerate this
# excerpt when a dependency is added (rosdep/python.yaml, rosdep/base.yaml, jazzy/distribution.yaml).
rosdistro_commit: 8468e88ccd523427f9131e39d2af0938f1c298b2
rosdep_keys:  # rosdep/python.yaml: key -> its ubuntu resolution
  python3-numpy: [python3-numpy]
  python3-scipy: [python3-scipy]
  python3-yaml: [python3-yaml]
  python3-matplotlib: [python3-matplotlib]
  python3-numba: [python3-numba]
  mcap-ros2-support: {pip: {packages: [mcap-ros2-support]}}
  python3-pytest: [python3-pytest]
  python3-rosbags-pip: {pip: {packages: [rosbags]}}
  python3-tqdm: {'*': [python3-tqdm]}
  python3-pil: [python3-pil]
jazzy_packages:  # jazzy/distribution.yaml: package -> [repository, release version]
  ament_cmake: [ament_cmake, 2.5.6-2]
  ament_cmake_python: [ament_cmake, 2.5.6-2]
  rosidl_default_generators: [rosidl_defaults, 1.6.1-1]
  rosidl_default_runtime: [rosidl_defaults, 1.6.1-1]
  builtin_interfaces: [rcl_interfaces, 2.0.4-1]
  std_msgs: [common_interfaces, 5.3.8-1]
  rclpy: [rclpy, 7.1.11-1]
  sensor_msgs: [common_interfaces, 5.3.8-1]
  geometry_msgs: [common_interfaces, 5.3.8-1]
  visualization_msgs: [common_interfaces, 5.3.8-1]
  rosgraph_msgs: [rcl_interfaces, 2.0.4-1]
  rcl_interfaces: [rcl_interfaces, 2.0.4-1]
  ament_index_python: [ament_index, 1.8.4-1]
  launch: [launch, 3.4.11-1]
  launch_ros: [launch_ros, 0.26.12-1]
