#pragma once
/// How many laser lines and points a spinning 16-line unit puts on a sphere: the closed form used by
/// `rhpos inspect` and the tests, and by a commissioning engineer checking a rig's geometry.
///
/// In the unit frame a laser of elevation e sweeps a cone; the sphere (centre c at distance d,
/// elevation e_c, radius R) subtends a half-angle alpha = asin(R / d). The laser hits the sphere iff
/// |e - e_c| < alpha, and then over an azimuth half-width W around the centre's azimuth with
/// cos W = (cos alpha - sin e sin e_c) / (cos e cos e_c). Points per revolution = 2 W / azimuth step.

#include <Eigen/Core>
#include <array>

namespace rhpos::sim {

struct TargetCoverage {
  int rings = 0;              ///< lasers that hit the sphere
  double points = 0;          ///< expected points per revolution (all rings)
  double distance_m = 0;      ///< unit origin to sphere centre
  std::array<double, 16> half_width_deg{};  ///< W per laser, 0 when it misses
};

/// `centre_L_m` in the unit frame; `azimuth_step_deg` between two firings of one laser.
TargetCoverage expected_coverage(const Eigen::Vector3d& centre_L_m, double radius_m,
                                 const std::array<double, 16>& elevation_deg, double azimuth_step_deg);

}  // namespace rhpos::sim
