# Metric trajectory recovery (issue 11; include()d from CMakeLists.txt after uni_nav_recording, uni_nav_synth and
# uni_synth are defined): docs/trajectory-recovery.md.
#   uni_nav_trajectory        ROS-free: frame selection, windows, chaining, LiDAR anchor, gauge, the backends (da3,
#                             vio; mono, rgbd), frame sources (MCAP, TUM RGB-D), evaluation (TUM files: uni_nav_trajectory_io)
#   uni_nav_trajectory_synth  DA3-like predictions from uni_synth's ground truth (links the synthetic renderer)
#   uni_recover, uni_eval_traj, uni_da3_synth   the tools; uni_synth links uni_nav_trajectory for --tum-rgbd
#   scripts/da3_predict.py    Depth Anything 3 on a GPU machine (installed, not run here)
get_filename_component(UNI_NAV_TRAJECTORY_ROOT "${CMAKE_CURRENT_LIST_DIR}/.." ABSOLUTE)
set(UNI_NAV_TRAJECTORY_SRC ${UNI_NAV_TRAJECTORY_ROOT}/src/trajectory)

set(UNI_NAV_TRAJECTORY_SOURCES "")
foreach(f geometry selection anchor vio_check pipeline npy da3_estimator vio_estimator mono_estimator rgbd_estimator
        estimators source recover evaluation)
  list(APPEND UNI_NAV_TRAJECTORY_SOURCES ${UNI_NAV_TRAJECTORY_SRC}/${f}.cpp)
endforeach()
add_library(uni_nav_trajectory ${UNI_NAV_TRAJECTORY_SOURCES})
target_include_directories(uni_nav_trajectory PUBLIC ${UNI_NAV_TRAJECTORY_ROOT}/include ${EIGEN3_INCLUDE_DIRS}
                           ${OpenCV_INCLUDE_DIRS})
# mono: OpenCV video (Lucas-Kanade) and calib3d; rgbd: the contrib rgbd module (Debian libopencv-contrib-dev).
foreach(m opencv_video opencv_calib3d opencv_rgbd)
  if(NOT TARGET ${m})
    message(FATAL_ERROR "${m} not found: install libopencv-contrib-dev (scripts/setup.sh)")
  endif()
endforeach()
target_link_libraries(uni_nav_trajectory PUBLIC uni_nav_trajectory_io uni_nav_recording uni_nav_mcap ${OpenCV_LIBS}
                      PRIVATE opencv_video opencv_calib3d opencv_rgbd)
set_target_properties(uni_nav_trajectory PROPERTIES POSITION_INDEPENDENT_CODE ON)

add_library(uni_nav_trajectory_synth ${UNI_NAV_TRAJECTORY_SRC}/da3_synth.cpp)
target_link_libraries(uni_nav_trajectory_synth PUBLIC uni_nav_trajectory uni_nav_synth)
set_target_properties(uni_nav_trajectory_synth PROPERTIES POSITION_INDEPENDENT_CODE ON)

foreach(tool uni_recover uni_eval_traj)
  add_executable(${tool} ${UNI_NAV_TRAJECTORY_ROOT}/src/tools/${tool}.cpp)
  target_link_libraries(${tool} uni_nav_trajectory uni_nav_core)
endforeach()
add_executable(uni_da3_synth ${UNI_NAV_TRAJECTORY_ROOT}/src/tools/uni_da3_synth.cpp)
target_link_libraries(uni_da3_synth uni_nav_trajectory_synth uni_nav_core)
target_link_libraries(uni_synth uni_nav_trajectory)
# uni_synth's ground truth is written by the one TUM writer (tum.h).
target_link_libraries(uni_nav_synth PUBLIC uni_nav_trajectory_io)

install(TARGETS uni_recover uni_eval_traj uni_da3_synth RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
install(TARGETS uni_nav_trajectory uni_nav_trajectory_synth
  ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION})
catkin_install_python(PROGRAMS ${UNI_NAV_TRAJECTORY_ROOT}/scripts/da3_predict.py
                      DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})

if(CATKIN_ENABLE_TESTING)
  # Every stage against uni_synth ground truth (short recordings at 160x90, made by the test), the backends, the
  # TUM RGB-D reader, the evaluation on hand-computed cases, damaged input. About a minute of CPU.
  catkin_add_gtest(trajectory_test ${UNI_NAV_TRAJECTORY_ROOT}/test/unit/trajectory_test.cpp)
  target_link_libraries(trajectory_test uni_nav_trajectory_synth gtest_main)
  set_tests_properties(_ctest_uni_nav_gtest_trajectory_test PROPERTIES TIMEOUT 900)
  # The tools end to end: uni_synth (+ --tum-rgbd), uni_da3_synth, uni_recover (da3, vio, TUM folder, damaged
  # input, usage), uni_eval_traj (hand-made trajectories, PREFIX input, outputs).
  add_test(NAME uni_recover_tools COMMAND /usr/bin/python3 ${UNI_NAV_TRAJECTORY_ROOT}/test/check_uni_recover.py
           $<TARGET_FILE:uni_synth> $<TARGET_FILE:uni_da3_synth> $<TARGET_FILE:uni_recover>
           $<TARGET_FILE:uni_eval_traj> ${CMAKE_BINARY_DIR}/uni_recover_test)
  set_tests_properties(uni_recover_tools PROPERTIES TIMEOUT 900)
endif()
