#include "fusion/fix_agreement.hpp"

#include <algorithm>

#include <Eigen/Dense>

namespace rhpos::fusion {

void RefusedFixes::push(const RefusedFix& f) {
  if (count == fixes.size()) {
    std::rotate(fixes.begin(), fixes.begin() + 1, fixes.end());
    --count;
  }
  fixes[count++] = f;
}

bool agreeing_mean(const RefusedFixes& refused, double t_s, double window_s, size_t need, Eigen::Vector3d& mean,
                   Eigen::Matrix3d& mean_cov) {
  const auto& fixes = refused.fixes;
  const size_t count = refused.count;
  if (count < need) return false;
  Eigen::Matrix3d info = Eigen::Matrix3d::Zero();
  Eigen::Vector3d weighted = Eigen::Vector3d::Zero();
  size_t used = 0;
  for (size_t i = count; i-- > 0 && used < need;) {
    const RefusedFix& r = fixes[i];
    if (t_s - r.t_s > window_s) break;
    const Eigen::Matrix3d W = r.R_m2.inverse();
    info += W;
    weighted += W * r.innovation_m;
    ++used;
  }
  if (used < need) return false;
  mean_cov = info.inverse();
  mean = mean_cov * weighted;
  if (!mean.allFinite()) return false;
  // A look-alike among them, or a target still moving, breaks it.
  constexpr double kAgreementChi2 = 16.27;
  for (size_t i = count - used; i < count; ++i) {
    const Eigen::Vector3d d = fixes[i].innovation_m - mean;
    if (d.dot((fixes[i].R_m2 - mean_cov).ldlt().solve(d)) > kAgreementChi2) return false;
  }
  return true;
}

}  // namespace rhpos::fusion
