#pragma once
/// Tunables of the error-state filter (method.md step 7 and the refinements).

#include <array>
#include <cstdint>

namespace rhpos::fusion {

enum class FilterMode : uint8_t { kPaper, kFull, kStrapdown };
/// The names the configuration, the command line and the replay's summary use, in the enum's order.
inline constexpr std::array<const char*, 3> kFilterModeNames = {"paper", "full", "strapdown"};
inline const char* name(FilterMode m) { return kFilterModeNames[static_cast<size_t>(m)]; }

struct FilterParams {
  FilterMode mode = FilterMode::kFull;
  double accel_correlation_time_s = 60.0;  ///< T_c of the Gauss-Markov acceleration error; tau = -1/T_c
  double accel_error_sigma_mps2 = 2e-4;    ///< driving noise of the acceleration error
  double accel_bias_sigma_mps2 = 5e-4;     ///< initial std of the constant bias da0
  double velocity_error_sigma_mps_per_sqrt_s = 1e-3;  ///< full mode: random walk of the INS velocity error
  double initial_position_sigma_m = 0.3;   ///< the INS at start-up (aligned at a surveyed station, or carried over)
  double initial_velocity_sigma_mps = 0.01;  ///< an aligned INS knows its velocity to millimetres a second
  double fix_sigma_m = 0.02;               ///< R of a fix when perception gives no covariance (paper mode)
  double fix_attitude_sigma_deg = 0.03;    ///< INS attitude error that moves a fix by range x angle
  double fix_sigma_floor_m = 0.002;        ///< added to perception's covariance (extrinsics, timing)
  /// Full mode: fixes' errors are shared while the body moves less than this (same cap geometry).
  double fix_correlation_length_m = 0.1;
  double ins_position_smoothing_s = 1.0;   ///< full mode: the INS's rounded position averaged this long
  double ins_jump_m = 0.05;                ///< full mode: a step of the INS position this large is a jump
  double attitude_error_sigma_deg = 0.05;  ///< full mode: initial std of the INS attitude error
  double attitude_error_walk_deg_per_sqrt_s = 1e-4;  ///< full mode: its random walk (bias instability)
  /// Full mode: the white noise on each INS attitude sample. The filter estimates the slow error,
  /// not the sample's own noise, which stays in every published attitude: added to its std.
  double attitude_noise_deg = 0.01;
  /// Full mode: two surveyed targets found in one frame measure the INS attitude error across
  /// their direction (fusion/target_pair.hpp), heading above all; false: one target at a time.
  bool target_pair_heading = true;
  /// The std of each surveyed target centre against the others' (per axis): what a pair's heading
  /// can never average away.
  double target_survey_sigma_m = 0.002;
  double tilt_sigma_mps2 = 0.005;          ///< full mode: accelerometer tilt check, std of a 0.1 s window (0: off)
  double gate_chi2 = 11.34;                ///< 3 dof, 99 %
  // Full mode: the error level of INS and fixes estimated online (fusion/noise_adapter.hpp).
  bool adaptive_noise = true;
  double noise_scale_min = 0.5;            ///< variance scale bounds of the process noise
  double noise_scale_max = 100.0;
  // Full mode: re-anchoring after a lockout (fixes refused this long that agree with each other).
  double reanchor_after_s = 1.0;           ///< 0: never
  int reanchor_fixes = 5;                  ///< refused fixes that must agree
  double reanchor_max_m = 0.5;             ///< never re-anchor by more than this
  double reanchor_flag_s = 5.0;            ///< the pose is flagged re-anchored this long after
  /// Rig health: a target seen to move while the body stood (fusion/localizer/target_watch.hpp).
  bool target_watch = true;
  double target_disturbed_m = 0.03;        ///< the fixes moving this far while the INS stands
  double history_s = 1.0;                  ///< INS samples and filter states kept for delayed fixes
  double fix_timeout_s = 1.0;              ///< no fix for this long: dead reckoning
  double valid_max_std_m = 0.05;           ///< fused valid only while every axis's std is at most this (0: no limit)
  /// Fused valid only from this long after the first fix: the first fixes of a two-line cap can all
  /// sit on one side of it, and a filter on one or two of them is 5-10 cm off with a 3 cm std.
  double valid_after_first_fix_s = 0.5;
  double ins_timeout_s = 0.5;              ///< no INS sample for this long: INS lost
  double valid_max_pose_age_s = 0.05;      ///< fused valid only while the pose describes a moment at most this old
  // Strapdown mode (raw IMU).
  double gyro_noise_dps_per_sqrt_hz = 0.001;
  double accel_noise_mps2_per_sqrt_hz = 0.0005;
  double gyro_bias_sigma_dps = 0.002;
  double accel_bias_walk_mps2_per_sqrt_s = 1e-5;  ///< strapdown: accelerometer bias instability
  double gyro_bias_walk_dps_per_sqrt_s = 1e-5;    ///< strapdown: gyro bias instability
  double zupt_speed_mps = 0.005;           ///< below this (from the INS) the machine stands still
  double zupt_sigma_mps = 0.002;
  /// Strapdown and tilt: $GTIMU integrated over the device's time stamps mapped to the host clock
  /// (fusion/sensor_clock.hpp); false: over receive times (the earlier form, kept to compare).
  bool imu_device_time = true;
  /// Navigation samples ($GPFPD) stamped with their device time mapped to the host clock, so a
  /// backlog read at once after a stall keeps its real spacing; false: stamped on receipt.
  bool ins_device_time = true;
  // Target handover.
  double handover_relax_mps = 0.01;        ///< a re-anchored target moves back to its survey this fast
};

}  // namespace rhpos::fusion
