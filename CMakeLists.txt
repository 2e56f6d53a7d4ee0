cmake_minimum_required(VERSION 3.16)
project(uni_nav CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()
add_compile_options(-Wall -Wextra -Wpedantic)

# The chair-side build (docs/chair-side.md): only the motion-safety chain (messages, uni_nav_core, joystick driver,
# deadman mux, waypoint controller, chair monitor, simulated chair, their tests), without LibTorch, OpenCV, OpenSSL or
# protobuf, for the chair's own computer.
option(UNI_NAV_CHAIR_SIDE "build only the chair-side safety chain (no LibTorch, OpenCV, OpenSSL, protobuf)" OFF)
if(UNI_NAV_CHAIR_SIDE)
  include(cmake/chair_side.cmake)
  return()
endif()

set(UNI_NAV_MCAP_SOURCES
  src/mcap/status.cpp
  src/mcap/io.cpp
  src/mcap/compression.cpp
  src/mcap/wire.cpp
  src/mcap/reader.cpp
  src/mcap/writer.cpp
  src/mcap/tools.cpp
  src/mcap/value.cpp
  src/mcap/decode.cpp
  src/mcap/decode_protobuf.cpp
  src/mcap/decode_json.cpp
  src/mcap/decode_ros1.cpp
  src/mcap/typed.cpp
  src/mcap/encode.cpp
  src/mcap/foxglove_schemas.cpp)

find_package(PkgConfig REQUIRED)
pkg_check_modules(ZSTD REQUIRED IMPORTED_TARGET libzstd)
pkg_check_modules(LZ4 REQUIRED IMPORTED_TARGET liblz4)
find_package(ZLIB REQUIRED)
find_package(Protobuf REQUIRED)
find_package(nlohmann_json 3.11 REQUIRED)

# libFuzzer build of the MCAP reader and decoders only (clang): scripts/fuzz_mcap.sh.
option(UNI_NAV_FUZZ "build only the MCAP libFuzzer target (needs clang)" OFF)
if(UNI_NAV_FUZZ)
  add_library(uni_nav_mcap_fuzz STATIC ${UNI_NAV_MCAP_SOURCES})
  target_include_directories(uni_nav_mcap_fuzz PUBLIC include)
  target_compile_options(uni_nav_mcap_fuzz PRIVATE -fsanitize=fuzzer-no-link,address,undefined -g -O1)
  target_link_libraries(uni_nav_mcap_fuzz PUBLIC nlohmann_json::nlohmann_json PkgConfig::ZSTD PkgConfig::LZ4
                        ZLIB::ZLIB protobuf::libprotobuf)
  add_executable(mcap_fuzzer test/fuzz/mcap_fuzzer.cpp)
  target_compile_options(mcap_fuzzer PRIVATE -fsanitize=fuzzer,address,undefined -g -O1)
  target_link_options(mcap_fuzzer PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_libraries(mcap_fuzzer uni_nav_mcap_fuzz)
  # The phone frame parser and session (scripts/fuzz_mcap.sh --phone).
  find_package(OpenSSL REQUIRED)
  find_package(JPEG REQUIRED)
  find_package(Threads REQUIRED)
  add_library(uni_nav_phone_fuzz STATIC src/phone/status.cpp src/phone/protocol.cpp src/phone/clock_sync.cpp
              src/phone/jpeg.cpp)
  target_include_directories(uni_nav_phone_fuzz PUBLIC include)
  target_compile_options(uni_nav_phone_fuzz PRIVATE -fsanitize=fuzzer-no-link,address,undefined -g -O1)
  target_link_libraries(uni_nav_phone_fuzz PUBLIC OpenSSL::Crypto JPEG::JPEG Threads::Threads)
  add_executable(phone_fuzzer test/fuzz/phone_fuzzer.cpp)
  target_compile_options(phone_fuzzer PRIVATE -fsanitize=fuzzer,address,undefined -g -O1)
  target_link_options(phone_fuzzer PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_libraries(phone_fuzzer uni_nav_phone_fuzz)
  include(cmake/phone_web.cmake)  # websocket_fuzzer (scripts/fuzz_mcap.sh --websocket)
  return()
endif()

find_package(catkin REQUIRED COMPONENTS
  roscpp std_msgs geometry_msgs sensor_msgs nav_msgs diagnostic_msgs diagnostic_updater tf2 tf2_ros tf2_msgs
  tf2_geometry_msgs rosbag topic_tools std_srvs rosgraph_msgs visualization_msgs message_generation)
find_package(Eigen3 REQUIRED)
find_package(Threads REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs videoio)
find_package(OpenSSL REQUIRED)
find_package(JPEG REQUIRED)
# LibTorch (Debian libtorch-dev) for the policies; only src/policy/model.cpp and its tests include torch headers.
find_package(Torch REQUIRED)

include(cmake/messages.cmake)

# UNI_NAV_SAMPLE_RECORDING for shells that source devel/setup.bash (or the install space's).
catkin_add_env_hooks(50.uni_nav SHELLS sh DIRECTORY ${PROJECT_SOURCE_DIR}/scripts/env-hooks)
catkin_package(
  INCLUDE_DIRS include
  LIBRARIES uni_nav_core uni_nav_ros_base uni_nav_mcap uni_nav_recording uni_nav_synth uni_nav_phone uni_nav_ros
            uni_nav_policy_core uni_nav_policy uni_nav_topomap uni_nav_privacy uni_nav_audit uni_nav_trajectory_io
            uni_nav_bag uni_nav_topomap_maker uni_nav_predict uni_nav_eval
            uni_nav_eval_runner uni_nav_trajectory
            uni_nav_trajectory_synth
  CATKIN_DEPENDS roscpp std_msgs geometry_msgs sensor_msgs nav_msgs diagnostic_msgs tf2_msgs visualization_msgs
                 topic_tools message_runtime
  DEPENDS EIGEN3)

# --- The motion-safety chain: the ROS-free core (uni_nav_core), the chair's nodes and their tests. ----------------
include(cmake/safety_chain.cmake)

# --- MCAP library (ROS-free): reader, writer, recovery, message decoding. -----------------------------------------
add_library(uni_nav_mcap ${UNI_NAV_MCAP_SOURCES})
target_include_directories(uni_nav_mcap PUBLIC include)
target_link_libraries(uni_nav_mcap PUBLIC nlohmann_json::nlohmann_json
                      PRIVATE PkgConfig::ZSTD PkgConfig::LZ4 ZLIB::ZLIB protobuf::libprotobuf)
set_target_properties(uni_nav_mcap PROPERTIES POSITION_INDEPENDENT_CODE ON)

# Phone recordings: profile (topics/schemas -> streams) and a reader of typed, REP-103 samples (ROS-free).
add_library(uni_nav_recording src/recording/profile.cpp src/recording/reader.cpp)
target_include_directories(uni_nav_recording PUBLIC include)
target_link_libraries(uni_nav_recording PUBLIC uni_nav_mcap PRIVATE yaml-cpp)
set_target_properties(uni_nav_recording PROPERTIES POSITION_INDEPENDENT_CODE ON)

# Synthetic phone recordings with exact ground truth (ROS-free): docs/synthetic-recordings.md.
add_library(uni_nav_synth src/synth/random.cpp src/synth/scene.cpp src/synth/render.cpp src/synth/route.cpp
            src/synth/sensors.cpp src/synth/recording.cpp)
target_include_directories(uni_nav_synth PUBLIC include ${EIGEN3_INCLUDE_DIRS} ${OpenCV_INCLUDE_DIRS})
target_link_libraries(uni_nav_synth PUBLIC uni_nav_mcap ${OpenCV_LIBS})
set_target_properties(uni_nav_synth PROPERTIES POSITION_INDEPENDENT_CODE ON)
add_executable(uni_synth src/tools/uni_synth.cpp)
target_link_libraries(uni_synth uni_nav_synth uni_nav_core)
install(TARGETS uni_synth RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})

# The sample recording (60 s, seed 1, with audio and pedestrians), made at build time: the default of
# inspect_recording.launch and the input of the recording tests. UNI_NAV_SAMPLE_RECORDING (catkin env hook) names it.
option(UNI_NAV_SAMPLE_RECORDING "generate the 60 s sample recording at build time (about a minute)" ON)
set(UNI_NAV_RECORDINGS_DIR ${CATKIN_DEVEL_PREFIX}/${CATKIN_PACKAGE_SHARE_DESTINATION}/recordings)
set(UNI_NAV_SAMPLE ${UNI_NAV_RECORDINGS_DIR}/sample.mcap)
if(UNI_NAV_SAMPLE_RECORDING)
  add_custom_command(OUTPUT ${UNI_NAV_SAMPLE} ${UNI_NAV_RECORDINGS_DIR}/sample.tum
    COMMAND ${CMAKE_COMMAND} -E make_directory ${UNI_NAV_RECORDINGS_DIR}
    COMMAND $<TARGET_FILE:uni_synth> --out ${UNI_NAV_SAMPLE} --seed 1 --duration 60 --audio --pedestrians --quiet
    DEPENDS uni_synth
    COMMENT "uni_synth: the 60 s sample recording ${UNI_NAV_SAMPLE}")
  add_custom_target(sample_recording ALL DEPENDS ${UNI_NAV_SAMPLE})
  install(FILES ${UNI_NAV_SAMPLE} ${UNI_NAV_RECORDINGS_DIR}/sample.tum
          DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION}/recordings)
endif()

# Phone RGB stream (ROS-free): protocol, authentication, clock sync, server/client, JPEG: docs/phone-protocol.md.
include(cmake/phone_web.cmake)  # the phone's browser page, WebSocket + TLS transport: UNI_NAV_PHONE_WEB_SOURCES
set(UNI_NAV_PHONE_SOURCES src/phone/status.cpp src/phone/protocol.cpp src/phone/clock_sync.cpp src/phone/jpeg.cpp
    src/phone/server.cpp src/phone/client.cpp src/phone/camera_model.cpp ${UNI_NAV_PHONE_WEB_SOURCES})
add_library(uni_nav_phone ${UNI_NAV_PHONE_SOURCES})
target_include_directories(uni_nav_phone PUBLIC include)
target_link_libraries(uni_nav_phone PUBLIC Threads::Threads PRIVATE OpenSSL::SSL OpenSSL::Crypto JPEG::JPEG yaml-cpp)
set_target_properties(uni_nav_phone PROPERTIES POSITION_INDEPENDENT_CODE ON)
add_executable(uni_phone_sim src/tools/uni_phone_sim.cpp)
target_link_libraries(uni_phone_sim uni_nav_phone uni_nav_recording uni_nav_core)
install(TARGETS uni_phone_sim RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})

