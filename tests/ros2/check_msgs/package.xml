<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>speed_advisor_msgs_check</name>
  <version>0.0.1</version>
  <description>Test consumer of speed_advisor_msgs: a C++ program built the way a C++ perception node would use the package.</description>
  <maintainer email="dev@speed-advisor.local">speed-advisor developers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>

  <depend>speed_advisor_msgs</depend>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
