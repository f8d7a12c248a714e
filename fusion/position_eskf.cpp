#include "fusion/position_eskf.hpp"

#include <cmath>

#include <Eigen/Cholesky>

namespace rhpos::fusion {

namespace {

/// (e^x - 1) / x, exact near 0.
double phi1(double x) { return std::abs(x) < 1e-5 ? 1.0 + x / 2.0 + x * x / 6.0 : std::expm1(x) / x; }
/// (e^x - 1 - x) / x^2, exact near 0.
double phi2(double x) {
  return std::abs(x) < 1e-4 ? 0.5 + x / 6.0 + x * x / 24.0 : (std::expm1(x) - x) / (x * x);
}

}  // namespace

PositionEskf::PositionEskf(const FilterParams& params)
    : params_(params), tau_per_s_(-1.0 / params.accel_correlation_time_s) {
  reset();
}

void PositionEskf::reset() {
  x_.setZero();
  P_.setZero();
  const double sp = params_.initial_position_sigma_m, sv = params_.initial_velocity_sigma_mps;
  // Steady state of the Gauss-Markov process: sigma^2 T_c / 2.
  const double sa2 = params_.accel_error_sigma_mps2 * params_.accel_error_sigma_mps2 *
                     params_.accel_correlation_time_s / 2.0;
  const double sb = params_.accel_bias_sigma_mps2;
  for (int i = 0; i < 3; ++i) {
    P_(i, i) = sp * sp;
    P_(3 + i, 3 + i) = sv * sv;
    P_(6 + i, 6 + i) = sa2;
    P_(9 + i, 9 + i) = sb * sb;
  }
  cached_dt_s_ = -1;
}

Matrix12d PositionEskf::transition(double dt) const {
  // Per axis, exp(Phi dt) of p' = v, v' = a + a0, a' = tau a, a0' = 0.
  const double x = tau_per_s_ * dt;
  const double e = std::exp(x);
  const double v_from_a = dt * phi1(x), p_from_a = dt * dt * phi2(x);
  Matrix12d F = Matrix12d::Identity();
  const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
  F.block<3, 3>(0, 3) = dt * I;
  F.block<3, 3>(0, 6) = p_from_a * I;
  F.block<3, 3>(0, 9) = 0.5 * dt * dt * I;
  F.block<3, 3>(3, 6) = v_from_a * I;
  F.block<3, 3>(3, 9) = dt * I;
  F.block<3, 3>(6, 6) = e * I;
  return F;
}

Matrix12d PositionEskf::process_noise(double dt) const {
  // White noise q_a on a' and q_v on v' integrated over dt (tau dt << 1 over one step):
  // the continuous white-jerk model plus a velocity random walk.
  const double qa = noise_scale_ * params_.accel_error_sigma_mps2 * params_.accel_error_sigma_mps2;
  const double qv =
      noise_scale_ * params_.velocity_error_sigma_mps_per_sqrt_s * params_.velocity_error_sigma_mps_per_sqrt_s;
  const double d2 = dt * dt, d3 = d2 * dt, d4 = d3 * dt, d5 = d4 * dt;
  const double aa = qa * dt, va = qa * d2 / 2.0, pa = qa * d3 / 6.0;
  const double vv = qa * d3 / 3.0 + qv * dt, pv = qa * d4 / 8.0 + qv * d2 / 2.0, pp = qa * d5 / 20.0 + qv * d3 / 3.0;
  Matrix12d Q = Matrix12d::Zero();
  for (int i = 0; i < 3; ++i) {
    Q(i, i) = pp;
    Q(i, 3 + i) = Q(3 + i, i) = pv;
    Q(i, 6 + i) = Q(6 + i, i) = pa;
    Q(3 + i, 3 + i) = vv;
    Q(3 + i, 6 + i) = Q(6 + i, 3 + i) = va;
    Q(6 + i, 6 + i) = aa;
  }
  return Q;
}

void PositionEskf::set_noise_scale(double scale) {
  if (scale == noise_scale_) return;
  noise_scale_ = scale;
  cached_dt_s_ = -1;
}

void PositionEskf::predict(double dt_s) {
  if (!(dt_s > 0)) return;
  if (dt_s != cached_dt_s_) {
    cached_F_ = transition(dt_s);
    cached_Q_ = process_noise(dt_s);
    cached_dt_s_ = dt_s;
  }
  x_ = cached_F_ * x_;
  P_ = cached_F_ * P_ * cached_F_.transpose() + cached_Q_;
}

void PositionEskf::predict_paper(double M) {
  if (!(M > 0)) return;
  // Eq. 18: Phi has dp' = dv, dv' = da + da0, da' = tau da; eq. 20: F = M Phi + I.
  Matrix12d F = Matrix12d::Identity();
  const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
  F.block<3, 3>(0, 3) = M * I;
  F.block<3, 3>(3, 6) = M * I;
  F.block<3, 3>(3, 9) = M * I;
  F.block<3, 3>(6, 6) = (1.0 + M * tau_per_s_) * I;
  // Eq. 21: Q = M^2 E[G G^T]; G drives only da, with sigma w, w ~ N(0, 1).
  Matrix12d Q = Matrix12d::Zero();
  const double s = params_.accel_error_sigma_mps2;
  Q.block<3, 3>(6, 6) = M * M * s * s * I;
  x_ = F * x_;  // eq. 24 (the noise has zero mean)
  P_ = F * P_ * F.transpose() + Q;  // eq. 25
}

double PositionEskf::nis(const Eigen::Vector3d& z, const Eigen::Matrix3d& R) const {
  const Eigen::Vector3d y = z - x_.head<3>();
  const Eigen::Matrix3d S = P_.topLeftCorner<3, 3>() + R;
  return y.dot(S.ldlt().solve(y));
}

FixUpdate PositionEskf::update(const Eigen::Vector3d& z, const Eigen::Matrix3d& R, double gate_chi2, bool joseph) {
  FixUpdate out;
  const Eigen::Vector3d y = z - x_.head<3>();  // Z - H X^-
  const Eigen::Matrix3d S = P_.topLeftCorner<3, 3>() + R;
  const Eigen::LLT<Eigen::Matrix3d> llt(S);
  if (llt.info() != Eigen::Success) return out;
  out.nis = y.dot(llt.solve(y));
  if (gate_chi2 > 0 && !(out.nis <= gate_chi2)) return out;
  // Eq. 26: K = P H^T S^-1; H picks the position block.
  const Eigen::Matrix<double, 12, 3> PHt = P_.leftCols<3>();
  const Eigen::Matrix<double, 12, 3> K = llt.solve(PHt.transpose()).transpose();
  x_ += K * y;  // eq. 27
  if (joseph) {
    Matrix12d IKH = Matrix12d::Identity();
    IKH.leftCols<3>() -= K;
    P_ = IKH * P_ * IKH.transpose() + K * R * K.transpose();
  } else {
    P_ -= K * PHt.transpose();  // eq. 28
  }
  P_ = 0.5 * (P_ + P_.transpose());
  out.accepted = true;
  return out;
}

}  // namespace rhpos::fusion
