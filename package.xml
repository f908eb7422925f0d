<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ipt_nav</name>
  <version>0.1.0</version>
  <description>
    Monocular obstacle avoidance for differential-drive robots by inverse perspective
    transformation (Bonin-Font, Ortiz, Oliver, 2010): SIFT/ORB/KLT features classified as
    obstacle or ground from two odometry poses, obstacle contours, a polar occupancy histogram
    and steering into a free gap (nearest straight ahead, or the paper's widest sector).
  </description>
  <maintainer email="ipt_nav@example.com">ipt_nav developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-opencv</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- rosbags (replay and evaluation tools only) has no rosdep key: pip, see the README. -->

  <test_depend>ament_index_python</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
