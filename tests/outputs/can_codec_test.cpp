// The CAN frame encoder: CRC-8 SAE J1850, exact bytes, scalings, saturation, NaN, round trip, of the
// pose and the guidance frames; the publisher's cycles with and without guidance; the pcap sink's
// bytes; the SocketCAN sink on a machine without CAN (open fails, counted, retried).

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
#include "fusion/frames.hpp"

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

namespace gd = fusion::guidance;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

gd::GuidanceOutput known_guidance() {
  gd::GuidanceOutput g;
  g.status = gd::kGuidanceValid | gd::kGuidanceHeadValid | gd::kGuidanceConfigured | gd::kGuidanceBoomConfigured;
  g.point.chainage_m = 1234.567;
  g.point.lateral_offset_m = -0.123;
  g.point.vertical_offset_m = 0.045;
  g.point.heading_deviation_rad = 1.5 * fusion::kDegToRad;
  g.point.pitch_deviation_rad = -0.25 * fusion::kDegToRad;
  g.point.predicted_lateral_offset_m = -0.2;
  g.point.predicted_vertical_offset_m = 0.31;
  g.point.lateral_std_m = 0.012;
  g.point.vertical_std_m = 0.030;
  g.head_chainage_m = 1236.1;
  g.head_lateral_m = 1.234;
  g.head_vertical_m = -0.567;
  g.head_profile_distance_m = 0.089;
  g.head_lateral_std_m = 0.015;
  g.head_vertical_std_m = 0.025;
  g.head_profile_distance_std_m = 0.018;
  return g;
}

/// A record as Guide::evaluate gives it with a boom but neither design nor boom reading: all NaN.
gd::GuidanceOutput unknown_guidance() {
  gd::GuidanceOutput g;
  g.status = gd::kGuidanceBoomConfigured | gd::kGuidanceBoomStale;
  for (double* x : {&g.point.chainage_m, &g.point.lateral_offset_m, &g.point.vertical_offset_m,
                    &g.point.heading_deviation_rad, &g.point.pitch_deviation_rad, &g.point.predicted_lateral_offset_m,
                    &g.point.predicted_vertical_offset_m, &g.point.lateral_std_m, &g.point.vertical_std_m,
                    &g.head_chainage_m, &g.head_lateral_m, &g.head_vertical_m, &g.head_profile_distance_m,
                    &g.head_lateral_std_m, &g.head_vertical_std_m, &g.head_profile_distance_std_m})
    *x = kNaN;
  return g;
}

uint32_t get_u16(const std::array<uint8_t, 8>& d, size_t at) { return d[at] | (d[at + 1] << 8); }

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

