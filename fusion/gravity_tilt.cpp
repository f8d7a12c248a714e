#include "fusion/gravity_tilt.hpp"

#include "fusion/ins_error_eskf.hpp"

namespace rhpos::fusion {

namespace {
/// A step longer than this between accelerometer samples restarts the window (a gap in the data).
constexpr double kMaxStepS = 0.05;
}  // namespace

GravityTilt::GravityTilt(const Eigen::Vector3d& gravity_T_mps2, const Eigen::Matrix3d& R_I_B, double sigma_mps2,
                         double window_s)
    : g_T_(gravity_T_mps2), R_B_I_(R_I_B.transpose()), sigma_mps2_(sigma_mps2), window_s_(window_s) {}

std::optional<AttitudeMeasurement> GravityTilt::add(double t_s, const Eigen::Vector3d& f_I, const InsState& ins) {
  const double dt = t_s - t_last_s_;
  if (!started_ || !(dt > 0) || dt > kMaxStepS || !f_I.allFinite()) {
    started_ = f_I.allFinite();
    t_start_s_ = t_last_s_ = t_s;
    v_start_T_ = ins.v_T_mps;
    force_integral_T_.setZero();
    return std::nullopt;
  }
  const Eigen::Matrix3d R_T_I = ins.q_T_B.toRotationMatrix() * R_B_I_;
  force_integral_T_ += R_T_I * f_I * dt;
  t_last_s_ = t_s;
  const double span = t_s - t_start_s_;
  if (span < window_s_ - 1e-9) return std::nullopt;
  const Eigen::Vector3d s_T = (ins.v_T_mps - v_start_T_) / span - g_T_;
  const Eigen::Vector3d measured = force_integral_T_ / span;
  // Directions only: the accelerometer scale and the local gravity magnitude stay out of it.
  AttitudeMeasurement m;
  m.t_s = t_s;
  m.z = measured - s_T * (measured.norm() / s_T.norm());
  m.H_attitude = InsErrorEskf::skew(s_T);
  m.R = sigma_mps2_ * sigma_mps2_ * Eigen::Matrix3d::Identity();
  t_start_s_ = t_s;
  v_start_T_ = ins.v_T_mps;
  force_integral_T_.setZero();
  return m;
}

}  // namespace rhpos::fusion
