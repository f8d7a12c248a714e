#include "fusion/localizer/target_set.hpp"

#include <limits>

namespace rhpos::fusion {

TargetSet::TargetSet(std::vector<SurveyedTargetT> targets, double relax_rate_mps)
    : targets_(std::move(targets)), offsets_(targets_.size(), Eigen::Vector3d::Zero()),
      relax_rate_mps_(relax_rate_mps) {}

int TargetSet::nearest(const Eigen::Vector3d& c) const {
  int best = 0;
  double best_d2 = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < targets_.size(); ++i) {
    const double d2 = (position_T_m(static_cast<int>(i)) - c).squaredNorm();
    if (d2 < best_d2) {
      best_d2 = d2;
      best = static_cast<int>(i);
    }
  }
  return best;
}

bool TargetSet::select(int index, const Eigen::Vector3d* estimated_centre_T_m) {
  if (index < 0 || static_cast<size_t>(index) >= targets_.size()) return false;
  if (selected_ && index == active_) return false;
  const bool change = selected_;
  selected_ = true;
  active_ = index;
  if (!change) return false;
  ++handovers_;
  if (estimated_centre_T_m)
    offsets_[static_cast<size_t>(index)] = *estimated_centre_T_m - targets_[static_cast<size_t>(index)].p_T_m;
  return true;
}

void TargetSet::relax(double dt_s) {
  if (!(dt_s > 0)) return;
  const double step = relax_rate_mps_ * dt_s;
  for (auto& o : offsets_) {
    const double n = o.norm();
    o = n <= step ? Eigen::Vector3d::Zero() : Eigen::Vector3d(o * ((n - step) / n));
  }
}

Eigen::Vector3d TargetSet::position_T_m(int index) const {
  const size_t i = static_cast<size_t>(index);
  return targets_[i].p_T_m + offsets_[i];
}

}  // namespace rhpos::fusion
