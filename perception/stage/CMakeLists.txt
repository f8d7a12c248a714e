# The perception stage the perception thread runs (frame assembly from the units' revolutions,
# tracking, prediction from the motion prior), above the pure extraction and below fusion: it
# includes only perception/ (tests/layers checks).
add_library(rhpos_perception_stage STATIC
  motion_prior.cpp
  perception_stage.cpp
  unit_agreement.cpp)
target_link_libraries(rhpos_perception_stage PUBLIC rhpos_perception Eigen3::Eigen)
