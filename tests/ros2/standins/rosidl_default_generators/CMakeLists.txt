# Test stand-in for ROS 2's rosidl_default_generators (Debian 12 has rosidl but not this
# package). Like the real one it only exports the generator packages: a downstream
# find_package(rosidl_default_generators) then finds each of them, and finding one registers
# its rosidl_generate_idl_interfaces extension. rosidl_typesupport_c/cpp (and so the DDS
# type supports) are not in Debian: only the introspection type supports are exported.
cmake_minimum_required(VERSION 3.8)
# Languages enabled (not NONE as in ROS): Debian installs the rosidl C/C++ packages'
# CMake files under lib/<multiarch>/cmake, which find_package searches only once CMake
# knows the library architecture, i.e. after a compiler check.
project(rosidl_default_generators)

find_package(ament_cmake REQUIRED)

set(_generators
  rosidl_cmake
  rosidl_generator_c
  rosidl_generator_cpp
  rosidl_typesupport_introspection_c
  rosidl_typesupport_introspection_cpp
)
foreach(_generator ${_generators})
  # REQUIRED: a missing generator must fail here, not silently produce fewer headers.
  find_package(${_generator} REQUIRED)
endforeach()
ament_export_dependencies(${_generators})

ament_package()
