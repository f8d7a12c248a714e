#pragma once
/// Do a few fixes that the gate refused agree with each other? The localizer asks it of the fixes
/// that weigh an INS step, the full filter of the fixes of a lockout before it re-anchors.

#include <array>
#include <cstddef>

#include <Eigen/Core>

namespace rhpos::fusion {

/// One refused fix: its innovation against the estimate at its own time, and its covariance.
struct RefusedFix {
  double t_s = 0;
  Eigen::Vector3d innovation_m = Eigen::Vector3d::Zero();
  Eigen::Matrix3d R_m2 = Eigen::Matrix3d::Identity();
};

/// The newest refused fixes, oldest first, in a fixed buffer (the oldest gives way when full).
struct RefusedFixes {
  static constexpr size_t kCapacity = 16;
  std::array<RefusedFix, kCapacity> fixes{};
  size_t count = 0;
  void push(const RefusedFix& f);
  void clear() { count = 0; }
};

/// The information-weighted mean of the newest `need` fixes inside `window_s` before `t_s`, when
/// they agree with each other (chi-square, 3 dof, 99.9 %); false when too few or they disagree.
bool agreeing_mean(const RefusedFixes& fixes, double t_s, double window_s, size_t need, Eigen::Vector3d& mean_m,
                   Eigen::Matrix3d& mean_cov_m2);

}  // namespace rhpos::fusion
