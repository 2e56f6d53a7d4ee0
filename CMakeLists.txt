cmake_minimum_required(VERSION 3.16)
project(uni_nav CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()
add_compile_options(-Wall -Wextra -Wpedantic)

find_package(catkin REQUIRED COMPONENTS
  roscpp std_msgs geometry_msgs sensor_msgs diagnostic_msgs diagnostic_updater tf2 tf2_ros tf2_geometry_msgs
  message_generation)
find_package(Eigen3 REQUIRED)
find_package(Threads REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(ZSTD REQUIRED IMPORTED_TARGET libzstd)
pkg_check_modules(LZ4 REQUIRED IMPORTED_TARGET liblz4)
find_package(ZLIB REQUIRED)

add_message_files(FILES Waypoints.msg MuxState.msg ControllerState.msg)
generate_messages(DEPENDENCIES std_msgs geometry_msgs)

catkin_package(
  INCLUDE_DIRS include
  LIBRARIES uni_nav_core uni_nav_mcap
  CATKIN_DEPENDS roscpp std_msgs geometry_msgs sensor_msgs diagnostic_msgs message_runtime
  DEPENDS EIGEN3)

# --- ROS-free core: the logic of every component, unit-tested without ROS. ---------------------------------------
add_library(uni_nav_core
  src/core/velocity.cpp
  src/core/deadman_mux.cpp
  src/core/waypoint_controller.cpp
  src/core/joystick.cpp
  src/core/command_summary.cpp)
target_include_directories(uni_nav_core PUBLIC include ${EIGEN3_INCLUDE_DIRS})

# --- MCAP library (ROS-free): reader, writer, recovery, message decoding. -----------------------------------------
add_library(uni_nav_mcap
  src/mcap/status.cpp
  src/mcap/io.cpp
  src/mcap/compression.cpp
  src/mcap/wire.cpp
  src/mcap/reader.cpp
  src/mcap/writer.cpp
  src/mcap/tools.cpp)
target_include_directories(uni_nav_mcap PUBLIC include)
target_link_libraries(uni_nav_mcap PRIVATE PkgConfig::ZSTD PkgConfig::LZ4 ZLIB::ZLIB)
set_target_properties(uni_nav_mcap PROPERTIES POSITION_INDEPENDENT_CODE ON)

add_executable(uni_mcap_bench src/tools/uni_mcap_bench.cpp)
target_link_libraries(uni_mcap_bench uni_nav_mcap PkgConfig::ZSTD)

# --- Thin ROS adapters. ----------------------------------------------------------------------------------------------
add_library(uni_nav_ros src/ros/params.cpp src/ros/safe_spin.cpp)
target_include_directories(uni_nav_ros PUBLIC include ${catkin_INCLUDE_DIRS})
target_link_libraries(uni_nav_ros uni_nav_core ${catkin_LIBRARIES})

function(uni_nav_node name)
  add_executable(${name} src/nodes/${name}.cpp)
  target_include_directories(${name} PRIVATE include ${catkin_INCLUDE_DIRS})
  target_link_libraries(${name} uni_nav_ros uni_nav_core ${catkin_LIBRARIES} Threads::Threads)
  add_dependencies(${name} ${PROJECT_NAME}_generate_messages_cpp)
  install(TARGETS ${name} RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
endfunction()
uni_nav_node(joystick_node)
uni_nav_node(deadman_mux_node)
uni_nav_node(waypoint_controller_node)
uni_nav_node(chair_monitor_node)

install(TARGETS uni_nav_core uni_nav_mcap uni_nav_ros
  ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION})
install(DIRECTORY include/uni_nav/ DESTINATION ${CATKIN_PACKAGE_INCLUDE_DESTINATION})
install(DIRECTORY launch config urdf DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})
catkin_install_python(PROGRAMS scripts/make_scenario_bags.py DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})

# --- Tests. ----------------------------------------------------------------------------------------------------------
if(CATKIN_ENABLE_TESTING)
  find_package(rostest REQUIRED)
  foreach(t velocity deadman_mux deadman_mux_property waypoint_controller joystick command_summary)
    catkin_add_gtest(${t}_test test/unit/${t}_test.cpp)
    target_link_libraries(${t}_test uni_nav_core gtest_main)
  endforeach()
  foreach(t mcap_io)
    catkin_add_gtest(${t}_test test/unit/${t}_test.cpp)
    target_link_libraries(${t}_test uni_nav_mcap gtest_main)
  endforeach()

  # The committed scenario bags are what scripts/make_scenario_bags.py writes.
  add_test(NAME scenario_bags_reproducible
    COMMAND ${CATKIN_DEVEL_PREFIX}/env.sh /usr/bin/python3 ${PROJECT_SOURCE_DIR}/test/check_bags_reproducible.py)

  file(GLOB UNI_NAV_ROSTESTS RELATIVE ${PROJECT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/test/rostest/*.test)
  foreach(t ${UNI_NAV_ROSTESTS})
    add_rostest(${t} DEPENDENCIES joystick_node deadman_mux_node waypoint_controller_node chair_monitor_node)
  endforeach()
endif()
