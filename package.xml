<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<!-- For colcon: this folder's setup.py installs the two ament_python packages pi2_ros and pi2_sim
     (their own package.xml files are pi2_ros/package.xml and pi2_sim/package.xml, installed to
     share/<pkg>/). colcon builds it as one ament_python unit named pi2, after pi2_msgs (msg_defs/). -->
<package format="3">
  <name>pi2</name>
  <version>0.1.0</version>
  <description>PI2 learning of DMP policies on ROS 2: installs the pi2_ros and pi2_sim packages.</description>
  <maintainer email="pi2@example.org">pi2 maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>pi2_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
