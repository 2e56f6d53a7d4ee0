# The command line of every C++ tool (include()d from CMakeLists.txt after every tool is defined): README.md
# "Conventions". One parser, uni_nav::cli::Args (include/uni_nav/cli.h; cli::command() for the tools with commands),
# unit-tested by cli_test; tool_cli runs each tool but uni_eval_policy (its own loop) and each command of uni_mcap and
# uni_mcap_bench with --help (exit 0, the usage on stdout) and with usage errors of its own (exit 64, "TOOL: why" on
# stderr, no work done).
# About 120 short runs: ~15 s of CPU (the tools linked with LibTorch start slowly).
if(CATKIN_ENABLE_TESTING)
  add_test(NAME tool_cli COMMAND ${CATKIN_DEVEL_PREFIX}/env.sh /usr/bin/python3
           ${PROJECT_SOURCE_DIR}/test/check_tool_cli.py $<TARGET_FILE_DIR:uni_mcap>)
endif()
