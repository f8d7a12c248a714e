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
