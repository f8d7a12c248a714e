# LiDAR driver: packet layout, pcap files, decoding, revolution assembly, UDP receive.
file(GLOB RHPOS_LIDAR_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(rhpos_lidar STATIC ${RHPOS_LIDAR_SOURCES})
target_link_libraries(rhpos_lidar PUBLIC rhpos_config rhpos_perception)
