// The CAN frame encoder: CRC-8 SAE J1850, exact bytes, scalings, saturation, NaN, round trip; the
// pcap sink's bytes; the SocketCAN sink on a machine without CAN (open fails, counted, retried).

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <limits>
#include <cstdlib>
#include <thread>

#include "drivers/can/frame_codec.hpp"
#include "drivers/can/pcap_reader.hpp"
#include "drivers/can/pcap_sink.hpp"
#include "drivers/can/publisher.hpp"
#include "drivers/can/socketcan_sink.hpp"

namespace rhpos::can {
namespace {

fusion::FusedPose known_pose() {
  fusion::FusedPose p;
  p.x_m = 123.456;
  p.y_m = -2345.678;
  p.z_m = -0.9;
  p.yaw_deg = -135.25;
  p.pitch_deg = 1.5;
  p.roll_deg = -0.75;
  p.vx_mps = 0.012;
  p.vy_mps = -0.034;
  p.vz_mps = 0.001;
  p.std_x_m = 0.011;
  p.std_y_m = 0.022;
  p.std_z_m = 0.033;
  p.status = fusion::kStatusFusedValid | fusion::kStatusLidarFixFresh | fusion::kStatusInsOk;
  p.target_id = 3;
  p.fix_age_s = 0.125;
  p.sequence = 42;
  return p;
}

uint8_t crc_of(std::initializer_list<uint8_t> bytes) {
  std::vector<uint8_t> v(bytes);
  return crc8_j1850(v.data(), v.size());
}

TEST(CanCodec, Crc8J1850KnownValues) {
  const char* check = "123456789";
  EXPECT_EQ(crc8_j1850(reinterpret_cast<const uint8_t*>(check), 9), 0x4B);  // the catalogued check value
  // AUTOSAR "Specification of CRC Routines", 8-bit SAE J1850 examples.
  EXPECT_EQ(crc_of({0x00, 0x00, 0x00, 0x00}), 0x59);
  EXPECT_EQ(crc_of({0xF2, 0x01, 0x83}), 0x37);
  EXPECT_EQ(crc_of({0x0F, 0xAA, 0x00, 0x55}), 0x79);
  EXPECT_EQ(crc_of({0xFF, 0xFF, 0xFF, 0xFF}), 0x74);
}

TEST(CanCodec, ExactBytesOfTheKnownPose) {
  const Cycle c = encode_cycle(known_pose(), 0x300, 5);
  // X 123456 mm = 0x01E240, Y -2345678 mm = 0xDC3532 (24-bit two's complement), little-endian.
  const std::array<uint8_t, 7> position = {0x40, 0xE2, 0x01, 0x32, 0x35, 0xDC, 0x05};
  for (size_t i = 0; i < 7; ++i) EXPECT_EQ(c[kPosition].data[i], position[i]) << i;
  EXPECT_EQ(c[kPosition].data[7], crc_of({0x00, 0x03, 0x40, 0xE2, 0x01, 0x32, 0x35, 0xDC, 0x05}));
  // Yaw -13525 = 0xCB2B, pitch 150 = 0x0096, roll -75 = 0xFFB5.
  const std::array<uint8_t, 6> attitude = {0x2B, 0xCB, 0x96, 0x00, 0xB5, 0xFF};
  for (size_t i = 0; i < 6; ++i) EXPECT_EQ(c[kAttitude].data[i], attitude[i]) << i;
  // Z -900 = 0xFFFC7C; status 0x07; target 3.
  const std::array<uint8_t, 6> height = {0x7C, 0xFC, 0xFF, 0x07, 0x03, 0x00};
  for (size_t i = 0; i < 6; ++i) EXPECT_EQ(c[kHeightStatus].data[i], height[i]) << i;
  // Heartbeat 42, fix age 125 ms = 12.5 -> 13 (10 ms steps, rounded half away from zero).
  EXPECT_EQ(c[kInfo].data[0], 42);
  EXPECT_EQ(c[kInfo].data[4], 13);
  // Rig health: nothing moved or disturbed.
  for (size_t i = 0; i < 6; ++i) EXPECT_EQ(c[kRigHealth].data[i], 0) << i;
  for (uint32_t k = 0; k < kFrameCount; ++k) {
    EXPECT_EQ(c[k].id, 0x300 + k);
    EXPECT_EQ(c[k].len, 8);
    EXPECT_EQ(c[k].data[6], 5);
  }
}

TEST(CanCodec, RoundTripWithinTheScaling) {
  fusion::FusedPose p = known_pose();
  const auto d = decode_cycle(encode_cycle(p, 0x123, 200), 0x123);
  ASSERT_TRUE(d);
  EXPECT_NEAR(d->x_m, p.x_m, 0.0005);
  EXPECT_NEAR(d->y_m, p.y_m, 0.0005);
  EXPECT_NEAR(d->z_m, p.z_m, 0.0005);
  EXPECT_NEAR(d->yaw_deg, p.yaw_deg, 0.005);
  EXPECT_NEAR(d->pitch_deg, p.pitch_deg, 0.005);
  EXPECT_NEAR(d->roll_deg, p.roll_deg, 0.005);
  EXPECT_NEAR(d->vy_mps, p.vy_mps, 0.0005);
  EXPECT_NEAR(d->std_z_m, p.std_z_m, 0.0005);
  EXPECT_EQ(d->status, p.status);
  EXPECT_EQ(d->target_id, 3);
  EXPECT_EQ(d->heartbeat, 42u);
  EXPECT_NEAR(d->fix_age_s, 0.13, 1e-9);
  EXPECT_EQ(d->alive, 200);
  // Rig health: a unit moved, a target disturbed, their status bits.
  p.units_moved = 0b100;
  p.targets_disturbed = 0b1;
  p.status = fusion::kStatusRigFault | fusion::kStatusTargetDisturbed | fusion::kStatusInsOk;
  const auto r = decode_cycle(encode_cycle(p, 0x300, 1), 0x300);
  ASSERT_TRUE(r);
  EXPECT_EQ(r->units_moved, 4u);
  EXPECT_EQ(r->targets_disturbed, 1u);
  EXPECT_EQ(r->status, p.status);
  const Cycle c = encode_cycle(p, 0x300, 1);
  EXPECT_EQ(c[kRigHealth].data[0], 4);
  EXPECT_EQ(c[kRigHealth].data[2], 1);
  EXPECT_EQ(c[kRigHealth].data[4], 0x03);  // bits 8 and 9
  EXPECT_EQ(c[kHeightStatus].data[3], 0x04);
}

TEST(CanCodec, SaturationNanAndWrap) {
  fusion::FusedPose p;
  p.x_m = 1e6;                                      // beyond int24 mm
  p.y_m = std::numeric_limits<double>::quiet_NaN();
  p.yaw_deg = 181.0;                                // wraps to -179
  p.pitch_deg = -500.0;
  p.std_x_m = 100.0;                                // beyond uint16 mm
  p.std_y_m = std::numeric_limits<double>::quiet_NaN();
  p.fix_age_s = -1;                                 // no fix
  p.target_id = 70000;
  p.status = 0xFFFFFFFF;                            // bits 0-7 in 0x302, 8-15 in 0x306
  const auto c = encode_cycle(p, 0x300, 0);
  const auto d = decode_cycle(c, 0x300);
  ASSERT_TRUE(d);
  EXPECT_DOUBLE_EQ(d->x_m, 8388.607);
  EXPECT_DOUBLE_EQ(d->y_m, -8388.608);
  EXPECT_DOUBLE_EQ(d->yaw_deg, -179.0);
  EXPECT_DOUBLE_EQ(d->pitch_deg, -327.68);
  EXPECT_DOUBLE_EQ(d->std_x_m, 65.535);
  EXPECT_DOUBLE_EQ(d->std_y_m, 65.535);
  EXPECT_EQ(d->fix_age_s, -1.0);
  EXPECT_EQ(d->target_id, 65535);
  EXPECT_EQ(d->status, 0xFFFFu);
  EXPECT_EQ(c[kHeightStatus].data[3], 0xFF);
  // A very old fix saturates below the "no fix" code.
  p.fix_age_s = 1e6;
  EXPECT_NEAR(decode_cycle(encode_cycle(p, 0x300, 0), 0x300)->fix_age_s, 655.34, 1e-9);
}

TEST(CanCodec, DecoderRejectsCorruption) {
  const Cycle good = encode_cycle(known_pose(), 0x300, 9);
  for (uint32_t k = 0; k < kFrameCount; ++k)
    for (int bit = 0; bit < 56; ++bit) {
      Cycle bad = good;
      bad[k].data[static_cast<size_t>(bit / 8)] ^= static_cast<uint8_t>(1u << (bit % 8));
      EXPECT_FALSE(decode_cycle(bad, 0x300)) << "frame " << k << " bit " << bit;
    }
  Cycle moved = good;
  moved[2].id = 0x310;  // a frame under the wrong id fails its CRC (the id is in it)
  EXPECT_FALSE(decode_cycle(moved, 0x300));
  EXPECT_TRUE(decode_cycle(good, 0x300));
}

struct VectorSink : FrameSink {
  std::vector<Frame> frames;
  bool send(const Frame& f, int64_t) override {
    frames.push_back(f);
    return true;
  }
  std::string describe() const override { return "vector"; }
};

TEST(CanPublisher, AliveCounterPerCycleAndWraps) {
  VectorSink sink;
  config::Can cfg;
  Publisher pub(cfg, nullptr, {&sink});
  for (int i = 0; i < 300; ++i) EXPECT_EQ(pub.publish(known_pose(), 0), kFrameCount);
  ASSERT_EQ(sink.frames.size(), 300u * kFrameCount);
  for (size_t i = 0; i < sink.frames.size(); ++i) EXPECT_EQ(sink.frames[i].data[6], (i / kFrameCount) % 256);
  EXPECT_EQ(pub.status().cycles, 300u);
  EXPECT_EQ(pub.status().frames_sent, 300u * kFrameCount);
}

TEST(CanPublisher, RunSendsCyclesUntilStopped) {
  if (std::getenv("RHPOS_UNDER_EMULATOR"))
    GTEST_SKIP() << "starts a thread: the build machine's qemu-user hangs at thread creation (tests/CMakeLists.txt)";
  VectorSink sink;
  config::Can cfg;
  cfg.rate_hz = 200;
  int calls = 0;
  Publisher pub(cfg, [&](fusion::FusedPose& p) {
    p = known_pose();
    p.sequence = static_cast<uint64_t>(++calls);
    return calls > 2;  // no pose for the first two cycles: nothing sent
  }, {&sink});
  std::thread t([&] { pub.run(); });
  while (pub.status().cycles < 5) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  pub.stop();
  t.join();
  const auto s = pub.status();
  EXPECT_EQ(s.cycles_without_pose, 2u);
  EXPECT_GE(s.cycles, 5u);
  ASSERT_GE(sink.frames.size(), 5u * kFrameCount);
  Cycle first;
  std::copy(sink.frames.begin(), sink.frames.begin() + kFrameCount, first.begin());
  const auto d = decode_cycle(first, cfg.base_id);
  ASSERT_TRUE(d);
  EXPECT_EQ(d->heartbeat, 3u);  // the first pose
}

TEST(CanPcap, FileBytesFollowLinktypeCanSocketcan) {
  const std::string path = std::string(RHPOS_BINARY_DIR) + "/can_codec_test.pcap";
  PcapSink sink;
  std::string error;
  ASSERT_TRUE(sink.open(path, error)) << error;
  Frame f;
  f.id = 0x305;
  f.data = {1, 2, 3, 4, 5, 6, 7, 8};
  ASSERT_TRUE(sink.send(f, 1'700'000'000'123'456'789));
  sink.close();
  std::ifstream in(path, std::ios::binary);
  const std::vector<uint8_t> b((std::istreambuf_iterator<char>(in)), {});
  ASSERT_EQ(b.size(), 24u + 16u + 16u);
  EXPECT_EQ(b[0], 0xD4);
  EXPECT_EQ(b[20], 227);  // link type
  EXPECT_EQ(b[24 + 4] | (b[24 + 5] << 8) | (b[24 + 6] << 16) | (b[24 + 7] << 24), 123456);  // microseconds
  const size_t p = 40;
  EXPECT_EQ(b[p + 0], 0x00);  // id in network byte order
  EXPECT_EQ(b[p + 2], 0x03);
  EXPECT_EQ(b[p + 3], 0x05);
  EXPECT_EQ(b[p + 4], 8);
  EXPECT_EQ(b[p + 8], 1);
  EXPECT_EQ(b[p + 15], 8);
  std::remove(path.c_str());
}

TEST(CanPcap, ReadBackRegroupsCyclesAndCountsTheRest) {
  const std::string path = std::string(RHPOS_BINARY_DIR) + "/can_codec_read_test.pcap";
  {
    PcapSink sink;
    std::string error;
    ASSERT_TRUE(sink.open(path, error)) << error;
    Frame other;
    other.id = 0x123;
    for (int k = 0; k < 10; ++k) {
      auto p = known_pose();
      p.sequence = static_cast<uint64_t>(k);
      Cycle c = encode_cycle(p, 0x300, static_cast<uint8_t>(k));
      if (k == 4) c[3].data[0] ^= 1;  // one corrupted frame: that cycle is lost
      for (size_t i = 0; i < c.size(); ++i) {
        if (k == 6 && i == 2) {
          ASSERT_TRUE(sink.send(other, 0));  // foreign frame inside a cycle
        }
        if (k == 8 && i == 5) continue;                           // a missing frame
        ASSERT_TRUE(sink.send(c[i], 1'000'000'000LL * k + 500));
      }
    }
  }
  std::vector<StampedFrame> frames;
  uint64_t skipped = 0;
  std::string error;
  ASSERT_TRUE(read_can_pcap(path, frames, skipped, error)) << error;
  EXPECT_EQ(frames.size(), 70u);
  EXPECT_EQ(skipped, 0u);
  const auto scan = scan_cycles(frames, 0x300);
  ASSERT_EQ(scan.cycles.size(), 8u);
  EXPECT_EQ(scan.other_ids, 1u);
  EXPECT_GT(scan.broken, 0u);
  const std::vector<uint32_t> beats = {0, 1, 2, 3, 5, 6, 7, 9};
  for (size_t i = 0; i < beats.size(); ++i) {
    EXPECT_EQ(scan.cycles[i].heartbeat, beats[i]);
    EXPECT_EQ(scan.t_unix_ns[i], 1'000'000'000LL * beats[i]);  // microsecond stamps: 500 ns rounds away
    EXPECT_NEAR(scan.cycles[i].y_m, -2345.678, 0.0005);
  }
  // A truncated file and a foreign link type are refused with a message.
  {
    std::ifstream in(path, std::ios::binary);
    std::vector<char> b((std::istreambuf_iterator<char>(in)), {});
    std::ofstream cut(path, std::ios::binary | std::ios::trunc);
    cut.write(b.data(), static_cast<std::streamsize>(b.size() - 3));
  }
  frames.clear();
  EXPECT_FALSE(read_can_pcap(path, frames, skipped, error));
  EXPECT_NE(error.find("truncated"), std::string::npos) << error;
  {
    std::fstream f(path, std::ios::binary | std::ios::in | std::ios::out);
    f.seekp(20);
    f.put(1);  // LINKTYPE_ETHERNET
  }
  EXPECT_FALSE(read_can_pcap(path, frames, skipped, error));
  EXPECT_NE(error.find("expected 227"), std::string::npos) << error;
  EXPECT_FALSE(read_can_pcap(path + ".missing", frames, skipped, error));
  std::remove(path.c_str());
}

TEST(CanSocket, MissingInterfaceIsCountedAndRetriedWithBackoff) {
  // This machine's kernel may have no CAN at all, or no such interface: either way open fails with
  // a message naming the interface, sends drop and count, and the sink tries again after the backoff.
  SocketCanSink sink("rhposnocan0", false);
  std::string error;
  EXPECT_FALSE(sink.open(error));
  EXPECT_NE(error.find("rhposnocan0"), std::string::npos) << error;
  Frame f;
  for (int i = 0; i < 10; ++i) EXPECT_FALSE(sink.send(f, 0));
  auto s = sink.status();
  EXPECT_FALSE(s.open);
  EXPECT_EQ(s.frames_dropped, 10u);
  EXPECT_GE(s.open_failures, 1u);
  EXPECT_LT(s.open_failures, 10u);  // the backoff (0.1 s first) holds retries back
  std::this_thread::sleep_for(std::chrono::milliseconds(150));
  EXPECT_FALSE(sink.send(f, 0));
  EXPECT_GT(sink.status().open_failures, s.open_failures);  // past the backoff it tried again
  EXPECT_NE(sink.describe().find("closed"), std::string::npos);
  SocketCanSink too_long("an-interface-name-too-long", false);
  EXPECT_FALSE(too_long.open(error));
  EXPECT_NE(error.find("1 to 15 characters"), std::string::npos);
}

}  // namespace
}  // namespace rhpos::can
