# The pure filters: frames and geodesy, the error-state filters, the strapdown mechanisation, INS
# plausibility, time alignment. Plain parameter structs in, no threads, no I/O, nothing of
# perception or the configuration (tests/layers checks).
add_library(rhpos_fusion STATIC
  delayed_fix_filter.cpp
  fix_agreement.cpp
  frames.cpp
  gravity_tilt.cpp
  ins_error_eskf.cpp
  ins_plausibility.cpp
  ins_smoother.cpp
  ins_track.cpp
  navigation_filter.cpp
  position_eskf.cpp
  strapdown.cpp
  target_pair.cpp)
target_link_libraries(rhpos_fusion PUBLIC Eigen3::Eigen)

add_subdirectory(localizer)
add_subdirectory(guidance)
