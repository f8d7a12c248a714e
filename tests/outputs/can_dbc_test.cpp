// The CAN encoding checked against docs/rhpos.dbc by third parties: the publisher writes a
// LINKTYPE_CAN_SOCKETCAN pcap, tshark's SocketCAN dissector reads it back (ids, lengths, bytes), and
// the npm package candied decodes tshark's output with docs/rhpos.dbc into physical values.

#include <yaml-cpp/yaml.h>

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <sstream>

#include "drivers/can/frame_codec.hpp"
#include "drivers/can/pcap_sink.hpp"
#include "drivers/can/publisher.hpp"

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
    for (int k = 0; k < kCycles; ++k) {
      cycles_.push_back(encode_cycle(pose_for(k), cfg.base_id, static_cast<uint8_t>(k)));
      ASSERT_EQ(pub.publish(pose_for(k), 1'700'000'000'000'000'000 + k * 20'000'000LL), kFrameCount);
    }
    sink.close();
    int status = 0;
    tshark_ = run("tshark -r " + pcap_ + " -T fields -e can.id -e can.len -e data.data 2>/dev/null", status);
    ASSERT_EQ(status, 0) << "tshark failed: " << tshark_;
  }
  void TearDown() override { std::remove(pcap_.c_str()); }

  std::string pcap_, tshark_;
  std::vector<Cycle> cycles_;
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
  EXPECT_EQ(n, static_cast<size_t>(kCycles) * kFrameCount);
}

TEST_F(CanDbc, CandiedDecodesThePoseWithTheDbc) {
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
  ASSERT_EQ(decoded.size(), static_cast<size_t>(kCycles) * kFrameCount);

  const std::map<uint32_t, std::string> names = {{0x300, "RHPOS_Position"}, {0x301, "RHPOS_Attitude"},
                                                 {0x302, "RHPOS_HeightStatus"}, {0x303, "RHPOS_Velocity"},
                                                 {0x304, "RHPOS_StdDev"}, {0x305, "RHPOS_Info"},
                                                 {0x306, "RHPOS_RigHealth"}};
  const std::map<uint32_t, std::string> prefix = {{0x300, "Position"}, {0x301, "Attitude"}, {0x302, "HeightStatus"},
                                                  {0x303, "Velocity"}, {0x304, "StdDev"}, {0x305, "Info"},
                                                  {0x306, "RigHealth"}};
  for (int k = 0; k < kCycles; ++k) {
    const auto p = pose_for(k);
    std::map<std::string, double> v;
    for (uint32_t i = 0; i < kFrameCount; ++i) {
      const YAML::Node m = decoded[static_cast<size_t>(k * kFrameCount + static_cast<int>(i))];
      const uint32_t id = m["id"].as<uint32_t>();
      ASSERT_EQ(id, 0x300 + i);
      ASSERT_EQ(m["name"].as<std::string>(), names.at(id));
      for (const auto& s : m["signals"]) v[s.first.as<std::string>()] = s.second.as<double>();
      // The DBC's alive and CRC signals carry what the encoder computed.
      EXPECT_EQ(v[prefix.at(id) + "_Alive"], k);
      EXPECT_EQ(v[prefix.at(id) + "_CRC"], cycles_[static_cast<size_t>(k)][i].data[7]);
    }
    SCOPED_TRACE("cycle " + std::to_string(k));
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
}

}  // namespace
}  // namespace rhpos::can
