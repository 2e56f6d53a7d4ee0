# Offline policy runs (include()d from CMakeLists.txt, inside the catkin project, after uni_nav_policy, uni_nav_ros and
# the random models are defined):
#   uni_nav_predict  uni_predict's work (include/uni_nav/ros/predict.h): frames through FrameSource, the policy
#                    runner policy_node uses (include/uni_nav/policy/runner.h), CSV + bag of uni_nav/Waypoints
#   uni_predict      the tool
# Tests (CATKIN_ENABLE_TESTING): policy_runner_test (schedule, frame handling, clock jumps, the camera mount, a run on
# a bag with a yawed camera in /tf_static), and policy_replay.test: the same bag through policy_node (rosbag play on
# sim time) and through uni_predict must give identical waypoints.
get_filename_component(UNI_NAV_PREDICT_ROOT "${CMAKE_CURRENT_LIST_DIR}/.." ABSOLUTE)

add_library(uni_nav_predict ${UNI_NAV_PREDICT_ROOT}/src/ros/predict.cpp)
target_include_directories(uni_nav_predict PUBLIC ${UNI_NAV_PREDICT_ROOT}/include ${catkin_INCLUDE_DIRS})
target_link_libraries(uni_nav_predict PUBLIC uni_nav_policy uni_nav_ros ${catkin_LIBRARIES})
add_dependencies(uni_nav_predict ${PROJECT_NAME}_generate_messages_cpp)
add_executable(uni_predict ${UNI_NAV_PREDICT_ROOT}/src/tools/uni_predict.cpp)
target_link_libraries(uni_predict uni_nav_predict)
install(TARGETS uni_predict RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
install(TARGETS uni_nav_predict
  ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION})

if(CATKIN_ENABLE_TESTING AND UNI_NAV_RANDOM_MODELS)
  find_package(rostest REQUIRED)
  catkin_add_gtest(policy_runner_test ${UNI_NAV_PREDICT_ROOT}/test/unit/policy_runner_test.cpp)
  target_link_libraries(policy_runner_test uni_nav_predict gtest_main)
  add_dependencies(policy_runner_test random_models)
  set_tests_properties(_ctest_uni_nav_gtest_policy_runner_test PROPERTIES PROCESSORS 2
                       ENVIRONMENT "UNI_NAV_MODELS=${UNI_NAV_MODELS_DIR}")
  # The bag both paths read: 10 Hz frames off the step grid, a yawed camera in /tf_static (test/make_replay_bag.py).
  set(UNI_NAV_REPLAY_DIR ${CMAKE_BINARY_DIR}/policy_replay)
  add_test(NAME policy_replay_bag_generate COMMAND ${CATKIN_DEVEL_PREFIX}/env.sh /usr/bin/python3
           ${UNI_NAV_PREDICT_ROOT}/test/make_replay_bag.py ${UNI_NAV_REPLAY_DIR})
  set_tests_properties(policy_replay_bag_generate PROPERTIES FIXTURES_SETUP policy_replay_bag)
  add_rostest(test/rostest/policy_replay.test DEPENDENCIES policy_node uni_predict
              random_models)
  set_tests_properties(_ctest_uni_nav_rostest_test_rostest_policy_replay.test PROPERTIES PROCESSORS 2
                       FIXTURES_REQUIRED policy_replay_bag
                       ENVIRONMENT "UNI_NAV_REPLAY_DIR=${UNI_NAV_REPLAY_DIR};UNI_NAV_MODELS=${UNI_NAV_MODELS_DIR}")
endif()
