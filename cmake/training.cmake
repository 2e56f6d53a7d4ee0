# Fine-tuning and evaluation (include()d from CMakeLists.txt, inside the catkin project, after uni_nav_policy and
# catkin_package()): docs/training.md.
#   uni_nav_eval         ROS-free, torch-free: the model-ready folder reader (traj_data.pkl through a restricted pickle
#                        reader), evaluation windows, ADE / FDE / ADE_shape / FDE_shape / heading, bootstrap intervals,
#                        paired comparisons, tables (Markdown, CSV, JSON) and plots (OpenCV)
#   uni_nav_eval_runner  predictions on evaluation windows through uni_nav::policy::Policy, and the whole evaluation
#                        (evaluation.h: options, inputs incl. recordings through uni_export, outputs)
#   uni_eval_policy      the tool (arguments only)
#   train_policy.py      fine-tuning / training (python3-torch, numpy, Pillow), its logic in scripts/uni_training/
# Expects OpenCV, yaml-cpp, nlohmann_json and catkin found by the includer.
get_filename_component(UNI_NAV_TRAINING_ROOT "${CMAKE_CURRENT_LIST_DIR}/.." ABSOLUTE)

add_library(uni_nav_eval
  ${UNI_NAV_TRAINING_ROOT}/src/eval/pickle_reader.cpp
  ${UNI_NAV_TRAINING_ROOT}/src/eval/dataset.cpp
  ${UNI_NAV_TRAINING_ROOT}/src/eval/metrics.cpp
  ${UNI_NAV_TRAINING_ROOT}/src/eval/report.cpp)
target_include_directories(uni_nav_eval PUBLIC ${UNI_NAV_TRAINING_ROOT}/include)
target_include_directories(uni_nav_eval SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
target_link_libraries(uni_nav_eval PUBLIC ${OpenCV_LIBS} PRIVATE yaml-cpp nlohmann_json::nlohmann_json)
set_target_properties(uni_nav_eval PROPERTIES POSITION_INDEPENDENT_CODE ON)

add_library(uni_nav_eval_runner ${UNI_NAV_TRAINING_ROOT}/src/eval/policy_runner.cpp
            ${UNI_NAV_TRAINING_ROOT}/src/eval/evaluation.cpp)
target_link_libraries(uni_nav_eval_runner PUBLIC uni_nav_eval uni_nav_policy PRIVATE nlohmann_json::nlohmann_json)
set_target_properties(uni_nav_eval_runner PROPERTIES POSITION_INDEPENDENT_CODE ON)

add_executable(uni_eval_policy ${UNI_NAV_TRAINING_ROOT}/src/tools/uni_eval_policy.cpp)
target_link_libraries(uni_eval_policy uni_nav_eval_runner uni_nav_core)
install(TARGETS uni_eval_policy RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
install(TARGETS uni_nav_eval uni_nav_eval_runner
  ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION})

# train_policy.py imports uni_training/ from its own folder (the devel-space relay runs the source file) and
# policy_models.py / export_policy.py beside it (installed by CMakeLists.txt).
catkin_install_python(PROGRAMS ${UNI_NAV_TRAINING_ROOT}/scripts/train_policy.py
                      DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
install(DIRECTORY ${UNI_NAV_TRAINING_ROOT}/scripts/uni_training DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION}
        PATTERN "__pycache__" EXCLUDE)

if(CATKIN_ENABLE_TESTING)
  # Metrics against hand-computed windows; the pickle reader against pickles written by /usr/bin/python3 + numpy.
  foreach(t eval_metrics eval_dataset)
    catkin_add_gtest(${t}_test ${UNI_NAV_TRAINING_ROOT}/test/unit/${t}_test.cpp)
    target_link_libraries(${t}_test uni_nav_eval gtest_main)
  endforeach()
  # The evaluation library of uni_eval_policy: options, the recordings' export command, baselines on known poses,
  # outputs, refusals (no model: torch is linked but not run).
  catkin_add_gtest(eval_evaluation_test ${UNI_NAV_TRAINING_ROOT}/test/unit/eval_evaluation_test.cpp)
  target_link_libraries(eval_evaluation_test uni_nav_eval_runner nlohmann_json::nlohmann_json gtest_main)
  set_tests_properties(_ctest_uni_nav_gtest_eval_dataset_test PROPERTIES
                       ENVIRONMENT "UNI_NAV_SOURCE_DIR=${UNI_NAV_TRAINING_ROOT}")
  # The sampler and the objectives against the reference formulas (numpy, fixed batches; no training).
  add_test(NAME training_objectives COMMAND /usr/bin/python3
           ${UNI_NAV_TRAINING_ROOT}/test/training/check_objectives.py ${CMAKE_BINARY_DIR}/training_objectives_test)
  # Smoke training: 2 epochs of GNM and of NoMaD on a tiny folder, resume == uninterrupted, export_policy.py, and
  # uni_eval_policy (the C++ loader policy_node uses) on the exported files. Torch on both cores: PROCESSORS 2.
  add_test(NAME training_smoke COMMAND ${CATKIN_DEVEL_PREFIX}/env.sh /usr/bin/python3
           ${UNI_NAV_TRAINING_ROOT}/test/training/check_training_smoke.py $<TARGET_FILE:uni_eval_policy>
           ${CMAKE_BINARY_DIR}/training_smoke_test)
  set_tests_properties(training_smoke PROPERTIES PROCESSORS 2 TIMEOUT 900)
  # uni_eval_policy on folders with known positions: the baselines' metrics against values computed in the test,
  # identical windows for every model, outputs, bad input and usage exit codes.
  add_test(NAME uni_eval_policy COMMAND ${CATKIN_DEVEL_PREFIX}/env.sh /usr/bin/python3
           ${UNI_NAV_TRAINING_ROOT}/test/training/check_uni_eval_policy.py $<TARGET_FILE:uni_eval_policy>
           ${UNI_NAV_MODELS_DIR} ${CMAKE_BINARY_DIR}/uni_eval_policy_test)
  set_tests_properties(uni_eval_policy PROPERTIES PROCESSORS 2 TIMEOUT 600)
  # uni_eval_policy --recording: two uni_synth recordings through uni_recover (vio), evaluated from the folder
  # uni_export writes and from the recordings themselves: identical windows, predictions, tables, plots, metrics.
  # About 30 s.
  add_test(NAME uni_eval_policy_recordings COMMAND ${CATKIN_DEVEL_PREFIX}/env.sh /usr/bin/python3
           ${UNI_NAV_TRAINING_ROOT}/test/training/check_eval_recordings.py $<TARGET_FILE:uni_eval_policy>
           $<TARGET_FILE_DIR:uni_eval_policy> ${UNI_NAV_MODELS_DIR} ${CMAKE_BINARY_DIR}/uni_eval_policy_recordings_test)
  set_tests_properties(uni_eval_policy_recordings PROPERTIES PROCESSORS 2 TIMEOUT 600)
endif()
