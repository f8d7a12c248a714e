# Modbus server of the published pose (libmodbus).
add_library(rhpos_modbus STATIC register_map.cpp server.cpp)
target_link_libraries(rhpos_modbus PUBLIC rhpos_config PkgConfig::MODBUS)
