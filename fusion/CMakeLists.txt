# Pure code: frames and geodesy, the error-state filter, time alignment. No threads, no I/O.
add_library(rhpos_fusion STATIC
  delayed_fix_filter.cpp
  frames.cpp
  gravity_tilt.cpp
  ins_error_eskf.cpp
  ins_plausibility.cpp
  ins_smoother.cpp
  ins_track.cpp
  localizer.cpp
  perception_stage.cpp
  position_eskf.cpp
  publication.cpp
  strapdown.cpp
  target_set.cpp)
set_target_properties(rhpos_fusion PROPERTIES LINKER_LANGUAGE CXX)
target_link_libraries(rhpos_fusion PUBLIC Eigen3::Eigen)
# The localizer (fusion/localizer.*) runs target extraction on each frame: fusion sits above perception.
target_link_libraries(rhpos_fusion PUBLIC rhpos_perception)
