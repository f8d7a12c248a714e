#pragma once
/// Raw-IMU mode (method.md, "Only position is corrected"): our own strapdown mechanisation of
/// $GTIMU in the tunnel frame T, with a 15-state error-state filter after J. Sola, "Quaternion
/// kinematics for the error-state Kalman filter" (2017), sections 5.3-5.4 and 6 (local angular
/// error): X = [dp, dv, dtheta, da_b, dw_b]. T is fixed to the Earth, so the mechanisation removes
/// the Earth rate from the gyros and the Coriolis term from the acceleration; gravity is WGS-84
/// normal gravity (plumb line) at the tunnel origin, in T. Position fixes and zero-velocity updates
/// correct it; the error is injected into the nominal state and reset (Sola eqs. 282-287).

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "fusion/filter_params.hpp"
#include "fusion/position_eskf.hpp"

namespace rhpos::fusion {

using Vector15d = Eigen::Matrix<double, 15, 1>;
using Matrix15d = Eigen::Matrix<double, 15, 15>;

/// WGS-84 normal gravity (Somigliana) at latitude and ellipsoidal height, m/s^2 (NIMA TR8350.2 eq. 4-1
/// with the free-air gradient of eq. 4-3 to first order).
double normal_gravity_mps2(double latitude_deg, double altitude_m);

class StrapdownFilter {
 public:
  /// `R_T_N` orients the tunnel in ENU; latitude and altitude give gravity and the Earth rate.
  StrapdownFilter(const FilterParams& params, const Eigen::Matrix3d& R_T_N, double latitude_deg, double altitude_m);

  /// Seeds the nominal state: INS origin in T, its velocity in T and the attitude R_T_I.
  void initialise(double t_s, const Eigen::Vector3d& p_T_I_m, const Eigen::Vector3d& v_T_mps,
                  const Eigen::Matrix3d& R_T_I);
  bool initialised() const { return initialised_; }
  /// Replaces the magnitude of gravity (e.g. measured at rest: it then also takes up the vertical
  /// accelerometer bias, and the simplified gravity of a test rig).
  void set_gravity_magnitude(double g_mps2) { g_T_ = g_T_.normalized() * g_mps2; }

  /// Integrates one IMU sample: angular rate (rad/s) and specific force (m/s^2) in I, held since the
  /// previous sample.
  void propagate(double t_s, const Eigen::Vector3d& gyro_I_radps, const Eigen::Vector3d& accel_I_mps2);

  /// Position of the INS origin measured at `t_meas_s` (not later than now); `lag` to now is handled
  /// to first order through the velocity. Gated with gate_chi2 (<= 0: no gate).
  FixUpdate update_position(const Eigen::Vector3d& p_T_I_m, const Eigen::Matrix3d& R_m2, double t_meas_s,
                            double gate_chi2);
  /// Zero-velocity update: the machine stands still.
  FixUpdate update_zero_velocity();

  double t_s() const { return t_s_; }
  const Eigen::Vector3d& p_T_I_m() const { return p_; }
  const Eigen::Vector3d& v_T_mps() const { return v_; }
  Eigen::Matrix3d R_T_I() const { return q_.toRotationMatrix(); }
  const Eigen::Quaterniond& q_T_I() const { return q_; }
  const Eigen::Vector3d& accel_bias_mps2() const { return ab_; }
  const Eigen::Vector3d& gyro_bias_radps() const { return wb_; }
  const Matrix15d& P() const { return P_; }
  const Eigen::Vector3d& gravity_T_mps2() const { return g_T_; }
  /// Angular rate of the last sample, bias and Earth rate removed, in I.
  const Eigen::Vector3d& rate_I_radps() const { return last_rate_I_; }

 private:
  void inject_and_reset(const Vector15d& dx);

  FilterParams params_;
  Eigen::Vector3d g_T_, w_ie_T_;
  bool initialised_ = false;
  double t_s_ = 0;
  Eigen::Vector3d p_ = Eigen::Vector3d::Zero(), v_ = Eigen::Vector3d::Zero();
  Eigen::Quaterniond q_ = Eigen::Quaterniond::Identity();
  Eigen::Vector3d ab_ = Eigen::Vector3d::Zero(), wb_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d last_rate_I_ = Eigen::Vector3d::Zero();
  Matrix15d P_ = Matrix15d::Identity();
};

}  // namespace rhpos::fusion
