#include "perception/target_tracker.hpp"

namespace rhpos::perception {

namespace {
// A tentative track's fixes must agree this well (the target is still; the body barely moves
// between two revolutions once its velocity is accounted for).
constexpr double kAcquireAgreement_m = 0.10;
}  // namespace

std::optional<Eigen::Vector3d> TargetTracker::predict(double t_s, const Eigen::Matrix3d& R_T_B,
                                                      const Eigen::Vector3d& velocity_T_mps) const {
  if (!confirmed_ || t_s - t_ > params_.track_lost_s) return std::nullopt;
  const Eigen::Vector3d c_T = c_T_ - velocity_T_mps * (t_s - t_);
  return R_T_B.transpose() * c_T;
}

bool TargetTracker::update(TargetFix& fix, const Eigen::Matrix3d& R_T_B, const Eigen::Vector3d& velocity_T_mps) {
  if (confirmed_ && fix.t_s - t_ > params_.track_lost_s) {
    confirmed_ = false;
    has_state_ = false;
    consistent_ = 0;
  }
  if (!fix.valid) return false;
  const Eigen::Vector3d c_T = R_T_B * fix.c_B_m;
  const Eigen::Vector3d expected = c_T_ - velocity_T_mps * (fix.t_s - t_);
  const double miss_m = has_state_ ? (c_T - expected).norm() : 0.0;
  if (confirmed_) {
    if (miss_m > params_.tracking_gate_m) {
      fix.valid = false;
      fix.reason = NoFixReason::kInconsistent;
      fix.detail = "fix outside the tracking gate around the track";
      return false;
    }
    c_T_ = c_T;
    t_ = fix.t_s;
    return true;
  }
  // Tentative: count consecutive agreeing fixes; a disagreeing one restarts the count from itself.
  if (has_state_ && miss_m <= kAcquireAgreement_m && fix.t_s - t_ <= params_.track_lost_s) ++consistent_;
  else consistent_ = 1;
  has_state_ = true;
  c_T_ = c_T;
  t_ = fix.t_s;
  if (consistent_ >= params_.track_acquire_frames) {
    confirmed_ = true;
    return true;
  }
  fix.valid = false;
  fix.reason = NoFixReason::kInconsistent;
  fix.detail = "new track: waiting for a consistent fix";
  return false;
}

}  // namespace rhpos::perception
