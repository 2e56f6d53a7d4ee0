# Closed-loop simulation (include()d from CMakeLists.txt, inside the catkin project, after the libraries, nodes and the
# sample recording are defined): docs/closed-loop-simulation.md.
#   uni_nav_synth  + view (the street from any pose, the recordings' pixels), street_terrain (the street as the ground
#                    of a simulated chair: surface height, staircases, obstacles), view_job (uni_sim_view's work:
#                    the view from a base on the street to an image file, the render benchmark)
#   uni_nav_phone  + sim_phone (the simulated phone's clock and reconnecting client; uni_phone_sim uses it too)
#   uni_nav_policy_core + overlay (policy_node's camera overlay with the waypoints)
#   sim_camera_node  renders the chair's camera view and streams it over the phone protocol
#   uni_sim_view     the street from a pose: goal images, a look, the render benchmark
#   uni_sim_trials   scenarios (config/scenarios/*.yaml) -> trials (sim_trial.launch) -> trial bags -> Table VI
# Build-time assets (no downloads): a small rollator recording of street seed 1 (uni_synth, 0.40 m, 320x180 at 4 Hz,
# a few seconds) and the scenarios' goals made from it (topological maps, uni_topomap) or rendered (goal images).
get_filename_component(UNI_NAV_SIM_ROOT "${CMAKE_CURRENT_LIST_DIR}/.." ABSOLUTE)

target_sources(uni_nav_synth PRIVATE ${UNI_NAV_SIM_ROOT}/src/synth/view.cpp ${UNI_NAV_SIM_ROOT}/src/synth/street_terrain.cpp
               ${UNI_NAV_SIM_ROOT}/src/synth/view_job.cpp)