TEST(CanGuidance, ExactBytesOfTheKnownRecord) {
  const GuidanceCycle c = encode_guidance_cycle(known_guidance(), 0x300, 5);
  // Chainage 1234567 mm = 0x0012D687, lateral -123 mm = 0xFF85, little-endian.
  const std::array<uint8_t, 7> guidance = {0x87, 0xD6, 0x12, 0x00, 0x85, 0xFF, 0x05};
  for (size_t i = 0; i < 7; ++i) EXPECT_EQ(c[guidance_index(kGuidance)].data[i], guidance[i]) << i;
  EXPECT_EQ(c[guidance_index(kGuidance)].data[7], crc_of({0x07, 0x03, 0x87, 0xD6, 0x12, 0x00, 0x85, 0xFF, 0x05}));
  // Vertical 45 mm; heading 1500 mdeg = 0x05DC; pitch -250 mdeg = 0xFF06.
  const std::array<uint8_t, 6> angles = {0x2D, 0x00, 0xDC, 0x05, 0x06, 0xFF};
  for (size_t i = 0; i < 6; ++i) EXPECT_EQ(c[guidance_index(kGuidanceAngles)].data[i], angles[i]) << i;
  // Status 0x65; predicted -200 mm = 0xFF38, 310 mm = 0x0136; the larger std 30 mm in 2 mm steps: 15.
  const std::array<uint8_t, 6> status = {0x65, 0x38, 0xFF, 0x36, 0x01, 15};
  for (size_t i = 0; i < 6; ++i) EXPECT_EQ(c[guidance_index(kGuidanceStatus)].data[i], status[i]) << i;
  // Head lateral 1234 mm = 0x04D2, vertical -567 mm = 0xFDC9, profile distance 89 mm (overbreak).
  const std::array<uint8_t, 6> head = {0xD2, 0x04, 0xC9, 0xFD, 89, 0x00};
  for (size_t i = 0; i < 6; ++i) EXPECT_EQ(c[guidance_index(kHead)].data[i], head[i]) << i;
  // Head chainage 1236100 mm = 0x0012DC84; the largest head std 25 mm.
  const std::array<uint8_t, 6> head_chainage = {0x84, 0xDC, 0x12, 0x00, 25, 0};
  for (size_t i = 0; i < 6; ++i) EXPECT_EQ(c[guidance_index(kHeadChainage)].data[i], head_chainage[i]) << i;
  for (uint32_t k = 0; k < kGuidanceFrameCount; ++k) {
    EXPECT_EQ(c[k].id, 0x307 + k);
    EXPECT_EQ(c[k].len, 8);
    EXPECT_FALSE(c[k].fd);
    EXPECT_EQ(c[k].data[6], 5);
    EXPECT_EQ(c[k].data[7], frame_crc(c[k].id, c[k].data));
  }
  EXPECT_TRUE(encode_guidance_cycle(known_guidance(), 0x300, 5, true)[4].fd);
}

TEST(CanGuidance, RoundTripWithinTheScaling) {
  gd::GuidanceOutput g = known_guidance();
  const auto d = decode_guidance_cycle(encode_guidance_cycle(g, 0x123, 200), 0x123);
  ASSERT_TRUE(d);
  EXPECT_EQ(d->status, g.status);
  EXPECT_EQ(d->alive, 200);
  EXPECT_NEAR(d->chainage_m, 1234.567, 1e-9);
  EXPECT_NEAR(d->lateral_offset_m, -0.123, 1e-9);
  EXPECT_NEAR(d->vertical_offset_m, 0.045, 1e-9);
  EXPECT_NEAR(d->heading_deviation_deg, 1.5, 1e-9);
  EXPECT_NEAR(d->pitch_deviation_deg, -0.25, 1e-9);
  EXPECT_NEAR(d->predicted_lateral_offset_m, -0.2, 1e-9);
  EXPECT_NEAR(d->predicted_vertical_offset_m, 0.31, 1e-9);
  EXPECT_NEAR(d->std_offset_m, 0.030, 1e-9);
  EXPECT_NEAR(d->head_chainage_m, 1236.1, 1e-9);
  EXPECT_NEAR(d->head_lateral_m, 1.234, 1e-9);
  EXPECT_NEAR(d->head_vertical_m, -0.567, 1e-9);
  EXPECT_NEAR(d->head_profile_distance_m, 0.089, 1e-9);
  EXPECT_NEAR(d->head_std_m, 0.025, 1e-9);
  // The other signs, values between the steps, the lateral std the larger, every status bit.
  g.status = 0xFF;
  g.point.chainage_m = -12.3456;
  g.point.lateral_offset_m = 2.0004;
  g.point.vertical_offset_m = -1.9996;
  g.point.heading_deviation_rad = -10.0 * fusion::kDegToRad;
  g.point.pitch_deviation_rad = 3.3333 * fusion::kDegToRad;
  g.point.lateral_std_m = 0.1234;
  g.head_profile_distance_m = -0.3;  // underbreak
  g.head_profile_distance_std_m = 0.04;
  const auto e = decode_guidance_cycle(encode_guidance_cycle(g, 0x300, 0), 0x300);
  ASSERT_TRUE(e);
  EXPECT_EQ(e->status, 0xFFu);
  EXPECT_NEAR(e->chainage_m, -12.346, 1e-9);  // -12345.6 mm rounds away from zero
  EXPECT_NEAR(e->lateral_offset_m, 2.0, 1e-9);
  EXPECT_NEAR(e->vertical_offset_m, -2.0, 1e-9);
  EXPECT_NEAR(e->heading_deviation_deg, -10.0, 1e-9);
  EXPECT_NEAR(e->pitch_deviation_deg, 3.333, 1e-9);
  EXPECT_NEAR(e->std_offset_m, 0.124, 1e-9);  // 61.7 steps of 2 mm -> 62
  EXPECT_NEAR(e->head_profile_distance_m, -0.3, 1e-9);
  EXPECT_NEAR(e->head_std_m, 0.04, 1e-9);
  // Only the status byte's low eight bits go out.
  g.status = 0x1FF;
  EXPECT_EQ(decode_guidance_cycle(encode_guidance_cycle(g, 0x300, 0), 0x300)->status, 0xFFu);
}

