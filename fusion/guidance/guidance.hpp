#pragma once
/// Where the machine is against the design (docs/guidance.md): the published point's chainage and
/// offsets, the body's heading and pitch against the axis there, and the offsets predicted after
/// an advance on the current heading, each with its std from the fused covariance. Pure.

#include <Eigen/Core>

#include "fusion/guidance/alignment.hpp"

namespace rhpos::fusion::guidance {

/// The fused pose as guidance needs it: the published point in T, the body's eq. 2 yaw and pitch
/// in T (docs/frames.md: positive yaw turns +Y toward -X), and their covariance.
struct GuidancePose {
  Eigen::Vector3d p_T_m = Eigen::Vector3d::Zero();
  double yaw_rad = 0, pitch_rad = 0;
  Eigen::Matrix3d cov_p_m2 = Eigen::Matrix3d::Zero();
  double yaw_std_rad = 0, pitch_std_rad = 0;
};

struct Guidance {
  double chainage_m = 0, lateral_offset_m = 0, vertical_offset_m = 0;  ///< right and up positive
  double heading_deviation_rad = 0;  ///< the body's bearing minus the axis's (positive: heading right of it)
  double pitch_deviation_rad = 0;    ///< the body's pitch minus the axis's grade angle
  double predicted_lateral_offset_m = 0, predicted_vertical_offset_m = 0;  ///< after `advance_m`
  double chainage_std_m = 0, lateral_std_m = 0, vertical_std_m = 0;
  double heading_deviation_std_rad = 0, pitch_deviation_std_rad = 0;
  double predicted_lateral_std_m = 0, predicted_vertical_std_m = 0;
  bool beyond_design = false;  ///< before the design's start or past its end
};

/// Guidance for `pose` against the alignment and profile, the offsets predicted `advance_m` ahead
/// along the body's heading and pitch. The stds propagate the pose's covariance through the
/// geometry (the attitude's error independent of the position's).
Guidance guide(const HorizontalAlignment& plan, const VerticalProfile& profile, const GuidancePose& pose,
               double advance_m);

}  // namespace rhpos::fusion::guidance
