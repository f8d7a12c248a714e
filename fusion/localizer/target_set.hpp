#pragma once
/// Surveyed targets and the handover between them (method.md, "One target for ever"). Every target
/// is a surveyed point of the one tunnel frame (the first is its origin), so a fix is continuous
/// across a change of target when the survey is; what the survey gets wrong is taken up smoothly:
/// at a handover the new target's position is re-anchored on the current estimate, so the first fix
/// from it agrees with the output, and the anchor then relaxes toward the survey at a bounded rate.

#include <vector>

#include <Eigen/Core>

namespace rhpos::fusion {

struct SurveyedTargetT {
  int id = 0;
  Eigen::Vector3d p_T_m = Eigen::Vector3d::Zero();  ///< centre in the tunnel frame, from the survey
};

class TargetSet {
 public:
  TargetSet() = default;
  TargetSet(std::vector<SurveyedTargetT> targets, double relax_rate_mps);

  bool empty() const { return targets_.empty(); }
  size_t size() const { return targets_.size(); }
  /// Index of the target nearest to a sphere centre observed at `centre_T_m`.
  int nearest(const Eigen::Vector3d& centre_T_m) const;
  int active() const { return active_; }
  int active_id() const { return targets_.empty() ? 0 : targets_[static_cast<size_t>(active_)].id; }
  /// The surveyed id of target `index`.
  int id(int index) const { return targets_[static_cast<size_t>(index)].id; }

  /// Makes target `index` the active one. When it changes and `estimated_centre_T_m` is given
  /// (body estimate + R_T_B c_B), the target is anchored there. Returns true on a change.
  bool select(int index, const Eigen::Vector3d* estimated_centre_T_m);
  /// Moves every anchor toward its survey by at most relax_rate * dt.
  void relax(double dt_s);
  /// Where the fix chain takes target `index` to be (survey + anchor offset).
  Eigen::Vector3d position_T_m(int index) const;
  /// Target `index`'s surveyed centre, without an anchor.
  Eigen::Vector3d survey_T_m(int index) const { return targets_[static_cast<size_t>(index)].p_T_m; }
  Eigen::Vector3d offset_T_m(int index) const { return offsets_[static_cast<size_t>(index)]; }
  int handovers() const { return handovers_; }

 private:
  std::vector<SurveyedTargetT> targets_;
  std::vector<Eigen::Vector3d> offsets_;
  double relax_rate_mps_ = 0.01;
  int active_ = 0;
  bool selected_ = false;
  int handovers_ = 0;
};

}  // namespace rhpos::fusion
