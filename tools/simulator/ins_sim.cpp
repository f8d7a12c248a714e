#include "tools/simulator/ins_sim.hpp"

#include <cmath>

#include "drivers/ins/gpfpd.hpp"
#include "drivers/ins/nmea.hpp"

namespace rhpos::sim {

namespace {
constexpr double kGravity_mps2 = 9.80665;
constexpr double kEarthRate_dps = 7.2921150e-5 * fusion::kRadToDeg;
constexpr double kGpsEpochUnix_s = 315964800.0;  // 1980-01-06 00:00:00 UTC
constexpr double kGpsLeap_s = 18.0;              // GPS - UTC since 2017-01-01
constexpr double kWeek_s = 604800.0;

Eigen::Matrix3d R_I_N_at(const Trajectory& trajectory, const fusion::TunnelFrame& tunnel, const Eigen::Matrix3d& R_I_B,
                         double t) {
  const Eigen::Matrix3d R_B_T = trajectory.at(t).T_T_B.linear().transpose();
  return R_I_B * R_B_T * tunnel.R_T_N;
}
}  // namespace

void gps_time_from_unix(double unix_s, int& week, double& sow) {
  const double gps = unix_s - kGpsEpochUnix_s + kGpsLeap_s;
  week = static_cast<int>(std::floor(gps / kWeek_s));
  sow = gps - week * kWeek_s;
}

InsSimulator::InsSimulator(const config::Config& config, const fusion::TunnelFrame& tunnel,
                           const Trajectory& trajectory, const InsErrorParams& params, Random rng, double start_time_s)
    : config_(config), tunnel_(tunnel), trajectory_(trajectory), params_(params), rng_(rng), jitter_rng_(Random(rng).fork(0x7a11)), start_time_s_(start_time_s) {
  const auto& e = config.ins.extrinsics;
  lever_B_m_ = {e.position_m[0], e.position_m[1], e.position_m[2]};
  R_I_B_ = fusion::rotation_from_ypr({e.rotation_deg.yaw, e.rotation_deg.pitch, e.rotation_deg.roll});
  for (int i = 0; i < 3; ++i) bias_[i] = rng_.normal(params.accel_bias_mps2);
  for (int i = 0; i < 3; ++i) gm_[i] = rng_.normal(params.gm_sigma_mps2);
  v_err_.setZero();
  p_err_.setZero();
  heading_bias_ = rng_.normal(params.heading_bias_deg);
  pitch_bias_ = rng_.normal(params.attitude_bias_deg);
  roll_bias_ = rng_.normal(params.attitude_bias_deg);
  for (int i = 0; i < 3; ++i) gyro_bias_[i] = rng_.normal(params.gyro_bias_dps);
  if (params.fixed_biases) {
    bias_ = params.accel_bias_value_mps2;
    heading_bias_ = params.heading_bias_value_deg;
    pitch_bias_ = params.pitch_bias_value_deg;
    roll_bias_ = params.roll_bias_value_deg;
  }
}

void InsSimulator::next(std::vector<TimedSentence>& out) {
  const double dt = 1.0 / params_.rate_hz;
  const double t = next_sample_time_s();
  const BodyPose pose = trajectory_.at(t);
  const Eigen::Matrix3d R_N_T = tunnel_.R_T_N.transpose();
  const Eigen::Vector3d p_T_I = pose.T_T_B * lever_B_m_;
  const Eigen::Vector3d v_N = R_N_T * trajectory_.velocity_T(lever_B_m_, t);
  const Eigen::Vector3d a_N = R_N_T * trajectory_.acceleration_T(lever_B_m_, t);

  // Acceleration error: Gauss-Markov (exact discretisation) + constant bias + white noise, integrated twice.
  Eigen::Vector3d a_err = Eigen::Vector3d::Zero();
  if (index_ > 0) {
    const double phi = std::exp(-dt / params_.gm_time_s);
    const double q = params_.gm_sigma_mps2 * std::sqrt(1.0 - phi * phi);
    for (int i = 0; i < 3; ++i) gm_[i] = phi * gm_[i] + rng_.normal(q);
    for (int i = 0; i < 3; ++i) a_err[i] = gm_[i] + bias_[i] + rng_.normal(params_.accel_noise_mps2);
    v_err_ += a_err * dt;
    p_err_ += v_err_ * dt;
  }

  fusion::InsSample s;
  const double unix_t = start_time_s_ + t;
  int week = 0;
  gps_time_from_unix(unix_t, week, s.gps_time_s);
  s.t_s = t;
  s.mode = t < params_.align_s ? fusion::InsMode::kFineAlign : fusion::InsMode::kPureInertial;
  const Eigen::Vector3d lla = tunnel_.lla_from_p_T(p_T_I + tunnel_.R_T_N * p_err_);
  s.has_position = true;
  s.latitude_deg = lla.x();
  s.longitude_deg = lla.y();
  s.altitude_m = lla.z();
  const Eigen::Matrix3d R_I_N = R_I_N_at(trajectory_, tunnel_, R_I_B_, t);
  const fusion::YprDeg ypr = fusion::ypr_from_rotation(R_I_N);
  s.has_attitude = true;
  double heading = std::fmod(-ypr.yaw + heading_bias_ + rng_.normal(params_.attitude_noise_deg) + 720.0, 360.0);
  s.heading_deg = heading;
  s.pitch_deg = ypr.pitch + pitch_bias_ + rng_.normal(params_.attitude_noise_deg);
  s.roll_deg = ypr.roll + roll_bias_ + rng_.normal(params_.attitude_noise_deg);
  // The unit reports in its own sign convention; the configured flips undo it in the reader.
  if (config_.ins.flip_pitch) s.pitch_deg = -s.pitch_deg;
  if (config_.ins.flip_roll) s.roll_deg = -s.roll_deg;
  s.has_velocity = true;
  s.ve_mps = v_N.x() + v_err_.x();
  s.vn_mps = v_N.y() + v_err_.y();
  s.vu_mps = v_N.z() + v_err_.z();
  last_ = s;

  std::vector<std::string> lines;
  if (config_.ins.protocol == config::InsProtocol::kNmea) {
    const double utc_tod = std::fmod(unix_t, 86400.0);
    lines.push_back(ins::format_gpgga(s, utc_tod));
    lines.push_back(ins::format_pashr(s, utc_tod, params_.attitude_noise_deg, params_.attitude_noise_deg,
                                      params_.attitude_noise_deg));
  } else {
    lines.push_back(ins::format_gpfpd(s, week));
  }
  if (config_.ins.protocol != config::InsProtocol::kNmea && config_.ins.use_imu) {
    fusion::ImuSample imu;
    imu.t_s = t;
    imu.gps_time_s = s.gps_time_s;
    // Body rate from the attitude history: R_I_N(t+h) R_I_N(t-h)^T = exp(-2h [w]x), plus the Earth's rate.
    constexpr double h = 1e-3;
    const Eigen::AngleAxisd rel(R_I_N_at(trajectory_, tunnel_, R_I_B_, t + h) *
                                R_I_N_at(trajectory_, tunnel_, R_I_B_, t - h).transpose());
    const Eigen::Vector3d w_body_dps = -rel.angle() * rel.axis() / (2 * h) * fusion::kRadToDeg;
    const double lat = tunnel_.lla_from_p_T(p_T_I).x() * fusion::kDegToRad;
    const Eigen::Vector3d w_earth_N_dps(0, kEarthRate_dps * std::cos(lat), kEarthRate_dps * std::sin(lat));
    const Eigen::Vector3d w_I = w_body_dps + R_I_N * w_earth_N_dps;
    const Eigen::Vector3d f_I = R_I_N * (a_N + Eigen::Vector3d(0, 0, kGravity_mps2) + a_err);
    for (int i = 0; i < 3; ++i) {
      imu.gyro_dps[i] = w_I[i] + gyro_bias_[i] + rng_.normal(params_.gyro_noise_dps);
      imu.accel_g[i] = f_I[i] / kGravity_mps2;
    }
    temperature_c_ += 0.0001 + rng_.normal(0.0005);
    imu.temperature_c = temperature_c_;
    lines.push_back(ins::format_gtimu(imu, week));
  }
  // Receive times: the bytes leave back to back at the configured baud (8N1: 10 bits a byte).
  double t_line = t + params_.latency_s + jitter_rng_.uniform(0, params_.receive_jitter_s);
  const double s_per_byte = 10.0 / std::max(1200, config_.ins.baud);
  for (auto& l : lines) {
    t_line += (l.size() + 2) * s_per_byte;
    out.push_back({t_line, std::move(l)});
  }
  ++index_;
}

}  // namespace rhpos::sim
