# Pure code: sphere-target extraction on point buffers. No threads, no I/O, and nothing above it:
# it includes only perception/ (tests/layers checks).
add_library(rhpos_perception STATIC
  clustering.cpp
  range_gate.cpp
  sphere_fit.cpp
  target_extraction.cpp
  target_tracker.cpp
  scan.hpp)
set_target_properties(rhpos_perception PROPERTIES LINKER_LANGUAGE CXX)
target_link_libraries(rhpos_perception PUBLIC Eigen3::Eigen)
add_subdirectory(stage)
