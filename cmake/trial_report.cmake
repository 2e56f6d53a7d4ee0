# Closed-loop trial report (include()d from CMakeLists.txt, inside the catkin project, after catkin_package()):
#   uni_trial_report  the tool (Python 3): trial bags -> per-trial outcomes, the success table (the paper's
#                     Table VI), mean commanded speeds, speed plots; docs/trial-report.md
#   trial_report.py   its measuring logic (pure functions on (t, value) samples), imported from the tool's own folder:
#                     the devel-space relay execs scripts/uni_trial_report with __file__ = that source path, and the
#                     install puts trial_report.py beside the installed tool.
# Needs python3-rosbag, python3-yaml and python3-matplotlib at run time (scripts/setup.sh installs them); the test
# writes its bags with python3-rosbag. About 20 s of CPU.
get_filename_component(UNI_NAV_TRIAL_REPORT_ROOT "${CMAKE_CURRENT_LIST_DIR}/.." ABSOLUTE)

catkin_install_python(PROGRAMS ${UNI_NAV_TRIAL_REPORT_ROOT}/scripts/uni_trial_report
                      DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
install(FILES ${UNI_NAV_TRIAL_REPORT_ROOT}/scripts/trial_report.py DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})

if(CATKIN_ENABLE_TESTING)
  # Synthetic trial bags with known outcomes (test/trial_report/make_trial_bags.py) through the tool, the tool's pure
  # functions, error and usage cases.
  add_test(NAME uni_trial_report COMMAND ${CATKIN_DEVEL_PREFIX}/env.sh /usr/bin/python3
           ${UNI_NAV_TRIAL_REPORT_ROOT}/test/trial_report/check_trial_report.py
           ${CATKIN_DEVEL_PREFIX}/${CATKIN_PACKAGE_BIN_DESTINATION}/uni_trial_report ${CMAKE_BINARY_DIR}/trial_report_test)
  set_tests_properties(uni_trial_report PROPERTIES TIMEOUT 300)
endif()