# Navigation policies (GNM / ViNT / NoMaD): torch-free preprocessing, DDPM, context and topological-map logic
# (uni_nav_policy_core), and the LibTorch runtime + step engine (uni_nav_policy). docs/policy-export.md.
include(cmake/policy_core.cmake)
add_library(uni_nav_policy src/policy/model.cpp src/policy/policy.cpp src/policy/topomap_io.cpp
            src/policy/node_options.cpp src/policy/runner.cpp)
target_include_directories(uni_nav_policy PUBLIC include ${OpenCV_INCLUDE_DIRS})
target_link_libraries(uni_nav_policy PUBLIC uni_nav_policy_core ${OpenCV_LIBS}
                      PRIVATE ${TORCH_LIBRARIES} nlohmann_json::nlohmann_json ${CMAKE_DL_LIBS})
set_target_properties(uni_nav_policy PROPERTIES POSITION_INDEPENDENT_CODE ON)
add_executable(uni_policy_bench src/tools/uni_policy_bench.cpp)
target_link_libraries(uni_policy_bench uni_nav_policy uni_nav_core)
catkin_install_python(PROGRAMS scripts/export_policy.py DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
install(FILES scripts/policy_models.py scripts/uni_nav_params.py scripts/uni_nav_stats.py
        DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
# Random-initialised models of the three real architectures (export_policy.py --random-init), made at build time for
# the demo and the tests: devel/share/uni_nav/models/{gnm,vint,nomad}_random.pt. Never committed.
option(UNI_NAV_RANDOM_MODELS "export random-initialised GNM/ViNT/NoMaD models at build time (about a minute)" ON)
set(UNI_NAV_MODELS_DIR ${CATKIN_DEVEL_PREFIX}/${CATKIN_PACKAGE_SHARE_DESTINATION}/models)
if(UNI_NAV_RANDOM_MODELS)
  set(UNI_NAV_RANDOM_MODEL_FILES "")
  foreach(m gnm vint nomad)
    add_custom_command(OUTPUT ${UNI_NAV_MODELS_DIR}/${m}_random.pt
      COMMAND ${CMAKE_COMMAND} -E make_directory ${UNI_NAV_MODELS_DIR}
      COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/scripts/export_policy.py --model-type ${m} --random-init --seed 1 --calibrate-bn
              --out ${UNI_NAV_MODELS_DIR}/${m}_random.pt
      DEPENDS ${PROJECT_SOURCE_DIR}/scripts/export_policy.py ${PROJECT_SOURCE_DIR}/scripts/policy_models.py
      COMMENT "export_policy.py: random-initialised ${m} -> ${UNI_NAV_MODELS_DIR}/${m}_random.pt")
    list(APPEND UNI_NAV_RANDOM_MODEL_FILES ${UNI_NAV_MODELS_DIR}/${m}_random.pt)
  endforeach()
  add_custom_target(random_models ALL DEPENDS ${UNI_NAV_RANDOM_MODEL_FILES})
  install(FILES ${UNI_NAV_RANDOM_MODEL_FILES} DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION}/models)
endif()

add_executable(uni_mcap src/tools/uni_mcap.cpp)
target_link_libraries(uni_mcap uni_nav_mcap uni_nav_core)
install(TARGETS uni_mcap RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})

