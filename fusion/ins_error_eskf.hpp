#pragma once
/// Full mode's error model of the INS output: the paper's 12 states (method.md step 7) plus the
/// attitude error of the INS, X = [dp, dv, da, da0, dtheta]. A LiDAR fix is formed with the INS
/// attitude (eqs. 8-9: p = target - R_T_B c_B), so it carries the same attitude error as the INS
/// itself: range x angle, slowly varying, which a position-only model cannot tell from its own
/// position error and which therefore stays in every output. Here the fix is modelled as
/// z = p_lidar - p_ins = dp - [u]x dtheta, with u = R_T_B c_B the line of sight to the target in
/// T, and R_true = exp([dtheta]x) R_ins (a small rotation in T). The line of sight changes as the
/// machine drives and turns, which separates the two. The attitude error is a random constant with a
/// slow random walk (bias instability of a fibre-optic INS); it is not coupled to the position
/// error because the INS's own mechanisation, not ours, turns its attitude into its position.

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "fusion/filter_params.hpp"
#include "fusion/ins_track.hpp"
#include "fusion/position_eskf.hpp"

namespace rhpos::fusion {

using Vector15d = Eigen::Matrix<double, 15, 1>;
using Matrix15d = Eigen::Matrix<double, 15, 15>;

class InsErrorEskf {
 public:
  explicit InsErrorEskf(const FilterParams& params = {});

  /// Zero error, initial covariance from the parameters.
  void reset();
  /// Exact transition of the 12 position states (as PositionEskf::predict) and the attitude walk.
  void predict(double dt_s);

  /// z = p_lidar - p_ins at the fix time, `los_T_m` = R_T_B c_B (the INS attitude's line of sight
  /// to the target); a zero line of sight makes it a position-only update. NIS above gate_chi2
  /// (> 0) rejects the fix and leaves the state untouched.
  FixUpdate update(const Eigen::Vector3d& z_m, const Eigen::Matrix3d& R_m2, double gate_chi2,
                   const Eigen::Vector3d& los_T_m);
  double nis(const Eigen::Vector3d& z_m, const Eigen::Matrix3d& R_m2, const Eigen::Vector3d& los_T_m) const;
  /// Any 3-D measurement of the error, z = H_position dp + H_attitude dtheta + noise (a fix, or
  /// the tilt seen in the specific force: GravityTilt).
  FixUpdate update(const Eigen::Vector3d& z, const Eigen::Matrix3d& R, double gate_chi2,
                   const Eigen::Matrix3d& H_position, const Eigen::Matrix3d& H_attitude);

  /// The INS sample with the estimated error removed: position, velocity and attitude.
  InsState corrected(const InsState& ins) const;

  Eigen::Vector3d position_error_m() const { return x_.head<3>(); }
  Eigen::Vector3d velocity_error_mps() const { return x_.segment<3>(3); }
  Eigen::Vector3d attitude_error_rad() const { return x_.segment<3>(12); }
  Eigen::Matrix3d position_cov_m2() const { return P_.topLeftCorner<3, 3>(); }
  Eigen::Matrix3d attitude_cov_rad2() const { return P_.bottomRightCorner<3, 3>(); }

  const Vector15d& x() const { return x_; }
  const Matrix15d& P() const { return P_; }
  void set_state(const Vector15d& x, const Matrix15d& P) {
    x_ = x;
    P_ = P;
  }
  const FilterParams& params() const { return params_; }

  /// Scales the process noise of the 12 position states (PositionEskf::set_noise_scale).
  void set_noise_scale(double scale);
  double noise_scale() const { return position_model_.noise_scale(); }

  /// Measurement matrix of a fix with line of sight u: [I 0 0 0 -[u]x].
  static Eigen::Matrix<double, 3, 15> fix_jacobian(const Eigen::Vector3d& los_T_m);
  /// [v]x, the matrix of v.cross(.).
  static Eigen::Matrix3d skew(const Eigen::Vector3d& v);

 private:
  FilterParams params_;
  PositionEskf position_model_;  ///< the 12-state transition and noise
  Vector15d x_ = Vector15d::Zero();
  Matrix15d P_ = Matrix15d::Identity();
  double cached_dt_s_ = -1;
  Matrix15d cached_F_, cached_Q_;
};

}  // namespace rhpos::fusion
