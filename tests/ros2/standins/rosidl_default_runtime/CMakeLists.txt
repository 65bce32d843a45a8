# Test stand-in for ROS 2's rosidl_default_runtime: exports the runtime libraries that
# generated interface code needs (those Debian 12 ships).
cmake_minimum_required(VERSION 3.8)
# Languages enabled (not NONE as in ROS): Debian installs the rosidl C/C++ packages'
# CMake files under lib/<multiarch>/cmake, which find_package searches only once CMake
# knows the library architecture, i.e. after a compiler check.
project(rosidl_default_runtime)

find_package(ament_cmake REQUIRED)

set(_runtime
  rosidl_runtime_c
  rosidl_runtime_cpp
  rosidl_typesupport_introspection_c
  rosidl_typesupport_introspection_cpp
)
foreach(_package ${_runtime})
  find_package(${_package} REQUIRED)
endforeach()
ament_export_dependencies(${_runtime})

ament_package()