add_executable(uni_mcap_bench src/tools/uni_mcap_bench.cpp)
target_link_libraries(uni_mcap_bench uni_nav_mcap uni_nav_core PkgConfig::ZSTD)

# --- Thin ROS adapters (the laptop side; uni_nav_ros_base and the chair's nodes: cmake/safety_chain.cmake). ----------
add_library(uni_nav_ros src/ros/mcap_conversion.cpp src/ros/image_conversion.cpp src/ros/recording_conversion.cpp
            src/ros/frame_source.cpp)
target_include_directories(uni_nav_ros PUBLIC include ${catkin_INCLUDE_DIRS} ${OpenCV_INCLUDE_DIRS})
target_link_libraries(uni_nav_ros uni_nav_ros_base uni_nav_core uni_nav_mcap uni_nav_recording ${catkin_LIBRARIES}
                      ${OpenCV_LIBS})
add_dependencies(uni_nav_ros ${PROJECT_NAME}_generate_messages_cpp)

uni_nav_node(mcap_replay_node)
target_link_libraries(mcap_replay_node uni_nav_ros)
uni_nav_node(phone_receiver_node)
target_link_libraries(phone_receiver_node uni_nav_ros uni_nav_phone ${OpenCV_LIBS})
uni_nav_node(policy_node)
target_link_libraries(policy_node uni_nav_ros uni_nav_policy ${OpenCV_LIBS})

