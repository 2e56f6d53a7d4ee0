# The motion-safety chain (include()d from CMakeLists.txt and cmake/chair_side.cmake, after catkin_package()):
#   uni_nav_core      ROS-free core: deadman mux, waypoint controller, joystick decoding and device reader, chair
#                     simulator, stop inputs, command summaries, chain latency, percentile, the nodes' options structs,
#                     the tools' command-line parser (cli.h)
#   uni_nav_ros_base  the ROS helpers every node uses: ParamReader (params.h), spinWithSafeShutdown (safe_spin.h)
#   nodes             joystick_node, deadman_mux_node, waypoint_controller_node, chair_monitor_node, sim_chair_node
#   tests             their unit tests, config_defaults_test, and every rostest of test/rostest/ except those of the
#                     laptop side (UNI_NAV_LAPTOP_ROSTESTS below; defined in CMakeLists.txt with their dependencies)
# Needs catkin (roscpp, the message packages, diagnostic_updater, tf2_ros, tf2_geometry_msgs), Eigen3, Threads and
# yaml-cpp; nothing here needs LibTorch, OpenCV, OpenSSL, protobuf or the MCAP library. uni_nav_node(NAME) is the
# function that makes a node from src/nodes/NAME.cpp (CMakeLists.txt uses it for the laptop's nodes too).
get_filename_component(UNI_NAV_SAFETY_ROOT "${CMAKE_CURRENT_LIST_DIR}/.." ABSOLUTE)

add_library(uni_nav_core
  ${UNI_NAV_SAFETY_ROOT}/src/core/velocity.cpp
  ${UNI_NAV_SAFETY_ROOT}/src/core/deadman_mux.cpp
  ${UNI_NAV_SAFETY_ROOT}/src/core/waypoint_controller.cpp
  ${UNI_NAV_SAFETY_ROOT}/src/core/joystick.cpp
  ${UNI_NAV_SAFETY_ROOT}/src/core/joystick_device.cpp
  ${UNI_NAV_SAFETY_ROOT}/src/core/command_summary.cpp
  ${UNI_NAV_SAFETY_ROOT}/src/core/chair_simulator.cpp
  ${UNI_NAV_SAFETY_ROOT}/src/core/terrain.cpp
  ${UNI_NAV_SAFETY_ROOT}/src/core/chain_latency.cpp
  ${UNI_NAV_SAFETY_ROOT}/src/core/percentile.cpp
  ${UNI_NAV_SAFETY_ROOT}/src/core/stop_inputs.cpp
  ${UNI_NAV_SAFETY_ROOT}/src/core/node_options.cpp
  ${UNI_NAV_SAFETY_ROOT}/src/core/cli.cpp)
target_include_directories(uni_nav_core PUBLIC ${UNI_NAV_SAFETY_ROOT}/include ${EIGEN3_INCLUDE_DIRS})
target_link_libraries(uni_nav_core PUBLIC Threads::Threads)

add_library(uni_nav_ros_base ${UNI_NAV_SAFETY_ROOT}/src/ros/params.cpp ${UNI_NAV_SAFETY_ROOT}/src/ros/safe_spin.cpp)
target_include_directories(uni_nav_ros_base PUBLIC ${UNI_NAV_SAFETY_ROOT}/include ${catkin_INCLUDE_DIRS})
target_link_libraries(uni_nav_ros_base PUBLIC ${catkin_LIBRARIES})

function(uni_nav_node name)
  add_executable(${name} ${UNI_NAV_SAFETY_ROOT}/src/nodes/${name}.cpp)
  target_include_directories(${name} PRIVATE ${UNI_NAV_SAFETY_ROOT}/include ${catkin_INCLUDE_DIRS})
  target_link_libraries(${name} uni_nav_ros_base uni_nav_core ${catkin_LIBRARIES} Threads::Threads)
  add_dependencies(${name} ${PROJECT_NAME}_generate_messages_cpp)
  install(TARGETS ${name} RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
endfunction()
uni_nav_node(joystick_node)
uni_nav_node(deadman_mux_node)
uni_nav_node(waypoint_controller_node)
uni_nav_node(chair_monitor_node)
uni_nav_node(sim_chair_node)
# Its ~street_seed ground: the synthetic street (src/nodes/sim_street.cpp, on uni_nav_synth: cmake/sim.cmake) in the
# laptop build; none in the chair-side build.
if(UNI_NAV_CHAIR_SIDE)
  target_sources(sim_chair_node PRIVATE ${UNI_NAV_SAFETY_ROOT}/src/nodes/sim_street_none.cpp)
endif()
set(UNI_NAV_SAFETY_NODES joystick_node deadman_mux_node waypoint_controller_node chair_monitor_node sim_chair_node)

install(TARGETS uni_nav_core uni_nav_ros_base
  ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION})

if(CATKIN_ENABLE_TESTING)
  find_package(rostest REQUIRED)
  foreach(t velocity deadman_mux deadman_mux_property waypoint_controller joystick command_summary chair_simulator
            chain_latency stop_inputs cli)
    catkin_add_gtest(${t}_test ${UNI_NAV_SAFETY_ROOT}/test/unit/${t}_test.cpp)
    target_link_libraries(${t}_test uni_nav_core gtest_main)
  endforeach()
  # Every config/*.yaml against the options structs (the full build adds policy.yaml: CMakeLists.txt).
  catkin_add_gtest(config_defaults_test ${UNI_NAV_SAFETY_ROOT}/test/unit/config_defaults_test.cpp)
  target_link_libraries(config_defaults_test uni_nav_core yaml-cpp gtest_main)
  set_tests_properties(_ctest_uni_nav_gtest_config_defaults_test PROPERTIES
                       ENVIRONMENT "UNI_NAV_SOURCE_DIR=${UNI_NAV_SAFETY_ROOT}")

  # The rostests of the laptop side (policy, receiver, replay): CMakeLists.txt defines them, with what they need.
  set(UNI_NAV_LAPTOP_ROSTESTS replay_fixture replay_recording phone_stream phone_opencv policy_node full_chain
      inspect_policy wheelchair_split policy_replay phone_browser)
  file(GLOB UNI_NAV_ROSTESTS RELATIVE ${UNI_NAV_SAFETY_ROOT} ${UNI_NAV_SAFETY_ROOT}/test/rostest/*.test)
  foreach(t ${UNI_NAV_LAPTOP_ROSTESTS})
    list(REMOVE_ITEM UNI_NAV_ROSTESTS test/rostest/${t}.test)
  endforeach()
  foreach(t ${UNI_NAV_ROSTESTS})
    add_rostest(${t} DEPENDENCIES ${UNI_NAV_SAFETY_NODES})
  endforeach()
endif()
