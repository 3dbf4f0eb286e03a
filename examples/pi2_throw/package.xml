<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pi2_throw</name>
  <version>0.1.0</version>
  <description>Example task for pi2: a planar two-link arm throws a ball to a target.</description>
  <maintainer email="pi2@example.org">pi2 maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>pi2_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
