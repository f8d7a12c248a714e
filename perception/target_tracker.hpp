#pragma once
/// Consistency of the target over frames. The target hangs still in the tunnel, so the vector from
/// the body origin to it in tunnel axes, R_T_B c_B, changes only by the body's own motion. The
/// tracker predicts the centre for the extraction's gate, and accepts a fix only when it agrees with
/// the track; a new track (at start, or after the target was lost) publishes after a few mutually
/// consistent fixes, so a look-alike seen once (a helmet passing) never becomes a fix.

#include <optional>

#include <Eigen/Core>

#include "perception/target_fix.hpp"
#include "perception/target_params.hpp"

namespace rhpos::perception {

class TargetTracker {
 public:
  explicit TargetTracker(const TargetParams& params) : params_(params) {}

  /// The centre expected at t_s in the body frame with attitude R_T_B, or nothing without a track.
  /// `velocity_T_mps` is the body's velocity in tunnel axes when known.
  std::optional<Eigen::Vector3d> predict(double t_s, const Eigen::Matrix3d& R_T_B,
                                         const Eigen::Vector3d& velocity_T_mps = Eigen::Vector3d::Zero()) const;

  /// Feeds one extraction result. Returns true when the fix is accepted (to be published); a
  /// rejected valid fix is turned into no fix with reason kInconsistent, or held while a new track
  /// is being confirmed.
  bool update(TargetFix& fix, const Eigen::Matrix3d& R_T_B,
              const Eigen::Vector3d& velocity_T_mps = Eigen::Vector3d::Zero());

  bool tracking() const { return confirmed_; }
  /// No confirmed track, or no fix on it within `gap_s` before `t_s`.
  bool lost(double t_s, double gap_s) const { return !confirmed_ || t_s - t_ > gap_s; }
  void reset() { *this = TargetTracker(params_); }

 private:
  TargetParams params_;
  bool confirmed_ = false;
  bool has_state_ = false;
  Eigen::Vector3d c_T_ = Eigen::Vector3d::Zero();  ///< R_T_B c_B at t_
  Eigen::Matrix3d cov_T_ = Eigen::Matrix3d::Zero(); ///< its covariance (the fix's, in T)
  double t_ = 0;
  int consistent_ = 0;  ///< consecutive consistent fixes of a tentative track
  int refused_ = 0;     ///< consecutive mutually agreeing fixes the confirmed track refused
  Eigen::Vector3d refused_c_T_ = Eigen::Vector3d::Zero();  ///< the last of them, R_T_B c_B
  double refused_t_ = 0;
};

}  // namespace rhpos::perception
