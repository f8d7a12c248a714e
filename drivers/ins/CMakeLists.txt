# INS: serial reader (termios), line framing, sentence parsers ($GPFPD/$GTIMU, NMEA GGA/PASHR/HDT),
# the recorded-run ins.log format, and the SIRIUS-F002SP Modbus TCP client.
file(GLOB RHPOS_INS_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(rhpos_ins STATIC ${RHPOS_INS_SOURCES})
target_link_libraries(rhpos_ins PUBLIC rhpos_config rhpos_fusion PkgConfig::MODBUS Threads::Threads)
