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

  <!-- Every key is a rosdep key (for rosdep install from the package's folder), except libtorch-dev, libopencv-contrib-dev and opencv-data,
       which have none: rosdep/uni_nav.yaml maps them to Debian's packages (README.md, "Install and packaging"). scripts/setup.sh installs the
       same Debian packages. Set UNI_NAV_CHAIR_SIDE=1 before rosdep for the chair-side build's dependencies only
       (-DUNI_NAV_CHAIR_SIDE=ON: docs/chair-side.md). -->
  <buildtool_depend>catkin</buildtool_depend>

  <!-- The safety chain (both builds). -->
  <depend>roscpp</depend>
  <depend>std_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>sensor_msgs</depend>
  <depend>nav_msgs</depend>
  <depend>diagnostic_msgs</depend>
  <depend>diagnostic_updater</depend>
  <depend>tf2</depend>
  <depend>tf2_ros</depend>
  <depend>tf2_msgs</depend>
  <depend>tf2_geometry_msgs</depend>
  <depend>eigen</depend>
  <depend>yaml-cpp</depend>
  <build_depend>message_generation</build_depend>
  <exec_depend>message_runtime</exec_depend>
  <exec_depend>rospy</exec_depend>
  <exec_depend>rosbash</exec_depend>            <!-- rosrun -->
  <exec_depend>roslaunch</exec_depend>
  <exec_depend>rostopic</exec_depend>             <!-- the README's commands (and the tests) -->
  <exec_depend>rosnode</exec_depend>
  <exec_depend>rosservice</exec_depend>
  <exec_depend>rosmsg</exec_depend>
  <depend>visualization_msgs</depend>  <!-- chain_viz.py; policy_node's markers -->

  <!-- The laptop side: recordings, the phone stream, the policies, the tools. -->
  <depend condition="$UNI_NAV_CHAIR_SIDE != 1">rosbag</depend>
  <depend condition="$UNI_NAV_CHAIR_SIDE != 1">topic_tools</depend>
  <depend condition="$UNI_NAV_CHAIR_SIDE != 1">std_srvs</depend>
  <depend condition="$UNI_NAV_CHAIR_SIDE != 1">rosgraph_msgs</depend>
  <depend condition="$UNI_NAV_CHAIR_SIDE != 1">libopencv-dev</depend>
  <depend condition="$UNI_NAV_CHAIR_SIDE != 1">libssl-dev</depend>
  <depend condition="$UNI_NAV_CHAIR_SIDE != 1">libjpeg</depend>
  <depend condition="$UNI_NAV_CHAIR_SIDE != 1">zlib</depend>
  <depend condition="$UNI_NAV_CHAIR_SIDE != 1">liblz4-dev</depend>
  <depend condition="$UNI_NAV_CHAIR_SIDE != 1">libzstd-dev</depend>
  <depend condition="$UNI_NAV_CHAIR_SIDE != 1">protobuf-dev</depend>
  <depend condition="$UNI_NAV_CHAIR_SIDE != 1">nlohmann-json-dev</depend>
  <depend condition="$UNI_NAV_CHAIR_SIDE != 1">libtorch-dev</depend>
  <depend condition="$UNI_NAV_CHAIR_SIDE != 1">libopencv-contrib-dev</depend>  <!-- cv::rgbd (trajectory recovery) -->
  <exec_depend condition="$UNI_NAV_CHAIR_SIDE != 1">libopenblas-dev</exec_depend>  <!-- torch's BLAS -->
  <exec_depend condition="$UNI_NAV_CHAIR_SIDE != 1">python3-torch</exec_depend>     <!-- export_policy.py -->
  <exec_depend condition="$UNI_NAV_CHAIR_SIDE != 1">python3-numpy</exec_depend>
  <exec_depend condition="$UNI_NAV_CHAIR_SIDE != 1">python3-pil</exec_depend>
  <exec_depend condition="$UNI_NAV_CHAIR_SIDE != 1">python3-yaml</exec_depend>      <!-- uni_trial_report -->
  <exec_depend condition="$UNI_NAV_CHAIR_SIDE != 1">python3-matplotlib</exec_depend>
  <exec_depend condition="$UNI_NAV_CHAIR_SIDE != 1">robot_state_publisher</exec_depend>
  <exec_depend condition="$UNI_NAV_CHAIR_SIDE != 1">procps</exec_depend>            <!-- the benchmarks' CPU use -->
  <exec_depend condition="$UNI_NAV_CHAIR_SIDE != 1">opencv-data</exec_depend>       <!-- uni_anonymize's cascades -->
  <exec_depend condition="$UNI_NAV_CHAIR_SIDE != 1">qrencode</exec_depend>          <!-- the phone page's QR code -->

  <test_depend>rostest</test_depend>
  <test_depend>rosunit</test_depend>
  <test_depend>gtest</test_depend>
  <test_depend>python3-yaml</test_depend>
  <test_depend condition="$UNI_NAV_CHAIR_SIDE != 1">python3-numpy</test_depend>
  <test_depend condition="$UNI_NAV_CHAIR_SIDE != 1">nodejs</test_depend>        <!-- @mcap/core, the MCAP fixtures -->
  <test_depend condition="$UNI_NAV_CHAIR_SIDE != 1">npm</test_depend>
  <test_depend condition="$UNI_NAV_CHAIR_SIDE != 1">liburdfdom-tools</test_depend>  <!-- check_urdf -->
  <test_depend condition="$UNI_NAV_CHAIR_SIDE != 1">python3-skimage</test_depend>   <!-- a photograph with a face -->
  <test_depend condition="$UNI_NAV_CHAIR_SIDE != 1">slurm-wlm</test_depend>         <!-- uni_corpus_slurm -->
  <test_depend condition="$UNI_NAV_CHAIR_SIDE != 1">munge</test_depend>
  <test_depend condition="$UNI_NAV_CHAIR_SIDE != 1">chromium</test_depend>          <!-- phone_browser -->
  <test_depend condition="$UNI_NAV_CHAIR_SIDE != 1">python3-websocket</test_depend>
  <!-- Also the zstd command line tool (Debian zstd; no rosdep key for Debian), for the recording round trip. -->
</package>
