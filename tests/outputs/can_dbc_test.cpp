// The CAN encoding checked against docs/rhpos.dbc by third parties: the publisher writes a
// LINKTYPE_CAN_SOCKETCAN pcap of pose and guidance cycles, tshark's SocketCAN dissector reads it back
// (ids, lengths, bytes), and the npm package candied decodes tshark's output with docs/rhpos.dbc into
// physical values.

#include <yaml-cpp/yaml.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <map>
#include <optional>
#include <sstream>

#include "drivers/can/frame_codec.hpp"
#include "drivers/can/pcap_sink.hpp"
#include "drivers/can/publisher.hpp"
#include "fusion/frames.hpp"

namespace rhpos::can {
namespace {

std::string run(const std::string& cmd, int& status) {
  std::string out;
  FILE* f = popen(cmd.c_str(), "r");
  if (!f) return out;
  char buf[4096];
  size_t n;
  while ((n = fread(buf, 1, sizeof buf, f)) > 0) out.append(buf, n);
  const int rc = pclose(f);
  status = WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
  return out;
}

/// A different pose each cycle, covering signs, saturation-free extremes and every status bit.
fusion::FusedPose pose_for(int k) {
  fusion::FusedPose p;
  p.x_m = -3.2 + 0.1234 * k;
  p.y_m = 8000.0 - 333.3 * k;
  p.z_m = -1.5 + 0.01 * k;
  p.yaw_deg = -179.99 + 7.3 * k;
  p.pitch_deg = -30 + 1.25 * k;
  p.roll_deg = 12.34 - 0.5 * k;
  p.vx_mps = 0.001 * k - 0.02;
  p.vy_mps = 0.25 - 0.01 * k;
  p.vz_mps = -0.003 * k;
  p.std_x_m = 0.002 * k;
  p.std_y_m = 0.01 + 0.003 * k;
  p.std_z_m = 0.5;
  p.status = (static_cast<uint32_t>(k) & 0xFF) | (static_cast<uint32_t>(k % 4) << 8);
  p.units_moved = static_cast<uint32_t>(k % 8);
  p.targets_disturbed = static_cast<uint32_t>((k / 3) % 4);
  p.target_id = 1 + k % 4;
  p.fix_age_s = k % 5 == 0 ? -1.0 : 0.01 * k * k;
  p.sequence = 1000u + static_cast<uint64_t>(k);
  return p;
}

namespace gd = fusion::guidance;

/// The guidance of cycle k, or none (k % 9 == 4: that cycle sends the pose frames alone). Both signs,
/// every status bit, a std beyond StdOffset's range, the largest chainage, and what is not known: no
/// design (k % 10 == 3: all NaN), no cross-section (k % 7 == 2: no profile distance).
std::optional<gd::GuidanceOutput> guidance_for(int k) {
  if (k % 9 == 4) return std::nullopt;
  gd::GuidanceOutput g;
  g.sequence = 1000u + static_cast<uint64_t>(k);
  g.status = static_cast<uint32_t>(k * 37) & 0xFF;
  auto& p = g.point;
  p.chainage_m = k == 5 ? 2147483.647 : (k % 3 == 1 ? -1 : 1) * (1200.0 + 12.3456 * k);
  p.lateral_offset_m = -0.75 + 0.0371 * k;
  p.vertical_offset_m = 0.4 - 0.0213 * k;
  p.heading_deviation_rad = (-2.5 + 0.13 * k) * fusion::kDegToRad;
  p.pitch_deviation_rad = (1.2 - 0.061 * k) * fusion::kDegToRad;
  p.predicted_lateral_offset_m = p.lateral_offset_m + 0.05;
  p.predicted_vertical_offset_m = p.vertical_offset_m - 0.02;
  p.lateral_std_m = k % 8 == 6 ? 0.9 : 0.004 + 0.002 * k;
  p.vertical_std_m = 0.01 + 0.001 * k;
  g.head_chainage_m = p.chainage_m - 3.2;
  g.head_lateral_m = 1.5 - 0.08 * k;
  g.head_vertical_m = -1.1 + 0.06 * k;
  g.head_profile_distance_m = 0.12 - 0.007 * k;
  g.head_lateral_std_m = 0.01 + 0.0005 * k;
  g.head_vertical_std_m = 0.012;
  g.head_profile_distance_std_m = 0.02 - 0.0003 * k;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  if (k % 7 == 2) {
    g.status |= gd::kGuidanceNoSection;
    g.head_profile_distance_m = g.head_profile_distance_std_m = nan;
  }
  if (k % 10 == 3) {
    g.status = gd::kGuidanceBoomConfigured | gd::kGuidanceBoomStale;
    for (double* x : {&p.chainage_m, &p.lateral_offset_m, &p.vertical_offset_m, &p.heading_deviation_rad,
                      &p.pitch_deviation_rad, &p.predicted_lateral_offset_m, &p.predicted_vertical_offset_m,
                      &p.lateral_std_m, &p.vertical_std_m, &g.head_chainage_m, &g.head_lateral_m, &g.head_vertical_m,
                      &g.head_profile_distance_m, &g.head_lateral_std_m, &g.head_vertical_std_m,
                      &g.head_profile_distance_std_m})
      *x = nan;
  }
  return g;
}

const std::string kDbc = std::string(RHPOS_SOURCE_DIR) + "/docs/rhpos.dbc";
const std::string kNodeModules = std::string(RHPOS_TEST_CACHE_DIR) + "/npm/node_modules";

class CanDbc : public ::testing::Test {
 protected:
  static constexpr int kCycles = 40;
  void SetUp() override {
    pcap_ = std::string(RHPOS_BINARY_DIR) + "/can_dbc_test.pcap";
    PcapSink sink;
    std::string error;
    ASSERT_TRUE(sink.open(pcap_, error)) << error;
    config::Can cfg;  // base id 0x300 as in the DBC
    Publisher pub(cfg, nullptr, {&sink});
    int k = 0;
    pub.set_guidance([&k](gd::GuidanceOutput& g) {
      const auto have = guidance_for(k);
      if (have) g = *have;
      return have.has_value();
    });
    for (; k < kCycles; ++k) {
      const auto alive = static_cast<uint8_t>(k);
      const Cycle pose = encode_cycle(pose_for(k), cfg.base_id, alive);
      std::vector<Frame> frames(pose.begin(), pose.end());
      if (const auto g = guidance_for(k)) {
        const GuidanceCycle guidance = encode_guidance_cycle(*g, cfg.base_id, alive);
        frames.insert(frames.end(), guidance.begin(), guidance.end());
      }
      cycles_.push_back(frames);
      ASSERT_EQ(pub.publish(pose_for(k), 1'700'000'000'000'000'000 + k * 20'000'000LL), static_cast<int>(frames.size()));
    }
    sink.close();
    int status = 0;
    tshark_ = run("tshark -r " + pcap_ + " -T fields -e can.id -e can.len -e data.data 2>/dev/null", status);
    ASSERT_EQ(status, 0) << "tshark failed: " << tshark_;
  }
  void TearDown() override { std::remove(pcap_.c_str()); }

