#pragma once
/// The INS reports its position rounded: $GPFPD gives latitude and longitude to 1e-7 degree
/// (1.1 cm north, 0.9 cm east at 34 degrees) and height to 1 cm, a uniform error of 3 mm std per
/// axis that changes at every sample; its velocity (1 mm/s) and attitude (0.001 degree) are far
/// finer. Every output of an INS-driven filter carries that rounding. This complementary filter
/// integrates the reported velocity of the INS point and pulls the result towards the reported
/// position with time constant `time_constant_s`: the rounding averages out over the time constant,
/// while the position keeps no lag (the velocity carries the motion) and follows the INS's own slow
/// error exactly (the INS's velocity error is the rate of its position error).

#include <Eigen/Core>

#include "fusion/ins_track.hpp"

namespace rhpos::fusion {

class InsPositionSmoother {
 public:
  /// `lever_B_m`: the INS origin in B (the velocity is that point's); a time constant <= 0 passes
  /// the samples through. A gap longer than `max_gap_s` restarts from the reported position.
  explicit InsPositionSmoother(double time_constant_s = 1.0, const Eigen::Vector3d& lever_B_m = Eigen::Vector3d::Zero(),
                               double max_gap_s = 0.5)
      : time_constant_s_(time_constant_s), max_gap_s_(max_gap_s), lever_B_m_(lever_B_m) {}

  /// A reported position this far from the one its velocity predicts is a step of the INS (a
  /// re-alignment), not rounding: it is passed through at once, never smoothed into a ramp that
  /// would look like motion, and reported by jumped(). <= 0: no detection.
  void set_jump_threshold(double jump_m) { jump_m_ = jump_m; }
  /// The step the last sample made (zero when it made none).
  const Eigen::Vector3d& jumped() const { return jump_T_m_; }

  /// The sample with its body origin smoothed (attitude and velocity unchanged). Without a
  /// reported velocity there is nothing to carry the motion: the sample passes and the filter restarts.
  InsState smooth(const InsState& sample, bool has_velocity = true);
  void reset() { started_ = false; }

 private:
  double time_constant_s_;
  double max_gap_s_;
  double jump_m_ = 0;
  Eigen::Vector3d jump_T_m_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d lever_B_m_;
  bool started_ = false;
  double t_s_ = 0;
  Eigen::Vector3d p_T_I_m_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d v_T_mps_ = Eigen::Vector3d::Zero();
};

}  // namespace rhpos::fusion
