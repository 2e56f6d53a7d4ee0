# The MCAP layout matrix (issue 17), include()d at the end of CMakeLists.txt (it uses uni_nav_gtest_with_asan):
#   mcap_matrix_generate   test/mcap/js/gen_matrix.mjs writes ${CMAKE_BINARY_DIR}/mcap_matrix: every combination of
#                          the optional layout features over small record sets (416 files) and 11 files whose summary
#                          breaks the spec or disagrees with the data section, each with a <name>.json expectation
#   mcap_matrix_test(_asan) the streaming reader, the indexed reader and validate() on every file (GoogleTest)
#   uni_mcap_matrix        every uni_mcap command on every file, and mcap_to_bag's exit status on files with
#                          undeliverable messages (test/check_mcap_matrix.py)
# About 1 s to generate, a few seconds of C++ checks, ~4000 short uni_mcap runs (under a minute on an idle machine).
if(CATKIN_ENABLE_TESTING)
  set(UNI_NAV_MCAP_MATRIX ${CMAKE_BINARY_DIR}/mcap_matrix)
  add_test(NAME mcap_matrix_generate
           COMMAND node ${PROJECT_SOURCE_DIR}/test/mcap/js/gen_matrix.mjs ${UNI_NAV_MCAP_MATRIX})
  set_tests_properties(mcap_matrix_generate PROPERTIES FIXTURES_SETUP mcap_matrix)
  uni_nav_gtest_with_asan(mcap_matrix uni_nav_mcap uni_nav_mcap_asan)
  foreach(target ${UNI_NAV_TEST_TARGETS})
    set_tests_properties(_ctest_uni_nav_gtest_${target} PROPERTIES FIXTURES_REQUIRED mcap_matrix
                         ENVIRONMENT "UNI_NAV_MCAP_MATRIX=${UNI_NAV_MCAP_MATRIX}")
  endforeach()
  add_test(NAME uni_mcap_matrix COMMAND ${CATKIN_DEVEL_PREFIX}/env.sh /usr/bin/python3
           ${PROJECT_SOURCE_DIR}/test/check_mcap_matrix.py $<TARGET_FILE:uni_mcap> ${UNI_NAV_MCAP_MATRIX}
           --mcap-to-bag $<TARGET_FILE:mcap_to_bag>)
  set_tests_properties(uni_mcap_matrix PROPERTIES FIXTURES_REQUIRED mcap_matrix TIMEOUT 900)
endif()
