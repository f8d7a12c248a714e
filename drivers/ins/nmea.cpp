#include "drivers/ins/nmea.hpp"

#include <cmath>
#include <cstdio>

namespace rhpos::ins {
namespace {

bool inertial_only(fusion::InsMode m) {
  using fusion::InsMode;
  return m == InsMode::kPureInertial || m == InsMode::kDmi || m == InsMode::kDmiCalibration ||
         m == InsMode::kZeroVelocity || m == InsMode::kVerticalGyro || m == InsMode::kFineAlign ||
         m == InsMode::kDynamicAlignment;
}

fusion::InsMode mode_from_gga_quality(long q) {
  using fusion::InsMode;
  switch (q) {
    case 1: case 2: case 3: return InsMode::kGps;
    case 4: case 5: return InsMode::kRtk;
    case 6: return InsMode::kPureInertial;
    default: return InsMode::kUnknown;  // 0 invalid, 7 manual input, 8 simulator, 9 WAAS-style extensions
  }
}

double wrap_heading(double h) {
  double x = std::fmod(h, 360.0);
  if (x < 0) x += 360.0;
  return x;
}

std::string field_error(const Fields& f, size_t i, const char* name, const char* expected) {
  return std::string(f.address()) + " field " + std::to_string(i) + " (" + name + "): \"" + std::string(f[i]) +
         "\", expected " + expected;
}

}  // namespace

std::string format_gpgga(const fusion::InsSample& s, double utc_time_of_day_s, int satellites, double hdop) {
  std::string body = "GPGGA," + format_nmea_time(utc_time_of_day_s, 2) + ",";
  if (!s.has_position || !fusion::ins_mode_usable(s.mode)) {
    body += ",,,,0,00,,,M,,M,,";
    return finish_sentence(body);
  }
  const int quality = s.mode == fusion::InsMode::kRtk ? 4 : inertial_only(s.mode) ? 6 : 1;
  body += format_nmea_angle(s.latitude_deg, 2, 'N', 'S', 7) + "," + format_nmea_angle(s.longitude_deg, 3, 'E', 'W', 7);
  char buf[96];
  std::snprintf(buf, sizeof buf, ",%d,%02d,%.1f,%.3f,M,0.000,M,,", quality, satellites, hdop, s.altitude_m);
  body += buf;
  return finish_sentence(body);
}

std::string format_pashr(const fusion::InsSample& s, double utc_time_of_day_s, double roll_std_deg,
                         double pitch_std_deg, double heading_std_deg) {
  using fusion::InsMode;
  std::string body = "PASHR," + format_nmea_time(utc_time_of_day_s, 3) + ",";
  char buf[128];
  if (s.has_attitude) {
    std::snprintf(buf, sizeof buf, "%06.2f,T,%+06.2f,%+06.2f,", wrap_heading(s.heading_deg), s.roll_deg, s.pitch_deg);
    body += buf;
  } else {
    body += ",T,,,";
  }
  const int aiding = (s.mode == InsMode::kGps || s.mode == InsMode::kRtk) ? 1
                     : (s.mode == InsMode::kGpsHeading || s.mode == InsMode::kDifferentialHeading) ? 2 : 0;
  const int imu = fusion::ins_mode_usable(s.mode) ? 0 : 1;
  std::snprintf(buf, sizeof buf, "+0.00,%.3f,%.3f,%.3f,%d,%d", roll_std_deg, pitch_std_deg, heading_std_deg, aiding, imu);
  body += buf;
  return finish_sentence(body);
}

std::string format_gphdt(const fusion::InsSample& s) {
  char buf[64];
  if (s.has_attitude)
    std::snprintf(buf, sizeof buf, "GPHDT,%.3f,T", wrap_heading(s.heading_deg));
  else
    std::snprintf(buf, sizeof buf, "GPHDT,,T");
  return finish_sentence(buf);
}

ParseStatus parse_gga(const Fields& f, fusion::InsSample& out, NmeaExtras& extras, std::string& error) {
  out = fusion::InsSample{};
  extras = NmeaExtras{};
  if (f.count < 10 || f.count > 16) {
    error = std::string(f.address()) + ": " + std::to_string(f.count - 1) + " fields, 14 expected";
    return ParseStatus::kMalformed;
  }
  if (!f[1].empty()) {
    double t = 0;
    if (!parse_nmea_time(f[1], t)) {
      error = field_error(f, 1, "UTC time", "hhmmss.ss");
      return ParseStatus::kMalformed;
    }
    extras.utc_time_of_day_s = t;
  }
  long q = -1;
  if (!f[6].empty() && (!parse_integer(f[6], q) || q < 0 || q > 9)) {
    error = field_error(f, 6, "fix quality", "0-9");
    return ParseStatus::kMalformed;
  }
  extras.fix_quality = static_cast<int>(q);
  long nsat = -1;
  if (!f[7].empty() && (!parse_integer(f[7], nsat) || nsat < 0 || nsat > 99)) {
    error = field_error(f, 7, "satellites", "0-99");
    return ParseStatus::kMalformed;
  }
  extras.satellites = static_cast<int>(nsat);
  double hdop = 0;
  if (read_ranged(f, 8, "HDOP", 0, 100, hdop, error) == FieldRead::kBad) return ParseStatus::kMalformed;

  const bool lat_empty = f[2].empty() && f[3].empty(), lon_empty = f[4].empty() && f[5].empty();
  double lat = 0, lon = 0;
  if (!lat_empty && (!parse_nmea_angle(f[2], f[3], 'N', 'S', lat) || std::fabs(lat) > 90)) {
    error = std::string(f.address()) + " fields 2-3 (latitude): \"" + std::string(f[2]) + "," + std::string(f[3]) +
            "\", expected ddmm.mmmm,N|S";
    return ParseStatus::kMalformed;
  }
  if (!lon_empty && (!parse_nmea_angle(f[4], f[5], 'E', 'W', lon) || std::fabs(lon) > 180)) {
    error = std::string(f.address()) + " fields 4-5 (longitude): \"" + std::string(f[4]) + "," + std::string(f[5]) +
            "\", expected dddmm.mmmm,E|W";
    return ParseStatus::kMalformed;
  }
  double alt = 0, sep = 0;
  const FieldRead alt_r = read_ranged(f, 9, "altitude", -12000, 100000, alt, error);
  if (alt_r == FieldRead::kBad) return ParseStatus::kMalformed;
  if (alt_r == FieldRead::kOk && f[10] != "M") {
    error = field_error(f, 10, "altitude unit", "M");
    return ParseStatus::kMalformed;
  }
  if (read_ranged(f, 11, "geoid separation", -200, 200, sep, error) == FieldRead::kBad) return ParseStatus::kMalformed;

  out.mode = mode_from_gga_quality(q);
  if (q <= 0 || lat_empty || lon_empty || alt_r != FieldRead::kOk || !fusion::ins_mode_usable(out.mode)) {
    error = std::string(f.address()) + ": no fix (quality \"" + std::string(f[6]) + "\"" +
            (lat_empty || lon_empty ? ", position empty" : "") + (alt_r != FieldRead::kOk ? ", altitude empty" : "") + ")";
    return ParseStatus::kNoFix;
  }
  out.has_position = true;
  out.latitude_deg = lat;
  out.longitude_deg = lon;
  out.altitude_m = alt + sep;
  return ParseStatus::kOk;
}

ParseStatus parse_pashr(const Fields& f, const AttitudeSigns& signs, fusion::InsSample& out, NmeaExtras& extras,
                        std::string& error) {
  using fusion::InsMode;
  out = fusion::InsSample{};
  extras = NmeaExtras{};
  if (f.count < 6 || f.count > 12) {
    error = std::string(f.address()) + ": " + std::to_string(f.count - 1) + " fields, 11 expected";
    return ParseStatus::kMalformed;
  }
  if (!f[1].empty()) {
    double t = 0;
    if (!parse_nmea_time(f[1], t)) {
      error = field_error(f, 1, "UTC time", "hhmmss.sss");
      return ParseStatus::kMalformed;
    }
    extras.utc_time_of_day_s = t;
  }
  double heading = 0, roll = 0, pitch = 0, scratch = 0;
  const FieldRead hr = read_ranged(f, 2, "heading", 0, 360, heading, error);
  if (hr == FieldRead::kBad) return ParseStatus::kMalformed;
  if (hr == FieldRead::kOk && f[3] != "T") {
    error = field_error(f, 3, "true heading flag", "T");
    return ParseStatus::kMalformed;
  }
  const FieldRead rr = read_ranged(f, 4, "roll", -180, 180, roll, error);
  if (rr == FieldRead::kBad) return ParseStatus::kMalformed;
  const FieldRead pr = read_ranged(f, 5, "pitch", -90, 90, pitch, error);
  if (pr == FieldRead::kBad) return ParseStatus::kMalformed;
  if (read_ranged(f, 6, "heave", -100, 100, scratch, error) == FieldRead::kBad ||
      read_ranged(f, 7, "roll std-dev", 0, 180, scratch, error) == FieldRead::kBad ||
      read_ranged(f, 8, "pitch std-dev", 0, 180, scratch, error) == FieldRead::kBad ||
      read_ranged(f, 9, "heading std-dev", 0, 360, scratch, error) == FieldRead::kBad)
    return ParseStatus::kMalformed;
  long aiding = 0, imu = 0;
  if (!f[10].empty() && (!parse_integer(f[10], aiding) || aiding < 0 || aiding > 2)) {
    error = field_error(f, 10, "aiding status", "0, 1 or 2");
    return ParseStatus::kMalformed;
  }
  if (!f[11].empty() && (!parse_integer(f[11], imu) || imu < 0 || imu > 1)) {
    error = field_error(f, 11, "IMU status", "0 or 1");
    return ParseStatus::kMalformed;
  }
  out.mode = imu == 1 ? InsMode::kDynamicError : aiding == 1 ? InsMode::kGps : aiding == 2 ? InsMode::kGpsHeading
                                                                                        : InsMode::kPureInertial;
  if (hr != FieldRead::kOk || rr != FieldRead::kOk || pr != FieldRead::kOk) {
    error = std::string(f.address()) + ": heading, roll or pitch empty";
    return ParseStatus::kNoFix;
  }
  if (!fusion::ins_mode_usable(out.mode)) {
    error = std::string(f.address()) + ": IMU status 1 (IMU out)";
    return ParseStatus::kNoFix;
  }
  out.has_attitude = true;
  out.heading_deg = heading == 360.0 ? 0.0 : heading;
  out.roll_deg = signs.flip_roll ? -roll : roll;
  out.pitch_deg = signs.flip_pitch ? -pitch : pitch;
  return ParseStatus::kOk;
}

ParseStatus parse_hdt(const Fields& f, double& heading_deg, std::string& error) {
  if (f.count != 3) {
    error = std::string(f.address()) + ": " + std::to_string(f.count - 1) + " fields, 2 expected";
    return ParseStatus::kMalformed;
  }
  double h = 0;
  const FieldRead r = read_ranged(f, 1, "heading", 0, 360, h, error);
  if (r == FieldRead::kBad) return ParseStatus::kMalformed;
  if (f[2] != "T") {
    error = field_error(f, 2, "true heading flag", "T");
    return ParseStatus::kMalformed;
  }
  if (r == FieldRead::kEmpty) {
    error = std::string(f.address()) + ": heading empty (no fix)";
    return ParseStatus::kNoFix;
  }
  heading_deg = h == 360.0 ? 0.0 : h;
  return ParseStatus::kOk;
}

}  // namespace rhpos::ins