target_link_libraries(uni_nav_synth PUBLIC uni_nav_core)
set_target_properties(uni_nav_core PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_sources(uni_nav_phone PRIVATE ${UNI_NAV_SIM_ROOT}/src/phone/sim_phone.cpp)
target_sources(uni_nav_policy_core PRIVATE ${UNI_NAV_SIM_ROOT}/src/policy/overlay.cpp)

target_sources(sim_chair_node PRIVATE ${UNI_NAV_SIM_ROOT}/src/nodes/sim_street.cpp)
target_link_libraries(sim_chair_node uni_nav_synth)
uni_nav_node(sim_camera_node)
target_link_libraries(sim_camera_node uni_nav_synth uni_nav_phone)
target_link_libraries(chair_monitor_node uni_nav_core)

add_executable(uni_sim_view ${UNI_NAV_SIM_ROOT}/src/tools/uni_sim_view.cpp)
target_link_libraries(uni_sim_view uni_nav_synth uni_nav_core)
install(TARGETS uni_sim_view RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
catkin_install_python(PROGRAMS ${UNI_NAV_SIM_ROOT}/scripts/uni_sim_trials ${UNI_NAV_SIM_ROOT}/scripts/sim_trial_supervisor.py
                      ${UNI_NAV_SIM_ROOT}/scripts/scripted_waypoints.py
                      DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
install(FILES ${UNI_NAV_SIM_ROOT}/scripts/sim_scenarios.py DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})

# The rollator recording of street seed 1 the scenarios' topological maps are made from (the camera-height change of
# the paper: the map is seen from 0.40 m, the chair's camera is at 0.80 m) and the prepared goals.
set(UNI_NAV_SCENARIOS_DIR ${CATKIN_DEVEL_PREFIX}/${CATKIN_PACKAGE_SHARE_DESTINATION}/scenarios)
set(UNI_NAV_SIM_ROLLATOR ${UNI_NAV_SCENARIOS_DIR}/rollator_seed1.mcap)
add_custom_command(OUTPUT ${UNI_NAV_SIM_ROLLATOR}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${UNI_NAV_SCENARIOS_DIR}
  COMMAND $<TARGET_FILE:uni_synth> --out ${UNI_NAV_SIM_ROLLATOR} --seed 1 --duration 60 --camera-height 0.40
          --width 320 --height 180 --fps 4 --render-scale 1 --quiet
  DEPENDS uni_synth
  COMMENT "uni_synth: the scenarios' rollator recording ${UNI_NAV_SIM_ROLLATOR}")
file(GLOB UNI_NAV_SCENARIO_FILES ${UNI_NAV_SIM_ROOT}/config/scenarios/*.yaml)
add_custom_command(OUTPUT ${UNI_NAV_SCENARIOS_DIR}/prepared.yaml
  COMMAND /usr/bin/python3 ${UNI_NAV_SIM_ROOT}/scripts/uni_sim_trials --prepare-only --quiet
          --scenarios-dir ${UNI_NAV_SIM_ROOT}/config/scenarios --goals-dir ${UNI_NAV_SCENARIOS_DIR}
          --rollator ${UNI_NAV_SIM_ROLLATOR} --bin-dir $<TARGET_FILE_DIR:uni_sim_view>
  DEPENDS uni_sim_view uni_topomap ${UNI_NAV_SIM_ROLLATOR} ${UNI_NAV_SCENARIO_FILES}
          ${UNI_NAV_SIM_ROOT}/scripts/uni_sim_trials ${UNI_NAV_SIM_ROOT}/scripts/sim_scenarios.py
  COMMENT "uni_sim_trials --prepare-only: the scenarios' goals in ${UNI_NAV_SCENARIOS_DIR}")
add_custom_target(sim_scenarios ALL DEPENDS ${UNI_NAV_SCENARIOS_DIR}/prepared.yaml)
install(DIRECTORY ${UNI_NAV_SCENARIOS_DIR} DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})

if(CATKIN_ENABLE_TESTING)
  find_package(rostest REQUIRED)
  # The street as terrain: the chair's traversability on the real street (stop before the curb, over it, down a curb
  # cut, onto a staircase); the view from a pose against uni_synth's recording (same pixels) and the camera following
  # the chair; the policy overlay's pixels.
  catkin_add_gtest(sim_terrain_test ${UNI_NAV_SIM_ROOT}/test/unit/sim_terrain_test.cpp)
  target_link_libraries(sim_terrain_test uni_nav_synth uni_nav_core gtest_main)
  catkin_add_gtest(sim_view_test ${UNI_NAV_SIM_ROOT}/test/unit/sim_view_test.cpp)
  target_link_libraries(sim_view_test uni_nav_synth uni_nav_recording uni_nav_mcap gtest_main)
  catkin_add_gtest(policy_overlay_test ${UNI_NAV_SIM_ROOT}/test/unit/policy_overlay_test.cpp)
  target_link_libraries(policy_overlay_test uni_nav_policy_core gtest_main)
  # Trials with a scripted waypoint source through the real chain (sim camera, receiver, controller, mux, sim chair,
  # record_trial, uni_trial_report): stop before the curb = success, over it = failure at the curb, a curb-cut traversal
  # completes. No torch; about a minute of light CPU.
  add_test(NAME sim_trials_scripted COMMAND ${CATKIN_DEVEL_PREFIX}/env.sh /usr/bin/python3
           ${UNI_NAV_SIM_ROOT}/test/sim/check_sim_trials.py ${CMAKE_BINARY_DIR}/sim_trials_test)
  set_tests_properties(sim_trials_scripted PROPERTIES TIMEOUT 400
                       ENVIRONMENT "UNI_NAV_SCENARIOS=${UNI_NAV_SCENARIOS_DIR}")
  # One scenario through the whole chain with the random ViNT, failure injection, ending with a trial report.
  if(UNI_NAV_RANDOM_MODELS)
    add_rostest(test/sim/sim_closed_loop.test DEPENDENCIES sim_camera_node sim_chair_node
                policy_node phone_receiver_node waypoint_controller_node deadman_mux_node chair_monitor_node
                random_models sim_scenarios)
    set_tests_properties(_ctest_uni_nav_rostest_test_sim_sim_closed_loop.test PROPERTIES PROCESSORS 2
                         ENVIRONMENT "UNI_NAV_MODELS=${UNI_NAV_MODELS_DIR};UNI_NAV_SCENARIOS=${UNI_NAV_SCENARIOS_DIR}")
  endif()
endif()
