#pragma once
/// Full mode's view of the INS attitude error through gravity. A LiDAR fix is a point: it cannot
/// tell an attitude error from a position error, and the INS-output model lets its position error
/// drift freely, so the attitude error stays unobservable from fixes (its std does not shrink over
/// a whole S-curve drive). The raw accelerometers of $GTIMU see it: over a window the mean specific
/// force in T equals the INS point's change of velocity less gravity, s_T = dv/dt - g_T, and the
/// INS attitude turns the measured force by its own error: R_T_I(ins) f_I = s_T + [s_T]x dtheta.
/// So z = mean(R_T_I(ins) f_I) - s_T measures the tilt part of dtheta (heading stays with the fixes).
/// This is a measurement only: the filter is still driven by the INS output, not by the IMU.

#include <optional>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "fusion/ins_track.hpp"

namespace rhpos::fusion {

struct AttitudeMeasurement {
  double t_s = 0;  ///< the end of the window
  Eigen::Vector3d z = Eigen::Vector3d::Zero();
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Matrix3d H_attitude = Eigen::Matrix3d::Zero();  ///< z = H_attitude dtheta + noise
};

class GravityTilt {
 public:
  /// `gravity_T_mps2`: gravity in T (down); `R_I_B`: the INS mounting; `sigma_mps2`: std of a
  /// window's mean specific force against the INS velocity change (accelerometer noise, velocity
  /// rounding, vibration); `window_s`: the averaging window.
  GravityTilt(const Eigen::Vector3d& gravity_T_mps2 = {0, 0, -9.80665},
              const Eigen::Matrix3d& R_I_B = Eigen::Matrix3d::Identity(), double sigma_mps2 = 0.005,
              double window_s = 0.1);

  /// One accelerometer sample (specific force in I, m/s^2, held since the previous sample) with the
  /// INS interpolated to its time. A measurement when a window closes.
  std::optional<AttitudeMeasurement> add(double t_s, const Eigen::Vector3d& f_I_mps2, const InsState& ins);
  void reset() { started_ = false; }

 private:
  Eigen::Vector3d g_T_;
  Eigen::Matrix3d R_B_I_;
  double sigma_mps2_, window_s_;
  bool started_ = false;
  double t_start_s_ = 0, t_last_s_ = 0;
  Eigen::Vector3d v_start_T_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d force_integral_T_ = Eigen::Vector3d::Zero();  ///< sum of R_T_I f dt
};

}  // namespace rhpos::fusion
