// The real captures of tests/data/real, decoded and compared with the golden files of
// tests/data/lidar (provenance in its README).

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "drivers/lidar/capture_decode.hpp"
#include "drivers/lidar/packet.hpp"
#include "drivers/lidar/pcap.hpp"

using namespace rhpos;
using namespace rhpos::lidar;

namespace {
const std::string kReal = std::string(RHPOS_REAL_DATA_DIR) + "/";
const std::string kGolden = std::string(RHPOS_TEST_DATA_DIR) + "/lidar/";

std::vector<std::string> lines_of(const std::string& path) {
  std::ifstream f(path);
  std::vector<std::string> out;
  for (std::string line; std::getline(f, line);) out.push_back(line);
  return out;
}

/// gpsd-style: the first differing line, or "" when equal.
std::string first_difference(const std::vector<std::string>& got, const std::vector<std::string>& want) {
  for (size_t i = 0; i < std::max(got.size(), want.size()); ++i) {
    const std::string g = i < got.size() ? got[i] : "<end of output>";
    const std::string w = i < want.size() ? want[i] : "<end of golden file>";
    if (g != w) return "line " + std::to_string(i + 1) + ":\n  got    " + g + "\n  golden " + w;
  }
  return "";
}

CaptureDecodeResult decode_to(const std::string& capture, config::LidarProfile profile, const std::string& csv_path) {
  CaptureDecodeOptions o;
  o.profile = profile;
  o.ports = {2368};
  std::FILE* csv = csv_path.empty() ? nullptr : std::fopen(csv_path.c_str(), "w");
  auto r = decode_capture(capture, o, csv);
  if (csv) std::fclose(csv);
  return r;
}
}  // namespace

TEST(RealCapture, Vlp16AsTheReadmeSays) {
  const auto r = decode_to(kReal + "velodyne_vlp16.pcap", config::LidarProfile::kVlp16, "");
  ASSERT_TRUE(r.opened) << r.error;
  EXPECT_EQ(r.data_packets, 84u);
  EXPECT_EQ(r.skipped_packets, 16u);
  EXPECT_EQ(r.unrouted_by_port.at(8308), 16u);
  EXPECT_EQ(r.bad_packets, 0u);
  EXPECT_EQ(r.dropped_packets, 0u);
  EXPECT_EQ(r.revolutions, 1u);
  EXPECT_DOUBLE_EQ(r.first_azimuth_deg, 250.35);
  ASSERT_EQ(r.units.size(), 1u);
  EXPECT_EQ(r.units[0].first_device_time_us, 332917037u);
  EXPECT_EQ(r.units[0].counters[Counter::kAzimuthJumps], 0u);
  EXPECT_FALSE(r.units[0].profile.mismatch()) << r.units[0].profile.finding();
  EXPECT_NEAR(r.units[0].profile.packet_interval_us, 1327.1, 1.0);
  EXPECT_NEAR(r.units[0].profile.block_step_deg, 0.40, 0.01);
  EXPECT_TRUE(r.findings.empty());
}

TEST(RealCapture, Vlp16TwoFiringsOfABlockAgree) {
  PcapReader reader;
  std::string err;
  ASSERT_TRUE(reader.open(kReal + "velodyne_vlp16.pcap", err)) << err;
  PcapDatagram d;
  RawPacket p;
  std::vector<double> diff_m;
  while (reader.next(d)) {
    if (d.payload.size() != kPacketBytes) continue;
    ASSERT_EQ(parse_packet(d.payload.data(), d.payload.size(), p), PacketError::kNone);
    EXPECT_EQ(p.return_mode, kReturnModeStrongest);
    for (const auto& b : p.blocks)
      for (int k = 0; k < kLasers; ++k)
        if (b.records[k].distance_2mm && b.records[k + kLasers].distance_2mm)
          diff_m.push_back(std::abs(b.records[k].distance_2mm - b.records[k + kLasers].distance_2mm) *
                           kDistanceUnitM);
  }
  ASSERT_GT(diff_m.size(), 5000u);
  std::nth_element(diff_m.begin(), diff_m.begin() + diff_m.size() / 2, diff_m.end());
  const double median_m = diff_m[diff_m.size() / 2];
  EXPECT_GT(median_m, 0.008);
  EXPECT_LT(median_m, 0.025);  // README: about 1.6 cm
}

