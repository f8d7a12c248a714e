# LiDAR driver: packet layout, pcap files, decoding, revolution assembly, UDP receive.
set(RHPOS_LIDAR_SOURCES
  capture_decode.cpp
  decoder.cpp
  packet.cpp
  pcap.cpp
  pcap_source.cpp
  udp_receiver.cpp)
add_library(rhpos_lidar STATIC ${RHPOS_LIDAR_SOURCES})
target_link_libraries(rhpos_lidar PUBLIC rhpos_config rhpos_perception)
