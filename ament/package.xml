<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>speed_advisor</name>
  <!-- The crate's version (Cargo.toml); tests/ros2/build_check.sh checks that they agree. -->
  <version>0.1.0</version>
  <description>The speed-advisor node: how fast to cross the speed bumps ahead and how to set the semi-active dampers, from a simulated half-car and an immune algorithm.</description>
  <maintainer email="dev@speed-advisor.local">speed-advisor developers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <!-- The Rust toolchain (rosdep key "cargo"); CMakeLists.txt runs cargo build. -->
  <buildtool_depend>cargo</buildtool_depend>

  <!-- The node defines its message types itself (wire-identical); the interface package is
       for the ros2 tools that decode them, and for the consumers of its topics. -->
  <exec_depend>speed_advisor_msgs</exec_depend>
  <exec_depend>launch_ros</exec_depend>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
