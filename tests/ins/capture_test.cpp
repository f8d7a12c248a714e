// Line framing, the sentence decoder and whole-capture decoding, against the real captures' golden files.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <random>
#include <sstream>
#include <vector>

#include "drivers/ins/capture.hpp"
#include "drivers/ins/gpfpd.hpp"
#include "drivers/ins/ins_log.hpp"
#include "drivers/ins/line_framer.hpp"
#include "drivers/ins/nmea.hpp"
#include "drivers/ins/sentence_decoder.hpp"

namespace rhpos::ins {
namespace {

std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  EXPECT_TRUE(in) << path;
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

fusion::InsSample nav_sample(double heading_deg) {
  fusion::InsSample s;
  s.gps_time_s = 1000;
  s.has_attitude = s.has_position = s.has_velocity = true;
  s.heading_deg = heading_deg;
  s.pitch_deg = 1.5;
  s.roll_deg = -0.5;
  s.latitude_deg = 34.2641234;
  s.longitude_deg = 108.9412345;
  s.altitude_m = 412.35;
  s.mode = fusion::InsMode::kPureInertial;
  return s;
}

struct Framed {
  std::vector<std::string> lines;
  std::vector<LineFlaw> flaws;
};

Framed frame(LineFramer& f, std::string_view bytes) {
  Framed out;
  f.feed(bytes, [&](std::string_view l, LineFlaw flaw) {
    out.lines.emplace_back(l);
    out.flaws.push_back(flaw);
  });
  return out;
}

TEST(LineFramer, PartialReadsJoinIntoOneLine) {
  LineFramer f;
  const std::string s = format_gpfpd(nav_sample(10), 2345) + "\r\n";
  Framed all;
  for (size_t i = 0; i < s.size(); i += 7) {
    const Framed part = frame(f, std::string_view(s).substr(i, 7));
    all.lines.insert(all.lines.end(), part.lines.begin(), part.lines.end());
  }
  ASSERT_EQ(all.lines.size(), 1u);
  EXPECT_EQ(all.lines[0], s.substr(0, s.size() - 2));
}

TEST(LineFramer, ReportsWhereInTheFeedEachLineEnded) {
  LineFramer f;
  const std::string a = "$A*00", b = "$BB*00";
  const std::string bytes = "xx" + a + "\r\n" + b + "\n" + "$C";
  std::vector<size_t> ends;
  f.feed(bytes, [&](std::string_view, LineFlaw) { ends.push_back(f.feed_offset()); });
  ASSERT_EQ(ends.size(), 2u);
  EXPECT_EQ(ends[0], 2 + a.size());                 // the CR after "$A*00"
  EXPECT_EQ(ends[1], 2 + a.size() + 2 + b.size());  // the LF after "$BB*00"
}

TEST(LineFramer, GarbageTruncationOverlongAndNul) {
  LineFramer f;
  const std::string good = format_gphdt(nav_sample(274.07));
  std::string bytes = "\x01\xff noise " + good + "\r\n";       // garbage before
  bytes += "$GPFPD,2345,1832";                                 // truncated by the next '$'
  bytes += good + "\n";
  bytes += "$GPGGA," + std::string(400, '9') + "\r\n";         // overlong
  bytes += good + "\r\n";
  bytes += std::string("$GPHDT,27\0" "4.07,T*00\r\n", 20);     // embedded NUL
  bytes += good + "\r\n";
  const Framed out = frame(f, bytes);
  ASSERT_EQ(out.lines.size(), 7u);
  EXPECT_EQ(out.flaws[0], LineFlaw::kNone);
  EXPECT_EQ(out.lines[0], good);
  EXPECT_EQ(out.flaws[1], LineFlaw::kTruncated);
  EXPECT_EQ(out.lines[1], "$GPFPD,2345,1832");
  EXPECT_EQ(out.lines[2], good);
  EXPECT_EQ(out.flaws[3], LineFlaw::kOverlong);
  EXPECT_EQ(out.lines[4], good);
  EXPECT_EQ(out.flaws[5], LineFlaw::kBadByte);
  EXPECT_EQ(out.lines[5], "$GPHDT,27");
  EXPECT_EQ(out.lines[6], good);
  EXPECT_EQ(out.flaws[6], LineFlaw::kNone);
  EXPECT_GE(f.garbage_bytes(), 9u);
}

TEST(SentenceDecoder, CountsEveryOutcomePerType) {
  SentenceDecoder dec;
  EXPECT_EQ(dec.decode(format_gpfpd(nav_sample(10), 2345), 1.0).outcome, Outcome::kUsed);
  const Decoded& d = dec.decode(format_gpfpd(nav_sample(20), 2345), 2.0);
  ASSERT_TRUE(d.has_nav);
  EXPECT_EQ(d.nav.t_s, 2.0);
  EXPECT_DOUBLE_EQ(d.nav.heading_deg, 20);
  std::string bad = format_gpfpd(nav_sample(30), 2345);
  bad[bad.size() - 1] = bad[bad.size() - 1] == '0' ? '1' : '0';
  EXPECT_EQ(dec.decode(bad, 3.0).outcome, Outcome::kBadChecksum);
  EXPECT_EQ(dec.decode("$GPFPD,2345,1832", 4.0, LineFlaw::kTruncated).outcome, Outcome::kMalformed);
  EXPECT_EQ(dec.decode(finish_sentence("GPFPD,,,,,,,,,,,,,,,08"), 5.0).outcome, Outcome::kNoFix);
  EXPECT_EQ(dec.decode(finish_sentence("GPRMC,204132.00,A"), 6.0).outcome, Outcome::kSkipped);
  const auto& c = dec.counters();
  EXPECT_EQ(c.total.sentences, 6u);
  EXPECT_EQ(c.total.used, 2u);
  EXPECT_EQ(c.total.bad_checksum, 1u);
  EXPECT_EQ(c.total.malformed, 1u);
  EXPECT_EQ(c.total.no_fix, 1u);
  EXPECT_EQ(c.total.skipped, 1u);
  ASSERT_NE(c.find("GPFPD"), nullptr);
  EXPECT_EQ(c.find("GPFPD")->sentences, 5u);
  EXPECT_EQ(c.find("GPRMC")->skipped, 1u);
}

TEST(SentenceDecoder, ConfiguredProtocolAndFlips) {
  config::Ins cfg;
  cfg.protocol = config::InsProtocol::kNmea;
  cfg.flip_roll = true;
  SentenceDecoder dec(DecoderOptions::from_config(cfg));
  EXPECT_EQ(dec.decode(format_gpfpd(nav_sample(10), 2345), 1.0).outcome, Outcome::kSkipped);
  const Decoded& d = dec.decode("$PASHR,204132.000,010.51,T,+00.39,-00.79,-00.84,0.151,0.075,0.555,1,0*03", 2.0);
  ASSERT_EQ(d.outcome, Outcome::kUsed);
  EXPECT_DOUBLE_EQ(d.nav.roll_deg, -0.39);
  EXPECT_DOUBLE_EQ(d.nav.pitch_deg, -0.79);
  cfg.protocol = config::InsProtocol::kGpfpd;
  SentenceDecoder g(DecoderOptions::from_config(cfg));
  EXPECT_EQ(g.decode(format_gtimu(fusion::ImuSample{}, 2345), 1.0).outcome, Outcome::kSkipped);  // use_imu off
  cfg.use_imu = true;
  SentenceDecoder gi(DecoderOptions::from_config(cfg));
  EXPECT_EQ(gi.decode(format_gtimu(fusion::ImuSample{}, 2345), 1.0).outcome, Outcome::kUsed);
}

TEST(SentenceDecoder, RandomGarbageNeverCrashesAndNeverLosesAGoodSentence) {
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> byte(0, 255), len(0, 40);
  std::string bytes;
  int good = 0;
  for (int i = 0; i < 500; ++i) {
    std::string junk;
    for (int n = len(rng); n > 0; --n) junk += static_cast<char>(byte(rng));
    bytes += junk;
    // A line end after the junk so the junk cannot swallow the sentence (a '$' in it would start a line).
    bytes += "\r\n" + format_gpfpd(nav_sample(i % 360), 2345) + "\r\n";
    ++good;
  }
  const CaptureSummary s = decode_capture(bytes, DecoderOptions{});
  EXPECT_GE(s.counters.total.used, static_cast<uint64_t>(good));
  const SentenceCounts* g = s.counters.find("GPFPD");
  ASSERT_NE(g, nullptr);
  EXPECT_GE(g->used, static_cast<uint64_t>(good));
  EXPECT_GT(s.garbage_bytes, 0u);
  EXPECT_LE(s.counters.by_type.size(), DecoderCounters::kMaxTypes);
}

TEST(Capture, InsLogWithTimePrefixes) {
  std::string log = "# a comment\n";
  log += format_ins_log_line(int64_t{1000000000}, format_gpfpd(nav_sample(10), 2345)) + "\n";
  log += format_ins_log_line(int64_t{1000010000}, format_gtimu(fusion::ImuSample{}, 2345)) + "\n";
  log += "1000.02 $GPHDT,,T*1B\n";  // microseconds not six digits
  log += format_ins_log_line(int64_t{1000030000}, "$GPHDT,,T*1C") + "\n";
  std::vector<double> times;
  const CaptureSummary s = decode_capture(log, DecoderOptions{}, [&](const Decoded& d, bool timed) {
    EXPECT_TRUE(timed);
    if (d.outcome == Outcome::kUsed) times.push_back(d.t_s);
  });
  EXPECT_EQ(s.format, CaptureFormat::kInsLog);
  EXPECT_EQ(s.comment_lines, 1u);
  EXPECT_EQ(s.counters.total.sentences, 4u);
  EXPECT_EQ(s.counters.total.used, 2u);
  EXPECT_EQ(s.counters.total.malformed, 1u);
  EXPECT_EQ(s.counters.total.bad_checksum, 1u);
  ASSERT_EQ(times.size(), 2u);
  EXPECT_DOUBLE_EQ(times[0], 1000.0);
  EXPECT_DOUBLE_EQ(times[1], 1000.01);
  ASSERT_EQ(s.first_errors.size(), 2u);
  EXPECT_EQ(s.first_errors[0].rfind("line 4: ", 0), 0u) << s.first_errors[0];
}

/// Decodes a real capture to CSV + JSON as `rhpos ins-decode` does and compares with the golden files.
struct GoldenRun {
  bool decoded = false;  ///< the capture was read; the tests stop at once when it was not
  CaptureSummary summary;
  std::string csv;
  std::vector<Decoded> used;
};

/// Reports the first differing line only (the files are long).
void expect_same_lines(const std::string& got, const std::string& want, const std::string& what) {
  std::istringstream g(got), w(want);
  std::string gl, wl;
  for (int line = 1;; ++line) {
    const bool more_g = static_cast<bool>(std::getline(g, gl)), more_w = static_cast<bool>(std::getline(w, wl));
    if (!more_g && !more_w) return;
    if (more_g != more_w || gl != wl) {
      ADD_FAILURE() << what << " line " << line << " differs (see tests/data/ins/README.md)\n  decoded: " << gl
                    << "\n  golden:  " << wl;
      return;
    }
  }
}

/// The counts of one sentence type; a type the capture lacks is a failure, not a null dereference.
const SentenceCounts& counts_of(const DecoderCounters& c, const std::string& type) {
  static const SentenceCounts none{};
  const SentenceCounts* found = c.find(type);
  if (!found) ADD_FAILURE() << "no " << type << " sentence counted";
  return found ? *found : none;
}

GoldenRun decode_real(const std::string& name) {
  GoldenRun r;
  std::string error;
  r.csv = capture_csv_header() + "\n";
  const auto s = decode_capture_file(std::string(RHPOS_REAL_DATA_DIR) + "/" + name, DecoderOptions{},
                                     [&](const Decoded& d, bool timed) {
                                       r.csv += capture_csv_row(d, timed) + "\n";
                                       if (d.outcome == Outcome::kUsed) r.used.push_back(d);
                                     },
                                     error);
  EXPECT_TRUE(s) << error;
  if (!s) return r;
  r.decoded = true;
  r.summary = *s;
  const std::string golden = std::string(RHPOS_TEST_DATA_DIR) + "/ins/" + name.substr(0, name.rfind(".log"));
  expect_same_lines(r.csv, read_file(golden + ".csv"), golden + ".csv");
  expect_same_lines(capture_summary_json(r.summary), read_file(golden + ".json"), golden + ".json");
  return r;
}

TEST(RealCapture, OxtsRst39) {
  const GoldenRun r = decode_real("oxts_rst39.nmea.log");
  ASSERT_TRUE(r.decoded);
  const auto& c = r.summary.counters;
  EXPECT_EQ(r.summary.format, CaptureFormat::kRaw);
  EXPECT_EQ(r.summary.comment_lines, 6u);
  EXPECT_EQ(r.summary.garbage_bytes, 0u);
  EXPECT_EQ(c.total.sentences, 152u);
  EXPECT_EQ(c.total.bad_checksum, 0u);
  EXPECT_EQ(c.total.malformed, 0u);
  EXPECT_EQ(counts_of(c, "PASHR").used, 100u);
  EXPECT_EQ(counts_of(c, "GPGGA").used, 40u);
  EXPECT_EQ(counts_of(c, "GPRMC").skipped, 4u);
  EXPECT_EQ(counts_of(c, "GPZDA").skipped, 4u);
  int gga = 0, pashr = 0;
  for (const Decoded& d : r.used) {
    if (d.type == "GPGGA") {
      ++gga;
      EXPECT_NEAR(d.nav.latitude_deg, 42.0956, 0.0005);
      EXPECT_NEAR(d.nav.longitude_deg, -88.0340, 0.0005);
    } else if (d.type == "PASHR") {
      ++pashr;
      ASSERT_TRUE(d.nav.has_attitude);
      EXPECT_GE(d.nav.heading_deg, 0);
      EXPECT_LT(d.nav.heading_deg, 360);
      EXPECT_LT(std::fabs(d.nav.roll_deg), 5);
      EXPECT_LT(std::fabs(d.nav.pitch_deg), 5);
    }
  }
  EXPECT_EQ(gga, 40);
  EXPECT_EQ(pashr, 100);
  EXPECT_DOUBLE_EQ(r.used.front().nav.heading_deg, 10.51);  // first line: heading 010.51, roll +0.39, pitch -0.79
  EXPECT_DOUBLE_EQ(r.used.front().nav.roll_deg, 0.39);
  EXPECT_DOUBLE_EQ(r.used.front().nav.pitch_deg, -0.79);
}

TEST(RealCapture, HemisphereNoFixThenFix) {
  const GoldenRun r = decode_real("hemisphere_hemi.nmea.log");
  ASSERT_TRUE(r.decoded);
  const auto& c = r.summary.counters;
  EXPECT_EQ(c.total.sentences, 753u);
  EXPECT_EQ(c.total.bad_checksum, 0u);
  EXPECT_EQ(c.total.malformed, 0u);
  EXPECT_EQ(counts_of(c, "GPGGA").sentences, 215u);
  EXPECT_GT(counts_of(c, "GPGGA").no_fix, 100u);
  EXPECT_GT(counts_of(c, "GPGGA").used, 0u);
  EXPECT_GT(counts_of(c, "GPHDT").no_fix, 100u);
  EXPECT_GT(counts_of(c, "GPHDT").used, 0u);
  EXPECT_EQ(counts_of(c, "GPVTG").skipped, 215u);
  EXPECT_EQ(counts_of(c, "GPZDA").skipped, 108u);
  for (const Decoded& d : r.used) {
    if (d.type == "GPGGA") {
      EXPECT_NEAR(d.nav.latitude_deg, 42.3637, 0.0005);
      EXPECT_NEAR(d.nav.longitude_deg, -71.0324, 0.0005);
    } else {
      ASSERT_EQ(d.type, "GPHDT");
      ASSERT_TRUE(d.true_heading_deg);
      EXPECT_NEAR(*d.true_heading_deg, 274, 1.0);
    }
  }
  // No-fix sentences never carry a zero position or heading into the CSV.
  std::istringstream rows(r.csv);
  std::string row;
  int no_fix_rows = 0;
  while (std::getline(rows, row)) {
    if (row.find(",no_fix,") == std::string::npos) continue;
    ++no_fix_rows;
    EXPECT_EQ(row.find_first_of("0123456789"), std::string::npos) << row;
  }
  EXPECT_EQ(no_fix_rows, static_cast<int>(c.total.no_fix));
}

}  // namespace
}  // namespace rhpos::ins
