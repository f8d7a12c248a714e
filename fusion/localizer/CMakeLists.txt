# The localizer the ESKF thread runs, above the filters and the perception stage: one navigation
# filter, the gate, the fix covariance, the targets, the publication policy and the controller's
# commands.
add_library(rhpos_localizer STATIC
  localizer.cpp
  publication.cpp
  target_set.cpp
  target_watch.cpp)
target_link_libraries(rhpos_localizer PUBLIC rhpos_fusion rhpos_perception_stage rhpos_perception Eigen3::Eigen)
