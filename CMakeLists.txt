cmake_minimum_required(VERSION 3.16)
project(mike_ros NONE)

# One ament_cmake package: rosidl generates mike_ros.msg / mike_ros.srv from msg/ and srv/, the pure
# Python package mike_ros/ is installed next to the generated modules, and every CLI command gets a
# `ros2 run mike_ros <command>` executable in lib/mike_ros/.
enable_language(C CXX)
find_package(ament_cmake REQUIRED)
find_package(ament_cmake_python REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(Python3 REQUIRED COMPONENTS Interpreter)

file(GLOB MIKE_MSGS RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} CONFIGURE_DEPENDS msg/*.msg)
file(GLOB MIKE_SRVS RELATIVE ${CMAKE_CURRENT_SOURCE_DIR} CONFIGURE_DEPENDS srv/*.srv)
rosidl_generate_interfaces(${PROJECT_NAME}
  ${MIKE_MSGS} ${MIKE_SRVS}
  DEPENDENCIES builtin_interfaces std_msgs
)

# rosidl_generate_interfaces already ran ament_python_install_package(mike_ros) for the generated
# code (a second call fails), so our modules are installed as plain files beside it. Its generated
# __init__.py is replaced by ours, which only adds the version.
install(DIRECTORY ${PROJECT_NAME}/
  DESTINATION ${PYTHON_INSTALL_DIR}/${PROJECT_NAME}
  PATTERN "__pycache__" EXCLUDE
  PATTERN "*.pyc" EXCLUDE
  PATTERN "msg" EXCLUDE
  PATTERN "srv" EXCLUDE
)
install(FILES package.xml DESTINATION ${PYTHON_INSTALL_DIR}/${PROJECT_NAME})
install(DIRECTORY config launch DESTINATION share/${PROJECT_NAME})
# the stored 200-sample uncertainty study: the demo report quotes its bands (too slow to rerun there)
install(FILES docs/mike_uncertainty_200.json DESTINATION share/${PROJECT_NAME}/docs)

# The `ros2 run` executables and the `mike-ros` console entry, with the shebang of the Python that
# this build found (the ROS install's python3, or the .venv interpreter without ROS).
# The generated files must be executable in the build tree itself: `colcon build --symlink-install`
# installs symlinks to them (install(PROGRAMS) then sets no mode), and configure_file writes 0644.
# file(COPY ... FILE_PERMISSIONS) gives them their mode (configure_file's own option needs CMake 3.20).
set(MIKE_ROS_PYTHON "${Python3_EXECUTABLE}")
set(MIKE_ROS_COMMANDS sim controller experiment record replay analyze fixed-point basin bifurcation walk figures animate demo uncertainty)
set(MIKE_ROS_EXE_MODE OWNER_READ OWNER_WRITE OWNER_EXECUTE GROUP_READ GROUP_EXECUTE WORLD_READ WORLD_EXECUTE)
function(mike_ros_executable template name destination)
  configure_file(${template} ${CMAKE_CURRENT_BINARY_DIR}/exe.in/${name} @ONLY)
  file(COPY ${CMAKE_CURRENT_BINARY_DIR}/exe.in/${name} DESTINATION ${CMAKE_CURRENT_BINARY_DIR}/exe
       FILE_PERMISSIONS ${MIKE_ROS_EXE_MODE})
  install(PROGRAMS ${CMAKE_CURRENT_BINARY_DIR}/exe/${name} DESTINATION ${destination})
endfunction()
foreach(cmd ${MIKE_ROS_COMMANDS})
  set(MIKE_ROS_COMMAND "${cmd}")
  mike_ros_executable(scripts/command.in ${cmd} lib/${PROJECT_NAME})
endforeach()
mike_ros_executable(scripts/mike-ros.in mike-ros bin)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
