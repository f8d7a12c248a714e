# Guidance against the design: the roadway's designed axis (lines, arcs, clothoids; grades and
# vertical curves) and where the machine is against it. Pure geometry over the fused pose.
add_library(rhpos_guidance STATIC
  alignment.cpp
  guidance.cpp)
target_link_libraries(rhpos_guidance PUBLIC Eigen3::Eigen)
