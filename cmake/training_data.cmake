# Training data (issue 12), include()d from CMakeLists.txt inside the catkin project after uni_nav_ros,
# uni_nav_recording, uni_nav_mcap and uni_synth are defined; docs/training-data.md:
#   uni_nav_trajectory_io  ROS-free: TUM files (read, write, interpolate), the recovery output (PREFIX.report.json +
#                          PREFIX.seg<N>.tum, or a plain TUM), the base frame below the camera, stamp matching
#   uni_nav_bag            the library of mcap_to_bag: plain conversion and training bags (--trajectory)
#   mcap_to_bag            the tool (arguments only)
#   uni_export             Python 3 (numpy, Pillow, python3-rosbag): recordings + trajectories or training bags ->
#                          visualnav-transformer's folder format, splits by outing, stationary statistics
#   uni_dataset_report     Python 3 (+ matplotlib): corpus statistics, report.md / report.json, PNG plots
#   training_data.py        their shared logic (4 Hz selection, windows, cutting rules, splits), beside the tools
get_filename_component(UNI_NAV_TRAINING_ROOT "${CMAKE_CURRENT_LIST_DIR}/.." ABSOLUTE)

add_library(uni_nav_trajectory_io ${UNI_NAV_TRAINING_ROOT}/src/trajectory/tum.cpp
            ${UNI_NAV_TRAINING_ROOT}/src/trajectory/recovery_output.cpp)
target_include_directories(uni_nav_trajectory_io PUBLIC ${UNI_NAV_TRAINING_ROOT}/include ${EIGEN3_INCLUDE_DIRS})
target_link_libraries(uni_nav_trajectory_io PUBLIC uni_nav_mcap PRIVATE nlohmann_json::nlohmann_json)
set_target_properties(uni_nav_trajectory_io PROPERTIES POSITION_INDEPENDENT_CODE ON)

add_library(uni_nav_bag ${UNI_NAV_TRAINING_ROOT}/src/ros/mcap_to_bag.cpp
            ${UNI_NAV_TRAINING_ROOT}/src/ros/training_bag.cpp)
target_include_directories(uni_nav_bag PUBLIC ${UNI_NAV_TRAINING_ROOT}/include ${catkin_INCLUDE_DIRS})
target_link_libraries(uni_nav_bag PUBLIC uni_nav_ros uni_nav_trajectory_io uni_nav_recording uni_nav_mcap
                      ${catkin_LIBRARIES} PRIVATE nlohmann_json::nlohmann_json)
add_dependencies(uni_nav_bag ${PROJECT_NAME}_generate_messages_cpp)

add_executable(mcap_to_bag ${UNI_NAV_TRAINING_ROOT}/src/tools/mcap_to_bag.cpp)
target_link_libraries(mcap_to_bag uni_nav_bag uni_nav_core)
install(TARGETS mcap_to_bag RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
install(TARGETS uni_nav_trajectory_io uni_nav_bag
  ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION})

catkin_install_python(PROGRAMS ${UNI_NAV_TRAINING_ROOT}/scripts/uni_export ${UNI_NAV_TRAINING_ROOT}/scripts/uni_dataset_report
                      DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
install(FILES ${UNI_NAV_TRAINING_ROOT}/scripts/training_data.py DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})

if(CATKIN_ENABLE_TESTING)
  # TUM / recovery output / base frame / stamp matching, the options, and the bag writers on a tiny uni_synth
  # recording read back with librosbag (a few seconds).
  catkin_add_gtest(training_bag_test ${UNI_NAV_TRAINING_ROOT}/test/unit/training_bag_test.cpp)
  target_link_libraries(training_bag_test uni_nav_bag uni_nav_synth gtest_main)
  # End to end with uni_synth recordings (320x180), python3-rosbag, pickle + numpy, Pillow: training bags, the
  # export, splits, ablations, the report, bad inputs. About 1-2 min of CPU.
  add_test(NAME training_data COMMAND ${CATKIN_DEVEL_PREFIX}/env.sh /usr/bin/python3
           ${UNI_NAV_TRAINING_ROOT}/test/check_training_data.py $<TARGET_FILE:uni_synth> $<TARGET_FILE:mcap_to_bag>
           ${UNI_NAV_TRAINING_ROOT}/scripts ${CMAKE_BINARY_DIR}/training_data_test)
  set_tests_properties(training_data PROPERTIES TIMEOUT 900)
endif()
