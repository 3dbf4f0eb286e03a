<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pi2_sim</name>
  <version>0.1.0</version>
  <description>Simulated executors for PI2 learning: the planar multi-DOF via-point arm (numpy kinematics)
    and a 12-DOF robot dog jumping a gap (pybullet).</description>
  <maintainer email="pi2@example.org">pi2 maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>pi2_msgs</exec_depend>
  <exec_depend>pi2_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
