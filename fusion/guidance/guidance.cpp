#include "fusion/guidance/guidance.hpp"

#include <cmath>
#include <numbers>

namespace rhpos::fusion::guidance {
namespace {

constexpr double kPi = std::numbers::pi;

/// The seven figures as one vector, for the Jacobian.
using Figures = Eigen::Matrix<double, 7, 1>;

Figures figures(const HorizontalAlignment& plan, const VerticalProfile& profile, const Eigen::Vector3d& p_m,
                double yaw_rad, double pitch_rad, double advance_m, bool* beyond) {
  const StationOffset here = plan.station_offset(p_m.head<2>());
  const double bearing_rad = -yaw_rad;  // eq. 2 yaw turns +Y toward -X; a bearing turns it toward +X
  const Eigen::Vector3d forward(std::sin(bearing_rad) * std::cos(pitch_rad), std::cos(bearing_rad) * std::cos(pitch_rad),
                                std::sin(pitch_rad));
  const Eigen::Vector3d ahead_m = p_m + advance_m * forward;
  const StationOffset there = plan.station_offset(ahead_m.head<2>());
  if (beyond) *beyond = here.beyond_ends;
  Figures f;
  f << here.chainage_m, here.offset_m, p_m.z() - profile.elevation_m(here.chainage_m),
      std::remainder(bearing_rad - here.axis_bearing_rad, 2 * kPi), pitch_rad - std::atan(profile.grade(here.chainage_m)),
      there.offset_m, ahead_m.z() - profile.elevation_m(there.chainage_m);
  return f;
}

}  // namespace

Guidance guide(const HorizontalAlignment& plan, const VerticalProfile& profile, const GuidancePose& pose,
               double advance_m) {
  bool beyond = false;
  const Figures f0 = figures(plan, profile, pose.p_T_m, pose.yaw_rad, pose.pitch_rad, advance_m, &beyond);
  // Central differences: the geometry is smooth at these steps (1 mm, about 0.006 degree) except
  // exactly at an element boundary, where either side's slope is as good.
  constexpr double kStep_m = 1e-3, kStep_rad = 1e-4;
  Eigen::Matrix<double, 7, 5> J;
  for (int k = 0; k < 5; ++k) {
    Eigen::Vector3d dp = Eigen::Vector3d::Zero();
    double dyaw = 0, dpitch = 0;
    const double h = k < 3 ? kStep_m : kStep_rad;
    if (k < 3) dp[k] = h;
    if (k == 3) dyaw = h;
    if (k == 4) dpitch = h;
    const Figures plus = figures(plan, profile, pose.p_T_m + dp, pose.yaw_rad + dyaw, pose.pitch_rad + dpitch, advance_m, nullptr);
    const Figures minus = figures(plan, profile, pose.p_T_m - dp, pose.yaw_rad - dyaw, pose.pitch_rad - dpitch, advance_m, nullptr);
    Figures d = plus - minus;
    d[3] = std::remainder(d[3], 2 * kPi);
    J.col(k) = d / (2 * h);
  }
  Eigen::Matrix<double, 5, 5> cov = Eigen::Matrix<double, 5, 5>::Zero();
  cov.topLeftCorner<3, 3>() = pose.cov_p_m2;
  cov(3, 3) = pose.yaw_std_rad * pose.yaw_std_rad;
  cov(4, 4) = pose.pitch_std_rad * pose.pitch_std_rad;
  const Eigen::Matrix<double, 7, 1> var = (J * cov * J.transpose()).diagonal().cwiseMax(0.0);

  Guidance g;
  g.chainage_m = f0[0];
  g.lateral_offset_m = f0[1];
  g.vertical_offset_m = f0[2];
  g.heading_deviation_rad = f0[3];
  g.pitch_deviation_rad = f0[4];
  g.predicted_lateral_offset_m = f0[5];
  g.predicted_vertical_offset_m = f0[6];
  g.chainage_std_m = std::sqrt(var[0]);
  g.lateral_std_m = std::sqrt(var[1]);
  g.vertical_std_m = std::sqrt(var[2]);
  g.heading_deviation_std_rad = std::sqrt(var[3]);
  g.pitch_deviation_std_rad = std::sqrt(var[4]);
  g.predicted_lateral_std_m = std::sqrt(var[5]);
  g.predicted_vertical_std_m = std::sqrt(var[6]);
  g.beyond_design = beyond;
  return g;
}

}  // namespace rhpos::fusion::guidance
