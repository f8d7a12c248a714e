#include "drivers/ins/gpfpd.hpp"

#include <cmath>
#include <cstdio>
#include <limits>

namespace rhpos::ins {
namespace {

constexpr double kSecondsPerWeek = 604800.0;

char mode_char(fusion::InsMode m) {
  static constexpr char kHex[] = "0123456789ABCDEF";
  return kHex[static_cast<uint8_t>(m) & 0xF];
}

/// Low status character to the mode; kUnknown for the codes the family does not define (D, E).
fusion::InsMode mode_from_char(char c) {
  int v = -1;
  if (c >= '0' && c <= '9') v = c - '0';
  else if (c >= 'A' && c <= 'F') v = c - 'A' + 10;
  else if (c >= 'a' && c <= 'f') v = c - 'a' + 10;
  if (v < 0 || v == 0xD || v == 0xE) return fusion::InsMode::kUnknown;
  return static_cast<fusion::InsMode>(v);
}

bool is_hex(char c) {
  return (c >= '0' && c <= '9') || (c >= 'A' && c <= 'F') || (c >= 'a' && c <= 'f');
}

/// Week field: empty gives -1.
bool read_week(const Fields& f, int& week, std::string& error) {
  double w = -1;
  const FieldRead r = read_ranged(f, 1, "GPSWeek", 0, 9999, w, error);
  if (r == FieldRead::kBad) return false;
  if (r == FieldRead::kOk && w != std::floor(w)) {
    error = std::string(f.address()) + " field 1 (GPSWeek): \"" + std::string(f[1]) + "\", expected an integer";
    return false;
  }
  week = r == FieldRead::kOk ? static_cast<int>(w) : -1;
  return true;
}

/// Reads fields [first, first + n) as one group: all present (true, values set), all empty (false),
/// or a mix (false: a group is only used whole). `bad` is set when a present field is out of range.
bool read_group(const Fields& f, size_t first, size_t n, const char* const names[], const double lo[],
                const double hi[], double values[], bool& bad, std::string& error) {
  size_t present = 0;
  for (size_t k = 0; k < n; ++k) {
    const FieldRead r = read_ranged(f, first + k, names[k], lo[k], hi[k], values[k], error);
    if (r == FieldRead::kBad) {
      bad = true;
      return false;
    }
    if (r == FieldRead::kOk) ++present;
  }
  return present == n;
}

}  // namespace

std::string format_gpfpd(const fusion::InsSample& s, int gps_week) {
  char buf[256];
  int n = std::snprintf(buf, sizeof buf, "GPFPD,%d,%.3f,", gps_week, s.gps_time_s);
  auto append = [&](const char* fmt, auto... v) {
    if (n >= 0 && n < static_cast<int>(sizeof buf)) n += std::snprintf(buf + n, sizeof buf - n, fmt, v...);
  };
  if (s.has_attitude) {
    double heading = std::fmod(s.heading_deg, 360.0);
    if (heading < 0) heading += 360.0;
    append("%.3f,%.3f,%.3f,", heading, s.pitch_deg, s.roll_deg);
  } else {
    append(",,,");
  }
  if (s.has_position)
    append("%.7f,%.7f,%.2f,", s.latitude_deg, s.longitude_deg, s.altitude_m);
  else
    append(",,,");
  if (s.has_velocity)
    append("%.3f,%.3f,%.3f,", s.ve_mps, s.vn_mps, s.vu_mps);
  else
    append(",,,");
  append("0.000,0,0,");
  if (s.mode != fusion::InsMode::kUnknown) append("0%c", mode_char(s.mode));
  return finish_sentence(std::string_view(buf, n > 0 ? static_cast<size_t>(n) : 0));
}

std::string format_gtimu(const fusion::ImuSample& s, int gps_week) {
  char buf[256];
  int n = std::snprintf(buf, sizeof buf, "GTIMU,%d,%.3f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,", gps_week, s.gps_time_s,
                        s.gyro_dps[0], s.gyro_dps[1], s.gyro_dps[2], s.accel_g[0], s.accel_g[1], s.accel_g[2]);
  if (std::isfinite(s.temperature_c) && n > 0 && n < static_cast<int>(sizeof buf))
    n += std::snprintf(buf + n, sizeof buf - n, "%.1f", s.temperature_c);
  return finish_sentence(std::string_view(buf, n > 0 ? static_cast<size_t>(n) : 0));
}

ParseStatus parse_gpfpd(const Fields& f, const AttitudeSigns& signs, fusion::InsSample& out, int& gps_week,
                        std::string& error) {
  out = fusion::InsSample{};
  if (f.count != 16) {
    error = std::string(f.address()) + ": " + std::to_string(f.count - 1) + " fields, 15 expected";
    return ParseStatus::kMalformed;
  }
  if (!read_week(f, gps_week, error)) return ParseStatus::kMalformed;
  double t = 0;
  if (read_ranged(f, 2, "GPSTime", 0, kSecondsPerWeek, t, error) == FieldRead::kBad) return ParseStatus::kMalformed;
  out.gps_time_s = t;

  bool bad = false;
  static constexpr const char* kAttNames[] = {"Heading", "Pitch", "Roll"};
  static constexpr double kAttLo[] = {0, -90, -180}, kAttHi[] = {360, 90, 180};
  double att[3];
  out.has_attitude = read_group(f, 3, 3, kAttNames, kAttLo, kAttHi, att, bad, error);
  if (bad) return ParseStatus::kMalformed;

  static constexpr const char* kPosNames[] = {"Latitude", "Longitude", "Altitude"};
  static constexpr double kPosLo[] = {-90, -180, -12000}, kPosHi[] = {90, 180, 100000};
  double pos[3];
  out.has_position = read_group(f, 6, 3, kPosNames, kPosLo, kPosHi, pos, bad, error);
  if (bad) return ParseStatus::kMalformed;
  // Units print 0/0 until they have a position; that is "no position", not the Gulf of Guinea.
  if (out.has_position && pos[0] == 0 && pos[1] == 0) out.has_position = false;

  static constexpr const char* kVelNames[] = {"Ve", "Vn", "Vu"};
  static constexpr double kVelLo[] = {-1000, -1000, -1000}, kVelHi[] = {1000, 1000, 1000};
  double vel[3];
  out.has_velocity = read_group(f, 9, 3, kVelNames, kVelLo, kVelHi, vel, bad, error);
  if (bad) return ParseStatus::kMalformed;

  double extra = 0;
  if (read_ranged(f, 12, "Baseline", 0, 1000, extra, error) == FieldRead::kBad ||
      read_ranged(f, 13, "NSV1", 0, 255, extra, error) == FieldRead::kBad ||
      read_ranged(f, 14, "NSV2", 0, 255, extra, error) == FieldRead::kBad)
    return ParseStatus::kMalformed;

  const std::string_view status = f[15];
  if (!status.empty()) {
    if (status.size() != 2 || !is_hex(status[0]) || !is_hex(status[1])) {
      error = std::string(f.address()) + " field 15 (Status): \"" + std::string(status) +
              "\", expected two hex characters";
      return ParseStatus::kMalformed;
    }
    out.mode = mode_from_char(status[1]);
  }

  if (out.has_attitude) {
    out.heading_deg = att[0] == 360.0 ? 0.0 : att[0];
    out.pitch_deg = signs.flip_pitch ? -att[1] : att[1];
    out.roll_deg = signs.flip_roll ? -att[2] : att[2];
  }
  if (out.has_position) {
    out.latitude_deg = pos[0];
    out.longitude_deg = pos[1];
    out.altitude_m = pos[2];
  }
  if (out.has_velocity) {
    out.ve_mps = vel[0];
    out.vn_mps = vel[1];
    out.vu_mps = vel[2];
  }
  if (!fusion::ins_mode_usable(out.mode)) {
    error = std::string(f.address()) + ": status \"" + std::string(status) + "\" is not a usable navigation mode";
    out.has_attitude = out.has_position = out.has_velocity = false;
    return ParseStatus::kNoFix;
  }
  if (!out.has_attitude && !out.has_position) {
    error = std::string(f.address()) + ": attitude and position fields empty";
    return ParseStatus::kNoFix;
  }
  return ParseStatus::kOk;
}

ParseStatus parse_gtimu(const Fields& f, fusion::ImuSample& out, int& gps_week, std::string& error) {
  out = fusion::ImuSample{};
  if (f.count != 10) {
    error = std::string(f.address()) + ": " + std::to_string(f.count - 1) + " fields, 9 expected";
    return ParseStatus::kMalformed;
  }
  if (!read_week(f, gps_week, error)) return ParseStatus::kMalformed;
  double t = 0;
  if (read_ranged(f, 2, "GPSTime", 0, kSecondsPerWeek, t, error) == FieldRead::kBad) return ParseStatus::kMalformed;
  out.gps_time_s = t;
  static constexpr const char* kNames[] = {"GyroX", "GyroY", "GyroZ", "AccX", "AccY", "AccZ"};
  static constexpr double kLo[] = {-5000, -5000, -5000, -100, -100, -100}, kHi[] = {5000, 5000, 5000, 100, 100, 100};
  double v[6];
  bool bad = false;
  const bool all = read_group(f, 3, 6, kNames, kLo, kHi, v, bad, error);
  if (bad) return ParseStatus::kMalformed;
  double temp = std::numeric_limits<double>::quiet_NaN();
  if (read_ranged(f, 9, "Tpr", -100, 200, temp, error) == FieldRead::kBad) return ParseStatus::kMalformed;
  out.temperature_c = temp;
  if (!all) {
    error = std::string(f.address()) + ": gyro or accelerometer fields empty";
    return ParseStatus::kNoFix;
  }
  for (int k = 0; k < 3; ++k) {
    out.gyro_dps[k] = v[k];
    out.accel_g[k] = v[k + 3];
  }
  return ParseStatus::kOk;
}

}  // namespace rhpos::ins
