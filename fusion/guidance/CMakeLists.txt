# Guidance against the design: the roadway's designed axis (lines, arcs, clothoids; grades and
# vertical curves) and where the machine is against it. Pure geometry over the fused pose.
add_library(rhpos_guidance STATIC
  alignment.cpp
  boom.cpp
  cross_section.cpp
  guidance.cpp
  guide.cpp)
target_link_libraries(rhpos_guidance PUBLIC rhpos_fusion Eigen3::Eigen)
