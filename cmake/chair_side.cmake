# The chair-side build (-DUNI_NAV_CHAIR_SIDE=ON; include()d from CMakeLists.txt, which returns after it): the
# motion-safety chain for the chair's own computer, without LibTorch, OpenCV, OpenSSL, protobuf or the MCAP library.
# docs/chair-side.md. Builds the messages, cmake/safety_chain.cmake (uni_nav_core, uni_nav_ros_base, joystick_node,
# deadman_mux_node, waypoint_controller_node, chair_monitor_node, sim_chair_node, their unit and rostests) and installs
# them with launch/, config/ and urdf/; test/check_chair_side.py checks that nothing built links a laptop library.
find_package(catkin REQUIRED COMPONENTS
  roscpp std_msgs geometry_msgs sensor_msgs nav_msgs diagnostic_msgs diagnostic_updater tf2 tf2_ros tf2_msgs
  tf2_geometry_msgs message_generation)
find_package(Eigen3 REQUIRED)
find_package(Threads REQUIRED)
find_package(yaml-cpp REQUIRED)  # config_defaults_test only

include(${CMAKE_CURRENT_LIST_DIR}/messages.cmake)
catkin_package(
  INCLUDE_DIRS include
  LIBRARIES uni_nav_core uni_nav_ros_base
  CATKIN_DEPENDS roscpp std_msgs geometry_msgs sensor_msgs nav_msgs diagnostic_msgs diagnostic_updater tf2 tf2_ros
                 tf2_msgs tf2_geometry_msgs message_runtime
  DEPENDS EIGEN3)

include(${CMAKE_CURRENT_LIST_DIR}/safety_chain.cmake)

install(DIRECTORY include/uni_nav/ DESTINATION ${CATKIN_PACKAGE_INCLUDE_DESTINATION})
install(DIRECTORY launch config urdf DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})
# The Python nodes the safety rostests start (ROS Python packages only).
catkin_install_python(PROGRAMS scripts/scripted_joystick.py scripts/camera_mount.py scripts/chain_viz.py
                      DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
install(FILES scripts/uni_nav_params.py DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})

if(CATKIN_ENABLE_TESTING)
  # Nothing built here links LibTorch, OpenCV, OpenSSL (libssl/libcrypto) or protobuf (ldd of every executable and
  # library), and the configure step found none of them.
  add_test(NAME chair_side_links COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/test/check_chair_side.py
           ${CMAKE_BINARY_DIR} ${CATKIN_DEVEL_PREFIX})
  # The chair-side install works from the install space alone (its nodes, launch and config files).
  add_test(NAME install_space COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/test/check_install.py ${CMAKE_BINARY_DIR}
           chair)
endif()
include(${CMAKE_CURRENT_LIST_DIR}/rosrun.cmake)