TEST(CanGuidance, NanIsTheInvalidCodeAndDecodesToNan) {
  const GuidanceCycle c = encode_guidance_cycle(unknown_guidance(), 0x300, 7);
  // The most negative raw value of each signed signal, the maximum of each unsigned one.
  const std::array<std::array<uint8_t, 6>, kGuidanceFrameCount> raw = {{
      {0x00, 0x00, 0x00, 0x80, 0x00, 0x80},
      {0x00, 0x80, 0x00, 0x80, 0x00, 0x80},
      {0x48, 0x00, 0x80, 0x00, 0x80, 0xFF},  // status: boom configured (bit 6), boom stale (bit 3)
      {0x00, 0x80, 0x00, 0x80, 0x00, 0x80},
      {0x00, 0x00, 0x00, 0x80, 0xFF, 0xFF},
  }};
  for (size_t k = 0; k < kGuidanceFrameCount; ++k)
    for (size_t i = 0; i < 6; ++i) EXPECT_EQ(c[k].data[i], raw[k][i]) << "frame " << k << " byte " << i;
  const auto d = decode_guidance_cycle(c, 0x300);
  ASSERT_TRUE(d);
  EXPECT_EQ(d->status, static_cast<uint32_t>(gd::kGuidanceBoomConfigured | gd::kGuidanceBoomStale));
  for (const double v : {d->chainage_m, d->lateral_offset_m, d->vertical_offset_m, d->heading_deviation_deg,
                         d->pitch_deviation_deg, d->predicted_lateral_offset_m, d->predicted_vertical_offset_m,
                         d->std_offset_m, d->head_chainage_m, d->head_lateral_m, d->head_vertical_m,
                         d->head_profile_distance_m, d->head_std_m})
    EXPECT_TRUE(std::isnan(v)) << v;
  // Without a cross-section only the profile distance and its std are unknown: HeadStd is the
  // larger of the two stds known, and StdOffset the one std known when the other is not.
  gd::GuidanceOutput g = known_guidance();
  g.status |= gd::kGuidanceNoSection;
  g.head_profile_distance_m = kNaN;
  g.head_profile_distance_std_m = kNaN;
  g.head_vertical_std_m = 0.011;
  g.point.vertical_std_m = kNaN;
  const auto e = decode_guidance_cycle(encode_guidance_cycle(g, 0x300, 7), 0x300);
  ASSERT_TRUE(e);
  EXPECT_TRUE(std::isnan(e->head_profile_distance_m));
  EXPECT_NEAR(e->head_std_m, 0.015, 1e-9);
  EXPECT_NEAR(e->std_offset_m, 0.012, 1e-9);
  EXPECT_NEAR(e->head_lateral_m, 1.234, 1e-9);
  EXPECT_EQ(e->status & gd::kGuidanceNoSection, static_cast<uint32_t>(gd::kGuidanceNoSection));
}

