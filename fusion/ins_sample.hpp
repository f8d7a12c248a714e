#pragma once
/// What the INS reader produces and fusion consumes: one navigation sample and one raw IMU sample.

#include <cstdint>

namespace rhpos::fusion {

/// Mode of the INS solution ($GPFPD status low character; NMEA sources map onto it).
enum class InsMode : uint8_t {
  kInit = 0x0, kCoarseAlign = 0x1, kFineAlign = 0x2, kGps = 0x3, kGpsHeading = 0x4, kRtk = 0x5,
  kDmi = 0x6, kDmiCalibration = 0x7, kPureInertial = 0x8, kZeroVelocity = 0x9, kVerticalGyro = 0xA,
  kDifferentialHeading = 0xB, kDynamicAlignment = 0xC, kDynamicError = 0xF, kUnknown = 0xFF,
};

/// True when the INS output can be used for navigation (aligned, not in an error mode).
constexpr bool ins_mode_usable(InsMode m) {
  return m != InsMode::kInit && m != InsMode::kCoarseAlign && m != InsMode::kDynamicError &&
         m != InsMode::kUnknown;
}

struct InsSample {
  double t_s = 0;            ///< host receive time on the daemon clock
  double gps_time_s = 0;     ///< device time, seconds of the GPS week (0 when absent)
  bool has_position = false;
  double latitude_deg = 0, longitude_deg = 0, altitude_m = 0;
  bool has_attitude = false;
  double heading_deg = 0;    ///< clockwise from north, 0-360 (yaw = -heading, frames.md)
  double pitch_deg = 0, roll_deg = 0;  ///< after the configured sign flips, frames.md signs
  bool has_velocity = false;
  double ve_mps = 0, vn_mps = 0, vu_mps = 0;
  InsMode mode = InsMode::kUnknown;
};

/// Raw IMU ($GTIMU): axes of the INS frame I.
struct ImuSample {
  double t_s = 0;
  double gps_time_s = 0;
  double gyro_dps[3] = {0, 0, 0};
  double accel_g[3] = {0, 0, 0};
  double temperature_c = 0;
};

}  // namespace rhpos::fusion