# uni_predict and its library uni_nav_predict; the policy runner's tests and the live/offline equality rostest.
include(cmake/predict.cmake)
install(TARGETS uni_policy_bench RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})

# uni_topomap: topological maps (numbered goal images + topomap.yaml) from a bag or a recording.
include(cmake/topomap.cmake)
include(cmake/trial_report.cmake)
include(cmake/trajectory.cmake)
include(cmake/privacy.cmake)
include(cmake/training_data.cmake)  # mcap_to_bag, training bags, uni_export, uni_dataset_report
# Fine-tuning (train_policy.py) and offline evaluation (uni_eval_policy): docs/training.md.
include(cmake/training.cmake)
include(cmake/corpus.cmake)  # uni_corpus: a corpus through the tools, resumable, -j or Slurm
# The demo's topological map: a node every 2 m of the sample recording (23 nodes, 320x180), made at build time.
# UNI_NAV_SAMPLE_TOPOMAP (catkin env hook) names it.
if(UNI_NAV_SAMPLE_RECORDING)
  set(UNI_NAV_SAMPLE_TOPOMAP ${UNI_NAV_RECORDINGS_DIR}/sample_topomap)
  add_custom_command(OUTPUT ${UNI_NAV_SAMPLE_TOPOMAP}/topomap.yaml
    COMMAND $<TARGET_FILE:uni_topomap> ${UNI_NAV_SAMPLE} --spacing-m 2.0 --max-width 320 --out ${UNI_NAV_SAMPLE_TOPOMAP}
            --force --quiet
    DEPENDS uni_topomap ${UNI_NAV_SAMPLE}
    COMMENT "uni_topomap: the demo's topological map ${UNI_NAV_SAMPLE_TOPOMAP}")
  add_custom_target(sample_topomap ALL DEPENDS ${UNI_NAV_SAMPLE_TOPOMAP}/topomap.yaml)
  # Without this, make runs the sample's uni_synth command in both targets at once (two writers of one file).
  add_dependencies(sample_topomap sample_recording)
  install(DIRECTORY ${UNI_NAV_SAMPLE_TOPOMAP} DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION}/recordings)
