#pragma once
/// The simulated fibre-optic strapdown INS: the true motion of the INS point with an error model like
/// the paper's (method.md step 7): the acceleration error is a first-order Gauss-Markov process plus a
/// constant accelerometer bias plus white noise; integrated twice it is the position error, which
/// reaches tens of centimetres over a run. Attitude carries a constant bias and white noise
/// (0.01-0.05 degree). Output: $GPFPD + $GTIMU ($GTIMU only when the configuration has ins.use_imu: a
/// unit set up without it does not send it), or $GPGGA + $PASHR (ins.protocol nmea), each line with its
/// receive time (the bytes take their time on the serial line).

#include <string>
#include <utility>
#include <vector>

#include "config/config.hpp"
#include "fusion/frames.hpp"
#include "fusion/ins_sample.hpp"
#include "tools/simulator/random.hpp"
#include "tools/simulator/trajectory.hpp"

namespace rhpos::sim {

struct InsErrorParams {
  double rate_hz = 100;
  double accel_bias_mps2 = 1e-4;   ///< sigma of the constant bias per axis
  double gm_sigma_mps2 = 5e-5;     ///< steady-state sigma of the Gauss-Markov error
  double gm_time_s = 60;           ///< its correlation time (tau = -1 / T_c)
  double accel_noise_mps2 = 2e-3;  ///< white, per sample
  double attitude_noise_deg = 0.01;
  double attitude_bias_deg = 0.02;
  double heading_bias_deg = 0.03;
  double gyro_noise_dps = 0.005;
  double gyro_bias_dps = 0.002;
  double align_s = 0.5;
  double latency_s = 0.001;
  /// Extra receive delay of each sample, uniform in [0, this): the UART FIFO, the USB latency timer
  /// and scheduling on the host. Device time stamps do not see it.
  double receive_jitter_s = 0.001;
  /// When set, these values replace the constant biases drawn from the sigmas above (a random world
  /// draws and lists its own).
  bool fixed_biases = false;
  Eigen::Vector3d accel_bias_value_mps2 = Eigen::Vector3d::Zero();  ///< per ENU axis
  double heading_bias_value_deg = 0, pitch_bias_value_deg = 0, roll_bias_value_deg = 0;
};

/// One sentence as received: host time on the simulation clock (t = 0 at the start) and the text.
struct TimedSentence {
  double t_s = 0;
  std::string sentence;
};

class InsSimulator {
 public:
  /// `start_time_s` is the host clock (Unix seconds) at t = 0; GPS time follows from it.
  InsSimulator(const config::Config& config, const fusion::TunnelFrame& tunnel, const Trajectory& trajectory,
               const InsErrorParams& params, Random rng, double start_time_s);

  /// Time of the next sample (t = 0 at the start).
  double next_sample_time_s() const { return static_cast<double>(index_) / params_.rate_hz; }
  /// Produces the next sample's sentences, in the order they leave the unit, with receive times.
  void next(std::vector<TimedSentence>& out);

  /// The navigation sample of the last call, as the INS reported it (errors included), and the truth.
  const fusion::InsSample& last_sample() const { return last_; }
  /// Position error (reported - true) of the INS point at the last sample, ENU, m.
  const Eigen::Vector3d& position_error_N_m() const { return p_err_; }
  uint64_t samples() const { return index_; }

 private:
  config::Config config_;
  fusion::TunnelFrame tunnel_;
  const Trajectory& trajectory_;
  InsErrorParams params_;
  Random rng_;
  Random jitter_rng_;  ///< its own stream: the jitter shifts no other draw
  double start_time_s_;
  Eigen::Vector3d lever_B_m_;
  Eigen::Matrix3d R_I_B_;
  Eigen::Vector3d bias_, gm_, v_err_, p_err_;
  double heading_bias_, pitch_bias_, roll_bias_;
  Eigen::Vector3d gyro_bias_;
  double temperature_c_ = 31.5;
  uint64_t index_ = 0;
  fusion::InsSample last_;
};

/// GPS week and seconds of week of a Unix time (GPS = UTC + 18 s since 2017).
void gps_time_from_unix(double unix_s, int& week, double& seconds_of_week);

}  // namespace rhpos::sim
