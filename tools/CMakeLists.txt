# Libraries behind the rhpos tool (simulator, evaluation, ...), one per subfolder, then the tool.
foreach(sub cli plot simulator replay calibrate)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${sub}/CMakeLists.txt)
    add_subdirectory(${sub})
  endif()
endforeach()

# rhpos: one executable; each subcommand is a tools/rhpos/cmd_*.cpp (listed here) that registers itself and
# adds the libraries it needs to RHPOS_TOOL_LIBS in its folder's CMakeLists (or here).
set(RHPOS_TOOL_SOURCES
  rhpos/cmd_bench_latency.cpp
  rhpos/cmd_calibrate.cpp
  rhpos/cmd_can_decode.cpp
  rhpos/cmd_decode.cpp
  rhpos/cmd_evaluate.cpp
  rhpos/cmd_ins_decode.cpp
  rhpos/cmd_inspect.cpp
  rhpos/cmd_record.cpp
  rhpos/cmd_replay.cpp
  rhpos/cmd_simulate.cpp
  rhpos/cmd_status.cpp
  rhpos/cmd_sweep.cpp
  rhpos/main.cpp)
add_executable(rhpos ${RHPOS_TOOL_SOURCES})
# Every library by name: CMake resolves them when it generates, so the daemon's (configured after
# tools/) need no link added from another folder. status, record and bench-latency use the daemon's code.
target_link_libraries(rhpos PRIVATE rhpos_config rhpos_cli rhpos_lidar rhpos_ins rhpos_modbus rhpos_can rhpos_simulator
                                    rhpos_plot rhpos_replay rhpos_calibrate rhpos_daemon_runtime rhpos_daemon rhpos_version
                                    Threads::Threads)
install(TARGETS rhpos RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT runtime)
