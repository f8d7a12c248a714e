#include "tools/simulator/target_geometry.hpp"

#include <algorithm>
#include <cmath>

#include "fusion/frames.hpp"

namespace rhpos::sim {

TargetCoverage expected_coverage(const Eigen::Vector3d& c, double radius_m, const std::array<double, 16>& elevation_deg,
                                 double azimuth_step_deg) {
  TargetCoverage out;
  out.distance_m = c.norm();
  if (out.distance_m <= radius_m || azimuth_step_deg <= 0) return out;
  const double alpha = std::asin(radius_m / out.distance_m);
  const double ec = std::asin(std::clamp(c.z() / out.distance_m, -1.0, 1.0));
  for (int i = 0; i < 16; ++i) {
    const double e = elevation_deg[i] * fusion::kDegToRad;
    if (std::abs(e - ec) >= alpha) continue;
    const double cw = (std::cos(alpha) - std::sin(e) * std::sin(ec)) / (std::cos(e) * std::cos(ec));
    const double W = std::acos(std::clamp(cw, -1.0, 1.0)) * fusion::kRadToDeg;
    out.half_width_deg[i] = W;
    ++out.rings;
    out.points += 2.0 * W / azimuth_step_deg;
  }
  return out;
}

}  // namespace rhpos::sim
