#pragma once
/// Limits of the INS plausibility check (fusion/ins_plausibility.hpp, config ins.plausibility) and
/// the reasons it refuses a sample for (counters, status JSON).

#include <cstddef>
#include <cstdint>

namespace rhpos::fusion {

struct InsPlausibilityParams {
  bool enabled = true;
  double max_speed_mps = 1.0;            ///< reported speed; a roadheader trams at a few m/min
  double max_acceleration_mps2 = 15.0;   ///< change of reported velocity per second, vibration included
  double max_angular_rate_dps = 60.0;    ///< change of attitude per second
  double position_noise_m = 0.05;        ///< step allowed beyond max_speed x dt (rounding, jitter)
  double velocity_noise_mps = 0.05;      ///< velocity step allowed beyond max_acceleration x dt
  double attitude_noise_deg = 0.5;       ///< attitude step allowed beyond max_angular_rate x dt
  double consistency_window_s = 1.0;     ///< speed, turn rate and position against integrated velocity, over this
  double max_velocity_mismatch_m = 0.1;  ///< ... differing by more than this: refused
  double step_confirm_s = 0.3;           ///< a chain this old is a persistent step (the fixes decide)
  double max_step_m = 1.0;               ///< a persistent step is taken up only when the fixes move the estimate at most this
  double max_step_attitude_deg = 2.0;    ///< ... and the attitude stepped at most this
  /// A chain the fixes have not confirmed (they stopped, or cannot see the target) ends after this:
  /// a step within max_step_m and max_step_attitude_deg is taken up as an INS jump (not valid until
  /// a fix after it is accepted); a larger one stays refused (the INS is treated as lost).
  double step_timeout_s = 10.0;
  /// After the INS was silent this long, a sample the accepted track does not explain starts a new
  /// one (the INS restarted, or lost lines across a gap): accepted as an INS jump, so the pose is not
  /// valid until a fix after it passes the gate. Without it a real motion across a gap could open a
  /// chain that never ends.
  double restart_after_silence_s = 1.0;
};

enum class InsRefusal : uint8_t {
  kNone,
  kSpeed,             ///< reported speed above max_speed_mps
  kAcceleration,      ///< velocity step above max_acceleration_mps2 x dt + velocity_noise_mps
  kPositionStep,      ///< position step above max_speed_mps x dt + position_noise_m
  kAttitudeStep,      ///< heading, pitch or roll step above max_angular_rate_dps x dt + attitude_noise_deg
  kVelocityMismatch,  ///< position change over the window differs from the integrated velocity
  kUnconfirmedStep,   ///< part of a chain not (yet) confirmed by the fixes
  kCount,
};
constexpr size_t kInsRefusalCount = static_cast<size_t>(InsRefusal::kCount);

/// The name of a reason in counters and JSON ("speed", "position_step", ...).
constexpr const char* ins_refusal_name(InsRefusal r) {
  switch (r) {
    case InsRefusal::kNone: return "none";
    case InsRefusal::kSpeed: return "speed";
    case InsRefusal::kAcceleration: return "acceleration";
    case InsRefusal::kPositionStep: return "position_step";
    case InsRefusal::kAttitudeStep: return "attitude_step";
    case InsRefusal::kVelocityMismatch: return "velocity_mismatch";
    case InsRefusal::kUnconfirmedStep: return "unconfirmed_step";
    case InsRefusal::kCount: break;
  }
  return "unknown";
}

}  // namespace rhpos::fusion