  std::string pcap_, tshark_;
  std::vector<std::vector<Frame>> cycles_;  ///< the frames expected of each cycle, guidance included

  size_t frame_count() const {
    size_t n = 0;
    for (const auto& c : cycles_) n += c.size();
    return n;
  }
};

std::string hex(const Frame& f) {
  static const char* d = "0123456789abcdef";
  std::string s;
  for (int i = 0; i < f.len; ++i) {
    s += d[f.data[static_cast<size_t>(i)] >> 4];
    s += d[f.data[static_cast<size_t>(i)] & 15];
  }
  return s;
}

TEST_F(CanDbc, TsharkReadsEveryFrameAsSent) {
  std::istringstream in(tshark_);
  std::string line;
  size_t n = 0;
  for (const auto& c : cycles_)
    for (const auto& f : c) {
      ASSERT_TRUE(std::getline(in, line)) << "tshark saw only " << n << " frames";
      std::istringstream fields(line);
      unsigned id = 0, len = 0;
      std::string data;
      fields >> id >> len >> data;
      EXPECT_EQ(id, f.id) << line;
      EXPECT_EQ(len, 8u) << line;
      EXPECT_EQ(data, hex(f)) << line;
      ++n;
    }
  EXPECT_FALSE(std::getline(in, line)) << "extra frame: " << line;
  EXPECT_EQ(n, frame_count());
  // Some cycles with the guidance frames, some without.
  EXPECT_GT(n, static_cast<size_t>(kCycles) * kFrameCount);
  EXPECT_LT(n, static_cast<size_t>(kCycles) * kFrameCountWithGuidance);
}

/// What the DBC's guidance signals decode to against the record sent: NaN as the most negative
/// physical value of a signed signal, the maximum of an unsigned one.
void check_guidance(const gd::GuidanceOutput& g, std::map<std::string, double>& v) {
  auto signed_near = [&](const std::string& name, double value, double invalid) {
    ASSERT_EQ(v.count(name), 1u) << name << " not decoded";
    if (std::isnan(value)) {
      EXPECT_EQ(v[name], invalid) << name;
    } else {
      EXPECT_NEAR(v[name], value, 0.0005 + 1e-9) << name;
    }
  };
  const auto& p = g.point;
  signed_near("Chainage", p.chainage_m, -2147483.648);
  signed_near("LateralOffset", p.lateral_offset_m, -32.768);
  signed_near("VerticalOffset", p.vertical_offset_m, -32.768);
  signed_near("HeadingDeviation", p.heading_deviation_rad * fusion::kRadToDeg, -32.768);
  signed_near("PitchDeviation", p.pitch_deviation_rad * fusion::kRadToDeg, -32.768);
  signed_near("PredictedLateral", p.predicted_lateral_offset_m, -32.768);
  signed_near("PredictedVertical", p.predicted_vertical_offset_m, -32.768);
  signed_near("HeadChainage", g.head_chainage_m, -2147483.648);
  signed_near("HeadLateral", g.head_lateral_m, -32.768);
  signed_near("HeadVertical", g.head_vertical_m, -32.768);
  signed_near("HeadProfileDistance", g.head_profile_distance_m, -32.768);
  const std::vector<std::pair<std::string, uint32_t>> bits = {
      {"GuidanceValid", gd::kGuidanceValid},       {"BeyondDesign", gd::kGuidanceBeyondDesign},
      {"HeadValid", gd::kGuidanceHeadValid},       {"BoomStale", gd::kGuidanceBoomStale},
      {"BoomOutOfRange", gd::kGuidanceBoomOutOfRange}, {"DesignConfigured", gd::kGuidanceConfigured},
      {"BoomConfigured", gd::kGuidanceBoomConfigured}, {"NoSection", gd::kGuidanceNoSection}};
  for (const auto& [name, bit] : bits) EXPECT_EQ(v[name], (g.status & bit) ? 1 : 0) << name;
  // The larger std, 2 mm steps, saturating at 0.51 m (also the code of "not known").
  if (std::isnan(p.lateral_std_m)) {
    EXPECT_EQ(v["StdOffset"], 0.51);
  } else {
    EXPECT_NEAR(v["StdOffset"], std::min(std::max(p.lateral_std_m, p.vertical_std_m), 0.51), 0.001 + 1e-9);
  }
  // The largest head std known: without a cross-section the profile distance's is not.
  if (std::isnan(g.head_lateral_std_m)) {
    EXPECT_EQ(v["HeadStd"], 65.535);
  } else {
    double largest = std::max(g.head_lateral_std_m, g.head_vertical_std_m);
    if (!std::isnan(g.head_profile_distance_std_m)) largest = std::max(largest, g.head_profile_distance_std_m);
    EXPECT_NEAR(v["HeadStd"], largest, 0.0005 + 1e-9);
  }
}

TEST_F(CanDbc, CandiedDecodesThePoseAndGuidanceWithTheDbc) {
  std::ifstream probe(kNodeModules + "/candied/package.json");
  ASSERT_TRUE(probe.good()) << "npm package candied not found under " << kNodeModules
                            << "; tools/install-deps installs it into the test cache (RHPOS_TEST_CACHE_DIR)";
  const std::string frames = std::string(RHPOS_BINARY_DIR) + "/can_dbc_test.frames";
  {
    std::ofstream out(frames);
    out << tshark_;
  }
  int status = 0;
  const std::string json = run("node " + std::string(RHPOS_SOURCE_DIR) + "/tests/outputs/can_dbc_decode.js " + kDbc +
                                   " " + kNodeModules + " < " + frames + " 2>&1",
                               status);
  std::remove(frames.c_str());
  ASSERT_EQ(status, 0) << json;
  const YAML::Node decoded = YAML::Load(json);
  ASSERT_EQ(decoded.size(), frame_count());

  const std::map<uint32_t, std::string> names = {{0x300, "RHPOS_Position"}, {0x301, "RHPOS_Attitude"},
                                                 {0x302, "RHPOS_HeightStatus"}, {0x303, "RHPOS_Velocity"},
                                                 {0x304, "RHPOS_StdDev"}, {0x305, "RHPOS_Info"},
                                                 {0x306, "RHPOS_RigHealth"}, {0x307, "RHPOS_Guidance"},
                                                 {0x308, "RHPOS_GuidanceAngles"}, {0x309, "RHPOS_GuidanceStatus"},
                                                 {0x30A, "RHPOS_Head"}, {0x30B, "RHPOS_HeadChainage"}};
  const std::map<uint32_t, std::string> prefix = {{0x300, "Position"}, {0x301, "Attitude"}, {0x302, "HeightStatus"},
                                                  {0x303, "Velocity"}, {0x304, "StdDev"}, {0x305, "Info"},
                                                  {0x306, "RigHealth"}, {0x307, "Guidance"}, {0x308, "GuidanceAngles"},
                                                  {0x309, "GuidanceStatus"}, {0x30A, "Head"}, {0x30B, "HeadChainage"}};
  size_t at = 0;
  int with_guidance = 0;
  for (int k = 0; k < kCycles; ++k) {
    const auto p = pose_for(k);
    const auto& frames = cycles_[static_cast<size_t>(k)];
    std::map<std::string, double> v;
    for (uint32_t i = 0; i < frames.size(); ++i, ++at) {
      const YAML::Node m = decoded[at];
      const uint32_t id = m["id"].as<uint32_t>();
      ASSERT_EQ(id, 0x300 + i);
      ASSERT_EQ(m["name"].as<std::string>(), names.at(id));
      for (const auto& s : m["signals"]) v[s.first.as<std::string>()] = s.second.as<double>();
      // The DBC's alive and CRC signals carry what the encoder computed: the guidance frames the
      // pose frames' alive.
      EXPECT_EQ(v[prefix.at(id) + "_Alive"], k);
      EXPECT_EQ(v[prefix.at(id) + "_CRC"], frames[i].data[7]);
    }
    SCOPED_TRACE("cycle " + std::to_string(k));
    if (const auto g = guidance_for(k)) {
      ++with_guidance;
      check_guidance(*g, v);
    } else {
      EXPECT_EQ(frames.size(), static_cast<size_t>(kFrameCount));
      EXPECT_EQ(v.count("Chainage"), 0u);
    }
    EXPECT_NEAR(v["PosX"], p.x_m, 0.0005 + 1e-9);
    EXPECT_NEAR(v["PosY"], p.y_m, 0.0005 + 1e-9);
    EXPECT_NEAR(v["PosZ"], p.z_m, 0.0005 + 1e-9);
    const double yaw = std::remainder(p.yaw_deg, 360.0);
    EXPECT_NEAR(v["Yaw"], yaw, 0.005 + 1e-9);
    EXPECT_NEAR(v["Pitch"], p.pitch_deg, 0.005 + 1e-9);
    EXPECT_NEAR(v["Roll"], p.roll_deg, 0.005 + 1e-9);
    EXPECT_NEAR(v["Vx"], p.vx_mps, 0.0005 + 1e-9);
    EXPECT_NEAR(v["Vy"], p.vy_mps, 0.0005 + 1e-9);
    EXPECT_NEAR(v["Vz"], p.vz_mps, 0.0005 + 1e-9);
    EXPECT_NEAR(v["StdX"], p.std_x_m, 0.0005 + 1e-9);
    EXPECT_NEAR(v["StdY"], p.std_y_m, 0.0005 + 1e-9);
    EXPECT_NEAR(v["StdZ"], p.std_z_m, 0.0005 + 1e-9);
    EXPECT_EQ(v["FusedValid"], (p.status & fusion::kStatusFusedValid) ? 1 : 0);
    EXPECT_EQ(v["LidarFixFresh"], (p.status & fusion::kStatusLidarFixFresh) ? 1 : 0);
    EXPECT_EQ(v["InsOk"], (p.status & fusion::kStatusInsOk) ? 1 : 0);
    EXPECT_EQ(v["Degraded"], (p.status & fusion::kStatusDegraded) ? 1 : 0);
    EXPECT_EQ(v["DeadReckoning"], (p.status & fusion::kStatusDeadReckoning) ? 1 : 0);
    EXPECT_EQ(v["LidarOnly"], (p.status & fusion::kStatusLidarOnly) ? 1 : 0);
    EXPECT_EQ(v["Initialising"], (p.status & fusion::kStatusInitialising) ? 1 : 0);
    EXPECT_EQ(v["Reanchored"], (p.status & fusion::kStatusReanchored) ? 1 : 0);
    EXPECT_EQ(v["TargetId"], p.target_id);
    EXPECT_EQ(v["UnitsMoved"], p.units_moved);
    EXPECT_EQ(v["TargetsDisturbed"], p.targets_disturbed);
    EXPECT_EQ(v["RigFault"], (p.status & fusion::kStatusRigFault) ? 1 : 0);
    EXPECT_EQ(v["TargetDisturbed"], (p.status & fusion::kStatusTargetDisturbed) ? 1 : 0);
    EXPECT_EQ(v["Heartbeat"], static_cast<double>(p.sequence));
    if (p.fix_age_s < 0) {
      EXPECT_EQ(v["FixAge"], 655.35);  // raw 65535, the DBC's NoFix
    } else {
      EXPECT_NEAR(v["FixAge"], p.fix_age_s, 0.005 + 1e-9);
    }
  }
  EXPECT_GT(with_guidance, 0);
  EXPECT_LT(with_guidance, kCycles);
}

}  // namespace
}  // namespace rhpos::can