TEST(CanGuidance, Saturation) {
  gd::GuidanceOutput g = known_guidance();
  g.point.chainage_m = 3e6;                          // beyond int32 mm
  g.point.lateral_offset_m = 40.0;                   // beyond int16 mm
  g.point.vertical_offset_m = 32.767;                // the largest that fits
  g.point.heading_deviation_rad = 1.0;               // 57.3 deg: beyond int16 mdeg
  g.point.pitch_deviation_rad = -32.0 * fusion::kDegToRad;  // fits
  g.point.lateral_std_m = 0.6;                       // beyond 0.51 m: the "0.51 m or more, or unknown" code
  g.head_chainage_m = 2147483.647;
  g.head_lateral_m = -32.767;
  g.head_lateral_std_m = 100.0;                      // beyond uint16 mm
  const GuidanceCycle c = encode_guidance_cycle(g, 0x300, 0);
  const auto d = decode_guidance_cycle(c, 0x300);
  ASSERT_TRUE(d);
  EXPECT_DOUBLE_EQ(d->chainage_m, 2147483.647);
  EXPECT_DOUBLE_EQ(d->lateral_offset_m, 32.767);
  EXPECT_DOUBLE_EQ(d->vertical_offset_m, 32.767);
  EXPECT_DOUBLE_EQ(d->heading_deviation_deg, 32.767);
  EXPECT_DOUBLE_EQ(d->pitch_deviation_deg, -32.0);
  EXPECT_EQ(c[guidance_index(kGuidanceStatus)].data[5], 255);
  EXPECT_TRUE(std::isnan(d->std_offset_m));
  EXPECT_DOUBLE_EQ(d->head_chainage_m, 2147483.647);
  EXPECT_DOUBLE_EQ(d->head_lateral_m, -32.767);
  EXPECT_EQ(get_u16(c[guidance_index(kHeadChainage)].data, 4), 65535);
  // 0.508 m is the largest std that reads back as a number.
  g.point.lateral_std_m = 0.508;
  EXPECT_DOUBLE_EQ(decode_guidance_cycle(encode_guidance_cycle(g, 0x300, 0), 0x300)->std_offset_m, 0.508);
  // Below the most negative value the signal saturates onto the invalid code.
  g.point.chainage_m = -3e6;
  g.point.lateral_offset_m = -40.0;
  const GuidanceCycle n = encode_guidance_cycle(g, 0x300, 0);
  EXPECT_EQ(n[guidance_index(kGuidance)].data[3], 0x80);
  EXPECT_EQ(n[guidance_index(kGuidance)].data[5], 0x80);
  EXPECT_TRUE(std::isnan(decode_guidance_cycle(n, 0x300)->chainage_m));
}

