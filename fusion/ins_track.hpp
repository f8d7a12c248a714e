#pragma once
/// The recent INS solution in the tunnel frame, so that a LiDAR fix meets the INS interpolated to
/// the fix's own time, never "the latest sample" (frames.md, Time).

#include <optional>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "fusion/history_buffer.hpp"

namespace rhpos::fusion {

/// One INS sample brought into T (eqs. 10-14): the body origin and the body attitude.
struct InsState {
  double t_s = 0;
  Eigen::Vector3d p_T_B_m = Eigen::Vector3d::Zero();  ///< body origin in T
  Eigen::Quaterniond q_T_B = Eigen::Quaterniond::Identity();
  Eigen::Vector3d v_T_mps = Eigen::Vector3d::Zero();
};

class InsTrack {
 public:
  /// Sized for `keep_s` of samples at up to 400 Hz, so steady state never allocates.
  explicit InsTrack(double keep_s = 2.0) : keep_s_(keep_s) { samples_.reserve(static_cast<size_t>(keep_s * 400.0) + 16); }
  /// Appends a sample; samples not newer than the last are ignored (returns false).
  bool push(const InsState& s);
  /// Position linear, attitude slerp between the two samples around t; nullopt outside the kept span
  /// (a little extrapolation, up to `max_extrapolation_s`, is allowed past the newest sample).
  std::optional<InsState> at(double t_s, double max_extrapolation_s = 0.0) const;
  const InsState* latest() const { return samples_.empty() ? nullptr : &samples_.back(); }
  size_t size() const { return samples_.size(); }
  /// The i-th kept sample, oldest first.
  const InsState& operator[](size_t i) const { return samples_[i]; }
  bool empty() const { return samples_.empty(); }
  void clear() { samples_.clear(); }

 private:
  double keep_s_;
  HistoryBuffer<InsState> samples_;
};

}  // namespace rhpos::fusion
