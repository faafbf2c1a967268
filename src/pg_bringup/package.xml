<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pg_bringup</name>
  <version>0.1.0</version>
  <description>CLI, process supervisor, orchestrator, MCAP recorder, launch files and the one params file of passive-gripper.</description>
  <maintainer email="maintainers@passive-gripper.dev">passive-gripper maintainers</maintainer>
  <license>BSD-3-Clause</license>

  <exec_depend>pg_core</exec_depend>
  <exec_depend>pg_grasp</exec_depend>
  <exec_depend>pg_traj</exec_depend>
  <exec_depend>pg_pick</exec_depend>
  <exec_depend>pg_sim</exec_depend>
  <exec_depend>pg_topopt</exec_depend>
  <exec_depend>pg_ros</exec_depend>
  <exec_depend>pg_msgs</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
