<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>mike_ros</name>
  <version>0.1.0</version>
  <description>ROS 2 emulation of the pneumatic biped Mike and the science behind it (Wisse et al., IEEE T-RO 2005): simulator, feet-forward valve controller, experiments, MCAP bags and Poincare analysis.</description>
  <maintainer email="mike-ros@example.org">mike_ros developers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>ament_cmake_python</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>

  <!-- msg/ and srv/ use these; the Python code imports them too -->
  <depend>builtin_interfaces</depend>
  <depend>std_msgs</depend>

  <!-- ROS packages the Python code imports (test/test_package_deps.py checks this list against the
       imports, both ways) -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rosidl_default_runtime</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>

  <!-- Python libraries: rosdep keys (rosdistro rosdep/python.yaml). numba and the rest are apt
       packages on Ubuntu 24.04; rosdep has no key for mcap itself: mcap-ros2-support is a pip key whose
       package requires mcap>=1.6.0, and mcap requires zstandard and lz4 (the chunk compressions). -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>mcap-ros2-support</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-pil</exec_depend>
  <!-- the studies also need SALib, dask/distributed and pyarrow, and animate's MP4 writer imageio-ffmpeg,
       which have no rosdep key: README -->

  <test_depend>python3-pytest</test_depend>
  <!-- independent rosbag2 reader of the interop tests; also the bag analysis' fallback decoder
       when rclpy's is missing (pip install . without ROS) -->
  <test_depend>python3-rosbags-pip</test_depend>

  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
