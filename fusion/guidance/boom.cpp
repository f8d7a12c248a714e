#include "fusion/guidance/boom.hpp"

#include <cmath>

#include "fusion/frames.hpp"

namespace rhpos::fusion::guidance {

Eigen::Vector3d head_centre_B(const BoomParams& b, const BoomReading& r) {
  const double cs = std::cos(r.slew_rad), ss = std::sin(r.slew_rad);
  // The slewed frame: B turned clockwise about Z by the slew (its +Y toward B's +X).
  Eigen::Matrix3d slewed;
  slewed << cs, ss, 0, -ss, cs, 0, 0, 0, 1;
  const Eigen::Vector3d arm_dir(0, std::cos(r.lift_rad), std::sin(r.lift_rad));  // in the slewed frame
  return vec3(b.slew_pivot_m) + slewed * (vec3(b.lift_pivot_m) + (b.arm_length_m + r.stroke_m) * arm_dir);
}

}  // namespace rhpos::fusion::guidance
