# Outputs: the Modbus register map and server, the CAN frame encoder, publisher and sinks.
# The peers are Debian's own: /usr/bin/python3 with python3-pymodbus, mbpoll, tshark, can-utils.
find_program(RHPOS_DEBIAN_PYTHON python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(NOT RHPOS_DEBIAN_PYTHON)
  set(RHPOS_DEBIAN_PYTHON /usr/bin/python3)
endif()

if(TARGET rhpos_modbus)
  rhpos_add_test(modbus_register_map_test SOURCES modbus_register_map_test.cpp LIBS rhpos_modbus)
  rhpos_add_test(modbus_server_test SOURCES modbus_server_test.cpp LIBS rhpos_modbus)
  rhpos_add_test(modbus_peers_test SOURCES modbus_peers_test.cpp LIBS rhpos_modbus)
  target_compile_definitions(modbus_peers_test PRIVATE RHPOS_DEBIAN_PYTHON="${RHPOS_DEBIAN_PYTHON}")
endif()

if(TARGET rhpos_can)
  rhpos_add_test(can_codec_test SOURCES can_codec_test.cpp LIBS rhpos_can)
  rhpos_add_test(can_dbc_test SOURCES can_dbc_test.cpp LIBS rhpos_can)
  # The DBC decoder is the npm package candied, which tools/install-deps puts into the test cache.
  target_compile_definitions(can_dbc_test PRIVATE RHPOS_TEST_CACHE_DIR="${RHPOS_TEST_CACHE_DIR}")
endif()

# SocketCAN in a real kernel: Debian's kernel under QEMU (TCG) with vcan, the publisher and candump.
if(TARGET rhpos_can)
  add_executable(can_vcan_publisher can_vcan_publisher.cpp)
  target_link_libraries(can_vcan_publisher PRIVATE rhpos_can Threads::Threads)
  find_program(RHPOS_QEMU qemu-system-x86_64)
  if(RHPOS_QEMU)
    add_test(NAME outputs_vcan_qemu
             COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/vcan_qemu.sh $<TARGET_FILE:can_vcan_publisher>
                     ${PROJECT_BINARY_DIR}/vcan-qemu ${RHPOS_TEST_CACHE_DIR}/kernel)
    set_tests_properties(outputs_vcan_qemu PROPERTIES TIMEOUT 300 LABELS qemu)
    rhpos_tier(outputs_vcan_qemu)
  endif()
endif()
