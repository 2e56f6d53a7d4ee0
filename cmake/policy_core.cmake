# uni_nav_policy_core: the LibTorch-free, ROS-free part of the policy library (include()d from CMakeLists.txt).
#   preprocess        Pillow-exact bicubic resize, 4:3 centre crop, ImageNet normalisation (OpenCV core containers)
#   ddpm              diffusers 0.11.1 DDPMScheduler (squaredcos_cap_v2) + NoMaD sampling loop and action decoding
#   context_buffer    context frames at the training spacing, by capture time
#   topomap_navigator topological-map localisation and sub-goal choice, with optional hysteresis
#   camera_mount      the policy's camera ground frame -> the base frame (one conversion, live and offline)
# Expects OpenCV (core) found by the includer; defines the gtest targets when CATKIN_ENABLE_TESTING is on.
get_filename_component(UNI_NAV_POLICY_CORE_ROOT "${CMAKE_CURRENT_LIST_DIR}/.." ABSOLUTE)

add_library(uni_nav_policy_core
  ${UNI_NAV_POLICY_CORE_ROOT}/src/policy/preprocess.cpp
  ${UNI_NAV_POLICY_CORE_ROOT}/src/policy/ddpm.cpp
  ${UNI_NAV_POLICY_CORE_ROOT}/src/policy/context_buffer.cpp
  ${UNI_NAV_POLICY_CORE_ROOT}/src/policy/topomap_navigator.cpp
  ${UNI_NAV_POLICY_CORE_ROOT}/src/policy/camera_mount.cpp)
target_include_directories(uni_nav_policy_core PUBLIC ${UNI_NAV_POLICY_CORE_ROOT}/include)
target_include_directories(uni_nav_policy_core SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
target_link_libraries(uni_nav_policy_core PUBLIC ${OpenCV_LIBS})
set_target_properties(uni_nav_policy_core PROPERTIES POSITION_INDEPENDENT_CODE ON)
# Pillow's resampling coefficients are computed in double without fused multiply-adds (Debian builds for baseline
# x86-64); keep it so here even under -march=native, so that the fixed-point coefficients round identically.
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  set_source_files_properties(${UNI_NAV_POLICY_CORE_ROOT}/src/policy/preprocess.cpp PROPERTIES
                              COMPILE_OPTIONS "-ffp-contract=off")
endif()

if(CATKIN_ENABLE_TESTING)
  foreach(t preprocess ddpm context topomap camera_mount)
    catkin_add_gtest(policy_${t}_test ${UNI_NAV_POLICY_CORE_ROOT}/test/unit/policy_${t}_test.cpp)
    target_link_libraries(policy_${t}_test uni_nav_policy_core gtest_main)
  endforeach()
  # The preprocessing test runs test/policy/pillow_resize.py with /usr/bin/python3 + python3-pil (it fails without).
  set_tests_properties(_ctest_uni_nav_gtest_policy_preprocess_test PROPERTIES
                       ENVIRONMENT "UNI_NAV_SOURCE_DIR=${UNI_NAV_POLICY_CORE_ROOT}")
endif()
