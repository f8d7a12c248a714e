#pragma once
/// Rig health: is every unit still where its extrinsics say? On each fix the perception stage hands
/// it, each unit's own known-radius sphere centre (UnitUsage, measured by the extraction from the
/// unit's returns near the sphere) is compared with each other unit's centre from the same frame,
/// all in the body frame, so the machine's motion and the INS do not enter. A rock that knocks a
/// unit by 0.5 degree moves its centre by 5-9 cm at the target's 6-10 m. One frame's centres of a
/// unit with one or two rings on the target scatter by centimetres, so each pair's differences are
/// averaged over the last `unit_moved_after_s` (information-weighted): a unit in place averages to
/// within its covariance, a knocked one to its offset. A unit whose mean disagrees, beyond both
/// chi-square and `unit_disagreement_floor_m`, with every unit it was compared with is
/// "disagreeing" (the stage withholds the fixes that hold its points); disagreeing for half that
/// time on end, it is flagged moved and the stage leaves it out of the frames, so the fixes come
/// from the units still where they belong. The flag holds until rhposd starts again with the unit
/// re-commissioned: a knocked unit does not move back by itself.
///
/// With two units seeing the target, a disagreement cannot say which one moved: both are flagged,
/// no fix is made from them, and the pose goes on by dead reckoning, not valid once fixes time out.
/// With three, the moved unit is the one that disagrees with every other while they agree.

#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include <Eigen/Core>

#include "perception/target_fix.hpp"
#include "perception/target_params.hpp"

namespace rhpos::perception {

/// One unit's rig health.
struct UnitAgreementStatus {
  bool moved = false;             ///< flagged: left out of the frames
  bool disagreeing = false;       ///< over the last window it disagrees with every unit it was compared with
  bool compared_now = false;      ///< it was compared in the last check
  double disagreement_m = -1;     ///< |mean own centre - the other's| over the window (largest pair), -1: none yet
  double disagreement_sigmas = 0; ///< the same as a Mahalanobis distance (sqrt of chi-square, 3 dof)
  double disagreeing_since_s = 0; ///< start of the current run of disagreement
  double last_disagreed_s = -1e300;
  uint64_t comparisons = 0, disagreements = 0;
};

class UnitAgreement {
 public:
  UnitAgreement(const TargetParams& params, size_t units);

  /// Compares the own centres of the fix's units (TargetFix::units, refined mode) pair by pair;
  /// `scan_units[k]` is the configured unit of the frame's k-th scan. True when a unit was flagged
  /// moved by it.
  bool check(const TargetFix& fix, std::span<const int> scan_units);
  bool moved(int unit) const { return unit >= 0 && static_cast<size_t>(unit) < status_.size() && status_[unit].moved; }
  /// Bit u set: unit u is flagged moved.
  uint32_t moved_mask() const;
  const std::vector<UnitAgreementStatus>& status() const { return status_; }

 private:
  /// One comparison of a pair: the difference of their centres and its information matrix.
  struct Sample {
    double t_s = 0;
    Eigen::Vector3d d_m = Eigen::Vector3d::Zero();
    Eigen::Matrix3d info = Eigen::Matrix3d::Zero();
  };
  static constexpr size_t kWindowSamples = 32;
  struct PairWindow {
    std::array<Sample, kWindowSamples> samples{};
    size_t next = 0, count = 0;
  };
  PairWindow& pair(size_t a, size_t b) { return pairs_[a * status_.size() + b]; }

  TargetParams params_;
  std::vector<UnitAgreementStatus> status_;
  std::vector<PairWindow> pairs_;  ///< by (a, b), a < b: d = centre(a) - centre(b)
};

}  // namespace rhpos::perception
