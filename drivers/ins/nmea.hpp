#pragma once
/// NMEA 0183 position and attitude: $--GGA (position), $PASHR (attitude), $--HDT (true heading), as
/// output by OxTS, Applanix, Hemisphere and most GNSS/INS units with an NMEA port.
///
/// Protocol notes:
/// - Envelope and checksum: sentence.hpp. Any talker is accepted for GGA and HDT (GP, GN, GL, IN, ...).
/// - `$--GGA,hhmmss.ss,ddmm.mmmm,N|S,dddmm.mmmm,E|W,q,nn,hdop,alt,M,sep,M,age,station*hh`
///   q (fix quality): 0 invalid, 1 GPS, 2 DGPS, 3 PPS, 4 RTK fixed, 5 RTK float, 6 dead reckoning,
///   7 manual input, 8 simulator. alt is above mean sea level, sep the geoid separation; the sample's
///   altitude is alt + sep (ellipsoidal; alt alone when sep is empty). Without a fix a receiver
///   sends empty fields (`$GPGGA,,,,,,0,,,,M,,M,,*66`): that is "no fix", never a zero position.
///   Quality 0, 7 and 8 are not used as a position.
/// - `$PASHR,hhmmss.sss,HHH.HH,T,RRR.RR,PPP.PP,heave,roll_std,pitch_std,heading_std,aiding,imu*hh`
///   (Ashtech-proprietary id, also used by Applanix POS and OxTS). Heading true, degree clockwise
///   from north; roll positive port side up (right side down), pitch positive bow up: the TSS
///   convention, which is frames.md's; the configured flips handle units set up otherwise. Heave m;
///   std-devs degree; aiding 0 none, 1 GPS, 2 GPS and GAMS (dual antenna); imu 0 satisfactory,
///   1 IMU out. Hemisphere's variant ends after heading_std with one flag: read the same way.
///   Modes: aiding 0 or empty -> pure inertial, 1 -> GPS, 2 -> GPS heading; imu 1 -> dynamic error
///   (not usable). OxTS rst39 (data/real) sends aiding 1, imu 0 at 25 Hz.
/// - `$--HDT,hhh.hh,T*hh`: true heading of a GNSS compass; `$GPHDT,,T*1B` without a fix.
/// - Other sentences (RMC, VTG, ZDA, ...) are verified, skipped and counted by the decoder.

#include <optional>
#include <string>

#include "drivers/ins/sentence.hpp"
#include "fusion/ins_sample.hpp"

namespace rhpos::ins {

/// The full sentence `$GPGGA,...*hh` (no CR LF) for `s` at UTC time of day `utc_time_of_day_s`:
/// latitude/longitude with 7 decimals of minutes, altitude with 3 decimals and a geoid separation of
/// 0 (so alt is the sample's altitude). Quality from the mode: RTK 4, inertial-only modes 6, other
/// usable modes 1; without a position (or in an unusable mode) quality 0 and empty fields.
std::string format_gpgga(const fusion::InsSample& s, double utc_time_of_day_s, int satellites = 8,
                         double hdop = 1.0);

/// The full sentence `$PASHR,...*hh` (no CR LF): heading, roll, pitch with 2 decimals (as OxTS),
/// heave 0, the given std-devs with 3 decimals, aiding from the mode (GPS/RTK 1, GPS heading or
/// differential heading 2, else 0), imu flag 1 in an unusable mode. Empty angles without attitude.
std::string format_pashr(const fusion::InsSample& s, double utc_time_of_day_s, double roll_std_deg = 0.05,
                         double pitch_std_deg = 0.05, double heading_std_deg = 0.1);

/// The full sentence `$GPHDT,hhh.hhh,T*hh` (empty heading without attitude).
std::string format_gphdt(const fusion::InsSample& s);

/// What a GGA, PASHR or HDT carried beyond the sample.
struct NmeaExtras {
  std::optional<double> utc_time_of_day_s;  ///< the sentence's time field, when present
  int fix_quality = -1;                     ///< GGA q, -1 when empty
  int satellites = -1;                      ///< GGA nn, -1 when empty
};

/// Parses a verified $--GGA into a position-only sample (has_position, mode from the quality).
ParseStatus parse_gga(const Fields& f, fusion::InsSample& out, NmeaExtras& extras, std::string& error);

/// Parses a verified $PASHR into an attitude-only sample, applying the configured sign flips.
ParseStatus parse_pashr(const Fields& f, const AttitudeSigns& signs, fusion::InsSample& out, NmeaExtras& extras,
                        std::string& error);

/// Parses a verified $--HDT: the true heading, degree in [0, 360).
ParseStatus parse_hdt(const Fields& f, double& heading_deg, std::string& error);

}  // namespace rhpos::ins
