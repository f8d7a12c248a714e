#include "fusion/strapdown.hpp"

#include <cmath>

#include <Eigen/Cholesky>

#include "fusion/frames.hpp"

namespace rhpos::fusion {

namespace {

constexpr double kEarthRateRadps = 7.292115e-5;  // WGS-84 omega

Eigen::Matrix3d skew(const Eigen::Vector3d& w) {
  Eigen::Matrix3d S;
  S << 0, -w.z(), w.y(), w.z(), 0, -w.x(), -w.y(), w.x(), 0;
  return S;
}

Eigen::Quaterniond quat_exp(const Eigen::Vector3d& theta) {
  const double a = theta.norm();
  if (a < 1e-12) return Eigen::Quaterniond(1, theta.x() / 2, theta.y() / 2, theta.z() / 2).normalized();
  return Eigen::Quaterniond(Eigen::AngleAxisd(a, theta / a));
}

}  // namespace

double normal_gravity_mps2(double latitude_deg, double altitude_m) {
  // Somigliana with WGS-84 constants: gamma_e = 9.7803253359, k = 0.00193185265241.
  const double s2 = std::pow(std::sin(latitude_deg * kDegToRad), 2);
  const double gamma = 9.7803253359 * (1 + 0.00193185265241 * s2) / std::sqrt(1 - kWgs84E2 * s2);
  return gamma - 3.086e-6 * altitude_m;  // free-air gradient
}

StrapdownFilter::StrapdownFilter(const FilterParams& params, const Eigen::Matrix3d& R_T_N, double latitude_deg,
                                 double altitude_m)
    : params_(params) {
  g_T_ = R_T_N * Eigen::Vector3d(0, 0, -normal_gravity_mps2(latitude_deg, altitude_m));
  const double lat = latitude_deg * kDegToRad;
  w_ie_T_ = R_T_N * Eigen::Vector3d(0, kEarthRateRadps * std::cos(lat), kEarthRateRadps * std::sin(lat));
}

void StrapdownFilter::initialise(double t_s, const Eigen::Vector3d& p, const Eigen::Vector3d& v,
                                 const Eigen::Matrix3d& R_T_I) {
  t_s_ = t_s;
  p_ = p;
  v_ = v;
  q_ = Eigen::Quaterniond(R_T_I).normalized();
  ab_.setZero();
  wb_.setZero();
  P_.setZero();
  const double sp = params_.initial_position_sigma_m, sv = params_.initial_velocity_sigma_mps;
  const double st = 0.05 * kDegToRad;  // the INS's own alignment seeds the attitude
  const double sab = params_.accel_bias_sigma_mps2, swb = params_.gyro_bias_sigma_dps * kDegToRad;
  for (int i = 0; i < 3; ++i) {
    P_(i, i) = sp * sp;
    P_(3 + i, 3 + i) = sv * sv;
    P_(6 + i, 6 + i) = st * st;
    P_(9 + i, 9 + i) = sab * sab;
    P_(12 + i, 12 + i) = swb * swb;
  }
  initialised_ = true;
}

void StrapdownFilter::propagate(double t_s, const Eigen::Vector3d& gyro, const Eigen::Vector3d& accel) {
  if (!initialised_) return;
  const double dt = t_s - t_s_;
  if (!(dt > 0) || dt > 1.0) {
    t_s_ = t_s;
    return;
  }
  t_s_ = t_s;
  const Eigen::Matrix3d R = q_.toRotationMatrix();
  const Eigen::Vector3d w = gyro - wb_ - R.transpose() * w_ie_T_;
  const Eigen::Vector3d f = accel - ab_;
  const Eigen::Vector3d a = R * f + g_T_ - 2.0 * w_ie_T_.cross(v_);
  p_ += v_ * dt + 0.5 * a * dt * dt;
  v_ += a * dt;
  q_ = (q_ * quat_exp(w * dt)).normalized();
  last_rate_I_ = w;

  // Sola eq. 270: error-state transition, first order in dt.
  Matrix15d F = Matrix15d::Identity();
  const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
  F.block<3, 3>(0, 3) = I * dt;
  F.block<3, 3>(3, 6) = -R * skew(f) * dt;
  F.block<3, 3>(3, 9) = -R * dt;
  F.block<3, 3>(6, 6) = quat_exp(-w * dt).toRotationMatrix();
  F.block<3, 3>(6, 12) = -I * dt;
  const double sa = params_.accel_noise_mps2_per_sqrt_hz, sg = params_.gyro_noise_dps_per_sqrt_hz * kDegToRad;
  const double sab = params_.accel_bias_walk_mps2_per_sqrt_s, swb = params_.gyro_bias_walk_dps_per_sqrt_s * kDegToRad;
  P_ = F * P_ * F.transpose();
  for (int i = 0; i < 3; ++i) {
    P_(3 + i, 3 + i) += sa * sa * dt;
    P_(6 + i, 6 + i) += sg * sg * dt;
    P_(9 + i, 9 + i) += sab * sab * dt;
    P_(12 + i, 12 + i) += swb * swb * dt;
  }
}

FixUpdate StrapdownFilter::update_position(const Eigen::Vector3d& p_meas, const Eigen::Matrix3d& R_m2,
                                           double t_meas_s, double gate_chi2) {
  FixUpdate out;
  if (!initialised_) return out;
  const double lag = std::max(0.0, t_s_ - t_meas_s);
  // The position at the measurement time, and its error in terms of the current error state.
  const Eigen::Vector3d p_then = p_ - v_ * lag;
  Eigen::Matrix<double, 3, 15> H = Eigen::Matrix<double, 3, 15>::Zero();
  H.block<3, 3>(0, 0).setIdentity();
  H.block<3, 3>(0, 3) = -lag * Eigen::Matrix3d::Identity();
  const Eigen::Vector3d y = p_meas - p_then;
  const Eigen::Matrix3d S = H * P_ * H.transpose() + R_m2;
  const Eigen::LLT<Eigen::Matrix3d> llt(S);
  if (llt.info() != Eigen::Success) return out;
  out.nis = y.dot(llt.solve(y));
  if (gate_chi2 > 0 && !(out.nis <= gate_chi2)) return out;
  const Eigen::Matrix<double, 15, 3> K = llt.solve(H * P_).transpose();
  const Vector15d dx = K * y;
  const Matrix15d IKH = Matrix15d::Identity() - K * H;
  P_ = IKH * P_ * IKH.transpose() + K * R_m2 * K.transpose();
  inject_and_reset(dx);
  out.accepted = true;
  return out;
}

FixUpdate StrapdownFilter::update_zero_velocity() {
  FixUpdate out;
  if (!initialised_) return out;
  const Eigen::Vector3d y = -v_;
  const double r = params_.zupt_sigma_mps * params_.zupt_sigma_mps;
  const Eigen::Matrix3d S = P_.block<3, 3>(3, 3) + r * Eigen::Matrix3d::Identity();
  const Eigen::LLT<Eigen::Matrix3d> llt(S);
  if (llt.info() != Eigen::Success) return out;
  out.nis = y.dot(llt.solve(y));
  const Eigen::Matrix<double, 15, 3> PHt = P_.middleCols<3>(3);
  const Eigen::Matrix<double, 15, 3> K = llt.solve(PHt.transpose()).transpose();
  const Vector15d dx = K * y;
  Matrix15d IKH = Matrix15d::Identity();
  IKH.middleCols<3>(3) -= K;
  P_ = IKH * P_ * IKH.transpose() + r * K * K.transpose();
  inject_and_reset(dx);
  out.accepted = true;
  return out;
}

void StrapdownFilter::inject_and_reset(const Vector15d& dx) {
  p_ += dx.segment<3>(0);
  v_ += dx.segment<3>(3);
  const Eigen::Vector3d dtheta = dx.segment<3>(6);
  q_ = (q_ * quat_exp(dtheta)).normalized();
  ab_ += dx.segment<3>(9);
  wb_ += dx.segment<3>(12);
  // Sola eq. 287: G = diag(I, I, I - [dtheta / 2]x, I, I).
  Matrix15d G = Matrix15d::Identity();
  G.block<3, 3>(6, 6) -= skew(0.5 * dtheta);
  P_ = G * P_ * G.transpose();
  P_ = 0.5 * (P_ + P_.transpose());
}

}  // namespace rhpos::fusion
