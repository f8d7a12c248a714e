#include "fusion/ins_error_eskf.hpp"

#include <cmath>

#include <Eigen/Cholesky>

#include "fusion/frames.hpp"

namespace rhpos::fusion {

Eigen::Matrix3d InsErrorEskf::skew(const Eigen::Vector3d& w) {
  Eigen::Matrix3d S;
  S << 0, -w.z(), w.y(), w.z(), 0, -w.x(), -w.y(), w.x(), 0;
  return S;
}

InsErrorEskf::InsErrorEskf(const FilterParams& params) : params_(params), position_model_(params) { reset(); }

void InsErrorEskf::reset() {
  x_.setZero();
  P_.setZero();
  P_.topLeftCorner<12, 12>() = position_model_.P();  // PositionEskf's reset covariance
  const double s = params_.attitude_error_sigma_deg * kDegToRad;
  P_.bottomRightCorner<3, 3>() = s * s * Eigen::Matrix3d::Identity();
  cached_dt_s_ = -1;
}

void InsErrorEskf::set_noise_scale(double scale) {
  if (scale == position_model_.noise_scale()) return;
  position_model_.set_noise_scale(scale);
  cached_dt_s_ = -1;
}

void InsErrorEskf::predict(double dt_s) {
  if (!(dt_s > 0)) return;
  if (dt_s != cached_dt_s_) {
    cached_F_.setIdentity();
    cached_F_.topLeftCorner<12, 12>() = position_model_.transition(dt_s);
    cached_Q_.setZero();
    cached_Q_.topLeftCorner<12, 12>() = position_model_.process_noise(dt_s);
    const double w = params_.attitude_error_walk_deg_per_sqrt_s * kDegToRad;
    cached_Q_.bottomRightCorner<3, 3>() = w * w * dt_s * Eigen::Matrix3d::Identity();
    cached_dt_s_ = dt_s;
  }
  // The attitude block is the identity and uncoupled: only the 12 x 12 part needs the product.
  x_.head<12>() = cached_F_.topLeftCorner<12, 12>() * x_.head<12>();
  const Eigen::Matrix<double, 12, 12> F12 = cached_F_.topLeftCorner<12, 12>();
  P_.topLeftCorner<12, 12>() = F12 * P_.topLeftCorner<12, 12>() * F12.transpose();
  P_.topRightCorner<12, 3>() = F12 * P_.topRightCorner<12, 3>();
  P_.bottomLeftCorner<3, 12>() = P_.topRightCorner<12, 3>().transpose();
  P_ += cached_Q_;
}

Eigen::Matrix<double, 3, 15> InsErrorEskf::fix_jacobian(const Eigen::Vector3d& u) {
  Eigen::Matrix<double, 3, 15> H = Eigen::Matrix<double, 3, 15>::Zero();
  H.leftCols<3>().setIdentity();
  H.rightCols<3>() = -skew(u);
  return H;
}

double InsErrorEskf::nis(const Eigen::Vector3d& z, const Eigen::Matrix3d& R, const Eigen::Vector3d& u) const {
  const Eigen::Matrix<double, 3, 15> H = fix_jacobian(u);
  const Eigen::Vector3d y = z - H * x_;
  const Eigen::Matrix3d S = H * P_ * H.transpose() + R;
  return y.dot(S.ldlt().solve(y));
}

FixUpdate InsErrorEskf::update(const Eigen::Vector3d& z, const Eigen::Matrix3d& R, double gate_chi2,
                               const Eigen::Vector3d& u) {
  return update(z, R, gate_chi2, Eigen::Matrix3d::Identity(), -skew(u));
}

FixUpdate InsErrorEskf::update(const Eigen::Vector3d& z, const Eigen::Matrix3d& R, double gate_chi2,
                               const Eigen::Matrix3d& H_position, const Eigen::Matrix3d& H_attitude) {
  FixUpdate out;
  Eigen::Matrix<double, 3, 15> H = Eigen::Matrix<double, 3, 15>::Zero();
  H.leftCols<3>() = H_position;
  H.rightCols<3>() = H_attitude;
  const Eigen::Vector3d y = z - H * x_;
  const Eigen::Matrix<double, 15, 3> PHt = P_ * H.transpose();
  const Eigen::Matrix3d S = H * PHt + R;
  const Eigen::LLT<Eigen::Matrix3d> llt(S);
  if (llt.info() != Eigen::Success) return out;
  out.nis = y.dot(llt.solve(y));
  if (gate_chi2 > 0 && !(out.nis <= gate_chi2)) return out;
  const Eigen::Matrix<double, 15, 3> K = llt.solve(PHt.transpose()).transpose();
  x_ += K * y;
  // P - K S K^T (= P - K H P for the optimal gain): a tenth of the Joseph form's products at 15
  // states, symmetric by construction. The model is linear, so the reset leaves P unchanged (the
  // estimate is the correction applied to every later INS output, as in the 12-state filter).
  P_ -= K * PHt.transpose();
  P_ = 0.5 * (P_ + P_.transpose());
  out.accepted = true;
  return out;
}

InsState InsErrorEskf::corrected(const InsState& ins) const {
  InsState c = ins;
  c.p_T_B_m += position_error_m();
  c.v_T_mps += velocity_error_mps();
  const Eigen::Vector3d th = attitude_error_rad();
  const double a = th.norm();
  if (a > 0) c.q_T_B = (Eigen::Quaterniond(Eigen::AngleAxisd(a, th / a)) * ins.q_T_B).normalized();
  return c;
}

}  // namespace rhpos::fusion
