#pragma once
/// The boom of the roadheader and where it puts the cutting head (docs/guidance.md): a slew about
/// the body's Z through the slew pivot, a lift about the slewed X through the lift pivot, and the
/// arm with its telescopic stroke out to the head's centre. Pure.

#include <array>

#include <Eigen/Core>

namespace rhpos::fusion::guidance {

/// The boom's geometry, in the body frame B (X right, Y forward, Z up).
struct BoomParams {
  bool enabled = false;
  std::array<double, 3> slew_pivot_m = {0, 0, 0};  ///< a point of the slew axis, in B
  std::array<double, 3> lift_pivot_m = {0, 0, 0};  ///< the lift pivot from the slew pivot, in the slewed frame
  double arm_length_m = 0;       ///< lift pivot to the head's centre at zero stroke
  double stroke_max_m = 0;       ///< the telescope's travel
  double head_radius_m = 0;      ///< the cutting head's radius (its reach beyond its centre)
  double slew_limit_deg = 0;     ///< |slew| within this (mechanical stops)
  double lift_min_deg = 0, lift_max_deg = 0;
  double angle_sigma_deg = 0.05; ///< std of a reported boom angle
  double stroke_sigma_m = 0.005; ///< std of the reported stroke
  double max_age_s = 0.25;       ///< a reading older than this is not used
  /// The most the boom's angular rate changes per second: what the head may have done since the
  /// newest reading, beyond its rate, enters the head's std.
  double max_angular_accel_deg_s2 = 20;
  double max_angular_rate_deg_s = 30;  ///< a faster slew or lift between two readings is taken as no rate
  double max_stroke_rate_mps = 0.3;    ///< a faster stroke likewise
};

/// Boom angles and stroke as the machine reports them: slew positive swinging the head right (seen
/// from above, clockwise), lift positive raising it.
struct BoomReading {
  double slew_rad = 0, lift_rad = 0, stroke_m = 0;
};

/// The head's centre in B for a reading.
Eigen::Vector3d head_centre_B(const BoomParams& boom, const BoomReading& reading);

}  // namespace rhpos::fusion::guidance