TEST(RealCapture, Vlp16PointsMatchTheGoldenFile) {
  const std::string out = std::string(RHPOS_BINARY_DIR) + "/velodyne_vlp16.points.csv";
  const auto r = decode_to(kReal + "velodyne_vlp16.pcap", config::LidarProfile::kVlp16, out);
  ASSERT_TRUE(r.opened) << r.error;
  const auto got = lines_of(out);
  const auto want = lines_of(kGolden + "velodyne_vlp16.points.csv");
  ASSERT_GT(want.size(), 10000u) << "golden file missing or short";
  EXPECT_EQ(got.size(), r.points + 1);
  const std::string diff = first_difference(got, want);
  EXPECT_EQ(diff, "") << "decoded points differ from tests/data/lidar/velodyne_vlp16.points.csv at " << diff;
  // And the summary JSON.
  const std::string json = capture_summary_json(r);
  std::istringstream js(json);
  std::vector<std::string> json_lines;
  for (std::string line; std::getline(js, line);) json_lines.push_back(line);
  const std::string jdiff = first_difference(json_lines, lines_of(kGolden + "velodyne_vlp16.summary.json"));
  EXPECT_EQ(jdiff, "") << "summary differs from velodyne_vlp16.summary.json at " << jdiff;
  std::remove(out.c_str());
}

TEST(RealCapture, Vlp16PointsAreAPlausibleScene) {
  const std::string out = std::string(RHPOS_BINARY_DIR) + "/velodyne_vlp16.scene.csv";
  const auto r = decode_to(kReal + "velodyne_vlp16.pcap", config::LidarProfile::kVlp16, out);
  ASSERT_TRUE(r.opened);
  std::ifstream f(out);
  std::string line;
  std::getline(f, line);
  EXPECT_EQ(line, "unit,revolution,ring,azimuth_deg,range_m,x,y,z,reflectivity,t_s");
  size_t n = 0;
  double t_prev = 0;
  while (std::getline(f, line)) {
    int unit, rev, ring, refl;
    double az, range, x, y, z, t;
    ASSERT_EQ(std::sscanf(line.c_str(), "%d,%d,%d,%lf,%lf,%lf,%lf,%lf,%d,%lf", &unit, &rev, &ring, &az, &range, &x, &y,
                          &z, &refl, &t),
              10)
        << line;
    ASSERT_GE(ring, 0);
    ASSERT_LT(ring, 16);
    ASSERT_GE(az, 0);
    ASSERT_LT(az, 360);
    ASSERT_GT(range, 0);
    ASSERT_LT(range, 131.0);  // 16-bit distance in 2 mm
    EXPECT_NEAR(std::sqrt(x * x + y * y + z * z), range, 2e-3);
    EXPECT_NEAR(z, range * std::sin(kStandardElevationDeg[ring] * M_PI / 180.0), 2e-3);
    ASSERT_GE(t, t_prev - 1e-6) << "time goes back at " << line;
    t_prev = t;
    ++n;
  }
  EXPECT_EQ(n, r.points);
  EXPECT_GT(n, 15000u);
  std::remove(out.c_str());
}

TEST(RealCapture, Hdl32OnA16LineProfileIsFlagged) {
  for (const auto profile : {config::LidarProfile::kVlp16, config::LidarProfile::kGu16}) {
    const auto r = decode_to(kReal + "velodyne_hdl32.pcap", profile, "");
    ASSERT_TRUE(r.opened) << r.error;
    EXPECT_EQ(r.data_packets, 91u);
    EXPECT_EQ(r.skipped_packets, 9u);
    EXPECT_EQ(r.bad_packets, 0u);
    ASSERT_EQ(r.units.size(), 1u);
    const auto& c = r.units[0].profile;
    EXPECT_TRUE(c.evaluated);
    EXPECT_TRUE(c.interval_mismatch);
    EXPECT_TRUE(c.step_mismatch);
    EXPECT_NEAR(c.packet_interval_us, 553, 2);
    EXPECT_NEAR(c.block_step_deg, 0.19, 0.01);
    ASSERT_FALSE(r.findings.empty());
    EXPECT_NE(r.findings[0].find("does not match"), std::string::npos);
    EXPECT_TRUE(nlohmann::json::parse(capture_summary_json(r)).at("profile_mismatch").get<bool>());
  }
  // The golden summary of the vlp16 reading.
  const auto r = decode_to(kReal + "velodyne_hdl32.pcap", config::LidarProfile::kVlp16, "");
  std::istringstream js(capture_summary_json(r));
  std::vector<std::string> json_lines;
  for (std::string line; std::getline(js, line);) json_lines.push_back(line);
  const std::string jdiff = first_difference(json_lines, lines_of(kGolden + "velodyne_hdl32.vlp16.summary.json"));
  EXPECT_EQ(jdiff, "") << jdiff;
}