TEST(CanGuidance, DecoderRejectsCorruption) {
  const GuidanceCycle good = encode_guidance_cycle(known_guidance(), 0x300, 9);
  ASSERT_TRUE(decode_guidance_cycle(good, 0x300));
  for (uint32_t k = 0; k < kGuidanceFrameCount; ++k)
    for (int bit = 0; bit < 64; ++bit) {
      GuidanceCycle bad = good;
      bad[k].data[static_cast<size_t>(bit / 8)] ^= static_cast<uint8_t>(1u << (bit % 8));
      EXPECT_FALSE(decode_guidance_cycle(bad, 0x300)) << "frame " << k << " bit " << bit;
    }
  GuidanceCycle moved = good;
  moved[1].id = 0x310;  // a frame under the wrong id fails its CRC (the id is in it)
  EXPECT_FALSE(decode_guidance_cycle(moved, 0x300));
  EXPECT_FALSE(decode_guidance_cycle(good, 0x301));  // another base id
  // One frame from another cycle, its own CRC good: the alive counters disagree.
  GuidanceCycle mixed = good;
  mixed[3] = encode_guidance_cycle(known_guidance(), 0x300, 10)[3];
  EXPECT_FALSE(decode_guidance_cycle(mixed, 0x300));
  GuidanceCycle short_frame = good;
  short_frame[4].len = 7;
  EXPECT_FALSE(decode_guidance_cycle(short_frame, 0x300));
  // The pose frames are not guidance frames.
  const Cycle pose = encode_cycle(known_pose(), 0x300, 9);
  GuidanceCycle wrong;
  std::copy(pose.begin(), pose.begin() + kGuidanceFrameCount, wrong.begin());
  EXPECT_FALSE(decode_guidance_cycle(wrong, 0x300));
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

TEST(CanPublisher, GuidanceFramesFollowThePoseFramesWithTheirAlive) {
  VectorSink sink;
  config::Can cfg;
  cfg.base_id = 0x200;
  Publisher pub(cfg, nullptr, {&sink});
  int calls = 0;
  pub.set_guidance([&](gd::GuidanceOutput& g) {
    g = known_guidance();
    g.sequence = static_cast<uint64_t>(calls);
    g.point.chainage_m = 100.0 + calls;
    return calls++ % 3 != 1;  // every third cycle has no record: the pose frames alone
  });
  size_t at = 0;
  for (int i = 0; i < 6; ++i) {
    const bool with = i % 3 != 1;
    EXPECT_EQ(pub.publish(known_pose(), 0), static_cast<int>(with ? kFrameCountWithGuidance : uint32_t{kFrameCount})) << i;
    ASSERT_EQ(sink.frames.size(), at + kFrameCount + (with ? size_t{kGuidanceFrameCount} : 0)) << i;
    Cycle pose;
    std::copy(sink.frames.begin() + static_cast<long>(at), sink.frames.begin() + static_cast<long>(at + kFrameCount),
              pose.begin());
    const auto p = decode_cycle(pose, 0x200);
    ASSERT_TRUE(p) << i;
    EXPECT_EQ(p->alive, i);
    at += kFrameCount;
    if (!with) continue;
    GuidanceCycle g;
    std::copy(sink.frames.begin() + static_cast<long>(at),
              sink.frames.begin() + static_cast<long>(at + kGuidanceFrameCount), g.begin());
    const auto d = decode_guidance_cycle(g, 0x200);
    ASSERT_TRUE(d) << i;
    EXPECT_EQ(d->alive, p->alive);
    EXPECT_NEAR(d->chainage_m, 100.0 + i, 1e-9);
    EXPECT_EQ(g[0].id, 0x207u);
    at += kGuidanceFrameCount;
  }
  const auto s = pub.status();
  EXPECT_EQ(s.cycles, 6u);
  EXPECT_EQ(s.guidance_cycles, 4u);
  EXPECT_EQ(s.frames_sent, 6u * kFrameCount + 4u * kGuidanceFrameCount);
  EXPECT_EQ(s.frames_failed, 0u);
}

/// Refuses the guidance frames: they count as failed like any other.
struct PoseOnlySink : VectorSink {
  bool send(const Frame& f, int64_t t) override { return f.id < 0x300 + kFrameCount && VectorSink::send(f, t); }
};

TEST(CanPublisher, RefusedGuidanceFramesAreCountedFailed) {
  PoseOnlySink refusing;
  VectorSink accepting;
  config::Can cfg;
  cfg.fd = true;
  Publisher pub(cfg, nullptr, {&refusing, &accepting});
  pub.set_guidance([](gd::GuidanceOutput& g) {
    g = known_guidance();
    return true;
  });
  EXPECT_EQ(pub.publish(known_pose(), 0), kFrameCount);  // the guidance frames not accepted by every sink
  EXPECT_EQ(refusing.frames.size(), static_cast<size_t>(kFrameCount));
  ASSERT_EQ(accepting.frames.size(), static_cast<size_t>(kFrameCountWithGuidance));
  for (const auto& f : accepting.frames) EXPECT_TRUE(f.fd) << f.id;  // outputs.can.fd for the guidance too
  const auto s = pub.status();
  EXPECT_EQ(s.frames_sent, static_cast<uint64_t>(kFrameCount));
  EXPECT_EQ(s.frames_failed, static_cast<uint64_t>(kGuidanceFrameCount));
  EXPECT_EQ(s.guidance_cycles, 1u);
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
