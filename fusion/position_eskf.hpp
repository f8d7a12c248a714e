#pragma once
/// The 12-state error-state filter of method.md step 7 (paper eqs. 15-29, errata applied).
/// State X = [dp, dv, da, da0] (x, y, z each): the INS position error in the tunnel frame T,
/// its rate, a first-order Gauss-Markov acceleration error and a constant acceleration bias, so
/// that the true position is p_ins + dp (eq. 29). The estimate is the correction applied to every
/// later INS output (errata 6); the model is linear, so the ESKF reset leaves P unchanged and the
/// estimate simply propagates with F.

#include <Eigen/Core>

#include "fusion/filter_params.hpp"

namespace rhpos::fusion {

using Vector12d = Eigen::Matrix<double, 12, 1>;
using Matrix12d = Eigen::Matrix<double, 12, 12>;

/// Outcome of one position fix.
struct FixUpdate {
  bool accepted = false;
  double nis = 0;  ///< normalised innovation squared, chi-square with 3 dof when consistent
};

class PositionEskf {
 public:
  explicit PositionEskf(const FilterParams& params = {});

  /// Zero error, initial covariance from the parameters.
  void reset();

  /// Full mode: exact transition exp(Phi dt) and the integrated continuous noise.
  void predict(double dt_s);
  /// Paper mode (eqs. 19-21, 24-25): F = I + M Phi, Q = M^2 E[G G^T], M the LiDAR interval.
  void predict_paper(double M_s);

  /// Eqs. 22-28 with Z = p_lidar - p_ins, H = [I 0 0 0]. A fix whose NIS exceeds gate_chi2 is
  /// rejected and leaves the state untouched; gate_chi2 <= 0 accepts every fix. `joseph` selects
  /// the Joseph form of eq. 28 (numerically symmetric); the paper writes P - K H P.
  FixUpdate update(const Eigen::Vector3d& z_m, const Eigen::Matrix3d& R_m2, double gate_chi2,
                   bool joseph = true);

  /// NIS of a fix without applying it.
  double nis(const Eigen::Vector3d& z_m, const Eigen::Matrix3d& R_m2) const;

  Eigen::Vector3d position_error_m() const { return x_.head<3>(); }
  Eigen::Vector3d velocity_error_mps() const { return x_.segment<3>(3); }
  Eigen::Matrix3d position_cov_m2() const { return P_.topLeftCorner<3, 3>(); }

  const Vector12d& x() const { return x_; }
  const Matrix12d& P() const { return P_; }
  void set_state(const Vector12d& x, const Matrix12d& P) {
    x_ = x;
    P_ = P;
  }
  const FilterParams& params() const { return params_; }

  /// Scales the full mode's process noise (variance): the INS error level as estimated online
  /// (fusion/noise_adapter.hpp). 1 is the configured level. Paper mode's Q is not scaled.
  void set_noise_scale(double scale);
  double noise_scale() const { return noise_scale_; }

  /// Transition of the full mode over dt (exposed for tests).
  Matrix12d transition(double dt_s) const;
  /// Discrete process noise of the full mode over dt.
  Matrix12d process_noise(double dt_s) const;

 private:
  FilterParams params_;
  double tau_per_s_;  ///< errata 4: tau = -1/T_c
  double noise_scale_ = 1.0;
  Vector12d x_ = Vector12d::Zero();
  Matrix12d P_ = Matrix12d::Identity();
  // The INS rate is nearly constant: the transition and noise of the last dt are reused.
  double cached_dt_s_ = -1;
  Matrix12d cached_F_, cached_Q_;
};

}  // namespace rhpos::fusion
