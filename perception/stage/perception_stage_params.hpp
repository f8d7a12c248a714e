#pragma once
/// What the perception stage is given: plain parameter structs, filled once from the configuration
/// at the edge (config/localizer_params.hpp); tests may fill them directly.

#include <vector>

#include <Eigen/Geometry>

#include "perception/target_params.hpp"

namespace rhpos::perception {

struct PerceptionStageParams {
  TargetModel target;
  TargetParams perception;
  /// T_B_L of each LiDAR unit, by unit index: where its points go in the body frame.
  std::vector<Eigen::Isometry3d> T_B_L;
};

}  // namespace rhpos::perception
