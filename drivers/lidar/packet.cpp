#include "drivers/lidar/packet.hpp"

#include <cmath>
#include <cstring>
#include <numbers>

namespace rhpos::lidar {

namespace {
constexpr TimingProfile kGu16{"gu16", 51.0, 3.0};
constexpr TimingProfile kVlp16{"vlp16", 55.296, 2.304};

inline uint16_t read_u16(const uint8_t* p) { return static_cast<uint16_t>(p[0] | (p[1] << 8)); }
inline void write_u16(uint8_t* p, uint16_t v) {
  p[0] = static_cast<uint8_t>(v & 0xFF);
  p[1] = static_cast<uint8_t>(v >> 8);
}
}  // namespace

const TimingProfile& timing_profile(config::LidarProfile profile) {
  return profile == config::LidarProfile::kVlp16 ? kVlp16 : kGu16;
}

bool parse_profile_name(const char* name, config::LidarProfile& out) {
  if (std::strcmp(name, "gu16") == 0) {
    out = config::LidarProfile::kGu16;
    return true;
  }
  if (std::strcmp(name, "vlp16") == 0) {
    out = config::LidarProfile::kVlp16;
    return true;
  }
  return false;
}

const char* to_string(PacketError e) {
  switch (e) {
    case PacketError::kNone: return "no error";
    case PacketError::kWrongSize: return "wrong payload size";
    case PacketError::kBadFlag: return "bad block flag bytes";
    case PacketError::kAzimuthOutOfRange: return "block azimuth out of range";
  }
  return "unknown packet error";
}

PacketError check_packet(const uint8_t* data, size_t size, int* bad_block) {
  if (size != kPacketBytes || data == nullptr) return PacketError::kWrongSize;
  for (int b = 0; b < kBlocksPerPacket; ++b) {
    const uint8_t* p = data + b * kBlockBytes;
    if (p[0] != kFlagByte0 || p[1] != kFlagByte1) {
      if (bad_block) *bad_block = b;
      return PacketError::kBadFlag;
    }
    if (read_u16(p + 2) >= kAzimuthCdegPerTurn) {
      if (bad_block) *bad_block = b;
      return PacketError::kAzimuthOutOfRange;
    }
  }
  return PacketError::kNone;
}

PacketError parse_packet(const uint8_t* data, size_t size, RawPacket& out, int* bad_block) {
  const PacketError e = check_packet(data, size, bad_block);
  if (e != PacketError::kNone) return e;
  const PacketView v{data};
  for (int b = 0; b < kBlocksPerPacket; ++b) {
    RawBlock& blk = out.blocks[b];
    blk.azimuth_cdeg = v.azimuth_cdeg(b);
    for (int k = 0; k < kRecordsPerBlock; ++k) {
      const uint8_t* r = v.record(b, k);
      blk.records[k].distance_2mm = PacketView::distance_2mm(r);
      blk.records[k].reflectivity = PacketView::reflectivity(r);
    }
  }
  out.device_time_us = v.device_time_us();
  out.return_mode = v.return_mode();
  out.product_id = data[kProductIdOffset];
  return PacketError::kNone;
}

void encode_packet(const RawPacket& packet, uint8_t out[kPacketBytes]) {
  for (int b = 0; b < kBlocksPerPacket; ++b) {
    uint8_t* p = out + b * kBlockBytes;
    p[0] = kFlagByte0;
    p[1] = kFlagByte1;
    write_u16(p + 2, packet.blocks[b].azimuth_cdeg);
    uint8_t* r = p + 4;
    for (int k = 0; k < kRecordsPerBlock; ++k, r += 3) {
      write_u16(r, packet.blocks[b].records[k].distance_2mm);
      r[2] = packet.blocks[b].records[k].reflectivity;
    }
  }
  uint8_t* t = out + kDeviceTimeOffset;
  for (int i = 0; i < 4; ++i) t[i] = static_cast<uint8_t>((packet.device_time_us >> (8 * i)) & 0xFF);
  out[kReturnModeOffset] = packet.return_mode;
  out[kProductIdOffset] = packet.product_id;
}

double record_time_offset_us(const TimingProfile& profile, int block, int record, uint8_t return_mode) {
  const int firing = record / kLasers;
  const int channel = record % kLasers;
  return firing_block_index(block, return_mode) * kFiringsPerBlock * profile.firing_sequence_us +
         firing * profile.firing_sequence_us + channel * profile.channel_step_us;
}

double record_azimuth_fraction(const TimingProfile& profile, int record) {
  const int firing = record / kLasers;
  const int channel = record % kLasers;
  return (channel * profile.channel_step_us + firing * profile.firing_sequence_us) /
         (kFiringsPerBlock * profile.firing_sequence_us);
}

double record_azimuth_cdeg(const TimingProfile& profile, double block_azimuth_cdeg, double d_azimuth_cdeg,
                           int record) {
  double az = block_azimuth_cdeg + d_azimuth_cdeg * record_azimuth_fraction(profile, record);
  az = std::fmod(az, static_cast<double>(kAzimuthCdegPerTurn));
  if (az < 0) az += kAzimuthCdegPerTurn;
  return az;
}

UnitFramePoint unit_frame_point(double range_m, double elevation_deg, double azimuth_deg) {
  constexpr double kRad = std::numbers::pi / 180.0;
  const double e = elevation_deg * kRad, w = azimuth_deg * kRad;
  const double horizontal = range_m * std::cos(e);
  return {horizontal * std::sin(w), horizontal * std::cos(w), range_m * std::sin(e)};
}

}  // namespace rhpos::lidar
