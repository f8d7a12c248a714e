# libFuzzer targets (clang only): configure with
#   cmake -S . -B build-fuzz -DCMAKE_C_COMPILER=clang-14 -DCMAKE_CXX_COMPILER=clang++-14 -DRHPOS_FUZZ=ON
# tools/fuzz builds them and runs each for a bounded time on its seed corpus (tests/fuzz/corpus/).
function(rhpos_add_fuzzer name source)
  add_executable(${name} ${source})
  target_compile_options(${name} PRIVATE -fsanitize=fuzzer)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  target_link_libraries(${name} PRIVATE ${ARGN})
endfunction()

rhpos_add_fuzzer(fuzz_config fuzz_config.cpp rhpos_config)
rhpos_add_fuzzer(fuzz_lidar_packet fuzz_lidar_packet.cpp rhpos_lidar)
rhpos_add_fuzzer(fuzz_pcap fuzz_pcap.cpp rhpos_lidar)
rhpos_add_fuzzer(fuzz_ins_sentence fuzz_ins_sentence.cpp rhpos_ins)
rhpos_add_fuzzer(fuzz_modbus_request fuzz_modbus_request.cpp rhpos_modbus Threads::Threads)
