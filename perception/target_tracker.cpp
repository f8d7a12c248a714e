#include "perception/target_tracker.hpp"

#include <algorithm>
#include <cmath>

#include <Eigen/Cholesky>

namespace rhpos::perception {

namespace {
// A tentative track's fixes must agree this well (the target is still; the body barely moves
// between two revolutions once its velocity is accounted for).
constexpr double kAcquireAgreement_m = 0.10;
// A confirmed track refuses a fix that misses it by more than its own precision and the track's
// allow: chi-square, 3 dof, 99.9 %. A two-ring cap at 7 m can be 13 cm off with a 3 cm bound.
constexpr double kConsistencyChi2 = 16.27;
// What the track itself may be off by beyond the previous fix's covariance (motion over a frame).
constexpr double kTrackSigma_m = 0.02;
// The body's motion between fixes is taken from the estimated velocity; its error grows the
// allowance with the time since the track's fix (a turn or a drive between stations).
constexpr double kTrackVelocitySigma_mps = 0.05;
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
  const Eigen::Matrix3d cov_T = R_T_B * fix.cov_B_m2 * R_T_B.transpose();
  if (confirmed_) {
    if (miss_m > params_.tracking_gate_m) {
      fix.valid = false;
      fix.reason = NoFixReason::kInconsistent;
      fix.detail = "fix outside the tracking gate around the track";
      return false;
    }
    const double dt_s = std::abs(fix.t_s - t_);
    const double allow_m2 = kTrackSigma_m * kTrackSigma_m + kTrackVelocitySigma_mps * kTrackVelocitySigma_mps * dt_s * dt_s;
    const Eigen::Matrix3d S = cov_T + cov_T_ + allow_m2 * Eigen::Matrix3d::Identity();
    const Eigen::Vector3d d = c_T - expected;
    if (S.allFinite() && d.dot(S.ldlt().solve(d)) > kConsistencyChi2) {
      // The track may itself rest on a bad fix (a two-ring cap centimetres off that was let in):
      // refused fixes that agree with each other, after the motion between them, for
      // track_acquire_frames in a row take the track over, as a new track would be acquired.
      const Eigen::Vector3d refused_expected = refused_c_T_ - velocity_T_mps * (fix.t_s - refused_t_);
      if (refused_ > 0 && (c_T - refused_expected).norm() <= kAcquireAgreement_m &&
          fix.t_s - refused_t_ <= params_.track_lost_s)
        ++refused_;
      else
        refused_ = 1;
      refused_c_T_ = c_T;
      refused_t_ = fix.t_s;
      if (refused_ >= std::max(2, params_.track_acquire_frames)) {
        refused_ = 0;
        c_T_ = c_T;
        cov_T_ = cov_T;
        t_ = fix.t_s;
        return true;
      }
      fix.valid = false;
      fix.reason = NoFixReason::kInconsistent;
      fix.detail = "fix farther from the track than its precision allows";
      return false;
    }
    refused_ = 0;
    c_T_ = c_T;
    cov_T_ = cov_T;
    t_ = fix.t_s;
    return true;
  }
  // Tentative: count consecutive agreeing fixes; a disagreeing one restarts the count from itself.
  if (has_state_ && miss_m <= kAcquireAgreement_m && fix.t_s - t_ <= params_.track_lost_s) ++consistent_;
  else consistent_ = 1;
  has_state_ = true;
  c_T_ = c_T;
  cov_T_ = cov_T;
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
