<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rtl_bringup</name>
  <version>0.1.0</version>
  <description>Bring-up: the rtl command line, the demo, (later) launcher and recorder.</description>
  <maintainer email="rtl@example.org">rtl developers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rtl_common</exec_depend>
  <exec_depend>rtl_sim_bridge</exec_depend>
  <exec_depend>rtl_locomotion</exec_depend>
  <exec_depend>rtl_interfaces</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>rtl_navigation</exec_depend>
  <exec_depend>rtl_sensing</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
