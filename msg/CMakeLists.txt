cmake_minimum_required(VERSION 3.8)
project(speed_advisor_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)

# The .msg files sit in the package root (this folder) so that the Rust crate and ROS share
# one copy. rosidl takes an interface's kind from its parent folder, which must be msg/, and
# accepts "<absolute base>:<path relative to it>" besides paths relative to this folder. So
# the files are staged under <build>/interfaces/msg/ (re-staged whenever one changes) and
# passed in that form, whatever this folder is called in the workspace.
set(_messages SpeedBump.msg SpeedAdvisory.msg OptimiserTrace.msg)
set(_base "${CMAKE_CURRENT_BINARY_DIR}/interfaces")
set(_interfaces "")
foreach(_message ${_messages})
  configure_file("${CMAKE_CURRENT_SOURCE_DIR}/${_message}" "${_base}/msg/${_message}" COPYONLY)
  list(APPEND _interfaces "${_base}:msg/${_message}")
endforeach()

rosidl_generate_interfaces(${PROJECT_NAME}
  ${_interfaces}
  DEPENDENCIES std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
