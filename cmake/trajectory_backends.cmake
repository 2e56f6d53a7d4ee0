# OpenCV window estimators of trajectory recovery (issue 11; include()d from CMakeLists.txt, inside the catkin project,
# after uni_nav_mcap, uni_nav_recording and uni_nav_synth are defined):
#   uni_nav_trajectory_cv       ROS-free: the `mono` (KLT tracks + essential matrix + PnP + resection-intersection) and `rgbd`
#                               (cv::rgbd odometry on RGB + registered LiDAR depth) backends of
#                               include/uni_nav/trajectory/window_estimator.h
#   uni_trajectory_backends_bench  per-window accuracy against a uni_synth ground truth and throughput (not installed)
# Needs OpenCV's video (Lucas-Kanade), calib3d and the contrib rgbd module (Debian libopencv-contrib-dev).
get_filename_component(UNI_NAV_TRAJ_CV_ROOT "${CMAKE_CURRENT_LIST_DIR}/.." ABSOLUTE)
# OpenCV was found by the includer (its module targets all exist then); check for the modules used here.
foreach(m opencv_video opencv_calib3d opencv_rgbd)
  if(NOT TARGET ${m})
    message(FATAL_ERROR "${m} not found: install libopencv-contrib-dev (scripts/setup.sh)")
  endif()
endforeach()

add_library(uni_nav_trajectory_cv ${UNI_NAV_TRAJ_CV_ROOT}/src/trajectory/mono_estimator.cpp
            ${UNI_NAV_TRAJ_CV_ROOT}/src/trajectory/rgbd_estimator.cpp)
target_include_directories(uni_nav_trajectory_cv PUBLIC ${UNI_NAV_TRAJ_CV_ROOT}/include ${EIGEN3_INCLUDE_DIRS}
                           ${OpenCV_INCLUDE_DIRS})
target_link_libraries(uni_nav_trajectory_cv PUBLIC uni_nav_mcap opencv_core PRIVATE opencv_imgproc opencv_video
                      opencv_calib3d opencv_rgbd)
set_target_properties(uni_nav_trajectory_cv PROPERTIES POSITION_INDEPENDENT_CODE ON)
install(TARGETS uni_nav_trajectory_cv
  ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION})

# Benchmark (benchmarks/trajectory_backends_bench.cpp): frames at 4 Hz from a recording, windows through a backend,
# scores against the TUM ground truth beside it, frames/s. Uses the test tree's frame helper.
add_executable(uni_trajectory_backends_bench ${UNI_NAV_TRAJ_CV_ROOT}/benchmarks/trajectory_backends_bench.cpp)
target_include_directories(uni_trajectory_backends_bench PRIVATE ${UNI_NAV_TRAJ_CV_ROOT}/test/unit)
target_link_libraries(uni_trajectory_backends_bench uni_nav_trajectory_cv uni_nav_recording opencv_imgcodecs)

if(CATKIN_ENABLE_TESTING)
  # Short uni_synth recordings made by the test itself (640x360, about 30 s of CPU in all).
  catkin_add_gtest(trajectory_backends_test ${UNI_NAV_TRAJ_CV_ROOT}/test/unit/trajectory_backends_test.cpp)
  target_link_libraries(trajectory_backends_test uni_nav_trajectory_cv uni_nav_recording uni_nav_synth
                        opencv_imgcodecs gtest_main)
  set_tests_properties(_ctest_uni_nav_gtest_trajectory_backends_test PROPERTIES TIMEOUT 600)
endif()
