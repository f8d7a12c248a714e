# Pure code: sphere-target extraction on point buffers. No threads, no I/O.
file(GLOB RHPOS_PERCEPTION_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(rhpos_perception STATIC ${RHPOS_PERCEPTION_SOURCES} ${CMAKE_CURRENT_SOURCE_DIR}/scan.hpp)
set_target_properties(rhpos_perception PROPERTIES LINKER_LANGUAGE CXX)
target_link_libraries(rhpos_perception PUBLIC rhpos_fusion Eigen3::Eigen)
