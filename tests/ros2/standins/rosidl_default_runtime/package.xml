<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rosidl_default_runtime</name>
  <version>0.0.1</version>
  <description>Test stand-in for ROS 2's rosidl_default_runtime: the runtime pieces Debian 12 ships.</description>
  <maintainer email="dev@speed-advisor.local">speed-advisor developers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>

  <build_export_depend>rosidl_runtime_c</build_export_depend>
  <build_export_depend>rosidl_runtime_cpp</build_export_depend>
  <build_export_depend>rosidl_typesupport_introspection_c</build_export_depend>
  <build_export_depend>rosidl_typesupport_introspection_cpp</build_export_depend>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
