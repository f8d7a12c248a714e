# libFuzzer targets (clang only): configure with
#   cmake -S . -B build-fuzz -DCMAKE_C_COMPILER=clang-14 -DCMAKE_CXX_COMPILER=clang++-14 -DRHPOS_FUZZ=ON
# tools/fuzz builds them and runs each for a bounded time on its seed corpus (tests/fuzz/corpus/).
# Without RHPOS_FUZZ (any compiler) the same targets are linked to replay_main.cpp and registered as
# ctest tests that run the seed corpus and every past crash (tests/fuzz/regressions/<target>/).
set(rhpos_fuzz_targets
  "config|rhpos_config"
  "lidar_packet|rhpos_lidar"
  "pcap|rhpos_lidar"
  "ins_sentence|rhpos_ins"
  "modbus_request|rhpos_modbus|Threads::Threads")

foreach(entry ${rhpos_fuzz_targets})
  string(REPLACE "|" ";" parts "${entry}")
  list(POP_FRONT parts target)
  set(source ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_${target}.cpp)
  if(RHPOS_FUZZ)
    add_executable(fuzz_${target} ${source})
    target_compile_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
    target_link_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
    target_link_libraries(fuzz_${target} PRIVATE ${parts})
  else()
    add_executable(fuzz_${target}_replay ${source} ${CMAKE_CURRENT_SOURCE_DIR}/replay_main.cpp)
    target_link_libraries(fuzz_${target}_replay PRIVATE ${parts})
    add_test(NAME fuzz_${target}_replay
             COMMAND fuzz_${target}_replay ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${target}
                     --regressions ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${target})
    set_tests_properties(fuzz_${target}_replay PROPERTIES TIMEOUT 120 LABELS fuzz)
    rhpos_tier(fuzz_${target}_replay)
  endif()
endforeach()
