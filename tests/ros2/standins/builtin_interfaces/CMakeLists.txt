# Test stand-in for ROS 2's builtin_interfaces (not in Debian 12): Time and Duration only.
cmake_minimum_required(VERSION 3.8)
project(builtin_interfaces)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  msg/Duration.msg
  msg/Time.msg
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
