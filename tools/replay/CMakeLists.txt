# Replay of a recorded run through the daemon's pipeline (fusion::Localizer), and the trajectory
# metrics of the evaluation (paper eq. 30, ATE).
file(GLOB RHPOS_REPLAY_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(rhpos_replay STATIC ${RHPOS_REPLAY_SOURCES})
target_link_libraries(rhpos_replay PUBLIC rhpos_config rhpos_fusion rhpos_perception rhpos_lidar rhpos_ins)
if(TARGET rhpos_plot)
  target_link_libraries(rhpos_replay PUBLIC rhpos_plot)
  target_compile_definitions(rhpos_replay PUBLIC RHPOS_HAVE_PLOT=1)
endif()
