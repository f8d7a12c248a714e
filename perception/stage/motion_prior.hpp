#pragma once
/// What the perception stage needs from the navigation filter: the body's estimated motion, for
/// the range gate's tunnel axes, motion compensation, the prediction and the tracking gate.
///
/// Plain numbers only (trivially copyable): rhposd hands it from the ESKF thread to the perception
/// thread whole, through a sequence lock, so the stage reads there exactly what `rhpos replay`
/// hands it inline.

#include <array>
#include <cstddef>
#include <type_traits>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "perception/target_fix.hpp"

namespace rhpos::perception {

/// The body at one instant in the tunnel frame T.
struct BodyState {
  double t_s = 0;
  Eigen::Vector3d p_T_B_m = Eigen::Vector3d::Zero();  ///< body origin
  Eigen::Quaterniond q_T_B = Eigen::Quaterniond::Identity();
  Eigen::Vector3d v_T_mps = Eigen::Vector3d::Zero();
};

struct MotionPrior {
  bool valid = false;    ///< an estimate exists (at least one navigation sample)
  bool located = false;  ///< a fix was accepted (the position is then centimetre-good)
  // The corrected body state at t_s (see state()).
  double t_s = 0;
  std::array<double, 3> p_T_B_m{};
  std::array<double, 4> q_T_B_wxyz{1, 0, 0, 0};
  std::array<double, 3> v_T_mps{};
  std::array<double, 3> angular_rate_B_radps{};
  double position_std_m = 1e9;  ///< 3-D standard deviation of the position
  std::array<double, 3> target_T_m{};  ///< the active target
  /// Every surveyed target the fix chain knows (survey + anchor), active first: after a target is
  /// taken down the next one must be predicted and gated too, or its fixes are refused.
  static constexpr size_t kMaxTargets = 8;
  std::array<std::array<double, 3>, kMaxTargets> targets_T_m{};
  std::array<int, kMaxTargets> target_index{};  ///< survey index of each entry (trackers are per target)
  size_t target_count = 0;                      ///< 0: only target_T_m is known
  /// The navigation solution's recent poses, oldest first, for de-skewing each point at its own
  /// time. Positions are integrated from the reported velocity (the reported position is rounded
  /// to about a centimetre; its velocity to a millimetre per second), relative to the newest.
  static constexpr size_t kRecentPoses = 48;
  std::array<PoseSample, kRecentPoses> recent{};
  size_t recent_count = 0;

  BodyState state() const;
  void set_state(const BodyState& s);
  Eigen::Vector3d angular_rate() const { return {angular_rate_B_radps[0], angular_rate_B_radps[1], angular_rate_B_radps[2]}; }
  /// The state moved to t with the velocity and the turn rate (t a fraction of a second away).
  BodyState at(double t_s) const;
};
static_assert(std::is_trivially_copyable_v<MotionPrior>, "MotionPrior crosses threads through a seqlock");

inline Eigen::Vector3d vector(const std::array<double, 3>& a) { return {a[0], a[1], a[2]}; }
inline std::array<double, 3> array(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }

}  // namespace rhpos::perception
