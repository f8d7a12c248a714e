find_package(GTest REQUIRED)

# Tiers, as ctest labels: every test is in exactly one.
#   unit  fast and self-contained (the whole tier runs in well under a minute on 2 cores)
#   live  real time: the daemon, the simulator or peers over sockets and pseudo-terminals
#   slow  minutes: accuracy over whole simulated runs, fault injection, the soak, the kernel under
#         QEMU, the package installed into a Debian 12 root
# `tools/test --quick` runs unit and live; tools/test runs all three.
set(RHPOS_LIVE_TESTS daemon_e2e_test daemon_signals_test daemon_pipeline_alloc_test daemon_pipeline_threads_test
    modbus_peers_test modbus_server_test lidar_udp_receiver_test ins_serial_reader_test daemon_status_test
    daemon_realtime_test simulator_run_test security_no_stall_test security_lidar_sources_test
    security_config_reload_test security_ins_plausibility_test tools_demo_test)
set(RHPOS_SLOW_TESTS fusion_table1_test perception_scenario_test perception_rig_health_run_test faults_lidar_test faults_ins_io_test
    faults_ins_loss_test soak_short_test outputs_vcan_qemu package_install_test random_sweep_test
    fusion_imu_time_test ins_plausibility_replay_test calibrate_commissioning_test fusion_target_watch_run_test
    guidance_run_test)
# Unit-tier tests left out of the arm64 run under qemu-user (tools/package --test-arm64): whole
# simulated runs (minutes under the emulator), the programs run as child processes (no binfmt
# handler here: exit 126), and the tests that start threads: Debian 12's qemu-user 7.2 on this
# build machine never returns from the first thread creation (a two-line std::thread program
# hangs). The arm64 run keeps the parsers, codecs, filters, perception, configuration and plots;
# tests that start one thread among others skip that one when RHPOS_UNDER_EMULATOR is set.
set(RHPOS_ARM64_SKIP_TESTS replay_evaluation_test replay_sweep_test simulator_random_test cli_help_test
    cli_run_test lidar_decode_cli_test ins_sirius_modbus_test daemon_spsc_queue_test daemon_seqlock_test
    daemon_alloc_queue_test fuzz_modbus_request_replay calibrate_commissioning_test fusion_target_watch_run_test
    guidance_run_test)
# rhpos_tier(NAME): adds the test's tier label (call it in the folder that added the test).
function(rhpos_tier name)
  if(name IN_LIST RHPOS_ARM64_SKIP_TESTS)
    set_property(TEST ${name} APPEND PROPERTY LABELS arm64-skip)
  endif()
  if(name IN_LIST RHPOS_SLOW_TESTS)
    set_property(TEST ${name} APPEND PROPERTY LABELS slow)
  elseif(name IN_LIST RHPOS_LIVE_TESTS)
    set_property(TEST ${name} APPEND PROPERTY LABELS live)
  else()
    set_property(TEST ${name} APPEND PROPERTY LABELS unit)
  endif()
endfunction()

# rhpos_add_test(NAME SOURCES a.cpp b.cpp LIBS lib1 lib2 [LABELS l])
# Registers one GoogleTest binary; tests find data through RHPOS_REAL_DATA_DIR (tests/data/real) / RHPOS_TEST_DATA_DIR.
function(rhpos_add_test name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS;LABELS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} GTest::gtest GTest::gtest_main Threads::Threads)
  target_compile_definitions(${name} PRIVATE
    RHPOS_REAL_DATA_DIR="${RHPOS_REAL_DATA_DIR}"
    RHPOS_TEST_DATA_DIR="${RHPOS_TEST_DATA_DIR}"
    RHPOS_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    RHPOS_BINARY_DIR="${PROJECT_BINARY_DIR}")
  add_test(NAME ${name} COMMAND ${name})
  set_tests_properties(${name} PROPERTIES TIMEOUT 600)
  if(CMAKE_CROSSCOMPILING)
    set_tests_properties(${name} PROPERTIES ENVIRONMENT RHPOS_UNDER_EMULATOR=1)
  endif()
  if(T_LABELS)
    set_tests_properties(${name} PROPERTIES LABELS "${T_LABELS}")
  endif()
  rhpos_tier(${name})
endfunction()

foreach(sub config fusion perception lidar ins outputs simulator tools calibrate daemon systemd faults security packaging layers)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${sub}/CMakeLists.txt)
    add_subdirectory(${sub})
  endif()
endforeach()
# The fuzz targets' corpus and past crashes, replayed without libFuzzer; with RHPOS_FUZZ the top level
# adds tests/fuzz for the libFuzzer binaries instead.
if(NOT RHPOS_FUZZ)
  add_subdirectory(fuzz)
endif()
