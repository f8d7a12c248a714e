# Pure code: frames and geodesy, the error-state filter, time alignment. No threads, no I/O.
file(GLOB RHPOS_FUSION_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(rhpos_fusion STATIC ${RHPOS_FUSION_SOURCES})
set_target_properties(rhpos_fusion PROPERTIES LINKER_LANGUAGE CXX)
target_link_libraries(rhpos_fusion PUBLIC Eigen3::Eigen)
# The localizer (fusion/localizer.*) runs target extraction on each frame; static libraries may cycle.
target_link_libraries(rhpos_fusion PUBLIC rhpos_perception)
