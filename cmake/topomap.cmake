# Topological maps from recordings (include()d from CMakeLists.txt, inside the catkin project, after uni_nav_ros,
# uni_nav_recording, uni_nav_mcap and uni_synth are defined):
#   uni_nav_topomap  ROS-free, OpenCV-free node choice (spacing in metres of travelled path or in seconds) and pose
#                    interpolation: include/uni_nav/policy/topomap_builder.h
#   uni_nav_topomap_maker  the tool's work (include/uni_nav/ros/topomap_maker.h): frames through uni_nav_ros's
#                    FrameSource, poses from bag odometry / tf or the recording's pose stream, the map written
#   uni_topomap      the tool: a ROS bag or an MCAP phone recording -> DIR/0.png, 1.png, ... + DIR/topomap.yaml
#                    (the layout include/uni_nav/policy/topomap_io.h reads)
# Expects catkin (with rosbag, sensor_msgs, nav_msgs, tf2, tf2_msgs), OpenCV and yaml-cpp found by the includer;
# defines the unit test and the end-to-end test when CATKIN_ENABLE_TESTING is on.
get_filename_component(UNI_NAV_TOPOMAP_ROOT "${CMAKE_CURRENT_LIST_DIR}/.." ABSOLUTE)

add_library(uni_nav_topomap ${UNI_NAV_TOPOMAP_ROOT}/src/policy/topomap_builder.cpp)
target_include_directories(uni_nav_topomap PUBLIC ${UNI_NAV_TOPOMAP_ROOT}/include)
set_target_properties(uni_nav_topomap PROPERTIES POSITION_INDEPENDENT_CODE ON)

add_library(uni_nav_topomap_maker ${UNI_NAV_TOPOMAP_ROOT}/src/ros/topomap_maker.cpp)
target_include_directories(uni_nav_topomap_maker PUBLIC ${UNI_NAV_TOPOMAP_ROOT}/include ${catkin_INCLUDE_DIRS}
                           ${OpenCV_INCLUDE_DIRS})
target_link_libraries(uni_nav_topomap_maker PUBLIC uni_nav_topomap uni_nav_ros uni_nav_recording ${catkin_LIBRARIES}
                      ${OpenCV_LIBS} PRIVATE yaml-cpp)
add_executable(uni_topomap ${UNI_NAV_TOPOMAP_ROOT}/src/tools/uni_topomap.cpp)
target_link_libraries(uni_topomap uni_nav_topomap_maker)
install(TARGETS uni_topomap RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
install(TARGETS uni_nav_topomap uni_nav_topomap_maker
  ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION})

if(CATKIN_ENABLE_TESTING)
  catkin_add_gtest(policy_topomap_builder_test ${UNI_NAV_TOPOMAP_ROOT}/test/unit/policy_topomap_builder_test.cpp)
  target_link_libraries(policy_topomap_builder_test uni_nav_topomap gtest_main)
  # FrameSource (bags written by the test with librosbag; the sample recording) and makeTopomap on such bags.
  foreach(t frame_source topomap_maker)
    catkin_add_gtest(${t}_test ${UNI_NAV_TOPOMAP_ROOT}/test/unit/${t}_test.cpp)
    target_link_libraries(${t}_test uni_nav_topomap_maker gtest_main)
    if(UNI_NAV_SAMPLE_RECORDING)
      add_dependencies(${t}_test sample_recording)
      set_tests_properties(_ctest_uni_nav_gtest_${t}_test PROPERTIES ENVIRONMENT "UNI_NAV_SAMPLE_RECORDING=${UNI_NAV_SAMPLE}")
    endif()
  endforeach()
  # Synthetic recordings (uni_synth) and bags written with python3-rosbag; needs python3-pil, python3-numpy,
  # python3-yaml and the zstd CLI (to read a JPEG out of the recording). About 30 s of CPU.
  add_test(NAME uni_topomap COMMAND ${CATKIN_DEVEL_PREFIX}/env.sh /usr/bin/python3
           ${UNI_NAV_TOPOMAP_ROOT}/test/check_uni_topomap.py $<TARGET_FILE:uni_topomap> $<TARGET_FILE:uni_synth>
           ${CMAKE_BINARY_DIR}/uni_topomap_test)
  set_tests_properties(uni_topomap PROPERTIES TIMEOUT 900)
endif()
