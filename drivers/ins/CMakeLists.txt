# INS: serial reader (termios), line framing, sentence parsers ($GPFPD/$GTIMU, NMEA GGA/PASHR/HDT),
# the recorded-run ins.log format, and the SIRIUS-F002SP Modbus TCP client.
set(RHPOS_INS_SOURCES
  capture.cpp
  gpfpd.cpp
  ins_log.cpp
  line_framer.cpp
  nmea.cpp
  sentence.cpp
  sentence_decoder.cpp
  serial_reader.cpp
  sirius_modbus.cpp)
add_library(rhpos_ins STATIC ${RHPOS_INS_SOURCES})
target_link_libraries(rhpos_ins PUBLIC rhpos_config rhpos_fusion PkgConfig::MODBUS Threads::Threads)
