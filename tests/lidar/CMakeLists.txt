rhpos_add_test(lidar_packet_test SOURCES packet_test.cpp LIBS rhpos_lidar)
rhpos_add_test(lidar_pcap_test SOURCES pcap_test.cpp LIBS rhpos_lidar)
