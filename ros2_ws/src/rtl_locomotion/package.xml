<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rtl_locomotion</name>
  <version>0.1.0</version>
  <description>Gait, swing legs, stance-force QP, HA-Teacher, HP-Student and the coordinator.</description>
  <maintainer email="rtl@example.org">rtl developers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rtl_common</exec_depend>
  <exec_depend>rtl_interfaces</exec_depend>
  <exec_depend>rtl_sensing</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
