#pragma once
/// Time alignment of LiDAR fixes (method.md, "No time alignment"): a fix describes the scan's time
/// and arrives tens of milliseconds later. The filter keeps its states at the recent INS sample
/// times; a fix is applied at its own time and the correction is carried forward to now by
/// re-predicting through the kept steps (and re-applying any later fixes).

#include <cstdint>

#include <Eigen/Core>

#include "fusion/history_buffer.hpp"
#include "fusion/position_eskf.hpp"

namespace rhpos::fusion {

/// kLidarOnly: the INS was silent, the fix was published alone (the filter did not take it).
enum class FixOutcome : uint8_t { kAccepted, kRejectedGate, kTooOld, kInFuture, kBadCovariance, kLidarOnly };

struct DelayedFixResult {
  FixOutcome outcome = FixOutcome::kTooOld;
  double nis = 0;
};

class DelayedFixFilter {
 public:
  explicit DelayedFixFilter(const FilterParams& params = {});

  void reset();
  /// Predicts the filter to `t_s` (an INS sample time, increasing) and keeps the state.
  void advance_to(double t_s);
  /// Applies z = p_lidar(t_fix) - p_ins(t_fix) at t_fix. t_fix older than the history is refused;
  /// t_fix later than the last advance is refused too (the INS must cover the fix time).
  /// `gate_chi2` <= 0 opens the gate (the first fix, when the INS alone may be far off).
  DelayedFixResult apply_fix(double t_fix_s, const Eigen::Vector3d& z_m, const Eigen::Matrix3d& R_m2,
                             double gate_chi2);

  /// Estimate at the last advance time.
  const PositionEskf& now() const { return filter_; }
  double now_s() const { return t_now_s_; }
  bool started() const { return started_; }
  /// The state at time t inside the history, predicted from the kept step before it (for the
  /// innovation of a fix at its own time).
  PositionEskf at(double t_s) const;

 private:
  struct Node {
    double t_s;
    Vector12d x;
    Matrix12d P;
  };
  struct KeptFix {
    double t_s;
    Eigen::Vector3d z_m;
    Eigen::Matrix3d R_m2;
  };
  void prune();

  FilterParams params_;
  PositionEskf filter_;
  bool started_ = false;
  double t_now_s_ = 0;
  HistoryBuffer<Node> nodes_;     ///< state after all fixes up to and including its time
  HistoryBuffer<KeptFix> fixes_;  ///< accepted fixes inside the history, by time
};

}  // namespace rhpos::fusion
