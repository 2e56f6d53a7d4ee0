# Privacy processing and the protocol audit of recordings (issue 16; include()d from CMakeLists.txt, inside the catkin
# project, after uni_nav_recording, uni_nav_phone, uni_nav_synth and Torch are defined / found):
#   uni_nav_privacy  ROS-free anonymizer core: JPEG facts and re-encoding at the source's quantisation
#                    (jpeg_quality.h), detectors (OpenCV cascades; EgoBlur TorchScript in src/privacy/egoblur.cpp, the
#                    only file with torch headers), temporal box consolidation and blur (detect.h), the MCAP pipeline
#                    (anonymize.h)
#   uni_anonymize    the tool (docs/anonymization.md)
#   uni_nav_audit    ROS-free protocol audit: stair and curb candidates from IMU, height and depth (audit.h)
#   uni_audit        the tool (docs/protocol-audit.md)
get_filename_component(UNI_NAV_PRIVACY_ROOT "${CMAKE_CURRENT_LIST_DIR}/.." ABSOLUTE)

add_library(uni_nav_privacy ${UNI_NAV_PRIVACY_ROOT}/src/privacy/jpeg_quality.cpp
            ${UNI_NAV_PRIVACY_ROOT}/src/privacy/detect.cpp ${UNI_NAV_PRIVACY_ROOT}/src/privacy/egoblur.cpp
            ${UNI_NAV_PRIVACY_ROOT}/src/privacy/anonymize.cpp)
target_include_directories(uni_nav_privacy PUBLIC ${UNI_NAV_PRIVACY_ROOT}/include ${OpenCV_INCLUDE_DIRS})
# opencv_objdetect (CascadeClassifier): named as a target, so that the includer's OpenCV_LIBS stays as it is.
target_link_libraries(uni_nav_privacy PUBLIC uni_nav_recording uni_nav_mcap nlohmann_json::nlohmann_json
                      opencv_core opencv_imgproc opencv_imgcodecs opencv_objdetect
                      PRIVATE uni_nav_phone JPEG::JPEG ${TORCH_LIBRARIES})
set_target_properties(uni_nav_privacy PROPERTIES POSITION_INDEPENDENT_CODE ON)

add_executable(uni_anonymize ${UNI_NAV_PRIVACY_ROOT}/src/tools/uni_anonymize.cpp)
target_link_libraries(uni_anonymize uni_nav_privacy uni_nav_core)

add_library(uni_nav_audit ${UNI_NAV_PRIVACY_ROOT}/src/audit/audit.cpp ${UNI_NAV_PRIVACY_ROOT}/src/audit/signals.cpp)
target_include_directories(uni_nav_audit PUBLIC ${UNI_NAV_PRIVACY_ROOT}/include ${EIGEN3_INCLUDE_DIRS}
                           ${OpenCV_INCLUDE_DIRS})
target_link_libraries(uni_nav_audit PUBLIC uni_nav_recording uni_nav_mcap nlohmann_json::nlohmann_json
                      PRIVATE uni_nav_phone opencv_core opencv_imgproc opencv_imgcodecs)
set_target_properties(uni_nav_audit PROPERTIES POSITION_INDEPENDENT_CODE ON)

add_executable(uni_audit ${UNI_NAV_PRIVACY_ROOT}/src/tools/uni_audit.cpp)
target_link_libraries(uni_audit uni_nav_audit uni_nav_core)

install(TARGETS uni_anonymize uni_audit RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
install(TARGETS uni_nav_privacy uni_nav_audit
  ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION})

if(CATKIN_ENABLE_TESTING)
  # A real photograph with a face: scikit-image's astronaut (Debian python3-skimage, scripts/setup.sh --tests).
  set(UNI_NAV_FACE_PHOTO /usr/lib/python3/dist-packages/skimage/data/astronaut.png)
  # TorchScript modules of the released EgoBlur models' signature (python3-torch), for the EgoBlur path.
  set(UNI_NAV_EGOBLUR_TEST_MODELS ${CMAKE_BINARY_DIR}/egoblur_test_models)
  add_test(NAME egoblur_test_models_generate COMMAND /usr/bin/python3
           ${UNI_NAV_PRIVACY_ROOT}/test/privacy/make_egoblur_test_models.py ${UNI_NAV_EGOBLUR_TEST_MODELS})
  set_tests_properties(egoblur_test_models_generate PROPERTIES FIXTURES_SETUP egoblur_test_models)
  catkin_add_gtest(privacy_test ${UNI_NAV_PRIVACY_ROOT}/test/unit/privacy_test.cpp)
  target_link_libraries(privacy_test uni_nav_privacy uni_nav_synth uni_nav_phone gtest_main)
  set_tests_properties(_ctest_uni_nav_gtest_privacy_test PROPERTIES FIXTURES_REQUIRED egoblur_test_models TIMEOUT 600
                       ENVIRONMENT "UNI_NAV_FACE_PHOTO=${UNI_NAV_FACE_PHOTO};UNI_NAV_EGOBLUR_TEST_MODELS=${UNI_NAV_EGOBLUR_TEST_MODELS}")
  # The tool end to end: the cascade path on the photograph in a recording, other channels compared with @mcap/core
  # (test/mcap/js/read_mcap.mjs), the EgoBlur path with TorchScript modules of the released models' signature built
  # here with python3-torch, the contact sheet, errors and usage.
  add_test(NAME uni_anonymize COMMAND /usr/bin/python3 ${UNI_NAV_PRIVACY_ROOT}/test/check_uni_anonymize.py
           $<TARGET_FILE:uni_anonymize> $<TARGET_FILE:uni_synth> ${UNI_NAV_PRIVACY_ROOT}/test/mcap/js ${UNI_NAV_EGOBLUR_TEST_MODELS}
           ${CMAKE_BINARY_DIR}/uni_anonymize_test)
  set_tests_properties(uni_anonymize PROPERTIES TIMEOUT 600 FIXTURES_REQUIRED egoblur_test_models)
  catkin_add_gtest(audit_test ${UNI_NAV_PRIVACY_ROOT}/test/unit/audit_test.cpp)
  target_link_libraries(audit_test uni_nav_audit gtest_main)
  # Synthetic recordings with a staircase climb, a curb mount and neither (uni_synth --violation), through the tool.
  add_test(NAME uni_audit COMMAND /usr/bin/python3 ${UNI_NAV_PRIVACY_ROOT}/test/check_uni_audit.py
           $<TARGET_FILE:uni_audit> $<TARGET_FILE:uni_synth> ${CMAKE_BINARY_DIR}/uni_audit_test)
  set_tests_properties(uni_audit PROPERTIES TIMEOUT 600)
endif()
