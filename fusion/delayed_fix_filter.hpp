#pragma once
/// Time alignment of LiDAR fixes (method.md, "No time alignment"): a fix describes the scan's time
/// and arrives tens of milliseconds later. The filter keeps its states at the recent INS sample
/// times; a fix is applied at its own time and the correction is carried forward to now by
/// re-predicting through the kept steps (and re-applying any later fixes).
/// One implementation serves both error models: the 12-state PositionEskf and full mode's
/// InsErrorEskf with the INS attitude error (the latter uses each fix's line of sight).

#include <cstdint>
#include <type_traits>

#include <Eigen/Core>

#include "fusion/history_buffer.hpp"
#include "fusion/ins_error_eskf.hpp"
#include "fusion/position_eskf.hpp"

namespace rhpos::fusion {

/// kLidarOnly: the INS was silent, the fix was published alone (the filter did not take it).
/// kNotSelected: the fix is of another target than the one the controller selected.
enum class FixOutcome : uint8_t { kAccepted, kRejectedGate, kTooOld, kInFuture, kBadCovariance, kLidarOnly, kNotSelected };

struct DelayedFixResult {
  FixOutcome outcome = FixOutcome::kTooOld;
  double nis = 0;
};

template <class Eskf>
class BasicDelayedFixFilter {
 public:
  using StateVector = std::decay_t<decltype(std::declval<const Eskf&>().x())>;
  using StateMatrix = std::decay_t<decltype(std::declval<const Eskf&>().P())>;

  explicit BasicDelayedFixFilter(const FilterParams& params = {});

  void reset();
  /// Predicts the filter to `t_s` (an INS sample time, increasing) and keeps the state.
  void advance_to(double t_s);
  /// Applies z = p_lidar(t_fix) - p_ins(t_fix) at t_fix. t_fix older than the history is refused;
  /// t_fix later than the last advance is refused too (the INS must cover the fix time).
  /// `gate_chi2` <= 0 opens the gate (the first fix, when the INS alone may be far off).
  /// `los_T_m` = R_T_B c_B, the line of sight of the fix in T (used by a model with attitude error).
  DelayedFixResult apply_fix(double t_fix_s, const Eigen::Vector3d& z_m, const Eigen::Matrix3d& R_m2,
                             double gate_chi2, const Eigen::Vector3d& los_T_m = Eigen::Vector3d::Zero());

  /// Full mode: a measurement of the attitude error alone, z = H_attitude dtheta + noise, at its
  /// own time (the tilt in the specific force, GravityTilt), kept and re-applied like a fix.
  DelayedFixResult apply_attitude(double t_s, const Eigen::Vector3d& z, const Eigen::Matrix3d& R,
                                  double gate_chi2, const Eigen::Matrix3d& H_attitude)
    requires std::is_same_v<Eskf, InsErrorEskf>
  {
    return apply(t_s, z, R, gate_chi2, Eigen::Matrix3d::Zero(), H_attitude);
  }

  /// The process-noise scale of every step from now on (re-predicted steps included).
  void set_noise_scale(double scale);
  double noise_scale() const { return noise_scale_; }

  /// Re-anchors the estimate (a lockout: the fixes agree with each other but not with it). The
  /// position (and velocity) covariance is widened by `spread_m2` and the fix applied ungated at
  /// `t_fix_s`, so the estimate moves to it with the uncertainty it then really has. The attitude
  /// error is left alone: along one line of sight a fix cannot tell it from position, and a
  /// widened attitude would take up the offset and turn the published point on its lever.
  DelayedFixResult reanchor(double t_fix_s, const Eigen::Vector3d& z_m, const Eigen::Matrix3d& R_m2,
                            const Eigen::Matrix3d& spread_m2, double over_s,
                            const Eigen::Vector3d& los_T_m = Eigen::Vector3d::Zero());

  /// Widens the position covariance by `position_m2` from now on (the INS position jumped by an
  /// unknown error: the next fix decides). Kept like a fix, so a delayed fix re-predicting
  /// through this time keeps it.
  void widen_position(const Eigen::Matrix3d& position_m2);

  /// Estimate at the last advance time.
  const Eskf& now() const { return filter_; }
  double now_s() const { return t_now_s_; }
  bool started() const { return started_; }
  /// The state at time t inside the history, predicted from the kept step before it (for the
  /// innovation of a fix at its own time).
  Eskf at(double t_s) const;

 private:
  struct Node {
    double t_s;
    StateVector x;
    StateMatrix P;
  };
  struct KeptFix {
    double t_s;
    Eigen::Vector3d z_m;
    Eigen::Matrix3d R_m2;  ///< a widening: the position covariance added
    Eigen::Matrix3d H_position, H_attitude;
    bool widen = false;
  };
  /// Re-applies a kept measurement or widening to a re-predicted filter.
  void reapply(Eskf& f, const KeptFix& k) const;
  void prune();
  DelayedFixResult apply(double t_s, const Eigen::Vector3d& z, const Eigen::Matrix3d& R, double gate_chi2,
                         const Eigen::Matrix3d& H_position, const Eigen::Matrix3d& H_attitude);

  Eskf make_filter() const;

  FilterParams params_;
  Eskf filter_;
  double noise_scale_ = 1.0;
  bool started_ = false;
  double t_now_s_ = 0;
  HistoryBuffer<Node> nodes_;     ///< state after all fixes up to and including its time
  HistoryBuffer<KeptFix> fixes_;  ///< accepted measurements inside the history, by time
};

/// The 12-state model (position only).
using DelayedFixFilter = BasicDelayedFixFilter<PositionEskf>;
/// Full mode: the 12 states and the INS attitude error.
using DelayedInsErrorFilter = BasicDelayedFixFilter<InsErrorEskf>;

extern template class BasicDelayedFixFilter<PositionEskf>;
extern template class BasicDelayedFixFilter<InsErrorEskf>;

}  // namespace rhpos::fusion
