# Replay of a recorded run through the daemon's pipeline (fusion::Localizer), the evaluation of a
# replay against the run's truth (paper eq. 30, ATE, fixes, honesty), and the sweep over simulated
# worlds (simulate -> replay -> evaluate in-process).
set(RHPOS_REPLAY_SOURCES
  evaluation.cpp
  fix_evaluation.cpp
  guidance_evaluation.cpp
  replay.cpp
  replay_files.cpp
  sweep.cpp
  trajectory_metrics.cpp
  truth_labels.cpp)
add_library(rhpos_replay STATIC ${RHPOS_REPLAY_SOURCES})
target_link_libraries(rhpos_replay PUBLIC rhpos_config rhpos_localizer rhpos_perception_stage rhpos_lidar rhpos_ins
                                          rhpos_simulator)
if(TARGET rhpos_plot)
  target_link_libraries(rhpos_replay PUBLIC rhpos_plot)
  target_compile_definitions(rhpos_replay PUBLIC RHPOS_HAVE_PLOT=1)
endif()
