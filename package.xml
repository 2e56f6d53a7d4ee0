<?xml version="1.0"?>
<package format="3">
  <name>uni_nav</name>
  <version>0.1.0</version>
  <description>
    Learned visual navigation for a powered wheelchair and metric training data from smartphone recordings made on a rollator
    (UNI). This package holds the ROS-free core libraries and thin ROS 1 nodes: joystick driver, deadman mux, waypoint-to-Twist
    controller and tools.
  </description>
  <maintainer email="uni_nav@example.org">uni_nav developers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>catkin</buildtool_depend>

  <depend>roscpp</depend>
  <depend>std_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>sensor_msgs</depend>
  <depend>nav_msgs</depend>
  <depend>tf2_msgs</depend>
  <depend>rosbag</depend>
  <depend>topic_tools</depend>
  <depend>std_srvs</depend>
  <depend>rosgraph_msgs</depend>
  <depend>diagnostic_msgs</depend>
  <depend>diagnostic_updater</depend>
  <depend>tf2</depend>
  <depend>tf2_ros</depend>
  <depend>tf2_geometry_msgs</depend>
  <depend>eigen</depend>
  <depend>yaml-cpp</depend>
  <depend>libopencv-dev</depend>
  <depend>openssl</depend>
  <depend>libjpeg</depend>
  <depend>visualization_msgs</depend>
  <depend>libtorch-dev</depend>
  <exec_depend>python3-torch</exec_depend>
  <exec_depend>python3-pil</exec_depend>
  <exec_depend>robot_state_publisher</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <build_depend>message_generation</build_depend>
  <exec_depend>message_runtime</exec_depend>
  <exec_depend>rospy</exec_depend>

  <test_depend>rostest</test_depend>
  <test_depend>rosunit</test_depend>
  <test_depend>gtest</test_depend>
</package>
