<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rosidl_default_generators</name>
  <version>0.0.1</version>
  <description>Test stand-in for ROS 2's rosidl_default_generators: the generators Debian 12 ships (C, C++ and the introspection type supports).</description>
  <maintainer email="dev@speed-advisor.local">speed-advisor developers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>

  <buildtool_export_depend>rosidl_cmake</buildtool_export_depend>
  <buildtool_export_depend>rosidl_generator_c</buildtool_export_depend>
  <buildtool_export_depend>rosidl_generator_cpp</buildtool_export_depend>
  <buildtool_export_depend>rosidl_typesupport_introspection_c</buildtool_export_depend>
  <buildtool_export_depend>rosidl_typesupport_introspection_cpp</buildtool_export_depend>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
