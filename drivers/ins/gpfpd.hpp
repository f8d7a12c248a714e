#pragma once
/// $GPFPD (navigation) and $GTIMU (raw IMU): the ASCII output of the StarNeto-style strapdown INS
/// family that is widespread in Chinese mining equipment (and of the SIRIUS-F002 on its serial port).
///
/// Protocol notes:
/// - Envelope: NMEA 0183 framing (sentence.hpp), XOR checksum; the lines are longer than NMEA's 82
///   characters. Typical rates 100-200 Hz at 115200 baud.
/// - `$GPFPD,GPSWeek,GPSTime,Heading,Pitch,Roll,Latitude,Longitude,Altitude,Ve,Vn,Vu,Baseline,NSV1,NSV2,Status*hh`
///   GPSTime: seconds of the GPS week (0-604800); Heading 0-360 degree clockwise from north (true);
///   Pitch -90..90 degree, positive nose up; Roll -180..180 degree, positive right side down (the
///   vendor's right-handed X right / Y forward / Z up body axes, which are frames.md's signs; units
///   installed otherwise are handled by the configured pitch/roll flips). Latitude/Longitude degree,
///   7 decimals; Altitude m; Ve, Vn, Vu m/s (ENU); Baseline m (dual-antenna, 0 without); NSV1, NSV2
///   satellite counts (0 underground).
/// - Status: two hex characters. The low character is the solution mode: 0 init, 1 coarse align,
///   2 fine align, 3 GPS, 4 GPS heading, 5 RTK, 6 DMI, 7 DMI calibration, 8 pure inertial,
///   9 zero-velocity update, A VG, B differential heading, C dynamic alignment, F dynamic error
///   (fusion::InsMode). The high character carries vendor flags and is not interpreted.
/// - Units print zero latitude/longitude and attitude while initialising; a sample is only "usable"
///   when the mode is (fusion::ins_mode_usable), and a 0/0 position is never taken as a position.
/// - `$GTIMU,GPSWeek,GPSTime,GyroX,GyroY,GyroZ,AccX,AccY,AccZ,Tpr*hh`: gyro degree/s, acceleration
///   g, temperature degree C, axes of the INS frame I. Written here with 6 decimals (the 1e-6
///   resolution of the unit's Modbus registers); any precision is read.
/// - Empty fields mean "not available": never read as zero.

#include <string>

#include "drivers/ins/sentence.hpp"
#include "fusion/ins_sample.hpp"

namespace rhpos::ins {

/// The full sentence `$GPFPD,...*hh` (no CR LF) for sample `s`: fields are left empty when the
/// sample lacks attitude, position or velocity; Baseline, NSV1, NSV2 are 0; Status "0<mode>".
std::string format_gpfpd(const fusion::InsSample& s, int gps_week);

/// The full sentence `$GTIMU,...*hh` (no CR LF); the temperature is empty when NaN.
std::string format_gtimu(const fusion::ImuSample& s, int gps_week);

/// Parses the fields of a verified $GPFPD (open_sentence). Fills everything of `out` but t_s;
/// `gps_week` is -1 when empty. kNoFix when neither attitude nor position is present or the mode is
/// not usable (the mode is still set in `out`).
ParseStatus parse_gpfpd(const Fields& f, const AttitudeSigns& signs, fusion::InsSample& out, int& gps_week,
                        std::string& error);

/// Parses the fields of a verified $GTIMU. kNoFix when a gyro or accelerometer field is empty.
/// temperature_c is NaN when its field is empty.
ParseStatus parse_gtimu(const Fields& f, fusion::ImuSample& out, int& gps_week, std::string& error);

}  // namespace rhpos::ins