endif()
# Closed-loop simulation: the street as terrain, sim_camera_node, scenarios (docs/closed-loop-simulation.md).
include(cmake/sim.cmake)

install(TARGETS uni_nav_mcap uni_nav_recording uni_nav_synth uni_nav_phone uni_nav_ros uni_nav_policy_core
        uni_nav_policy
  ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION})
install(DIRECTORY include/uni_nav/ DESTINATION ${CATKIN_PACKAGE_INCLUDE_DESTINATION})
install(DIRECTORY launch config urdf rviz DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})
catkin_install_python(PROGRAMS scripts/make_scenario_bags.py scripts/camera_mount.py scripts/scripted_joystick.py
                      scripts/chain_viz.py
                      DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})

# --- Tests. ----------------------------------------------------------------------------------------------------------
if(CATKIN_ENABLE_TESTING)
  find_package(rostest REQUIRED)
  # config_defaults_test (cmake/safety_chain.cmake) checks config/policy.yaml too in this build.
  target_compile_definitions(config_defaults_test PRIVATE UNI_NAV_CONFIG_TEST_POLICY)
  target_link_libraries(config_defaults_test uni_nav_policy)
  # MCAP: unit tests, tests against fixtures written by @mcap/core (test/mcap/js, installed by
  # scripts/setup.sh --tests; generated by the first test below), and the same tests under ASan/UBSan.
  set(UNI_NAV_MCAP_JS ${PROJECT_SOURCE_DIR}/test/mcap/js)
  set(UNI_NAV_MCAP_FIXTURES ${CMAKE_BINARY_DIR}/mcap_fixtures)
  add_test(NAME mcap_fixtures_generate COMMAND node ${UNI_NAV_MCAP_JS}/gen_fixtures.mjs ${UNI_NAV_MCAP_FIXTURES})
  set_tests_properties(mcap_fixtures_generate PROPERTIES FIXTURES_SETUP mcap_fixtures)
  option(UNI_NAV_SANITIZER_TESTS "build and run the MCAP tests under ASan/UBSan too" ON)
  set(UNI_NAV_SAN_FLAGS -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer -O1 -g)
  if(UNI_NAV_SANITIZER_TESTS)
    add_library(uni_nav_mcap_asan STATIC EXCLUDE_FROM_ALL ${UNI_NAV_MCAP_SOURCES})
    target_include_directories(uni_nav_mcap_asan PUBLIC include)
    target_compile_options(uni_nav_mcap_asan PRIVATE ${UNI_NAV_SAN_FLAGS})
    target_link_libraries(uni_nav_mcap_asan PUBLIC nlohmann_json::nlohmann_json PkgConfig::ZSTD PkgConfig::LZ4
                          ZLIB::ZLIB protobuf::libprotobuf)
  endif()
  set(UNI_NAV_MCAP_TEST_ENV "UNI_NAV_MCAP_FIXTURES=${UNI_NAV_MCAP_FIXTURES};UNI_NAV_MCAP_JS=${UNI_NAV_MCAP_JS}")
  # test/unit/<t>_test.cpp linked with `lib`, and (UNI_NAV_SANITIZER_TESTS) again as <t>_test_asan with `asan_lib`
  # under ASan/UBSan; further arguments are linked to both. Sets UNI_NAV_TEST_TARGETS to the targets made.
  function(uni_nav_gtest_with_asan t lib asan_lib)
    set(variants "${t}_test|${lib}")
    if(UNI_NAV_SANITIZER_TESTS)
      list(APPEND variants "${t}_test_asan|${asan_lib}")
    endif()
    set(made "")
    foreach(v ${variants})
      string(REPLACE "|" ";" parts "${v}")
      list(GET parts 0 target)
      list(GET parts 1 with)
      catkin_add_gtest(${target} test/unit/${t}_test.cpp)
      target_link_libraries(${target} ${with} ${ARGN} gtest_main)
      if(with STREQUAL asan_lib)
        target_compile_options(${target} PRIVATE ${UNI_NAV_SAN_FLAGS})
        target_link_options(${target} PRIVATE -fsanitize=address,undefined)
      endif()
      list(APPEND made ${target})
    endforeach()
    set(UNI_NAV_TEST_TARGETS ${made} PARENT_SCOPE)
  endfunction()
  foreach(t mcap_io mcap_decode mcap_fixtures mcap_encode)
    uni_nav_gtest_with_asan(${t} uni_nav_mcap uni_nav_mcap_asan protobuf::libprotobuf)
    if(t STREQUAL "mcap_fixtures")
      foreach(target ${UNI_NAV_TEST_TARGETS})
        set_tests_properties(_ctest_uni_nav_gtest_${target} PROPERTIES FIXTURES_REQUIRED mcap_fixtures
                             ENVIRONMENT "${UNI_NAV_MCAP_TEST_ENV}")
      endforeach()
    endif()
  endforeach()

  catkin_add_gtest(recording_test test/unit/recording_test.cpp)
  target_link_libraries(recording_test uni_nav_recording uni_nav_mcap gtest_main)
  set_tests_properties(_ctest_uni_nav_gtest_recording_test PROPERTIES ENVIRONMENT "UNI_NAV_SOURCE_DIR=${PROJECT_SOURCE_DIR}")

  # Phone stream library, and the same tests under ASan/UBSan.
  if(UNI_NAV_SANITIZER_TESTS)
    add_library(uni_nav_phone_asan STATIC EXCLUDE_FROM_ALL ${UNI_NAV_PHONE_SOURCES})
    target_include_directories(uni_nav_phone_asan PUBLIC include)
    target_compile_options(uni_nav_phone_asan PRIVATE ${UNI_NAV_SAN_FLAGS})
    target_link_libraries(uni_nav_phone_asan PUBLIC Threads::Threads OpenSSL::SSL OpenSSL::Crypto JPEG::JPEG yaml-cpp)
  endif()
  foreach(t phone_protocol phone_server phone_camera_model phone_websocket)
    uni_nav_gtest_with_asan(${t} uni_nav_phone uni_nav_phone_asan JPEG::JPEG OpenSSL::SSL)
  endforeach()

  catkin_add_gtest(synth_test test/unit/synth_test.cpp)
  target_link_libraries(synth_test uni_nav_synth protobuf::libprotobuf gtest_main)

  catkin_add_gtest(mcap_ros1_types_test test/unit/mcap_ros1_types_test.cpp)
  target_include_directories(mcap_ros1_types_test PRIVATE ${catkin_INCLUDE_DIRS})
  target_link_libraries(mcap_ros1_types_test uni_nav_mcap ${catkin_LIBRARIES} gtest_main)
  set_tests_properties(_ctest_uni_nav_gtest_mcap_ros1_types_test PROPERTIES FIXTURES_REQUIRED mcap_fixtures
                       ENVIRONMENT "${UNI_NAV_MCAP_TEST_ENV}")

  # The command-line tool on the fixtures: info, cat, validate exit codes, recover, compress.
  add_test(NAME uni_mcap_cli COMMAND ${CATKIN_DEVEL_PREFIX}/env.sh /usr/bin/python3
           ${PROJECT_SOURCE_DIR}/test/check_uni_mcap_cli.py $<TARGET_FILE:uni_mcap> ${UNI_NAV_MCAP_FIXTURES})
  set_tests_properties(uni_mcap_cli PROPERTIES FIXTURES_REQUIRED mcap_fixtures ENVIRONMENT "${UNI_NAV_MCAP_TEST_ENV}")
  add_test(NAME mcap_to_bag_round_trip COMMAND ${CATKIN_DEVEL_PREFIX}/env.sh /usr/bin/python3
           ${PROJECT_SOURCE_DIR}/test/check_mcap_to_bag.py $<TARGET_FILE:mcap_to_bag> $<TARGET_FILE:uni_mcap>
           ${UNI_NAV_MCAP_FIXTURES})
  set_tests_properties(mcap_to_bag_round_trip PROPERTIES FIXTURES_REQUIRED mcap_fixtures)
  # Recordings: synthetic (uni_synth), the other app's conventions (written by @mcap/core), damaged copies.
  add_test(NAME recording_to_bag COMMAND ${CATKIN_DEVEL_PREFIX}/env.sh /usr/bin/python3
           ${PROJECT_SOURCE_DIR}/test/check_recording_to_bag.py $<TARGET_FILE:uni_synth> $<TARGET_FILE:mcap_to_bag>
           $<TARGET_FILE:uni_mcap> ${UNI_NAV_MCAP_JS} ${PROJECT_SOURCE_DIR})

  # The robot models (urdf/): structure, dimensions, and check_urdf where installed (liburdfdom-tools).
  add_test(NAME urdf_models COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/test/check_urdf_models.py
           ${PROJECT_SOURCE_DIR}/urdf)
  # Every launch file parses with its defaults and starts what it documents; the rviz configs are valid.
  add_test(NAME launch_files COMMAND ${CATKIN_DEVEL_PREFIX}/env.sh /usr/bin/python3
           ${PROJECT_SOURCE_DIR}/test/check_launch_files.py ${PROJECT_SOURCE_DIR})

  # rostests that read the MCAP fixtures.
  foreach(t replay_fixture)
    add_rostest(test/rostest/${t}.test DEPENDENCIES mcap_replay_node)
    set_tests_properties(_ctest_uni_nav_rostest_test_rostest_${t}.test PROPERTIES FIXTURES_REQUIRED mcap_fixtures
                         ENVIRONMENT "${UNI_NAV_MCAP_TEST_ENV}")
  endforeach()

  # rostests on the sample recording (inspect_recording.launch).
  if(UNI_NAV_SAMPLE_RECORDING)
    add_rostest(test/rostest/replay_recording.test DEPENDENCIES mcap_replay_node sample_recording)
    set_tests_properties(_ctest_uni_nav_rostest_test_rostest_replay_recording.test PROPERTIES
                         ENVIRONMENT "UNI_NAV_SAMPLE_RECORDING=${UNI_NAV_SAMPLE}")
    # The phone stream: uni_phone_sim and a Python client (test/rostest/phone_clients.py) against the real receiver;
    # the OpenCV MJPEG-over-HTTP source.
    foreach(t phone_stream phone_opencv)
      add_rostest(test/rostest/${t}.test DEPENDENCIES phone_receiver_node uni_phone_sim deadman_mux_node
                  mcap_to_bag uni_mcap sample_recording)
      set_tests_properties(_ctest_uni_nav_rostest_test_rostest_${t}.test PROPERTIES
                           ENVIRONMENT "UNI_NAV_SAMPLE_RECORDING=${UNI_NAV_SAMPLE}")
    endforeach()
  endif()

  # A phone's browser as the camera: headless Chromium streams to phone_receiver_node ~web_port (cmake/phone_web.cmake).
  add_rostest(test/rostest/phone_browser.test DEPENDENCIES phone_receiver_node)

  # Policies: export/loader checks (python3-torch), C++ vs the Python reference on identical inputs, policy_node on a
  # recorded bag (12 s of the sample recording, converted at test time).
  add_test(NAME policy_export COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/test/policy/check_export.py
           ${CMAKE_BINARY_DIR}/policy_export_test)
  set(UNI_NAV_POLICY_VECTORS ${CMAKE_BINARY_DIR}/policy_vectors)
  add_test(NAME policy_vectors_generate COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/test/policy/make_reference_vectors.py
           ${UNI_NAV_POLICY_VECTORS})
  set_tests_properties(policy_vectors_generate PROPERTIES FIXTURES_SETUP policy_vectors)
  # The CPU-heavy policy tests take both cores (ctest -j2 runs nothing beside them), so that the timing-sensitive
  # rostests never share the machine with a torch export.
  catkin_add_gtest(policy_model_test test/unit/policy_model_test.cpp)
  target_link_libraries(policy_model_test uni_nav_policy ${TORCH_LIBRARIES} nlohmann_json::nlohmann_json gtest_main)
  set_tests_properties(_ctest_uni_nav_gtest_policy_model_test PROPERTIES FIXTURES_REQUIRED policy_vectors
                       ENVIRONMENT "UNI_NAV_POLICY_VECTORS=${UNI_NAV_POLICY_VECTORS}")
  set_tests_properties(policy_export policy_vectors_generate _ctest_uni_nav_gtest_policy_model_test PROPERTIES
                       PROCESSORS 2)
  add_test(NAME uni_predict COMMAND ${CATKIN_DEVEL_PREFIX}/env.sh /usr/bin/python3
           ${PROJECT_SOURCE_DIR}/test/check_uni_predict.py $<TARGET_FILE:uni_predict> ${UNI_NAV_MODELS_DIR}
           ${UNI_NAV_SAMPLE} ${CMAKE_BINARY_DIR}/uni_predict_test)
  set_tests_properties(uni_predict PROPERTIES PROCESSORS 2)
  if(UNI_NAV_SAMPLE_RECORDING AND UNI_NAV_RANDOM_MODELS)
    set(UNI_NAV_POLICY_BAG ${CMAKE_BINARY_DIR}/policy_test/recorded.bag)
    add_test(NAME policy_bag_generate COMMAND ${CATKIN_DEVEL_PREFIX}/env.sh /usr/bin/python3
             ${PROJECT_SOURCE_DIR}/test/make_policy_bag.py $<TARGET_FILE:mcap_to_bag> ${UNI_NAV_SAMPLE} ${UNI_NAV_POLICY_BAG})
    set_tests_properties(policy_bag_generate PROPERTIES FIXTURES_SETUP policy_bag)
    add_rostest(test/rostest/policy_node.test DEPENDENCIES policy_node random_models sample_recording mcap_to_bag)
    set_tests_properties(_ctest_uni_nav_rostest_test_rostest_policy_node.test PROPERTIES FIXTURES_REQUIRED policy_bag
                         ENVIRONMENT "UNI_NAV_POLICY_BAG=${UNI_NAV_POLICY_BAG};UNI_NAV_MODELS=${UNI_NAV_MODELS_DIR}")
    # The full deployed chain with failure injection: policy (torch) + receiver + controller + mux + sim chair on
    # both cores; timing-sensitive, so it runs alone (PROCESSORS 2).
    add_rostest(test/rostest/full_chain.test DEPENDENCIES policy_node phone_receiver_node uni_phone_sim
                waypoint_controller_node deadman_mux_node sim_chair_node random_models sample_recording sample_topomap)
    set_tests_properties(_ctest_uni_nav_rostest_test_rostest_full_chain.test PROPERTIES PROCESSORS 2
                         ENVIRONMENT "UNI_NAV_MODELS=${UNI_NAV_MODELS_DIR};UNI_NAV_SAMPLE_TOPOMAP=${UNI_NAV_SAMPLE_TOPOMAP}")
    # wheelchair.launch split across the two computers, run on one (two roslaunch processes in two namespaces, one
    # master): killing the laptop half at once zeros the chair within the policy timeout. Alone (PROCESSORS 2).
    add_test(NAME wheelchair_split COMMAND ${CATKIN_DEVEL_PREFIX}/env.sh /usr/bin/python3
             ${PROJECT_SOURCE_DIR}/test/check_wheelchair_split.py ${UNI_NAV_MODELS_DIR} ${UNI_NAV_SAMPLE_TOPOMAP}
             ${UNI_NAV_SAMPLE} ${PROJECT_SOURCE_DIR}/test/data/phone_test.key)
    set_tests_properties(wheelchair_split PROPERTIES PROCESSORS 2 TIMEOUT 420)
    # inspect_recording.launch with a policy: the rviz config's policy displays get data.
    add_rostest(test/rostest/inspect_policy.test DEPENDENCIES policy_node mcap_replay_node random_models
                sample_recording sample_topomap)
    set_tests_properties(_ctest_uni_nav_rostest_test_rostest_inspect_policy.test PROPERTIES PROCESSORS 2
                         ENVIRONMENT "UNI_NAV_MODELS=${UNI_NAV_MODELS_DIR};UNI_NAV_SAMPLE_TOPOMAP=${UNI_NAV_SAMPLE_TOPOMAP}")
  endif()
  # The Python tools' percentile is the C++ one (linear interpolation, numpy's default).
  add_test(NAME percentile_python COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/test/check_percentile.py
           ${PROJECT_SOURCE_DIR})
  # Packaging: package.xml declares what setup.sh installs; `make install` into a prefix works from there alone.
  add_test(NAME package_xml COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/test/check_package_xml.py
           ${PROJECT_SOURCE_DIR})
  add_test(NAME install_space COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/test/check_install.py ${CMAKE_BINARY_DIR})
  set_tests_properties(install_space PROPERTIES TIMEOUT 600)
endif()
include(cmake/mcap_matrix.cmake)
include(cmake/tool_cli.cmake)  # every C++ tool: --help exits 0, usage errors exit 64
# Last: `rosrun uni_nav NAME` finds one executable per name (after every catkin_install_python and executable).
include(cmake/rosrun.cmake)
