# CAN publisher of the published pose and guidance: frame encoder (pure), SocketCAN and pcap sinks, cyclic publisher.
add_library(rhpos_can STATIC frame_codec.cpp pcap_sink.cpp pcap_reader.cpp socketcan_sink.cpp publisher.cpp)
target_link_libraries(rhpos_can PUBLIC rhpos_config rhpos_guidance)
