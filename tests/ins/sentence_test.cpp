// Envelope, formatters and parsers of the INS sentences, on hand-made and real sentences.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <deque>
#include <fstream>

#include "drivers/ins/gpfpd.hpp"
#include "drivers/ins/ins_log.hpp"
#include "drivers/ins/nmea.hpp"
#include "drivers/ins/sentence.hpp"

namespace rhpos::ins {
namespace {

/// Opens a sentence whose envelope must be fine; the text is kept alive for the returned views.
Fields open_ok(const std::string& s) {
  static std::deque<std::string> kept;
  kept.push_back(s);
  Fields f;
  std::string error;
  EXPECT_EQ(open_sentence(kept.back(), f, error), EnvelopeStatus::kOk) << s << ": " << error;
  return f;
}

TEST(Envelope, ChecksumOfRealSentences) {
  // From data/real: a Hemisphere receiver without a fix, and OxTS RST39.
  EXPECT_EQ(nmea_checksum("GPHDT,,T"), 0x1B);
  EXPECT_EQ(nmea_checksum("GPGGA,,,,,,0,,,,M,,M,,"), 0x66);
  EXPECT_EQ(finish_sentence("PASHR,204132.000,010.51,T,+00.39,-00.79,-00.84,0.151,0.075,0.555,1,0"),
            "$PASHR,204132.000,010.51,T,+00.39,-00.79,-00.84,0.151,0.075,0.555,1,0*03");
}

TEST(Envelope, RejectsWhatIsWrongAndSaysWhy) {
  Fields f;
  std::string error;
  EXPECT_EQ(open_sentence("$GPHDT,,T*1C", f, error), EnvelopeStatus::kBadChecksum);
  EXPECT_NE(error.find("1C"), std::string::npos);
  EXPECT_NE(error.find("1B"), std::string::npos);
  EXPECT_EQ(open_sentence("$GPHDT,,T", f, error), EnvelopeStatus::kMalformed);
  EXPECT_NE(error.find("checksum"), std::string::npos);
  EXPECT_EQ(open_sentence("GPHDT,,T*1B", f, error), EnvelopeStatus::kMalformed);
  EXPECT_EQ(open_sentence("$GPHDT,,T*1G", f, error), EnvelopeStatus::kMalformed);
  EXPECT_EQ(open_sentence(std::string("$GPH\0T,,T*1B", 12), f, error), EnvelopeStatus::kMalformed);
  EXPECT_EQ(open_sentence("$GPHDT,,T*1b\r\n", f, error), EnvelopeStatus::kOk) << error;  // lower case, CR LF
  EXPECT_EQ(f.count, 3u);
  EXPECT_EQ(f.address(), "GPHDT");
}

TEST(Gpfpd, FormatsTheDocumentedLayout) {
  fusion::InsSample s;
  s.gps_time_s = 183245.25;
  s.has_attitude = true;
  s.heading_deg = 270.132;
  s.pitch_deg = 0.021;
  s.roll_deg = 0.251;
  s.has_position = true;
  s.latitude_deg = 34.2641234;
  s.longitude_deg = 108.9412345;
  s.altitude_m = 412.35;
  s.has_velocity = true;
  s.ve_mps = 0.001;
  s.vn_mps = -0.002;
  s.vu_mps = 0;
  s.mode = fusion::InsMode::kPureInertial;
  const std::string body =
      "GPFPD,2345,183245.250,270.132,0.021,0.251,34.2641234,108.9412345,412.35,0.001,-0.002,0.000,0.000,0,0,08";
  EXPECT_EQ(format_gpfpd(s, 2345), finish_sentence(body));

  const Fields f = open_ok(format_gpfpd(s, 2345));
  fusion::InsSample p;
  int week = 0;
  std::string error;
  ASSERT_EQ(parse_gpfpd(f, {}, p, week, error), ParseStatus::kOk) << error;
  EXPECT_EQ(week, 2345);
  EXPECT_DOUBLE_EQ(p.gps_time_s, 183245.25);
  EXPECT_DOUBLE_EQ(p.heading_deg, 270.132);
  EXPECT_DOUBLE_EQ(p.pitch_deg, 0.021);
  EXPECT_DOUBLE_EQ(p.roll_deg, 0.251);
  EXPECT_DOUBLE_EQ(p.latitude_deg, 34.2641234);
  EXPECT_DOUBLE_EQ(p.longitude_deg, 108.9412345);
  EXPECT_DOUBLE_EQ(p.altitude_m, 412.35);
  EXPECT_DOUBLE_EQ(p.vn_mps, -0.002);
  EXPECT_EQ(p.mode, fusion::InsMode::kPureInertial);
  EXPECT_TRUE(p.has_attitude && p.has_position && p.has_velocity);

  ASSERT_EQ(parse_gpfpd(f, {true, true}, p, week, error), ParseStatus::kOk);
  EXPECT_DOUBLE_EQ(p.pitch_deg, -0.021);
  EXPECT_DOUBLE_EQ(p.roll_deg, -0.251);
  EXPECT_DOUBLE_EQ(p.heading_deg, 270.132);  // heading is never flipped
}

TEST(Gpfpd, EmptyFieldsAreNoFixNeverZero) {
  fusion::InsSample p;
  int week = 0;
  std::string error;
  // Position empty, attitude present: attitude only.
  Fields f = open_ok(finish_sentence("GPFPD,2345,10.000,12.500,1.0,-2.0,,,,,,,0.000,0,0,08"));
  ASSERT_EQ(parse_gpfpd(f, {}, p, week, error), ParseStatus::kOk) << error;
  EXPECT_TRUE(p.has_attitude);
  EXPECT_FALSE(p.has_position);
  EXPECT_FALSE(p.has_velocity);
  // Heading empty: the attitude group is not used, the position is.
  f = open_ok(finish_sentence("GPFPD,2345,10.000,,1.0,-2.0,34.1,108.2,400.0,,,,0.000,0,0,08"));
  ASSERT_EQ(parse_gpfpd(f, {}, p, week, error), ParseStatus::kOk) << error;
  EXPECT_FALSE(p.has_attitude);
  EXPECT_TRUE(p.has_position);
  // Nothing at all: no fix.
  f = open_ok(finish_sentence("GPFPD,,,,,,,,,,,,,,,08"));
  EXPECT_EQ(parse_gpfpd(f, {}, p, week, error), ParseStatus::kNoFix);
  EXPECT_EQ(week, -1);
  // An initialising unit prints zeros: its mode makes it no fix.
  f = open_ok(finish_sentence("GPFPD,2345,10.000,0.000,0.000,0.000,0.0000000,0.0000000,0.00,0.000,0.000,0.000,0.000,0,0,00"));
  EXPECT_EQ(parse_gpfpd(f, {}, p, week, error), ParseStatus::kNoFix);
  EXPECT_EQ(p.mode, fusion::InsMode::kInit);
  EXPECT_FALSE(p.has_position || p.has_attitude);
  // A usable mode with a 0/0 position still has no position.
  f = open_ok(finish_sentence("GPFPD,2345,10.000,,,,0.0000000,0.0000000,0.00,,,,0.000,0,0,08"));
  EXPECT_EQ(parse_gpfpd(f, {}, p, week, error), ParseStatus::kNoFix);
}

TEST(Gpfpd, OutOfRangeFieldsAreMalformedWithTheFieldNamed) {
  fusion::InsSample p;
  int week = 0;
  std::string error;
  Fields f = open_ok(finish_sentence("GPFPD,2345,10.000,361.0,1.0,-2.0,,,,,,,0.000,0,0,08"));
  EXPECT_EQ(parse_gpfpd(f, {}, p, week, error), ParseStatus::kMalformed);
  EXPECT_NE(error.find("Heading"), std::string::npos) << error;
  f = open_ok(finish_sentence("GPFPD,2345,10.000,1.0,91.0,-2.0,,,,,,,0.000,0,0,08"));
  EXPECT_EQ(parse_gpfpd(f, {}, p, week, error), ParseStatus::kMalformed);
  EXPECT_NE(error.find("Pitch"), std::string::npos) << error;
  f = open_ok(finish_sentence("GPFPD,2345,10.000,1.0,1.0,-2.0,95.0,108.0,1.0,,,,0.000,0,0,08"));
  EXPECT_EQ(parse_gpfpd(f, {}, p, week, error), ParseStatus::kMalformed);
  EXPECT_NE(error.find("Latitude"), std::string::npos) << error;
  f = open_ok(finish_sentence("GPFPD,2345,10.000,1.0,1.0,-2.0,,,,,,,0.000,0,0,8"));
  EXPECT_EQ(parse_gpfpd(f, {}, p, week, error), ParseStatus::kMalformed);
  EXPECT_NE(error.find("Status"), std::string::npos) << error;
  f = open_ok(finish_sentence("GPFPD,2345,10.000,1.0,1.0,-2.0,,,,,,,0.000,0,0"));
  EXPECT_EQ(parse_gpfpd(f, {}, p, week, error), ParseStatus::kMalformed);
  f = open_ok(finish_sentence("GPFPD,2345,10.000,1.0x,1.0,-2.0,,,,,,,0.000,0,0,08"));
  EXPECT_EQ(parse_gpfpd(f, {}, p, week, error), ParseStatus::kMalformed);
}

TEST(Gpfpd, StatusLowCharacterIsTheMode) {
  const std::pair<const char*, fusion::InsMode> cases[] = {
      {"03", fusion::InsMode::kGps}, {"05", fusion::InsMode::kRtk}, {"19", fusion::InsMode::kZeroVelocity},
      {"0B", fusion::InsMode::kDifferentialHeading}, {"0c", fusion::InsMode::kDynamicAlignment}};
  for (const auto& [code, mode] : cases) {
    const Fields f = open_ok(finish_sentence(std::string("GPFPD,2345,10.000,1.0,1.0,-2.0,,,,,,,0.000,0,0,") + code));
    fusion::InsSample p;
    int week = 0;
    std::string error;
    EXPECT_EQ(parse_gpfpd(f, {}, p, week, error), ParseStatus::kOk) << code << error;
    EXPECT_EQ(p.mode, mode) << code;
  }
  const Fields f = open_ok(finish_sentence("GPFPD,2345,10.000,1.0,1.0,-2.0,,,,,,,0.000,0,0,0F"));
  fusion::InsSample p;
  int week = 0;
  std::string error;
  EXPECT_EQ(parse_gpfpd(f, {}, p, week, error), ParseStatus::kNoFix);
  EXPECT_EQ(p.mode, fusion::InsMode::kDynamicError);
}

TEST(Gtimu, RoundTrip) {
  fusion::ImuSample s;
  s.gps_time_s = 1000.005;
  s.gyro_dps[0] = 0.000123;
  s.gyro_dps[1] = -15.5;
  s.gyro_dps[2] = 1.25;
  s.accel_g[0] = -0.001;
  s.accel_g[1] = 0.002;
  s.accel_g[2] = 1.000321;
  s.temperature_c = 41.5;
  const std::string text = format_gtimu(s, 2345);
  EXPECT_EQ(text, finish_sentence("GTIMU,2345,1000.005,0.000123,-15.500000,1.250000,-0.001000,0.002000,1.000321,41.5"));
  fusion::ImuSample p;
  int week = 0;
  std::string error;
  ASSERT_EQ(parse_gtimu(open_ok(text), p, week, error), ParseStatus::kOk) << error;
  EXPECT_EQ(week, 2345);
  for (int k = 0; k < 3; ++k) {
    EXPECT_DOUBLE_EQ(p.gyro_dps[k], s.gyro_dps[k]);
    EXPECT_DOUBLE_EQ(p.accel_g[k], s.accel_g[k]);
  }
  EXPECT_DOUBLE_EQ(p.temperature_c, 41.5);
  EXPECT_EQ(parse_gtimu(open_ok(finish_sentence("GTIMU,2345,1000.005,,0.1,0.1,0,0,1,")), p, week, error),
            ParseStatus::kNoFix);
  EXPECT_EQ(parse_gtimu(open_ok(finish_sentence("GTIMU,2345,1000.005,0.1,0.1,0.1,0,0,1,")), p, week, error),
            ParseStatus::kOk);
  EXPECT_TRUE(std::isnan(p.temperature_c));
}

TEST(Nmea, RealOxtsSentences) {
  fusion::InsSample p;
  NmeaExtras x;
  std::string error;
  ASSERT_EQ(parse_pashr(open_ok("$PASHR,204132.000,010.51,T,+00.39,-00.79,-00.84,0.151,0.075,0.555,1,0*03"), {}, p,
                        x, error),
            ParseStatus::kOk)
      << error;
  EXPECT_TRUE(p.has_attitude);
  EXPECT_FALSE(p.has_position);
  EXPECT_DOUBLE_EQ(p.heading_deg, 10.51);
  EXPECT_DOUBLE_EQ(p.roll_deg, 0.39);
  EXPECT_DOUBLE_EQ(p.pitch_deg, -0.79);
  EXPECT_EQ(p.mode, fusion::InsMode::kGps);
  ASSERT_TRUE(x.utc_time_of_day_s);
  EXPECT_NEAR(*x.utc_time_of_day_s, 20 * 3600 + 41 * 60 + 32.0, 1e-9);

  ASSERT_EQ(parse_gga(open_ok("$GPGGA,204132.10,4205.733715,N,08802.040978,W,2,08,1.0,221.921,M,,,3,0138*15"), p, x,
                      error),
            ParseStatus::kOk)
      << error;
  EXPECT_TRUE(p.has_position);
  EXPECT_NEAR(p.latitude_deg, 42 + 5.733715 / 60, 1e-12);
  EXPECT_NEAR(p.longitude_deg, -(88 + 2.040978 / 60), 1e-12);
  EXPECT_DOUBLE_EQ(p.altitude_m, 221.921);
  EXPECT_EQ(x.fix_quality, 2);
  EXPECT_EQ(x.satellites, 8);
}

TEST(Nmea, EmptyFieldsOfAReceiverWithoutFix) {
  fusion::InsSample p;
  NmeaExtras x;
  std::string error;
  EXPECT_EQ(parse_gga(open_ok("$GPGGA,,,,,,0,,,,M,,M,,*66"), p, x, error), ParseStatus::kNoFix);
  EXPECT_FALSE(p.has_position);
  double h = -1;
  EXPECT_EQ(parse_hdt(open_ok("$GPHDT,,T*1B"), h, error), ParseStatus::kNoFix);
  EXPECT_EQ(h, -1);
  EXPECT_EQ(parse_hdt(open_ok(finish_sentence("GPHDT,274.07,T")), h, error), ParseStatus::kOk);
  EXPECT_DOUBLE_EQ(h, 274.07);
  // A position with quality 0 is not a fix either.
  EXPECT_EQ(parse_gga(open_ok(finish_sentence("GPGGA,101010.00,4205.7,N,08802.0,W,0,00,,221.9,M,,M,,")), p, x, error),
            ParseStatus::kNoFix);
  EXPECT_EQ(parse_pashr(open_ok(finish_sentence("PASHR,101010.000,,T,,,,,,,0,0")), {}, p, x, error),
            ParseStatus::kNoFix);
  EXPECT_FALSE(p.has_attitude);
}

TEST(Nmea, MalformedFields) {
  fusion::InsSample p;
  NmeaExtras x;
  std::string error;
  EXPECT_EQ(parse_gga(open_ok(finish_sentence("GPGGA,204132.10,4265.7,N,08802.0,W,1,08,1.0,221.9,M,,,,")), p, x, error),
            ParseStatus::kMalformed);  // 65 minutes
  EXPECT_NE(error.find("latitude"), std::string::npos) << error;
  EXPECT_EQ(parse_gga(open_ok(finish_sentence("GPGGA,204132.10,4205.7,X,08802.0,W,1,08,1.0,221.9,M,,,,")), p, x, error),
            ParseStatus::kMalformed);
  EXPECT_EQ(parse_gga(open_ok(finish_sentence("GPGGA,254132.10,4205.7,N,08802.0,W,1,08,1.0,221.9,M,,,,")), p, x, error),
            ParseStatus::kMalformed);  // hour 25
  EXPECT_EQ(parse_pashr(open_ok(finish_sentence("PASHR,204132.000,010.51,M,+00.39,-00.79,-00.84,0.1,0.1,0.5,1,0")),
                        {}, p, x, error),
            ParseStatus::kMalformed);  // magnetic heading
  EXPECT_EQ(parse_pashr(open_ok(finish_sentence("PASHR,204132.000,010.51,T,+00.39,-95.00,-00.84,0.1,0.1,0.5,1,0")),
                        {}, p, x, error),
            ParseStatus::kMalformed);
  EXPECT_NE(error.find("pitch"), std::string::npos) << error;
}

TEST(Nmea, FormattersRoundTrip) {
  fusion::InsSample s;
  s.has_position = s.has_attitude = true;
  s.latitude_deg = -42.0956123;
  s.longitude_deg = 88.0340456;
  s.altitude_m = 221.921;
  s.heading_deg = 274.07;
  s.roll_deg = -1.25;
  s.pitch_deg = 0.5;
  s.mode = fusion::InsMode::kRtk;
  const double tod = 20 * 3600 + 41 * 60 + 32.25;
  fusion::InsSample p;
  NmeaExtras x;
  std::string error;
  const std::string gga = format_gpgga(s, tod);
  ASSERT_EQ(parse_gga(open_ok(gga), p, x, error), ParseStatus::kOk) << gga << error;
  EXPECT_NEAR(p.latitude_deg, s.latitude_deg, 1e-9);
  EXPECT_NEAR(p.longitude_deg, s.longitude_deg, 1e-9);
  EXPECT_NEAR(p.altitude_m, s.altitude_m, 1e-9);
  EXPECT_EQ(x.fix_quality, 4);
  EXPECT_NEAR(*x.utc_time_of_day_s, tod, 1e-9);
  const std::string pashr = format_pashr(s, tod);
  EXPECT_EQ(pashr, finish_sentence("PASHR,204132.250,274.07,T,-01.25,+00.50,+0.00,0.050,0.050,0.100,1,0"));
  ASSERT_EQ(parse_pashr(open_ok(pashr), {}, p, x, error), ParseStatus::kOk) << error;
  EXPECT_DOUBLE_EQ(p.roll_deg, -1.25);
  EXPECT_DOUBLE_EQ(p.pitch_deg, 0.5);
  double h = 0;
  ASSERT_EQ(parse_hdt(open_ok(format_gphdt(s)), h, error), ParseStatus::kOk);
  EXPECT_DOUBLE_EQ(h, 274.07);

  fusion::InsSample none;
  none.mode = fusion::InsMode::kPureInertial;
  EXPECT_EQ(parse_gga(open_ok(format_gpgga(none, tod)), p, x, error), ParseStatus::kNoFix);
  EXPECT_EQ(parse_pashr(open_ok(format_pashr(none, tod)), {}, p, x, error), ParseStatus::kNoFix);
  // Minutes that round up carry into the degrees instead of printing 60.
  s.latitude_deg = 41.99999999999;
  EXPECT_NE(format_gpgga(s, tod).find("4200.0000000,N"), std::string::npos) << format_gpgga(s, tod);
}

TEST(InsLog, ParsesAndFormatsLines) {
  const auto l = parse_ins_log_line("1234.000250 $GPHDT,,T*1B\r");
  ASSERT_TRUE(l);
  EXPECT_EQ(l->t_us, 1234000250);
  EXPECT_DOUBLE_EQ(l->t_s, 1234.00025);
  EXPECT_EQ(l->sentence, "$GPHDT,,T*1B");
  EXPECT_EQ(format_ins_log_line(int64_t{1234000250}, "$GPHDT,,T*1B"), "1234.000250 $GPHDT,,T*1B");
  EXPECT_EQ(format_ins_log_line(12.5, "$X*00"), "12.500000 $X*00");
  std::string error;
  EXPECT_FALSE(parse_ins_log_line("1234.00025 $GPHDT,,T*1B", &error));
  EXPECT_NE(error.find("6 digits"), std::string::npos);
  EXPECT_FALSE(parse_ins_log_line("$GPHDT,,T*1B", &error));
  EXPECT_FALSE(parse_ins_log_line("12a4.000250 $GPHDT,,T*1B", &error));
  EXPECT_FALSE(parse_ins_log_line("1234.000250 ", &error));
  EXPECT_TRUE(has_ins_log_prefix("0.000001 $X"));
  EXPECT_FALSE(has_ins_log_prefix("$GPGGA,1.000000 x"));
}

TEST(InsLog, ReaderStreamsAFile) {
  const std::string path = ::testing::TempDir() + "/rhpos_ins_log_reader_test.log";
  {
    std::ofstream out(path, std::ios::binary);
    out << "# recorded by a test\n"
        << format_ins_log_line(int64_t{5000001}, "$GPHDT,,T*1B") << "\n"
        << "\n"
        << "garbage line\n"
        << format_ins_log_line(int64_t{5000002}, "$GPHDT,,T*1B") << "\r\n";
  }
  InsLogReader r(path);
  ASSERT_TRUE(r.ok()) << r.error();
  auto a = r.next();
  ASSERT_TRUE(a);
  EXPECT_EQ(a->t_us, 5000001);
  EXPECT_EQ(a->sentence, "$GPHDT,,T*1B");
  auto b = r.next();
  ASSERT_TRUE(b);
  EXPECT_EQ(b->t_us, 5000002);
  EXPECT_EQ(b->sentence, "$GPHDT,,T*1B");
  EXPECT_EQ(r.bad_lines(), 1u);
  EXPECT_EQ(r.last_error().rfind("line 4: ", 0), 0u) << r.last_error();
  EXPECT_FALSE(r.next());
  std::remove(path.c_str());
  InsLogReader missing(path);
  EXPECT_FALSE(missing.ok());
  EXPECT_NE(missing.error().find(path), std::string::npos);
}

}  // namespace
}  // namespace rhpos::ins
