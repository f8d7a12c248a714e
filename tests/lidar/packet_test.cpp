#include "drivers/lidar/packet.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "drivers/lidar/pcap.hpp"

using namespace rhpos::lidar;

namespace {
RawPacket sample_packet() {
  RawPacket p;
  for (int b = 0; b < kBlocksPerPacket; ++b) {
    p.blocks[b].azimuth_cdeg = static_cast<uint16_t>((35800 + 40 * b) % 36000);
    for (int k = 0; k < kRecordsPerBlock; ++k)
      p.blocks[b].records[k] = {static_cast<uint16_t>(1000 + 37 * b + k), static_cast<uint8_t>(b * 16 + k)};
  }
  p.device_time_us = 332917037;
  p.return_mode = kReturnModeLast;
  p.product_id = 0x22;
  return p;
}
}  // namespace

TEST(Packet, EncodeParseRoundTrip) {
  const RawPacket p = sample_packet();
  uint8_t wire[kPacketBytes];
  encode_packet(p, wire);
  EXPECT_EQ(wire[0], 0xFF);
  EXPECT_EQ(wire[1], 0xEE);
  EXPECT_EQ(wire[2] | (wire[3] << 8), 35800);
  EXPECT_EQ(wire[kReturnModeOffset], kReturnModeLast);
  RawPacket q;
  ASSERT_EQ(parse_packet(wire, sizeof wire, q), PacketError::kNone);
  EXPECT_EQ(q.device_time_us, 332917037u);
  EXPECT_EQ(q.return_mode, kReturnModeLast);
  for (int b = 0; b < kBlocksPerPacket; ++b) {
    EXPECT_EQ(q.blocks[b].azimuth_cdeg, p.blocks[b].azimuth_cdeg);
    for (int k = 0; k < kRecordsPerBlock; ++k) {
      EXPECT_EQ(q.blocks[b].records[k].distance_2mm, p.blocks[b].records[k].distance_2mm);
      EXPECT_EQ(q.blocks[b].records[k].reflectivity, p.blocks[b].records[k].reflectivity);
    }
  }
}

TEST(Packet, RejectsWrongSizeBadFlagAndAzimuth) {
  uint8_t wire[kPacketBytes + 1];
  encode_packet(sample_packet(), wire);
  RawPacket q;
  EXPECT_EQ(parse_packet(wire, 512, q), PacketError::kWrongSize);
  EXPECT_EQ(parse_packet(wire, kPacketBytes + 1, q), PacketError::kWrongSize);
  EXPECT_EQ(parse_packet(wire, 0, q), PacketError::kWrongSize);
  int bad = -1;
  wire[5 * kBlockBytes + 1] = 0xDD;
  EXPECT_EQ(parse_packet(wire, kPacketBytes, q, &bad), PacketError::kBadFlag);
  EXPECT_EQ(bad, 5);
  encode_packet(sample_packet(), wire);
  wire[7 * kBlockBytes + 2] = 0xA0;  // 36000 = 0x8CA0
  wire[7 * kBlockBytes + 3] = 0x8C;
  EXPECT_EQ(parse_packet(wire, kPacketBytes, q, &bad), PacketError::kAzimuthOutOfRange);
  EXPECT_EQ(bad, 7);
  EXPECT_STREQ(to_string(PacketError::kBadFlag), "bad block flag bytes");
}

TEST(Packet, TimingProfilesOfFormatsMd) {
  const auto& vlp = timing_profile(rhpos::config::LidarProfile::kVlp16);
  const auto& gu = timing_profile(rhpos::config::LidarProfile::kGu16);
  EXPECT_DOUBLE_EQ(vlp.firing_sequence_us, 55.296);
  EXPECT_DOUBLE_EQ(vlp.channel_step_us, 2.304);
  EXPECT_DOUBLE_EQ(gu.firing_sequence_us, 51.0);
  EXPECT_DOUBLE_EQ(gu.channel_step_us, 3.0);
  // The VLP-16 sends 754 packets/s: one every 1327.104 us.
  EXPECT_NEAR(vlp.packet_interval_us(), 1327.104, 1e-9);
  EXPECT_NEAR(1e6 / vlp.packet_interval_us(), 753.5, 0.1);
  EXPECT_NEAR(vlp.block_step_deg(10.0), 0.398, 0.001);
  rhpos::config::LidarProfile p;
  EXPECT_TRUE(parse_profile_name("vlp16", p));
  EXPECT_EQ(p, rhpos::config::LidarProfile::kVlp16);
  EXPECT_FALSE(parse_profile_name("hdl32", p));
}

TEST(Packet, RecordTimeAndAzimuthInterpolation) {
  const auto& vlp = timing_profile(rhpos::config::LidarProfile::kVlp16);
  EXPECT_DOUBLE_EQ(record_time_offset_us(vlp, 0, 0, kReturnModeStrongest), 0.0);
  EXPECT_NEAR(record_time_offset_us(vlp, 0, 15, kReturnModeStrongest), 15 * 2.304, 1e-12);
  EXPECT_NEAR(record_time_offset_us(vlp, 0, 16, kReturnModeStrongest), 55.296, 1e-12);
  EXPECT_NEAR(record_time_offset_us(vlp, 3, 17, kReturnModeStrongest), 3 * 110.592 + 55.296 + 2.304, 1e-9);
  // Dual: blocks 6 and 7 fired together, at the fourth firing time.
  EXPECT_NEAR(record_time_offset_us(vlp, 6, 0, kReturnModeDual), 3 * 110.592, 1e-9);
  EXPECT_NEAR(record_time_offset_us(vlp, 7, 0, kReturnModeDual), 3 * 110.592, 1e-9);
  // Second firing sits half-way between this block's azimuth and the next one.
  EXPECT_DOUBLE_EQ(record_azimuth_fraction(vlp, 0), 0.0);
  EXPECT_DOUBLE_EQ(record_azimuth_fraction(vlp, 16), 0.5);
  EXPECT_NEAR(record_azimuth_cdeg(vlp, 100, 40, 16), 120.0, 1e-9);
  EXPECT_NEAR(record_azimuth_cdeg(vlp, 100, 40, 5), 100 + 40 * 5 * 2.304 / 110.592, 1e-9);
  EXPECT_NEAR(record_azimuth_cdeg(vlp, 35990, 40, 16), 10.0, 1e-9);  // wraps at 36000
  EXPECT_EQ(azimuth_step_cdeg(35980, 20), 40);
  EXPECT_EQ(azimuth_step_cdeg(100, 140), 40);
}

TEST(Packet, UnitFrameCoordinates) {
  // Azimuth clockwise from +Y: 0 looks along +Y, 90 along +X.
  auto p = unit_frame_point(10, 0, 0);
  EXPECT_NEAR(p.x_m, 0, 1e-12);
  EXPECT_NEAR(p.y_m, 10, 1e-12);
  p = unit_frame_point(10, 0, 90);
  EXPECT_NEAR(p.x_m, 10, 1e-12);
  EXPECT_NEAR(p.y_m, 0, 1e-12);
  p = unit_frame_point(2, 30, 45);
  EXPECT_NEAR(p.z_m, 1.0, 1e-12);
  EXPECT_NEAR(p.x_m, 2 * std::cos(M_PI / 6) * std::sin(M_PI / 4), 1e-12);
  EXPECT_NEAR(std::hypot(p.x_m, p.y_m, p.z_m), 2.0, 1e-12);
}
